"""Bivariate kernels, convolution and the MHW transforms (paper Sections 3–5).

Every function here is a pure function of a :class:`mhw.Spectrum` and
arrays. Shapes: signals ``f`` are (n,) or (n, c); many scales come first, so a
transform at T scales is (T, n) or (T, n, c).

The inner product is the mass one, ⟨f, g⟩ = Σ_i m_i f_i g_i, so a convolution
is ``(θ * f)(x) = Σ_y θ(x, y) m_y f(y)`` (Eq. 5).

Truncation (Fig. 5, Theorem 5). With K eigenpairs a kernel g is applied exactly
to the part of f inside the basis; the dropped pairs would have added
``Σ_{k≥K} g(λ_k) f̂(k) φ_k``, whose M-norm is at most
``sup_{λ≥λ_K} |g(λ)| · ‖f − P_K f‖_M`` (Parseval; :func:`truncation_bound`).
Every transform here applies its kernels through :func:`mhw.apply_kernel`: by
default (``method="auto"``) what the basis leaves out is added eigen-free where
the basis alone would miss ``accuracy`` (1e-3 of the result), and every result
carries a proven bound, ``bound`` on the result it returns (:class:`mhw.KernelResult`,
:class:`CWTResult`, :class:`DWTResult`), that also covers the eigen-solver's round-off. A
warning quotes the bound wherever it exceeds the accuracy.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from mhw.errors import InputError, InputTypeError, MeshError
from mhw.mesh.convert import as_mesh
from mhw.mesh.fields import fields_to_pyvista
from mhw.mesh.mesh import Mesh
from mhw.spectral.harmonics import Spectrum, check_spectrum, constant_part
from mhw.wavelets.apply import KernelResult, apply_kernel, as_signal
from mhw.wavelets.bounds import ACCURACY
from mhw.wavelets.chunked import ScaleStore, scale_groups
from mhw.wavelets.kernels import Kernel, as_scales, check_kernel, heat, mexican_hat

if TYPE_CHECKING:
    import pyvista
    import zarr

__all__ = [
    "kernel_rows",
    "kernel_matrix",
    "truncation_bound",
    "CWTResult",
    "cwt",
    "icwt",
    "cwt_scales",
    "icwt_error",
    "DWTResult",
    "dwt",
    "idwt",
    "dwt_of",
    "geometric_scales",
    "truncation_curve",
    "check_mesh",
]


# -- helpers -------------------------------------------------------------------


def check_mesh(spectrum: Spectrum, mesh: object) -> None:
    """Raise an InputTypeError unless the arguments are a spectrum and a mesh (in that order), and
    a MeshError unless ``mesh`` has the spectrum's vertices."""
    check_spectrum(spectrum)
    if not isinstance(mesh, Mesh):
        raise InputTypeError(f"expected an mhw.Mesh after the spectrum, got {type(mesh).__name__} "
                             "(the order is: spectrum, mesh, then the signal or the scales)")
    if mesh.n_vertices != spectrum.n:
        raise MeshError(f"the mesh has {mesh.n_vertices} vertices, the spectrum {spectrum.n}; "
                        "make the spectrum of this mesh")


def truncation_bound(spectrum: Spectrum, kernel: Kernel, *, f: npt.ArrayLike | None = None) -> np.ndarray:
    """What the dropped pairs could add to ``kernel`` applied to ``f`` (Theorem 5).

    Returns ``sup_{λ ≥ λ_K} |g(λ)| · ‖f − P_K f‖_M`` (an M-norm bound, per
    scale and channel: shape (T,) or (T, c), or () / (c,) for a single scale).
    Without ``f``, the factor ‖f − P_K f‖_M is left out (a bound per unit of
    out-of-basis energy). Zero for a complete spectrum.
    """
    check_spectrum(spectrum, pairs=True)
    check_kernel(kernel)
    tail = np.atleast_1d(np.asarray(kernel.sup(spectrum.lambda_tail), dtype=np.float64))
    if spectrum.complete:
        tail = np.zeros_like(tail)
    if f is not None:
        tail = np.multiply.outer(tail, _outside_norm(spectrum, as_signal(spectrum, f)))
    return tail[0] if kernel.single else tail


def _outside_norm(spectrum: Spectrum, f: np.ndarray) -> np.ndarray:
    """‖f − P_K f‖_M per channel, by Parseval: ‖f‖²_M − ‖f̂‖² (no synthesis needed).

    The subtraction loses digits when f is almost in the span; a slack of a few
    ulps of ‖f‖²_M keeps the result an upper bound.
    """
    f_hat = spectrum.forward(f)
    m = spectrum.mass if f.ndim == 1 else spectrum.mass[:, None]
    total = np.sum(m * f * f, axis=0)
    inside = np.sum(np.asarray(f_hat) ** 2, axis=0)
    return np.sqrt(np.maximum(total - inside, 0.0) + 8 * np.finfo(np.float64).eps * total)


# -- bivariate kernels in space (Eq. 6) -----------------------------------------


def kernel_rows(spectrum: Spectrum, kernel: Kernel, centers: npt.ArrayLike, *, method: str = "auto",
                accuracy: float = ACCURACY) -> KernelResult:
    """θ(x, ·) for the centre vertices x (Eq. 6): θ(x, y) = Σ_k g(λ_k) φ_k(x) φ_k(y).

    ``centers`` is an int or a sequence of C vertex indices. ``values`` is (C, n)
    for a single-scale kernel ((n,) for an int centre), (T, C, n) for T scales.
    These are the wavelets of the paper's Figs. 1–3. A row is the kernel applied
    to the unit impulse δ_x = e_x / m_x (⟨δ_x, φ_k⟩ = φ_k(x)), through
    :func:`mhw.apply_kernel`: at scales the basis cannot resolve, the rest comes
    from the operator (``method="auto"``). ``bound`` is that of each row's M-norm error, (C,) or
    (T, C) (() for an int centre), and ``reference`` each row's M-norm. An eigen-free spectrum
    (K = 0) gives them eigen-free.
    """
    check_spectrum(spectrum)
    check_kernel(kernel)
    c = np.asarray(centers)
    scalar = c.ndim == 0
    c = np.atleast_1d(c)
    if c.dtype.kind not in "iu" or c.ndim != 1 or (c.size and (c.min() < 0 or c.max() >= spectrum.n)):
        raise InputError(f"centre vertices must be whole numbers in 0..{spectrum.n - 1}, got {centers!r}")
    c = c.astype(np.int64, copy=False)
    delta = np.zeros((spectrum.n, c.size))
    delta[c, np.arange(c.size)] = 1.0 / spectrum.mass[c]
    res = apply_kernel(spectrum, delta, kernel, method=method, accuracy=accuracy)
    out = np.moveaxis(np.asarray(res.values), -1, -2)  # (C, n) or (T, C, n)
    bound, reference = np.asarray(res.bound), np.asarray(res.reference)
    if scalar:
        out, bound, reference = out[..., 0, :], bound[..., 0], reference[..., 0]
    return KernelResult(out, bound, reference, res.method, res.degree)


def kernel_matrix(spectrum: Spectrum, kernel: Kernel) -> np.ndarray:
    """The truncated θ(x, y) = Σ_{k<K} g(λ_k) φ_k(x) φ_k(y) as an (n, n) matrix (Eq. 6; single-scale
    kernels; O(K n²) memory and time): the spatial reference, exact for a complete spectrum."""
    check_spectrum(spectrum, pairs=True)
    check_kernel(kernel)
    g = kernel(spectrum.values)
    if g.ndim != 1:
        raise InputError("kernel_matrix takes a single-scale kernel; index it: kernel[i]")
    phi = np.asarray(spectrum.vectors, dtype=np.float64)
    return (phi * g) @ phi.T


# -- truncation control ----------------------------------------------------------


def truncation_curve(spectrum: Spectrum, kernel: Kernel, fractions: npt.ArrayLike) -> np.ndarray:
    """Relative error of θ(x, x) with a fraction of the eigenfunctions (the paper's Fig. 5).

    ``spectrum`` should be complete (or as large as the reference you trust).
    For each fraction q, the diagonal from the first ⌈q·K⌉ pairs is compared
    with the one from all K pairs: ``‖d_q − d‖∞ / ‖d‖∞``. Returns
    (len(fractions),) for a single-scale kernel, (T, len(fractions)) else.
    """
    check_spectrum(spectrum, pairs=True)
    check_kernel(kernel)

    def diagonal(s: Spectrum) -> npt.NDArray[np.float64]:
        # Σ_{k<K} g(λ_k) φ_k(x)²: what the curve measures (no bound, no warning)
        return np.atleast_2d(kernel(s.values)) @ (np.asarray(s.vectors, dtype=np.float64) ** 2).T

    ref = diagonal(spectrum)
    errs = []
    for q in np.atleast_1d(fractions):
        kq = max(1, min(spectrum.k, math.ceil(float(q) * spectrum.k - 1e-9)))
        d = diagonal(spectrum.truncate(kq))
        errs.append(np.abs(d - ref).max(axis=-1) / np.abs(ref).max(axis=-1))
    out = np.stack(errs, axis=-1)
    return out[0] if kernel.single else out


# -- CWT (Theorem 6, Eqs. 19–21) -------------------------------------------------


@dataclass(frozen=True)
class CWTResult:
    """A continuous wavelet transform W_f(x, t) (Eq. 19).

    Attributes
    ----------
    coefficients : ndarray or zarr.Array, (T, n) or (T, n, c)
        ``coefficients[i]`` = W_f(·, scales[i]).
    scales : ndarray, (T,)
    residual : ndarray, (n,) or (n, c)
        R_f = f̂(0) φ₀ (Eq. 20): the projection on the zero eigenvalues (one
        constant per connected component).
    bound : ndarray, (T,) or (T, c)
        A proven upper bound of the M-norm error of each scale's coefficients
        (truncation and the solver's round-off; see :func:`mhw.apply_kernel`).
    method : tuple of str
        How each scale was computed ("spectral" or "hybrid", ...).
    order : float
        The order p of the wavelet λᵖ e^{−λt} (1: the MHW).

    The fields are those of :class:`DWTResult`, in the same order: the transform,
    the scales, the residual, the bound, the method.
    """

    coefficients: np.ndarray | zarr.Array
    scales: np.ndarray
    residual: np.ndarray
    bound: np.ndarray = field(default_factory=lambda: np.zeros(0))
    method: tuple = ()
    order: float = 1.0

    def __len__(self) -> int:
        return int(self.scales.shape[0])

    def point_fields(self, name: str = "cwt", *, k: int | None = None) -> dict:
        """The keyword arguments of :func:`mhw.save_mesh` that write this transform beside its mesh:
        ``fields`` (the coefficients as ``name``, one column per scale and channel such as
        ``cwt_t40_x``; the residual as ``<name>_residual``), their ``scales``, and ``field_data``
        (``<name>_bound``, flattened row by row from (T,) or (T, c); ``<name>_order``; ``k``, the
        pairs used, when given)."""
        data: dict[str, float | np.ndarray] = {f"{name}_bound": np.asarray(self.bound),
                                               f"{name}_order": self.order}
        if k is not None:
            data["k"] = int(k)
        return {"fields": {name: np.asarray(self.coefficients), f"{name}_residual": np.asarray(self.residual)},
                "scales": {name: self.scales}, "field_data": data}

    def to_pyvista(self, mesh: Mesh, *, name: str = "cwt", k: int | None = None) -> pyvista.DataSet:
        """The mesh as a ``pyvista.PolyData`` with this transform's arrays (:meth:`point_fields`)."""
        return fields_to_pyvista(as_mesh(mesh), **self.point_fields(name, k=k))


def cwt(spectrum: Spectrum, f: npt.ArrayLike, scales: npt.ArrayLike, *, order: int | float = 1,
        method: str = "auto",
        accuracy: float = ACCURACY, store: str | os.PathLike | None = None, overwrite: bool = False) -> CWTResult:
    """The continuous MHW transform W_f(x, t) = ψ_t * f at the given scales (Eqs. 19, 21).

    The spectral part of all scales is two matrix products, f̂ = Φᵀ M f, then
    Φ (ψ̂_t ⊙ f̂) for every t at once; at scales the basis cannot resolve to
    ``accuracy`` the rest is added eigen-free (:func:`mhw.apply_kernel`,
    ``method="auto"``). ``order`` selects the p-th order wavelet (Eq. 12; 2 is the
    biharmonic one). With an eigen-free spectrum (``mhw.spectrum(mesh, 0)``) the transform is
    eigen-free: one Chebyshev recurrence of sparse products serves all
    scales, each to its own accuracy (no eigen-solve: meshes of millions of vertices).

    ``store`` (a path): the coefficients are written into a Zarr store a group of scales
    at a time (:mod:`mhw.wavelets.chunked`), never all in memory, and ``coefficients`` is the
    store's (read-only) Zarr array; ``overwrite`` allows replacing an existing store.

    Returns a :class:`CWTResult` with ``coefficients`` (T, n[, c]) and ``bound``.
    """
    check_spectrum(spectrum)
    f = as_signal(spectrum, f)
    ts = as_scales(scales)
    if store is not None:
        return _cwt_to_store(spectrum, f, ts, order, method, accuracy, store, overwrite)
    res = apply_kernel(spectrum, f, mexican_hat(ts, order), method=method, accuracy=accuracy)
    residual = constant_part(spectrum, f)
    return CWTResult(coefficients=np.asarray(res.values), scales=ts, residual=residual,
                     bound=np.asarray(res.bound), method=res.method, order=float(order))


def _cwt_to_store(spectrum: Spectrum, f: np.ndarray, ts: np.ndarray, order: float, method: str, accuracy: float,
                  store: str | os.PathLike, overwrite: bool) -> CWTResult:
    """:func:`cwt` into a Zarr store, one group of scales at a time."""
    bounds, methods = [], []
    residual = constant_part(spectrum, f)
    with ScaleStore(store, overwrite=overwrite) as out:
        coefficients = out.array("coefficients", (ts.size,) + f.shape)
        for group in scale_groups(ts.size, f.size * 8.0):
            res = apply_kernel(spectrum, f, mexican_hat(ts[group], order), method=method, accuracy=accuracy)
            coefficients[group] = res.values
            bounds.append(np.asarray(res.bound))
            methods += list(res.method)
        bound = np.concatenate(bounds)
        for name, value in (("scales", ts), ("bound", bound), ("residual", residual)):
            out.put(name, value)
        out.group.attrs.update(transform="cwt", order=float(order), method=methods)
    return CWTResult(coefficients=out.read("coefficients"), scales=ts, residual=residual, bound=bound,
                     method=tuple(methods), order=float(order))


def _log_quadrature_weights(scales: np.ndarray) -> np.ndarray:
    """Trapezoid weights in ln t for ∫ W dt = ∫ W t d(ln t) on sorted scales."""
    u = np.log(scales)
    w = np.zeros_like(u)
    if u.size > 1:
        du = np.diff(u)
        w[:-1] += du / 2
        w[1:] += du / 2
    return w * scales


def icwt_error(scales: npt.ArrayLike, eigenvalues: npt.ArrayLike) -> np.ndarray:
    """The quadrature factor error |c(λ) − 1| of :func:`icwt` at the given ``eigenvalues``.

    The inverse CWT (Eq. 20) by quadrature multiplies the k-th Fourier
    coefficient by c(λ_k) = Σ_i w_i λ_k e^{−λ_k t_i} instead of 1 (λ_k > 0),
    so ‖icwt − (P_K f − R)‖_M ≤ max_k |c(λ_k) − 1| · ‖P_K f − R‖_M: on the span of
    the basis only; what lies outside it (f − P_K f) this does not bound.
    """
    ts = np.sort(np.asarray(scales, dtype=np.float64))
    lam = np.asarray(eigenvalues, dtype=np.float64)
    w = _log_quadrature_weights(ts)
    c = (w[:, None] * lam[None, :] * np.exp(-np.outer(ts, lam))).sum(axis=0)
    return np.abs(c - 1.0)


def icwt(result: CWTResult) -> np.ndarray:
    """Inverse CWT (Eq. 20): f = ∫₀^∞ W_f(x, t) dt + R_f, by quadrature in ln t.

    Exact on the span of the basis, up to the quadrature: for a CWT computed with
    ``method="spectral"`` and the scales of :func:`cwt_scales`, ``icwt`` returns the
    projection P_K f to the tolerance :func:`icwt_error` gives. The part of f outside
    the basis is not reconstructed (:func:`icwt_error` does not cover it): on a
    K = 300 basis of a real mesh that part can be most of a rough signal. Only the
    first-order wavelet (the MHW) integrates to the identity.
    """
    if not isinstance(result, CWTResult):
        raise InputTypeError(f"icwt inverts a CWTResult (mhw.cwt), got {type(result).__name__}"
                             + ("; a DWT is inverted by mhw.idwt" if isinstance(result, DWTResult) else ""))
    if result.order != 1:
        raise InputError("the inverse CWT of Eq. 20 holds for the first-order MHW (order=1)")
    order = np.argsort(result.scales)
    ts = result.scales[order]
    w = _log_quadrature_weights(ts)
    coeff = np.asarray(result.coefficients[order])
    return np.tensordot(w, coeff, axes=(0, 0)) + result.residual


def cwt_scales(spectrum: Spectrum, accuracy: float = ACCURACY, *, per_octave: int | None = None) -> np.ndarray:
    """Log-spaced scales whose inverse CWT reconstructs the spectrum's span to ``accuracy``.

    Chooses t_min, t_max and the spacing so that max |c(λ_k) − 1| ≤ accuracy for
    every non-zero eigenvalue of the pairs (see :func:`icwt_error`), i.e. the
    relative M-norm error of icwt(cwt(f)) on the span is at most ``accuracy``.
    """
    check_spectrum(spectrum, pairs=True)
    lam = spectrum.values[spectrum.zero_count:]
    if lam.size == 0:
        raise InputError("the spectrum has no non-zero eigenvalue")
    lo, hi = float(lam[0]), float(lam[-1])
    t_min = accuracy / (4 * hi)
    t_max = math.log(4.0 / accuracy) / lo
    octaves = math.log2(t_max / t_min)
    steps = [per_octave] if per_octave else [2, 3, 4, 6, 8, 12, 16, 24, 32]
    for s in steps:
        ts = np.geomspace(t_min, t_max, math.ceil(octaves * s) + 1)
        if icwt_error(ts, lam).max() <= accuracy:
            return ts
    return ts


# -- DWT (Theorem 7, Eqs. 22–25) -------------------------------------------------


def geometric_scales(first: float = 10.0, ratio: float = 4.0, levels: int = 4) -> np.ndarray:
    """t_1 … t_J = first · ratio^j, j = 0 … levels−1 (Section 5; Fig. 9 uses 10, 40, 160, 640)."""
    if not (first > 0 and ratio > 1 and levels >= 1):
        raise InputError("need first > 0, ratio > 1 and levels >= 1")
    return first * ratio ** np.arange(levels, dtype=np.float64)


@dataclass(frozen=True)
class DWTResult:
    """A discrete MHW transform (Theorem 7).

    Attributes
    ----------
    details : ndarray, (J, n) or (J, n, c)
        ``details[j]`` = W_f(·, t_{j+1}) = (h_{t_j} − h_{t_{j+1}}) * f, with
        t_0 = 0; ``details[0]`` = f − h_{t_1} * f holds all the high
        frequencies, including the part outside the basis.
    scales : ndarray, (J,)
        t_1 … t_J.
    residual : ndarray, (n,) or (n, c)
        R = h_{t_J} * f (Eq. 24).
    bound : ndarray, (J,) or (J, c)
        A proven upper bound of the M-norm error of each band (band 0 has that
        of h_{t_1} * f, band j the sum of those of h_{t_j} and h_{t_{j+1}}).
    residual_bound : ndarray, () or (c,)
        The same for the residual R = h_{t_J} * f.
    method : tuple of str
        How each h_{t_j} * f was computed.
    """

    details: np.ndarray | zarr.Array
    scales: np.ndarray
    residual: np.ndarray
    bound: np.ndarray = field(default_factory=lambda: np.zeros(0))
    residual_bound: np.ndarray = field(default_factory=lambda: np.zeros(0))
    method: tuple = ()

    def __len__(self) -> int:
        return int(self.scales.shape[0])

    def point_fields(self, name: str = "dwt", *, k: int | None = None) -> dict:
        """The keyword arguments of :func:`mhw.save_mesh` that write this transform beside its mesh:
        ``fields`` (the bands as ``name``, one column per scale t_j and channel such as
        ``dwt_t40_x``; the residual R as ``<name>_residual``), their ``scales``, and ``field_data``
        (``<name>_bound`` flattened row by row, ``<name>_residual_bound``, ``k`` when given)."""
        data: dict[str, int | np.ndarray] = {f"{name}_bound": np.asarray(self.bound),
                                             f"{name}_residual_bound": np.asarray(self.residual_bound)}
        if k is not None:
            data["k"] = int(k)
        return {"fields": {name: np.asarray(self.details), f"{name}_residual": np.asarray(self.residual)},
                "scales": {name: self.scales}, "field_data": data}

    def to_pyvista(self, mesh: Mesh, *, name: str = "dwt", k: int | None = None) -> pyvista.DataSet:
        """The mesh as a ``pyvista.PolyData`` with this transform's arrays (:meth:`point_fields`)."""
        return fields_to_pyvista(as_mesh(mesh), **self.point_fields(name, k=k))


def dwt(spectrum: Spectrum, f: npt.ArrayLike, scales: npt.ArrayLike | None = None, *, method: str = "auto",
        accuracy: float = ACCURACY,
        store: str | os.PathLike | None = None, overwrite: bool = False) -> DWTResult:
    """The discrete MHW transform (Eqs. 22–23, 25) with t_0 = 0 < t_1 < … < t_J.

    ``scales`` are t_1 … t_J (default :func:`geometric_scales`). The bands are
    W(·, t_j) = (h_{t_{j−1}} − h_{t_j}) * f (Eq. 22, :func:`mhw.wavelets.dwt_band`), formed as
    differences of the smoothed signals h_{t_j} * f (one :func:`mhw.apply_kernel`
    for all scales), and the first, f − h_{t_1} * f, in space: :func:`idwt` without
    gains returns f to round-off whatever the accuracy of the smoothing. An eigen-free
    spectrum makes it eigen-free (see :func:`cwt`). ``store``: the bands go
    into a Zarr store a group of scales at a time, as for :func:`cwt`.
    """
    check_spectrum(spectrum)
    f = as_signal(spectrum, f)
    ts = as_scales(scales, geometric_scales, increasing=True)
    if store is not None:
        return _dwt_to_store(spectrum, f, ts, method, accuracy, store, overwrite)
    res = apply_kernel(spectrum, f, heat(ts), method=method, accuracy=accuracy)
    return dwt_of(f, ts, np.asarray(res.values), np.asarray(res.bound), res.method)


def dwt_of(f: np.ndarray, scales: np.ndarray, heat_smoothed: np.ndarray, heat_bound: np.ndarray,
           methods: tuple = ()) -> DWTResult:
    """The DWT from the smoothed signals h_{t_j} * f already computed, (J, n[, c]), and their bounds.

    The bands are their differences and the first is f − h_{t_1} * f (see :func:`dwt`).
    """
    ts = np.asarray(scales, dtype=np.float64)
    smooth = heat_smoothed
    details = np.empty((ts.size,) + f.shape)
    details[0] = f - smooth[0]
    details[1:] = smooth[:-1] - smooth[1:]
    band_bound = np.array(heat_bound, copy=True)
    band_bound[1:] = heat_bound[:-1] + heat_bound[1:]
    return DWTResult(details=details, scales=ts, residual=smooth[-1], bound=band_bound,
                     residual_bound=heat_bound[-1], method=tuple(methods))


def _dwt_to_store(spectrum: Spectrum, f: np.ndarray, ts: np.ndarray, method: str, accuracy: float,
                  store: str | os.PathLike, overwrite: bool) -> DWTResult:
    """:func:`dwt` into a Zarr store, one group of scales at a time (each band needs the
    smoothing of the scale before it: the last of a group is carried to the next)."""
    heat_bounds, methods, before = [], [], f
    with ScaleStore(store, overwrite=overwrite) as out:
        details = out.array("details", (ts.size,) + f.shape)
        for group in scale_groups(ts.size, f.size * 16.0):
            res = apply_kernel(spectrum, f, heat(ts[group]), method=method, accuracy=accuracy)
            smooth = np.asarray(res.values)
            bands = np.empty_like(smooth)
            bands[0] = before - smooth[0]
            bands[1:] = smooth[:-1] - smooth[1:]
            details[group] = bands
            before = smooth[-1].copy()
            heat_bounds.append(np.asarray(res.bound))
            methods += list(res.method)
        heat_bound = np.concatenate(heat_bounds)
        band_bound = np.array(heat_bound, copy=True)
        band_bound[1:] = heat_bound[:-1] + heat_bound[1:]
        for name, value in (("scales", ts), ("bound", band_bound), ("residual", before),
                            ("residual_bound", heat_bound[-1])):
            out.put(name, value)
        out.group.attrs.update(transform="dwt", method=methods)
    return DWTResult(details=out.read("details"), scales=ts, residual=before, bound=band_bound,
                     residual_bound=heat_bound[-1], method=tuple(methods))


def idwt(result: DWTResult, gains: npt.ArrayLike | None = None) -> np.ndarray:
    """Inverse DWT: Σ_j Γ_j W(·, t_j) + R (Eq. 24; Eq. 26 with gains).

    ``gains``: None (lossless reconstruction), J scalars (a global filter per
    band), or a (J, n) array (a space–frequency filter Γ(x, t_j), Eq. 26).
    """
    if not isinstance(result, DWTResult):
        raise InputTypeError(f"idwt inverts a DWTResult (mhw.dwt), got {type(result).__name__}"
                             + ("; a CWT is inverted by mhw.icwt" if isinstance(result, CWTResult) else ""))
    d = result.details
    j, n = d.shape[0], d.shape[1]
    if gains is None:
        gains = np.ones(j)
    try:
        g = np.asarray(gains, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"gains must be numbers (one per band, or per band and vertex), got {gains!r}; "
                         "the presets are mhw.filter_shape's smooth=, enhance=, exaggerate=") from None
    if not np.isfinite(g).all():
        raise InputError("gains have NaN or infinite values")
    if g.shape == (j,):
        g = g.reshape((j,) + (1,) * (d.ndim - 1))
    elif g.shape == (j, n):
        g = g.reshape((j, n) + (1,) * (d.ndim - 2))
    else:
        raise InputError(f"gains must have shape ({j},) or ({j}, {n}), got {g.shape}")
    total = np.zeros(d.shape[1:])
    for band in range(j):  # band by band: a store's details (a Zarr array) are never read all at once
        total += g[band] * np.asarray(d[band])
    return total + result.residual

