"""The eigen-free side: a kernel as a Chebyshev series p of the operator, by sparse products (Hammond et al. 2011).

A kernel g on [0, λ_max] (λ_max bounded by Gershgorin, :attr:`mhw.spectral.LaplaceBeltrami.lambda_max`)
is fitted once per kernel, every scale on the same Chebyshev points (:func:`chebyshev_series`: the
coefficients by one DCT, with a bound of the truncation at every degree), and applied by the
three-term recurrence T_{k+1} = 2 (2A/λ_max − I) T_k − T_{k−1} of the symmetric form
A = M^{-1/2} S M^{-1/2}: one recurrence serves every scale, each to its own degree, about
2 √(t · λ_max) (:func:`natural_degree`). :func:`tail_fit` fits g on the tail [λ_K, λ_max] only (the
hybrid), :func:`uniform_fit` on all of [0, λ_max]; :func:`series_sum` sums the series of every
scale against a signal (n[, c]) into (T, n[, c]); :func:`polynomial_diagonal` gives diag p(A)
exactly, by blocks of unit columns. A scan's λ_max is set by its worst triangles, so its degrees
are larger than a clean mesh's of the same size (:func:`warn_if_stiff`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from mhw._cores import available_cores, requested_count
from mhw.errors import MhwWarning, remedy, warn
from mhw.wavelets.bounds import EPS, GRID_MARGIN, combine, grid
from mhw.wavelets.kernels import Kernel, scales_of

if TYPE_CHECKING:
    import scipy.sparse as sp

    from mhw.spectral.operator import LaplaceBeltrami

__all__ = ["chebyshev_series"]

#: Degrees per block of a recurrence: the block's Chebyshev vectors are added to every scale's
#: sum by one matrix product, and the eigen-free route checks each scale's bound once per block.
BLOCK_STEPS = 8
#: The largest degree of one series (2¹⁴ + 1 Chebyshev points fit it).
MAX_SERIES_DEGREE = 12288


def natural_degree(t: float | None, lam_max: float) -> int:
    """About the degree a Chebyshev series of λ^p e^{−λt} on [0, λ_max] needs: 2√(t λ_max) + 16.

    Below it the error hardly falls with the degree, so a fit is not judged stagnant there.
    """
    if t is None or not np.isfinite(t) or t <= 0:
        return 512
    return int(2 * math.sqrt(t * lam_max) + 16)


def chebyshev_series(g: Callable[[np.ndarray], np.ndarray], lam_max: float,
                     natural: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """The Chebyshev series of g on [0, λ_max], and the bound of its truncation at every degree.

    Returns ``(c, tails)``: ``c[k]`` the coefficients (from g at N Chebyshev points by one
    DCT, N doubling until the top quarter of the coefficients is at round-off), and
    ``tails[d]`` ≥ sup |g − Σ_{k≤d} c_k T_k| on [0, λ_max]: the coefficients above d plus
    twice those of the top quarter (what aliasing can have moved into the others). The
    truncations of one series are nested, so one recurrence can stop at any degree.
    """
    return series_of(lambda lam: np.atleast_2d(g(lam)), 1, lam_max, natural)[0]


def series_of(kernel: Callable[[np.ndarray], np.ndarray], n_scales: int, lam_max: float,
              natural: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`chebyshev_series` of every scale of a kernel (``kernel(lam)`` → (T, N)), from one
    evaluation on the shared Chebyshev points per doubling: a list of ``(c, tails)``."""
    from scipy.fft import dct

    m = 1 << max(6, math.ceil(math.log2(max(4 * natural, 64))))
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


def tail_fit(kernel: Kernel, lam_max: float, lo: float, norms: np.ndarray, target: np.ndarray,
              peak: np.ndarray) -> tuple[list, np.ndarray, np.ndarray]:
    """Per scale, the lowest degree d at which the series S_d of g (:func:`chebyshev_series`)
    meets ``target`` on the tail [lo, λ_max], weighed against ``norms``
    (:func:`mhw.wavelets.bounds.power_norms` of the part it is applied to): ``(coefficients up to d,
    bound (T[, c]), degrees (T,))``.

    sup_{[lo, λ_max]} |g − S_d| / λ^j is read off a grid for every d and every scale at once (the
    partial sums share the T_k of the grid), plus ``tails[d]`` for what the grid can miss.
    """
    n_scales = peak.size
    lam = grid(lo, lam_max)
    x = 2 * lam / lam_max - 1
    exact = np.atleast_2d(kernel(lam))  # (S, G)
    weights = np.stack([np.ones_like(lam), 1 / lam, 1 / lam**2])  # (3, G)
    naturals = [natural_degree(t, lam_max) for t in scales_of(kernel)]
    series = series_of(lambda lam: np.atleast_2d(kernel(lam)), n_scales, lam_max, max(naturals))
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
        for i in np.flatnonzero(checked).tolist():
            err = np.abs(exact[i] - partial[i])
            sups = (err[None, :] * weights).max(axis=1) * GRID_MARGIN + series[i][1][d]
            bound = combine(sups[:, None], norms)[0] + 4 * max(d, 1) * EPS * float(peak[i]) * norms[0]
            if best[i] is None or np.max(bound) < np.max(best[i][1]):
                best[i] = (d, bound)
            if np.max(bound) <= float(np.atleast_1d(target)[i]) or d >= tops[i]:
                open_[i] = False
        if not open_.any():
            break
    degrees = np.array([b[0] for b in best])
    return ([series[i][0][: degrees[i] + 1] for i in range(n_scales)], np.stack([b[1] for b in best]),
            degrees)


def uniform_fit(gi: Callable[[np.ndarray], np.ndarray], lam_max: float, target: float, peak: float,
                natural: int) -> tuple[np.ndarray, float, int]:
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

    def __init__(self, a: sp.csr_matrix | sp.csc_matrix, s: float, shape: tuple) -> None:
        import scipy.sparse as sp

        self.shape = shape
        n = a.shape[0]
        b = (2.0 * s) * a - 2.0 * sp.identity(n, format="csr")
        b = b.tocsr()
        count = _threads(n)
        cuts = np.searchsorted(b.indptr, np.linspace(0, b.nnz, count + 1)[1:-1])
        edges = [0] + [int(c) for c in cuts] + [n]
        self.blocks = [(r0, r1, b[r0:r1]) for r0, r1 in itertools.pairwise(edges) if r1 > r0]
        self.pool = None
        if len(self.blocks) > 1:
            from concurrent.futures import ThreadPoolExecutor

            self.pool = ThreadPoolExecutor(len(self.blocks))

    @staticmethod
    def _rows(r0: int, r1: int, b_rows: Any, x: np.ndarray, prev: np.ndarray | None, out: np.ndarray) -> None:
        part = out[r0:r1]
        part[...] = b_rows @ x
        if prev is None:
            part *= 0.5
        else:
            part -= prev[r0:r1]

    def step(self, x: np.ndarray, prev: np.ndarray | None, out: np.ndarray) -> None:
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


def series_sum(op: LaplaceBeltrami, x: np.ndarray, coeffs: list, done: Callable[[int, int, np.ndarray], bool],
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
            assert t_prev is not None  # the block's first step made it
            t_prev, t_cur = t_prev.copy(), t_cur.copy()  # their rows are the next block's
            k0, filled = k + 1, 0
    finally:
        products.close()
    values = out.reshape((n_scales,) + shape)
    values /= sq[None]
    return values, degrees


def polynomial_diagonal(op: LaplaceBeltrami, c: np.ndarray, y: np.ndarray | None = None,
                        block: int = 256) -> np.ndarray:
    """diag p(A), exactly, by p(A) applied to blocks of unit columns (local Chebyshev columns, on
    the recurrence of :func:`series_sum`: p(L) M^{-1/2} e = M^{-1/2} p(A) e); with ``y`` (n, K)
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
        cols, _ = series_sum(op, e / sq[:, None], [c], lambda i, k, o: False, block_steps=2)
        out[idx] = cols[0][idx, np.arange(idx.size)] * sq[idx]
    return out


#: The eigen-free route warns when λ_max exceeds this multiple of the median row's 1-norm.
STIFF_RATIO = 100.0
_STIFF_CHECKED: set = set()  # the operators (by content key) already checked in this process


def warn_if_stiff(op: LaplaceBeltrami) -> None:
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
