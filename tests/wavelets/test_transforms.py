"""Kernels in space, convolution, CWT and DWT: the properties of Sections 3–5 as numbers.

References: the theorems of the paper, dense linear algebra (scipy.linalg.expm),
and the operator M⁻¹S itself.
"""

import itertools
import warnings

import numpy as np
import pytest
import scipy.linalg as la
from conftest import bumpy_sphere

import mhw


@pytest.fixture(scope="module")
def full_small():
    """A complete basis (K = n) of a small closed real-ish mesh: a bumpy sphere."""
    mesh = bumpy_sphere(2, 0.1)
    op = mhw.laplace_beltrami(mesh)
    return mesh, op, mhw.spectrum(op, mesh.n_vertices, cache=False)


@pytest.fixture(scope="module")
def cow():
    import conftest

    mesh = mhw.load_mesh(conftest.mesh_path("cow.obj"))
    return mesh, mhw.spectrum(mesh, 100, cache=False)


def test_kernel_rows_shapes_and_symmetry_eq13(full_small):
    _mesh, _op, basis = full_small
    k = mhw.mexican_hat(2.0)
    rows = mhw.kernel_rows(basis, k, np.arange(basis.n)).values
    assert rows.shape == (basis.n, basis.n)
    assert np.abs(rows - rows.T).max() < 1e-12 * np.abs(rows).max()
    assert np.allclose(rows, mhw.wavelets.kernel_matrix(basis, k))
    assert mhw.kernel_rows(basis, k, 5).values.shape == (basis.n,)
    multi = mhw.kernel_rows(basis, mhw.mexican_hat([1.0, 4.0]), [3, 7]).values
    assert multi.shape == (2, 2, basis.n)
    assert np.allclose(multi[1, 0], mhw.kernel_rows(basis, mhw.mexican_hat(4.0), 3).values)
    diag = mhw.kernel_diagonal(basis, mhw.mexican_hat([1.0, 4.0])).values
    assert diag.shape == (2, basis.n)
    assert np.allclose(diag[0], np.diag(mhw.wavelets.kernel_matrix(basis, mhw.mexican_hat(1.0))))
    with pytest.raises(mhw.InputError, match="centre vertices"):
        mhw.kernel_rows(basis, k, basis.n)


def test_zero_mean_eq14_and_heat_integrates_to_one_eq15(cow):
    _mesh, basis = cow
    centers = [0, 100, 2000]
    psi = mhw.kernel_rows(basis, mhw.mexican_hat([5.0, 50.0, 500.0]), centers).values
    heat = mhw.kernel_rows(basis, mhw.heat([5.0, 50.0, 500.0]), centers).values
    assert np.abs(psi @ basis.mass).max() < 1e-12
    assert np.allclose(heat @ basis.mass, 1.0, atol=1e-12)


def test_long_time_limits_eq16_eq17(cow):
    _mesh, basis = cow
    area = basis.mass.sum()
    for t in (1e4, 1e5):
        # what varies over the mesh is below the solver's round-off here: the warning that
        # says so is true, and not what this test is about
        psi = mhw.kernel_rows(basis, mhw.mexican_hat(t), [0, 10]).values
        heat = mhw.kernel_rows(basis, mhw.heat(t), [0, 10]).values
        assert np.abs(psi).max() < np.exp(-basis.values[1] * t) * basis.values[-1] * 10
        assert np.allclose(heat, 1 / area, rtol=1e-12, atol=10 * np.exp(-basis.values[1] * t))
    psi_far = np.abs(mhw.kernel_rows(basis, mhw.mexican_hat(1e5), 0).values).max()
    assert psi_far < 1e-20


def test_short_time_limit_is_the_laplace_beltrami_operator_eq18(full_small):
    mesh, op, basis = full_small
    f = mesh.vertices[:, 0] ** 2 + np.sin(mesh.vertices[:, 1])
    reference = op.apply(f)  # M⁻¹ S f, the discrete −Δ f
    errs = [np.abs(mhw.apply_kernel(basis, f, mhw.mexican_hat(t)).values - reference).max()
            for t in (1e-1, 1e-2, 1e-3, 1e-5)]
    assert all(a > b for a, b in itertools.pairwise(errs))
    assert errs[-1] < 1e-4 * np.abs(reference).max()


def test_full_basis_heat_equals_expm(full_small):
    _mesh, op, basis = full_small
    a = op.stiffness.toarray() / op.mass[:, None]  # M⁻¹S
    f = np.random.default_rng(0).normal(size=(basis.n, 2))
    for t in (0.3, 3.0, 30.0):
        expected = la.expm(-t * a) @ f
        got = mhw.apply_kernel(basis, f, mhw.heat(t)).values
        assert np.abs(got - expected).max() < 1e-10 * np.abs(expected).max()


def test_spectral_and_spatial_convolution_agree(cow):
    mesh, basis = cow
    f = mesh.vertices
    for kernel in (mhw.heat(20.0), mhw.mexican_hat([20.0, 80.0]), mhw.biharmonic(40.0)):
        a = mhw.apply_kernel(basis, f, kernel, method="spectral").values
        b = mhw.apply_kernel(basis, f, kernel, method="spatial").values
        assert a.shape == b.shape
        assert np.abs(a - b).max() < 1e-10 * np.abs(a).max()


def test_convolution_theorem_and_parseval(cow):
    _mesh, basis = cow
    rng = np.random.default_rng(1)
    f = rng.normal(size=basis.n)
    g = mhw.mexican_hat(30.0)
    w = mhw.apply_kernel(basis, f, g).values
    # Theorem 1: the transform of a convolution is the pointwise product
    assert np.allclose(basis.forward(w), g(basis.values) * basis.forward(f))
    # Theorem 2 on two functions of the span
    u, v = basis.project(f), basis.project(rng.normal(size=basis.n))
    assert np.isclose(u @ (basis.mass * v), basis.forward(u) @ basis.forward(v))


def test_perturbation_theorem5_in_hilbert_schmidt_and_operator_norms(full_small):
    _mesh, _op, basis = full_small
    t = 3.0
    g = mhw.mexican_hat(t)(basis.values)
    delta = np.random.default_rng(2).normal(scale=1e-3, size=basis.k)
    psi = mhw.wavelets.kernel_matrix(basis, mhw.mexican_hat(t))
    psi2 = (basis.vectors * (g + delta)) @ basis.vectors.T
    m = basis.mass
    hs = np.sum(m[:, None] * m[None, :] * (psi - psi2) ** 2)  # ∫∫ |ψ − ψ'|² dμ dμ
    assert hs == pytest.approx(np.sum(delta**2), rel=1e-9)
    f = np.random.default_rng(3).normal(size=basis.n)
    diff = (psi - psi2) @ (m * f)
    assert np.sqrt(m @ diff**2) <= np.abs(delta).max() * np.sqrt(m @ f**2) * (1 + 1e-12)


def test_truncation_bound_holds_against_a_complete_basis(full_small):
    _mesh, _op, basis = full_small
    f = np.random.default_rng(4).normal(size=basis.n)
    for k in (20, 60, 120):
        part = basis.truncate(k)
        for kernel in (mhw.heat(2.0), mhw.mexican_hat(1.0)):
            err = (mhw.apply_kernel(basis, f, kernel).values
                   - mhw.apply_kernel(part, f, kernel, method="spectral").values)
            actual = np.sqrt(basis.mass @ err**2)
            bound = mhw.wavelets.truncation_bound(part, kernel, f=f)
            assert actual <= bound * (1 + 1e-9) + 1e-14
    assert mhw.wavelets.truncation_bound(basis, mhw.heat(1.0), f=f) == 0


def test_small_t_warns_and_required_k_meets_the_tolerance(cow):
    mesh, basis = cow
    with pytest.warns(mhw.MhwWarning, match="required_k"):
        mhw.cwt(basis, mesh.vertices, [0.5, 50.0], method="spectral")
    with warnings.catch_warnings():  # by default the rest is added eigen-free: no warning
        warnings.simplefilter("error", mhw.MhwWarning)
        res = mhw.cwt(basis, mesh.vertices, [0.5, 50.0])
    assert res.method == ("hybrid", "spectral") and (res.bound <= 1e-3 * np.abs(res.coefficients).max()).all()
    t, tol = 40.0, 1e-3
    k = mhw.wavelets.required_k(mhw.spectrum(mesh, 0), t, tol)
    enough = mhw.spectrum(mesh, k, cache=False)
    assert np.exp(-enough.values[-1] * t) <= tol
    assert k < 0.25 * mesh.n_vertices  # Weyl's estimate is not wildly generous
    k2 = mhw.wavelets.required_k(mhw.spectrum(mesh, 0), t, tol, order=1)
    assert mhw.mexican_hat(t).sup(mhw.spectrum(mesh, k2, cache=False).values[-1]) <= \
        tol * mhw.mexican_hat(t).sup(0.0)
    circle = mhw.shapes.circle(400)
    kc = mhw.wavelets.required_k(mhw.spectrum(circle, 0), 10.0, 1e-3)
    assert np.exp(-mhw.spectrum(circle, kc, cache=False).values[-1] * 10.0) <= 1e-3


def test_cwt_is_the_multiscale_convolution_and_has_the_right_residual(cow):
    mesh, basis = cow
    ts = [20.0, 40.0, 80.0]
    res = mhw.cwt(basis, mesh.vertices, ts)
    assert res.coefficients.shape == (3, basis.n, 3) and len(res) == 3
    assert np.allclose(res.coefficients, mhw.apply_kernel(basis, mesh.vertices, mhw.mexican_hat(ts)).values)
    # R_f = f̂(0) φ₀ is the mass-weighted mean on a connected mesh
    mean = (basis.mass @ mesh.vertices) / basis.mass.sum()
    assert np.allclose(res.residual, mean[None, :])
    assert res.bound.shape == (3, 3)


def test_icwt_reconstructs_the_span_within_the_predicted_error(cow):
    mesh, basis = cow
    f = np.column_stack([mesh.vertices, np.random.default_rng(5).normal(size=basis.n)])
    ts = mhw.wavelets.cwt_scales(basis, 1e-3)
    res = mhw.cwt(basis, f, ts, method="spectral")  # the span of the basis
    rec = mhw.icwt(res)
    inside = basis.project(f)
    rel = np.sqrt(basis.mass @ (rec - inside) ** 2) / np.sqrt(basis.mass @ (inside - res.residual) ** 2)
    assert rel.max() < 1e-3
    predicted = mhw.wavelets.icwt_error(ts, basis.values[1:]).max()
    assert rel.max() <= predicted * (1 + 1e-6)
    coarse = ts[::4]
    assert mhw.wavelets.icwt_error(coarse, basis.values[1:]).max() > predicted  # sparser scales: worse


@pytest.mark.parametrize("name", ["cow.obj", "rocker-arm.obj", "fandisk.obj"])
def test_idwt_of_dwt_is_lossless_with_k_100(name):
    import conftest

    mesh = mhw.load_mesh(conftest.mesh_path(name))
    basis = mhw.spectrum(mesh, 100, cache=False)
    rng = np.random.default_rng(6)
    for f in (mesh.vertices, rng.normal(size=basis.n), rng.normal(size=(basis.n, 4))):
        res = mhw.dwt(basis, f, mhw.wavelets.geometric_scales(10, 4, 4))
        assert res.details.shape == (4,) + f.shape
        rec = mhw.idwt(res)
        assert np.abs(rec - f).max() <= 1e-10 * np.abs(f).max()
        assert np.array_equal(mhw.idwt(res, gains=np.ones(4)), rec)
        assert np.allclose(mhw.idwt(res, gains=np.ones((4, basis.n))), rec, rtol=0, atol=1e-14 *
                           np.abs(f).max())


def test_dwt_bands_follow_eq25_and_gains_eq26(cow):
    mesh, basis = cow
    f = basis.project(mesh.vertices)  # inside the span, the spectral expression is exact
    ts = np.array([10.0, 40.0, 160.0])
    res = mhw.dwt(basis, f, ts)
    f_hat = basis.forward(f)
    prev = np.concatenate([[0.0], ts[:-1]])
    for j in range(3):
        g = np.exp(-basis.values * prev[j]) - np.exp(-basis.values * ts[j])  # Eq. 25
        assert np.allclose(res.details[j], basis.inverse(g[:, None] * f_hat), atol=1e-12)
    assert np.allclose(res.residual, basis.inverse(np.exp(-basis.values * 160)[:, None] * f_hat))
    assert np.allclose(mhw.idwt(res, gains=np.zeros(3)), res.residual)
    gains = np.array([2.0, 1.0, 0.5])
    assert np.allclose(mhw.idwt(res, gains), 2 * res.details[0] + res.details[1] +
                       0.5 * res.details[2] + res.residual)
    with pytest.raises(ValueError, match="gains"):
        mhw.idwt(res, gains=np.ones(5))
    with pytest.raises(ValueError, match="increase"):
        mhw.dwt(basis, f, [40.0, 10.0])


def test_dwt_bands_are_the_dwt_band_kernel_of_eq22_within_both_bounds(cow):
    # dwt forms band j as h_{t_{j-1}} f − h_{t_j} f (lossless by construction); applied as the
    # kernel of Eq. 22 (mhw.wavelets.dwt_band) it must agree within the two results' proven bounds
    mesh, basis = cow
    f = mesh.vertices
    ts = np.array([1.0, 4.0, 16.0, 64.0])
    res = mhw.dwt(basis, f, ts)
    bands = mhw.apply_kernel(basis, f, mhw.wavelets.dwt_band(np.r_[0.0, ts[:-1]], ts))
    err = np.sqrt((basis.mass[None, :, None] * (bands.values - res.details) ** 2).sum(axis=1))
    assert (err <= bands.bound + res.bound).all()
    assert np.abs(mhw.idwt(res) - f).max() <= 1e-12 * np.abs(f).max()


def test_figure5_truncation_accuracy_on_the_400_point_circle():
    circle = mhw.shapes.circle(400)
    full = mhw.spectrum(circle, 400, cache=False)
    # K odd keeps the cos/sin pairs of each eigenvalue whole
    fractions = [k / 400 for k in (21, 41, 81, 161, 281, 400)]
    curves = mhw.wavelets.truncation_curve(full, mhw.mexican_hat([1.0, 10.0, 100.0]), fractions)
    assert curves.shape == (3, len(fractions))
    # more eigenfunctions: more accurate, exact with all of them
    assert (np.diff(curves, axis=1) <= 1e-15).all() and (curves[:, -1] < 1e-12).all()
    # high frequencies (small t) need more eigenfunctions
    assert (curves[0, :-1] > curves[1, :-1]).all() and (curves[1, :-2] > curves[2, :-2]).all()
    # independent reference: on the uniform circle φ_k(x)² sums to a constant per
    # eigenvalue, so the relative error is the spectral tail Σ_{k≥K} λ e^{−λt} / Σ_all,
    # with the exact discrete eigenvalues (4/h²) sin²(πj/n) in normalized units (h = 1)
    j = np.arange(400)
    lam = np.sort(4 * np.sin(np.pi * j / 400) ** 2)
    for row, t in zip(curves, (1.0, 10.0, 100.0), strict=True):
        terms = lam * np.exp(-lam * t)
        tail = np.array([terms[round(q * 400):].sum() for q in fractions]) / terms.sum()
        assert np.allclose(row, tail, rtol=1e-6, atol=1e-13)


def test_bad_inputs(cow):
    mesh, basis = cow
    with pytest.raises(mhw.MhwError):  # every bad argument is an mhw error with a message
        mhw.cwt(basis, np.ones(3), [1.0])
    with pytest.raises(ValueError, match="shape"):
        mhw.cwt(basis, np.ones(3), [1.0])
    with pytest.raises(ValueError, match="positive"):
        mhw.cwt(basis, mesh.vertices, [0.0, 1.0])
    with pytest.raises(ValueError, match="NaN"):
        mhw.apply_kernel(basis, np.full(basis.n, np.nan), mhw.heat(1.0))
    with pytest.raises(TypeError, match="kernel"):
        mhw.apply_kernel(basis, mesh.vertices, lambda lam: lam)
    with pytest.raises(ValueError, match="order=1"):
        mhw.icwt(mhw.cwt(basis, mesh.vertices, [50.0], order=2))
