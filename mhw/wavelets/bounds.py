"""What a bound is made of, and what it says: suprema of g over the tail, norms of q(L) r, the warning.

What the pairs leave out of a signal adds g(L) r, r = f_c − P_K f_c, and for any q > 0 on the tail

    ‖g(L) r‖_M ≤ sup_{λ_K ≤ λ ≤ λ_max} |g(λ) / q(λ)| · ‖q(L) r‖_M .

:func:`tail_sups` reads the suprema for q = 1 (Theorem 5), λ and λ² off a grid (:func:`grid`, with
:data:`GRID_MARGIN`), :func:`power_norms` the three norms (two sparse products) and :func:`combine` takes
the smallest product per scale and channel. :func:`warn_inaccurate` is the one warning of a result
whose relative bound exceeds its ``accuracy``, with what to do; :func:`required_k` the K whose
dropped pairs change a kernel at scale t by less than ``accuracy`` (Theorem 5, by an inertia count).
Suprema are per scale, (T,); norms per channel, () or (c,); bounds absolute, in units of f (M-norm).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from mhw.errors import AccuracyWarning, InputError, remedy, warn
from mhw.spectral.eigen import eigenvalue_count
from mhw.spectral.harmonics import Spectrum, mass_norm
from mhw.wavelets.kernels import Kernel, mexican_hat

if TYPE_CHECKING:
    from mhw.spectral.operator import LaplaceBeltrami

__all__ = ["ACCURACY", "required_k"]

#: Default relative accuracy of every result mhw returns.
ACCURACY = 1e-3
#: Floating-point allowance of a polynomial recurrence, relative to sup|g|·‖f‖_M per degree.
EPS = np.finfo(np.float64).eps
#: Margin on a supremum read off a grid of 6,000 points (smooth kernels).
GRID_MARGIN = 1.01


def grid(lo: float, hi: float) -> np.ndarray:
    """λ in [lo, hi] where a supremum is read: 4,000 points geometric and 2,000 linear (lo kept above 0)."""
    lo = max(lo, hi * 1e-12, 1e-300)
    return np.unique(np.concatenate([np.geomspace(lo, hi, 4000), np.linspace(lo, hi, 2000)]))


def tail_sups(kernel: Kernel, lo: float, hi: float) -> np.ndarray:
    """sup over [lo, hi] of |g(λ)| / λ^j for j = 0, 1, 2: (3, T)."""
    lam = grid(lo, hi)
    a = np.abs(np.atleast_2d(kernel(lam)))
    return np.stack([(a / lam**j).max(axis=1) for j in range(3)]) * GRID_MARGIN


def shifted_sups(kernel: Kernel, lo: float, hi: float, sigma: float) -> np.ndarray:
    """sup over [lo, hi] of |g(λ)| (λ − σ) per scale, σ < lo: (T,) (the tail weights' factor)."""
    lam = grid(lo, hi)
    return (np.abs(np.atleast_2d(kernel(lam))) * (lam - sigma)[None, :]).max(axis=1) * GRID_MARGIN


def lipschitz(kernel: Kernel, lo: float, hi: float) -> np.ndarray:
    """sup |g'(λ)| over [lo, hi] per scale (finite differences on a fine grid, with a margin)."""
    lam = grid(lo, hi)
    g = np.atleast_2d(kernel(lam))
    return (np.abs(np.diff(g, axis=1)) / np.diff(lam)[None, :]).max(axis=1) * 1.1


def power_norms(op: LaplaceBeltrami, r: np.ndarray) -> np.ndarray:
    """‖r‖_M, ‖L r‖_M, ‖L² r‖_M per channel: (3, c) or (3,)."""
    out = [mass_norm(op.mass, r)]
    x = r
    for _ in range(2):
        x = op.apply(x)
        out.append(mass_norm(op.mass, x))
    return np.stack(out)


def combine(sups: np.ndarray, norms: np.ndarray) -> np.ndarray:
    """min_j sup_j · norm_j: (T[, c]); a norm of inf (not known) never wins."""
    with np.errstate(invalid="ignore"):
        prod = sups * norms[:, None] if norms.ndim == 1 else sups[:, :, None] * norms[:, None, :]
    return np.nan_to_num(prod, nan=np.inf).min(axis=0)


def mass_norm_t(mass: np.ndarray, x: np.ndarray) -> np.ndarray:
    """‖x[t]‖_M for every scale t: (T,) or (T, c), without a temporary of x's size."""
    if x.ndim == 2:
        return np.sqrt(np.einsum("tn,n,tn->t", x, mass, x, optimize=True))
    return np.sqrt(np.einsum("tnc,n,tnc->tc", x, mass, x, optimize=True))


# -- the warning (one for signals and diagonals) ----------------------------------------------


def warn_inaccurate(spectrum: Spectrum, kernel: Kernel, accuracy: float, rel: np.ndarray, result: Any,
                    asked: str, floor_limited: np.ndarray, *, what: str, of: str,
                    floor: np.ndarray | None = None, left: np.ndarray | None = None,
                    scale: np.ndarray | None = None) -> None:
    """Warn where the relative bound ``rel`` exceeds ``accuracy``, quoting the worst and saying what to do.

    ``result`` is the :class:`mhw.wavelets.apply.KernelResult` (its routes and degrees per scale);
    a diagonal passes its ``floor``, ``left`` (the mass the pairs leave out) and ``scale``."""
    rel_t = rel.reshape(rel.shape[0], -1).max(axis=1) if rel.ndim > 1 else rel
    bad = np.flatnonzero(rel_t > accuracy)
    if not bad.size:
        return
    i = int(bad[np.argmax(rel_t[bad])])
    t = kernel.scales[i] if kernel.scales is not None else float("nan")
    how = result.method[i]
    if left is not None and floor is not None and scale is not None:  # a diagonal (it passes all three)
        room = accuracy * float(scale[i]) - float(np.max(floor[i]))
        if room <= 0:
            advice = ("the pairs' own accuracy (their M-orthonormality) limits it, not their number: "
                      "solve the eigenproblem more tightly")
        else:
            tail_tol = room / max(float(left.max()) * float(np.atleast_1d(kernel.sup(0.0))[i]), 1e-300)
            need = _k_needed(spectrum, kernel, i, min(max(tail_tol, 1e-300), 0.5))
            advice = f"about K={need} pairs would meet it" if need != "more" else "more pairs would meet it"
    elif spectrum.k == 0:
        advice = f"the polynomial degree it would take is beyond the search; {remedy('more_pairs')}"
    elif how in ("spectral", "spatial") and asked in ("spectral", "spatial"):
        advice = (f"use {remedy('method_auto')}, which adds what the pairs leave out eigen-free, or "
                  f"{remedy('more_pairs')}")
    elif how == "spectral" and floor_limited[i]:
        advice = ("the eigen-solver's round-off sets this floor (the result is that small); a smaller t "
                  "or a dense basis gives more")
    elif how == "spectral":
        advice = ("adding the rest eigen-free would take a polynomial of too high a degree at this t; "
                  f"{remedy('more_pairs')} reach it")
    else:
        advice = (f"the eigen-free part stopped at degree {int(np.atleast_1d(result.degree)[i])}; "
                  f"{remedy('more_pairs')} reach it")
    at = "e" if kernel.name.startswith("wave") else "t"  # the WKS's scales are energies
    warn(f"{kernel.name}: {what} at {at}={t:.4g} is accurate only to {rel_t[bad].max():.2g} of {of} "
         f"(a proven bound; asked: {accuracy:g}); {advice}", AccuracyWarning)


def _k_needed(spectrum: Spectrum, kernel: Kernel, i: int, accuracy: float) -> str:
    """The K whose tail sup is below ``accuracy`` times the kernel's peak, by an inertia count."""
    if kernel.scales is None or not kernel.name.startswith(("heat", "mexican_hat", "biharmonic")):
        return "more"  # required_k counts for the heat kernel and the wavelets only
    order = 0 if kernel.name.startswith("heat") else (2 if "biharmonic" in kernel.name else 1)
    try:
        return str(required_k(spectrum, float(kernel.scales[i]), accuracy, order=order))
    except Exception:  # the count needs a factorization; never fail the warning itself
        return "more"


def required_k(spectrum: Spectrum | int, t: float, accuracy: float = ACCURACY, *, order: int | float = 0) -> int:
    """How many eigenpairs make what the dropped pairs can add at scale ``t`` below ``accuracy``.

    The dropped pairs change a kernel applied at scale t by at most ``sup_{λ≥λ_K} |g(λ)|``
    relative to the kernel's peak (Theorem 5). For the heat kernel (``order=0``) that is
    e^{−λ_K t} ≤ accuracy, i.e. λ_K ≥ λ* = ln(1/accuracy)/t; for the p-th order MHW
    (``order=p``) λ* is found by bisection. K is one more than the number of eigenvalues below λ*.

    ``spectrum``: a :class:`mhw.Spectrum` (of any K, 0 too): the count is exact, by Sylvester's
    inertia of S − λ* M (:func:`mhw.spectral.eigen.eigenvalue_count`, one sparse factorization,
    no eigen-solve); or a number of vertices n: Weyl's law for a normalized surface (area n),
    N(λ) ≈ n λ / 4π, with a 25 % margin. ``t`` is in the operator's units (normalized by default).
    """
    if not (t > 0 and 0 < accuracy < 1):
        raise InputError("need t > 0 and 0 < accuracy < 1")
    if order == 0:
        lam_needed = math.log(1.0 / accuracy) / t
    else:
        kern = mexican_hat(t, order)
        peak = float(kern.sup(0.0))
        lo, hi = order / t, order / t
        while float(kern.sup(hi)) > accuracy * peak:
            hi *= 2.0
        for _ in range(60):  # bisection on the decreasing tail sup
            mid = 0.5 * (lo + hi)
            if float(kern.sup(mid)) > accuracy * peak:
                lo = mid
            else:
                hi = mid
        lam_needed = hi
    if isinstance(spectrum, Spectrum):
        return int(min(spectrum.n, eigenvalue_count(spectrum.operator, lam_needed) + 1))
    n = int(spectrum)
    return int(min(n, math.ceil(1.25 * n * lam_needed / (4 * math.pi)) + 1))
