"""Fields beside the mesh: named columns in .vtp, .vtu, .vtk and .ply, read back by readers that are not mhw's."""

import os

import numpy as np
import pytest

import mhw
from mhw.mesh import fields as mf
from mhw.mesh import io as mio


def _mesh_and_fields(seed: int = 0):
    m = mhw.shapes.icosphere(2)
    rng = np.random.default_rng(seed)
    n = m.n_vertices
    fields = {"cwt": rng.normal(size=(2, n, 3)), "mhw": rng.normal(size=(2, n)), "height": rng.normal(size=n),
              "normal": rng.normal(size=(n, 3)), "label": rng.integers(0, 7, size=n)}
    scales = {"cwt": [10.0, 40.0], "mhw": [10.0, 40.0]}
    return m, fields, scales


def _expected_columns(fields):
    """The columns written out by hand from the rule in mhw.mesh.fields' docstring."""
    cwt, mhw_, height, normal, label = (fields[k] for k in ("cwt", "mhw", "height", "normal", "label"))
    out = {}
    for s, t in enumerate(("10", "40")):
        for c, axis in enumerate("xyz"):
            out[f"cwt_t{t}_{axis}"] = cwt[s, :, c]
        out[f"mhw_t{t}"] = mhw_[s]
    out["height"] = height
    for c, axis in enumerate("xyz"):
        out[f"normal_{axis}"] = normal[:, c]
    out["label"] = label
    return out


def test_the_naming_rule():
    n = 5
    assert list(mf.field_columns("h", np.zeros(n), n)) == ["h"]
    assert list(mf.field_columns("rgb", np.zeros((n, 2)), n)) == ["rgb_0", "rgb_1"]
    assert list(mf.field_columns("d", np.zeros((2, n)), n, scales=[2.5, 1e-4])) == ["d_t2.5", "d_t0.0001"]
    assert list(mf.field_columns("d", np.zeros((3, n)), n)) == ["d_s0", "d_s1", "d_s2"]  # no scales: indices
    # scales that %g prints alike get every digit
    assert list(mf.field_columns("d", np.zeros((2, n)), n, scales=[1.0, 1.0000001])) == ["d_t1.0", "d_t1.0000001"]


@pytest.mark.parametrize("values, scales, words", [
    (np.zeros(4), None, "not per vertex"),
    (np.zeros((2, 5, 3)), [1.0], "with 1 scales it must be"),
    (np.array(["a"] * 5), None, "real numbers"),
    (np.zeros((2, 4, 3)), None, "(T, 5) or"),
])
def test_arrays_that_are_not_per_vertex_are_refused(values, scales, words):
    with pytest.raises(mhw.InputError, match=__import__("re").escape(words)):
        mf.field_columns("f", values, 5, scales=scales)


def test_two_fields_naming_one_column_are_refused(tmp_path):
    m = mhw.shapes.icosphere(1)
    with pytest.raises(mhw.InputError, match="'a_x' twice"):
        mhw.save_mesh(tmp_path / "m.vtp", m, {"a": m.vertices, "a_x": m.vertices[:, 0]})
    assert not os.listdir(tmp_path)


def test_fields_need_a_format_that_carries_them(tmp_path):
    m = mhw.shapes.icosphere(1)
    words = r"\.obj files carry no per-vertex fields.*\.ply, \.vtk, \.vtp"
    with pytest.raises(mhw.errors.MeshIOError, match=words):
        mhw.save_mesh(tmp_path / "m.obj", m, {"h": m.vertices[:, 0]})
    assert not os.listdir(tmp_path)


def _vtk_xml(path):
    """Point data and field data as VTK's own readers read them (vtkmodules, not pyvista)."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOLegacy import vtkPolyDataReader
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader, vtkXMLUnstructuredGridReader

    readers = {".vtp": vtkXMLPolyDataReader, ".vtu": vtkXMLUnstructuredGridReader, ".vtk": vtkPolyDataReader}
    reader = readers[path.suffix]()
    reader.SetFileName(str(path))
    reader.Update()
    out = reader.GetOutput()
    pd, fd = out.GetPointData(), out.GetFieldData()
    points = vtk_to_numpy(out.GetPoints().GetData())
    columns = {pd.GetArrayName(i): vtk_to_numpy(pd.GetArray(i)) for i in range(pd.GetNumberOfArrays())}
    record = {fd.GetArrayName(i): vtk_to_numpy(fd.GetArray(i)) for i in range(fd.GetNumberOfArrays())}
    return points, columns, record


@pytest.mark.parametrize("suffix", [".vtp", ".vtu", ".vtk"])
def test_fields_round_trip_through_vtk_readers(tmp_path, suffix):
    m, fields, scales = _mesh_and_fields()
    path = mhw.save_mesh(tmp_path / f"f{suffix}", m, fields, scales=scales,
                         field_data={"k": 300, "cwt_bound": [1e-4, 2e-5]})
    points, columns, record = _vtk_xml(path)
    np.testing.assert_array_equal(points, m.vertices)
    expected = _expected_columns(fields)
    assert sorted(columns) == sorted(expected)
    for name, column in expected.items():
        np.testing.assert_array_equal(columns[name], column)  # float64 and integers, bit for bit
    np.testing.assert_array_equal(record["cwt_scales"], [10.0, 40.0])
    np.testing.assert_array_equal(record["mhw_scales"], [10.0, 40.0])
    np.testing.assert_array_equal(record["k"], [300])
    np.testing.assert_array_equal(record["cwt_bound"], [1e-4, 2e-5])
    assert ".".join(map(str, record["mhw_version"])) in mhw.__version__


def test_fields_round_trip_through_meshio(tmp_path):
    import meshio

    m, fields, scales = _mesh_and_fields(1)
    path = mhw.save_mesh(tmp_path / "f.vtu", m, fields, scales=scales, field_data={"k": 60})
    got = meshio.read(str(path))
    np.testing.assert_array_equal(got.points, m.vertices)
    np.testing.assert_array_equal(got.cells_dict["triangle"], m.faces)
    expected = _expected_columns(fields)
    assert sorted(got.point_data) == sorted(expected)
    for name, column in expected.items():
        np.testing.assert_array_equal(got.point_data[name], column)


def test_fields_round_trip_through_plyfile(tmp_path):
    from plyfile import PlyData

    m, fields, scales = _mesh_and_fields(2)
    path = mhw.save_mesh(tmp_path / "f.ply", m, fields, scales=scales, field_data={"k": 300})
    ply = PlyData.read(str(path))
    assert not ply.text
    vertex = ply["vertex"].data
    np.testing.assert_array_equal(np.column_stack([vertex[c] for c in "xyz"]), m.vertices)
    np.testing.assert_array_equal(np.vstack(ply["face"].data["vertex_indices"]), m.faces)
    expected = _expected_columns(fields)
    assert sorted(vertex.dtype.names) == sorted(["x", "y", "z", *expected])
    for name, column in expected.items():
        np.testing.assert_array_equal(vertex[name], column)
    assert f"written by mhw {mhw.__version__}" in ply.comments
    assert "cwt_scales 10.0 40.0" in ply.comments and "k 300" in ply.comments
    assert mhw.load_mesh(path).n_faces == m.n_faces  # and mhw reads its own file back


@pytest.mark.parametrize("suffix", mio.FIELD_FORMATS)
def test_each_written_file_opens_in_a_fresh_pyvista_read_and_renders_an_array(tmp_path, suffix):
    """What a person does in their own script: read the file, colour the mesh by one array, look."""
    import pyvista as pv

    m = mhw.shapes.icosphere(3)
    height = m.vertices[:, 2].copy()
    path = mhw.save_mesh(tmp_path / f"f{suffix}", m, {"mhw": np.stack([height, -height])}, scales=[10.0, 40.0])
    data = pv.read(path)
    assert data.n_points == m.n_vertices
    if suffix == ".ply":  # VTK's PLY reader drops every vertex property but normals, colours and texture
        from plyfile import PlyData  # coordinates (MeshLab, CloudCompare and plyfile read them all)

        data.point_data["mhw_t10"] = PlyData.read(str(path))["vertex"]["mhw_t10"]
    np.testing.assert_array_equal(data.point_data["mhw_t10"], height)
    p = pv.Plotter(off_screen=True, window_size=(200, 200))
    p.add_mesh(data, scalars="mhw_t10", cmap="coolwarm", show_scalar_bar=False)
    p.view_xz()
    image = p.screenshot(return_img=True)
    p.close()
    top, bottom = (image[rows, 70:130, :3].reshape(-1, 3).astype(float).mean(axis=0)
                   for rows in (slice(50, 90), slice(110, 150)))
    # seen from the side, the sphere's top is red (high z) and its bottom blue: the array coloured it
    assert top[0] > top[2] + 40 and bottom[2] > bottom[0] + 40, (top, bottom)


def test_writing_fields_keeps_the_contract(tmp_path):
    """Atomic, and an existing file is replaced only with overwrite=True."""
    m, fields, scales = _mesh_and_fields()
    target = tmp_path / "f.vtp"
    target.write_text("precious")
    with pytest.raises(mhw.MhwError, match="exists"):
        mhw.save_mesh(target, m, fields, scales=scales)
    assert target.read_text() == "precious"
    with pytest.raises(mhw.InputError):  # a bad field: refused before anything is written
        mhw.save_mesh(target, m, {"bad": np.zeros(3)}, overwrite=True)
    assert target.read_text() == "precious"
    mhw.save_mesh(target, m, fields, scales=scales, overwrite=True)
    assert sorted(os.listdir(tmp_path)) == ["f.vtp"]


def test_one_scales_array_serves_every_field_with_a_scale_axis(tmp_path):
    m, fields, _ = _mesh_and_fields()
    poly = mf.fields_to_pyvista(m, fields, scales=np.array([10.0, 40.0]))
    assert sorted(poly.point_data.keys()) == sorted(_expected_columns(fields))


def test_save_mesh_takes_the_meshes_people_hold(tmp_path):
    import pyvista as pv

    sphere = pv.Sphere()
    height = np.asarray(sphere.points)[:, 2]
    path = mhw.save_mesh(tmp_path / "s.ply", sphere, {"height": height})
    from plyfile import PlyData

    np.testing.assert_array_equal(PlyData.read(str(path))["vertex"]["height"], height)
    with pytest.raises(mhw.InputError, match="'z', as a PLY vertex coordinate"):
        mhw.save_mesh(tmp_path / "t.ply", sphere, {"z": height})
    assert sorted(os.listdir(tmp_path)) == ["s.ply"]
