"""Hostile inputs: every bad file or array gives an mhw error with a message, or a correct result.

The corpus is generated here (not stored in the repository). Each case runs in a child
process with a time limit, so that a crash or a hang fails the test instead of the run.
"""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mhw

TRI = b"v 0 0 0\nv 1 0 0\nv 0 1 0\n"


def _binary_stl(n_declared, n_given):
    head = b"\0" * 80 + int(n_declared).to_bytes(4, "little")
    tri = (np.zeros(12, np.float32).tobytes() + b"\0\0")
    return head + tri * n_given


CORPUS = {
    "empty.obj": b"",
    "empty.off": b"",
    "empty.ply": b"",
    "empty.stl": b"",
    "garbage.obj": bytes(range(256)) * 16,
    "garbage.off": bytes(reversed(range(256))) * 4,
    "garbage.ply": b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n\xff\xfe",
    "garbage.stl": bytes(range(256)) * 8,
    "truncated.obj": TRI + b"f 1 2",
    "truncated.off": b"OFF\n4 2 0\n0 0 0\n1 0 0\n",
    "truncated_binary.ply": b"ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
                            b"property float x\nproperty float y\nproperty float z\nend_header\n"
                            + b"\0" * 20,
    "short_face.ply": b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                      b"property float y\nproperty float z\nelement face 1\n"
                      b"property list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n",
    "truncated.ply": b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                     b"property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                     b"end_header\n0 0 0\n1 0 0\n",
    "truncated.stl": b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0",
    "truncated_binary.stl": _binary_stl(1000, 2),
    "huge_header.off": b"OFF\n999999999 999999999 0\n0 0 0\n",
    "huge_header.ply": b"ply\nformat binary_little_endian 1.0\nelement vertex 999999999\n"
                       b"property float x\nproperty float y\nproperty float z\nend_header\n" + b"\0" * 64,
    "negative_count.off": b"OFF\n-5 1 0\n0 0 0\n",
    "nan.obj": b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "inf.off": b"OFF\n3 1 0\ninf 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
    "zero_index.obj": TRI + b"f 0 1 2\n",
    "huge_index.obj": TRI + b"f 1 2 99999999999\n",
    "past_the_end.obj": TRI + b"f 1 2 4\n",
    "past_the_end.off": b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
    "negative.off": b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n",
    "two_vertex_face.obj": b"v 0 0 0\nv 1 0 0\nf 1 2\n",
    "text.obj": b"this is not a mesh\n",
    "faces_only.obj": b"f 1 2 3\n",
    "wrong_suffix.txt": TRI + b"f 1 2 3\n",
}

#: Files that are meshes after all, and what they must load as.
VALID = {
    "relative_index.obj": (TRI + b"f -3 -2 -1\n", 3, 1),
    "mixed_polygons.obj": (b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nf 1 2 3 4\nf 2 5 3\n", 5, 3),
    "polyline.obj": (b"v 0 0 0\nv 1 0 0\nv 2 0 0\nl 1 2 3\n", 3, 2),
    "duplicate_faces.obj": (TRI + b"f 1 2 3\nf 1 2 3\n", 3, 2),
    "single_triangle.off": (b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", 3, 1),
    "quad.ply": (b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                 b"property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                 b"end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n", 4, 2),
}

CHILD = textwrap.dedent("""
    import json, sys, warnings
    warnings.simplefilter("ignore")
    import mhw
    out = {}
    for path in sys.argv[1:]:
        try:
            m = mhw.load_mesh(path)
            out[path] = ["ok", m.n_vertices, m.n_faces]
        except mhw.MhwError as e:
            out[path] = ["mhw", type(e).__name__, str(e)]
        except BaseException as e:
            out[path] = ["other", type(e).__name__, str(e)]
    print("\\n@@JSON@@" + json.dumps(out))
""")


def _load_in_child(paths, timeout=120):
    r = subprocess.run([sys.executable, "-c", CHILD, *map(str, paths)], capture_output=True,
                       timeout=timeout)
    err = r.stderr.decode("utf-8", "replace")
    assert r.returncode == 0, f"the reader crashed (exit {r.returncode}): {err[-2000:]}"
    # libigl prints warnings (with the file's bytes) to stdout: the JSON follows a marker
    out = r.stdout.decode("utf-8", "replace")
    return json.loads(out.rsplit("@@JSON@@", 1)[1])


def test_bad_files_give_only_mhw_errors_with_messages(tmp_path):
    paths = []
    for name, data in CORPUS.items():
        p = tmp_path / name
        p.write_bytes(data)
        paths.append(p)
    # all of them, three times over, in one process: a reader that corrupts memory on one
    # file (libigl's PLY reader did on truncated.ply) crashes a later one
    results = _load_in_child(paths * 3 + [mhw.save_mesh(tmp_path / "good.off", mhw.shapes.icosphere(2))])
    assert results[str(tmp_path / "good.off")][0] == "ok"
    for p in paths:
        kind, name, message = results[str(p)]
        assert kind == "mhw", f"{p.name}: {kind} {name}: {message}"
        assert p.name.split(".")[0] in message or str(p) in message, "the message names the file"
        assert len(message) > 30


def test_valid_oddities_load_correctly(tmp_path):
    paths = {}
    for name, (data, nv, nf) in VALID.items():
        p = tmp_path / name
        p.write_bytes(data)
        paths[p] = (nv, nf)
    results = _load_in_child(paths)
    for p, (nv, nf) in paths.items():
        assert results[str(p)] == ["ok", nv, nf], p.name


# each example is a handful of files read in one child process (a child per file made these the
# slowest tests of the suite): 8 × 5 random files, 6 × 5 random OBJ texts
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(files=st.lists(st.tuples(st.binary(max_size=600), st.sampled_from([".obj", ".off", ".ply", ".stl"])),
                      min_size=5, max_size=5))
def test_readers_on_random_bytes(tmp_path_factory, files):
    folder = tmp_path_factory.mktemp("fuzz")
    paths = []
    for i, (data, suffix) in enumerate(files):
        p = folder / f"x{i}{suffix}"
        p.write_bytes(data)
        paths.append(p)
    results = _load_in_child(paths, timeout=60)
    for p in paths:
        assert results[str(p)][0] in ("ok", "mhw"), p.read_bytes()


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(texts=st.lists(st.lists(st.one_of(
    st.tuples(st.just("v"), st.floats(allow_nan=True, allow_infinity=True, width=32),
              st.floats(-10, 10), st.floats(-10, 10)),
    st.tuples(st.just("f"), st.integers(-6, 8), st.integers(-6, 8), st.integers(-6, 8))),
    max_size=12), min_size=5, max_size=5))
def test_readers_on_random_obj_text(tmp_path_factory, texts):
    folder = tmp_path_factory.mktemp("objfuzz")
    paths = []
    for i, lines in enumerate(texts):
        p = folder / f"x{i}.obj"
        p.write_text("".join(" ".join(str(x) for x in line) + "\n" for line in lines))
        paths.append(p)
    results = _load_in_child(paths, timeout=60)
    for p in paths:
        assert results[str(p)][0] in ("ok", "mhw"), p.read_text()


# -- arrays that are meshes but hostile to the operator or the solver ------------------


def _basis_or_error(mesh, **kw):
    try:
        return mhw.spectrum(mesh, kw.pop("k", 10), cache=False, **kw)
    except mhw.MhwError as exc:
        assert len(str(exc)) > 30  # noqa: PT017  a basis or an error, and an error that explains
        return exc


def test_single_triangle_and_two_vertices():
    tri = mhw.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    with pytest.warns(mhw.MhwWarning):
        b = mhw.spectrum(tri, 5, cache=False)
    assert b.k == 3 and b.values[0] == 0 and (b.values[1:] > 0).all()
    seg = mhw.Mesh([[0, 0, 0], [2, 0, 0]], [[0, 1]])
    b = mhw.spectrum(seg, 2, cache=False)
    # one linear element of length 2: S = [[1, -1], [-1, 1]] / 2, M = diag(1, 1) → λ = 0, 1
    assert np.allclose(b.physical_values, [0, 1.0])
    err = _basis_or_error(mhw.Mesh([[0, 0, 0], [1, 0, 0]]), laplacian="robust", k=2)
    assert isinstance(err, mhw.errors.OperatorError) and "three points" in str(err)


def test_isolated_vertices_zero_area_and_needles():
    v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [5, 5, 5]]
    err = _basis_or_error(mhw.Mesh(v, [[0, 1, 2], [1, 3, 2]]))
    assert isinstance(err, mhw.errors.OperatorError) and "clean_mesh" in str(err)
    flat = mhw.Mesh([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]], [[0, 1, 2], [0, 1, 3]])
    err = _basis_or_error(flat)
    assert isinstance(err, mhw.errors.OperatorError) and "degenerate" in str(err)
    assert isinstance(_basis_or_error(flat, laplacian="robust", k=3), mhw.Spectrum)
    # needles: valid triangles with tiny angles; the cotangent operator stays PSD
    rng = np.random.default_rng(0)
    grid = mhw.shapes.rectangle(1, 1, 15, 15)
    vv = grid.vertices.copy()
    vv[:, 1] += rng.uniform(-0.0349, 0.0349, len(vv)) * (vv[:, 0] % 0.2 < 0.05)
    b = mhw.spectrum(mhw.Mesh(vv, grid.faces), 10, cache=False)
    assert b.values[0] == 0 and (np.diff(b.values) >= -1e-12).all()


def test_nonmanifold_and_inconsistent_orientation_give_correct_spectra():
    s = mhw.shapes.icosphere(2)
    f = s.faces.copy()
    f[::7] = f[::7, ::-1]  # flip every 7th face: the cotangent operator ignores orientation
    a = mhw.spectrum(s, 12, cache=False)
    b = mhw.spectrum(mhw.Mesh(s.vertices, f), 12, cache=False)
    assert np.allclose(a.values, b.values, rtol=1e-10, atol=1e-12)
    fin = mhw.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]],
                   [[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    with pytest.warns(mhw.errors.MeshWarning, match="non-manifold"):
        basis = mhw.spectrum(fin, 5, cache=False)
    assert basis.values[0] == 0 and np.isfinite(basis.vectors).all()


@pytest.mark.parametrize("scale", [1e-6, 1e6])
def test_extreme_coordinate_scales(scale):
    s = mhw.shapes.icosphere(3)
    ref = mhw.spectrum(s, 16, cache=False)
    big = mhw.Mesh(s.vertices * scale, s.faces)
    b = mhw.spectrum(big, 16, cache=False)
    assert np.allclose(b.values, ref.values, rtol=1e-8, atol=1e-12)  # normalized units
    raw = mhw.spectrum(big, 16, cache=False, units="physical")
    assert np.allclose(raw.values * scale**2, ref.physical_values, rtol=1e-6, atol=1e-9)


def test_many_tiny_components_each_get_their_zero():
    s = mhw.shapes.icosphere(3)
    rng = np.random.default_rng(1)
    verts, faces, off = [s.vertices], [s.faces], s.n_vertices
    for _ in range(200):
        verts.append(rng.normal(size=(3, 3)) * 0.01 + 10)  # tiny: their λ are huge
        faces.append(np.array([[0, 1, 2]]) + off)
        off += 3
    mesh = mhw.Mesh(np.vstack(verts), np.vstack(faces))
    b = mhw.spectrum(mesh, 210, cache=False)
    assert np.sum(b.values == 0) == 201
    assert np.abs(b.vectors.T @ (b.mass[:, None] * b.vectors) - np.eye(210)).max() < 1e-10
    # the sphere's spectrum is among the union's (physical units: the normalization differs)
    sphere_only = mhw.spectrum(s, 9, cache=False).physical_values
    for lam in sphere_only[1:5]:
        assert np.abs(b.physical_values - lam).min() < 1e-9 * lam


def test_repeated_eigenvalues_of_a_symmetric_shape():
    b = mhw.spectrum(mhw.shapes.box(n=9), 20, cache=False)
    gram = b.vectors.T @ (b.mass[:, None] * b.vectors)
    assert np.abs(gram - np.eye(20)).max() < 1e-10
    # the cube's first non-zero eigenvalue has multiplicity 3
    assert np.ptp(b.values[1:4]) < 1e-8 * b.values[1] and b.values[4] > b.values[3] * 1.01


def test_input_file_is_not_overwritten(tmp_path):
    p = mhw.save_mesh(tmp_path / "a.obj", mhw.shapes.icosphere(1))
    before = p.read_bytes()
    with pytest.raises(mhw.errors.MeshIOError):
        mhw.save_mesh(p, mhw.shapes.icosphere(2), overwrite=False)
    assert p.read_bytes() == before
    assert os.listdir(tmp_path) == ["a.obj"]
