"""The diagonal θ(x, x) = Σ_k g(λ_k) φ_k(x)² of a kernel at every vertex, with a bound per vertex (Fig. 4).

What the pairs leave out of θ(x, x) is Σ_{k≥K} g(λ_k) φ_k(x)², a sum of positive weights φ_k(x)²
times g. Two bounds of it, the smaller taken per vertex: all the weight at λ_K,
sup_{λ≥λ_K} |g| · (1/m_x − Σ_{k<K} φ_k(x)²) (Σ over all pairs of φ_k(x)² is 1/m_x); and the
weights' own spread, sup_{λ≥λ_K} |g(λ)| (λ − σ) · Σ_{k≥K} φ_k(x)² / (λ_k − σ) with σ just below
λ_K, whose last factor is the diagonal of (S − σM)⁻¹ less the pairs' part, by selected inversion
(:meth:`mhw.Spectrum.tail_weights`). The second falls past λ_K as the kernels do; the first is far
too large at fine scales (``python benchmarks/diagonal_bounds.py`` measures both against the true
tail). To these is added what the pairs' own errors can add (:func:`_diagonal_floor`). The
eigen-free diagonal p(A)_xx / m_x is exact for p, column by column
(:func:`mhw.wavelets.chebyshev.polynomial_diagonal`), with the error sup_{[0, λ_max]} |g − p| / m_x.
``values`` (n,) or (T, n), in the spectrum's units (the signatures convert,
:mod:`mhw.apps.signatures`); ``bound`` the same shape.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from mhw.errors import InputError, remedy
from mhw.spectral.budget import polynomial_seconds
from mhw.spectral.harmonics import Spectrum
from mhw.wavelets.apply import KernelResult, check_request
from mhw.wavelets.bounds import ACCURACY, EPS, shifted_sups, warn_inaccurate
from mhw.wavelets.chebyshev import natural_degree, polynomial_diagonal, tail_fit, uniform_fit
from mhw.wavelets.kernels import Kernel, kernel_at, scales_of
from mhw.wavelets.routes import DIAGONAL_BUDGET, bisect_lambda, choose_route

__all__ = ["kernel_diagonal"]


def kernel_diagonal(spectrum: Spectrum, kernel: Kernel, *, method: str = "auto",
                    accuracy: float = ACCURACY) -> KernelResult:
    """θ(x, x) = Σ_k g(λ_k) φ_k(x)² for every vertex, with a proven bound per vertex (Fig. 4).

    ``values`` (n,) or (T, n), in the spectrum's (normalized) units; ``bound`` per vertex;
    ``reference`` max_x |θ(x, x)| per scale. The routes are those of :func:`apply_kernel`
    (see the module documentation for the bounds): ``"auto"`` is spectral where that meets
    ``accuracy`` (relative to max_x |θ(x, x)|), else grows the pairs where that pays, else
    eigen-free (exact for its polynomial, column by column) where that costs less than
    :data:`DIAGONAL_BUDGET` column products, else spectral with a warning that quotes the bound
    and the K that would meet the accuracy (:func:`required_k`).

    Examples
    --------
    >>> import numpy as np, mhw
    >>> s = mhw.spectrum(mhw.shapes.icosphere(2), 162, cache=False)      # complete
    >>> res = mhw.kernel_diagonal(s, mhw.heat(1.0))
    >>> bool(np.allclose(res.values @ s.mass, np.exp(-s.values).sum()))  # the heat trace
    True
    """
    check_request(spectrum, kernel, method, accuracy)
    op = spectrum.operator
    n_scales = kernel.n_scales
    peak = np.atleast_1d(np.asarray(kernel.sup(0.0), dtype=np.float64))
    scales = scales_of(kernel)
    values, bound = np.zeros((n_scales, spectrum.n)), np.zeros((n_scales, spectrum.n))
    floor, left, scale = np.zeros_like(values), None, None
    need = np.ones(n_scales, dtype=bool)  # K = 0: every scale eigen-free
    while spectrum.k:
        values, left, floor, bound, weights = _diagonal_of_pairs(spectrum, kernel, tight=method != "chebyshev")
        scale = np.abs(values).max(axis=1)
        if method == "chebyshev":
            break
        short = bound.max(axis=1) > accuracy * scale

        def lam_needed(sel: npt.NDArray[np.bool_], left: npt.NDArray[np.float64] = left,
                       scale: npt.NDArray[np.float64] = scale, weights: list[tuple[float, np.ndarray]] = weights,
                       spectrum: Spectrum = spectrum) -> float | None:
            sub = kernel_at(kernel, np.flatnonzero(sel))
            goal = 0.5 * accuracy * scale[sel]

            def meets(lam: float) -> bool:
                crude = np.atleast_1d(sub.sup(lam)) * left.max()
                for sigma, w in weights:  # the grown tail is within the weights' of this one
                    crude = np.minimum(crude, shifted_sups(sub, max(lam, spectrum.lambda_next()), op.lambda_max,
                                                            sigma) * w.max())
                return bool(np.all(crude <= goal))
            return bisect_lambda(meets, spectrum.lambda_tail, min(spectrum.lambda_reach(), op.lambda_max))

        def tail_seconds(sel: npt.NDArray[np.bool_], spectrum: Spectrum = spectrum) -> float:
            degree = max(natural_degree(t, op.lambda_max) for t, s in zip(scales, sel, strict=True) if s)
            return polynomial_seconds(op.stiffness.nnz, spectrum.n, degree, 1, spectrum.n) * int(sel.sum())

        route = choose_route(spectrum, method, short, lam_needed, tail_seconds)
        if not isinstance(route, Spectrum):
            need = route
            break
        spectrum = route  # more pairs: start again with them (the caller's spectrum is unchanged)
    hybrid = method == "hybrid"
    if hybrid and spectrum.complete:
        need[:] = False  # nothing is left out
    methods = [("chebyshev" if spectrum.k == 0 else method.replace("auto", "spectral"))] * n_scales
    degrees = np.zeros(n_scales, dtype=int)
    y = None
    for i in np.flatnonzero(need):
        size = float(peak[i]) / float(spectrum.mass.min()) if scale is None else float(scale[i])
        for _ in range(2):  # K = 0: the size of the result is known only once it is computed
            target = 0.5 * accuracy * size * (1.0 / max(float(left.max()), 1e-300) if hybrid and left is not None
                                               else float(spectrum.mass.min()))
            c, err, d = _diagonal_fit(kernel, int(i), op.lambda_max, spectrum.lambda_tail if hybrid else None,
                                      target, peak)
            if method == "auto" and spectrum.n * d > DIAGONAL_BUDGET:
                if spectrum.k == 0:  # no pairs to fall back on: refuse rather than return nothing
                    raise InputError(
                        f"{kernel.name}: θ(x, x) at t={scales[i]:.4g} without eigenpairs needs a polynomial of "
                        f"degree {d} applied to all {spectrum.n:,} vertices' columns ({spectrum.n * d:.3g} "
                        f"column products); make the spectrum with pairs ({remedy('spectrum')}), or ask for "
                        f"it anyway with {remedy('method_chebyshev')}")
                break
            if hybrid:
                assert left is not None  # hybrid needs pairs (check_request): their loop made it
                if y is None:
                    y = np.sqrt(spectrum.mass)[:, None] * np.asarray(spectrum.vectors, dtype=np.float64)
                values[i] = values[i] + polynomial_diagonal(op, c, y) / spectrum.mass
                bound[i] = err * left + floor[i]
            else:
                values[i] = polynomial_diagonal(op, c) / spectrum.mass
                bound[i] = err / spectrum.mass
            methods[i], degrees[i] = ("hybrid" if hybrid else "chebyshev"), d
            if scale is not None or bound[i].max() <= accuracy * np.abs(values[i]).max():
                break
            size = float(np.abs(values[i]).max())
    reference = np.abs(values).max(axis=1)
    result = KernelResult(values, bound, reference, tuple(methods), degrees)
    warn_inaccurate(spectrum, kernel, accuracy, np.atleast_1d(result.relative_bound), result, method,
                    np.zeros(n_scales, dtype=bool), what="θ(x, x)", of="its largest value", floor=floor,
                    left=left, scale=reference)
    if kernel.single:
        return KernelResult(values[0], bound[0], reference[0], tuple(methods), degrees[0])
    return result


def _diagonal_of_pairs(spectrum: Spectrum, kernel: Kernel, *,
                       tight: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                    list[tuple[float, np.ndarray]]]:
    """The pairs' θ(x, x) and its bound: ``(values, left, floor, bound, weights)``, (T, n) but
    ``left`` (n,), the mass the pairs leave out, and ``weights``, :meth:`mhw.Spectrum.tail_weights`
    where they were used (``tight`` and the tail above the floor somewhere), else []."""
    phi2 = np.asarray(spectrum.vectors, dtype=np.float64) ** 2  # (n, K)
    values = np.atleast_2d(kernel(spectrum.values)) @ phi2.T  # (T, n)
    left = np.maximum(1.0 / spectrum.mass - phi2.sum(axis=1), 0.0)  # Σ_{k ≥ K} φ_k(x)²
    if spectrum.complete:
        left[:] = 0.0
    floor = _diagonal_floor(spectrum, kernel, phi2)
    lo = spectrum.lambda_tail
    tail = np.atleast_1d(np.asarray(kernel.sup(lo), dtype=np.float64))[:, None] * left[None, :]
    weights = spectrum.tail_weights() if tight and bool((tail > floor).any()) else []
    if weights:  # the tight tails, where they are smaller, from the proven λ_K on
        lo = spectrum.lambda_next()
        tail = np.minimum(tail, np.atleast_1d(np.asarray(kernel.sup(lo), dtype=np.float64))[:, None] * left)
    for sigma, w in weights:
        shifted = shifted_sups(kernel, lo, spectrum.operator.lambda_max, sigma)
        tail = np.minimum(tail, shifted[:, None] * w[None, :])
    return values, left, floor, tail + floor, weights


def _diagonal_floor(spectrum: Spectrum, kernel: Kernel, phi2: np.ndarray) -> np.ndarray:
    """What the pairs' own errors can add to the spectral θ(x, x), per vertex: (T, n).

    A computed y_i = M^{1/2} φ̃_i errs in two ways (:meth:`mhw.Spectrum.mixing`). It may turn
    towards another pair y_j by θ_ij: that moves g_i φ_i² + g_j φ_j² by 2 θ_ij |g_i − g_j| |φ_i φ_j|
    ≤ θ_ij |g_i − g_j| (φ_i² + φ_j²); the round-off part of θ_ij, δ_j / |λ_i − λ_j| with
    Σ_j δ_j² ≤ δ², sums to at most δ (Σ_j (|g_i − g_j| / |λ_i − λ_j|)²)^{1/2} (Cauchy–Schwarz).
    And it may leave the span by an angle a_i: φ_i(x) then errs by at most e_i / √m_x with
    e_i = √2 a_i (the M-norm bounds the value at x), its square by 2|φ̃_i(x)| e_i / √m_x + e_i² / m_x.
    Its norm is off by δ_i = |‖φ̃_i‖²_M − 1|, and λ̃_i is within
    ε_i of λ_i (:meth:`mhw.Spectrum.value_errors`), which moves g(λ_i) by at most ε_i times |g'|
    near λ_i (twice the difference quotient over a step of at least 2 ε_i: the kernels are smooth
    there). Summed over the pairs, plus the round-off of the sum itself.
    """
    m = spectrum.mass
    phi = np.sqrt(phi2)
    g = np.atleast_2d(kernel(spectrum.values))  # (T, K)
    gk = np.abs(g)
    theta, inverse_gap, rounding, away = spectrum.mixing()
    e = math.sqrt(2.0) * away
    res = spectrum.value_errors()
    lam = np.asarray(spectrum.values, dtype=np.float64)
    step = 1e-6 * np.maximum(lam, 1e-6 * spectrum.operator.lambda_max) + 2 * res
    slope = np.maximum(np.abs(np.atleast_2d(kernel(lam + step)) - g),
                       np.abs(np.atleast_2d(kernel(np.maximum(lam - step, 0.0))) - g)) / step  # |g'| near λ_k
    rows = []
    for row in g:  # Σ_j θ_ij |g_i − g_j|, the round-off's part by Cauchy–Schwarz over j
        diff = np.abs(row[None, :] - row[:, None])
        rows.append((theta * diff).sum(axis=0) + rounding * np.sqrt(((inverse_gap * diff) ** 2).sum(axis=0)))
    turns = np.stack(rows)  # (T, K)
    norm_err = np.abs(m @ phi2 - 1.0)
    out = 2.0 * ((gk * e[None, :]) @ phi.T) / np.sqrt(m)[None, :] + (gk @ e**2)[:, None] / m[None, :]
    out += (2 * turns + gk * norm_err[None, :] + 2 * slope * res[None, :] + 8 * EPS * gk) @ phi2.T
    return out


def _diagonal_fit(kernel: Kernel, i: int, lam_max: float, lo: float | None, target: float,
                  peak: np.ndarray) -> tuple[np.ndarray, float, int]:
    """The polynomial of scale i for a diagonal: ``(coefficients, sup |g − p|, degree)``. For the
    hybrid (``lo`` = λ_K) on the tail [λ_K, λ_max] only, as for a signal (:func:`tail_fit`, weighed
    by q = 1: the mass left out); eigen-free (``lo`` None) on all of [0, λ_max] (:func:`uniform_fit`)."""
    if lo is not None:
        cs, errs, ds = tail_fit(kernel_at(kernel, [i]), lam_max, lo, np.array([1.0, np.inf, np.inf]),
                                np.array([target]), peak[[i]])
        return cs[0], float(errs[0]), int(ds[0])
    return uniform_fit(_row(kernel, i), lam_max, target, float(peak[i]),
                       natural_degree(scales_of(kernel)[i], lam_max))


def _row(kernel: Kernel, i: int) -> Callable[[np.ndarray], np.ndarray]:
    """The i-th scale of a kernel as a function of λ alone."""
    return lambda lam: np.atleast_2d(kernel(np.atleast_1d(lam)))[i]
