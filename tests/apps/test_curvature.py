"""Mean curvature from the CWT (Section 6.2) against closed forms and libigl."""

import numpy as np
import pytest

import mhw


@pytest.mark.parametrize("radius", [0.3, 2.0, 50.0])
def test_sphere_mean_curvature_is_one_over_r_in_physical_units(radius):
    s = mhw.shapes.icosphere(4, radius=radius)
    basis = mhw.spectrum(s, 100, cache=False)
    h = mhw.mean_curvature(basis, s, 1.0).values
    assert h.shape == (s.n_vertices,)
    assert np.abs(h * radius - 1).max() < 0.02  # within 2 % of 1/R everywhere
    # the same basis unnormalized gives the same physical H
    raw = mhw.spectrum(s, 100, cache=False, units="physical")
    h_raw = mhw.mean_curvature(raw, s, 1.0 * basis.length_unit**2).values
    assert np.allclose(h_raw, h, rtol=1e-8)


def test_sign_follows_the_normals():
    s = mhw.shapes.icosphere(3, radius=2.0)
    inward = mhw.Mesh(s.vertices, s.faces[:, ::-1])
    basis = mhw.spectrum(s, 50, cache=False)
    assert (mhw.mean_curvature(basis, s, 1.0).values > 0).all()
    assert (mhw.mean_curvature(basis, inward, 1.0).values < 0).all()


def test_torus_follows_the_analytic_mean_curvature():
    big, small = 2.0, 1.0
    torus = mhw.shapes.torus(big, small, 96, 48)
    basis = mhw.spectrum(torus, 300, cache=False)
    v = torus.vertices
    cos_v = (np.hypot(v[:, 0], v[:, 1]) - big) / small
    exact = (big + 2 * small * cos_v) / (2 * small * (big + small * cos_v))
    h = mhw.mean_curvature(basis, torus, 1.0).values
    assert np.corrcoef(h, exact)[0, 1] > 0.99
    assert np.abs(h - exact).max() < 0.05 * np.abs(exact).max()
    multi = mhw.mean_curvature(basis, torus, [1.0, 10.0]).values
    assert multi.shape == (2, torus.n_vertices)


@pytest.mark.parametrize("name", ["spot.obj", "rocker-arm.obj", "fandisk.obj", "homer.obj"])
def test_agrees_with_libigl_principal_curvature_on_real_meshes(load, name, session_cache):
    import igl
    from scipy.stats import spearmanr

    mesh = load(name)
    basis = mhw.spectrum(mesh, 400, cache=session_cache)
    h = mhw.mean_curvature(basis, mesh, 1.0).values
    _, _, k1, k2, _ = igl.principal_curvature(np.array(mesh.vertices), np.array(mesh.faces))
    h_igl = (np.asarray(k1) + np.asarray(k2)) / 2
    # libigl fits quadrics on 5-rings, we filter spectrally: same sign convention,
    # strongly rank-correlated (Spearman, robust to the quadric fit's outliers)
    assert spearmanr(h, h_igl)[0] > 0.75


def test_curve_curvature_is_one_over_radius():
    c = mhw.shapes.circle(400, radius=3.0)
    basis = mhw.spectrum(c, 41, cache=False)
    kappa = mhw.mean_curvature(basis, c, 1.0).values
    assert np.allclose(kappa, 1 / 3.0, rtol=1e-3)
