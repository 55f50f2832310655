"""`-o` ending in .vtp, .vtu or .ply: the results of a command as fields of a mesh file (issue 36),
read back by readers that are not mhw's (VTK's own XML readers, meshio, plyfile, pyvista) and
compared with the .npz of the same command. Every run is ``mhw`` in a process of its own
(``tests/launcher.py``)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from launcher import mhw_command

from mhw.apps.outputs import FIELD_SUFFIXES
from mhw.apps.tasks import TASKS

TIMEOUT = 300


def run(*argv, cwd: Path) -> subprocess.CompletedProcess:
    """``mhw ARGV`` in ``cwd``, with this test's private MHW_CACHE_DIR (conftest)."""
    env = dict(os.environ, MHW_PROGRESS="0")
    return subprocess.run([*mhw_command(), *map(str, argv)], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=TIMEOUT)


def ok(r: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert r.returncode == 0, r.stderr
    return r


@pytest.fixture
def spot():
    from conftest import mesh_path

    return mesh_path("spot.obj")


def obj_vertex_count(path: Path) -> int:
    """The ``v`` lines of an OBJ file, counted from its text."""
    with open(path, "rb") as fh:
        return sum(line.startswith(b"v ") for line in fh)


def vtk_point_data(path: Path, reader_class: str) -> tuple[int, dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The point count, the point data and the field data of a VTK XML file, by VTK's own reader."""
    from vtkmodules import vtkIOXML
    from vtkmodules.util.numpy_support import vtk_to_numpy

    reader = getattr(vtkIOXML, reader_class)()
    reader.SetFileName(str(path))
    reader.Update()
    data = reader.GetOutput()
    pd, fd = data.GetPointData(), data.GetFieldData()
    points = {pd.GetArrayName(i): vtk_to_numpy(pd.GetArray(i)) for i in range(pd.GetNumberOfArrays())}
    fields = {fd.GetArrayName(i): vtk_to_numpy(fd.GetArray(i)) for i in range(fd.GetNumberOfArrays())}
    return data.GetNumberOfPoints(), points, fields


def test_the_suffixes_are_declared_once_for_every_field_command():
    for name in ("eigen", "cwt", "dwt", "features", "signatures"):
        writers = TASKS[name].outputs[0].writers
        assert set(FIELD_SUFFIXES) == {".vtp", ".vtu", ".ply"} <= set(writers), name
        assert next(iter(writers)) in (".npz", ".csv")  # the default stays the first


def test_cwt_vtp_holds_the_npz_coefficients_for_vtk_and_pyvista(spot, tmp_path):
    import pyvista as pv

    ok(run("cwt", spot, "--scales", "10,40", "-k", "40", "-o", "spot.vtp", cwd=tmp_path))
    ok(run("cwt", spot, "--scales", "10,40", "-k", "40", "-o", "spot.npz", cwd=tmp_path))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spot.npz", "spot.vtp"]
    assert (tmp_path / "spot.vtp").read_bytes().startswith(b"<?xml")  # VTK XML, not a zip
    n, points, fields = vtk_point_data(tmp_path / "spot.vtp", "vtkXMLPolyDataReader")
    assert n == obj_vertex_count(spot)
    with np.load(tmp_path / "spot.npz") as z:
        coefficients, residual, scales, bound = z["coefficients"], z["residual"], z["scales"], z["bound"]
    columns = sorted(c for c in points if c.startswith("cwt_t"))
    assert len(columns) == 6  # 2 scales x 3 coordinates
    for s, t in enumerate((10, 40)):
        for c, axis in enumerate("xyz"):
            np.testing.assert_allclose(points[f"cwt_t{t}_{axis}"], coefficients[s, :, c], rtol=0, atol=1e-12)
            np.testing.assert_allclose(points[f"cwt_residual_{axis}"], residual[:, c], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(fields["cwt_scales"], scales)
    np.testing.assert_allclose(fields["cwt_bound"], np.ravel(bound), rtol=0, atol=1e-12)
    assert int(fields["k"][0]) == 40
    poly = pv.read(tmp_path / "spot.vtp")
    assert {f"cwt_t{t}_{a}" for t in (10, 40) for a in "xyz"} <= set(poly.point_data)
    np.testing.assert_allclose(poly.point_data["cwt_t40_z"], coefficients[1, :, 2], rtol=0, atol=1e-12)
    plotter = pv.Plotter(off_screen=True, window_size=(200, 200))
    plotter.add_mesh(poly, scalars="cwt_t40_z", show_scalar_bar=False)
    image = plotter.screenshot(return_img=True)
    plotter.close()
    assert len(np.unique(image.reshape(-1, image.shape[-1]), axis=0)) > 10  # the field drawn in colours


def test_cwt_vtu_by_meshio_and_ply_by_plyfile_agree_with_the_npz(spot, tmp_path):
    import meshio
    from plyfile import PlyData

    ok(run("cwt", spot, "--scales", "10,40", "-k", "40", "-o", "s.npz", cwd=tmp_path))
    ok(run("cwt", spot, "--scales", "10,40", "-k", "40", "-o", "s.vtu", cwd=tmp_path))
    ok(run("cwt", spot, "--scales", "10,40", "-k", "40", "-o", "s.ply", cwd=tmp_path))
    with np.load(tmp_path / "s.npz") as z:
        coefficients = z["coefficients"]
    grid = meshio.read(tmp_path / "s.vtu")
    vertex = PlyData.read(str(tmp_path / "s.ply"))["vertex"]
    assert grid.points.shape[0] == vertex.count == obj_vertex_count(spot)
    for s, t in enumerate((10, 40)):
        for c, axis in enumerate("xyz"):
            want = coefficients[s, :, c]
            np.testing.assert_allclose(grid.point_data[f"cwt_t{t}_{axis}"], want, rtol=0, atol=1e-12)
            np.testing.assert_allclose(vertex[f"cwt_t{t}_{axis}"], want, rtol=0, atol=1e-12)


def test_features_vtp_is_the_keypoints_as_a_point_set(spot, tmp_path):
    ok(run("features", spot, "-k", "40", "-o", "f.vtp", cwd=tmp_path))
    ok(run("features", spot, "-k", "40", "-o", "f.csv", cwd=tmp_path))
    # vertex, t, response, strength, x, y, z
    rows = np.loadtxt(tmp_path / "f.csv", delimiter=",", skiprows=1, ndmin=2)
    n, points, fields = vtk_point_data(tmp_path / "f.vtp", "vtkXMLPolyDataReader")
    assert n == len(rows) > 0
    np.testing.assert_array_equal(points["vertex"], rows[:, 0].astype(int))
    np.testing.assert_allclose(points["t"], rows[:, 1], rtol=1e-9)
    np.testing.assert_allclose(points["strength"], rows[:, 3], rtol=1e-9)
    assert {"response", "scale_index"} <= set(points) and "feature_scales" in fields
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    reader = vtkXMLPolyDataReader()
    reader.SetFileName(str(tmp_path / "f.vtp"))
    reader.Update()
    positions = vtk_to_numpy(reader.GetOutput().GetPoints().GetData())
    np.testing.assert_allclose(positions, rows[:, 4:7], rtol=1e-9, atol=1e-12)


def test_features_without_keypoints_write_an_empty_point_set_or_refuse_a_ply(spot, tmp_path):
    r = ok(run("features", spot, "-k", "40", "--threshold", "1e9", "-o", "none.vtp", cwd=tmp_path))
    assert "0 features" in r.stdout
    n, _, fields = vtk_point_data(tmp_path / "none.vtp", "vtkXMLPolyDataReader")
    assert n == 0 and "feature_scales" in fields
    r = run("features", spot, "-k", "40", "--threshold", "1e9", "-o", "none.ply", cwd=tmp_path)
    assert r.returncode == 2
    line = r.stderr.strip()
    assert line.startswith("mhw: error: none.ply") and ".vtp" in line and "--threshold" in line, line
    assert "Traceback" not in r.stderr and ".tmp" not in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["none.vtp"]


def test_eigen_vtu_and_signatures_vtp_have_a_column_per_eigenfunction_and_per_scale(spot, tmp_path):
    import meshio

    ok(run("eigen", spot, "-k", "12", "-o", "e.vtu", cwd=tmp_path))
    ok(run("eigen", spot, "-k", "12", "-o", "e.npz", cwd=tmp_path))
    n, points, fields = vtk_point_data(tmp_path / "e.vtu", "vtkXMLUnstructuredGridReader")
    with np.load(tmp_path / "e.npz") as z:
        values, vectors, mass = z["values"], z["vectors"], z["mass"]
    assert n == obj_vertex_count(spot)
    assert sorted(points) == sorted([f"phi_{j}" for j in range(12)] + ["mass"])
    for j in range(12):
        np.testing.assert_allclose(points[f"phi_{j}"], vectors[:, j], rtol=0, atol=1e-12)
    np.testing.assert_allclose(points["mass"], mass, rtol=0, atol=1e-15)
    np.testing.assert_allclose(fields["eigenvalues"], values, rtol=0, atol=1e-12)
    assert len(meshio.read(tmp_path / "e.vtu").point_data) == 13

    ok(run("signatures", spot, "--scales", "10,40", "-k", "40", "-o", "s.vtp", cwd=tmp_path))
    ok(run("signatures", spot, "--scales", "10,40", "-k", "40", "-o", "s.npz", cwd=tmp_path))
    n, points, fields = vtk_point_data(tmp_path / "s.vtp", "vtkXMLPolyDataReader")
    assert len(points) == 8  # hks, hks_bound, mhw, mhw_bound at 2 scales
    with np.load(tmp_path / "s.npz") as z:
        for name in ("hks", "hks_bound", "mhw", "mhw_bound"):
            for s, t in enumerate((10, 40)):
                np.testing.assert_allclose(points[f"{name}_t{t}"], z[name][s], rtol=0, atol=1e-12)


def test_dwt_ply_holds_the_bands_for_plyfile(spot, tmp_path):
    from plyfile import PlyData

    ok(run("dwt", spot, "--scales", "10,40", "-k", "40", "-o", "d.ply", cwd=tmp_path))
    ok(run("dwt", spot, "--scales", "10,40", "-k", "40", "-o", "d.npz", cwd=tmp_path))
    vertex = PlyData.read(str(tmp_path / "d.ply"))["vertex"]
    with np.load(tmp_path / "d.npz") as z:
        details, residual = z["details"], z["residual"]
    np.testing.assert_allclose(details.sum(axis=0) + residual,
                               np.column_stack([vertex["x"], vertex["y"], vertex["z"]]), atol=1e-9)
    for s, t in enumerate((10, 40)):
        for c, axis in enumerate("xyz"):
            np.testing.assert_allclose(vertex[f"dwt_t{t}_{axis}"], details[s, :, c], rtol=0, atol=1e-12)


@pytest.mark.parametrize("argv", [
    ["features", "-o", "feat.obj"],
    ["cwt", "--scales", "10,40", "-o", "x.stl"],
    ["eigen", "-k", "5", "-o", "e.obj"],
    ["signatures", "--scales", "10", "-o", "s.vtk"],
])
def test_a_suffix_the_command_cannot_write_is_refused_before_any_work(argv, spot, tmp_path):
    command, *rest = argv
    r = run(command, spot, *rest, cwd=tmp_path)
    assert r.returncode == 2 and r.stdout == "", (r.stdout, r.stderr)  # nothing computed
    line = r.stderr.strip()
    suffix = Path(rest[-1]).suffix
    assert line.startswith(f"mhw: error: -o/--out {rest[-1]}") and f"not {suffix}" in line, line
    assert all(s in line for s in TASKS[command].outputs[0].writers), line
    assert list(tmp_path.iterdir()) == []


def test_clean_writes_the_fields_on_the_files_own_vertices(tmp_path):
    from conftest import mesh_path

    bunny = mesh_path("stanford-bunny.obj")
    r = ok(run("cwt", bunny, "--clean", "--scales", "20", "-k", "30", "-o", "b.vtp", cwd=tmp_path))
    assert "--clean: removed" in r.stdout
    n, points, _ = vtk_point_data(tmp_path / "b.vtp", "vtkXMLPolyDataReader")
    assert n == obj_vertex_count(bunny)
    removed = int(r.stdout.split("--clean: removed ")[1].split()[0])
    assert removed > 0 and np.isnan(points["cwt_t20_x"]).sum() == removed


def test_a_field_file_keeps_the_contract_force_and_never_the_input(spot, tmp_path):
    old = tmp_path / "old.vtp"
    old.write_bytes(b"keep\n")
    r = run("cwt", spot, "--scales", "40", "-k", "20", "-o", old, cwd=tmp_path)
    assert r.returncode == 2 and "--force" in r.stderr and old.read_bytes() == b"keep\n"
    ok(run("cwt", spot, "--scales", "40", "-k", "20", "-o", old, "--force", cwd=tmp_path))
    assert vtk_point_data(old, "vtkXMLPolyDataReader")[0] == obj_vertex_count(spot)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.vtp"]  # no temporary left


def test_filter_says_in_one_line_what_the_written_mesh_lacks(spot, tmp_path):
    r = ok(run("filter", spot, "--smooth", "1", "-k", "40", "-o", "s.ply", cwd=tmp_path))
    texture = sum(line.startswith(b"vt ") for line in spot.read_bytes().splitlines())
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("wrote s.ply")]
    assert len(lines) == 1 and f"{texture:,} texture coordinates" in lines[0], r.stdout


def test_features_write_the_response_field_their_keypoints_are_the_extrema_of(spot, tmp_path):
    """``--response`` writes the mesh with ‖W_v(x, t)‖ at every vertex, one column per scale searched:
    read back by VTK, every keypoint's response (the CSV of the same run) is the field at its vertex and
    scale, and the field equals the norm of ``mhw cwt``'s coefficients at those scales."""
    ok(run("features", spot, "-k", 40, "-o", "f.csv", "--response", "r.vtp", cwd=tmp_path))
    n, points, fields = vtk_point_data(tmp_path / "r.vtp", "vtkXMLPolyDataReader")
    assert n == obj_vertex_count(spot)
    scales = fields["response_scales"]
    columns = [name for name in points if name.startswith("response_t")]
    assert len(columns) == scales.size
    field = np.stack([points[c] for c in columns])  # (T, n), in the order written
    rows = np.genfromtxt(tmp_path / "f.csv", delimiter=",", names=True)
    index = np.abs(np.log(rows["t"][:, None] / scales[None, :])).argmin(axis=1)  # the CSV prints t to 10 digits
    np.testing.assert_allclose(field[index, rows["vertex"].astype(int)], rows["response"], rtol=1e-9)  # CSV digits
    ok(run("cwt", spot, "-k", 40, "--scales", ",".join(repr(float(t)) for t in scales), "-o", "c.npz",
           cwd=tmp_path))
    coefficients = np.load(tmp_path / "c.npz")["coefficients"]
    np.testing.assert_allclose(field, np.linalg.norm(coefficients, axis=2), rtol=1e-9,
                               atol=1e-12 * np.abs(field).max())
