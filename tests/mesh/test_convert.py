"""The meshes people hold (pyvista, trimesh, meshio, (V, F)) taken where a mesh is taken, as from a file."""

import re

import numpy as np
import pytest
from conftest import mesh_path

import mhw
from mhw.mesh import as_mesh


def _same_surface(a: mhw.Mesh, b: mhw.Mesh) -> np.ndarray:
    """The map from a's vertices to b's (same positions, checked), and b's faces equal a's under it."""
    from scipy.spatial import cKDTree

    d, idx = cKDTree(b.vertices).query(a.vertices)
    assert d.max() == 0.0 and np.unique(idx).size == a.n_vertices == b.n_vertices
    faces = np.sort(idx[a.faces], axis=1)
    assert np.array_equal(faces[np.lexsort(faces.T[::-1])], np.sort(b.faces, axis=1)[np.lexsort(np.sort(
        b.faces, axis=1).T[::-1])])
    return idx


def test_a_pair_and_the_mesh_itself():
    m = mhw.shapes.icosphere(1)
    assert as_mesh(m) is m
    got = as_mesh((m.vertices, m.faces))
    assert np.array_equal(got.vertices, m.vertices) and np.array_equal(got.faces, m.faces)
    assert as_mesh([m.vertices.tolist(), m.faces.tolist()]).n_faces == m.n_faces
    assert as_mesh((m.vertices, None)).is_point_cloud


def test_pyvista_polydata_and_unstructured_grid_keep_the_numbering():
    import pyvista as pv

    m = mhw.shapes.torus(n_major=12, n_minor=8)
    poly = m.to_pyvista()
    for data in (poly, poly.cast_to_unstructured_grid()):
        got = as_mesh(data)
        assert np.array_equal(got.vertices, m.vertices) and np.array_equal(got.faces, m.faces)
    quads = pv.Plane(i_resolution=3, j_resolution=2).cast_to_unstructured_grid()
    got = as_mesh(quads)
    assert got.n_faces == 12 and got.n_vertices == 12
    lines = mhw.shapes.circle(20).to_pyvista().cast_to_unstructured_grid()
    assert as_mesh(lines).is_polyline and as_mesh(lines).n_faces == 20


def test_a_triangle_soup_from_vtk_is_welded_at_equal_positions():
    """VTK's OBJ reader gives each triangle its own corners where the file has texture coordinates."""
    import pyvista as pv

    data = pv.read(mesh_path("spot.obj"))
    from_file = mhw.load_mesh(mesh_path("spot.obj"))
    assert data.n_points == 3 * data.n_cells  # the soup
    _same_surface(from_file, as_mesh(data))


def test_a_volume_only_grid_is_refused_with_the_way_to_its_surface():
    import pyvista as pv

    grid = pv.ImageData(dimensions=(3, 3, 3)).cast_to_unstructured_grid()  # VTK's voxels
    with pytest.raises(mhw.errors.MeshError, match=r"only volume cells \(8 voxel\).*extract_surface"):
        as_mesh(grid)
    pixels = pv.ImageData(dimensions=(3, 3, 1)).cast_to_unstructured_grid()  # VTK's pixels: quads
    got = as_mesh(pixels)
    area = 0.5 * np.linalg.norm(np.cross(*(got.vertices[got.faces[:, i]] - got.vertices[got.faces[:, 0]]
                                           for i in (1, 2))), axis=1)
    assert got.n_faces == 8 and area.sum() == pytest.approx(4.0)  # no bow ties from the pixels' order


def test_meshio_and_trimesh():
    import meshio

    m = mhw.shapes.icosphere(2)
    got = as_mesh(meshio.Mesh(m.vertices, [("triangle", m.faces), ("vertex", np.arange(3)[:, None])]))
    assert np.array_equal(got.vertices, m.vertices) and np.array_equal(got.faces, m.faces)
    quads = meshio.Mesh(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float), [("quad", [[0, 1, 2, 3]])])
    assert as_mesh(quads).n_faces == 2 and np.array_equal(as_mesh(quads).vertices[:, 2], np.zeros(4))
    trimesh = pytest.importorskip("trimesh")
    got = as_mesh(trimesh.Trimesh(m.vertices, m.faces, process=False))
    assert np.array_equal(got.vertices, m.vertices) and np.array_equal(got.faces, m.faces)
    assert as_mesh(trimesh.PointCloud(m.vertices)).is_point_cloud


def test_the_checks_of_a_file_with_the_object_named():
    import meshio
    import pyvista as pv

    v = mhw.shapes.icosphere(1).vertices.copy()
    f = mhw.shapes.icosphere(1).faces
    v[4] = np.nan
    nan = r"vertices have NaN or infinite coordinates \(first: vertex 4\)"
    with pytest.raises(mhw.errors.MeshError, match="the \\(vertices, faces\\) pair: 1 " + nan):
        as_mesh((v, f))
    with pytest.raises(mhw.errors.MeshError, match="the meshio.Mesh: 1 " + nan):
        as_mesh(meshio.Mesh(v, [("triangle", f)]))
    with pytest.raises(mhw.errors.MeshError, match=r"the meshio\.Mesh: faces refer to vertex 99"):
        as_mesh(meshio.Mesh(v[:4], [("triangle", [[0, 1, 99]])]))
    with pytest.raises(mhw.errors.MeshError, match="pyvista"):
        as_mesh(pv.PolyData())


@pytest.mark.parametrize("obj, words", [
    ("spot.obj", "read the file with mhw.load_mesh(path) first"),
    (np.zeros((4, 3)), "pass (vertices, faces), or mhw.Mesh(vertices)"),
    (3.5, "got float"),
    ([[0, 0, 0], [1, 0, 0]], "got list"),
])
def test_what_is_not_a_mesh_is_named(obj, words):
    with pytest.raises(mhw.errors.InputTypeError, match=re.escape(words)) as err:
        mhw.spectrum(obj, 5)
    assert "mhw.spectrum expects a mesh: an mhw.Mesh, a pyvista PolyData" in str(err.value)


def test_spectrum_of_a_pyvista_read_equals_the_spectrum_of_the_file():
    import pyvista as pv

    path = mesh_path("spot.obj")
    from_file = mhw.spectrum(mhw.load_mesh(path), 60)
    held = mhw.spectrum(pv.read(path), 60)
    np.testing.assert_allclose(held.values, from_file.values, rtol=1e-9, atol=1e-9)
    idx = _same_surface(mhw.load_mesh(path), as_mesh(pv.read(path)))
    # eigenvectors of simple eigenvalues agree up to sign, vertex by vertex
    simple = np.flatnonzero(np.diff(from_file.values[:-1]) > 1e-6 * from_file.values[-1]) + 1
    a, b = from_file.vectors[:, simple], held.vectors[idx][:, simple]
    np.testing.assert_allclose(np.abs(np.sum(a * b * from_file.mass[:, None], axis=0)), 1.0, atol=1e-6)


def test_the_pipelines_take_a_pair_and_a_trimesh_as_the_file():
    path = mesh_path("woody.obj")
    mesh = mhw.load_mesh(path)
    from_file = mhw.decompose(path, [10.0, 40.0], k=40)
    pair = mhw.decompose((mesh.vertices, mesh.faces), [10.0, 40.0], k=40)
    np.testing.assert_allclose(pair.dwt.details, from_file.dwt.details, rtol=0, atol=1e-12)
    trimesh = pytest.importorskip("trimesh")
    held = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    a, b = mhw.keypoints(path, k=40), mhw.keypoints(held, k=40)
    assert a.features.as_set() == b.features.as_set()
    np.testing.assert_array_equal(a.features.strength, b.features.strength)


def test_view_and_plot_take_a_pyvista_mesh():
    import pyvista as pv

    sphere = pv.Sphere(theta_resolution=12, phi_resolution=12)
    p = mhw.plot.scalar_field(sphere, np.asarray(sphere.points)[:, 2], off_screen=True)
    assert p.renderer.actors
    p.close()
    p = mhw.plot.mesh_row([sphere, (np.asarray(sphere.points), np.asarray(sphere.faces).reshape(-1, 4)[:, 1:])],
                          off_screen=True)
    p.close()
    v = mhw.view(sphere, show=False, off_screen=True, k=20, window_size=(200, 150))
    assert v.mesh.n_vertices == sphere.n_points
    v.plotter.close()
