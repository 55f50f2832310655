"""mhw.apply_kernel: every method against a complete dense basis, the bound true and tight.

The reference is the complete eigen-system of spot.obj from dense LAPACK (all 2,930 pairs):
g(L) f exactly, to round-off. The K-pair bases are computed independently (the sliced
solver), so the bound must also cover the solver's round-off.
"""

import warnings

import numpy as np
import pytest

import mhw

KERNELS = {"heat": mhw.heat, "mexican_hat": mhw.mexican_hat, "biharmonic": mhw.biharmonic}
TIMES = (0.01, 1.0, 100.0)


@pytest.fixture(scope="module")
def spot_full(load, session_cache):
    """spot.obj and its complete basis from dense LAPACK, solved once for the module."""
    mesh = load("spot.obj")
    full = mhw.spectrum(mesh, mesh.n_vertices, cache=session_cache)  # dense: every pair
    assert full.meta["solver"] == "dense"
    return mesh, full


@pytest.fixture(scope="module")
def spot(spot_full):
    mesh, full = spot_full
    parts = {k: mhw.spectrum(mesh, k, cache=False) for k in (50, 300)}
    return mesh, full, parts


def _mnorm(mass, x):
    return np.sqrt(np.sum(mass[:, None] * x * x, axis=0)) if x.ndim == 2 else np.sqrt(mass @ x**2)


def _signals(mesh):
    rng = np.random.default_rng(0)
    return {"coordinates": mesh.vertices, "translated": mesh.vertices + [10.0, -3.0, 5.0],
            "random": rng.normal(size=mesh.n_vertices)}


def test_the_bound_holds_always_is_tight_in_the_median_and_ignores_translation(spot):
    mesh, full, parts = spot
    ratios = []
    for k, basis in parts.items():
        for name, kernel in KERNELS.items():
            for t in TIMES:
                seen = {}
                for sig, f in _signals(mesh).items():
                    ref = mhw.apply_kernel(full, f, kernel(t), method="spectral").values
                    res = mhw.apply_kernel(basis, f, kernel(t))
                    err = np.atleast_1d(_mnorm(full.mass, res.values - ref))
                    bound = np.atleast_1d(res.bound)
                    assert (err <= bound).all(), (k, name, t, sig, err, bound)
                    ratios += list(bound / np.maximum(err, 1e-300))
                    seen[sig] = (err, bound)
                # a translation changes neither the error nor the bound, but for the round-off
                # of the constants themselves (a few ulps of the translation)
                (e0, b0), (e1, b1) = seen["coordinates"], seen["translated"]
                ulps = 8 * np.finfo(float).eps * 11.6 * np.sqrt(full.mass.sum())
                np.testing.assert_allclose(b1, b0, rtol=1e-6, atol=ulps)
                np.testing.assert_allclose(e1, e0, rtol=1e-3, atol=1e-9 * np.abs(mesh.vertices).max())
    assert np.median(ratios) <= 10, np.median(ratios)


@pytest.mark.parametrize("method", ["spectral", "spatial", "hybrid"])
def test_every_method_is_within_its_bound(spot, method):
    mesh, full, parts = spot
    basis = parts[50]
    f = _signals(mesh)["random"]
    kernel = mhw.mexican_hat([0.1, 10.0])
    ref = mhw.apply_kernel(full, f, kernel, method="spectral").values
    res = mhw.apply_kernel(basis, f, kernel, method=method)
    for i in range(2):
        assert _mnorm(full.mass, res.values[i] - ref[i]) <= res.bound[i]
    assert res.method == (method, method)


def test_eigen_free_alone_from_the_operator(spot):
    mesh, full, _ = spot
    eigen_free = mhw.spectrum(mesh, 0)
    f = mesh.vertices
    for kernel in (mhw.heat(0.5), mhw.mexican_hat(2.0)):
        ref = mhw.apply_kernel(full, f, kernel, method="spectral").values
        res = mhw.apply_kernel(eigen_free, f, kernel)
        assert res.method == ("chebyshev",)
        assert (_mnorm(full.mass, res.values - ref) <= res.bound).all()
        assert (res.relative_bound <= 1e-3).all()


def test_auto_is_accurate_where_the_basis_is_not_and_warns_where_it_cannot_be(spot):
    mesh, _full, parts = spot
    basis = parts[300]
    with warnings.catch_warnings():
        warnings.simplefilter("error", mhw.MhwWarning)
        res = mhw.apply_kernel(basis, mesh.vertices, mhw.mexican_hat(0.01))
    assert res.method == ("hybrid",) and (res.relative_bound <= 1e-3).all()
    with pytest.warns(mhw.MhwWarning, match="accurate only to"):
        mhw.apply_kernel(basis, mesh.vertices, mhw.mexican_hat(0.01), method="spectral")


def test_mean_curvature_at_small_t_is_the_complete_basis_result(spot):
    """K = 300 and default settings: within 1 % (median) of the complete basis, t = 0.01 … 1."""
    mesh, full, parts = spot
    for t in (0.01, 0.1, 1.0):
        h, bound = (r := mhw.mean_curvature(parts[300], mesh, t)).values, r.bound
        ref = mhw.mean_curvature(full, mesh, t).values
        assert np.median(np.abs(h - ref) / np.abs(ref)) < 0.01, t
        assert np.sqrt(full.mass @ (np.abs(h) - np.abs(ref)) ** 2) <= bound  # for |H|
    rows, row_bound = (r := mhw.kernel_rows(parts[50], mhw.mexican_hat(0.5), [3, 700])).values, r.bound
    ref_rows = mhw.kernel_rows(full, mhw.mexican_hat(0.5), [3, 700], method="spectral").values
    assert (np.sqrt(((rows - ref_rows) ** 2) @ full.mass) <= row_bound).all()


def test_heat_kernel_signature_at_small_t_within_its_bound(spot):
    _mesh, full, parts = spot
    values, bound = (r := mhw.heat_kernel_signature(parts[300], [0.1])).values, r.bound
    ref = mhw.heat_kernel_signature(full, [0.1]).values
    assert (np.abs(values - ref) <= bound).all()
    assert (bound <= 1e-3 * ref.max()).all()  # the stated accuracy is met
    _, coarse_bound = (r := mhw.heat_kernel_signature(parts[300], [1.0], method="spectral",
                                                accuracy=0.5)).values, r.bound
    with pytest.warns(mhw.MhwWarning, match="pairs would meet it"):  # never silent
        mhw.heat_kernel_signature(parts[50], [1.0], method="spectral")
    assert (np.abs(mhw.heat_kernel_signature(parts[300], [1.0], method="spectral", accuracy=0.5).values
                   - mhw.heat_kernel_signature(full, [1.0]).values) <= coarse_bound).all()


def test_constants_are_exact_on_every_component():
    """Two spheres apart: a constant on each is left as it is by the heat kernel and killed
    by the wavelet, exactly, whatever the basis holds."""
    a, b = mhw.shapes.icosphere(2), mhw.shapes.icosphere(2)
    two = mhw.Mesh(np.vstack([a.vertices, b.vertices + [5.0, 0, 0]]),
                   np.vstack([a.faces, b.faces + a.n_vertices]))
    basis = mhw.spectrum(two, 12, cache=False)
    f = np.r_[np.full(a.n_vertices, 3.0), np.full(b.n_vertices, -7.0)]
    with warnings.catch_warnings():  # nothing to filter: nothing to warn about
        warnings.simplefilter("error", mhw.MhwWarning)
        heat = mhw.apply_kernel(basis, f, mhw.heat(0.3))
        wave = mhw.apply_kernel(basis, f, mhw.mexican_hat(0.3))
    np.testing.assert_allclose(heat.values, f, rtol=1e-13)
    assert np.abs(wave.values).max() < 1e-12 and wave.bound < 1e-12


def test_the_k_a_diagonal_warning_names_does_meet_the_accuracy(load):
    """The warning's K is checked by computing with it: its proven bound is within the accuracy."""
    import re
    import warnings

    mesh = load("spot.obj")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mhw.heat_kernel_signature(mhw.spectrum(mesh, 100, cache=False), [12.0], method="spectral")
    message = str(next(w.message for w in caught if issubclass(w.category, mhw.MhwWarning)))
    k = int(re.search(r"K=(\d+) pairs", message).group(1))
    assert k > 100
    values, bound = (r := mhw.heat_kernel_signature(mhw.spectrum(mesh, k, cache=False), [12.0])).values, r.bound
    assert bound.max() <= 1e-3 * np.abs(values).max()


def test_auto_grows_the_pairs_where_that_is_cheaper_and_meets_the_accuracy(spot_full):
    """K = 100 cannot give the HKS of spot at t = 12 to 1e-3; adding the rest eigen-free would take
    n columns of a polynomial, more pairs a fraction of a second: the route computes more pairs,
    once, into the spectrum's memo (the caller's K stays 100), and the result is within its bound
    of the complete basis and within the accuracy."""
    mesh, full = spot_full
    spectrum = mhw.spectrum(mesh, 100, cache=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", mhw.MhwWarning)
        values, bound = (r := mhw.heat_kernel_signature(spectrum, [12.0], units="normalized")).values, r.bound
    assert spectrum.k == 100 and spectrum.values.shape == (100,)
    assert spectrum.extended_k > 100  # the route used more pairs than the caller holds
    assert bound.max() <= 1e-3 * np.abs(values).max()
    ref = mhw.heat_kernel_signature(full, [12.0], units="normalized", method="spectral").values
    assert (np.abs(values - ref) <= bound).all()
    memo = dict(spectrum._memo.spectra)
    # a repeated call: the memo serves it
    again = mhw.heat_kernel_signature(spectrum, [12.0], units="normalized").values
    assert spectrum._memo.spectra == memo and spectrum.k == 100
    assert np.array_equal(again, values)


@pytest.fixture(scope="module")
def bumpy_full():
    from conftest import bumpy_sphere

    mesh = bumpy_sphere(3, 0.15)  # 642 vertices, curved, not symmetric
    return mesh, mhw.spectrum(mesh, mesh.n_vertices, cache=False)  # dense: every pair


@pytest.mark.parametrize("method", ["spectral", "spatial", "hybrid", "chebyshev", "auto"])
def test_every_method_of_the_diagonal_is_within_its_bound(bumpy_full, method):
    """θ(x, x) by each route against the complete basis: the per-vertex bound holds everywhere,
    and the routes that add the rest (hybrid, chebyshev) meet the accuracy where K = 40 cannot."""
    mesh, full = bumpy_full
    kernel = mhw.mexican_hat([0.5, 4.0])
    ref = np.atleast_2d(kernel(full.values)) @ (full.vectors**2).T  # Σ over all n pairs
    part = mhw.spectrum(mesh, 40, cache=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mhw.MhwWarning)
        res = mhw.kernel_diagonal(part, kernel, method=method)
    assert (np.abs(res.values - ref) <= res.bound).all()
    if method in ("hybrid", "chebyshev"):
        assert res.method == (method, method)
        assert (res.relative_bound <= 1e-3).all(), res.relative_bound
        assert (np.abs(res.values - ref).max(axis=1) <= 1e-3 * np.abs(ref).max(axis=1)).all()


def test_kernel_diagonal_and_kernel_rows_agree_at_the_rows_centres(load):
    """Issue 27's example: rocker-arm, K = 100, the MHW at t = 40. The default diagonal and the default
    rows are two routes to θ(x, x) at a row's centre; they agree within their bounds (the row's
    M-norm bound gives |θ(x, x) − row(x)| ≤ bound / √m_x), both are within 1e-3 of the largest
    value, and the diagonal's bound is no larger than a tenth of the value at these vertices."""
    mesh = load("rocker-arm.obj")
    centres = [0, 2500, 5000, 7500]
    kern = mhw.mexican_hat(40.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", mhw.MhwWarning)
        diag = mhw.kernel_diagonal(mhw.spectrum(mesh, 100), kern)
        rows, row_bound = (r := mhw.kernel_rows(mhw.spectrum(mesh, 100), kern, centres)).values, r.bound
    s = mhw.spectrum(mesh, 100)
    at_centre = rows[np.arange(len(centres)), centres]
    gap = np.abs(diag.values[centres] - at_centre)
    assert (gap <= diag.bound[centres] + row_bound / np.sqrt(s.mass[centres])).all()
    assert diag.bound.max() <= 1e-3 * diag.reference
    assert (diag.bound[centres] <= 0.1 * np.abs(diag.values[centres])).all()


@pytest.mark.parametrize("order", [0, 1, 2])
def test_the_diagonal_bound_is_within_ten_times_the_true_error(bumpy_full, order):
    """Issue 27's criterion on a mesh whose complete basis is cheap: K = 100 of 642 pairs, t from a
    quarter of Sun et al.'s lower end to twice it (where what the pairs leave out sets the bound):
    the bound is at least the true error at every vertex and at most 10× it in the median."""
    mesh, full = bumpy_full
    part = mhw.spectrum(mesh, 100, cache=False)
    sun = 4 * np.log(10) / part.values[-1]
    for factor in (0.25, 0.5, 1.0, 2.0):
        t = factor * sun
        kern = mhw.heat(t) if order == 0 else mhw.mexican_hat(t, order)
        exact = mhw.kernel_diagonal(full, kern, method="spectral").values
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mhw.MhwWarning)
            res = mhw.kernel_diagonal(part, kern, method="spectral")
        err = np.abs(res.values - exact)
        assert (res.bound >= err).all()
        assert np.median(res.bound / err) <= 10.0, (factor, np.median(res.bound / err))
