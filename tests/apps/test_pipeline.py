"""Pipeline functions: one call from a mesh or a path to one result carrying its basis."""

import numpy as np
import pytest

import mhw


def test_decompose_from_a_path_uses_the_cache_and_chooses_k(tmp_path, private_cache):
    mesh = mhw.shapes.torus(2.0, 0.8, 80, 30)
    path = mhw.save_mesh(tmp_path / "torus.ply", mesh)
    dec = mhw.decompose(path, [20.0, 80.0])
    assert isinstance(dec, mhw.apps.pipeline.Decomposition)
    res, basis = dec.dwt, dec.spectrum
    assert res.details.shape == (2, mesh.n_vertices, 3)
    assert np.allclose(dec.mesh.vertices, mesh.vertices, atol=1e-6)  # as read from the file
    # K was chosen so that the dropped part at t = 20 is below the tolerance 1e-2
    assert np.exp(-basis.values[-1] * 20.0) <= 1e-2 and basis.k < mesh.n_vertices
    again = mhw.decompose(path, [20.0, 80.0])
    assert "cache" in again.spectrum.meta and np.allclose(again.dwt.details, res.details)
    assert np.allclose(mhw.idwt(res), dec.mesh.vertices)
    # the same as the functional core on the same basis
    core = mhw.dwt(basis, dec.mesh.vertices, [20.0, 80.0])
    assert np.array_equal(core.details, res.details)


def test_filter_presets_and_keypoints():
    mesh = mhw.shapes.torus(2.0, 0.8, 80, 30)
    shaped = mhw.filter_shape(mesh, [10.0, 40.0], smooth=1.0, k=200)
    assert shaped.spectrum.k == 200 and shaped.filtered.n_vertices == mesh.n_vertices
    assert shaped.gains.tolist() == mhw.apps.processing.smooth_gains(2, 1.0).tolist()
    core = mhw.apps.filter_mesh(shaped.spectrum, mesh, [10.0, 40.0], shaped.gains)
    assert np.array_equal(core.vertices, shaped.filtered.vertices)
    same = mhw.filter_shape(mesh, [10.0, 40.0], gains=[1.0, 1.0], k=200).filtered
    assert np.allclose(same.vertices, mesh.vertices)
    with pytest.raises(ValueError, match="either gains or one of smooth="):
        mhw.filter_shape(mesh, gains=[1, 1], smooth=1.0)
    with pytest.raises(mhw.InputError, match="positional argument of filter_shape is the scales"):
        mhw.filter_shape(mesh, [0.5, 1.0, 1.5, 2.0], k=200)
    found = mhw.keypoints(mhw.shapes.box(n=15), k=100)
    feats = found.features
    assert isinstance(feats, mhw.apps.Features) and found.spectrum.k == 100
    # the box's strongest features are its 8 corners
    top = feats.position[:8]
    assert np.allclose(np.abs(top), 0.5, atol=0.08)


def test_pipeline_rejects_other_inputs():
    with pytest.raises(TypeError):
        mhw.keypoints(42)


def test_pipelines_pass_the_storage_type_through(tmp_path):
    mesh = mhw.shapes.icosphere(3)
    dec = mhw.decompose(mesh, [10.0, 40.0], k=60, cache=tmp_path, method="spectral", dtype="float32")
    assert dec.spectrum.vectors.dtype == np.float32
    ref = mhw.decompose(mesh, [10.0, 40.0], k=60, cache=tmp_path, method="spectral")
    assert ref.spectrum.vectors.dtype == np.float64
    assert np.allclose(dec.dwt.details, ref.dwt.details, atol=1e-5 * np.abs(ref.dwt.details).max())
