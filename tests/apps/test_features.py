"""Feature detection (Section 6.2): extrema, thresholds, invariance and repeatability."""

import numpy as np
import pytest

import mhw
from mhw.mesh.repair import vertex_adjacency


@pytest.fixture(scope="module")
def rocker(session_cache):
    import conftest

    mesh = mhw.load_mesh(conftest.mesh_path("rocker-arm.obj"))
    return mesh, mhw.spectrum(mesh, 300, cache=session_cache)


def _mean_edge(mesh):
    e = mesh.edges
    return np.linalg.norm(mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1).mean()


def test_features_are_space_scale_maxima_above_the_mean(rocker):
    mesh, basis = rocker
    f = mhw.detect_features(basis, mesh)
    assert len(f) > 10 and f.scales.size == 5
    w = mhw.cwt(basis, mesh.vertices, f.scales).coefficients
    r = np.linalg.norm(w, axis=2)
    sigma = r.mean(axis=1)
    adj = vertex_adjacency(mesh)
    for v, i in zip(f.vertex, f.scale_index, strict=True):
        assert r[i, v] > sigma[i]  # the paper's threshold σ = mean(‖W_t‖)
        ring = adj.indices[adj.indptr[v]: adj.indptr[v + 1]]
        rel = r / sigma[:, None]
        for j in (i - 1, i, i + 1):
            if 0 <= j < r.shape[0]:
                assert rel[i, v] > rel[j, ring].max()
                if j != i:
                    assert rel[i, v] > rel[j, v]
    assert np.all(np.diff(np.abs(f.strength)) <= 0)  # strongest first
    assert np.allclose(f.position, mesh.vertices[f.vertex])


def test_threshold_options_and_top(rocker):
    mesh, basis = rocker
    allx = mhw.detect_features(basis, mesh, threshold=None)
    mean = mhw.detect_features(basis, mesh)
    assert mean.as_set() <= allx.as_set() and len(allx) > len(mean)
    top = mhw.detect_features(basis, mesh, top=5)
    assert len(top) == 5 and top.as_set() <= mean.as_set()
    high = mhw.detect_features(basis, mesh, threshold=float(np.median(mean.response)))
    assert 0 < len(high) < len(allx)
    with pytest.raises(ValueError, match="unknown threshold 'median'"):
        mhw.detect_features(basis, mesh, threshold="median")


def test_scalar_signal_gives_maxima_and_minima(rocker):
    mesh, basis = rocker
    f = mhw.detect_features(basis, mesh, signal=mesh.vertices[:, 2])
    assert (f.response > 0).any() and (f.response < 0).any()


@pytest.fixture(scope="module")
def spot(session_cache):
    import conftest

    mesh = mhw.load_mesh(conftest.mesh_path("spot.obj"))
    return mesh, mhw.spectrum(mesh, 300, cache=session_cache)


def test_identical_under_rotation_scale_translation_and_renumbering(spot):
    mesh, basis = spot
    ref = mhw.detect_features(basis, mesh)
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    perm = rng.permutation(mesh.n_vertices)
    inverse = np.argsort(perm)
    moved = mhw.Mesh((mesh.vertices @ q.T * 3.7 + [10.0, -2.0, 5.0])[perm], inverse[mesh.faces])
    b2 = mhw.spectrum(moved, 300, cache=False)
    got = mhw.detect_features(b2, moved, scales=ref.scales)
    assert {(int(perm[v]), int(i)) for v, i in zip(got.vertex, got.scale_index, strict=True)} \
        == ref.as_set()


def test_repeatable_under_small_noise(spot):
    mesh, basis = spot
    ref = mhw.detect_features(basis, mesh)
    h = _mean_edge(mesh)
    noisy = mesh.with_vertices(mesh.vertices + np.random.default_rng(1).normal(
        scale=0.005 * h, size=mesh.vertices.shape))
    got = mhw.detect_features(mhw.spectrum(noisy, 300, cache=False), noisy, scales=ref.scales)
    assert mhw.apps.repeatability(mesh, ref.vertex, got.vertex, radius=2 * h) > 0.9


def test_repeatable_under_another_triangulation(spot):
    import igl

    mesh, basis = spot
    ref = mhw.detect_features(basis, mesh)
    # midpoint subdivision: the same surface, four times the triangles; old vertices keep
    # their indices, so the ground-truth correspondence is the identity on them
    v2, f2 = igl.upsample(np.array(mesh.vertices), np.array(mesh.faces), 1)
    fine = mhw.Mesh(v2, f2)
    # the same physical scales: normalized t grows with the vertex count (4x), K does not
    got = mhw.detect_features(mhw.spectrum(fine, 300, cache=False), fine, scales=ref.scales * 4)
    # map detections to the nearest original vertex
    on_original = got.vertex[got.vertex < mesh.n_vertices]
    rest = got.vertex[got.vertex >= mesh.n_vertices]
    if rest.size:
        d = np.linalg.norm(fine.vertices[rest][:, None] - mesh.vertices[None], axis=2)
        on_original = np.concatenate([on_original, d.argmin(axis=1)])
    assert mhw.apps.repeatability(mesh, ref.vertex, on_original, radius=3 * _mean_edge(mesh)) > 0.7


def test_repeatability_measure_on_known_sets():
    grid = mhw.shapes.rectangle(1, 1, 11, 11)  # spacing 0.1
    assert mhw.apps.repeatability(grid, [0, 60], [0, 60], 1e-9) == 1.0
    assert mhw.apps.repeatability(grid, [0, 60], [1], 0.15) == 0.5  # vertex 1 is 0.1 from vertex 0
    assert mhw.apps.repeatability(grid, [0], [], 1.0) == 0.0


def test_to_csv_atomic(tmp_path, rocker):
    mesh, basis = rocker
    f = mhw.detect_features(basis, mesh, top=3)
    path = tmp_path / "f.csv"
    f.to_csv(path)
    rows = path.read_text().strip().splitlines()
    assert rows[0].startswith("vertex,t,response") and len(rows) == 4
    assert int(rows[1].split(",")[0]) == f.vertex[0]
    with pytest.raises(mhw.errors.OutputExistsError):  # an MhwError, and a FileExistsError
        f.to_csv(path, overwrite=False)


def _ring(adjacency, v, rings):
    """The vertices within ``rings`` edges of v, by breadth-first search (v excluded)."""
    seen, front = {v}, {v}
    for _ in range(rings):
        front = {w for u in front for w in adjacency[u]} - seen
        seen |= front
    return seen - {v}


def test_signature_features_are_two_ring_maxima_as_sun_et_al(load):
    import igl

    mesh = load("spot.obj")
    basis = mhw.spectrum(mesh, 100, cache=False)
    ts = np.array([30.0, 120.0])
    h = mhw.heat_kernel_signature(basis, ts).values
    found = mhw.apps.heat_kernel_features(basis, mesh, ts)
    adjacency = igl.adjacency_list(mesh.faces)
    for i in range(ts.size):
        ref = {v for v in range(mesh.n_vertices)
               if all(h[i, v] > h[i, w] for w in _ring(adjacency, v, 2))}
        assert set(found.vertex[found.scale_index == i].tolist()) == ref
    assert np.all(np.diff(np.abs(found.strength)) <= 0)  # strongest first
    one = mhw.apps.signature_features(mesh, h, ts, rings=1)
    assert len(one) >= len(found)  # a smaller ring keeps more maxima
    with pytest.raises(mhw.InputError, match="rings"):
        mhw.apps.signature_features(mesh, h, ts, rings=0)
    with pytest.raises(mhw.InputError, match="shape"):
        mhw.apps.signature_features(mesh, h[:, :10], ts)


def test_default_feature_scales_are_the_papers_whatever_the_pairs():
    """Five geometric scales over the paper's 10 … 640, cut where the heat kernel is flat (Sun et al.'s
    4 ln 10 / λ_2, with the unit sphere's λ_2 = 2 in physical units), the same for any K and eigen-free."""
    sphere = mhw.shapes.icosphere(3)
    mean_area = 4 * np.pi / sphere.n_vertices  # normalized units: λ_norm = λ · mean vertex area
    flat = 4 * np.log(10) / (2 * mean_area)
    few, more = mhw.spectrum(sphere, 20, cache=False), mhw.spectrum(sphere, 80, cache=False)
    ts = mhw.apps.default_feature_scales(few)
    assert ts[0] == 10.0 and ts[-1] == pytest.approx(flat, rel=0.02) and ts.size == 5
    assert np.allclose(np.diff(np.log(ts)), np.log(ts[-1] / ts[0]) / 4)  # geometric
    # the same λ_2 from 20 or 80 pairs, to the solver's round-off
    assert np.allclose(ts, mhw.apps.default_feature_scales(more), rtol=1e-8, atol=0)
    assert np.array_equal(mhw.detect_features(few, sphere).scales, ts)
    big = mhw.shapes.icosphere(5)  # 10,242 vertices: flat far beyond 640
    assert np.allclose(mhw.apps.default_feature_scales(mhw.spectrum(big, 0, cache=False)),
                       10 * 64 ** (np.arange(5) / 4))
