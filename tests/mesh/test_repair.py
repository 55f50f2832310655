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
    back = mhw.mesh.to_input_vertices(np.arange(4.0), index_map, len(v))
    assert np.isnan(back[[0, 5]]).all() and back[1:5].tolist() == [0, 1, 2, 3]


def test_clean_bunny_gets_an_eigenbasis_indexed_back(load):
    bunny = load("stanford-bunny.obj")
    with pytest.raises(mhw.errors.OperatorError, match="clean_mesh"):
        mhw.laplace_beltrami(bunny)
    clean, index_map = mhw.clean_mesh(bunny)
    assert clean.n_vertices == bunny.n_vertices - 1113
    assert np.array_equal(bunny.vertices[index_map], clean.vertices)


def test_split_nonmanifold_makes_the_beetle_edge_manifold(load):
    beetle = load("beetle.obj")
    clean, index_map = mhw.clean_mesh(beetle, split_nonmanifold=True)
    assert mhw.diagnose(clean).nonmanifold_edges.size == 0
    assert np.array_equal(beetle.vertices[index_map], clean.vertices)


# -- where mhw keeps its own code beside libigl's ------------------------------------------


def test_libigl_boundary_loops_drop_edges_at_a_pinch_so_mhw_counts_pieces(load):
    # a bow tie: two triangles sharing one vertex, whose boundary is one piece of six edges
    import igl

    bow = mhw.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], [[0, 1, 2], [0, 3, 4]])
    loops = igl.boundary_loop_all(bow.faces)
    assert sum(len(loop) for loop in loops) < 6  # libigl's walk loses the pinch vertex's second pass
    assert mhw.diagnose(bow).n_boundary_loops == 1 and mhw.diagnose(bow).n_boundary_edges == 6
    for name in ("teapot.obj", "beetle.obj"):  # the shared meshes with pinched boundaries
        m = load(name)
        walked = {tuple(sorted((a, b))) for loop in igl.boundary_loop_all(m.faces)
                  for a, b in zip(loop, loop[1:] + loop[:1], strict=True)}
        true = {tuple(e) for e in igl.boundary_facets(m.faces)[0].tolist()}
        true = {tuple(sorted(e)) for e in true}
        assert walked != true  # libigl's loops are not the boundary: edges dropped or invented
        assert mhw.diagnose(m).n_boundary_edges == len(true)


def test_libigl_resolve_duplicated_faces_would_punch_a_hole_so_clean_mesh_keeps_one_copy():
    import igl

    doubled = mhw.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], [[0, 1, 2], [0, 2, 1], [1, 3, 2]])
    assert len(igl.resolve_duplicated_faces(doubled.faces)[0]) == 1  # both copies gone
    clean, index_map = mhw.clean_mesh(doubled)
    assert clean.n_faces == 2 and index_map.tolist() == [0, 1, 2, 3]
    assert clean.faces[0].tolist() == [0, 1, 2]  # the first copy, in the file's orientation


def test_duplicate_faces_are_found_beyond_two_million_vertices():
    # the old key sort·n² overflowed int64 above about 2M vertices; libigl's unique_simplices does not
    n = 3_000_000
    v = np.zeros((n, 3))
    v[:, 0] = np.arange(n)
    v[-3:] = [[0, 1, 0], [1, 1, 0], [0, 2, 0]]
    faces = np.array([[n - 3, n - 2, n - 1], [n - 1, n - 3, n - 2], [0, 1, n - 3]])
    d = mhw.diagnose(mhw.Mesh(v, faces))
    assert d.duplicate_faces.tolist() == [0, 1]


def test_edge_counts_agree_with_a_plain_count(load):
    # libigl's unique edge map against a count by a dictionary, on a mesh with every kind of edge
    from collections import Counter

    m = load("beetle.obj")
    count = Counter(tuple(sorted(e)) for f in m.faces.tolist() for e in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])))
    d = mhw.diagnose(m)
    assert d.n_boundary_edges == sum(1 for c in count.values() if c == 1)
    assert sorted(map(tuple, d.nonmanifold_edges.tolist())) == sorted(e for e, c in count.items() if c > 2)


def test_libigl_is_edge_manifold_flags_the_wrong_edges_so_mhw_counts_faces_per_edge():
    import igl

    fan = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])  # three faces on the edge (0, 1)
    manifold, _, edges, _, flags = igl.is_edge_manifold(fan)
    assert not manifold
    flagged = {tuple(sorted(e)) for e in edges[np.asarray(flags, dtype=bool)].tolist()}
    assert (0, 1) not in flagged and len(flagged) == 6  # every edge but the non-manifold one
    m = mhw.Mesh(np.random.default_rng(0).normal(size=(5, 3)), fan)
    assert mhw.diagnose(m).nonmanifold_edges.tolist() == [[0, 1]]


def test_largest_component_keeps_the_biggest_piece_and_maps_back(load):
    import igl

    teapot = load("teapot.obj")  # four open patches
    clean, clean_map = mhw.clean_mesh(teapot)
    part, keep = mhw.mesh.largest_component(clean)
    labels = np.asarray(igl.vertex_components(clean.faces))
    faces_per = np.bincount(labels[clean.faces[:, 0]])
    assert part.n_faces == faces_per.max()
    assert mhw.mesh.repair.vertex_components(part)[0] == 1
    np.testing.assert_array_equal(part.vertices, teapot.vertices[clean_map[keep]])
    pair = mhw.apps.poses.shape_pairs(part, poses=1, kinds=("same",))[0]  # the remedy the poses name works
    assert pair.target.n_vertices == part.n_vertices
    with pytest.raises(mhw.errors.MeshError, match="largest_component"):
        mhw.apps.poses.arap_pose(teapot)
