"""Spectrum slicing: the k smallest eigenpairs from several small shift-invert solves.

ARPACK's cost grows with the square of its Krylov space (about 2k vectors), so one
solve for k = 300 spends most of its time orthogonalizing. Slicing asks each of
several shifts σ_j for only ``ks`` eigenpairs (band by band, as Vallet & Lévy 2008
do) and stitches the slices by intervals:

- slice j returns the ks eigenvalues nearest σ_j, so it holds *every* eigenvalue in
  the open interval (σ_j − r_j, σ_j + r_j), r_j being its farthest value;
- the slices are merged left to right, each contributing the values of its interval
  above what is already covered; an uncovered gap gets a new slice;
- completeness is proven at the end by Sylvester's inertia: the number of negative
  pivots of an LDLᵀ of A − cI, for c between λ_k and λ_{k+1}, must equal k.

If anything does not check out, the caller falls back to one plain solve.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

log = logging.getLogger("mhw")

__all__ = ["solve_by_slices", "inertia_below", "solve_slice"]


def _factor(a: sp.csc_matrix, sigma: float):
    n = a.shape[0]
    return sla.splu((a - sigma * sp.identity(n, format="csc")).tocsc(), permc_spec="MMD_AT_PLUS_A",
                    diag_pivot_thresh=0.0, options={"SymmetricMode": True})


def inertia_below(a: sp.csc_matrix, c: float) -> int | None:
    """Number of eigenvalues of ``a`` below ``c`` (None if symmetric pivoting failed)."""
    try:
        lu = _factor(a, c)
    except RuntimeError:
        return None
    if not np.array_equal(lu.perm_r, lu.perm_c):
        return None
    return int(np.sum(lu.U.diagonal() < 0))


def solve_slice(a: sp.csc_matrix, sigma: float, ks: int, progress=None):
    """The ks eigenpairs of ``a`` nearest ``sigma`` (shift-invert Lanczos), sorted."""
    n = a.shape[0]
    lu = _factor(a, sigma)

    def solve(x):
        if progress is not None:
            progress.update(1)
        return lu.solve(np.asarray(x, dtype=np.float64))

    op = sla.LinearOperator((n, n), matvec=solve, dtype=np.float64)
    w, v = sla.eigsh(a, ks, sigma=sigma, which="LM", OPinv=op, tol=0.0, maxiter=max(1000, 20 * ks))
    order = np.argsort(w)
    return w[order], v[:, order]


def solve_by_slices(a: sp.csc_matrix, k: int, area: float, *, ks: int = 50, shift: float = 0.0,
                    progress=None):
    """The k smallest eigenpairs of the symmetric PSD ``a`` (connected), or None.

    ``area`` (the total mass) places the shifts by Weyl's law N(λ) ≈ area·λ/4π;
    any misplacement is repaired by the interval checks. Returns
    ``(values, vectors, info)`` or None when the result cannot be proven
    complete (the caller then solves in one piece).
    """
    ks = int(min(ks, max(2, a.shape[0] // 4)))
    step = 0.75 * ks  # neighbouring slices overlap by a quarter
    n_slices = max(2, math.ceil((k + 0.5 * ks) / step))
    density = area / (4 * math.pi)  # eigenvalues per unit λ
    results: dict[float, tuple] = {}
    pending = [-shift] + [(0.5 * ks + j * step) / density for j in range(1, n_slices)]
    for _round in range(n_slices + 8):
        for sigma in pending:
            try:
                results[sigma] = solve_slice(a, sigma, ks, progress)
            except (RuntimeError, sla.ArpackError) as exc:
                log.warning("slice at %.6g failed (%s)", sigma, exc)
                return None
        values, vectors, gap = _stitch(results, k)
        if gap is None:
            break
        pending = [max(gap, 0.0) + 0.5 * ks / density]
        log.info("slices: not covered above λ=%.6g; adding a slice at %.6g", gap, pending[0])
    else:
        return None
    cut = values[k - 1] + 0.5 * (values[k] - values[k - 1])
    count = inertia_below(a, cut)
    if count != k:
        log.warning("slices: inertia count %s below %.6g, expected %d; solving in one piece",
                    count, cut, k)
        return None
    return values[:k], vectors[:, :k], {"solver": "slices", "slices": len(results)}


def _stitch(results: dict, k: int):
    """Merge slices left to right; returns (values, vectors, gap) with gap None when complete.

    Each slice holds every eigenvalue of (σ − r, σ + r). Slice j contributes its
    values in [covered, σ + r − tol); the next must reach down to ``covered``, or
    there is a gap (returned, to be filled by another slice).
    """
    covered = 0.0  # a PSD matrix has no eigenvalue below 0 (its zero is at most round-off)
    vals, vecs = [], []
    total = 0
    for sigma in sorted(results):
        w, v = results[sigma]
        r = float(np.abs(w - sigma).max())
        tol = 1e-8 * max(abs(sigma + r), float(np.abs(w).max()), 1e-300)
        if sigma - r > covered:
            return None, None, covered  # nothing proves there is no eigenvalue in between
        top = sigma + r - tol
        take = (w >= (covered if covered > 0 else -np.inf)) & (w < top)
        vals.append(w[take])
        vecs.append(v[:, take])
        total += int(take.sum())
        covered = top
        if total > k:
            break
    if total <= k:
        return None, None, covered
    values = np.concatenate(vals)
    vectors = np.concatenate(vecs, axis=1)
    order = np.argsort(values, kind="stable")
    return values[order], vectors[:, order], None
