"""Shape signatures: ψ_t(x, x) and the HKS, invariances and stability under bending."""

import warnings

import numpy as np
import pytest

import mhw

SCALES = [5.0, 20.0, 80.0]


def test_invariant_to_rigid_motion_scale_and_renumbering(load):
    mesh = load("spot.obj")  # no symmetry: no eigenspace is split by the truncation
    basis = mhw.spectrum(mesh, 120, cache=False)
    sig = mhw.mhw_signature(basis, SCALES, units="normalized").values
    hks = mhw.heat_kernel_signature(basis, SCALES, divide_by_trace=True).values
    physical = mhw.heat_kernel_signature(basis, SCALES).values
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    perm = rng.permutation(mesh.n_vertices)
    moved = mhw.Mesh((mesh.vertices @ q.T * 0.2 + 7.0)[perm], np.argsort(perm)[mesh.faces])
    b2 = mhw.spectrum(moved, 120, cache=False)
    assert np.allclose(mhw.mhw_signature(b2, SCALES, units="normalized").values[:, np.argsort(perm)], sig,
                       rtol=1e-6)
    # physical values of a shape scaled by 0.2: 1/area grows by 1/0.2²
    assert np.allclose(mhw.heat_kernel_signature(b2, SCALES).values[:, np.argsort(perm)], physical / 0.04,
                       rtol=1e-6)
    assert np.allclose(mhw.heat_kernel_signature(b2, SCALES, divide_by_trace=True).values[:, np.argsort(perm)],
                       hks, rtol=1e-6)
    assert sig.shape == (3, mesh.n_vertices)


def test_matches_the_kernel_diagonal_and_normalization():
    mesh = mhw.shapes.icosphere(3)
    basis = mhw.spectrum(mesh, 50, cache=False)
    d = mhw.kernel_diagonal(basis, mhw.mexican_hat(20.0)).values
    assert np.allclose(mhw.mhw_signature(basis, 20.0, units="normalized").values[0], d)
    norm = mhw.heat_kernel_signature(basis, SCALES, divide_by_trace=True).values
    assert np.allclose(norm @ basis.mass, 1.0)  # unit integral per scale
    # on the sphere the signature is constant (homogeneous space)
    hks = mhw.heat_kernel_signature(basis, [10.0]).values
    assert np.ptp(hks) < 5e-3 * hks.mean()


def test_stable_under_near_isometric_bending():
    flat = mhw.shapes.rectangle(2.0, 1.0, 61, 31)
    x, y = flat.vertices[:, 0], flat.vertices[:, 1]
    radius = 1.0  # roll the strip onto a cylinder: an isometry of the continuous surface
    bent = flat.with_vertices(np.column_stack([radius * np.sin(x / radius), y,
                                               radius * (1 - np.cos(x / radius))]))
    s_flat = mhw.heat_kernel_signature(mhw.spectrum(flat, 150, cache=False), SCALES).values
    s_bent = mhw.heat_kernel_signature(mhw.spectrum(bent, 150, cache=False), SCALES).values
    rel = np.abs(s_bent - s_flat).max() / np.abs(s_flat).max()
    assert rel < 0.02
    # whereas a non-isometric stretch changes it a lot
    stretched = flat.with_vertices(flat.vertices * [1.0, 2.0, 1.0])
    s_str = mhw.heat_kernel_signature(mhw.spectrum(stretched, 150, cache=False), SCALES).values
    assert np.abs(s_str - s_flat).max() / np.abs(s_flat).max() > 10 * rel


def test_physical_units_match_the_signature_written_out_from_libigl_matrices():
    """Physical values: the HKS from the un-normalized cotangent problem S φ = λ M φ (dense)."""
    import igl
    import scipy.linalg as la

    mesh = mhw.shapes.icosphere(2, radius=3.0)
    s = -igl.cotmatrix(mesh.vertices, mesh.faces).toarray()
    m = igl.massmatrix(mesh.vertices, mesh.faces, igl.MASSMATRIX_TYPE_VORONOI).diagonal()
    lam, phi = la.eigh(s, np.diag(m))  # M-orthonormal in the mesh's own areas
    basis = mhw.spectrum(mesh, mesh.n_vertices, cache=False)
    t = 2.0  # normalized; the physical time is t · area_unit
    ref = (np.exp(-lam * t * basis.area_unit) * phi**2).sum(axis=1)
    np.testing.assert_allclose(mhw.heat_kernel_signature(basis, [t]).values[0], ref, rtol=1e-8)
    psi = (lam * np.exp(-lam * t * basis.area_unit) * phi**2).sum(axis=1)
    np.testing.assert_allclose(mhw.mhw_signature(basis, [t]).values[0], psi, rtol=1e-8, atol=1e-12 * psi.max())
    normalized = mhw.heat_kernel_signature(basis, [t], units="normalized").values[0]
    np.testing.assert_allclose(normalized, ref * basis.area_unit, rtol=1e-8)


# -- descriptors for matching (issue 16): each against its formula written out on a dense eigh ---------

def _dense_pairs(mesh, basis):
    """All pairs of the mesh in the basis' normalized units, from libigl's matrices and LAPACK."""
    import igl
    import scipy.linalg as la

    s = -igl.cotmatrix(mesh.vertices, mesh.faces).toarray()
    m = igl.massmatrix(mesh.vertices, mesh.faces, igl.MASSMATRIX_TYPE_VORONOI).diagonal()
    lam, phi = la.eigh(s, np.diag(m))  # M-orthonormal in the mesh's own areas
    lam = np.maximum(lam, 0.0) * basis.area_unit  # λ in 1/normalized area
    return lam, phi**2 * basis.area_unit  # φ² per normalized area


@pytest.fixture(scope="module")
def small():
    from conftest import bumpy_sphere

    mesh = bumpy_sphere(2, 0.15)  # 162 vertices, no symmetry
    return mesh, mhw.spectrum(mesh, mesh.n_vertices, cache=False), mhw.spectrum(mesh, 40, cache=False)


def test_wave_kernel_signature_is_aubrys_formula(small):
    mesh, full, _ = small
    lam, phi2 = _dense_pairs(mesh, full)
    count, variance = 50, 7.0
    e1, ek = np.log(lam[1]), np.log(lam[-1])  # λ_2, the first non-zero, and λ_K
    sigma = variance * (ek - e1) / count
    energies = np.linspace(e1 + 2 * sigma, ek - 2 * sigma, count)
    with np.errstate(divide="ignore"):
        g = np.where(lam > 1e-9, np.exp(-((energies[:, None] - np.log(lam)[None, :]) ** 2) / (2 * sigma**2)), 0)
    ref = (g @ phi2.T) / g.sum(axis=1)[:, None]
    e, s = mhw.apps.signatures.wks_energies(full, count)
    np.testing.assert_allclose(e, energies, rtol=1e-8)
    assert s == pytest.approx(sigma, rel=1e-8)
    wks, bound = (r := mhw.apps.wave_kernel_signature(full, count=count)).values, r.bound
    np.testing.assert_allclose(wks, ref, rtol=1e-7, atol=1e-10 * ref.max())
    assert bound.max() < 1e-6 * ref.max()  # a complete basis: only the solver's floor


def test_truncated_wks_is_the_wks_of_its_pairs_and_bounds_the_complete_one(small):
    mesh, full, part = small
    lam, phi2 = _dense_pairs(mesh, full)
    energies = np.linspace(np.log(lam[3]), np.log(lam[39]), 12)
    sigma = 0.3
    log_lam = np.log(np.maximum(lam, 1e-300))
    g = np.where(lam > 1e-9, np.exp(-((energies[:, None] - log_lam) ** 2) / (2 * sigma**2)), 0)
    k = part.k
    of_pairs = (g[:, :k] @ phi2[:, :k].T) / g[:, :k].sum(axis=1)[:, None]
    complete = (g @ phi2.T) / g.sum(axis=1)[:, None]
    wks, bound = (r := mhw.apps.wave_kernel_signature(part, energies, sigma=sigma)).values, r.bound
    np.testing.assert_allclose(wks, of_pairs, rtol=1e-6, atol=1e-9 * of_pairs.max())
    assert (np.abs(complete - wks) <= bound + 1e-12).all()
    assert np.isinf(bound).any() or bound.max() > 1e-3 * wks.max()  # the top energies are truncated


def test_multiscale_mhw_and_scaled_hks_are_the_normalized_diagonals(small):
    mesh, full, part = small
    lam, phi2 = _dense_pairs(mesh, full)
    ts = np.geomspace(2.0, 60.0, 9)
    psi = lam[None, :] * np.exp(-np.outer(ts, lam))
    ref = (psi @ phi2.T) / psi.sum(axis=1)[:, None]
    np.testing.assert_allclose(mhw.apps.multiscale_mhw(full, ts).values, ref, rtol=1e-7)
    h = np.exp(-np.outer(ts, lam))
    np.testing.assert_allclose(mhw.heat_kernel_signature(full, ts, divide_by_trace=True).values,
                               (h @ phi2.T) / h.sum(axis=1)[:, None], rtol=1e-7)
    # truncated: the bound of the normalized value covers the complete operator's
    val, bound = (r := mhw.apps.multiscale_mhw(part, ts, method="spectral")).values, r.bound
    assert (np.abs(ref - val) <= bound * (1 + 1e-9) + 1e-14).all()
    assert bound[0].max() > bound[-1].max()  # the small scales are the truncated ones


def test_scale_invariant_hks_is_bronstein_kokkinos_formula(small):
    mesh, full, part = small
    lam, phi2 = _dense_pairs(mesh, full)
    ts = 3.0 * 2.0 ** (np.arange(64) / 16)
    h = np.exp(-np.outer(ts, lam)) @ phi2.T
    d = np.log(h[1:]) - np.log(h[:-1])
    ref = np.abs(np.fft.fft(d, axis=0))[:6]
    np.testing.assert_allclose(mhw.apps.scale_invariant_hks(full, ts).values, ref, rtol=1e-6, atol=1e-9)
    val, bound = (r := mhw.apps.scale_invariant_hks(part, ts, method="spectral")).values, r.bound
    assert (np.abs(ref - val) <= bound * (1 + 1e-9) + 1e-12).all()


def test_scale_invariant_hks_turns_a_uniform_scaling_into_a_shift(load):
    """Bronstein and Kokkinos' argument, step by step: a shape 2^{1/4}× larger has √2× the area,
    so on physical times T_j = c·2^{j/16} its HKS is A's eight samples earlier over √2; the
    log-difference removes the factor (exactly), and on windows that move with the scale the
    SI-HKS is the same. (On one fixed window it is not: the shift changes the window's ends;
    README gives the measured size of that.)"""
    mesh = load("spot.obj")
    a = mhw.spectrum(mesh, 150, cache=False)
    b = mhw.spectrum(mesh.with_vertices(mesh.vertices * 2.0 ** 0.25), 150, cache=False)
    physical = a.area_unit * 80.0 * 2.0 ** (np.arange(120) / 16)
    h_a = mhw.heat_kernel_signature(a, physical / a.area_unit).values
    h_b = mhw.heat_kernel_signature(b, physical / b.area_unit).values
    np.testing.assert_allclose(h_b[8:], h_a[:-8] / np.sqrt(2.0), rtol=1e-6)
    d_a, d_b = np.diff(np.log(h_a), axis=0), np.diff(np.log(h_b), axis=0)
    np.testing.assert_allclose(d_b[8:], d_a[:-8], atol=1e-6)
    si_a = mhw.apps.scale_invariant_hks(a, physical[:-8] / a.area_unit).values
    si_b = mhw.apps.scale_invariant_hks(b, physical[8:] / b.area_unit).values
    np.testing.assert_allclose(si_b, si_a, rtol=1e-5, atol=1e-8)


def test_signature_scales_span_suns_range_and_every_value_is_the_complete_operators(small):
    """Sun et al.'s range, 4 ln 10 / λ_K to 4 ln 10 / λ_2, for the HKS; the MHW's from where its
    kernel at λ_K is 1e-4 of its peak; and the default signatures at every scale of it within
    1e-3 of the complete basis's largest value (here 40 of 162 pairs), and within their bound."""
    _, full, part = small
    lam = part.values
    lam_2 = lam[lam > 1e-9][0]
    ts = mhw.apps.signature_scales(part, 30)
    np.testing.assert_allclose([ts[0], ts[-1]], [4 * np.log(10) / lam[-1], 4 * np.log(10) / lam_2], rtol=1e-12)
    assert np.allclose(np.diff(np.log(ts)), np.log(ts[1] / ts[0]))  # geometric
    for order in (1, 2):
        t0 = mhw.apps.signature_scales(part, 5, order=order)[0]
        kern = mhw.mexican_hat(t0, order)
        assert float(kern(lam[-1:])[0]) == pytest.approx(1e-4 * float(kern.sup(0.0)), rel=1e-6)
    with warnings.catch_warnings():
        warnings.simplefilter("error", mhw.MhwWarning)
        for order in (0, 1):
            scales = mhw.apps.signature_scales(part, 8, order=order)
            sig = mhw.heat_kernel_signature if order == 0 else mhw.mhw_signature
            res = sig(mhw.spectrum(part.operator, 40, cache=False), scales, units="normalized")
            got, bound = res.values, res.bound
            ref = sig(full, scales, units="normalized", method="spectral").values
            err = np.abs(got - ref)
            dense = 1e-13 * np.abs(ref).max(axis=1, keepdims=True)  # the dense reference's own round-off
            assert (err <= bound + dense).all()
            assert (err.max(axis=1) <= 1e-3 * np.abs(ref).max(axis=1)).all()


def test_descriptor_arguments_are_checked(small):
    _, _, part = small
    with pytest.raises(mhw.InputError, match="geometric"):
        mhw.apps.scale_invariant_hks(part, [1.0, 2.0, 5.0, 6.0])
    with pytest.raises(mhw.InputError, match="sigma"):
        mhw.apps.wave_kernel_signature(part, [0.0, 0.5], sigma=-1.0)
    with pytest.raises(mhw.InputError, match="sigma"):
        mhw.apps.wave_kernel_signature(part, [0.5])
    with pytest.raises(mhw.errors.InputTypeError):
        mhw.apps.multiscale_mhw(part.vectors)
    with pytest.raises(mhw.InputError, match="count"):
        mhw.apps.signature_scales(part, 0)


def test_wks_and_scaled_hks_agree_with_pyfm(small):
    """pyFM (Magnet's functional-maps package) as an independent implementation, fed our pairs."""
    from pyFM.signatures.HKS_functions import HKS
    from pyFM.signatures.WKS_functions import auto_WKS

    _, _, part = small
    lam, phi = part.values, np.asarray(part.vectors)
    # pyFM's automatic energies and σ are Aubry et al.'s as we read them (its WKS drops λ = 0)
    np.testing.assert_allclose(mhw.apps.wave_kernel_signature(part, count=30).values, auto_WKS(lam, phi, 30).T,
                               rtol=1e-8, atol=1e-12)
    ts = np.geomspace(3.0, 40.0, 7)
    np.testing.assert_allclose(mhw.heat_kernel_signature(part, ts, divide_by_trace=True, method="spectral").values,
                               HKS(lam, phi, ts, scaled=True).T, rtol=1e-10)


def test_wrong_scale_arguments_are_named(small):
    """Found by a newcomer: each wrong argument of the scale functions is answered in its own words."""
    _, _, part = small
    with pytest.raises(mhw.InputError, match="order must be a finite number ≥ 0"):
        mhw.apps.finest_scale(10.0, order=-1)
    with pytest.raises(mhw.InputError, match="order must be a finite number"):
        mhw.apps.finest_scale(10.0, order=float("nan"))
    with pytest.raises(mhw.InputError, match="finite positive"):
        mhw.apps.finest_scale(float("inf"))
    with pytest.raises(mhw.InputError, match="order must be"):
        mhw.apps.signature_scales(part, 5, order=-2)
    with pytest.raises(mhw.InputError, match="steps must be a positive integer"):
        mhw.apps.scale_invariant_hks(part, steps=0)
    with pytest.raises(mhw.InputError, match="energies must be finite"):
        mhw.apps.wave_kernel_signature(part, [float("nan"), 1.0])
    with pytest.raises(mhw.InputError, match="at least 29 energies"):  # 2 margins of 2σ, σ = 7 steps
        mhw.apps.wave_kernel_signature(part, count=10)
    assert mhw.apps.wave_kernel_signature(part, count=29).values.shape == (29, part.n)
