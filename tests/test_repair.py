"""diagnose and clean_mesh, on constructed cases and against the shared meshes' README table."""

import numpy as np
import pytest

import mhw

SQUARE_V = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]


def test_clean_closed_mesh_has_no_problems():
    d = mhw.diagnose(mhw.shapes.icosphere(2))
    assert d.ok and d.is_closed and d.is_manifold and d.n_components == 1
    assert "no problems" in str(d)


def test_unreferenced_degenerate_and_duplicate_faces_are_reported():
    v = SQUARE_V + [[5, 5, 5], [2, 0, 0]]
    f = [[0, 1, 2], [0, 2, 3], [0, 2, 3], [1, 1, 2], [0, 1, 5]]  # dup, repeated, zero area
    d = mhw.diagnose(mhw.Mesh(v, f))
    assert d.unreferenced_vertices.tolist() == [4]
    assert sorted(d.degenerate_faces.tolist()) == [3, 4]
    assert sorted(d.duplicate_faces.tolist()) == [1, 2]
    assert not d.ok and any("clean_mesh" in p for p in d.problems)


def test_nonmanifold_edge_components_and_boundary_loops():
    # three triangles on edge (0, 1): a non-manifold edge
    v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]]
    d = mhw.diagnose(mhw.Mesh(v, [[0, 1, 2], [1, 0, 3], [0, 1, 4]]))
    assert d.nonmanifold_edges.tolist() == [[0, 1]]
    assert not d.is_manifold
    two = mhw.Mesh(np.vstack([SQUARE_V, np.array(SQUARE_V) + 3]),
                   [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    d2 = mhw.diagnose(two)
    assert d2.n_components == 2 and d2.n_boundary_loops == 2 and d2.n_boundary_edges == 8


def test_inconsistent_orientation_is_noted():
    d = mhw.diagnose(mhw.Mesh(SQUARE_V, [[0, 1, 2], [0, 3, 2]]))
    assert d.inconsistently_oriented_edges == 1


def test_polyline_diagnosis():
    open_curve = mhw.Mesh([[0, 0], [1, 0], [2, 0], [3, 0]], [[0, 1], [1, 2], [2, 3]])
    d = mhw.diagnose(open_curve)
    assert d.n_boundary_edges == 2 and d.n_components == 1
    assert mhw.diagnose(mhw.shapes.circle(10)).n_boundary_edges == 0


# Counts from ../shared/meshes/README.md (read there with libigl; independent of mhw).
# Boundary loops are left out of the comparison for meshes with pinched boundary
# vertices, where libigl's boundary_loop_all reports loops of length 1.
README = {
    "alligator.obj": (1, 1, True),
    "cheburashka.obj": (1, 0, True),
    "cow.obj": (1, 0, True),
    "fandisk.obj": (1, 0, True),
    "homer.obj": (1, 0, True),
    "rocker-arm.obj": (1, 0, True),
    "spot.obj": (1, 0, True),
    "stanford-bunny.obj": (1114, 5, True),
    "suzanne.obj": (3, 4, False),
    "woody.obj": (1, 1, True),
    "beetle.obj": (2, None, False),
    "teapot.obj": (4, None, True),
}


@pytest.mark.parametrize("name", sorted(README))
def test_diagnosis_matches_the_mesh_readme(load, name):
    components, loops, edge_manifold = README[name]
    d = mhw.diagnose(load(name))
    # the README counts unreferenced vertices as components of their own
    assert d.n_components + d.unreferenced_vertices.size == components
    if loops is not None:
        assert d.n_boundary_loops == loops
    assert (d.nonmanifold_edges.size == 0) == edge_manifold


def test_clean_mesh_removes_and_maps_back():
    v = [[9, 9, 9]] + SQUARE_V + [[2, 0, 0]]
    f = [[1, 2, 3], [1, 3, 4], [1, 3, 4], [2, 2, 3], [1, 2, 5]]
    clean, index_map = mhw.clean_mesh(mhw.Mesh(v, f))
    assert clean.n_faces == 2 and clean.n_vertices == 4
    assert index_map.tolist() == [1, 2, 3, 4]
    assert np.array_equal(clean.vertices, np.asarray(v, float)[index_map])
    assert mhw.diagnose(clean).ok
    back = mhw.to_input_vertices(np.arange(4.0), index_map, len(v))
    assert np.isnan(back[[0, 5]]).all() and back[1:5].tolist() == [0, 1, 2, 3]


def test_clean_bunny_gets_an_eigenbasis_indexed_back(load):
    bunny = load("stanford-bunny.obj")
    with pytest.raises(mhw.OperatorError, match="clean_mesh"):
        mhw.laplace_beltrami(bunny)
    clean, index_map = mhw.clean_mesh(bunny)
    assert clean.n_vertices == bunny.n_vertices - 1113
    assert np.array_equal(bunny.vertices[index_map], clean.vertices)


def test_split_nonmanifold_makes_the_beetle_edge_manifold(load):
    beetle = load("beetle.obj")
    clean, index_map = mhw.clean_mesh(beetle, split_nonmanifold=True)
    assert mhw.diagnose(clean).nonmanifold_edges.size == 0
    assert np.array_equal(beetle.vertices[index_map], clean.vertices)
