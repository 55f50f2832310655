"""mhw.spectral.factor: both backends solve A − σI and count the eigenvalues below σ like dense LAPACK."""

import numpy as np
import pytest
import scipy.linalg as la

import mhw
from mhw.spectral.factor import backend, factorize


@pytest.fixture(scope="module")
def spectrum():
    op = mhw.laplace_beltrami(mhw.shapes.torus(n_major=24, n_minor=12))
    a = op.symmetric().tocsc()
    return a, la.eigvalsh(a.toarray())


@pytest.mark.parametrize("using", ["pardiso", "superlu"])
def test_solves_and_inertia_match_dense_linear_algebra(spectrum, using):
    if using == "pardiso" and backend() != "pardiso":
        pytest.fail("MKL PARDISO does not load: `mkl` is a dependency of mhw on x86-64")
    a, w = spectrum
    rng = np.random.default_rng(3)
    for sigma in (-1e-3, 0.5 * (w[10] + w[11]), 0.5 * (w[100] + w[101])):
        f = factorize(a, sigma, using=using)
        assert f.below == int(np.sum(w < sigma))  # Sylvester's count against LAPACK's spectrum
        b = rng.standard_normal((a.shape[0], 3))
        x = f.solve(b)
        r = a @ x - sigma * x - b
        assert np.abs(r).max() <= 1e-9 * np.abs(b).max() * max(1.0, np.abs(1 / (w - sigma)).max())
        assert np.allclose(f.solve(b[:, 0]), x[:, 0], rtol=1e-10, atol=1e-12)
        f.close()


def test_a_zero_diagonal_pivot_is_factorized_with_two_by_two_pivots(spectrum):
    """PARDISO starts with 1×1 pivots (a Laplacian's shifted form needs no others); where one
    must be perturbed (a zero diagonal inside a symmetric 2×2 block), the factorization is
    redone with Bunch–Kaufman's 2×2 pivots: the inertia is exact and the solve accurate,
    against dense LAPACK."""
    if backend() != "pardiso":
        pytest.fail("MKL PARDISO does not load: `mkl` is a dependency of mhw on x86-64")
    import scipy.sparse as sp

    dense = np.diag([0.0, 0.0, 2.0, 3.0, 4.0, 5.0])
    dense[0, 1] = dense[1, 0] = 1.0  # eigenvalues ±1: no usable 1×1 pivot at σ = 0
    dense[2, 3] = dense[3, 2] = 0.5
    f = factorize(sp.csc_matrix(dense), 0.0, using="pardiso")
    assert f.pivots == "bunch-kaufman"
    assert f.below == int(np.sum(la.eigvalsh(dense) < 0)) == 1
    b = np.arange(1.0, 7.0)
    np.testing.assert_allclose(f.solve(b), la.solve(dense, b), rtol=1e-12)
    f.close()
    a, w = spectrum  # the mesh operator keeps its 1×1 pivots, and its exact count
    f = factorize(a, 0.5 * (w[10] + w[11]), using="pardiso")
    assert f.pivots == "1x1" and f.below == 11
    f.close()


def test_a_singular_shift_is_an_error_or_a_withheld_count(spectrum):
    """At an eigenvalue A − σI is singular: each backend either refuses in words that name the pivot
    or the shift, or factorizes and gives no count or a count that is right on one side of the
    eigenvalue; and the same backend counts exactly a shift just beside it (it is not simply broken)."""
    a, w = spectrum
    for using in ("pardiso", "superlu"):
        try:
            f = factorize(a, float(w[5]), using=using)  # an eigenvalue: A − σI is singular
        except RuntimeError as exc:  # either outcome is allowed, and each has its check
            assert "singular" in str(exc) or "zero pivot" in str(exc), (using, str(exc))  # noqa: PT017
        else:
            assert f.below is None or f.below in (int(np.sum(w < w[5] * (1 - 1e-9))),
                                                  int(np.sum(w < w[5] * (1 + 1e-9)))), (using, f.below)
            f.close()
        beside = 0.5 * (w[5] + w[w > w[5] * (1 + 1e-9)][0])
        g = factorize(a, float(beside), using=using)
        assert g.below == int(np.sum(w < beside)), using
        g.close()


def test_unknown_backend_is_named(monkeypatch):
    monkeypatch.setenv("MHW_FACTOR", "cholmod")
    with pytest.raises(mhw.InputError, match="MHW_FACTOR"):
        backend()


def test_inverse_diagonal_is_dense_linear_algebras(spectrum):
    """Selected inversion against numpy's dense inverse, below, inside and far inside the spectrum
    (an indefinite A − σI), on a torus whose factor has supernodes of many widths."""
    from mhw.spectral.factor import inverse_diagonal

    a, w = spectrum
    dense = a.toarray()
    for sigma in (-0.5, 0.5 * (w[40] + w[41]), 0.5 * (w[200] + w[201])):
        diag, err = inverse_diagonal(a, sigma)
        exact = np.diag(np.linalg.inv(dense - sigma * np.eye(a.shape[0])))
        assert np.abs(diag - exact).max() <= 1e-8 * np.abs(exact).max()
        assert 0 <= err <= 1e-8


def test_inverse_diagonal_at_an_eigenvalue_is_an_error():
    from mhw.spectral.factor import inverse_diagonal

    op = mhw.laplace_beltrami(mhw.shapes.icosphere(2))
    with pytest.raises(RuntimeError, match="σ"):
        inverse_diagonal(op.symmetric(), 0.0)  # the constants: A itself is singular
