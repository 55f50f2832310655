"""The one way a kernel is applied: g(L) f and θ(x, x), each with a true error bound (Eqs. 5, 19, 21; Theorem 5).

Every function of mhw that applies a kernel (convolution, CWT, DWT, kernel rows, the
signatures, mean curvature, keypoints, filters, pipelines) comes here with a
:class:`mhw.Spectrum`, like PyGSP's single ``filter(method=)``: :func:`apply_kernel` for a
signal, :func:`kernel_diagonal` for the diagonal θ(x, x). Both take the same ``method``:

- ``"spectral"``: with the K pairs alone, Φ (g(λ) ⊙ Φᵀ M f) (Eq. 21), Σ_k g(λ_k) φ_k(x)²;
- ``"spatial"``: the same truncated kernel built in space and integrated against f (Eq. 19):
  the reference route, O(K n²);
- ``"chebyshev"``: eigen-free, p(L) with p a Chebyshev series of g on [0, λ_max]
  (Hammond et al. 2011), by sparse products only; what a spectrum of K = 0 pairs always does;
- ``"hybrid"``: the low band from the pairs, exactly, and p(L) for what they leave out;
- ``"auto"`` (default): per scale, the cheapest way to ``accuracy`` (:func:`choose_route`):
  spectral where its bound meets it; otherwise more pairs, every one below a λ the call's
  arguments fix (:meth:`mhw.Spectrum.extended`, kept in the spectrum's memo, never the caller's
  K), where that costs less than adding the rest eigen-free
  :data:`mhw.spectral.harmonics.GROW_CALLS` times (:meth:`mhw.Spectrum.growth_pays`), and the
  rest added eigen-free where it does not. The pairs a call uses depend on its arguments alone.

**The bound of a signal.** Constants (one per connected component) are applied exactly,
g(0)·f̄ (:func:`mhw.spectral.harmonics.constant_part`), so nothing below depends on where the
mesh sits. Let f_c be the rest and r = f_c − P_K f_c the part outside the pairs. The pairs
left out add g(L) r, and for any q > 0 on the tail,

    ‖g(L) r‖_M ≤ sup_{λ_K ≤ λ ≤ λ_max} |g(λ) / q(λ)| · ‖q(L) r‖_M .

mhw takes the smallest of q = 1 (Theorem 5), λ and λ², whose norms cost two sparse products;
for a wavelet at small t, where g grows like λ on the tail, q = λ makes the bound tight. For
the hybrid the same holds with g − p in place of g. To this is added the floor of the
eigen-solver: the pairs are exact only to their backward error and orthogonality
(:meth:`mhw.Spectrum.solver_floor`, :meth:`mhw.Spectrum.vector_errors`). ``bound`` is
absolute (units of f, M-norm), per scale and channel.

**The bound of a diagonal.** What the pairs leave out of θ(x, x) is Σ_{k≥K} g(λ_k) φ_k(x)², a
sum of positive weights φ_k(x)² times g. Two bounds of it, the smaller taken per vertex: all the
weight at λ_K, sup_{λ≥λ_K} |g| · (1/m_x − Σ_{k<K} φ_k(x)²) (Σ over all pairs of φ_k(x)² is 1/m_x);
and the weights' own spread, sup_{λ≥λ_K} |g(λ)| (λ − σ) · Σ_{k≥K} φ_k(x)² / (λ_k − σ) with σ just
below λ_K, whose last factor is the diagonal of (S − σM)⁻¹ less the pairs' part, by selected
inversion (:meth:`mhw.Spectrum.tail_weights`). The second falls past λ_K as the kernels do and is
within a few times the true tail (``python benchmarks/diagonal_bounds.py``); the first is
hundreds of times too large at fine scales. The eigen-free diagonal p(A)_xx / m_x is exact
for p, column by column, with the error sup_{[0, λ_max]} |g − p| / m_x. ``bound`` is per vertex.

Either way ``relative_bound`` divides the bound by the size of the result (:class:`KernelResult`),
and a warning (:class:`mhw.MhwWarning`) quotes it wherever it exceeds ``accuracy``, with what to
do; silence it with the :mod:`warnings` module. Never silently.

**The eigen-free cost.** A kernel's rest is applied as the truncated Chebyshev series of the
operator on [0, λ_max] (λ_max bounded by Gershgorin, :attr:`mhw.spectral.LaplaceBeltrami.lambda_max`):
one three-term recurrence of sparse products serves every scale, each scale to its own degree,
about 2 √(t · λ_max): small scales are cheap, large ones are what the pairs resolve. A scan's
λ_max is set by its worst triangles (``laplacian="intrinsic_delaunay"`` bounds it), so its degrees
are larger than a clean mesh's of the same size; the route warns when that is so. Where the rest
would cost more over :data:`mhw.spectral.harmonics.GROW_CALLS` calls than computing more pairs
once, ``"auto"`` takes more pairs instead (:func:`choose_route`).

**Units.** Times t are normalized (mean vertex area 1, the paper's Section 6.1; the physical time
is t · area_unit), as are the eigenvalues; the diagonal is in the spectrum's units (the
signatures convert, :mod:`mhw.apps.signatures`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mhw._cores import available_cores, requested_count
from mhw.errors import AccuracyWarning, InputError, InputTypeError, MhwWarning, remedy, warn
from mhw.spectral.budget import polynomial_seconds
from mhw.spectral.eigen import eigenvalue_count
from mhw.spectral.harmonics import Spectrum, check_spectrum, constant_part, mass_norm
from mhw.wavelets.kernels import Kernel, check_kernel, mexican_hat

__all__ = ["KernelResult", "apply_kernel", "kernel_diagonal", "choose_route", "chebyshev_series",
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
#: The eigen-free diagonal costs n · degree sparse products of a column; above this many
#: column products ``auto`` does not attempt it (the warning then names the K needed).
DIAGONAL_BUDGET = 2e5
#: Floating-point allowance of a polynomial recurrence, relative to sup|g|·‖f‖_M per degree.
EPS = np.finfo(np.float64).eps
#: Margin on a supremum read off a grid of 6,000 points (smooth kernels).
GRID_MARGIN = 1.01
#: Degrees per block of a recurrence: the block's Chebyshev vectors are added to every scale's
#: sum by one matrix product, and the eigen-free route checks each scale's bound once per block.
BLOCK_STEPS = 8
#: The largest degree of one series (2¹⁴ + 1 Chebyshev points fit it).
MAX_SERIES_DEGREE = 12288


@dataclass(frozen=True)
class KernelResult:
    """A kernel applied, with its error bound: g(L) f (:func:`apply_kernel`) or θ(x, x)
    (:func:`kernel_diagonal`).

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

    def to_pyvista(self, mesh, *, name: str = "values", scales=None, k: int | None = None):
        """The mesh as a ``pyvista.PolyData`` with ``values`` as point data, named by
        :mod:`mhw.mesh.fields` (``scales`` (T,) name the first axis of values at T scales); the
        bound beside it (a field of its own when it is per vertex, else field data)."""
        from mhw.mesh.convert import as_mesh
        from mhw.mesh.fields import fields_to_pyvista

        fields, data = {name: self.values}, {} if k is None else {"k": int(k)}
        b = np.asarray(self.bound)
        if b.shape == np.shape(self.values):
            fields[f"{name}_bound"] = b
        else:
            data[f"{name}_bound"] = b
        ts = None if scales is None else dict.fromkeys(fields, scales)
        return fields_to_pyvista(as_mesh(mesh), fields, scales=ts, field_data=data)


# -- the pieces ---------------------------------------------------------------------------


def _check(spectrum, kernel, method: str, accuracy: float) -> None:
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


def _signal(spectrum: Spectrum, f) -> np.ndarray:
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


def _scales(kernel: Kernel, n_scales: int) -> list:
    return list(kernel.scales) if kernel.scales is not None else [None] * n_scales


def _at(kernel: Kernel, idx) -> Kernel:
    """The kernel at the scales ``idx`` (itself when it has one scale or none)."""
    return kernel if kernel.single else kernel[idx]


def _row(kernel: Kernel, i: int):
    """The i-th scale of a kernel as a function of λ alone."""
    return lambda lam: np.atleast_2d(kernel(np.atleast_1d(lam)))[i]


def _grid(lo: float, hi: float) -> np.ndarray:
    lo = max(lo, hi * 1e-12, 1e-300)
    return np.unique(np.concatenate([np.geomspace(lo, hi, 4000), np.linspace(lo, hi, 2000)]))


def _tail_sups(kernel: Kernel, lo: float, hi: float) -> np.ndarray:
    """sup over [lo, hi] of |g(λ)| / λ^j for j = 0, 1, 2: (3, T)."""
    lam = _grid(lo, hi)
    a = np.abs(np.atleast_2d(kernel(lam)))
    return np.stack([(a / lam**j).max(axis=1) for j in range(3)]) * GRID_MARGIN


def _shifted_sups(kernel: Kernel, lo: float, hi: float, sigma: float) -> np.ndarray:
    """sup over [lo, hi] of |g(λ)| (λ − σ) per scale, σ < lo: (T,) (the tail weights' factor)."""
    lam = _grid(lo, hi)
    return (np.abs(np.atleast_2d(kernel(lam))) * (lam - sigma)[None, :]).max(axis=1) * GRID_MARGIN


def _lipschitz(kernel: Kernel, lo: float, hi: float) -> np.ndarray:
    """sup |g'(λ)| over [lo, hi] per scale (finite differences on a fine grid, with a margin)."""
    lam = _grid(lo, hi)
    g = np.atleast_2d(kernel(lam))
    return (np.abs(np.diff(g, axis=1)) / np.diff(lam)[None, :]).max(axis=1) * 1.1


def _norms(op, r: np.ndarray) -> np.ndarray:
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


def mass_norm_t(mass: np.ndarray, x: np.ndarray) -> np.ndarray:
    """‖x[t]‖_M for every scale t: (T,) or (T, c), without a temporary of x's size."""
    if x.ndim == 2:
        return np.sqrt(np.einsum("tn,n,tn->t", x, mass, x, optimize=True))
    return np.sqrt(np.einsum("tnc,n,tnc->tc", x, mass, x, optimize=True))


def natural_degree(t: float | None, lam_max: float) -> int:
    """About the degree a Chebyshev series of λ^p e^{−λt} on [0, λ_max] needs: 2√(t λ_max) + 16.

    Below it the error hardly falls with the degree, so a fit is not judged stagnant there.
    """
    if t is None or not np.isfinite(t) or t <= 0:
        return 512
    return int(2 * math.sqrt(t * lam_max) + 16)


# -- the Chebyshev fit (the one of mhw) ------------------------------------------------------


def chebyshev_series(g, lam_max: float, natural: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """The Chebyshev series of g on [0, λ_max], and the bound of its truncation at every degree.

    Returns ``(c, tails)``: ``c[k]`` the coefficients (from g at N Chebyshev points by one
    DCT, N doubling until the top quarter of the coefficients is at round-off), and
    ``tails[d]`` ≥ sup |g − Σ_{k≤d} c_k T_k| on [0, λ_max]: the coefficients above d plus
    twice those of the top quarter (what aliasing can have moved into the others). The
    truncations of one series are nested, so one recurrence can stop at any degree.
    """
    return _series_of(lambda lam: np.atleast_2d(g(lam)), 1, lam_max, natural)[0]


def _series_of(kernel, n_scales: int, lam_max: float, natural: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`chebyshev_series` of every scale of a kernel (``kernel(lam)`` → (T, N)), from one
    evaluation on the shared Chebyshev points per doubling: a list of ``(c, tails)``."""
    from scipy.fft import dct

    m = 1 << max(6, int(math.ceil(math.log2(max(4 * natural, 64)))))
    while True:
        x = np.cos(np.pi * (np.arange(m) + 0.5) / m)
        values = np.broadcast_to(np.asarray(kernel(lam_max * (x + 1) / 2), dtype=np.float64), (n_scales, m))
        c = dct(values, type=2, axis=1) / m
        c[:, 0] *= 0.5
        size = np.abs(c).sum(axis=1)
        top = np.abs(c[:, 3 * m // 4:]).sum(axis=1)
        if np.all(top <= 1e3 * EPS * np.maximum(size, 1e-300)) or m >= 4 * MAX_SERIES_DEGREE // 3:
            break
        m *= 2
    out = []
    for i in range(n_scales):
        keep = c[i, : 3 * m // 4]
        tails = np.concatenate([np.cumsum(np.abs(keep[::-1]))[::-1][1:], [0.0]]) + 2 * top[i]
        out.append((keep, tails))
    return out


def _tail_fit(kernel: Kernel, lam_max: float, lo: float, norms: np.ndarray, target: np.ndarray,
              peak: np.ndarray) -> tuple[list, np.ndarray, np.ndarray]:
    """Per scale, the lowest degree d at which the series S_d of g (:func:`chebyshev_series`)
    meets ``target`` on the tail [lo, λ_max], weighed against ``norms`` (:func:`_norms` of the
    part it is applied to): ``(coefficients up to d, bound (T[, c]), degrees (T,))``.

    sup_{[lo, λ_max]} |g − S_d| / λ^j is read off a grid for every d and every scale at once (the
    partial sums share the T_k of the grid), plus ``tails[d]`` for what the grid can miss.
    """
    n_scales = peak.size
    lam = _grid(lo, lam_max)
    x = 2 * lam / lam_max - 1
    exact = np.atleast_2d(kernel(lam))  # (S, G)
    weights = np.stack([np.ones_like(lam), 1 / lam, 1 / lam**2])  # (3, G)
    naturals = [natural_degree(t, lam_max) for t in _scales(kernel, n_scales)]
    series = _series_of(lambda lam: np.atleast_2d(kernel(lam)), n_scales, lam_max, max(naturals))
    tops = np.array([min(c.size - 1, max(4 * nat, BLOCK_STEPS)) for (c, _), nat in zip(series, naturals,
                                                                                       strict=True)])
    coeffs = np.zeros((n_scales, int(tops.max()) + 1))
    for i, (c, _) in enumerate(series):
        coeffs[i, : tops[i] + 1] = c[: tops[i] + 1]
    partial = np.zeros_like(exact)
    t_prev, t_cur = np.ones_like(lam), x.copy()
    best: list = [None] * n_scales
    open_ = np.ones(n_scales, dtype=bool)
    for d in range(int(tops.max()) + 1):
        partial += coeffs[:, d:d + 1] * (t_prev if d == 0 else t_cur)[None, :]
        if d:
            t_prev, t_cur = t_cur, 2 * x * t_cur - t_prev
        checked = open_ & ((d % BLOCK_STEPS == 0) | (d == tops))
        if not checked.any():
            continue
        for i in np.flatnonzero(checked):
            err = np.abs(exact[i] - partial[i])
            sups = (err[None, :] * weights).max(axis=1) * GRID_MARGIN + series[i][1][d]
            bound = _combine(sups[:, None], norms)[0] + 4 * max(d, 1) * EPS * float(peak[i]) * norms[0]
            if best[i] is None or np.max(bound) < np.max(best[i][1]):
                best[i] = (d, bound)
            if np.max(bound) <= float(np.atleast_1d(target)[i]) or d >= tops[i]:
                open_[i] = False
        if not open_.any():
            break
    degrees = np.array([b[0] for b in best])
    return ([series[i][0][: degrees[i] + 1] for i in range(n_scales)], np.stack([b[1] for b in best]),
            degrees)


def _uniform_fit(gi, lam_max: float, target: float, peak: float, natural: int):
    """The lowest degree d at which the series S_d of g has sup_{[0, λ_max]} |g − S_d| ≤ target, by the
    series' own tail bound (:func:`chebyshev_series`) and the recurrence's round-off:
    ``(coefficients up to d, that bound, d)``; the degree of the smallest bound if none does."""
    c, tails = chebyshev_series(gi, lam_max, natural)
    err = tails + 4 * np.arange(c.size) * EPS * peak
    ok = np.flatnonzero(err <= target)
    d = int(ok[0]) if ok.size else int(np.argmin(err))
    return c[: d + 1], float(err[d]), d


# -- recurrences of the operator -------------------------------------------------------------


class _Products:
    """The recurrence's step, out = B x − prev with B = 2 (s A − I) (B x / 2 = s A x − x at the
    first), B formed once so that a step is one sparse product and one subtraction, on row
    blocks of B in threads: scipy's sparse product and numpy's arithmetic release the GIL, so
    the cores share each step. Threads: ``MHW_THREADS``, else the cores (at most 4) for
    n ≥ :data:`THREADED_MIN_N`, and 1 inside a daemonic worker (Dask's)."""

    def __init__(self, a, s: float, shape: tuple) -> None:
        import scipy.sparse as sp

        self.shape = shape
        n = a.shape[0]
        b = (2.0 * s) * a - 2.0 * sp.identity(n, format="csr")
        b = b.tocsr()
        count = _threads(n)
        cuts = np.searchsorted(b.indptr, np.linspace(0, b.nnz, count + 1)[1:-1])
        edges = [0] + [int(c) for c in cuts] + [n]
        self.blocks = [(r0, r1, b[r0:r1]) for r0, r1 in zip(edges[:-1], edges[1:], strict=True) if r1 > r0]
        self.pool = None
        if len(self.blocks) > 1:
            from concurrent.futures import ThreadPoolExecutor

            self.pool = ThreadPoolExecutor(len(self.blocks))

    @staticmethod
    def _rows(r0: int, r1: int, b_rows, x, prev, out) -> None:
        part = out[r0:r1]
        part[...] = b_rows @ x
        if prev is None:
            part *= 0.5
        else:
            part -= prev[r0:r1]

    def step(self, x: np.ndarray, prev, out: np.ndarray) -> None:
        x2, out2 = x.reshape(self.shape), out.reshape(self.shape)
        prev2 = None if prev is None else prev.reshape(self.shape)
        if self.pool is None:
            r0, r1, rows = self.blocks[0]
            self._rows(r0, r1, rows, x2, prev2, out2)
            return
        futures = [self.pool.submit(self._rows, r0, r1, rows, x2, prev2, out2) for r0, r1, rows in self.blocks]
        for f in futures:
            f.result()

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown()


#: The recurrences run their sparse products in threads from this many vertices on.
THREADED_MIN_N = 50_000


def _threads(n: int) -> int:
    import multiprocessing as mp

    wanted = requested_count("MHW_THREADS")
    if wanted is not None:
        return wanted
    if n < THREADED_MIN_N or mp.current_process().daemon:
        return 1
    return int(min(4, available_cores()))


def _series(op, x: np.ndarray, coeffs: list, done,
            block_steps: int = BLOCK_STEPS) -> tuple[np.ndarray, np.ndarray]:
    """Σ_k c_k T_k(L̂) x for every scale's coefficients, on one shared three-term recurrence of
    the symmetric form (p(L) x = M^{-1/2} p(A) M^{1/2} x): ``(values (T, n[, c]), degrees (T,))``.

    Each block of ``block_steps`` Chebyshev vectors is added to the sums of the scales still
    running by one matrix product, in place (BLAS dgemm with β = 1). ``done(i, k, sum_i)`` says
    whether scale i may stop after degree k (its sum so far in the symmetric form); a scale
    stops at the end of its coefficients in any case.
    """
    from scipy.linalg.blas import dgemm

    a, lam_max = op.symmetric().tocsr(), op.lambda_max
    sq = np.sqrt(op.mass) if x.ndim == 1 else np.sqrt(op.mass)[:, None]
    shape = x.shape
    y = np.ascontiguousarray(x * sq).reshape(-1)
    n_scales = len(coeffs)
    out = np.zeros((n_scales, y.size))
    degrees = np.zeros(n_scales, dtype=int)
    active = list(range(n_scales))
    sums = np.zeros((n_scales, y.size))  # the running scales' sums, compacted as scales stop
    block = np.empty((block_steps, y.size))  # T_k y for the degrees of one block, k0 … k0 + B − 1
    block[0] = y
    products = _Products(a, 2.0 / lam_max, shape)
    t_prev, t_cur, k, k0, filled = None, block[0], 0, 0, 1
    try:
        while active:
            for row in range(filled, block_steps):  # T_{k+1} = 2 (s A − I) T_k − T_{k−1}
                products.step(t_cur, t_prev, block[row])
                t_prev, t_cur, k = t_cur, block[row], k + 1
            rows = np.zeros((len(active), block_steps))
            for j, i in enumerate(active):
                seg = coeffs[i][k0:k0 + block_steps]
                rows[j, :seg.size] = seg
            # sums += rows @ block, as sumsᵀ = blockᵀ rowsᵀ + sumsᵀ on Fortran views: no temporary
            updated = dgemm(1.0, block.T, rows.T, beta=1.0, c=sums.T, overwrite_c=True)
            if not np.shares_memory(updated, sums):  # BLAS had to copy: take its result
                sums = np.ascontiguousarray(updated.T)
            stopped = [j for j, i in enumerate(active)
                       if k >= coeffs[i].size - 1 or done(i, k, sums[j].reshape(shape))]
            for j in stopped:
                i = active[j]
                out[i] = sums[j]
                degrees[i] = min(k, coeffs[i].size - 1)
            if stopped:
                keep = [j for j in range(len(active)) if j not in stopped]
                active = [active[j] for j in keep]
                sums = np.ascontiguousarray(sums[keep])
            t_prev, t_cur = t_prev.copy(), t_cur.copy()  # their rows are the next block's
            k0, filled = k + 1, 0
    finally:
        products.close()
    values = out.reshape((n_scales,) + shape)
    values /= sq[None]
    return values, degrees


def _polynomial_diagonal(op, c: np.ndarray, y=None, block: int = 256) -> np.ndarray:
    """diag p(A), exactly, by p(A) applied to blocks of unit columns (local Chebyshev columns, on
    the recurrence of :func:`_series`: p(L) M^{-1/2} e = M^{-1/2} p(A) e); with ``y`` (n, K)
    orthonormal, diag p(A)(I − y yᵀ): p on what the columns y leave out."""
    sq = np.sqrt(op.mass)
    n = op.n
    out = np.empty(n)
    for start in range(0, n, block):
        idx = np.arange(start, min(n, start + block))
        e = np.zeros((n, idx.size))
        e[idx, np.arange(idx.size)] = 1.0
        if y is not None:
            e -= y @ y[idx].T
        cols, _ = _series(op, e / sq[:, None], [c], lambda i, k, o: False, block_steps=2)
        out[idx] = cols[0][idx, np.arange(idx.size)] * sq[idx]
    return out


# -- the choice of route (one for signals and diagonals) -------------------------------------


def choose_route(spectrum: Spectrum, method: str, short: np.ndarray, lam_needed,
                 tail_seconds) -> np.ndarray | Spectrum:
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


def _bisect_lambda(meets, lo: float, hi: float) -> float | None:
    """The smallest λ in [lo, hi] (to 2 %) at which ``meets(λ)``, which grows with λ; None if not at hi."""
    if hi <= lo or not meets(hi):
        return None
    for _ in range(40):
        if hi / lo < 1.02:
            break
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if meets(mid) else (mid, hi)
    return hi


# -- signals ----------------------------------------------------------------------------------


def apply_kernel(spectrum: Spectrum, f, kernel: Kernel, *, method: str = "auto",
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
    _check(spectrum, kernel, method, accuracy)
    f = _signal(spectrum, f)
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
    _warn(spectrum, kernel, accuracy, rel, result, method, floor_limited, what="the result",
          of="its size")
    if kernel.single:
        return KernelResult(values[0], bound[0], reference[0], tuple(methods), degrees[0])
    return result


def _eigen_free(op, kernel: Kernel, fc, fc_norm, peak, accuracy):
    """p(L) f_c for every scale, eigen-free: ``(values (T, n[, c]), bound, degrees)``.

    One recurrence serves all scales: each adds c_k T_k y to its own truncated Chebyshev
    series (:func:`chebyshev_series`) and leaves once its bound is below half ``accuracy`` of
    its result's size, measured on the sum itself as it grows. So a scale costs the degree
    its own accuracy needs, and the sequence of sparse products is shared.
    """
    _warn_if_stiff(op)
    lam_max = op.lambda_max
    n_scales = peak.size
    series = _series_of(lambda lam: np.atleast_2d(kernel(lam)), n_scales, lam_max,
                        max(natural_degree(t, lam_max) for t in _scales(kernel, n_scales)))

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

    values, degrees = _series(op, fc, [c for c, _ in series], done)
    bound = np.stack([series_bound(i, int(d)) for i, d in enumerate(degrees)])
    return values, bound, degrees


def _synthesize(spectrum: Spectrum, g: np.ndarray, f_hat: np.ndarray):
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


def _solver_floor(spectrum: Spectrum, kernel: Kernel, gk: np.ndarray, fc_norm) -> np.ndarray:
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
    slope = _lipschitz(kernel, lam_1, spectrum.operator.lambda_max)
    weighted = 2.0 * np.minimum(np.abs(gk) * angles[None, :], slope[:, None] * res_abs[None, :]).sum(axis=1)
    return np.multiply.outer(weighted + spectrum.solver_floor() * sup_nonzero, fc_norm)


def _with_pairs(spectrum: Spectrum, kernel: Kernel, fc, fc_norm, peak, accuracy: float, method: str):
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
            norms = _norms(op, r)
            tail = _combine(_tail_sups(kernel, spectrum.lambda_tail, op.lambda_max), norms)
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
                               for t in _scales(kernel, n_scales)])

        def lam_needed(sel, norms=norms, target=target, spectrum=spectrum):
            sub = _at(kernel, np.flatnonzero(sel))
            goal = 0.5 * target.reshape(n_scales, -1)[sel].min(axis=1)

            def meets(lam):
                return bool(np.all(_combine(_tail_sups(sub, lam, op.lambda_max), norms)
                                   .reshape(goal.size, -1).max(axis=1) <= goal))
            return _bisect_lambda(meets, spectrum.lambda_tail, min(spectrum.lambda_reach(), op.lambda_max))

        def tail_seconds(sel, spectrum=spectrum):
            degree = max(natural_degree(t, op.lambda_max) for t, s in zip(_scales(kernel, n_scales), sel,
                                                                          strict=True) if s)
            return polynomial_seconds(op.stiffness.nnz, fc.size // spectrum.n, degree, int(sel.sum()),
                                      spectrum.n)

        need = choose_route(spectrum, method, short, lam_needed, tail_seconds)
        if not isinstance(need, Spectrum):
            break
        spectrum = need  # more pairs: start again with them (the caller's spectrum is unchanged)
    bound = tail + floor
    floor_limited = (floor >= tail).reshape(n_scales, -1).all(axis=1)
    methods = [method if method != "auto" else "spectral"] * n_scales
    degrees = np.zeros(n_scales, dtype=int)
    if need.any() and not spectrum.complete:
        idx = np.flatnonzero(need)
        sub = _at(kernel, idx)
        # a quarter of the accuracy: the series converges geometrically, so this costs a few
        # degrees and leaves the bound well inside the accuracy for the round-off and the floor
        goal = 0.25 * target.reshape(n_scales, -1)[idx].min(axis=1)
        coeffs, bnd, degs = _tail_fit(sub, op.lambda_max, spectrum.lambda_tail, norms, goal, peak[idx])
        out, _ = _series(op, r, coeffs, lambda i, k, o: False, block_steps=32)
        for j, i in enumerate(idx):
            values[i] += out[j]
            bound[i] = bnd[j] + floor[i]
            methods[i] = "hybrid"
            degrees[i] = degs[j]
        ref[idx] = mass_norm_t(spectrum.mass, values[idx])
    return values, bound, methods, degrees, floor_limited, ref


#: The eigen-free route warns when λ_max exceeds this multiple of the median row's 1-norm.
STIFF_RATIO = 100.0
_STIFF_CHECKED: set = set()  # the operators (by content key) already checked in this process


def _warn_if_stiff(op) -> None:
    """Warn (once per operator) when a few rows set λ_max: the eigen-free degree grows as √λ_max."""
    if op.key in _STIFF_CHECKED:
        return
    _STIFF_CHECKED.add(op.key)
    a, lam_max = op.symmetric().tocsr(), op.lambda_max
    rows = np.add.reduceat(np.abs(a.data), a.indptr[:-1]) if a.nnz else np.zeros(1)
    median = float(np.median(rows))
    if median > 0 and lam_max > STIFF_RATIO * median:
        share = float(np.mean(rows > 0.1 * lam_max))
        hint = f" {remedy('intrinsic_delaunay')} bounds it on scans" if op.laplacian == "cotan" else ""
        warn(f"eigen-free: λ_max ≤ {lam_max:.4g} is {lam_max / median:.0f}× the median row of the operator "
             f"(set by {share:.2%} of the vertices: badly shaped triangles); the polynomial degree grows "
             f"as √(t·λ_max), so this costs {np.sqrt(lam_max / (10 * median)):.1f}× a clean mesh's "
             f"time.{hint}", MhwWarning)


# -- diagonals --------------------------------------------------------------------------------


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
    _check(spectrum, kernel, method, accuracy)
    op = spectrum.operator
    n_scales = kernel.n_scales
    peak = np.atleast_1d(np.asarray(kernel.sup(0.0), dtype=np.float64))
    scales = _scales(kernel, n_scales)
    values, bound = np.zeros((n_scales, spectrum.n)), np.zeros((n_scales, spectrum.n))
    floor, left, scale = np.zeros_like(values), None, None
    need = np.ones(n_scales, dtype=bool)  # K = 0: every scale eigen-free
    while spectrum.k:
        values, left, floor, bound, weights = _diagonal_of_pairs(spectrum, kernel, tight=method != "chebyshev")
        scale = np.abs(values).max(axis=1)
        if method == "chebyshev":
            break
        short = bound.max(axis=1) > accuracy * scale

        def lam_needed(sel, left=left, scale=scale, weights=weights, spectrum=spectrum):
            sub = _at(kernel, np.flatnonzero(sel))
            goal = 0.5 * accuracy * scale[sel]

            def meets(lam):
                crude = np.atleast_1d(sub.sup(lam)) * left.max()
                for sigma, w in weights:  # the grown tail is within the weights' of this one
                    crude = np.minimum(crude, _shifted_sups(sub, max(lam, spectrum.lambda_next()), op.lambda_max,
                                                            sigma) * w.max())
                return bool(np.all(crude <= goal))
            return _bisect_lambda(meets, spectrum.lambda_tail, min(spectrum.lambda_reach(), op.lambda_max))

        def tail_seconds(sel, spectrum=spectrum):
            degree = max(natural_degree(t, op.lambda_max) for t, s in zip(scales, sel, strict=True) if s)
            return polynomial_seconds(op.stiffness.nnz, spectrum.n, degree, 1, spectrum.n) * int(sel.sum())

        need = choose_route(spectrum, method, short, lam_needed, tail_seconds)
        if not isinstance(need, Spectrum):
            break
        spectrum = need  # more pairs: start again with them (the caller's spectrum is unchanged)
    hybrid = method == "hybrid"
    if hybrid and spectrum.complete:
        need[:] = False  # nothing is left out
    methods = [("chebyshev" if spectrum.k == 0 else method.replace("auto", "spectral"))] * n_scales
    degrees = np.zeros(n_scales, dtype=int)
    y = None
    for i in np.flatnonzero(need):
        size = float(peak[i]) / float(spectrum.mass.min()) if scale is None else float(scale[i])
        for _ in range(2):  # K = 0: the size of the result is known only once it is computed
            target = 0.5 * accuracy * size * (1.0 / max(float(left.max()), 1e-300) if hybrid
                                               else float(spectrum.mass.min()))
            c, err, d = _diagonal_fit(kernel, i, op.lambda_max, spectrum.lambda_tail if hybrid else None,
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
                if y is None:
                    y = np.sqrt(spectrum.mass)[:, None] * np.asarray(spectrum.vectors, dtype=np.float64)
                values[i] = values[i] + _polynomial_diagonal(op, c, y) / spectrum.mass
                bound[i] = err * left + floor[i]
            else:
                values[i] = _polynomial_diagonal(op, c) / spectrum.mass
                bound[i] = err / spectrum.mass
            methods[i], degrees[i] = ("hybrid" if hybrid else "chebyshev"), d
            if scale is not None or bound[i].max() <= accuracy * np.abs(values[i]).max():
                break
            size = float(np.abs(values[i]).max())
    reference = np.abs(values).max(axis=1)
    result = KernelResult(values, bound, reference, tuple(methods), degrees)
    _warn(spectrum, kernel, accuracy, np.atleast_1d(result.relative_bound), result, method,
          np.zeros(n_scales, dtype=bool), what="θ(x, x)", of="its largest value", floor=floor,
          left=left, scale=reference)
    if kernel.single:
        return KernelResult(values[0], bound[0], reference[0], tuple(methods), degrees[0])
    return result


def _diagonal_of_pairs(spectrum: Spectrum, kernel: Kernel, *, tight: bool):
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
        shifted = _shifted_sups(kernel, lo, spectrum.operator.lambda_max, sigma)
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
    turns = []
    for row in g:  # Σ_j θ_ij |g_i − g_j|, the round-off's part by Cauchy–Schwarz over j
        diff = np.abs(row[None, :] - row[:, None])
        turns.append((theta * diff).sum(axis=0) + rounding * np.sqrt(((inverse_gap * diff) ** 2).sum(axis=0)))
    turns = np.stack(turns)  # (T, K)
    norm_err = np.abs(m @ phi2 - 1.0)
    out = 2.0 * ((gk * e[None, :]) @ phi.T) / np.sqrt(m)[None, :] + (gk @ e**2)[:, None] / m[None, :]
    out += (2 * turns + gk * norm_err[None, :] + 2 * slope * res[None, :] + 8 * EPS * gk) @ phi2.T
    return out


def _diagonal_fit(kernel: Kernel, i: int, lam_max: float, lo: float | None, target: float, peak: np.ndarray):
    """The polynomial of scale i for a diagonal: ``(coefficients, sup |g − p|, degree)``. For the hybrid
    (``lo`` = λ_K) on the tail [λ_K, λ_max] only, as for a signal (:func:`_tail_fit`, weighed by q = 1:
    the mass left out); eigen-free (``lo`` None) on all of [0, λ_max] (:func:`_uniform_fit`)."""
    if lo is not None:
        cs, errs, ds = _tail_fit(_at(kernel, [i]), lam_max, lo, np.array([1.0, np.inf, np.inf]),
                                 np.array([target]), peak[[i]])
        return cs[0], float(errs[0]), int(ds[0])
    return _uniform_fit(_row(kernel, i), lam_max, target, float(peak[i]),
                        natural_degree(_scales(kernel, peak.size)[i], lam_max))


# -- the warning (one for signals and diagonals) ----------------------------------------------


def _warn(spectrum: Spectrum, kernel: Kernel, accuracy: float, rel: np.ndarray, result: KernelResult,
          asked: str, floor_limited: np.ndarray, *, what: str, of: str, floor=None, left=None,
          scale=None) -> None:
    """Warn where the relative bound exceeds ``accuracy``, quoting the worst and saying what to do."""
    rel_t = rel.reshape(rel.shape[0], -1).max(axis=1) if rel.ndim > 1 else rel
    bad = np.flatnonzero(rel_t > accuracy)
    if not bad.size:
        return
    i = int(bad[np.argmax(rel_t[bad])])
    t = kernel.scales[i] if kernel.scales is not None else float("nan")
    how = result.method[i]
    if left is not None:  # a diagonal: the K that would do, from the tail sup it takes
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
