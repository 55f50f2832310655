"""mhw.Mesh: validation (with hypothesis) and pyvista conversion."""

import numpy as np
import pytest
import pyvista as pv
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import mhw

TRI_V = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]
TRI_F = [[0, 1, 2], [1, 3, 2]]


def test_valid_mesh_is_read_only_float64_int64():
    m = mhw.Mesh(TRI_V, TRI_F)
    assert m.vertices.dtype == np.float64 and m.faces.dtype == np.int64
    assert (m.n_vertices, m.n_faces, m.dim) == (4, 2, 2)
    with pytest.raises(ValueError, match="read-only"):
        m.vertices[0, 0] = 5.0
    assert m.edges.tolist() == [[0, 1], [0, 2], [1, 2], [1, 3], [2, 3]]


def test_planar_vertices_get_z_zero_and_polylines_and_points():
    c = mhw.Mesh([[0, 0], [1, 0], [1, 1]], [[0, 1], [1, 2], [2, 0]])
    assert c.vertices.shape == (3, 3) and c.is_polyline and c.dim == 1
    p = mhw.Mesh(np.random.default_rng(0).normal(size=(10, 3)))
    assert p.is_point_cloud and p.n_faces == 0


@pytest.mark.parametrize(
    "vertices, faces, words",
    [
        (np.zeros((0, 3)), None, "no vertices"),
        ([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], "NaN"),
        ([[0, 0, np.inf], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], "infinite"),
        (np.zeros((3, 4)), [[0, 1, 2]], "shape"),
        (np.zeros(9), [[0, 1, 2]], "shape"),
        (np.array([["a", "b", "c"]] * 3), [[0, 1, 2]], "real numbers"),
        (np.zeros((3, 3), dtype=complex), [[0, 1, 2]], "real numbers"),
        (np.zeros((3, 3)), [[0, 1, 3]], "only 3 vertices"),
        (np.zeros((3, 3)), [[0, -1, 2]], "negative"),
        (np.zeros((3, 3)), [[0.0, 1.0, 2.0]], "integer"),
        (np.zeros((3, 3)), [[0, 1, 2, 0]], "triangulate"),
        (np.zeros((3, 3)), [[0, 1], [1]], "could not be read"),
    ],
)
def test_construction_rejects_what_is_not_a_mesh(vertices, faces, words):
    with pytest.raises(mhw.errors.MeshError, match=words) as err:
        mhw.Mesh(vertices, faces)
    assert isinstance(err.value, mhw.MhwError) and isinstance(err.value, ValueError)


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 30),
    faces=hnp.arrays(np.int64, st.tuples(st.integers(0, 20), st.sampled_from([2, 3])),
                     elements=st.integers(-5, 40)),
    coords=st.floats(allow_nan=True, allow_infinity=True, width=64),
)
def test_constructor_either_accepts_valid_input_or_raises_mesh_error(n, faces, coords):
    v = np.full((n, 3), coords)
    try:
        m = mhw.Mesh(v, faces)
    except mhw.errors.MeshError:
        valid = np.isfinite(coords) and (faces.size == 0 or (faces.min() >= 0 and faces.max() < n))
        assert not valid
        return
    assert np.isfinite(coords)
    assert m.faces.size == 0 or m.faces.max() < n
    diag = mhw.diagnose(m)  # any valid mesh can be diagnosed
    assert diag.n_vertices == n


def test_content_hash_depends_on_arrays_only():
    a = mhw.Mesh(TRI_V, TRI_F)
    b = mhw.Mesh(np.array(TRI_V, dtype=np.float32), np.array(TRI_F, dtype=np.int32))
    c = mhw.Mesh(np.array(TRI_V) + [0, 0, 1e-12], TRI_F)
    assert a.content_hash() == b.content_hash() != c.content_hash()


def test_pyvista_round_trip_and_quads_are_triangulated():
    m = mhw.shapes.torus(n_major=12, n_minor=8)
    back = mhw.mesh.from_pyvista(m.to_pyvista())
    assert np.array_equal(back.vertices, m.vertices) and np.array_equal(back.faces, m.faces)
    quad = pv.Plane(i_resolution=3, j_resolution=2)  # 6 quads
    mq = mhw.Mesh.from_pyvista(quad)
    assert mq.n_faces == 12 and mq.dim == 2
    area = sum(0.5 * np.linalg.norm(np.cross(*(mq.vertices[f[1:]] - mq.vertices[f[0]])))
               for f in mq.faces)
    assert area == pytest.approx(1.0)


def test_pyvista_lines_become_a_polyline():
    c = mhw.shapes.circle(20)
    back = mhw.mesh.from_pyvista(c.to_pyvista())
    assert back.is_polyline and back.n_faces == 20
    spline = pv.lines_from_points(np.random.default_rng(1).normal(size=(7, 3)))
    assert mhw.mesh.from_pyvista(spline).n_faces == 6


def test_from_pyvista_rejects_other_objects():
    with pytest.raises(mhw.errors.MeshError):
        mhw.mesh.from_pyvista(np.zeros((3, 3)))
