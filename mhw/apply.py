"""One way to apply a kernel: g(L) f with a true error bound (Eqs. 5, 19, 21; Theorem 5).

Every function of mhw that applies a kernel to a signal (convolution, CWT, DWT,
kernel rows, mean curvature, keypoints, filters, pipelines) comes here, like
PyGSP's single ``filter(method=)``. Methods:

- ``"spectral"``: Φ (g(λ) ⊙ Φᵀ M f) with the K pairs of the basis (Eq. 21);
- ``"spatial"``: the same truncated kernel built in space and integrated
  against f (Eq. 19): the reference route, O(K n²);
- ``"chebyshev"``: eigen-free, p(L) f with p the Chebyshev interpolant of g on
  [0, λ_max] (Hammond et al. 2011), by sparse products only;
- ``"hybrid"``: the low band from the basis, exactly, and p(L) applied to the
  part of f the basis leaves out;
- ``"auto"`` (default): per scale, spectral where its bound meets ``accuracy``,
  hybrid where it does not (when the basis carries its operator).

**The bound.** Constants (one per connected component) are applied exactly,
g(0)·f̄, so nothing below depends on where the mesh sits or on a constant added
to f. Let f_c be the rest and r = f_c − P_K f_c the part outside the basis. The
pairs left out add g(L) r, and for any q > 0 on the tail,

    ‖g(L) r‖_M ≤ sup_{λ_K ≤ λ ≤ λ_max} |g(λ) / q(λ)| · ‖q(L) r‖_M .

mhw takes the smallest of q = 1 (Theorem 5), λ and λ², whose norms ‖L r‖, ‖L² r‖
cost two sparse products; for a wavelet at small t, where g grows like λ on the
tail, q = λ makes the bound tight. For the hybrid the same holds with g − p in
place of g. To this is added the floor of the eigen-solver: the pairs are exact
only to their backward error and orthogonality (:func:`solver_floor`).
``bound`` is absolute (units of f, M-norm), per scale and channel;
``relative_bound`` divides it by the M-norm of the non-constant part of the result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev as npcheb

from mhw.eigen import Eigenbasis, eigenvalue_count, mass_norm
from mhw.errors import InputError, InputTypeError, MhwWarning, warn
from mhw.errors import remedy as _remedy
from mhw.kernels import Kernel, mexican_hat
from mhw.mesh import Mesh
from mhw.operator import LaplaceBeltrami, laplace_beltrami, one_norm

__all__ = ["KernelResult", "DiagonalResult", "apply_kernel", "kernel_diagonal_bounded", "solver_floor",
           "required_k", "METHODS", "ACCURACY"]

METHODS = ("auto", "spectral", "hybrid", "chebyshev", "spatial")
#: Default relative accuracy of every result mhw returns.
ACCURACY = 1e-3
#: ``auto`` starts a hybrid only when n × its natural degree (:func:`natural_degree`) is below
#: this. The hybrid costs about that many sparse multiply-adds times the row length; 2e9 is a
#: degree of 2,000 at a million vertices, some 30 s on two cores, well under the minutes the
#: eigenbasis of such a mesh took. (It was 2e7 up to 0.2: at 200,000 vertices "auto" then left
#: t = 8 spectral on K = 300 pairs, with a warning that it was 0.94 off.)
HYBRID_BUDGET = 2e9
#: Polynomial degrees tried, smallest first.
DEGREES = (4, 8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256, 384, 512, 768, 1024, 1536, 2048)
#: Floating-point allowance of a polynomial recurrence, relative to sup|g|·‖f‖_M per degree.
EPS = np.finfo(np.float64).eps
#: Margin on a supremum read off a grid of 4,000 log-spaced points (smooth kernels).
GRID_MARGIN = 1.01


@dataclass(frozen=True)
class KernelResult:
    """g(L) f with its error bound.

    Attributes
    ----------
    values : ndarray, (n[, c]) for a single-scale kernel, (T, n[, c]) for T scales
    bound : ndarray, () or (c,), or (T,) or (T, c)
        An upper bound of ‖values − g(L) f‖_M (absolute, in the units of f).
    reference : ndarray, same shape as ``bound``
        ‖values − g(0) f̄‖_M, the size of the non-constant part of the result.
    method : tuple of str
        The method used at each scale.
    degree : ndarray of int, (T,) or ()
        The Chebyshev degree used per scale (0 for the spectral methods).
    """

    values: np.ndarray
    bound: np.ndarray
    reference: np.ndarray
    method: tuple
    degree: np.ndarray

    @property
    def relative_bound(self) -> np.ndarray:
        """``bound / reference`` (0 where both are 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.where(self.reference > 0, self.bound / self.reference,
                           np.where(self.bound > 0, np.inf, 0.0))
        return rel


# -- the pieces -------------------------------------------------------------------


def solver_floor(basis: Eigenbasis) -> float:
    """How M-orthonormal the pairs are: ‖ΦᵀMΦ − I‖_max · √K (kept in ``basis.meta``)."""
    if "floor" not in basis.meta:
        phi = np.asarray(basis.vectors, dtype=np.float64)
        gram = phi.T @ (basis.mass[:, None] * phi)
        gram[np.diag_indices_from(gram)] -= 1.0
        basis.meta["floor"] = max(float(np.abs(gram).max()), EPS) * math.sqrt(basis.k)
    return float(basis.meta["floor"])


def vector_errors(basis: Eigenbasis) -> np.ndarray:
    """A bound of each eigenvector's error angle: its residual over its gap (Davis–Kahan), (K,).

    ``sin θ_i ≤ ‖A y_i − λ_i y_i‖ / gap_i``, with the gap to the nearest eigenvalue of another
    cluster (vectors inside a cluster of equal eigenvalues may mix: every kernel is equal on
    them). The last pair's gap is taken to the one below it. Without the operator the
    residuals are not known and the orthogonality error stands in for them.
    """
    if "vector_errors" in basis.meta:
        return basis.meta["vector_errors"]
    lam = np.asarray(basis.values, dtype=np.float64)
    if basis.operator is not None:
        a_norm = one_norm(basis.operator.symmetric())
        res = basis.residuals(basis.operator) * a_norm  # absolute residuals
    else:
        a_norm = max(float(lam[-1]), 1e-300)
        res = np.full(lam.size, solver_floor(basis) * a_norm)
    cluster = 1e-9 * a_norm + 10 * res.max()
    gaps = np.full(lam.size, np.inf)
    for i in range(lam.size):
        d = np.abs(lam - lam[i])
        d = d[d > cluster]
        if d.size:
            gaps[i] = d.min()
    err = np.minimum(1.0, res / np.maximum(gaps, 1e-300))
    zero = lam <= 1e-9 * a_norm
    err[zero] = 0.0  # the constants are exact (set so by the solver)
    res = np.where(zero, 0.0, res)
    basis.meta["vector_errors"] = (err, res)
    return err, res


def _lipschitz(kernel: Kernel, lo: float, hi: float) -> np.ndarray:
    """sup |g'(λ)| over [lo, hi] per scale (finite differences on a fine grid, with a margin)."""
    lam = _grid(lo, hi)
    g = np.atleast_2d(kernel(lam))
    slope = np.abs(np.diff(g, axis=1)) / np.diff(lam)[None, :]
    return slope.max(axis=1) * 1.1


def _constants(basis: Eigenbasis | None, op: LaplaceBeltrami | None, f: np.ndarray) -> np.ndarray:
    """The part of f in the null space of L: its mass-weighted mean on each component."""
    mass = basis.mass if basis is not None else op.mass
    if basis is not None:
        z = np.flatnonzero(basis.values <= 1e-9 * max(float(basis.values[-1]), 1e-300))
        # a zero mode is constant on its component and 0 elsewhere: it names the component
        labels = (np.argmax(np.abs(np.asarray(basis.vectors[:, z], dtype=np.float64)), axis=1)
                  if z.size else np.zeros(len(mass), dtype=np.int64))
    else:
        from scipy.sparse.csgraph import connected_components

        _, labels = connected_components(op.stiffness, directed=False)
    m = mass if f.ndim == 1 else mass[:, None]
    n_comp = int(labels.max()) + 1
    area = np.bincount(labels, weights=mass, minlength=n_comp)
    if f.ndim == 1:
        mean = np.bincount(labels, weights=m * f, minlength=n_comp) / area
    else:
        mean = np.stack([np.bincount(labels, weights=m[:, 0] * f[:, j], minlength=n_comp)
                         for j in range(f.shape[1])], axis=1) / area[:, None]
    return mean[labels]


def _lambda_max(op: LaplaceBeltrami) -> tuple[float, object]:
    a = op.symmetric().tocsr()
    return one_norm(a), a


#: The eigen-free route warns when λ_max exceeds this multiple of the median row's 1-norm.
STIFF_RATIO = 100.0
_STIFF_CHECKED: set = set()  # the operators (by content key) already checked in this process


def _warn_if_stiff(op: LaplaceBeltrami, a, lam_max: float) -> None:
    """Warn (once per operator) when a few rows set λ_max: the eigen-free degree grows as √λ_max."""
    if op.key in _STIFF_CHECKED:
        return
    _STIFF_CHECKED.add(op.key)
    rows = np.add.reduceat(np.abs(a.data), a.indptr[:-1]) if a.nnz else np.zeros(1)
    median = float(np.median(rows))
    if median > 0 and lam_max > STIFF_RATIO * median:
        share = float(np.mean(rows > 0.1 * lam_max))
        hint = (f" {_remedy('intrinsic_delaunay')} bounds it on scans"
                if op.method == "cotan" else "")
        warn(f"eigen-free: λ_max ≤ {lam_max:.4g} is {lam_max / median:.0f}× the median row of the operator "
             f"(set by {share:.2%} of the vertices: badly shaped triangles); the polynomial degree grows "
             f"as √(t·λ_max), so this costs {np.sqrt(lam_max / (10 * median)):.1f}× a clean mesh's "
             f"time.{hint}", MhwWarning)


def _grid(lo: float, hi: float) -> np.ndarray:
    lo = max(lo, hi * 1e-12, 1e-300)
    return np.unique(np.concatenate([np.geomspace(lo, hi, 4000), np.linspace(lo, hi, 2000)]))


def _tail_sups(kernel: Kernel, lo: float, hi: float, g_minus=None) -> np.ndarray:
    """sup over [lo, hi] of |g(λ) − p(λ)| / λ^j for j = 0, 1, 2: (3, T)."""
    lam = _grid(lo, hi)
    vals = np.atleast_2d(kernel(lam))
    if g_minus is not None:
        vals = vals - g_minus(lam)
    a = np.abs(vals)
    return np.stack([(a / lam**j).max(axis=1) for j in range(3)]) * GRID_MARGIN


def _norms(op: LaplaceBeltrami | None, r: np.ndarray) -> np.ndarray:
    """‖r‖_M, ‖L r‖_M, ‖L² r‖_M per channel: (3, c) or (3,)."""
    out = [mass_norm(op.mass, r)]
    x = r
    for _ in range(2):
        x = op.apply(x)
        out.append(mass_norm(op.mass, x))
    return np.stack(out)


def _combine(sups: np.ndarray, norms: np.ndarray) -> np.ndarray:
    """min_j sup_j · norm_j: (T[, c]); a norm of inf (not known) never wins."""
    with np.errstate(invalid="ignore"):
        prod = sups * norms[:, None] if norms.ndim == 1 else sups[:, :, None] * norms[:, None, :]
    return np.nan_to_num(prod, nan=np.inf).min(axis=0)


def natural_degree(t: float | None, lam_max: float) -> int:
    """About the degree a Chebyshev interpolant of λ^p e^{−λt} on [0, λ_max] needs: 2√(t λ_max) + 16.

    Below it the error hardly falls with the degree, so a fit is not judged stagnant there.
    """
    if t is None or not np.isfinite(t) or t <= 0:
        return 512
    return int(2 * math.sqrt(t * lam_max) + 16)


def _interpolant(g, lam_max: float, degree: int) -> tuple[np.ndarray, float]:
    """numpy's Chebyshev interpolant of g on [0, λ_max] and what a grid can miss of its error.

    Returns ``(coefficients, tail)``: a grid of points misses the wiggles of g − p
    between them by at most the coefficients of the degrees above ``degree``, which
    ``tail`` sums (from the interpolant of twice the degree).
    """
    def on_unit(x):
        return g(lam_max * (x + 1) / 2)

    c = npcheb.chebinterpolate(on_unit, degree)
    tail = float(np.abs(npcheb.chebinterpolate(on_unit, 2 * degree + 2)[degree + 1:]).sum())
    return c, tail


def _fit(kernel_i, lam_max: float, lo: float, target: float, norms: np.ndarray, peak: float,
         natural: int = 512):
    """The Chebyshev interpolant of one scale's g on [0, λ_max] of the lowest degree whose
    tail bound (see the module doc) meets ``target``: (coefficients, bound per channel, degree).
    Past ``natural`` (see :func:`natural_degree`) a degree that does not halve the bound ends
    the search: round-off, or a target no degree reaches."""
    last = None
    for d in (d for d in DEGREES if d <= max(4 * natural, DEGREES[0])):
        c, tail = _interpolant(kernel_i, lam_max, d)
        p = lambda lam, c=c: npcheb.chebval(2 * lam / lam_max - 1, c)  # noqa: E731
        sups = _tail_sups(_OneScale(kernel_i), lo, lam_max, g_minus=lambda lam, p=p: p(lam)[None])
        sups = sups + tail
        rounding = 4 * d * EPS * peak
        bound = _combine(sups, norms)[0] + rounding * norms[0]
        if last is not None and d > natural and np.max(bound) > 0.5 * np.max(last[1]):
            # stagnating (round-off, or a target below what any degree reaches): keep the
            # lower degree unless this one is better
            if np.max(bound) >= np.max(last[1]):
                break
            last = (c, bound, d)
            break
        last = (c, bound, d)
        if np.max(bound) <= target:
            break
    return last


class _OneScale:
    """A kernel of one scale as a callable (the pieces above take Kernel-like callables)."""

    def __init__(self, fn) -> None:
        self.fn = fn

    def __call__(self, lam):
        return np.atleast_2d(self.fn(lam))


def _recurrence(a, coeffs: list, y: np.ndarray, lam_max: float) -> list:
    """Σ_k c_k T_k(2A/λ_max − I) y for every coefficient vector, on one shared recurrence."""
    m = max(len(c) for c in coeffs)
    out = [c[0] * y for c in coeffs]
    if m == 1:
        return out
    s = 2.0 / lam_max
    t_prev, t_cur = y, s * (a @ y) - y
    for i, c in enumerate(coeffs):
        if len(c) > 1:
            out[i] = out[i] + c[1] * t_cur
    for k in range(2, m):
        t_prev, t_cur = t_cur, 2.0 * (s * (a @ t_cur) - t_cur) - t_prev
        for i, c in enumerate(coeffs):
            if len(c) > k:
                out[i] = out[i] + c[k] * t_cur
    return out


def _polynomial(op: LaplaceBeltrami, a, coeffs: list, x: np.ndarray, lam_max: float) -> list:
    """p(L) x = M^{-1/2} p(A) M^{1/2} x for each p."""
    sq = np.sqrt(op.mass) if x.ndim == 1 else np.sqrt(op.mass)[:, None]
    return [y / sq for y in _recurrence(a, coeffs, x * sq, lam_max)]


# -- the one function -------------------------------------------------------------


def apply_kernel(basis, f, kernel: Kernel, *, method: str = "auto", accuracy: float = ACCURACY,
                 warn_if_inaccurate: bool = True) -> KernelResult:
    """g(L) f, the kernel applied to a signal (Eq. 5: θ * f), with a true error bound.

    Parameters
    ----------
    basis : Eigenbasis or LaplaceBeltrami
        An eigenbasis (with its operator, as :func:`mhw.eigenbasis` returns it, for the
        hybrid), or an operator alone (then only ``"chebyshev"``, which ``"auto"`` picks).
    f : ndarray, (n,) or (n, c)
    kernel : Kernel
        One scale or T scales (``mhw.heat(t)``, ``mhw.mexican_hat([t1, t2])``, ...).
    method : {"auto", "spectral", "hybrid", "chebyshev", "spatial"}
        See the module documentation.
    accuracy : float
        The relative accuracy ``auto`` aims at, per scale (bound ≤ accuracy · ‖result‖,
        the non-constant part), and above which a warning quotes the bound.
    warn_if_inaccurate : bool
        Warn (``MhwWarning``) where the bound exceeds ``accuracy``.

    Returns
    -------
    KernelResult
        ``values`` (n[, c]) or (T, n[, c]); ``bound`` and ``relative_bound`` per scale and
        channel; ``method`` and ``degree`` per scale.

    Examples
    --------
    >>> import numpy as np, mhw
    >>> sphere = mhw.shapes.icosphere(3)
    >>> basis = mhw.eigenbasis(sphere, 30, cache=False)
    >>> f = np.random.default_rng(0).normal(size=basis.n)      # mostly outside 30 pairs
    >>> res = mhw.apply_kernel(basis, f, mhw.heat(0.5))
    >>> res.method, bool(res.relative_bound <= 1e-3)
    (('hybrid',), True)
    >>> mhw.apply_kernel(basis, f, mhw.heat(0.5), method="spectral", warn_if_inaccurate=False).method
    ('spectral',)
    """
    asked = method
    basis, op, method = _resolve(basis, kernel, method, accuracy)
    mass = basis.mass if basis is not None else op.mass
    f = np.asarray(f, dtype=np.float64)
    if f.ndim not in (1, 2) or f.shape[0] != mass.shape[0]:
        raise InputError(f"f must have shape ({mass.shape[0]},) or ({mass.shape[0]}, c), got {f.shape}")
    if not np.isfinite(f).all():
        raise InputError("f has NaN or infinite values")

    g0 = np.atleast_1d(np.asarray(kernel(np.zeros(1)), dtype=np.float64).reshape(-1))  # (T,)
    n_scales = g0.size
    const = _constants(basis, op, f)
    fc = f - const
    peak = np.atleast_1d(np.asarray(kernel.sup(0.0), dtype=np.float64))
    fc_norm = mass_norm(mass, fc)
    bound = np.multiply.outer(4 * EPS * np.abs(g0), mass_norm(mass, const))  # (T[, c])
    methods = [method] * n_scales
    degrees = np.zeros(n_scales, dtype=int)
    floor_limited = np.zeros(n_scales, dtype=bool)
    lam_max, a = _lambda_max(op) if op is not None else (None, None)
    if basis is None or method == "chebyshev":
        if warn_if_inaccurate:
            _warn_if_stiff(op, a, lam_max)
        values, bnd, degrees[:] = _eigen_free(op, a, lam_max, kernel, fc, fc_norm, peak, accuracy)
        bound = bound + bnd
    else:
        values, bnd, floor_limited = _with_basis(basis, op, a, lam_max, kernel, fc, fc_norm, peak,
                                                 accuracy, method, methods, degrees)
        bound = bound + bnd
    reference = mass_norm_t(mass, values)
    if np.any(g0 != 0):  # the constants, exactly (a wavelet has g(0) = 0: nothing to add)
        values += g0[(slice(None),) + (None,) * f.ndim] * const[None]
    result = KernelResult(values, bound, reference, tuple(methods), degrees)
    if warn_if_inaccurate:
        constant = np.atleast_1d(fc_norm <= 1e3 * EPS * mass_norm(mass, f))  # per channel
        _warn(result, kernel, accuracy, basis, asked, floor_limited, constant)
    if kernel.single:
        return KernelResult(values[0], bound[0], reference[0], tuple(methods), degrees[0])
    return result


def _resolve(basis, kernel, method: str, accuracy: float):
    """``(basis or None, operator or None, method)`` of a request, or the InputError that names the fix."""
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    if not isinstance(kernel, Kernel):
        raise InputTypeError(f"expected an mhw kernel ({_remedy('kernels')}), got "
                             f"{type(kernel).__name__}")
    if not (0 < accuracy < 1):
        raise InputError(f"accuracy must be in (0, 1), got {accuracy}")
    if isinstance(basis, LaplaceBeltrami):
        method = "chebyshev" if method == "auto" else method
        if method != "chebyshev":
            raise InputError(f"method={method!r} needs an eigenbasis; with an operator alone "
                             f"use {_remedy('method_chebyshev')} (or 'auto')")
        return None, basis, method
    if isinstance(basis, Eigenbasis):
        if method in ("hybrid", "chebyshev") and basis.operator is None:
            raise InputError(f"method={method!r} needs the basis' operator; compute the basis "
                             f"with {_remedy('keep_operator')}, which keeps it")
        return basis, basis.operator, method
    raise InputTypeError(f"expected an mhw.Eigenbasis or LaplaceBeltrami, got {type(basis).__name__}")


def _eigen_free(op, a, lam_max, kernel, fc, fc_norm, peak, accuracy):
    """p(L) f_c for every scale, eigen-free: ``(values (T, n[, c]), bound, degrees)``.

    One three-term recurrence T_k(Â) y, y = M^{1/2} f_c, serves all scales: each scale
    adds c_k T_k y to its own sum (its truncated Chebyshev series, :func:`chebyshev_series`)
    and leaves the recurrence once its bound is below half ``accuracy`` of its result's
    size, measured on the sum itself as it grows (:func:`_series_bound`). So a scale costs
    the degree its own accuracy needs, and the sequence of sparse products is shared.
    """
    n_scales = peak.size
    scales = kernel.scales if kernel.scales is not None else [None] * n_scales
    series = [chebyshev_series(lambda lam, i=i: np.atleast_2d(kernel(np.atleast_1d(lam)))[i], lam_max,
                               natural_degree(scales[i], lam_max)) for i in range(n_scales)]
    sq = np.sqrt(op.mass) if fc.ndim == 1 else np.sqrt(op.mass)[:, None]
    shape = fc.shape
    y = np.ascontiguousarray(fc * sq).reshape(-1)
    out = np.zeros((n_scales, y.size))
    degrees = np.zeros(n_scales, dtype=int)
    bound = np.zeros((n_scales,) + np.shape(fc_norm))
    active = list(range(n_scales))
    block = np.empty((BLOCK_STEPS, y.size))  # T_k y for the degrees of one block, k0 … k0 + B − 1
    block[0] = y
    products = _Products(a, 2.0 / lam_max, shape)
    t_prev, t_cur, k, k0, filled = None, block[0], 0, 0, 1
    try:
        while active:
            for row in range(filled, BLOCK_STEPS):  # T_{k+1} = 2 (s A − I) T_k − T_{k−1}
                products.step(t_cur, t_prev, block[row])
                t_prev, t_cur, k = t_cur, block[row], k + 1
            coeffs = np.zeros((len(active), BLOCK_STEPS))
            for j, i in enumerate(active):
                seg = series[i][0][k0:k0 + BLOCK_STEPS]
                coeffs[j, :seg.size] = seg
            out[active] += coeffs @ block  # one product per block, not an update per degree
            for i in list(active):
                c, tails = series[i]
                b = _series_bound(c, tails, k, fc_norm)
                o = out[i].reshape(shape)
                size = np.sqrt(np.einsum("n...,n...->...", o, o))  # ‖p(L) f_c‖_M = ‖p(Â) y‖₂
                if np.all(b <= 0.5 * accuracy * np.maximum(size - b, 0.0)) or k >= c.size - 1 or \
                        np.all(tails[min(k, tails.size - 1)] <= 4 * k * EPS * np.abs(c).sum()):
                    bound[i], degrees[i] = b, k  # met, or nothing left to gain
                    active.remove(i)
            t_prev, t_cur = t_prev.copy(), t_cur.copy()  # their rows are the next block's
            k0, filled = k + 1, 0
    finally:
        products.close()
    values = out.reshape((n_scales,) + shape)
    values /= sq[None]
    return values, bound, degrees


#: Degrees per block of the eigen-free recurrence: the block's Chebyshev vectors are added to
#: every scale's sum by one matrix product, and each scale's bound is checked once per block.
BLOCK_STEPS = 8


class _Products:
    """The recurrence's step, out = 2 (s A − I) x − prev (s A x − x at the first), on row
    blocks of A in threads: scipy's sparse product and numpy's arithmetic release the GIL,
    so the cores share each step. Threads: ``MHW_THREADS``, else the cores (at most 4) for
    n ≥ :data:`THREADED_MIN_N`, and 1 inside a daemonic worker (Dask's)."""

    def __init__(self, a, s: float, shape: tuple) -> None:
        self.a, self.s, self.shape = a, s, shape
        n = a.shape[0]
        count = _threads(n)
        cuts = np.searchsorted(a.indptr, np.linspace(0, a.nnz, count + 1)[1:-1])
        edges = [0] + [int(c) for c in cuts] + [n]
        self.blocks = [(r0, r1, a[r0:r1]) for r0, r1 in zip(edges[:-1], edges[1:], strict=True) if r1 > r0]
        self.pool = None
        if len(self.blocks) > 1:
            from concurrent.futures import ThreadPoolExecutor

            self.pool = ThreadPoolExecutor(len(self.blocks))

    def _rows(self, r0: int, r1: int, a_rows, x, prev, out) -> None:
        part = out[r0:r1]
        np.multiply(a_rows @ x, self.s if prev is None else 2.0 * self.s, out=part)
        part -= x[r0:r1]
        if prev is not None:
            part -= x[r0:r1]
            part -= prev[r0:r1]

    def step(self, x: np.ndarray, prev, out: np.ndarray) -> None:
        x2, out2 = x.reshape(self.shape), out.reshape(self.shape)
        prev2 = None if prev is None else prev.reshape(self.shape)
        if self.pool is None:
            self._rows(0, self.a.shape[0], self.a, x2, prev2, out2)
            return
        futures = [self.pool.submit(self._rows, r0, r1, rows, x2, prev2, out2) for r0, r1, rows in self.blocks]
        for f in futures:
            f.result()

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown()


#: The eigen-free recurrence runs its sparse products in threads from this many vertices on.
THREADED_MIN_N = 50_000


def _threads(n: int) -> int:
    import multiprocessing as mp

    from mhw._cores import available_cores, requested_count

    wanted = requested_count("MHW_THREADS")
    if wanted is not None:
        return wanted
    if n < THREADED_MIN_N or mp.current_process().daemon:
        return 1
    return int(min(4, available_cores()))


#: The largest degree of one eigen-free series (2¹⁴ + 1 Chebyshev points fit it).
MAX_SERIES_DEGREE = 12288


def chebyshev_series(g, lam_max: float, natural: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """The Chebyshev series of g on [0, λ_max], and the bound of its truncation at every degree.

    Returns ``(c, tails)``: ``c[k]`` the coefficients (from g at N Chebyshev points by one
    DCT, N doubling until the top quarter of the coefficients is at round-off), and
    ``tails[d]`` ≥ sup |g − Σ_{k≤d} c_k T_k| on [0, λ_max]: the coefficients above d plus
    twice those of the top quarter (what aliasing can have moved into the others). Unlike an
    interpolant of degree d, the truncations of one series are nested, so one recurrence can
    stop at any degree (the heat kernel's series decays fast: a smooth function's does).
    """
    from scipy.fft import dct

    m = 1 << max(6, int(math.ceil(math.log2(max(4 * natural, 64)))))
    while True:
        x = np.cos(np.pi * (np.arange(m) + 0.5) / m)
        c = dct(np.asarray(g(lam_max * (x + 1) / 2), dtype=np.float64), type=2) / m
        c[0] *= 0.5
        size = np.abs(c).sum()
        top = np.abs(c[3 * m // 4:]).sum()
        if top <= 1e3 * EPS * max(size, 1e-300) or m >= 4 * MAX_SERIES_DEGREE // 3:
            break
        m *= 2
    keep = c[: 3 * m // 4]
    tails = np.concatenate([np.cumsum(np.abs(keep[::-1]))[::-1][1:], [0.0]]) + 2 * top
    return keep, tails


def _series_bound(c: np.ndarray, tails: np.ndarray, d: int, fc_norm) -> np.ndarray:
    """‖g(L) f_c − S_d(L) f_c‖_M ≤ (sup|g − S_d| + rounding) · ‖f_c‖_M, per channel."""
    rounding = 4 * d * EPS * float(np.abs(c).sum())
    return (float(tails[min(d, tails.size - 1)]) + rounding) * np.asarray(fc_norm)


def _solver_floor_per_scale(basis, kernel, gk, lam_max, fc_norm) -> np.ndarray:
    """What the pairs' own round-off can add to the spectral result, (T[, c]) (see :func:`solver_floor`).

    f_c has no constant part, so round-off in the pairs reaches it through λ ≥ λ_1
    only: each pair's error angle, weighted by the kernel there (twice: in Φ and in
    Φᵀ), and the orthogonality of the whole basis.
    """
    lam_k = float(basis.values[-1])
    n_zero = int(np.count_nonzero(basis.values <= 1e-9 * max(lam_k, 1e-300)))
    lam_1 = float(basis.values[min(n_zero, basis.k - 1)])
    sup_nonzero = np.atleast_1d(np.asarray(kernel.sup(lam_1), dtype=np.float64))
    # a pair mixed with another by an angle θ ≤ res/gap changes g(L) f by at most
    # |g(λ_i) − g(λ_j)| θ ≤ min(|g(λ_i)| θ, sup|g'| res): the smaller of the two per pair
    angles, res_abs = vector_errors(basis)
    slope = _lipschitz(kernel, lam_1, lam_max if lam_max is not None else 2 * lam_k)
    weighted = 2.0 * np.minimum(np.abs(gk) * angles[None, :], slope[:, None] * res_abs[None, :]).sum(axis=1)
    return np.multiply.outer(weighted + solver_floor(basis) * sup_nonzero, fc_norm)


def _with_basis(basis, op, a, lam_max, kernel, fc, fc_norm, peak, accuracy, method, methods, degrees):
    """The spectral result (Eq. 21) and, at the scales that need it, the hybrid's eigen-free tail.

    Returns ``(values, bound, floor_limited)``; fills ``methods`` and ``degrees`` per scale.
    """
    n_scales = peak.size
    f_hat = basis.forward(fc)
    gk = np.atleast_2d(kernel(basis.values))  # (T, K)
    if method == "spatial":
        values = _spatial(basis, gk, fc)
        back = basis.inverse(f_hat)
    else:  # Φ f̂ rides along in the synthesis product: one pass over Φ for both
        values, back = _synthesize(basis, gk, f_hat, with_inverse=True)
    r = fc - back
    r = r - basis.project(r)  # once more: the low band of r down to round-off
    lam_k = float(basis.values[-1])
    floor = _solver_floor_per_scale(basis, kernel, gk, lam_max, fc_norm)  # (T[, c])
    norms = None
    if basis.k >= basis.n:  # complete: nothing is left out
        tail = np.zeros_like(floor)
    elif op is None:
        sup = np.atleast_1d(np.asarray(kernel.sup(lam_k), dtype=np.float64))
        tail = np.multiply.outer(sup, mass_norm(basis.mass, r))
    else:
        norms = _norms(op, r)
        tail = _combine(_tail_sups(kernel, lam_k, lam_max), norms)
    bound = tail + floor
    floor_limited = (floor >= tail).reshape(n_scales, -1).all(axis=1)
    ref = mass_norm_t(basis.mass, values)
    scale = np.multiply.outer(peak, fc_norm)  # sup|g|·‖f_c‖: for a result that is 0
    target = accuracy * np.where(ref > 0, ref, scale)
    need = np.zeros(n_scales, dtype=bool)
    if method == "hybrid" and basis.k < basis.n:
        need[:] = True
    elif method == "auto" and op is not None and basis.k < basis.n:
        # the hybrid helps where what the basis leaves out is too large, not the floor
        need = (tail > np.maximum(0.5 * target, floor)).reshape(n_scales, -1).any(axis=1)
        scales = kernel.scales if kernel.scales is not None else [None] * n_scales
        need &= np.array([basis.n * natural_degree(s, lam_max) <= HYBRID_BUDGET for s in scales])
    if need.any():
        idx = np.flatnonzero(need)
        sub = kernel[idx] if kernel.scales is not None and not kernel.single else kernel
        out, bnd, degs = _chebyshev(op, a, lam_max, sub, r, lam_k, peak[idx],
                                    norms=norms, target=0.5 * target.reshape(n_scales, -1)[idx].min(axis=1))
        for j, i in enumerate(idx):
            values[i] += out[j]
            bound[i] = bnd[j] + floor[i]
            methods[i] = "hybrid"
            degrees[i] = degs[j]
    for i in range(n_scales):
        if methods[i] == "auto":
            methods[i] = "spectral"
    return values, bound, floor_limited


def mass_norm_t(mass: np.ndarray, x: np.ndarray) -> np.ndarray:
    """‖x[t]‖_M for every scale t: (T,) or (T, c), without a temporary of x's size."""
    if x.ndim == 2:
        return np.sqrt(np.einsum("tn,n,tn->t", x, mass, x, optimize=True))
    return np.sqrt(np.einsum("tnc,n,tnc->tc", x, mass, x, optimize=True))


def _synthesize(basis: Eigenbasis, g: np.ndarray, f_hat: np.ndarray, with_inverse: bool = False):
    """Φ (g_t ⊙ f̂) for all T scales in one matrix product: (T, n[, c]).

    With ``with_inverse`` also Φ f̂ (the projection of f), from the same product.
    """
    t, k = g.shape
    fh = f_hat[:, None] if f_hat.ndim == 1 else f_hat
    c = fh.shape[1]
    coeff = (g[:, :, None] * fh[None, :, :]).transpose(1, 0, 2).reshape(k, t * c)  # (k, T*c)
    if with_inverse:
        coeff = np.concatenate([coeff, fh], axis=1)
    out = basis.vectors @ coeff  # (n, T*c [+ c])
    low = out[:, :t * c].reshape(basis.n, t, c).transpose(1, 0, 2)
    if f_hat.ndim == 1:
        low = low[..., 0]
    low = np.ascontiguousarray(low)
    if not with_inverse:
        return low
    back = out[:, t * c:]
    return low, (back[:, 0] if f_hat.ndim == 1 else np.ascontiguousarray(back))


def _spatial(basis: Eigenbasis, g: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Eq. 19: θ(x, y) built in space, integrated against f with the mass: (T, n[, c])."""
    mf = f * (basis.mass if f.ndim == 1 else basis.mass[:, None])
    phi = np.asarray(basis.vectors, dtype=np.float64)
    return np.stack([((phi * gi) @ phi.T) @ mf for gi in g])


def _chebyshev(op, a, lam_max, kernel, x, lo, peak, norms, target):
    """The hybrid's tail: p(L) x per scale, p fitted on [0, λ_max] to ``target`` with its error
    measured on [lo, λ_max] against ``norms`` (:func:`_norms` of x)."""
    g = lambda lam: np.atleast_2d(kernel(lam))  # noqa: E731
    n_scales = g(np.zeros(1)).shape[0]
    coeffs, bounds, degs = [], [], []
    scales = kernel.scales if kernel.scales is not None else [None] * n_scales
    for i in range(n_scales):
        gi = lambda lam, i=i: g(np.atleast_1d(lam))[i]  # noqa: E731
        c, b, d = _fit(gi, lam_max, lo, float(np.atleast_1d(target)[i]), norms, float(peak[i]),
                       natural_degree(scales[i], lam_max))
        coeffs.append(c)
        bounds.append(b)
        degs.append(d)
    outs = _polynomial(op, a, coeffs, x, lam_max)
    return np.stack(outs), np.stack(bounds), np.array(degs)


def _warn(result: KernelResult, kernel: Kernel, accuracy: float, basis, asked: str,
          floor_limited: np.ndarray, constant: np.ndarray) -> None:
    rel = np.atleast_1d(result.relative_bound)
    if rel.ndim > 1:  # a channel that is constant on every component has nothing to filter
        rel = np.where(np.atleast_1d(constant)[None, :], 0.0, rel)
    elif np.all(constant):
        return
    rel_t = rel.reshape(rel.shape[0], -1).max(axis=1) if rel.ndim > 1 else rel
    bad = np.flatnonzero(rel_t > accuracy)
    if not bad.size:
        return
    i = int(bad[np.argmax(rel_t[bad])])
    t = kernel.scales[i] if kernel.scales is not None else float("nan")
    how = result.method[i]
    if basis is None:
        remedy = "the polynomial degree it would take is beyond the search; use an eigenbasis"
    elif basis.operator is None:
        remedy = (f"compute the basis with {_remedy('keep_operator')}, which keeps the operator, "
                  f"so that the rest is applied without eigenpairs ({_remedy('method_auto')})")
    elif how == "spectral" and asked == "spectral":
        remedy = (f"use {_remedy('method_auto')}, which adds what the basis leaves out eigen-free, or "
                  f"{_remedy('more_pairs')}")
    elif how == "spectral" and floor_limited[i]:
        remedy = ("the eigen-solver's round-off sets this floor (the result is that small); a "
                  "smaller t or a dense basis gives more")
    elif how == "spectral":
        remedy = ("adding the rest eigen-free would take a polynomial of too high a degree at this "
                  f"t; {_remedy('more_pairs')} reach it")
    else:
        remedy = (f"the eigen-free part stopped at degree {int(np.atleast_1d(result.degree)[i])}; "
                  f"{_remedy('more_pairs')} reach it")
    warn(f"{kernel.name}: at t={t:.4g} the result is accurate only to {rel_t[bad].max():.2g} of "
         f"its size (a proven bound; asked: {accuracy:g}); {remedy}", MhwWarning)


# -- the diagonal θ(x, x) (Fig. 4, the signatures) ------------------------------------

#: The eigen-free diagonal costs n · degree sparse products of a column; above this many
#: column products it is not attempted (the warning then names the K needed).
DIAGONAL_BUDGET = 2e5


@dataclass(frozen=True)
class DiagonalResult:
    """θ(x, x) = Σ_k g(λ_k) φ_k(x)² with a per-vertex bound.

    ``values`` and ``bound``: (n,) or (T, n), in the basis' (normalized) units; ``method``
    per scale ("spectral" or "chebyshev"), ``degree`` per scale.
    """

    values: np.ndarray
    bound: np.ndarray
    method: tuple
    degree: np.ndarray

    @property
    def relative_bound(self) -> np.ndarray:
        """max_x bound / max_x |θ(x, x)| per scale: (T,) or ()."""
        v = np.atleast_2d(self.values)
        b = np.atleast_2d(self.bound)
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = b.max(axis=1) / np.abs(v).max(axis=1)
        rel = np.nan_to_num(rel, nan=0.0)
        return rel if np.ndim(self.values) == 2 else rel[0]


def kernel_diagonal_bounded(basis, kernel: Kernel, *, method: str = "auto", accuracy: float = ACCURACY,
                            warn_if_inaccurate: bool = True) -> DiagonalResult:
    """θ(x, x) for every vertex with a proven bound per vertex (Fig. 4; Theorem 5 for the diagonal).

    ``"spectral"``: Σ_{k<K} g(λ_k) φ_k(x)²; what the pairs left out add at x is at most
    ``sup_{λ ≥ λ_K} |g| · (1/m_x − Σ_{k<K} φ_k(x)²)``, because Σ over all pairs of φ_k(x)²
    is 1/m_x. ``"chebyshev"``: eigen-free, θ(x, x) = g(A)_xx / m_x with A the symmetric
    form, and p(A)_xx computed exactly column by column (local Chebyshev columns); the
    error is at most ``sup_{[0, λ_max]} |g − p| / m_x``. ``"auto"``: spectral where it meets
    ``accuracy`` (relative to max_x |θ(x, x)|), Chebyshev where it does not and costs less
    than :data:`DIAGONAL_BUDGET`; otherwise spectral with a warning that quotes the bound
    and the K that would meet the accuracy (:func:`mhw.required_k`).
    """
    if method not in ("auto", "spectral", "chebyshev"):
        raise InputError(f"unknown method {method!r}; use 'auto', 'spectral' or 'chebyshev'")
    if not isinstance(basis, Eigenbasis):
        raise InputTypeError(f"expected an mhw.Eigenbasis, got {type(basis).__name__}")
    op = basis.operator
    g = np.atleast_2d(kernel(basis.values))  # (T, K)
    n_scales = g.shape[0]
    phi2 = np.asarray(basis.vectors, dtype=np.float64) ** 2  # (n, K)
    values = g @ phi2.T  # (T, n)
    lam_k = float(basis.values[-1])
    left = np.maximum(1.0 / basis.mass - phi2.sum(axis=1), 0.0)  # Σ_{k ≥ K} φ_k(x)²
    if basis.k >= basis.n:
        left[:] = 0.0
    peak = np.atleast_1d(np.asarray(kernel.sup(0.0), dtype=np.float64))
    tail_sup = np.atleast_1d(np.asarray(kernel.sup(lam_k), dtype=np.float64))
    floor = solver_floor(basis) * peak[:, None] / basis.mass[None, :]
    bound = tail_sup[:, None] * left[None, :] + floor
    methods = ["spectral"] * n_scales
    degrees = np.zeros(n_scales, dtype=int)
    scale = np.abs(values).max(axis=1)
    need = np.zeros(n_scales, dtype=bool)
    if method == "chebyshev" or (method == "auto" and op is not None):
        need = (bound.max(axis=1) > accuracy * scale) if method == "auto" else np.ones(n_scales, bool)
    if need.any():
        if op is None:
            raise InputError(f"{_remedy('method_chebyshev')} needs the basis' operator "
                             f"({_remedy('keep_operator')} keeps it)")
        lam_max, a = _lambda_max(op)
        for i in np.flatnonzero(need):
            gi = lambda lam, i=i: np.atleast_2d(kernel(np.atleast_1d(lam)))[i]  # noqa: E731
            target = 0.5 * accuracy * scale[i] * float(basis.mass.min())
            c, err, d = _fit_sup(gi, lam_max, target, float(peak[i]))
            if method == "auto" and basis.n * d > DIAGONAL_BUDGET:
                continue
            values[i] = _polynomial_diagonal(a, c, lam_max) / basis.mass
            bound[i] = err / basis.mass
            methods[i], degrees[i] = "chebyshev", d
    result = DiagonalResult(values, bound, tuple(methods), degrees)
    if warn_if_inaccurate:
        rel = np.atleast_1d(result.relative_bound)
        bad = np.flatnonzero(rel > accuracy)
        if bad.size:
            i = bad[0]
            t = kernel.scales[i] if kernel.scales is not None else float("nan")
            room = accuracy * scale[i] - float(floor[i].max())
            if room <= 0:
                advice = ("the pairs' own accuracy (their M-orthonormality) limits it, not their number: "
                          "solve the eigenproblem more tightly")
            else:  # the tail sup that would do, what the pairs leave out being at most as large as now
                tail_tol = room / max(float(left.max()) * float(peak[i]), 1e-300)
                need_k = _k_needed(basis, kernel, i, min(max(tail_tol, 1e-300), 0.5))
                advice = f"about K={need_k} pairs would meet it"
            warn(f"{kernel.name}: θ(x, x) at t={t:.4g} is accurate only to {rel[bad].max():.2g} of "
                 f"its largest value (a proven bound; asked: {accuracy:g}); {advice}", MhwWarning)
    if kernel.single:
        return DiagonalResult(values[0], bound[0], tuple(methods), degrees[0])
    return result


def _k_needed(basis: Eigenbasis, kernel: Kernel, i: int, accuracy: float) -> str:
    """The K whose tail sup is below ``accuracy`` times the kernel's peak, by an inertia count.

    For a diagonal the caller passes the tail tolerance that makes the per-vertex bound
    meet its accuracy (the bound's other factor can only shrink with more pairs).
    """
    if basis.operator is None or kernel.scales is None:
        return "more"
    if not kernel.name.startswith(("heat", "mexican_hat", "biharmonic")):
        return "more"  # required_k counts for the heat kernel and the wavelets only
    t = float(kernel.scales[i])
    order = 0 if kernel.name.startswith("heat") else (2 if "biharmonic" in kernel.name else 1)
    try:
        return str(required_k(basis.operator, t, accuracy, order=order))
    except Exception:  # the count needs a factorization; never fail the warning itself
        return "more"


def _fit_sup(gi, lam_max: float, target: float, peak: float):
    """The lowest-degree Chebyshev interpolant of g on [0, λ_max] with sup |g − p| ≤ target."""
    lam = _grid(0.0, lam_max)
    exact = gi(lam)
    last = None
    for d in DEGREES:
        c, tail = _interpolant(gi, lam_max, d)
        err = float(np.abs(npcheb.chebval(2 * lam / lam_max - 1, c) - exact).max()) * GRID_MARGIN
        err += tail + 4 * d * EPS * peak
        last = (c, err, d)
        if err <= target:
            break
    return last


def _polynomial_diagonal(a, c: np.ndarray, lam_max: float, block: int = 256) -> np.ndarray:
    """diag p(A), exactly, by applying p(A) to blocks of unit columns (local Chebyshev columns)."""
    import scipy.sparse as sp

    n = a.shape[0]
    out = np.empty(n)
    for start in range(0, n, block):
        idx = np.arange(start, min(n, start + block))
        e = sp.csr_matrix((np.ones(idx.size), (idx, np.arange(idx.size))), shape=(n, idx.size)).toarray()
        col = _recurrence(a, [c], e, lam_max)[0]
        out[idx] = col[idx, np.arange(idx.size)]
    return out


def required_k(mesh_or_operator, t: float, tol: float = 1e-3, *, order: int | float = 0) -> int:
    """How many eigenpairs make what the dropped pairs can add at scale ``t`` below ``tol``.

    The dropped pairs change a kernel applied at scale t by at most
    ``sup_{λ≥λ_K} |g(λ)|`` relative to the kernel's peak (:func:`truncation_bound`).
    For the heat kernel (``order=0``) that is e^{−λ_K t} ≤ tol, i.e.
    λ_K ≥ λ* = ln(1/tol)/t; for the p-th order MHW (``order=p``) λ* is found by
    bisection. K is one more than the number of eigenvalues below λ*.

    ``mesh_or_operator``: a Mesh (the default operator is built) or a
    LaplaceBeltrami — then the count is exact, by Sylvester's inertia of
    S − λ* M (:func:`mhw.eigenvalue_count`, one sparse factorization, no
    eigen-solve); or a number of vertices n — then Weyl's law for a
    normalized surface (area n), N(λ) ≈ n λ / 4π, with a 25 % margin.
    ``t`` is in the operator's units (normalized by default).
    """
    if not (t > 0 and 0 < tol < 1):
        raise InputError("need t > 0 and 0 < tol < 1")
    if order == 0:
        lam_needed = math.log(1.0 / tol) / t
    else:
        kern = mexican_hat(t, order)
        peak = float(kern.sup(0.0))
        lo, hi = order / t, order / t
        while float(kern.sup(hi)) > tol * peak:
            hi *= 2.0
        for _ in range(60):  # bisection on the decreasing tail sup
            mid = 0.5 * (lo + hi)
            if float(kern.sup(mid)) > tol * peak:
                lo = mid
            else:
                hi = mid
        lam_needed = hi
    if isinstance(mesh_or_operator, (Mesh, LaplaceBeltrami)):
        op = mesh_or_operator if isinstance(mesh_or_operator, LaplaceBeltrami) else \
            laplace_beltrami(mesh_or_operator)
        return int(min(op.n, eigenvalue_count(op, lam_needed) + 1))
    n = int(mesh_or_operator)
    return int(min(n, math.ceil(1.25 * n * lam_needed / (4 * math.pi)) + 1))
