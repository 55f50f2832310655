"""Eigen-free kernels: g(L) f by Chebyshev polynomials of the sparse operator (Hammond et al. 2011).

A truncated eigenbasis is inaccurate at small t (Fig. 5) and costs a whole
eigen-solve before the first result. For L = M⁻¹S, whose symmetric form
A = M^{-1/2} S M^{-1/2} has its spectrum in [0, λ_max], a polynomial p with
``|g(λ) − p(λ)| ≤ ε`` on [0, λ_max] gives

    ‖g(L) f − p(L) f‖_M ≤ ε ‖f‖_M,

a rigorous bound in the mass norm (the reported bounds add a floating-point
allowance of ``ROUNDING · sup|g| · ‖f‖_M``). p is the Chebyshev interpolant of g, of the
smallest degree whose error, measured on a fine grid, is below the tolerance;
p(L) f costs one sparse product per degree. λ_max is bounded by Gershgorin's
theorem (the largest absolute row sum of A), so the bound holds without any
eigen-solve.

The hybrid (:func:`hybrid_convolve`) takes the low band from an eigenbasis
exactly and applies p only to the rest, f − P_K f; its error is then
``sup_{λ ≥ λ_K} |g − p| · ‖f − P_K f‖_M``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from mhw.eigen import Eigenbasis, mass_norm
from mhw.errors import InputError
from mhw.kernels import Kernel
from mhw.operator import LaplaceBeltrami, one_norm

__all__ = ["ChebyshevResult", "lambda_max_bound", "chebyshev_coefficients", "apply_kernel",
           "hybrid_convolve"]

MAX_DEGREE = 5000
#: Floating-point allowance added to every bound, relative to sup|g|·‖f‖_M.
ROUNDING = 100 * np.finfo(np.float64).eps


@dataclass(frozen=True)
class ChebyshevResult:
    """g(L) f with its error bound.

    ``values``: (n[, c]) for a single-scale kernel, (T, n[, c]) for T scales.
    ``error_bound``: the M-norm bound per scale, (T,) or () — absolute, in the
    units of f. ``degree``: the polynomial degree used per scale.
    """

    values: np.ndarray
    error_bound: np.ndarray
    degree: np.ndarray


def lambda_max_bound(op: LaplaceBeltrami) -> float:
    """An upper bound of the largest eigenvalue: ‖A‖₁ of the symmetric form (Gershgorin)."""
    return one_norm(op.symmetric())


def chebyshev_coefficients(g, lam_max: float, degree: int) -> np.ndarray:
    """Coefficients c_0..c_m of the Chebyshev interpolant of g on [0, lam_max].

    ``g`` maps an array of λ to values of the same shape (or (T, len)).
    Returns (T, m+1) (T = 1 for a scalar kernel).
    """
    m = int(degree)
    j = np.arange(m + 1)
    theta = np.pi * (j + 0.5) / (m + 1)
    lam = (np.cos(theta) + 1.0) * lam_max / 2.0
    vals = np.atleast_2d(g(lam))  # (T, m+1)
    c = 2.0 / (m + 1) * vals @ np.cos(np.outer(theta, j))
    c[:, 0] /= 2.0
    return c


def _evaluate(c: np.ndarray, lam: np.ndarray, lam_max: float) -> np.ndarray:
    y = 2.0 * lam / lam_max - 1.0
    t_prev, t_cur = np.ones_like(y), y
    out = c[:, [0]] * t_prev + (c[:, [1]] * t_cur if c.shape[1] > 1 else 0.0)
    for k in range(2, c.shape[1]):
        t_prev, t_cur = t_cur, 2 * y * t_cur - t_prev
        out = out + c[:, [k]] * t_cur
    return out


def _fit(kernel: Kernel, lam_max: float, tol: float, lo: float = 0.0,
         degree: int | None = None) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """Per scale: coefficients of the lowest degree meeting ``tol`` (relative to sup|g|),
    the error sup over [lo, lam_max] (absolute) and the degree."""
    grid = np.concatenate([np.linspace(0, lam_max, 4001), np.geomspace(max(lam_max * 1e-9, 1e-300),
                                                                       lam_max, 2000)])
    grid.sort()
    g = lambda lam: np.atleast_2d(kernel(lam))  # noqa: E731
    exact = g(grid)  # (T, G)
    peak = np.abs(exact).max(axis=1)
    coeffs, errs, degs = [], [], []
    on_tail = grid >= lo
    for i in range(exact.shape[0]):
        gi = lambda lam, i=i: g(lam)[i]  # noqa: E731
        candidates = [degree] if degree is not None else \
            [d for d in (2, 4, 8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256, 384, 512, 768, 1024,
                         1536, 2048, 3072, 4096, MAX_DEGREE)]
        for d in candidates:
            c = chebyshev_coefficients(gi, lam_max, d)
            err = np.abs(_evaluate(c, grid, lam_max)[0] - exact[i])
            # the grid misses the polynomial's wiggles between points by at most the
            # size of the first dropped coefficients; add them to stay on the safe side
            tail = np.abs(chebyshev_coefficients(gi, lam_max, 2 * d + 2)[0, d + 1:]).sum()
            bound = float(err[on_tail].max() + tail)
            if bound <= tol * peak[i] or d == candidates[-1]:
                coeffs.append(c[0])
                errs.append(bound)
                degs.append(d)
                break
    return coeffs, np.array(errs), np.array(degs)


def _apply_poly(a: sp.csr_matrix, coeffs: list[np.ndarray], y: np.ndarray, lam_max: float):
    """Σ_k c_k T_k(2A/λmax − I) y for every coefficient vector, sharing the recurrence."""
    m = max(len(c) for c in coeffs)
    out = [c[0] * y for c in coeffs]
    if m == 1:
        return out
    scale = 2.0 / lam_max

    def shifted(x):  # (2A/λmax − I) x
        return scale * (a @ x) - x

    t_prev, t_cur = y, shifted(y)
    for i, c in enumerate(coeffs):
        if len(c) > 1:
            out[i] = out[i] + c[1] * t_cur
    for k in range(2, m):
        t_prev, t_cur = t_cur, 2.0 * shifted(t_cur) - t_prev
        for i, c in enumerate(coeffs):
            if len(c) > k:
                out[i] = out[i] + c[k] * t_cur
    return out


def apply_kernel(op: LaplaceBeltrami, kernel: Kernel, f, *, tol: float = 1e-8,
                 degree: int | None = None) -> ChebyshevResult:
    """g(L) f for L = M⁻¹S without an eigen-solve, with an M-norm error bound.

    ``tol`` is relative to sup|g| per scale: the degree is raised until
    sup_{[0, λ_max]} |g − p| ≤ tol · sup |g| (or ``degree`` is used as given).
    ``error_bound`` is that sup times ‖f‖_M. ``f`` is (n,) or (n, c).
    """
    f = np.asarray(f, dtype=np.float64)
    if f.shape[0] != op.n:
        raise InputError(f"f must have {op.n} rows, got {f.shape}")
    a = op.symmetric().tocsr()
    lam_max = one_norm(a)
    coeffs, err, degs = _fit(kernel, lam_max, tol, degree=degree)
    sq = np.sqrt(op.mass) if f.ndim == 1 else np.sqrt(op.mass)[:, None]
    outs = _apply_poly(a, coeffs, f * sq, lam_max)
    vals = np.stack([o / sq for o in outs])
    fnorm = float(np.linalg.norm(mass_norm(op.mass, f)))  # over all channels together
    peak = np.atleast_1d(np.asarray(kernel.sup(0.0), dtype=np.float64))
    bound = err * fnorm + ROUNDING * peak * fnorm
    if kernel.single:
        return ChebyshevResult(vals[0], bound[0], degs[0])
    return ChebyshevResult(vals, bound, degs)


def hybrid_convolve(basis: Eigenbasis, op: LaplaceBeltrami, kernel: Kernel, f, *,
                    tol: float = 1e-8) -> ChebyshevResult:
    """g(L) f with the low band from ``basis`` (exact) and the rest by Chebyshev.

    Per scale: where the basis alone already meets ``tol`` (the truncation bound
    of Theorem 5 relative to sup|g|·‖f‖_M), the spectral result is used with
    degree 0; elsewhere p(L) is applied to f − P_K f. ``error_bound`` is the
    M-norm bound: sup_{λ ≥ λ_K}|g − p| · ‖f − P_K f‖_M (or the truncation bound).
    """
    from mhw.transforms import _scale_bound, _synthesize

    f = np.asarray(f, dtype=np.float64)
    f_hat = basis.forward(f)  # once: the low band, the rest and the bound all use it
    out = _synthesize(basis, np.atleast_2d(kernel(basis.values)), f_hat)  # (T, n[, c])
    rest = f - basis.inverse(f_hat)
    rest_norm = mass_norm(op.mass, rest)
    f_norm = mass_norm(op.mass, f)
    trunc = _scale_bound(basis, kernel, f, f_hat)
    trunc = trunc.reshape(trunc.shape[0], -1).max(axis=1)
    peak = np.atleast_1d(np.asarray(kernel.sup(0.0)))
    need = trunc > tol * peak * np.max(f_norm)
    bound = trunc.astype(float).copy()
    degs = np.zeros(out.shape[0], dtype=int)
    if need.any():
        a = op.symmetric().tocsr()
        lam_max = one_norm(a)
        idx = np.flatnonzero(need)
        sub = kernel[idx] if kernel.scales is not None else kernel
        coeffs, err, d = _fit(sub, lam_max, tol, lo=float(basis.values[-1]))
        sq = np.sqrt(op.mass) if f.ndim == 1 else np.sqrt(op.mass)[:, None]
        parts = _apply_poly(a, coeffs, rest * sq, lam_max)
        for j, i in enumerate(idx):
            out[i] = out[i] + parts[j] / sq
            bound[i] = err[j] * float(np.max(rest_norm))
            degs[i] = d[j]
    bound = bound + ROUNDING * peak * float(np.max(f_norm))
    if kernel.single:
        return ChebyshevResult(out[0], bound[0], degs[0])
    return ChebyshevResult(out, bound, degs)
