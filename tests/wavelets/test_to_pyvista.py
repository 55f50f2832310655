"""Each result converts itself: ``to_pyvista(mesh)`` with its arrays, and ``save_mesh(**point_fields())``."""

import numpy as np
import pytest

import mhw


@pytest.fixture(scope="module")
def sphere_spectrum():
    mesh = mhw.shapes.icosphere(2)
    return mesh, mhw.spectrum(mesh, 30, cache=False)


def _vtp_columns(path):
    """Point data as VTK's own XML reader reads it."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    reader = vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    pd, fd = reader.GetOutput().GetPointData(), reader.GetOutput().GetFieldData()
    return ({pd.GetArrayName(i): vtk_to_numpy(pd.GetArray(i)) for i in range(pd.GetNumberOfArrays())},
            {fd.GetArrayName(i): vtk_to_numpy(fd.GetArray(i)) for i in range(fd.GetNumberOfArrays())})


def test_a_cwt_of_the_coordinates_in_a_vtp(tmp_path, sphere_spectrum):
    """Two scales × three coordinates: six columns, equal to the transform's coefficients."""
    mesh, spectrum = sphere_spectrum
    result = mhw.cwt(spectrum, mesh.vertices, [10.0, 40.0])
    path = mhw.save_mesh(tmp_path / "c.vtp", mesh, **result.point_fields(k=spectrum.k))
    columns, record = _vtp_columns(path)
    scale_columns = sorted(c for c in columns if "_t" in c)
    assert scale_columns == sorted(f"cwt_t{t}_{a}" for t in (10, 40) for a in "xyz")
    for s, t in enumerate((10, 40)):
        for c, a in enumerate("xyz"):
            np.testing.assert_allclose(columns[f"cwt_t{t}_{a}"], result.coefficients[s, :, c], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(columns["cwt_residual_x"], result.residual[:, 0])
    np.testing.assert_array_equal(record["cwt_scales"], [10.0, 40.0])
    np.testing.assert_array_equal(record["cwt_bound"], np.ravel(result.bound))
    np.testing.assert_array_equal(record["k"], [30])
    poly = result.to_pyvista(mesh, k=spectrum.k)
    assert sorted(poly.point_data.keys()) == sorted(columns)
    np.testing.assert_array_equal(poly.points, mesh.vertices)


def test_a_dwt_of_a_signal(sphere_spectrum):
    mesh, spectrum = sphere_spectrum
    f = mesh.vertices[:, 2] ** 2
    result = mhw.dwt(spectrum, f, [2.0, 8.0, 32.0])
    poly = result.to_pyvista(mesh)
    assert sorted(poly.point_data.keys()) == ["dwt_residual", "dwt_t2", "dwt_t32", "dwt_t8"]
    # the bands and the residual add up to the signal (Eq. 24), read from the dataset
    total = sum(np.asarray(poly.point_data[k]) for k in poly.point_data)
    np.testing.assert_allclose(total, f, atol=1e-12)
    np.testing.assert_array_equal(poly.field_data["dwt_residual_bound"], np.ravel(result.residual_bound))


def test_a_kernel_result(sphere_spectrum):
    mesh, spectrum = sphere_spectrum
    f = mesh.vertices[:, 0]
    result = mhw.apply_kernel(spectrum, f, mhw.heat([1.0, 4.0]))
    poly = result.to_pyvista(mesh, name="heat", scales=[1.0, 4.0])
    np.testing.assert_array_equal(poly.point_data["heat_t4"], result.values[1])
    np.testing.assert_array_equal(poly.field_data["heat_bound"], np.ravel(result.bound))
    diagonal = mhw.kernel_diagonal(spectrum, mhw.heat(2.0))
    poly = diagonal.to_pyvista(mesh, name="hks")
    np.testing.assert_array_equal(poly.point_data["hks"], diagonal.values)
    np.testing.assert_array_equal(poly.point_data["hks_bound"], diagonal.bound)  # per vertex: a field
