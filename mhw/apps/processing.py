"""Spectral geometry processing with the DWT (paper Section 6.3, Figs. 9–11).

The coordinates v are decomposed into detail bands W_v(x, t_j) and a residual
shape R = h_{t_J} * v (Eq. 24); a filter scales each band by a gain Γ_j — one
number per band for a global filter (Fig. 10, as in Vallet & Lévy 2008), or one
value per vertex and band for a space–frequency filter (Eq. 26, Fig. 11).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from mhw.errors import InputError
from mhw.mesh.mesh import Mesh
from mhw.spectral.harmonics import Spectrum
from mhw.wavelets.apply import apply_kernel
from mhw.wavelets.bounds import ACCURACY
from mhw.wavelets.kernels import as_scales, heat
from mhw.wavelets.transforms import DWTResult, check_mesh, dwt, geometric_scales, idwt

__all__ = [
    "residual_shapes",
    "band_magnitudes",
    "filter_mesh",
    "smooth_gains",
    "enhance_gains",
    "exaggerate_gains",
    "filter_scales",
    "smooth_mesh",
    "enhance_mesh",
    "exaggerate_band",
    "eigenfunction_ramp",
    "space_frequency_filter",
]


def residual_shapes(spectrum: Spectrum, mesh: Mesh, scales: npt.ArrayLike, *, method: str = "auto",
                    accuracy: float = ACCURACY) -> list[Mesh]:
    """The residual shapes R_t = h_t * v at each scale (Fig. 9, top); t = 0 gives the input.

    Returns one :class:`Mesh` per scale (same faces). ``method`` and ``accuracy`` as
    in :func:`mhw.apply_kernel`.
    """
    check_mesh(spectrum, mesh)
    ts = as_scales(scales, zero=True)
    out = []
    positive = ts[ts > 0]
    smooth = apply_kernel(spectrum, mesh.vertices, heat(positive), method=method,
                          accuracy=accuracy).values if positive.size else np.zeros((0, *mesh.vertices.shape))
    i = 0
    for t in ts:
        if t == 0:
            out.append(mesh)
        else:
            out.append(mesh.with_vertices(smooth[i]))
            i += 1
    return out


def band_magnitudes(result: DWTResult) -> np.ndarray:
    """‖W_v(x, t_j)‖ per band and vertex (Fig. 9, bottom): (J, n)."""
    d = np.asarray(result.details)
    return np.linalg.norm(d, axis=2) if d.ndim == 3 else np.abs(d)


def filter_mesh(spectrum: Spectrum, mesh: Mesh, scales: npt.ArrayLike | None = None,
                gains: npt.ArrayLike | None = None, *, method: str = "auto",
                accuracy: float = ACCURACY) -> Mesh:
    """Filter the geometry: v' = Σ_j Γ_j W_v(·, t_j) + R (Eqs. 24, 26).

    ``scales``: t_1 … t_J (default :func:`filter_scales`); ``gains``:
    None or J ones (the input back, to round-off), J numbers (a global filter)
    or a (J, n) array (a space–frequency filter). Returns a new Mesh with the
    same faces. ``method`` and ``accuracy`` as in :func:`mhw.apply_kernel`.
    """
    check_mesh(spectrum, mesh)
    res = dwt(spectrum, mesh.vertices, _levels(scales)[0], method=method, accuracy=accuracy)
    return mesh.with_vertices(idwt(res, gains))


def _ramp(levels: int) -> np.ndarray:
    """1 on the finest band (j = 0) down to 0 on the coarsest (j = J−1); [1] for one band."""
    if levels < 1:
        raise InputError("a filter needs at least one band")
    if levels == 1:
        return np.ones(1)
    return 1.0 - np.arange(levels, dtype=np.float64) / (levels - 1)


def _amount(amount: float, name: str) -> float:
    if isinstance(amount, bool) or not isinstance(amount, (int, float, np.integer, np.floating)) \
            or not (np.isfinite(amount) and amount >= 0):
        raise InputError(f"{name} must be a finite number ≥ 0 (0 leaves the shape as it is), got {amount!r}")
    return float(amount)


def smooth_gains(levels: int, amount: float = 1.0) -> np.ndarray:
    """Low-pass gains max(0, 1 − amount·(1 − j/(J−1))) for the bands j = 0 (finest) … J−1.

    With ``amount=1`` the finest band is removed (gain 0); the coarsest band keeps
    gain 1, like the residual, so the shape is smoothed, not shrunk; ``amount=0``
    leaves it unchanged.
    """
    return np.clip(1.0 - _amount(amount, "the smoothing amount") * _ramp(levels), 0.0, None)


def enhance_gains(levels: int, amount: float = 1.0) -> np.ndarray:
    """High-boost gains 1 + amount·(1 − j/(J−1)): 1 + amount on the finest band, 1 on the coarsest.

    The coarsest band and the residual keep gain 1, so detail is sharpened and the
    shape's overall size is kept (Fig. 10).
    """
    return 1.0 + _amount(amount, "the enhancement amount") * _ramp(levels)


def exaggerate_gains(levels: int, band: int, factor: float = 2.0) -> np.ndarray:
    """Gains 1 except ``factor`` on one band (band exaggeration)."""
    if isinstance(band, bool) or not isinstance(band, (int, np.integer)) or not 0 <= band < levels:
        raise InputError(f"band must be a whole number in 0..{levels - 1}, got {band!r}")
    if isinstance(factor, bool) or not isinstance(factor, (int, float, np.integer, np.floating)) \
            or not np.isfinite(factor):
        raise InputError(f"the exaggeration factor must be a finite number, got {factor!r}")
    g = np.ones(levels)
    g[band] = factor
    return g


def filter_scales() -> np.ndarray:
    """The default bands of the global filters: t = 5, 10, 20, 40 (normalized units).

    A filter that scales a band whose wavelets are as wide as the shape changes
    the shape's size, not its detail: on the rocker arm (10,044 vertices) with
    the decomposition scales 10 … 640 an enhancement enlarges it by a best-fit
    factor 1.14 even with the coarsest band at gain 1, with 5 … 40 by 1.03.
    """
    return geometric_scales(5.0, 2.0, 4)


def _levels(scales: npt.ArrayLike | None) -> tuple[np.ndarray, int]:
    ts = as_scales(scales, filter_scales, increasing=True)
    return ts, ts.size


def smooth_mesh(spectrum: Spectrum, mesh: Mesh, scales: npt.ArrayLike | None = None, amount: float = 1.0,
                **kw: Any) -> Mesh:
    """Global smoothing (Fig. 10, right): :func:`filter_mesh` with :func:`smooth_gains`."""
    ts, j = _levels(scales)
    return filter_mesh(spectrum, mesh, ts, smooth_gains(j, amount), **kw)


def enhance_mesh(spectrum: Spectrum, mesh: Mesh, scales: npt.ArrayLike | None = None, amount: float = 1.0,
                 **kw: Any) -> Mesh:
    """Global enhancement (Fig. 10, middle): :func:`filter_mesh` with :func:`enhance_gains`."""
    ts, j = _levels(scales)
    return filter_mesh(spectrum, mesh, ts, enhance_gains(j, amount), **kw)


def exaggerate_band(spectrum: Spectrum, mesh: Mesh, scales: npt.ArrayLike | None = None, *,
                    band: int | None = None,
                    factor: float = 2.0, **kw: Any) -> Mesh:
    """Band exaggeration: band ``band`` scaled by ``factor``, the others kept (Eq. 24 with gains)."""
    if band is None:
        raise InputError("exaggerate_band needs band=j, the index of the band to scale")
    ts, j = _levels(scales)
    return filter_mesh(spectrum, mesh, ts, exaggerate_gains(j, band, factor), **kw)


def eigenfunction_ramp(spectrum: Spectrum, index: int, low: float = 0.5, high: float = 2.0) -> np.ndarray:
    """The linear filter along the eigenfunction φ_index of Eq. 27, shape (n,).

    Γ(x) = (high − low)(φ_i(x) − min φ_i)/(max φ_i − min φ_i) + low; the paper's
    values are low = 0.5, high = 2.0 (1.5·(…) + 0.5): smoothing where φ_i is
    small, enhancement where it is large. ``index`` counts from 0 (φ_0 is constant).
    """
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not 0 <= index < spectrum.k:
        raise InputError(f"index must be an eigenfunction index in 0..{spectrum.k - 1}, got {index!r}")
    phi = np.asarray(spectrum.vectors[:, index], dtype=np.float64)
    span = phi.max() - phi.min()
    if span <= 1e-9 * np.abs(phi).max():
        raise InputError(f"φ_{index} is constant; choose index >= 1 on a connected mesh")
    return (high - low) * (phi - phi.min()) / span + low


def space_frequency_filter(spectrum: Spectrum, mesh: Mesh, scales: npt.ArrayLike | None = None, *,
                           gamma: npt.ArrayLike | None = None, **kw: Any) -> Mesh:
    """Eq. 26 with the same per-vertex filter Γ(x) (n,) on every band, or Γ(x, t_j) (J, n)."""
    if gamma is None:
        raise InputError("space_frequency_filter needs gamma=, the filter Γ(x) (n,) or Γ(x, t_j) (J, n)")
    ts, j = _levels(scales)
    g = np.asarray(gamma, dtype=np.float64)
    if g.shape == (spectrum.n,):
        g = np.broadcast_to(g, (j, spectrum.n))
    return filter_mesh(spectrum, mesh, ts, g, **kw)
