"""Eigenpairs proven complete by Sylvester's inertia, and the pairs a solve missed found again.

The number of negative pivots of an LDLᵀ of A − cI is the number of eigenvalues of A below c
(Sylvester's law of inertia; :mod:`mhw.spectral.factor` reads it off every factorization). Pairs
found below c are the smallest ones exactly when their number equals that count. A
single-vector Krylov space can miss one copy of a repeated eigenvalue (meshes with symmetries
have them) and return the next value in its place, which no residual reveals: the counts at
several shifts locate the interval that lacks it, and a slice there with the pairs found so far
deflated finds it (:func:`fill_missing`).

:func:`complete_by_inertia` proves one shift-invert solve's pairs; :func:`proof_point` chooses
where the stitched slices of :func:`mhw.spectral.slices.sliced_pairs` are proven.
"""

from __future__ import annotations

import itertools
import logging
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from mhw.spectral.factor import factorize
from mhw.spectral.lanczos import orthonormal_first_k, solve_slice

log = logging.getLogger("mhw")

__all__ = ["inertia_below", "complete_by_inertia", "fill_missing", "proof_point", "gap_after"]


def inertia_below(a: sp.csc_matrix, c: float) -> int | None:
    """Number of eigenvalues of ``a`` below ``c`` (None if the factorization cannot prove it)."""
    try:
        f = factorize(a, c)
    except RuntimeError:
        return None
    f.close()
    return f.below


def complete_by_inertia(a: sp.csc_matrix, values: np.ndarray, vectors: np.ndarray,
                        progress: Any = None) -> tuple[np.ndarray, np.ndarray, int] | None:
    """Prove that k pairs from one shift-invert solve are the k smallest; find any it missed.

    ``values`` (sorted) and ``vectors`` (orthonormal) are k genuine eigenpairs
    of the symmetric PSD ``a``. Lanczos with one starting vector can miss a copy
    of a repeated eigenvalue (meshes with symmetries have exact multiplicities)
    and return the next value in its place, which no residual reveals. One
    Sylvester count at c, a tenth of the mean spacing above λ_k, settles it: if it equals
    k, nothing was missed; if it is larger, the pairs below c not found yet
    are found with the found ones deflated (:func:`fill_missing`), and the k
    smallest of all are returned. Returns ``(values, vectors, missed)``,
    ``missed`` being how many of the k were not among the pairs given, or None
    when the counts cannot be reconciled (fewer eigenvalues than pairs found).
    """
    k = values.size
    spacing = float(values[-1] - values[0]) / max(k - 1, 1)  # Weyl: about even on a surface
    if k < 2 or spacing <= 0:
        return values, vectors, 0  # one pair: 0, the smallest value of a PSD connected operator
    for nudge in (0.1, 0.07):  # just above λ_k: rarely another eigenvalue in between
        cut = float(values[-1] + nudge * spacing)
        count = inertia_below(a, cut)
        if count is not None:
            break
    else:
        log.warning("the eigenpairs could not be checked by an inertia count")
        return values, vectors, 0
    if count == k:
        return values, vectors, 0
    filled = fill_missing(a, values, vectors, [(-np.inf, 0), (cut, count)], progress)
    if filled is None:
        return None
    values, vectors, new = filled
    missed = int(np.sum(new[:k]))
    if missed:
        log.info("the shift-invert solve had missed %d pair(s), found by a deflated solve", missed)
    return orthonormal_first_k(a, values, vectors, k) + (missed,)


def fill_missing(a: sp.csc_matrix, values: np.ndarray, vectors: np.ndarray, marks: list,
                 progress: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Complete (values, vectors) below the last mark, from Sylvester counts at the marks.

    ``marks`` are ascending (σ, number of eigenvalues below σ). In every interval
    between two marks that holds fewer found values than its counts say, a
    slice at its middle with all pairs found so far deflated returns the
    nearest others, which are the missing ones (the interval's own values are
    nearer than any outside it). Up to four rounds (two lost copies of one
    value can need two). Returns (values, vectors, new) sorted, ``new`` marking
    the pairs added, or None when the counts cannot be reconciled.
    """
    new = np.zeros(values.size, dtype=bool)
    for attempt in range(5):
        gaps = []
        for (lo, c_lo), (hi, c_hi) in itertools.pairwise(marks):
            missing = (c_hi - c_lo) - int(np.sum((values >= lo) & (values < hi)))
            if missing < 0 or missing > max(8, (c_hi - c_lo) // 2):
                # more found than exist, or more missing than lost copies explain: not repairable
                log.warning("slices: %d pairs counted in [%.6g, %.6g), %d found", c_hi - c_lo, lo, hi,
                            c_hi - c_lo - missing)
                return None
            if missing:
                gaps.append((lo, hi, missing))
        if not gaps:
            return values, vectors, new
        if attempt == 4:
            return None
        repaired = []
        for lo, hi, missing in gaps:
            mu = 0.5 * (max(lo, 0.0) + hi)
            log.info("slices: %d pair(s) missing in [%.6g, %.6g); a deflated slice at %.6g",
                     missing, lo, hi, mu)
            try:
                w, v, _ = solve_slice(a, mu, missing + 4, progress, deflate=vectors)
            except (RuntimeError, sla.ArpackError) as exc:
                log.warning("slices: the deflated slice failed (%s)", exc)
                return None
            take = (w >= lo) & (w < hi)
            repaired.append((w[take], v[:, take]))
        values = np.concatenate([values] + [w for w, _ in repaired])
        vectors = np.concatenate([vectors] + [v for _, v in repaired], axis=1)
        new = np.concatenate([new] + [np.ones(w.size, dtype=bool) for w, _ in repaired])
        order = np.argsort(values, kind="stable")
        values, vectors, new = values[order], vectors[:, order], new[order]
    return None


def proof_point(results: dict, values: np.ndarray, k: int, covered: float) -> tuple[float | None, int | None]:
    """Where stitched values are proven complete: ``(c, count below c or None)``.

    ``results`` maps each slice's shift σ to its (values, vectors, below); ``covered`` is the
    top of the interval the slices cover. The proof is a count of the eigenvalues below some c
    above λ_k that equals the number found below c: at a slice's own shift (its count is free) if
    one lies above λ_k inside the covered part, else at a cut in the first gap above λ_k
    (:func:`gap_after`), whose count takes one more factorization (count None).
    ``(None, None)`` when there is no such gap.
    """
    for sigma in sorted(results):
        below = results[sigma][2]
        if below is None or sigma <= values[k - 1] or sigma >= covered:
            continue
        if np.min(np.abs(values - sigma)) > 1e-8 * abs(sigma):
            return sigma, below
        break
    j = gap_after(values, k)
    if j is None:
        return None, None
    return float(values[j - 1] + 0.5 * (values[j] - values[j - 1])), None


def gap_after(values: np.ndarray, k: int) -> int | None:
    """The smallest j >= k with a true gap between values[j-1] and values[j], or None.

    A count between two copies of a repeated eigenvalue (equal to round-off) is
    meaningless, so the proving cut goes into the first gap at or above λ_k
    wider than 1e-8 relative: the whole cluster that λ_k belongs to is proven.
    """
    if values.size <= k:
        return None
    scale = 1e-8 * np.maximum(np.abs(values[k:]), 1e-300)
    wide = np.flatnonzero(values[k:] - values[k - 1:-1] > scale)
    return int(k + wide[0]) if wide.size else None
