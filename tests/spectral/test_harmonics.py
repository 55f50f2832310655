"""mhw.spectral.harmonics: what the Spectrum says about its pairs' errors and what they leave out,
against a complete dense basis (LAPACK)."""

import numpy as np
import pytest
import scipy.linalg as la

import mhw
from mhw.spectral.accuracy import NEXT_REACH


@pytest.fixture(scope="module")
def bumpy():
    from conftest import bumpy_sphere

    mesh = bumpy_sphere(3, 0.15)  # 642 vertices, curved, no symmetry
    op = mhw.laplace_beltrami(mesh)
    w, y = la.eigh(op.symmetric().toarray())
    return mesh, op, np.maximum(w, 0.0), y / np.sqrt(op.mass)[:, None]


def test_tail_weights_bound_what_the_pairs_leave_out(bumpy):
    """w(x) ≥ Σ_{k≥K} φ_k(x)² / (λ_k − σ) at every vertex, within 1e-6 of it, for both σ below λ_K."""
    mesh, _, lam, phi = bumpy
    spec = mhw.spectrum(mesh, 100, cache=False)
    held = spec.tail_weights()
    assert len(held) == 2
    assert spec.values[-1] <= spec.lambda_next() <= lam[100]  # proven by inertia; here in the gap above
    reach = NEXT_REACH * spec.values[-1]  # where the search for λ_K stops
    if lam[100] >= reach:
        assert spec.lambda_next() == pytest.approx(reach, rel=1e-12)
    else:  # bisection to 1.5 %
        assert spec.lambda_next() >= lam[100] / 1.015
    for sigma, weights in held:
        assert 0.9 * spec.lambda_next() <= sigma < spec.lambda_next()
        exact = (phi[:, 100:] ** 2 / (lam[100:] - sigma)[None, :]).sum(axis=1)
        assert (weights >= exact).all()
        assert (weights <= exact * (1 + 1e-6) + 1e-12 * exact.max()).all()
    assert spec.tail_weights() is held  # computed once


def test_tail_weights_are_none_when_nothing_is_left_out(bumpy):
    mesh, *_ = bumpy
    assert mhw.spectrum(mesh, mesh.n_vertices, cache=False).tail_weights() == []
    assert mhw.Spectrum(mhw.laplace_beltrami(mesh)).tail_weights() == []


def test_error_angles_and_eigenvalue_errors_hold_against_lapack(bumpy):
    """Each computed pair against LAPACK's: the eigenvalue within value_errors (plus LAPACK's own
    round-off), the vector within its angle where its eigenvalue is simple (no cluster to mix in)."""
    mesh, op, lam, phi = bumpy
    spec = mhw.spectrum(mesh, 80, cache=False)
    angles, _ = spec.vector_errors()
    lapack = 8 * np.finfo(float).eps * op.lambda_max
    assert (np.abs(spec.values - lam[:80]) <= spec.value_errors() + lapack).all()
    gaps = np.minimum(np.abs(np.diff(lam[:81]))[:80], np.abs(np.diff(lam[:81], prepend=-np.inf))[:80])
    simple = np.flatnonzero(gaps > 1e-6)[1:]
    sign = np.sign(np.einsum("nk,n,nk->k", spec.vectors[:, simple], op.mass, phi[:, simple]))
    diff = spec.vectors[:, simple] - sign * phi[:, simple]
    distance = np.sqrt(np.einsum("nk,n,nk->k", diff, op.mass, diff))  # = 2 sin(θ/2) ≤ √2 sin θ
    assert (distance <= np.sqrt(2) * (angles[simple] + lapack / gaps[simple])).all()
    assert np.median(distance / (np.sqrt(2) * angles[simple])) > 1e-3  # and not absurdly loose
