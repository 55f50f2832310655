"""Keypoints for other programs: ``Features.to_pyvista(mesh)`` and ``save_mesh(**features.point_fields())``."""

import numpy as np
import pytest

import mhw


def test_features_as_a_point_set(tmp_path):
    from plyfile import PlyData

    mesh = mhw.Mesh(mhw.shapes.icosphere(3).vertices * [1.0, 1.2, 0.8], mhw.shapes.icosphere(3).faces)
    spectrum = mhw.spectrum(mesh, 40, cache=False)
    feats = mhw.detect_features(spectrum, mesh, [2.0, 4.0, 8.0])
    assert len(feats)
    poly = feats.to_pyvista(mesh)
    np.testing.assert_array_equal(poly.points, mesh.vertices[feats.vertex])
    np.testing.assert_array_equal(poly.point_data["t"], feats.t)
    np.testing.assert_array_equal(poly.point_data["strength"], feats.strength)
    np.testing.assert_array_equal(poly.field_data["feature_scales"], [2.0, 4.0, 8.0])
    path = mhw.save_mesh(tmp_path / "k.ply", mhw.Mesh(feats.position), **feats.point_fields())
    vertex = PlyData.read(str(path))["vertex"].data
    np.testing.assert_array_equal(vertex["vertex"], feats.vertex)
    np.testing.assert_array_equal(vertex["response"], feats.response)
    with pytest.raises(mhw.InputError, match="not found on this mesh"):
        feats.to_pyvista(mhw.shapes.icosphere(2))
