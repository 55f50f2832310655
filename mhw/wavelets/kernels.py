"""Spectral kernels g(λ): the Fourier side of bivariate kernels (paper Table 1, Eqs. 10–12).

A :class:`Kernel` is a function of the eigenvalues, at one scale or at many
scales at once. Evaluated on eigenvalues of shape (k,) it returns (k,) for a
single-scale kernel and (T, k) for a kernel of T scales (scales first).
Kernels compose by ``*``, ``+`` and ``-`` ("designing functions in the Fourier
domain", Section 3; the convolution theorem makes a product of kernels the
composition of their operators).

Examples
--------
>>> import numpy as np, mhw
>>> lam = np.array([0.0, 0.5, 2.0])
>>> mhw.mexican_hat(1.0)(lam)                       # λ e^{-λ t}
array([0.        , 0.30326533, 0.27067057])
>>> psi = mhw.wavelets.laplace_beltrami_kernel() * mhw.heat([1.0, 2.0])   # Eq. 11, two scales
>>> bool(np.allclose(psi(lam), mhw.mexican_hat([1.0, 2.0])(lam)))
True
>>> mhw.mexican_hat([1.0, 2.0])(lam).shape
(2, 3)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from mhw.errors import InputError, InputTypeError, remedy

__all__ = [
    "stack",
    "as_scales",
    "Kernel",
    "heat",
    "mexican_hat",
    "biharmonic",
    "laplace_beltrami_kernel",
    "dwt_band",
    "wave_kernel",
    "spectral_kernel",
]


def as_scales(scales: npt.ArrayLike | None, default: npt.ArrayLike | Callable[[], npt.ArrayLike] | None = None, *,
              increasing: bool = False, zero: bool = False) -> np.ndarray:
    """Scales t_1 … t_T as a float array (T,): the one place where scales are read and defaulted.

    ``scales`` is a number or a 1-D sequence; when it is None, ``default`` (an
    array, or a function of no arguments returning one) is used, and without a
    default None is an error. Every t must be finite and positive (non-negative
    with ``zero=True``); ``increasing=True`` also asks t_1 < t_2 < … (the DWT's bands).
    """
    if scales is None:
        if default is None:
            raise InputError("scales are needed: a number or a sequence of positive numbers t")
        scales = default() if callable(default) else default
    try:
        ts = np.atleast_1d(np.asarray(scales, dtype=np.float64))
    except (TypeError, ValueError):
        raise InputError(f"scales must be numbers, got {scales!r}") from None
    if ts.ndim != 1 or ts.size == 0:
        raise InputError(f"scales must be a number or a non-empty 1-D sequence, got shape {ts.shape}")
    if not np.isfinite(ts).all() or ((ts < 0).any() if zero else (ts <= 0).any()):
        kind = "non-negative" if zero else "positive"
        raise InputError(f"scales must be finite and {kind}, got {ts}")
    if increasing and (np.diff(ts) <= 0).any():
        raise InputError(f"scales must increase: t_1 < t_2 < … < t_J, got {ts}")
    return ts


def _scales(t: npt.ArrayLike) -> tuple[np.ndarray, bool]:
    try:
        arr = np.asarray(t, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"scales must be numbers (t > 0), got {t!r}") from None
    if arr.ndim > 1:
        raise InputError(f"scales must be a number or a 1-D sequence, got shape {arr.shape}")
    if arr.size == 0:
        raise InputError("at least one scale is needed")
    if not np.isfinite(arr).all() or (arr < 0).any():
        raise InputError(f"scales must be finite and non-negative, got {arr}")
    return np.atleast_1d(arr), arr.ndim == 0


class Kernel:
    """A spectral kernel g(λ), possibly at T scales.

    Parameters
    ----------
    function : callable
        ``function(lam)`` with ``lam`` of shape (1, k) returns (T, k) values
        (or anything that broadcasts to it).
    scales : ndarray of shape (T,), optional
        The scales t the kernel is evaluated at; ``None`` for a kernel without
        scale (such as λ itself).
    name : str
        A readable name, e.g. ``"mexican_hat(t, p=1)"``.
    single : bool
        True when built from a scalar t: evaluation then drops the scale axis.
    peaks : callable, optional
        ``peaks(scales)`` → (T, m) values of λ where |g| may be largest
        (used to make :meth:`sup` exact for unimodal kernels).
    """

    def __init__(self, function: Callable[[np.ndarray], np.ndarray], scales: npt.ArrayLike | None = None,
                 name: str = "g", single: bool = True,
                 peaks: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        self._function = function
        self.scales: np.ndarray | None = None if scales is None else np.asarray(scales, dtype=np.float64)
        self.name = name
        self.single = single or self.scales is None
        self._peaks = peaks

    @property
    def n_scales(self) -> int:
        return 1 if self.scales is None else int(self.scales.shape[0])

    def evaluate(self, lam: npt.ArrayLike) -> np.ndarray:
        """Values at eigenvalues ``lam`` (k,): shape (k,) if single-scale, else (T, k)."""
        lam = np.asarray(lam, dtype=np.float64)
        if lam.ndim != 1:
            raise InputError(f"eigenvalues must be 1-D, got shape {lam.shape}")
        out = np.broadcast_to(self._function(lam[None, :]), (self.n_scales, lam.shape[0]))
        return np.array(out[0] if self.single else out, dtype=np.float64)

    __call__ = evaluate

    def sup(self, lo: float, hi: float = np.inf) -> np.ndarray:
        """sup of |g(λ)| over λ in [lo, hi], per scale: shape (T,) (or () if single).

        Evaluated on a log grid of 2,000 points per 10 decades plus the kernel's
        known peaks, so it is exact for the built-in kernels (whose |g| is
        unimodal) and a close estimate for others.
        """
        lo = max(float(lo), 0.0)
        top = hi if np.isfinite(hi) else max(lo, 1.0) * 1e8
        base = max(lo, 1e-12 * max(top, 1.0))
        grid = np.concatenate([[lo], np.geomspace(base, top, 2000), [top]])
        vals = np.abs(np.broadcast_to(self._function(grid[None, :]), (self.n_scales, grid.size)))
        best = vals.max(axis=1)
        if self._peaks is not None and self.scales is not None:
            p = np.atleast_2d(self._peaks(self.scales[:, None]))
            p = np.clip(np.broadcast_to(p, (self.n_scales, p.shape[-1])), lo, top)
            for j in range(p.shape[1]):
                at = np.abs(np.broadcast_to(self._function(p[:, j][None, :]),
                                            (self.n_scales, self.n_scales)).diagonal())
                best = np.maximum(best, at)
        return best[0] if self.single else best

    # -- composition -----------------------------------------------------------
    def _combine(self, other: object, op: Callable[[Any, Any], Any], symbol: str) -> Kernel:
        if isinstance(other, (int, float, np.floating, np.integer)):
            c = float(other)
            return Kernel(lambda lam: op(self._function(lam), c), self.scales,
                          f"({self.name} {symbol} {c:g})", self.single)
        if not isinstance(other, Kernel):
            return NotImplemented
        scales: np.ndarray | None
        if self.scales is not None and other.scales is not None:
            if self.n_scales != other.n_scales:
                raise InputError(
                    f"cannot combine kernels with {self.n_scales} and {other.n_scales} scales"
                )
            scales = self.scales  # the left operand names the scales
            single = self.single and other.single
        elif self.scales is not None:
            scales, single = self.scales, self.single
        else:
            scales, single = other.scales, other.single
        f, g = self._function, other._function
        return Kernel(lambda lam: op(f(lam), g(lam)), scales, f"({self.name} {symbol} {other.name})",
                      single)

    def __mul__(self, other: object) -> Kernel:
        return self._combine(other, np.multiply, "*")

    def __rmul__(self, other: object) -> Kernel:
        return self._combine(other, np.multiply, "*")

    def __add__(self, other: object) -> Kernel:
        return self._combine(other, np.add, "+")

    def __radd__(self, other: object) -> Kernel:
        return self._combine(other, np.add, "+")

    def __sub__(self, other: object) -> Kernel:
        return self._combine(other, np.subtract, "-")

    def __rsub__(self, other: object) -> Kernel:
        return self._combine(other, lambda a, b: np.subtract(b, a), "-r")

    def __neg__(self) -> Kernel:
        return self * -1.0

    def __getitem__(self, i: int | slice | Sequence[int] | np.ndarray) -> Kernel:
        """The kernel at one scale (``kernel[i]``) or at a subset (a slice or index array)."""
        if self.scales is None:
            raise InputError("this kernel has no scales")
        idx = np.arange(self.n_scales)[i]
        single = np.ndim(idx) == 0
        idx1 = np.atleast_1d(idx)
        f = self._function
        return Kernel(lambda lam: np.broadcast_to(f(lam), (self.n_scales, lam.shape[-1]))[idx1],
                      self.scales[idx1], self.name, single)

    def __repr__(self) -> str:
        if self.scales is None:
            return f"Kernel({self.name})"
        return f"Kernel({self.name}, scales={np.array2string(self.scales, precision=4)})"


def check_kernel(kernel: object) -> Kernel:
    """``kernel`` itself, or the InputTypeError naming the kernels there are."""
    if not isinstance(kernel, Kernel):
        raise InputTypeError(f"expected an mhw kernel ({remedy('kernels')}), got {type(kernel).__name__}")
    return kernel


def scales_of(kernel: Kernel) -> list:
    """The kernel's scales t, one per row of its values: a list of T numbers, [None] without a scale."""
    return list(kernel.scales) if kernel.scales is not None else [None] * kernel.n_scales


def kernel_at(kernel: Kernel, idx: int | slice | Sequence[int] | np.ndarray) -> Kernel:
    """The kernel at the scales ``idx`` (itself when it has one scale or none)."""
    return kernel if kernel.single else kernel[idx]


def heat(t: npt.ArrayLike) -> Kernel:
    """The heat kernel ĥ_t(λ) = e^{−λt} (Eq. 10); ``t`` a number or a sequence of scales."""
    ts, single = _scales(t)
    col = ts[:, None]
    return Kernel(lambda lam: np.exp(-lam * col), ts, "heat(t)", single, peaks=lambda s: 0 * s)


def mexican_hat(t: npt.ArrayLike, order: int | float = 1) -> Kernel:
    """The p-th order Mexican hat wavelet ψ̂ᵖ_t(λ) = λᵖ e^{−λt} (Eqs. 11–12).

    ``order=1`` is the MHW, the negative time derivative of the heat kernel;
    ``order=2`` the biharmonic wavelet. ``t`` is a number or a sequence.
    """
    ts, single = _scales(t)
    if isinstance(order, bool) or not isinstance(order, (int, float, np.integer, np.floating)) or not order > 0:
        raise InputError(f"order must be a positive number (1: the MHW, 2: the biharmonic wavelet), got {order!r}")
    p = float(order)
    col = ts[:, None]
    name = "mexican_hat(t)" if p == 1 else f"mexican_hat(t, p={p:g})"

    def g(lam: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return lam**p * np.exp(-lam * col)

    def peaks(s: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:  # λ = p / t maximizes λᵖ e^{−λt}
        with np.errstate(divide="ignore"):
            return np.where(s > 0, p / np.maximum(s, 1e-300), np.inf)

    return Kernel(g, ts, name, single, peaks=peaks)


def biharmonic(t: npt.ArrayLike) -> Kernel:
    """The biharmonic wavelet λ² e^{−λt} (Eq. 12 with p = 2, Table 1)."""
    k = mexican_hat(t, order=2)
    k.name = "biharmonic(t)"
    return k


def laplace_beltrami_kernel() -> Kernel:
    """The Laplace–Beltrami kernel Δ̂(λ) = λ (Table 1); no scale."""
    return Kernel(lambda lam: lam, None, "λ")


def dwt_band(t_prev: npt.ArrayLike, t: npt.ArrayLike) -> Kernel:
    """The discrete MHW ψ̂_{t_j}(λ) = e^{−λ t_{j−1}} − e^{−λ t_j} (Eq. 22).

    ``t_prev`` and ``t`` are numbers or equal-length sequences. :func:`mhw.dwt`
    applies this kernel as the difference h_{t_{j−1}} * f − h_{t_j} * f of one set of
    smoothed signals, so that its bands sum back to f to round-off whatever the
    accuracy of the smoothing (applied band by band, a hybrid result on a K = 300
    basis of spot.obj reconstructs to 3e-6 instead of 1e-17; the two agree within
    their bounds, tests/test_transforms.py; benchmarks/bench_dwt_bands.py).
    """
    a, single_a = _scales(t_prev)
    b, single_b = _scales(t)
    if a.shape != b.shape:
        raise InputError("t_prev and t must have the same length")
    if (b < a).any():
        raise InputError("each t must be at least t_prev")
    ca, cb = a[:, None], b[:, None]

    def peaks(s: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:  # where d/dλ vanishes: λ = ln(t/t₀)/(t − t₀)
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.where(cb > ca, np.log(np.maximum(cb, 1e-300) / np.maximum(ca, 1e-300))
                           / (cb - ca), 0.0)
        return np.where(ca > 0, lam, np.inf)

    return Kernel(lambda lam: np.exp(-lam * ca) - np.exp(-lam * cb), b, "dwt_band(t0, t)",
                  single_a and single_b, peaks=peaks)


def wave_kernel(energies: npt.ArrayLike, sigma: float) -> Kernel:
    """The wave kernel of Aubry et al. (2011): g_e(λ) = exp(−(e − log λ)² / (2σ²)), 0 at λ = 0.

    A band-pass of width ``sigma`` in log λ around each energy e (a number or a
    sequence; the energies play the role of the scales, and may be negative:
    e = log λ with λ in the basis' units). Its peak, 1, is at λ = e^e.
    """
    es = np.atleast_1d(np.asarray(energies, dtype=np.float64))
    if es.ndim != 1 or es.size == 0 or not np.isfinite(es).all():
        raise InputError(f"energies must be a finite number or a non-empty 1-D sequence, got {energies!r}")
    if not (np.isfinite(sigma) and sigma > 0):
        raise InputError(f"sigma must be a positive number, got {sigma!r}")
    col, s2 = es[:, None], 2.0 * float(sigma) ** 2

    def g(lam: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        with np.errstate(divide="ignore"):
            log_lam = np.log(np.where(lam > 0, lam, 1.0))
        return np.where(lam > 0, np.exp(-((col - log_lam) ** 2) / s2), 0.0)

    return Kernel(g, es, f"wave(e, σ={float(sigma):.3g})", np.ndim(energies) == 0,
                  peaks=lambda e: np.exp(e))


def stack(*kernels: Kernel) -> Kernel:
    """The scales of several kernels as one kernel (scales concatenated, in order).

    Applied by :func:`mhw.apply_kernel`, the eigen-free route then serves all of them
    with one Chebyshev recurrence (a CWT and a DWT of the same signal, say).
    """
    if not kernels or not all(isinstance(k, Kernel) and k.scales is not None for k in kernels):
        raise InputError(f"stack takes one or more kernels with scales ({remedy('kernels_ts')})")
    sizes = [k.n_scales for k in kernels]
    fns = [k._function for k in kernels]

    def function(lam: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return np.concatenate([np.broadcast_to(f(lam), (m, np.shape(lam)[-1])) for f, m in zip(fns, sizes,
                                                                                             strict=True)])

    def stacked_peaks(scales: np.ndarray) -> np.ndarray:  # the scales come back in the stacked order
        out, start = [], 0
        for k, m in zip(kernels, sizes, strict=True):
            assert k._peaks is not None  # stacked_peaks is used only when every kernel has its peaks
            p = np.atleast_2d(k._peaks(scales[start:start + m]))
            out.append(np.broadcast_to(p, (m, p.shape[-1])))
            start += m
        width = max(o.shape[1] for o in out)
        return np.concatenate([np.pad(o, ((0, 0), (0, width - o.shape[1])), mode="edge") for o in out])

    peaks = stacked_peaks if all(k._peaks is not None for k in kernels) else None
    return Kernel(function, np.concatenate([k.scales for k in kernels]),
                  " + ".join(k.name for k in kernels), single=False, peaks=peaks)


def spectral_kernel(function: Callable, scales: npt.ArrayLike | None = None, name: str | None = None) -> Kernel:
    """A user kernel from ``function(lam)`` or, with ``scales``, ``function(lam, t)``.

    ``function`` must accept numpy arrays and broadcast: it is called with
    ``lam`` of shape (1, k) and, with scales, ``t`` of shape (T, 1).

    >>> import numpy as np, mhw
    >>> g = mhw.wavelets.spectral_kernel(lambda lam, t: 1 / (1 + t * lam), scales=[1.0, 4.0], name="resolvent")
    >>> g(np.array([0.0, 1.0])).round(3).tolist()
    [[1.0, 0.5], [1.0, 0.2]]
    """
    label = name or getattr(function, "__name__", "g")
    if scales is None:
        return Kernel(lambda lam: function(lam), None, label)
    ts, single = _scales(scales)
    col = ts[:, None]
    return Kernel(lambda lam: function(lam, col), ts, label, single)
