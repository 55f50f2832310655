"""Pipeline functions: one call from a mesh or a path to a result and its basis."""

import numpy as np
import pytest

import mhw


def test_decompose_from_a_path_uses_the_cache_and_chooses_k(tmp_path, private_cache):
    mesh = mhw.shapes.torus(2.0, 0.8, 80, 30)
    path = mhw.save_mesh(tmp_path / "torus.ply", mesh)
    res, basis = mhw.decompose(path, [20.0, 80.0])
    assert res.details.shape == (2, mesh.n_vertices, 3)
    # K was chosen so that the dropped part at t = 20 is below the tolerance 1e-2
    assert np.exp(-basis.values[-1] * 20.0) <= 1e-2 and basis.k < mesh.n_vertices
    again, b2 = mhw.decompose(path, [20.0, 80.0])
    assert "cache" in b2.meta and np.allclose(again.details, res.details)
    assert np.allclose(mhw.idwt(res), mesh.vertices)


def test_filter_presets_and_keypoints():
    mesh = mhw.shapes.torus(2.0, 0.8, 80, 30)
    out, basis = mhw.filter_shape(mesh, smooth=1.0, scales=[10.0, 40.0], k=200)
    assert basis.k == 200 and out.n_vertices == mesh.n_vertices
    same, _ = mhw.filter_shape(mesh, gains=[1.0, 1.0], scales=[10.0, 40.0], k=200)
    assert np.allclose(same.vertices, mesh.vertices)
    with pytest.raises(ValueError):
        mhw.filter_shape(mesh, gains=[1, 1], smooth=1.0)
    feats, b = mhw.keypoints(mhw.shapes.box(n=15), k=100)
    assert isinstance(feats, mhw.Features) and b.k == 100
    # the box's strongest features are its 8 corners
    top = feats.position[:8]
    assert np.allclose(np.abs(top), 0.5, atol=0.08)


def test_pipeline_rejects_other_inputs():
    with pytest.raises(TypeError):
        mhw.keypoints(42)


def test_the_old_name_filter_still_works_and_warns():
    mesh = mhw.shapes.icosphere(2)
    with pytest.warns(DeprecationWarning, match="filter_shape"):
        out, _ = mhw.filter(mesh, gains=[1.0, 1.0], scales=[10.0, 40.0], k=40, cache=False)
    assert np.allclose(out.vertices, mesh.vertices, atol=1e-10)
