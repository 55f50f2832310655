"""The choice of route, one for signals and diagonals: the pairs alone, the hybrid, or more pairs.

Per scale, the pairs alone serve where their bound meets the accuracy. Where it does not,
``method="auto"`` adds what they leave out eigen-free (the hybrid, :mod:`mhw.wavelets.chebyshev`),
or takes more pairs, every one below a λ that the call's arguments fix
(:meth:`mhw.Spectrum.extended`, kept in the spectrum's memo, never the caller's K), where that
costs less than adding the rest eigen-free :data:`mhw.spectral.harmonics.GROW_CALLS` times
(:meth:`mhw.Spectrum.growth_pays`). The budgets below bound the eigen-free work ``auto`` starts
by itself. Every input of the choice is a function of the call's arguments, so the route is too.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from mhw.spectral.harmonics import Spectrum

__all__ = ["choose_route"]

#: ``auto`` starts a hybrid only when n × its natural degree (:func:`mhw.wavelets.chebyshev.natural_degree`)
#: is below this. The hybrid costs about that many sparse multiply-adds times the row length: this
#: keeps it below what the eigenbasis of such a mesh costs (``benchmarks/bench_large.py`` measures both).
HYBRID_BUDGET = 2e9
#: The eigen-free diagonal costs n · degree sparse products of a column; above this many
#: column products ``auto`` does not attempt it (the warning then names the K needed).
DIAGONAL_BUDGET = 2e5


def choose_route(spectrum: Spectrum, method: str, short: np.ndarray,
                 lam_needed: Callable[[np.ndarray], float | None],
                 tail_seconds: Callable[[np.ndarray], float]) -> np.ndarray | Spectrum:
    """Per scale, whether the rest beyond the pairs is added eigen-free (the hybrid): (T,) bool; or
    the spectrum of more pairs to start again with.

    ``short`` (T,) says where the pairs alone miss the accuracy. ``"hybrid"``: everywhere;
    ``"spectral"``/``"spatial"``: nowhere. ``"auto"``: where short, unless more pairs pay:
    ``lam_needed(short)`` is the λ the pairs must reach for the short scales (None: beyond what
    more pairs could reach), ``tail_seconds(short)`` what the eigen-free rest would cost this
    call; where :meth:`mhw.Spectrum.growth_pays`, the spectrum of every pair below that λ
    (:meth:`mhw.Spectrum.extended`) is returned, and ``spectrum`` itself is never changed. Every
    input is a function of the call's arguments, so the route is too.
    """
    if method == "hybrid":
        return np.ones_like(short, dtype=bool)
    if method != "auto":
        return np.zeros_like(short, dtype=bool)
    if short.any() and not spectrum.complete and spectrum.extends:
        lam = lam_needed(short)
        if lam is not None and spectrum.growth_pays(spectrum.pairs_below(lam), tail_seconds(short)):
            more = spectrum.extended(lam)
            if more is not None:
                return more
    return short


def bisect_lambda(meets: Callable[[float], bool], lo: float, hi: float) -> float | None:
    """The smallest λ in [lo, hi] (to 2 %) at which ``meets(λ)``, which grows with λ; None if not at hi."""
    if hi <= lo or not meets(hi):
        return None
    for _ in range(40):
        if hi / lo < 1.02:
            break
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if meets(mid) else (mid, hi)
    return hi
