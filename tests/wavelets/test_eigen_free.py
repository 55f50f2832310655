"""The eigen-free route: transforms from the operator alone, checked against dense eigh.

References: LAPACK's complete eigen-decomposition of the symmetric form on small meshes
(the exact g(L) f), numpy's Chebyshev interpolation, and the spectral route's own results.
"""

import os

import numpy as np
import pytest
import scipy.linalg as la
from conftest import bumpy_sphere
from numpy.polynomial import chebyshev as npcheb

import mhw
from mhw.wavelets.chebyshev import chebyshev_series


@pytest.fixture(scope="module")
def bumpy():
    mesh = bumpy_sphere(3, 0.15)
    op = mhw.laplace_beltrami(mesh)
    w, y = la.eigh(op.symmetric().toarray())
    return mesh, op, w, y


def exact(op, w, y, kernel, f):
    """g(L) f = M^{-1/2} Y g(Λ) Yᵀ M^{1/2} f, per scale: (T, n, c)."""
    sq = np.sqrt(op.mass)[:, None]
    g = np.atleast_2d(kernel(np.maximum(w, 0.0)))
    return np.stack([(y @ (gi[:, None] * (y.T @ (f * sq)))) / sq for gi in g])


def mass_err(op, a, b):
    d = a - b
    return np.sqrt(np.einsum("tnc,n,tnc->tc", d, op.mass, d))


def test_the_series_is_chebyshevs_and_its_tails_bound_the_truncation():
    g = lambda lam: np.exp(-2.5 * lam)  # noqa: E731
    c, tails = chebyshev_series(g, 12.0, 16)
    # the coefficients of the Chebyshev series: numpy's interpolant of a high degree has them
    assert np.allclose(c[:40], npcheb.chebinterpolate(lambda x: g(6.0 * (x + 1)), 80)[:40], atol=1e-14)
    lam = np.linspace(0.0, 12.0, 20001)
    for d in (2, 5, 10, 20, 30):
        err = np.abs(g(lam) - npcheb.chebval(lam / 6.0 - 1, c[:d + 1])).max()
        assert err <= tails[d] and tails[d] <= 10 * err + 1e-15


@pytest.mark.parametrize("order", [0, 1, 2])
def test_transforms_from_the_operator_are_within_their_bound_of_the_exact_ones(bumpy, order):
    mesh, op, w, y = bumpy
    ts = np.array([0.3, 1.0, 3.0, 10.0])
    f = mesh.vertices
    if order == 0:
        res = mhw.dwt(mhw.Spectrum(op), f, ts)
        ref = exact(op, w, y, mhw.heat(ts), f)
        smooth = np.concatenate([f[None], ref])
        want = smooth[:-1] - smooth[1:]
        got, bound = res.details, res.bound
        assert np.allclose(mhw.idwt(res), f, atol=1e-13)  # lossless by construction
    else:
        res = mhw.cwt(mhw.Spectrum(op), f, ts, order=order)
        want, got, bound = exact(op, w, y, mhw.mexican_hat(ts, order), f), res.coefficients, res.bound
        assert set(res.method) == {"chebyshev"}
    err = mass_err(op, got, want)
    assert np.all(err <= bound + 1e-12 * np.abs(f).max())  # the proven bound holds
    if order == 0:  # the DWT's accuracy is that of its smoothings; a band adds two of them
        assert np.all(mhw.apply_kernel(mhw.Spectrum(op), f, mhw.heat(ts)).relative_bound <= 1e-3)
    else:
        size = np.sqrt(np.einsum("tnc,n,tnc->tc", want, op.mass, want))
        assert np.all(bound <= 1e-3 * size + 1e-12)  # and meets the default accuracy


def test_one_stacked_recurrence_equals_the_separate_transforms(bumpy):
    mesh, op, *_ = bumpy
    ts = [1.0, 4.0]
    both = mhw.apply_kernel(mhw.Spectrum(op), mesh.vertices,
                            mhw.wavelets.stack(mhw.mexican_hat(ts), mhw.heat([2.0, 8.0, 32.0])))
    assert both.values.shape == (5,) + mesh.vertices.shape
    c = mhw.cwt(mhw.Spectrum(op), mesh.vertices, ts)
    h = mhw.apply_kernel(mhw.Spectrum(op), mesh.vertices, mhw.heat([2.0, 8.0, 32.0]))
    scale = np.abs(mesh.vertices).max()  # the same sums, up to the order of the round-off
    assert np.allclose(both.values[:2], c.coefficients, rtol=0, atol=1e-12 * scale)
    assert np.allclose(both.values[2:], h.values, rtol=0, atol=1e-12 * scale)


def test_analyze_eigen_free_agrees_with_the_spectral_route(bumpy):
    mesh, op, _w, _y = bumpy
    ts = [2.0, 4.0, 8.0]
    free = mhw.analyze(mesh, ts, method="chebyshev", cache=False)
    spec = mhw.analyze(mesh, ts, method="spectral", k=mesh.n_vertices, cache=False)  # complete basis
    assert free.spectrum.k == 0 and spec.spectrum.k > 0
    err = mass_err(op, free.cwt.coefficients, spec.cwt.coefficients)
    assert np.all(err <= free.cwt.bound + spec.cwt.bound + 1e-12)
    assert np.all(mass_err(op, np.asarray(free.dwt.details), spec.dwt.details)
                  <= free.dwt.bound + spec.dwt.bound + 1e-12)
    # curvature: the magnitudes within the bound (a sign can flip where W is tangential)
    diff = np.sqrt(np.sum(op.mass * (np.abs(free.curvature.values) - np.abs(spec.curvature.values)) ** 2, axis=1))
    assert np.all(diff <= free.curvature.bound + spec.curvature.bound + 1e-12)
    # the features are those of detect_features on either route
    same = mhw.detect_features(mhw.Spectrum(op), mesh, ts)
    assert np.array_equal(free.features.vertex, same.vertex)


def test_kernel_rows_and_mean_curvature_from_the_operator(bumpy):
    mesh, op, w, y = bumpy
    row = mhw.kernel_rows(mhw.Spectrum(op), mhw.heat(1.0), 7).values
    delta = np.zeros((op.n, 1))
    delta[7, 0] = 1.0 / op.mass[7]
    assert np.allclose(row, exact(op, w, y, mhw.heat([1.0]), delta)[0, :, 0], atol=1e-3 * np.abs(row).max())
    h, hb = (r := mhw.mean_curvature(mhw.Spectrum(op), mesh, 0.5)).values, r.bound
    h_ref = mhw.apps.curvature_of(mhw.Spectrum(op), mesh,
                                  mhw.wavelets.CWTResult(exact(op, w, y, mhw.mexican_hat([0.5]), mesh.vertices),
                                                         np.array([0.5]), np.zeros_like(mesh.vertices),
                                                         np.zeros((1, 3)))).values[0]
    assert np.sqrt(np.sum(op.mass * (np.abs(h) - np.abs(h_ref)) ** 2)) <= hb + 1e-12


def test_transforms_into_a_zarr_store_equal_the_in_memory_ones(bumpy, tmp_path, monkeypatch):
    mesh, op, *_ = bumpy
    monkeypatch.setattr(mhw.wavelets.chunked, "GROUP_BYTES", mesh.n_vertices * 3 * 8 * 2)  # two scales a group
    ts = np.geomspace(0.5, 50, 5)
    c = mhw.cwt(mhw.Spectrum(op), mesh.vertices, ts)
    cz = mhw.cwt(mhw.Spectrum(op), mesh.vertices, ts, store=tmp_path / "cwt.zarr")
    assert np.allclose(np.asarray(cz.coefficients[:]), c.coefficients, rtol=0, atol=1e-12)
    assert np.allclose(cz.bound, c.bound, rtol=1e-6)
    d = mhw.dwt(mhw.Spectrum(op), mesh.vertices, ts)
    dz = mhw.dwt(mhw.Spectrum(op), mesh.vertices, ts, store=tmp_path / "dwt.zarr")
    assert np.allclose(np.asarray(dz.details[:]), d.details, rtol=0, atol=1e-12)
    assert np.allclose(dz.residual, d.residual, rtol=0, atol=1e-12)
    # the inverse of a stored DWT: the bands telescope back to the signal (Eq. 24), and the gains
    # weigh the stored bands as numpy weighs the arrays read from the store
    scale = np.abs(mesh.vertices).max()
    assert np.allclose(mhw.idwt(dz), mesh.vertices, rtol=0, atol=1e-9 * scale)
    gains = np.linspace(0.5, 2.0, ts.size)
    dense = np.einsum("j,jnc->nc", gains, np.asarray(dz.details[:])) + dz.residual
    assert np.allclose(mhw.idwt(dz, gains), dense, rtol=0, atol=1e-12 * scale)
    import zarr

    g = zarr.open_group(str(tmp_path / "cwt.zarr"), mode="r")
    # chunks of whole scales, of megabytes at most (mhw.wavelets.chunked.CHUNK_BYTES), not of rows
    c = g["coefficients"]
    assert g.attrs["complete"] is True and c.chunks[1:] == c.shape[1:]
    assert np.prod(c.chunks) * 8 <= mhw.wavelets.chunked.CHUNK_BYTES
    with pytest.raises(mhw.errors.OutputExistsError):
        mhw.cwt(mhw.Spectrum(op), mesh.vertices, ts, store=tmp_path / "cwt.zarr")
    assert sorted(os.listdir(tmp_path)) == ["cwt.zarr", "dwt.zarr"]  # nothing half-written beside them


def test_a_failed_store_leaves_nothing(bumpy, tmp_path, monkeypatch):
    mesh, op, *_ = bumpy

    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(mhw.wavelets.transforms, "apply_kernel", broken)
    with pytest.raises(RuntimeError):
        mhw.cwt(mhw.Spectrum(op), mesh.vertices, [1.0, 2.0], store=tmp_path / "x.zarr")
    assert os.listdir(tmp_path) == []


def test_a_stiff_operator_is_named_with_its_remedy():
    # one vertex pulled almost onto an edge: its triangles' cotangents blow λ_max up
    s = mhw.shapes.icosphere(3)
    v = np.array(s.vertices)
    f = np.asarray(s.faces)
    a_, b_ = v[f[0, 1]], v[f[0, 2]]
    v[f[0, 0]] = 0.5 * (a_ + b_) + 1e-4 * (v[f[0, 0]] - 0.5 * (a_ + b_))
    op = mhw.laplace_beltrami(mhw.Mesh(v, f))
    with pytest.warns(mhw.MhwWarning, match="intrinsic_delaunay"):
        mhw.cwt(mhw.Spectrum(op), v, [1.0])


# -- against a complete dense basis of a mesh with a boundary (woody) --------------------------


@pytest.fixture(scope="module")
def woody():
    import conftest

    mesh = mhw.load_mesh(conftest.mesh_path("woody.obj"))  # 694 vertices, a boundary
    op = mhw.laplace_beltrami(mesh)
    return mesh, op, mhw.spectrum(op, mesh.n_vertices, cache=False)


def _mnorm(op, x):
    m = op.mass if x.ndim == 1 else op.mass[:, None]
    return np.sqrt(np.sum(m * x * x, axis=0))


def test_gershgorin_bounds_the_spectrum(woody):
    _mesh, op, full = woody
    assert full.values[-1] <= op.lambda_max <= 4 * full.values[-1]


@pytest.mark.parametrize("kernel", [mhw.heat([0.05, 0.5, 5.0]), mhw.mexican_hat([0.05, 0.5, 5.0]),
                                    mhw.biharmonic(1.0)])
def test_eigen_free_matches_the_dense_reference_within_its_bound(woody, kernel):
    mesh, op, full = woody
    f = np.column_stack([mesh.vertices, np.random.default_rng(0).normal(size=mesh.n_vertices)])
    ref = mhw.apply_kernel(full, f, kernel).values
    res = mhw.apply_kernel(mhw.Spectrum(op), f, kernel, method="chebyshev", accuracy=1e-8)
    err = _mnorm(op, (res.values - ref).reshape(-1, f.shape[0], f.shape[1]).transpose(1, 0, 2)
                 .reshape(f.shape[0], -1)).reshape(-1, f.shape[1]).max(axis=1)
    bound = np.atleast_1d(res.bound).reshape(-1, f.shape[1]).max(axis=1)
    assert (err <= bound * (1 + 1e-9) + 1e-300).all()
    peak = np.atleast_1d(kernel.sup(0.0))
    assert (bound <= 1e-8 * peak * _mnorm(op, f).max() * (1 + 1e-9)).all()  # the tolerance is met


def test_hybrid_is_exact_where_the_basis_suffices_and_bounded_elsewhere(woody):
    mesh, op, full = woody
    part = full.truncate(80)
    kernel = mhw.mexican_hat([0.1, 1.0, 200.0])
    f = mesh.vertices
    ref = mhw.apply_kernel(full, f, kernel).values
    res = mhw.apply_kernel(part, f, kernel, accuracy=1e-9)
    assert res.degree[2] == 0  # t = 200: the 80 pairs already meet the tolerance
    for i in range(3):
        err = _mnorm(op, res.values[i] - ref[i]).max()
        assert err <= res.bound[i].max() * (1 + 1e-9) + 1e-12
    plain = mhw.apply_kernel(part, f, kernel, method="spectral").values
    assert _mnorm(op, plain[0] - ref[0]).max() > 100 * _mnorm(op, res.values[0] - ref[0]).max()
