"""Reading and writing meshes: round trips, bad files, atomic writes."""

import os

import numpy as np
import pytest

import mhw
from mhw.mesh import io as mio


@pytest.mark.parametrize("suffix", [".obj", ".off", ".ply", ".stl", ".vtp", ".vtk"])
def test_round_trip(tmp_path, suffix):
    m = mhw.shapes.icosphere(1)
    path = mhw.save_mesh(tmp_path / f"s{suffix}", m)
    back = mhw.load_mesh(path)
    assert back.n_vertices == m.n_vertices and back.n_faces == m.n_faces
    # same surface: every loaded vertex is one of the written ones (STL may reorder)
    d = np.linalg.norm(back.vertices[:, None] - m.vertices[None], axis=2).min(axis=1)
    assert d.max() < 1e-5
    assert not list(tmp_path.glob(".*tmp*")), "no temporary file is left behind"


@pytest.mark.parametrize("suffix", [".vtp", ".obj"])
def test_polyline_round_trip(tmp_path, suffix):
    c = mhw.shapes.circle(30)
    back = mhw.load_mesh(mhw.save_mesh(tmp_path / f"c{suffix}", c))
    assert back.is_polyline and back.n_faces == 30
    assert np.allclose(back.vertices, c.vertices) and np.array_equal(back.faces, c.faces)


def test_polylines_and_point_clouds_refused_where_the_format_cannot_hold_them(tmp_path):
    with pytest.raises(mhw.errors.MeshIOError, match="vtp"):
        mhw.save_mesh(tmp_path / "c.off", mhw.shapes.circle(30))
    with pytest.raises(mhw.errors.MeshIOError, match="vtp"):
        mhw.save_mesh(tmp_path / "p.obj", mhw.Mesh(np.eye(3)))


def test_obj_polygons_are_triangulated(tmp_path):
    p = tmp_path / "quad.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nf 1 2 3 4\nf 2 5 6 3\n")
    m = mhw.load_mesh(p)
    assert m.n_faces == 4 and m.dim == 2


@pytest.mark.parametrize(
    "name, content, words",
    [
        ("empty.obj", b"", "empty"),
        ("garbage.obj", bytes(range(256)) * 8, "no vertices"),
        ("truncated.off", b"OFF\n10 5 0\n0 0 0\n1 0 0\n", "truncated"),
        ("text.ply", b"hello world\n", "not a readable PLY"),
        ("mesh.xyz", b"1 2 3\n", "unsupported"),
    ],
)
def test_bad_files_give_mesh_io_error(tmp_path, name, content, words):
    p = tmp_path / name
    p.write_bytes(content)
    with pytest.raises(mhw.errors.MeshIOError, match=words):
        mhw.load_mesh(p)


def test_missing_file(tmp_path):
    with pytest.raises(mhw.errors.MeshIOError, match="no such file"):
        mhw.load_mesh(tmp_path / "nothing.obj")


def test_face_index_past_the_vertices_is_a_mesh_error(tmp_path):
    p = tmp_path / "bad.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    with pytest.raises(mhw.MhwError):
        mhw.load_mesh(p)


def test_save_is_atomic_when_the_writer_fails(tmp_path, monkeypatch):
    target = tmp_path / "keep.obj"
    target.write_text("precious")

    def broken_writer(path, v, f):
        with open(path, "w") as fh:
            fh.write("v 0 0")  # half a file, then the crash
        raise RuntimeError("disk went away")

    import igl

    target = tmp_path / "keep.wrl"  # WRL is written by libigl (OBJ, OFF, PLY and STL by mhw)
    target.write_text("precious")
    monkeypatch.setattr(igl, "write_triangle_mesh", broken_writer)
    with pytest.raises(mhw.errors.MeshIOError, match="disk went away"):
        mhw.save_mesh(target, mhw.shapes.icosphere(0), overwrite=True)
    assert target.read_text() == "precious"
    assert sorted(os.listdir(tmp_path)) == ["keep.obj", "keep.wrl"]


def test_overwrite_false_protects_existing_files(tmp_path):
    target = tmp_path / "a.off"
    target.write_text("precious")
    with pytest.raises(mhw.errors.MeshIOError, match="exists"):
        mhw.save_mesh(target, mhw.shapes.icosphere(0), overwrite=False)
    assert target.read_text() == "precious"


def test_every_writer_keeps_an_existing_file_unless_told(tmp_path):
    """One rule for mhw's writers, as for the command line's --force: an existing file is replaced
    only with overwrite=True."""
    import pyvista as pv

    mesh = mhw.shapes.icosphere(1)
    feats = mhw.detect_features(mhw.spectrum(mesh, 20, cache=False), mesh, [2.0, 4.0])
    p = pv.Plotter(off_screen=True)
    p.add_mesh(pv.Sphere())
    writers = {"a.obj": lambda path, **kw: mhw.save_mesh(path, mesh, **kw),
               "f.csv": lambda path, **kw: feats.to_csv(path, **kw),
               "s.png": lambda path, **kw: mhw.plot.screenshot(p, path, **kw)}
    for name, write in writers.items():
        target = tmp_path / name
        target.write_text("precious")
        with pytest.raises(mhw.MhwError, match="exists"):
            write(target)
        assert target.read_text() == "precious"
        write(target, overwrite=True)
        assert target.read_bytes() != b"precious"


def test_formats_listed():
    assert {".obj", ".off", ".ply", ".stl"} <= set(mio.MESH_FORMATS)


def _canonical(faces):
    """Each triangle rotated to start at its smallest index (keeps orientation), rows sorted."""
    f = np.asarray(faces)
    r = np.argmin(f, axis=1)
    rolled = np.stack([np.roll(row, -k) for row, k in zip(f, r, strict=True)])
    return rolled[np.lexsort(rolled.T[::-1])]


@pytest.mark.parametrize("text", [True, False], ids=["ascii", "binary"])
def test_ply_triangle_strips_load_with_their_triangles(tmp_path, text):
    """A range-scan style PLY: a grid stored as one strip per row, rows joined by -1."""
    from plyfile import PlyData, PlyElement

    rows, cols = 5, 7
    idx = np.arange(rows * cols).reshape(rows, cols)
    xy = np.stack(np.meshgrid(np.arange(cols), np.arange(rows)), axis=-1).reshape(-1, 2)
    expected = []  # written out by hand, with the orientation of the strip's first triangle
    strip = []
    for r in range(rows - 1):
        for j in range(cols - 1):
            expected += [(idx[r, j], idx[r + 1, j], idx[r, j + 1]),
                         (idx[r, j + 1], idx[r + 1, j], idx[r + 1, j + 1])]
        strip += [int(i) for pair in zip(idx[r], idx[r + 1], strict=True) for i in pair] + [-1]
    vertex = np.array([(x, y, 0.0) for x, y in xy], dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    strips = np.empty(1, dtype=[("vertex_indices", "O")])
    strips["vertex_indices"][0] = np.array(strip[:-1], dtype=np.int32)
    path = tmp_path / "scan.ply"
    PlyData([PlyElement.describe(vertex, "vertex"),
             PlyElement.describe(strips, "tristrips", len_types={"vertex_indices": "i4"},
                                 val_types={"vertex_indices": "i4"})], text=text).write(str(path))
    mesh = mhw.load_mesh(path)
    assert mesh.dim == 2 and mesh.n_faces == 2 * (rows - 1) * (cols - 1)
    np.testing.assert_array_equal(_canonical(mesh.faces), _canonical(expected))
    normals = np.cross(*(mesh.vertices[mesh.faces[:, i]] - mesh.vertices[mesh.faces[:, 0]] for i in (1, 2)))
    assert (normals[:, 2] < 0).all() or (normals[:, 2] > 0).all()  # one orientation throughout
    assert mhw.diagnose(mesh).n_components == 1


def test_ply_face_elements_mhw_cannot_decode_are_an_error(tmp_path):
    path = tmp_path / "grid.ply"
    path.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                    "property float z\nelement range_grid 1\nproperty list uchar int vertex_indices\n"
                    "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    with pytest.raises(mhw.errors.MeshIOError, match="range_grid"):
        mhw.load_mesh(path)


@pytest.mark.parametrize("value", ["NaN", "nan", "1e999", "-1e999", "inf"])
@pytest.mark.parametrize("suffix", [".obj", ".off", ".ply"])
def test_a_nan_or_infinite_coordinate_is_named_in_every_format(tmp_path, suffix, value):
    """libigl's OBJ reader refuses such a vertex; the message must still say what is wrong (as OFF, PLY)."""
    sphere = mhw.shapes.icosphere(1)
    path = mhw.save_mesh(tmp_path / f"s{suffix}", sphere)
    if suffix == ".obj":
        lines = path.read_text().splitlines()
        at = [i for i, line in enumerate(lines) if line.startswith("v ")][2]
        lines[at] = f"v {value} 0 1"
        path.write_text("\n".join(lines) + "\n")
    elif suffix == ".off":
        lines = path.read_text().splitlines()
        lines[2 + 2] = f"{value} 0 1"
        path.write_text("\n".join(lines) + "\n")
    else:
        v = sphere.vertices.copy()
        header = (f"ply\nformat ascii 1.0\nelement vertex {len(v)}\nproperty double x\nproperty double y\n"
                  f"property double z\nelement face {len(sphere.faces)}\nproperty list uchar int vertex_indices\n"
                  "end_header\n")
        rows = [f"{x!r} {y!r} {z!r}" for x, y, z in v.tolist()]
        rows[2] = f"{value} 0 1"
        path.write_text(header + "\n".join(rows) + "\n"
                        + "\n".join(f"3 {a} {b} {c}" for a, b, c in sphere.faces.tolist()) + "\n")
    with pytest.raises(mhw.errors.MeshError,
                       match=r"1 vertices have NaN or infinite coordinates \(first: vertex 2\)"):
        mhw.load_mesh(path)


def test_writers_name_a_missing_folder_a_folder_and_a_wrong_suffix(tmp_path):
    """Found by a newcomer: raw FileNotFoundError / IsADirectoryError naming a temporary file, before."""
    import pyvista as pv

    mesh = mhw.shapes.icosphere(1)
    p = pv.Plotter(off_screen=True)
    p.add_mesh(pv.Sphere())
    for suffix, write in ((".obj", lambda path, **kw: mhw.save_mesh(path, mesh, **kw)),
                          (".png", lambda path, **kw: mhw.plot.screenshot(p, path, **kw))):
        (tmp_path / f"adir{suffix}").mkdir()
        with pytest.raises(mhw.InputError, match="does not exist; create it"):
            write(tmp_path / "nope" / f"x{suffix}")
        with pytest.raises(mhw.InputError, match="is a folder"):
            write(tmp_path / f"adir{suffix}", overwrite=True)
    with pytest.raises(mhw.InputError, match="ending in one of them"):
        mhw.plot.screenshot(p, tmp_path / "s.txt")
    with pytest.raises(mhw.errors.InputTypeError, match="plotter first"):
        mhw.plot.screenshot(str(tmp_path / "s.png"), p)
    with pytest.raises(mhw.errors.InputTypeError, match="string such as 'spot'"):
        mhw.data.load(None)
    assert sorted(os.listdir(tmp_path)) == ["adir.obj", "adir.png"]  # nothing left behind


def _random_mesh(seed: int = 0) -> mhw.Mesh:
    """An icosphere whose coordinates use every bit of float64 (no short decimal form)."""
    s = mhw.shapes.icosphere(2)
    rng = np.random.default_rng(seed)
    return mhw.Mesh(s.vertices * (1 + 0.1 * rng.random((s.n_vertices, 1))) + 1e-3 * rng.random(3), s.faces)


@pytest.mark.parametrize("suffix", [".obj", ".off", ".ply", ".vtp", ".vtk", ".vtu"])
def test_meshes_are_written_without_loss(tmp_path, suffix):
    """Every coordinate comes back bit for bit, read by a reader that is not mhw's."""
    m = _random_mesh()
    path = mhw.save_mesh(tmp_path / f"m{suffix}", m)
    if suffix in (".obj", ".off"):
        import igl

        v, f = igl.read_triangle_mesh(str(path))
    elif suffix == ".ply":
        from plyfile import PlyData

        ply = PlyData.read(str(path))
        assert ply.text is False  # binary
        v = np.column_stack([ply["vertex"][c] for c in "xyz"])
        f = np.vstack(ply["face"]["vertex_indices"])
    else:
        import meshio
        import pyvista as pv

        data = pv.read(path) if suffix != ".vtu" else None
        if data is None:
            got = meshio.read(str(path))
            v, f = got.points, got.cells_dict["triangle"]
        else:
            v, f = np.asarray(data.points), np.asarray(data.faces).reshape(-1, 4)[:, 1:]
    assert np.array_equal(v, m.vertices) and np.array_equal(f, m.faces)


def test_stl_names_mhw_and_carries_true_facet_normals(tmp_path):
    m = _random_mesh()
    path = mhw.save_mesh(tmp_path / "m.stl", m)
    raw = path.read_bytes()
    assert raw[:80].startswith(f"binary STL written by mhw {mhw.__version__}".encode())
    assert str(tmp_path) not in raw[:80].decode(errors="replace")  # no temporary file's name
    rows = np.frombuffer(raw[84:], dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    assert len(rows) == m.n_faces == int(np.frombuffer(raw[80:84], "<u4")[0])
    a, b, c = (m.vertices[m.faces[:, i]] for i in range(3))
    expected = np.cross(b - a, c - a)  # the right-hand rule, computed here in float64
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    np.testing.assert_allclose(rows["n"], expected, atol=1e-6)
    np.testing.assert_allclose(rows["v"], m.vertices[m.faces], rtol=1e-7)  # float32, as STL stores
    import pyvista as pv

    np.testing.assert_allclose(pv.read(path).compute_normals(cell_normals=True, point_normals=False)
                               .cell_data["Normals"], expected, atol=1e-5)


def test_an_unknown_suffix_names_the_formats(tmp_path):
    p = tmp_path / "mesh.xyz"
    p.write_text("1 2 3\n")
    with pytest.raises(mhw.errors.MeshIOError) as err:
        mhw.load_mesh(p)
    for suffix in mio.READ_FORMATS:
        assert suffix in str(err.value)
    assert {".msh", ".vtu", ".xdmf", ".med"} <= set(mio.READ_FORMATS)
    with pytest.raises(mhw.errors.MeshIOError) as err:
        mhw.save_mesh(tmp_path / "out.msh", mhw.shapes.icosphere(0))
    assert "mhw writes" in str(err.value) and all(s in str(err.value) for s in mio.MESH_FORMATS)


def _gmsh_surface(tmp_path, name="surface.msh", file_format="gmsh22"):
    """A gmsh file written by meshio: the triangles of a surface, and in gmsh 2.2 some lines beside
    them (the curves a mesher keeps)."""
    import meshio

    m = _random_mesh(1)
    path = tmp_path / name
    if file_format == "gmsh22":
        data = meshio.Mesh(m.vertices, [("triangle", m.faces), ("line", m.faces[:5, :2])])
    else:  # gmsh 4.1: every node and triangle on surface entity 1
        tags = np.column_stack([np.full(m.n_vertices, 2), np.ones(m.n_vertices, dtype=int)])
        data = meshio.Mesh(m.vertices, [("triangle", m.faces)], point_data={"gmsh:dim_tags": tags},
                           cell_data={"gmsh:geometrical": [np.ones(m.n_faces, dtype=int)],
                                      "gmsh:physical": [np.ones(m.n_faces, dtype=int)]})
    meshio.write(str(path), data, file_format=file_format, binary=False)
    return m, path


@pytest.mark.parametrize("file_format", ["gmsh22", "gmsh"])
def test_a_gmsh_surface_loads_through_meshio(tmp_path, file_format):
    m, path = _gmsh_surface(tmp_path, file_format=file_format)
    back = mhw.load_mesh(path)
    assert back.dim == 2 and np.array_equal(back.faces, m.faces)
    np.testing.assert_array_equal(back.vertices, m.vertices)


@pytest.mark.parametrize("suffix", [".vtu", ".xdmf", ".med"])
def test_other_meshio_formats_load(tmp_path, suffix):
    import meshio

    m = _random_mesh(2)
    path = tmp_path / f"m{suffix}"
    meshio.write(str(path), meshio.Mesh(m.vertices, [("triangle", m.faces)]))
    back = mhw.load_mesh(path)
    assert np.array_equal(back.faces, m.faces) and np.array_equal(back.vertices, m.vertices)


def test_a_volume_mesh_is_refused_with_the_way_to_its_surface(tmp_path):
    import meshio

    path = tmp_path / "tet.msh"
    meshio.write(str(path), meshio.Mesh(np.eye(4, 3), [("tetra", np.array([[0, 1, 2, 3]]))]),
                 file_format="gmsh22", binary=False)
    with pytest.raises(mhw.errors.MeshError, match=r"only volume cells \(1 tetra\).*boundary surface"):
        mhw.load_mesh(path)


def test_a_damaged_meshio_file_is_a_mesh_io_error(tmp_path, capfd):
    """meshio prints and calls sys.exit on some files it cannot read: a MeshIOError all the same."""
    _, path = _gmsh_surface(tmp_path)
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
    with pytest.raises(mhw.errors.MeshIOError, match=r"surface\.msh"):
        mhw.load_mesh(path)
    bad = tmp_path / "text.vtu"
    bad.write_text("<VTKFile type='PolyData'><nothing/></VTKFile>\n")
    with pytest.raises(mhw.errors.MeshIOError, match=r"text\.vtu: meshio could not read it"):
        mhw.load_mesh(bad)
    assert capfd.readouterr().out == ""  # what meshio printed is in the message, not on the terminal


@pytest.mark.parametrize("suffix", [".ply", ".vtp"])
def test_polylines_and_point_clouds_go_to_ply_and_vtk(tmp_path, suffix):
    c = mhw.shapes.circle(30)
    back = mhw.load_mesh(mhw.save_mesh(tmp_path / f"c{suffix}", c))
    assert back.is_polyline and np.array_equal(back.faces, c.faces) and np.array_equal(back.vertices, c.vertices)
    cloud = mhw.Mesh(_random_mesh().vertices)
    back = mhw.load_mesh(mhw.save_mesh(tmp_path / f"p{suffix}", cloud))
    assert back.is_point_cloud and np.array_equal(back.vertices, cloud.vertices)


def test_what_a_file_holds_beyond_the_mesh_is_said_in_one_line(tmp_path, caplog):
    """Quads are triangulated and texture coordinates and normals are not carried: one line says so."""
    p = tmp_path / "quad.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\n"
                 "f 1/1/1 2/2/1 3/3/1 4/3/1\nf 1 3 2\n")
    assert mio.unread_parts(p) == ["1 polygons of four or more vertices (triangulated)", "3 texture coordinates",
                                   "1 normals"]
    with caplog.at_level("INFO", logger="mhw"):
        mesh = mhw.load_mesh(p)
    assert mesh.n_faces == 3
    lines = [r.getMessage() for r in caplog.records if "not carried" in r.getMessage()]
    assert len(lines) == 1 and "3 texture coordinates" in lines[0] and "quad.obj" in lines[0]
    ply = tmp_path / "coloured.ply"
    ply.write_text("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                   "property float z\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\n"
                   "end_header\n0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n4 0 1 2 3\n")
    assert mio.unread_parts(ply) == ["the vertex properties red",
                                     "1 polygons of four or more vertices (triangulated)"]
    assert mio.unread_parts(mhw.save_mesh(tmp_path / "plain.obj", mhw.shapes.icosphere(1))) == []
