"""How far a spectrum's pairs can be trusted, and what they leave out: functions of a Spectrum.

For the symmetric form A = M^{-1/2} S M^{-1/2} and y_i = M^{1/2} φ_i, the residuals
r_i = A y_i − λ_i y_i (:func:`residual_parts`, with their round-off and their parts Yᵀ r_i inside
the span) give each vector's error angle (Davis–Kahan, or the span's split of r_i), how it turns
towards the other pairs and each eigenvalue's error (Weyl, Kato–Temple): :func:`pair_errors`.
:func:`solver_floor` is how M-orthonormal the pairs are. What the pairs leave out starts at a
proven lower bound of λ_K (:func:`lambda_next`, by Sylvester's inertia), and weighs
Σ_{k≥K} φ_k(x)² / (λ_k − σ) at each vertex for shifts σ just below it (:func:`tail_weights`, by
selected inversion). The :class:`mhw.Spectrum`'s methods of these names call them once and keep
the result. Shapes: (k,) per pair, (k, k) between pairs, (n,) per vertex; eigenvalues in the
spectrum's units.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

import numpy as np

from mhw.spectral.eigen import eigenvalue_count

if TYPE_CHECKING:
    from mhw.spectral.harmonics import Spectrum

__all__ = ["residual_parts", "solver_floor", "pair_errors", "lambda_next", "tail_weights"]

log = logging.getLogger("mhw")

EPS = np.finfo(np.float64).eps
#: The shifts σ of :func:`tail_weights`, each in its window [(1 − a) λ_K, (1 − b) λ_K) below
#: the proven λ_K (:func:`lambda_next`): the first best near Sun et al.'s finest scale, the
#: second (1/(λ − σ) steeper) at a few times it.
TAIL_SHIFT_WINDOWS = ((0.1, 0.03), (0.02, 0.005))
#: The second shift is taken up to this many vertices, where its selected inversion is cheap
#: (``benchmarks/bench_signatures.py`` times it); beyond, the first alone, whose bound is within the
#: accuracy there anyway.
SECOND_SHIFT_MAX_N = 20_000
#: :func:`lambda_next` looks for λ_K up to this factor above the last λ held, to 1.5 %.
NEXT_REACH = 1.25
#: :func:`tail_weights` is computed up to this many vertices (its selected inversion grows with n:
#: ``benchmarks/bench_signatures.py``); beyond, the diagonal bounds weigh what is left out at λ_K.
TAIL_WEIGHTS_MAX_N = 300_000


def residual_parts(spectrum: Spectrum) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(‖r_i‖, rounding_i, Yᵀ R)`` for r_i = A y_i − λ_i y_i: the residuals (k,), what round-off
    leaves uncertain in each (γ ‖ |A| |y_i| + |λ_i y_i| ‖, with |fl(Σ a x) − Σ a x| ≤ γ Σ |a x| over a
    row's terms), (k,), and their parts inside the span, (k, k). In blocks of columns and rows: a few
    n × 64 temporaries, never a copy of the whole basis."""
    k, n = spectrum.k, spectrum.n
    lam = np.asarray(spectrum.values, dtype=np.float64)
    sq = np.sqrt(spectrum.mass)[:, None]
    stiffness = spectrum.operator.stiffness
    magnitude = abs(stiffness)
    gamma = 1.01 * ((int(np.diff(stiffness.indptr).max()) if stiffness.nnz else 0) + 3) * EPS
    res, rounding, inside = np.empty(k), np.empty(k), np.empty((k, k))
    rows = 65536
    for start in range(0, k, 64):
        cols = slice(start, min(start + 64, k))
        phi = np.asarray(spectrum.vectors[:, cols], dtype=np.float64)
        r = (stiffness @ phi) / sq - phi * sq * lam[None, cols]
        res[cols] = np.linalg.norm(r, axis=0)
        size = (magnitude @ np.abs(phi)) / sq + np.abs(phi * sq * lam[None, cols])
        rounding[cols] = gamma * np.linalg.norm(size, axis=0)
        r *= sq  # Yᵀ r = Φᵀ (M^{1/2} r), by rows of the basis
        inside[:, cols] = sum(np.asarray(spectrum.vectors[i:i + rows], dtype=np.float64).T @ r[i:i + rows]
                              for i in range(0, n, rows))
    return res, rounding, inside


def solver_floor(spectrum: Spectrum) -> float:
    """How M-orthonormal the pairs are: ‖ΦᵀMΦ − I‖_max · √K."""
    phi = np.asarray(spectrum.vectors, dtype=np.float64)
    gram = phi.T @ (spectrum.mass[:, None] * phi)
    gram[np.diag_indices_from(gram)] -= 1.0
    worst = float(np.abs(gram).max()) if spectrum.k else 0.0
    return max(worst, EPS) * math.sqrt(max(spectrum.k, 1))


def pair_errors(spectrum: Spectrum, parts: tuple[np.ndarray, np.ndarray, np.ndarray]) -> dict:
    """Each pair's errors from its residual ``parts`` (:func:`residual_parts`): a dict of
    ``vector_errors`` (angles (k,), residuals (k,)), ``mixing`` (theta (k, k), inverse_gap (k, k),
    rounding (k,), away (k,)) and ``value_errors`` (k,), as :class:`mhw.Spectrum` serves them.

    The angle: two bounds, the smaller taken per pair. Davis–Kahan: sin θ_i ≤ ‖r_i‖ / gap_i, with the
    gap to the nearest eigenvalue of another cluster (vectors inside a cluster of equal eigenvalues
    may mix: every kernel is equal on them; the last pair's gap is to the one below it). And,
    splitting r_i into its part Yᵀ r_i inside the span of the pairs and r_i⊥ outside it: the part
    inside mixes y_i with y_j by |y_jᵀ r_i| / |λ_i − λ_j| (``theta[j, i]``, 1 inside a cluster), plus
    the computed residual's round-off over the same gaps (``rounding[i]`` · ``inverse_gap[j, i]``);
    the part outside by ‖r_i⊥‖ / (λ_K − λ_i) to first order (λ_K ≥ the last λ held: the eigenvalues
    outside the span lie above it), plus the second-order ‖R⊥‖² / ((λ_K − λ_i) gap_i) (``away``).
    The second is far smaller for Ritz vectors, whose residuals are nearly orthogonal to the span.
    The eigenvalue: min(ρ_i, |y_iᵀ r_i| + ρ_i² / gap_i) (Weyl; Kato–Temple about the Rayleigh
    quotient), ρ_i the residual with its round-off added. The constants' pairs are exact.
    """
    lam = np.asarray(spectrum.values, dtype=np.float64)
    a_norm = spectrum.operator.lambda_max
    res, rounding, inside = (np.array(x) for x in parts)
    outside2 = np.maximum(res**2 - (inside**2).sum(axis=0), rounding**2)
    cluster = 1e-9 * a_norm + 10 * (res.max() if res.size else 0.0)
    gaps = np.full(lam.size, np.inf)
    theta = np.zeros((lam.size, lam.size))  # theta[j, i]: how far y_i turns towards y_j
    inverse_gap = np.zeros((lam.size, lam.size))  # 1/|λ_i − λ_j| outside a cluster
    for i in range(lam.size):
        d = lam - lam[i]
        other = np.abs(d) > cluster
        theta[~other, i] = 1.0  # inside a cluster: any mix
        theta[i, i] = 0.0
        if other.any():
            gaps[i] = np.abs(d[other]).min()
            inverse_gap[other, i] = 1.0 / np.abs(d[other])
            theta[other, i] = np.minimum(np.abs(inside[other, i]) * inverse_gap[other, i], 1.0)
    # the residual's round-off δ_i (‖δ_i‖ ≤ rounding_i) adds δ_ij / |λ_i − λ_j|, Σ_j δ_ij² ≤ rounding_i²
    mix = np.sqrt((np.where(theta < 1.0, theta, 0.0) ** 2).sum(axis=0)) \
        + rounding * np.sqrt((inverse_gap**2).sum(axis=0))
    davis_kahan = res / np.maximum(gaps, 1e-300)
    room = float(spectrum.lambda_tail) - lam if spectrum.k else lam
    with np.errstate(divide="ignore", invalid="ignore"):
        away = np.sqrt(outside2) / room + outside2.sum() / (room * np.maximum(gaps, 1e-300))
    away = np.where(room > cluster, away, np.inf)
    err = np.minimum(1.0, np.minimum(davis_kahan, mix + away))
    z = spectrum.zero_count
    err[:z] = 0.0
    res[:z] = 0.0
    theta[:z, :] = theta[:, :z] = 0.0
    inverse_gap[:z, :] = inverse_gap[:, :z] = 0.0
    # Weyl and Kato–Temple on the true residual, which is within the round-off of the computed one
    # (Kato–Temple holds for the Rayleigh quotient yᵀAy, which is y_iᵀ r_i away from λ̃_i)
    true_res = res + rounding
    quotient = np.abs(np.diagonal(inside)) + rounding
    value_errors = np.minimum(true_res, quotient + true_res**2 / np.maximum(gaps, 1e-300))
    value_errors[:z] = 0.0  # the constants' λ = 0 is exact
    # for the diagonal's floor: the turns inside the span, and what is left outside it
    mixing = (theta, inverse_gap, rounding, np.where(np.isfinite(away), np.minimum(away, 1.0), err))
    return {"vector_errors": (err, res), "mixing": mixing, "value_errors": value_errors}


def lambda_next(spectrum: Spectrum) -> float:
    """A proven lower bound of λ_K, the first eigenvalue the pairs leave out.

    The pairs are the K lowest, so λ_K is at least the last λ held; by Sylvester's inertia
    (:func:`mhw.spectral.eigen.eigenvalue_count`: one sparse factorization, no eigen-solve) it is
    at least any μ below which exactly K eigenvalues lie. μ is sought up to :data:`NEXT_REACH`
    times the last λ held, by bisection to 1.5 % (a few factorizations). Where a cluster of
    equal eigenvalues is split by K, that is the last λ held itself.
    """
    lo = float(spectrum.lambda_tail)
    best = lo
    if 0 < spectrum.k < spectrum.n and lo > 0:
        try:
            hi = NEXT_REACH * lo
            if eigenvalue_count(spectrum.operator, hi) == spectrum.k:
                best = hi
            else:
                a, b = lo, hi
                while b / a > 1.015:
                    mid = 0.5 * (a + b)
                    a, b = (mid, b) if eigenvalue_count(spectrum.operator, mid) == spectrum.k else (a, mid)
                best = a
        except Exception as exc:  # no count: the last λ held is still a bound
            log.info("spectrum: λ_K not counted (%s)", exc)
    return best


def tail_weights(spectrum: Spectrum) -> list[tuple[float, np.ndarray]]:
    """``[(σ, w), …]``: w(x) ≥ Σ_{k≥K} φ_k(x)² / (λ_k − σ) at every vertex, (n,), for shifts σ just
    below λ_K; empty when nothing is left out, K = 0, the mesh has more than
    :data:`TAIL_WEIGHTS_MAX_N` vertices or the selected inversion fails.

    With Φ the complete basis (Φᵀ M Φ = I), (S − σM)⁻¹ = Σ_k φ_k φ_kᵀ / (λ_k − σ), so the sum
    over every k is m_x⁻¹ diag (A − σI)⁻¹ (A the symmetric form), whose diagonal selected
    inversion gives without any column (:meth:`mhw.spectral.LaplaceBeltrami.inverse_diagonal`); the
    K pairs' own terms are subtracted. Every term left is positive (λ_k ≥ λ_K > σ), so any kernel's
    tail obeys Σ_{k≥K} |g(λ_k)| φ_k(x)² ≤ sup_{λ≥λ_K} |g(λ)| (λ − σ) · w(x): the diagonal bounds of
    :func:`mhw.kernel_diagonal`, the smallest over the shifts. A σ close to λ_K makes 1/(λ − σ)
    fall as steeply as the kernels do past λ_K, which is what makes the bound tight: about best
    where t (λ_K − σ) ≈ 1, hence two shifts (:data:`TAIL_SHIFT_WINDOWS`;
    ``python benchmarks/diagonal_bounds.py`` measures the bound against the true tail). Each σ is
    the middle of the widest gap between the pairs' eigenvalues in its window (or a σ already
    inverted there). ``w`` carries margins for the inversion's measured error and for each pair's
    error (its angle and residual, :meth:`mhw.Spectrum.vector_errors`), so it is not smaller than
    the sum.
    """
    out = []
    if spectrum.k > 0 and not spectrum.complete and spectrum.n <= TAIL_WEIGHTS_MAX_N \
            and spectrum.lambda_tail > 0:
        windows = TAIL_SHIFT_WINDOWS if spectrum.n <= SECOND_SHIFT_MAX_N else TAIL_SHIFT_WINDOWS[:1]
        for window in windows:
            sigma = _tail_shift(spectrum, *window)
            try:
                diag, err = spectrum.operator.inverse_diagonal(sigma)
            except RuntimeError as exc:
                log.info("spectrum: no tail weights at σ = %.6g (%s)", sigma, exc)
                continue
            out.append((sigma, _tail_sum(spectrum, sigma, diag, err)))
    return out


def _tail_shift(spectrum: Spectrum, far: float, near: float) -> float:
    """σ in [(1 − far) λ_K, (1 − near) λ_K) (λ_K: :meth:`mhw.Spectrum.lambda_next`): a held σ there,
    else the middle of the widest gap between its ends and the pairs' eigenvalues inside it."""
    lam = np.asarray(spectrum.values, dtype=np.float64)
    top = spectrum.lambda_next()
    low, high = (1.0 - far) * top, (1.0 - near) * top
    for sigma in spectrum.operator.inverse_diagonals():
        if low <= sigma < high and np.abs(lam - sigma).min() >= 0.05 * (far - near) * top:
            return float(sigma)
    points = np.unique(np.concatenate([[low, high], lam[(lam > low) & (lam < high)]]))
    i = int(np.argmax(np.diff(points)))
    return float(0.5 * (points[i] + points[i + 1]))


def _tail_sum(spectrum: Spectrum, sigma: float, diag: np.ndarray, err: float) -> np.ndarray:
    """m_x⁻¹ diag(A − σI)⁻¹ minus the pairs' terms, with the margins of :func:`tail_weights`."""
    lam = np.asarray(spectrum.values, dtype=np.float64)
    phi = np.asarray(spectrum.vectors, dtype=np.float64)
    m = spectrum.mass
    inv = 1.0 / np.abs(lam - sigma)
    full = diag / m
    held = (phi**2) @ (1.0 / (lam - sigma))
    angles, residuals = spectrum.vector_errors()
    e = math.sqrt(2.0) * angles  # ‖φ̃_k − φ_k‖_M, so |φ̃_k(x) − φ_k(x)| ≤ e_k / √m_x
    pointwise = (2.0 * np.abs(phi) * (e * inv)[None, :]).sum(axis=1) / np.sqrt(m) \
        + ((e**2) * inv).sum() / m + (phi**2) @ (residuals * inv**2)
    margin = 10.0 * err * np.abs(full) + pointwise + 4 * EPS * (np.abs(full) + np.abs(held))
    return np.maximum(full - held, 0.0) + margin
