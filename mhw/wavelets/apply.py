"""The one way a kernel is applied to a signal: g(L) f, with a true error bound (Eqs. 5, 19, 21; Theorem 5).

Every function of mhw that applies a kernel comes here with a :class:`mhw.Spectrum`, like PyGSP's
single ``filter(method=)``: :func:`apply_kernel` for a signal (n[, c]),
:func:`mhw.wavelets.diagonal.kernel_diagonal` for θ(x, x). Both take the same ``method``:

- ``"spectral"``: with the K pairs alone, Φ (g(λ) ⊙ Φᵀ M f) (Eq. 21);
- ``"spatial"``: the same truncated kernel built in space and integrated against f (Eq. 19),
  the reference route, O(K n²);
- ``"chebyshev"``: eigen-free, p(L) with p a Chebyshev series of g (:mod:`mhw.wavelets.chebyshev`);
  what a spectrum of K = 0 pairs always does;
- ``"hybrid"``: the low band from the pairs, exactly, and p(L) for what they leave out;
- ``"auto"`` (default): per scale, the cheapest way to ``accuracy`` (:mod:`mhw.wavelets.routes`).

Constants (one per connected component) are applied exactly, g(0)·f̄
(:func:`mhw.spectral.harmonics.constant_part`). Of the rest f_c, the pairs leave out
r = f_c − P_K f_c, bounded as :mod:`mhw.wavelets.bounds` says (with g − p in place of g for the
hybrid), plus the eigen-solver's floor (:meth:`mhw.Spectrum.solver_floor`,
:meth:`mhw.Spectrum.vector_errors`). ``bound`` is absolute (units of f, M-norm), per scale and
channel; ``relative_bound`` divides it by the size of the result (:class:`KernelResult`), and a
warning (:class:`mhw.MhwWarning`) quotes it wherever it exceeds ``accuracy``, with what to do.
Times t and eigenvalues are normalized (mean vertex area 1, Section 6.1; physical t · area_unit).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from mhw.errors import InputError, InputTypeError, remedy
from mhw.spectral.budget import polynomial_seconds
from mhw.spectral.harmonics import Spectrum, check_spectrum, constant_part, mass_norm
from mhw.wavelets.bounds import (
    ACCURACY,
    EPS,
    combine,
    lipschitz,
    mass_norm_t,
    power_norms,
    tail_sups,
    warn_inaccurate,
)
from mhw.wavelets.chebyshev import natural_degree, series_of, series_sum, tail_fit, warn_if_stiff
from mhw.wavelets.kernels import Kernel, check_kernel, kernel_at, scales_of
from mhw.wavelets.routes import HYBRID_BUDGET, bisect_lambda, choose_route

if TYPE_CHECKING:
    import pyvista

    from mhw.mesh.mesh import Mesh
    from mhw.spectral.operator import LaplaceBeltrami

__all__ = ["KernelResult", "apply_kernel", "METHODS"]

#: The routes of :func:`apply_kernel` and :func:`mhw.wavelets.diagonal.kernel_diagonal`.
METHODS = ("auto", "spectral", "hybrid", "chebyshev", "spatial")


@dataclass(frozen=True)
class KernelResult:
    """A kernel applied, with its error bound: g(L) f (:func:`apply_kernel`) or θ(x, x)
    (:func:`mhw.kernel_diagonal`).

    Attributes
    ----------
    values : ndarray
        g(L) f: (n[, c]) for one scale, (T, n[, c]) for T. θ(x, x): (n,) or (T, n).
    bound : ndarray
        An upper bound of the error: of ‖values − g(L) f‖_M per scale and channel, () (c,)
        (T,) or (T, c); of |values − θ(x, x)| per vertex, the shape of ``values``.
    reference : ndarray
        The size of the result: ‖values − g(0) f̄‖_M (the non-constant part), the shape of a
        signal's bound; max_x |θ(x, x)| per scale, () or (T,).
    method : tuple of str
        The route taken at each scale.
    degree : ndarray of int, (T,) or ()
        The Chebyshev degree used per scale (0 for the spectral routes).
    """

    values: np.ndarray
    bound: np.ndarray
    reference: np.ndarray
    method: tuple
    degree: np.ndarray

    @property
    def relative_bound(self) -> np.ndarray:
        """The largest bound over the axes the reference does not have (the vertices of a
        diagonal), over the reference: the shape of ``reference`` (0 where both are 0)."""
        b = np.asarray(self.bound)
        ref = np.asarray(self.reference)
        if b.ndim > ref.ndim:
            b = b.max(axis=tuple(range(ref.ndim, b.ndim)))
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(ref > 0, b / ref, np.where(b > 0, np.inf, 0.0))

    def to_pyvista(self, mesh: Mesh, *, name: str = "values", scales: npt.ArrayLike | None = None,
                   k: int | None = None) -> pyvista.DataSet:
        """The mesh as a ``pyvista.PolyData`` with ``values`` as point data, named by
        :mod:`mhw.mesh.fields` (``scales`` (T,) name the first axis of values at T scales); the
        bound beside it (a field of its own when it is per vertex, else field data)."""
        from mhw.mesh.convert import as_mesh
        from mhw.mesh.fields import fields_to_pyvista

        fields = {name: self.values}
        data: dict[str, int | np.ndarray] = {} if k is None else {"k": int(k)}
        b = np.asarray(self.bound)
        if b.shape == np.shape(self.values):
            fields[f"{name}_bound"] = b
        else:
            data[f"{name}_bound"] = b
        ts = None if scales is None else dict.fromkeys(fields, scales)
        return fields_to_pyvista(as_mesh(mesh), fields, scales=ts, field_data=data)


def check_request(spectrum: Spectrum, kernel: Kernel, method: str, accuracy: float) -> None:
    """The InputError (or InputTypeError) that names the fix, for any request of either kind."""
    check_spectrum(spectrum)
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    check_kernel(kernel)
    if isinstance(accuracy, bool) or not isinstance(accuracy, (int, float, np.floating, np.integer)) \
            or not (0 < accuracy < 1):
        raise InputError(f"accuracy must be a number in (0, 1), such as 1e-3; got {accuracy!r}")
    if spectrum.k == 0 and method not in ("auto", "chebyshev"):
        raise InputError(f"method={method!r} needs eigenpairs; an eigen-free spectrum (K = 0) applies "
                         f"kernels with {remedy('method_chebyshev')} (or 'auto')")


def as_signal(spectrum: Spectrum, f: npt.ArrayLike) -> np.ndarray:
    if np.iscomplexobj(f):
        raise InputError("f is complex; apply the kernel to its real and imaginary parts apart")
    try:
        f = np.asarray(f, dtype=np.float64)
    except (TypeError, ValueError):
        hint = "; for a mesh's coordinates pass mesh.vertices" if hasattr(f, "vertices") else ""
        raise InputTypeError(f"f must be an array of numbers, (n,) or (n, c), got {type(f).__name__}{hint}") \
            from None
    spectrum._check_signal(f)
    if not np.isfinite(f).all():
        raise InputError("f has NaN or infinite values")
    return f


# -- signals ----------------------------------------------------------------------------------


def apply_kernel(spectrum: Spectrum, f: npt.ArrayLike, kernel: Kernel, *, method: str = "auto",
                 accuracy: float = ACCURACY) -> KernelResult:
    """g(L) f, the kernel applied to a signal (Eq. 5: θ * f), with a true error bound.

    Parameters
    ----------
    spectrum : Spectrum
        The operator with its K pairs (:func:`mhw.spectrum`); K = 0 is eigen-free.
    f : ndarray, (n,) or (n, c)
    kernel : Kernel
        One scale or T scales (``mhw.heat(t)``, ``mhw.mexican_hat([t1, t2])``, ...).
    method : {"auto", "spectral", "hybrid", "chebyshev", "spatial"}
        See the module documentation.
    accuracy : float
        The relative accuracy aimed at per scale (bound ≤ accuracy · ‖result‖, the
        non-constant part) and above which a warning quotes the bound.

    Returns
    -------
    KernelResult
        ``values`` (n[, c]) or (T, n[, c]); ``bound`` and ``relative_bound`` per scale and
        channel; ``method`` and ``degree`` per scale.

    Examples
    --------
    >>> import numpy as np, mhw
    >>> s = mhw.spectrum(mhw.shapes.icosphere(3), 30, cache=False)
    >>> f = np.random.default_rng(0).normal(size=s.n)      # mostly outside 30 pairs
    >>> res = mhw.apply_kernel(s, f, mhw.heat(0.5))
    >>> res.method, bool(res.relative_bound <= 1e-3)
    (('hybrid',), True)
    """
    check_request(spectrum, kernel, method, accuracy)
    f = as_signal(spectrum, f)
    mass = spectrum.mass
    g0 = np.atleast_1d(np.asarray(kernel(np.zeros(1)), dtype=np.float64).reshape(-1))  # (T,)
    const = constant_part(spectrum, f)
    fc = f - const
    peak = np.atleast_1d(np.asarray(kernel.sup(0.0), dtype=np.float64))
    fc_norm = mass_norm(mass, fc)
    bound = np.multiply.outer(4 * EPS * np.abs(g0), mass_norm(mass, const))  # (T[, c])
    n_scales = g0.size
    floor_limited = np.zeros(n_scales, dtype=bool)
    if spectrum.k == 0 or method == "chebyshev":
        values, bnd, degrees = _eigen_free(spectrum.operator, kernel, fc, fc_norm, peak, accuracy)
        methods = ["chebyshev"] * n_scales
        reference = mass_norm_t(mass, values)
    else:
        values, bnd, methods, degrees, floor_limited, reference = _with_pairs(
            spectrum, kernel, fc, fc_norm, peak, accuracy, method)
    bound = bound + bnd
    if np.any(g0 != 0):  # the constants, exactly (a wavelet has g(0) = 0: nothing to add)
        values += g0[(slice(None),) + (None,) * f.ndim] * const[None]
    result = KernelResult(values, bound, reference, tuple(methods), degrees)
    constant = np.atleast_1d(fc_norm <= 1e3 * EPS * mass_norm(mass, f))  # per channel: nothing to filter
    rel = np.atleast_1d(result.relative_bound)
    rel = np.where(constant[None, :], 0.0, rel) if rel.ndim > 1 else (rel * 0 if np.all(constant) else rel)
    warn_inaccurate(spectrum, kernel, accuracy, rel, result, method, floor_limited, what="the result",
                    of="its size")
    if kernel.single:
        return KernelResult(values[0], bound[0], reference[0], tuple(methods), degrees[0])
    return result


def _eigen_free(op: LaplaceBeltrami, kernel: Kernel, fc: np.ndarray, fc_norm: np.ndarray, peak: np.ndarray,
                accuracy: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """p(L) f_c for every scale, eigen-free: ``(values (T, n[, c]), bound, degrees)``.

    One recurrence serves all scales: each adds c_k T_k y to its own truncated Chebyshev
    series (:func:`mhw.wavelets.chebyshev.chebyshev_series`) and leaves once its bound is below
    half ``accuracy`` of its result's size, measured on the sum itself as it grows. So a scale costs the degree
    its own accuracy needs, and the sequence of sparse products is shared.
    """
    warn_if_stiff(op)
    lam_max = op.lambda_max
    n_scales = peak.size
    series = series_of(lambda lam: np.atleast_2d(kernel(lam)), n_scales, lam_max,
                        max(natural_degree(t, lam_max) for t in scales_of(kernel)))

    def series_bound(i: int, d: int) -> np.ndarray:
        c, tails = series[i]
        rounding = 4 * d * EPS * float(np.abs(c).sum())
        return (float(tails[min(d, tails.size - 1)]) + rounding) * np.asarray(fc_norm)

    def done(i: int, k: int, o: np.ndarray) -> bool:
        c, tails = series[i]
        b = series_bound(i, k)
        size = np.sqrt(np.einsum("n...,n...->...", o, o))  # ‖p(L) f_c‖_M = ‖p(Â) y‖₂
        return bool(np.all(b <= 0.5 * accuracy * np.maximum(size - b, 0.0))
                    or np.all(tails[min(k, tails.size - 1)] <= 4 * k * EPS * np.abs(c).sum()))

    values, degrees = series_sum(op, fc, [c for c, _ in series], done)
    bound = np.stack([series_bound(i, int(d)) for i, d in enumerate(degrees)])
    return values, bound, degrees


def _synthesize(spectrum: Spectrum, g: np.ndarray, f_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Φ (g_t ⊙ f̂) for all T scales and Φ f̂, the projection, in one matrix product:
    ``((T, n[, c]), (n[, c]))``, views of the product's result (its layout is (n, T, c): copying
    it into (T, n, c) would cost a fifth of the product itself)."""
    t, k = g.shape
    fh = f_hat[:, None] if f_hat.ndim == 1 else f_hat
    c = fh.shape[1]
    coeff = (g[:, :, None] * fh[None, :, :]).transpose(1, 0, 2).reshape(k, t * c)  # (k, T*c)
    out = spectrum.vectors @ np.concatenate([coeff, fh], axis=1)  # (n, T*c + c)
    low = out[:, :t * c].reshape(spectrum.n, t, c).transpose(1, 0, 2)  # a view: (T, n, c) by strides
    back = out[:, t * c:]
    if f_hat.ndim == 1:
        return low[..., 0], back[:, 0]
    return low, back


def _spatial(spectrum: Spectrum, g: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Eq. 19: θ(x, y) built in space, integrated against f with the mass: (T, n[, c])."""
    mf = f * (spectrum.mass if f.ndim == 1 else spectrum.mass[:, None])
    phi = np.asarray(spectrum.vectors, dtype=np.float64)
    return np.stack([((phi * gi) @ phi.T) @ mf for gi in g])


def _solver_floor(spectrum: Spectrum, kernel: Kernel, gk: np.ndarray, fc_norm: np.ndarray) -> np.ndarray:
    """What the pairs' own round-off can add to the spectral result, (T[, c]).

    f_c has no constant part, so round-off in the pairs reaches it through λ ≥ λ_1 only:
    each pair's error angle, weighted by the kernel there (twice: in Φ and in Φᵀ), and the
    orthogonality of the whole basis.
    """
    lam_1 = float(spectrum.values[min(spectrum.zero_count, spectrum.k - 1)])
    sup_nonzero = np.atleast_1d(np.asarray(kernel.sup(lam_1), dtype=np.float64))
    # a pair mixed with another by an angle θ ≤ res/gap changes g(L) f by at most
    # |g(λ_i) − g(λ_j)| θ ≤ min(|g(λ_i)| θ, sup|g'| res): the smaller of the two per pair
    angles, res_abs = spectrum.vector_errors()
    slope = lipschitz(kernel, lam_1, spectrum.operator.lambda_max)
    weighted = 2.0 * np.minimum(np.abs(gk) * angles[None, :], slope[:, None] * res_abs[None, :]).sum(axis=1)
    return np.multiply.outer(weighted + spectrum.solver_floor() * sup_nonzero, fc_norm)


def _with_pairs(spectrum: Spectrum, kernel: Kernel, fc: np.ndarray, fc_norm: np.ndarray, peak: np.ndarray,
                accuracy: float, method: str) -> tuple:
    """The spectral result (Eq. 21) and, at the scales :func:`choose_route` picks, the hybrid's
    eigen-free tail: ``(values, bound, methods, degrees, floor_limited, reference)``, the last
    ‖values‖_M per scale and channel."""
    op = spectrum.operator
    n_scales = peak.size
    scale = np.multiply.outer(peak, fc_norm)  # sup|g|·‖f_c‖: for a result that is 0
    while True:
        f_hat = spectrum.forward(fc)
        gk = np.atleast_2d(kernel(spectrum.values))  # (T, K)
        values, back = _synthesize(spectrum, gk, f_hat)  # Φ f̂ rides along: one pass over Φ
        if method == "spatial":
            values = _spatial(spectrum, gk, fc)
        floor = _solver_floor(spectrum, kernel, gk, fc_norm)  # (T[, c])
        if spectrum.complete:  # nothing is left out
            r, norms, tail = None, None, np.zeros_like(floor)
        else:
            # r keeps a round-off trace of the span; the tail bound needs none removed, since
            # ‖q(L)(I − P) r‖ ≤ ‖q(L) r‖, and that trace is the solver's floor, counted apart
            r = fc - back
            norms = power_norms(op, r)
            tail = combine(tail_sups(kernel, spectrum.lambda_tail, op.lambda_max), norms)
        # ‖Φ a‖_M = ‖a‖₂ for M-orthonormal pairs (Parseval): the size of each scale's result from its
        # K coefficients, not from another pass over (T, n, c) values
        ref = (mass_norm_t(spectrum.mass, values) if method == "spatial" else
               np.sqrt(np.einsum("tk...,tk...->t...", coef := gk.reshape(gk.shape + (1,) * (fc.ndim - 1))
                                 * f_hat[None], coef)))
        target = accuracy * np.where(ref > 0, ref, scale)
        # the hybrid helps where what the pairs leave out is too large, not the floor
        short = (tail > np.maximum(0.5 * target, floor)).reshape(n_scales, -1).any(axis=1)
        if method == "auto":
            short &= np.array([spectrum.n * natural_degree(t, op.lambda_max) <= HYBRID_BUDGET
                               for t in scales_of(kernel)])

        def lam_needed(sel: npt.NDArray[np.bool_], norms: npt.NDArray[np.float64] | None = norms,
                       target: npt.NDArray[np.float64] = target, spectrum: Spectrum = spectrum) -> float | None:
            assert norms is not None  # choose_route asks it only of an incomplete spectrum, which has them
            sub = kernel_at(kernel, np.flatnonzero(sel))
            goal = 0.5 * target.reshape(n_scales, -1)[sel].min(axis=1)

            def meets(lam: float) -> bool:
                return bool(np.all(combine(tail_sups(sub, lam, op.lambda_max), norms)
                                   .reshape(goal.size, -1).max(axis=1) <= goal))
            return bisect_lambda(meets, spectrum.lambda_tail, min(spectrum.lambda_reach(), op.lambda_max))

        def tail_seconds(sel: npt.NDArray[np.bool_], spectrum: Spectrum = spectrum) -> float:
            degree = max(natural_degree(t, op.lambda_max) for t, s in zip(scales_of(kernel), sel,
                                                                          strict=True) if s)
            return polynomial_seconds(op.stiffness.nnz, fc.size // spectrum.n, degree, int(sel.sum()),
                                      spectrum.n)

        route = choose_route(spectrum, method, short, lam_needed, tail_seconds)
        if not isinstance(route, Spectrum):
            need = route
            break
        spectrum = route  # more pairs: start again with them (the caller's spectrum is unchanged)
    bound = tail + floor
    floor_limited = (floor >= tail).reshape(n_scales, -1).all(axis=1)
    methods = [method if method != "auto" else "spectral"] * n_scales
    degrees = np.zeros(n_scales, dtype=int)
    if need.any() and not spectrum.complete:
        assert r is not None and norms is not None  # made above for every incomplete spectrum
        idx = np.flatnonzero(need)
        sub = kernel_at(kernel, idx)
        # a quarter of the accuracy: the series converges geometrically, so this costs a few
        # degrees and leaves the bound well inside the accuracy for the round-off and the floor
        goal = 0.25 * target.reshape(n_scales, -1)[idx].min(axis=1)
        coeffs, bnd, degs = tail_fit(sub, op.lambda_max, spectrum.lambda_tail, norms, goal, peak[idx])
        out, _ = series_sum(op, r, coeffs, lambda i, k, o: False, block_steps=32)
        for j, i in enumerate(idx):
            values[i] += out[j]
            bound[i] = bnd[j] + floor[i]
            methods[i] = "hybrid"
            degrees[i] = degs[j]
        ref[idx] = mass_norm_t(spectrum.mass, values[idx])
    return values, bound, methods, degrees, floor_limited, ref
