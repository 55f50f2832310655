"""Spectral geometry processing (Section 6.3): residual shapes, global and space–frequency filters."""

import itertools

import numpy as np
import pytest

import mhw


@pytest.fixture(scope="module")
def rocker(session_cache):
    import conftest

    mesh = mhw.load_mesh(conftest.mesh_path("rocker-arm.obj"))
    return mesh, mhw.spectrum(mesh, 300, cache=session_cache)


SCALES = np.array([10.0, 40.0, 160.0, 640.0])  # Fig. 9's t_j (after t_0 = 0)


def test_unit_gains_return_the_input(rocker):
    mesh, basis = rocker
    for gains in (None, np.ones(4), np.ones((4, mesh.n_vertices))):
        out = mhw.apps.filter_mesh(basis, mesh, SCALES, gains)
        assert np.array_equal(out.faces, mesh.faces)
        assert np.abs(out.vertices - mesh.vertices).max() <= 1e-10 * np.abs(mesh.vertices).max()


def test_residual_shapes_fig9(rocker):
    mesh, basis = rocker
    shapes = mhw.apps.residual_shapes(basis, mesh, np.concatenate([[0.0], SCALES]))
    assert len(shapes) == 5 and shapes[0] is mesh
    # details are peeled off: each residual is smoother (less Dirichlet energy) than the last
    op = mhw.laplace_beltrami(mesh)
    energy = [np.einsum("nc,nc->", s.vertices, op.stiffness @ s.vertices) for s in shapes]
    assert all(a > b for a, b in itertools.pairwise(energy))
    # the residual keeps the centroid (the heat kernel integrates to one)
    c0 = basis.mass @ mesh.vertices / basis.mass.sum()
    assert np.allclose(basis.mass @ shapes[-1].vertices / basis.mass.sum(), c0)
    res = mhw.dwt(basis, mesh.vertices, SCALES)
    mags = mhw.apps.band_magnitudes(res)
    assert mags.shape == (4, mesh.n_vertices)
    # the bands add up to v − R: by the triangle inequality their magnitudes cover its length
    gap = np.linalg.norm(mesh.vertices - res.residual, axis=1)
    assert (gap <= mags.sum(axis=0) * (1 + 1e-12)).all() and (mags.sum(axis=0) > 0).all()


def _band_energy(basis, verts):
    d = mhw.dwt(basis, verts, SCALES).details
    return np.einsum("jnc,n,jnc->j", d, basis.mass, d)


def test_smoothing_lowers_every_band_and_enhancing_raises_the_fine_ones(rocker):
    mesh, basis = rocker
    e0 = _band_energy(basis, mesh.vertices)
    smooth = mhw.apps.smooth_mesh(basis, mesh, SCALES)
    assert (_band_energy(basis, smooth.vertices) < e0).all()
    enhanced = mhw.apps.enhance_mesh(basis, mesh, SCALES)
    assert (_band_energy(basis, enhanced.vertices)[:3] > e0[:3]).all()
    # on the span, a filter multiplies f̂(k) by c(λ_k) = Σ_j Γ_j b_j(λ_k) + e^{−λ_k t_J},
    # with the band kernels b_j of Eq. 22
    inside = mesh.with_vertices(basis.project(mesh.vertices))
    ex = mhw.apps.exaggerate_band(basis, inside, SCALES, band=1, factor=3.0)
    lam = basis.values
    t = np.concatenate([[0.0], SCALES])
    bands = np.exp(-np.outer(t[:-1], lam)) - np.exp(-np.outer(t[1:], lam))
    c = np.array([1.0, 3.0, 1.0, 1.0]) @ bands + np.exp(-lam * SCALES[-1])
    assert np.allclose(basis.forward(ex.vertices), c[:, None] * basis.forward(inside.vertices),
                       atol=1e-10 * np.abs(mesh.vertices).max())


def test_eigenfunction_ramp_eq27_and_space_frequency_filter_fig11(rocker):
    mesh, basis = rocker
    gamma = mhw.apps.eigenfunction_ramp(basis, 3)
    phi = basis.vectors[:, 3]
    assert gamma.min() == pytest.approx(0.5) and gamma.max() == pytest.approx(2.0)
    assert np.allclose(gamma, 1.5 * (phi - phi.min()) / (phi.max() - phi.min()) + 0.5)
    out = mhw.apps.space_frequency_filter(basis, mesh, SCALES, gamma=gamma)
    res = mhw.dwt(basis, mesh.vertices, SCALES)
    expected = (gamma[None, :, None] * res.details).sum(axis=0) + res.residual
    assert np.allclose(out.vertices, expected)
    # the bands sum to v − R (lossless), so each vertex moves by (Γ(x) − 1)(v − R)(x):
    # not at all where Γ = 1, towards the residual where Γ < 1, away from it where Γ > 1
    np.testing.assert_allclose(out.vertices - mesh.vertices,
                               (gamma - 1)[:, None] * (mesh.vertices - res.residual),
                               atol=1e-10 * np.abs(mesh.vertices).max())
    with pytest.raises(ValueError, match="φ_0 is constant"):
        mhw.apps.eigenfunction_ramp(basis, 0)


def test_exaggerate_band_names_its_band(rocker):
    mesh, basis = rocker
    new = mhw.apps.exaggerate_band(basis, mesh, SCALES, band=2, factor=1.5)
    gains = mhw.apps.processing.exaggerate_gains(len(SCALES), 2, 1.5)
    assert np.array_equal(new.vertices, mhw.apps.filter_mesh(basis, mesh, SCALES, gains).vertices)
    with pytest.raises(mhw.InputError, match="band="):
        mhw.apps.exaggerate_band(basis, mesh, SCALES)


def test_gain_presets():
    """The finest band gets 1 ∓ amount, the coarsest keeps gain 1 like the residual."""
    assert np.allclose(mhw.apps.processing.smooth_gains(4), [0, 1 / 3, 2 / 3, 1])
    assert np.allclose(mhw.apps.processing.enhance_gains(4), [2, 5 / 3, 4 / 3, 1])
    assert np.allclose(mhw.apps.processing.enhance_gains(1, 0.5), [1.5])
    assert np.allclose(mhw.apps.processing.exaggerate_gains(3, 2, 5.0), [1, 1, 5])


def _best_fit_scale(x, y, w):
    """s minimizing Σ w |(y − ȳ) − s (x − x̄)|², the mass-weighted least-squares similarity scale."""
    xc, yc = x - np.average(x, 0, w), y - np.average(y, 0, w)
    return float((w[:, None] * xc * yc).sum() / (w[:, None] * xc * xc).sum())


def test_global_filters_sharpen_or_smooth_detail_without_rescaling_the_shape(load, session_cache):
    """Fig. 10: enhancement sharpens detail; it must not enlarge the shape (it did, by 1.27)."""
    mesh = load("rocker-arm.obj")
    basis = mhw.spectrum(mesh, 300, cache=session_cache)
    enhanced = mhw.apps.enhance_mesh(basis, mesh)
    smoothed = mhw.apps.smooth_mesh(basis, mesh)
    for out in (enhanced, smoothed):
        assert abs(_best_fit_scale(mesh.vertices, out.vertices, basis.mass) - 1) < 0.05
    h = np.sqrt(basis.area_unit)  # about one edge length
    assert np.linalg.norm(enhanced.vertices - mesh.vertices, axis=1).mean() > 0.5 * h  # it did something
