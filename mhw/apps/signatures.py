"""Per-vertex multi-scale shape signatures (paper Fig. 4; Sun et al. 2009).

The MHW signature is the diagonal ψ_t(x, x) = Σ_k λ_k e^{−λ_k t} φ_k(x)² at
several scales; the heat kernel signature (HKS) is h_t(x, x). Both depend
only on the intrinsic geometry: invariant to rigid motion and renumbering,
to uniform scale when the spectrum is normalized, and stable under
near-isometric bending (Theorem 4, informativeness).

**Units.** The scales t are normalized (mean vertex area 1) as everywhere in mhw: the physical
time is ``t · spectrum.area_unit`` for a surface. The values are physical by default
(``units="physical"``: eigenfunctions orthonormal for the mesh's own areas, eigenvalues in
1/length², like LaPy's HKS at the physical time), so that two meshes of one shape at different
resolutions compare; ``units="normalized"`` returns them in the spectrum's units.
``divide_by_trace=True`` (Sun et al.) divides each scale by its trace ∫ θ(x, x) dμ, so that the
values integrate to 1 over the normalized surface whatever ``units`` (the WKS is normalized so too).

**Accuracy.** At small t the K pairs hold only part of θ(x, x); the default
scales start where what they leave out is about 10⁻⁴ of the kernel's peak
(:func:`finest_scale`), which the diagonal's tight tail bound proves within 1e-3 or
:func:`mhw.kernel_diagonal` completes (with more pairs or eigen-free); otherwise
a warning quotes the bound and the K needed. Each returns a
:class:`mhw.KernelResult`: ``values`` and ``bound``, the bound per vertex in the same units.

**Descriptors for matching** (Kim et al.'s protocol, :mod:`mhw.apps.correspondence`)
take the same arguments in the same order, ``(spectrum, scales, *, …)``:
:func:`multiscale_mhw` and :func:`heat_kernel_signature` on the geometric
scales of :func:`signature_scales`, :func:`scale_invariant_hks` (Bronstein and
Kokkinos 2010) and :func:`wave_kernel_signature` (Aubry et al. 2011), whose
"scales" are energies. Each gives ``values`` (T, n), scales or energies first.
"""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from mhw.errors import AccuracyWarning, InputError
from mhw.spectral.harmonics import Spectrum, check_spectrum
from mhw.wavelets.apply import KernelResult
from mhw.wavelets.bounds import ACCURACY
from mhw.wavelets.diagonal import kernel_diagonal
from mhw.wavelets.kernels import as_scales, heat, mexican_hat, wave_kernel

if TYPE_CHECKING:
    from mhw.wavelets.kernels import Kernel

__all__ = ["mhw_signature", "heat_kernel_signature", "multiscale_mhw", "scale_invariant_hks",
           "wave_kernel_signature", "signature_scales", "finest_scale", "si_hks_scales", "wks_energies", "UNITS"]

#: Sun et al.'s scale range runs from 4 ln 10 / λ_K to 4 ln 10 / λ_2 (their 100 scales).
SUN_FACTOR = 4.0 * math.log(10.0)
#: The WKS's σ in steps of the energy grid, and its margin at both ends in σ (pyFM's choice).
WKS_VARIANCE = 7.0
WKS_MARGIN = 2.0

UNITS = ("physical", "normalized")


def _signature(spectrum: Spectrum, kernel: Kernel, order: float, divide_by_trace: bool, units: str,
               accuracy: float, method: str, warn: bool = True) -> KernelResult:
    if units not in UNITS:
        raise InputError(f"units must be one of {', '.join(UNITS)}, got {units!r}")
    with warnings.catch_warnings():
        if not warn:
            warnings.simplefilter("ignore", AccuracyWarning)
        res = kernel_diagonal(spectrum, kernel, method=method, accuracy=accuracy)
    d, bound = np.atleast_2d(res.values), np.atleast_2d(res.bound)  # (T, n)
    if divide_by_trace:  # ∫ θ(x, x) dμ of the diagonal computed (Σ_k g(λ_k) for a complete spectrum)
        trace = d @ spectrum.mass
        slack = bound @ spectrum.mass  # how far the complete operator's trace can be
        norm = d / trace[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):  # |d*/T* − d/T| ≤ (ε + |d/T| τ)/(|T| − τ)
            room = np.abs(trace) - slack
            bound = np.where(room[:, None] > 0, (bound + np.abs(norm) * slack[:, None]) / room[:, None],
                             np.inf)
        d = norm
    elif units == "physical":  # φ² ∝ 1/area and λ^p ∝ 1/length^(2p)
        factor = 1.0 / (spectrum.area_unit * spectrum.length_unit ** (2 * order))
        d, bound = d * factor, bound * factor
    return _result(res, d, bound)


def _result(res: KernelResult, values: np.ndarray, bound: np.ndarray) -> KernelResult:
    """A signature's values (T, n) and bound (T, n), with the routes and degrees of the diagonal
    ``res`` it was made from; ``reference`` is max_x |values| per row."""
    return KernelResult(values, bound, np.abs(values).max(axis=1), res.method, np.atleast_1d(res.degree))


def mhw_signature(spectrum: Spectrum, scales: npt.ArrayLike | None = None, *, order: int | float = 1,
                  divide_by_trace: bool = False,
                  units: str = "physical", accuracy: float = ACCURACY, method: str = "auto") -> KernelResult:
    """ψ_t(x, x) at T scales: ``values`` (T, n) (Fig. 4); units, accuracy and bound in the module doc.

    ``divide_by_trace=True`` divides each scale by the trace Σ_k λ_k e^{−λ_k t}, as
    Sun et al. do for the HKS, so that every scale has unit integral. ``scales``
    default to :func:`signature_scales` (for this ``order``).
    """
    ts = as_scales(scales, lambda: signature_scales(spectrum, order=order))
    return _signature(spectrum, mexican_hat(ts, order), float(order), divide_by_trace,
                      units, accuracy, method)


def heat_kernel_signature(spectrum: Spectrum, scales: npt.ArrayLike | None = None, *,
                          divide_by_trace: bool = False,
                          units: str = "physical", accuracy: float = ACCURACY,
                          method: str = "auto") -> KernelResult:
    """The heat kernel signature h_t(x, x) at T scales: ``values`` (T, n); options as in the module doc.

    ``scales`` default to :func:`signature_scales`: with ``divide_by_trace=True`` this is
    Sun et al.'s scaled HKS, the descriptor they match with.
    """
    ts = as_scales(scales, lambda: signature_scales(spectrum))
    return _signature(spectrum, heat(ts), 0.0, divide_by_trace, units, accuracy, method)


def _count(count: object, least: int = 1) -> int:
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < least:
        raise InputError(f"count must be an integer of at least {least}, got {count!r}")
    return int(count)


def _nonzero_values(spectrum: Spectrum) -> np.ndarray:
    """The spectrum's eigenvalues above the zero modes: (m,), at least two of them."""
    nz = np.asarray(check_spectrum(spectrum).values, dtype=np.float64)[spectrum.zero_count:]
    if nz.size < 2:
        raise InputError(f"the spectrum has {nz.size} non-zero eigenvalue(s); descriptors need at least two: "
                         "make the spectrum with more pairs")
    return nz


def finest_scale(lam_k: float, order: int | float = 0) -> float:
    """Sun et al.'s finest scale for the ``order``-th signature (0: the HKS, p: the p-th MHW): the t
    at which the kernel at λ_K has fallen to 10⁻⁴ of its peak, as e^{−λ_K t} does at Sun et al.'s
    t = 4 ln 10 / λ_K. For the MHW (tλ)^p e^{−tλ}, whose peak p^p e^{−p} is at tλ = p, that is the
    root x > p of x^p e^{−x} = 10⁻⁴ p^p e^{−p} (x = tλ_K: 12.76 for p = 1, 15.28 for p = 2)."""
    if isinstance(lam_k, bool) or not isinstance(lam_k, (int, float, np.floating, np.integer)) \
            or not (np.isfinite(lam_k) and lam_k > 0):
        raise InputError(f"λ_K must be a finite positive number, got {lam_k!r}")
    if isinstance(order, bool) or not isinstance(order, (int, float, np.floating, np.integer)) \
            or not (np.isfinite(order) and order >= 0):
        raise InputError(f"order must be a finite number ≥ 0 (0: the HKS, p: the p-th MHW), got {order!r}")
    if order == 0:
        return SUN_FACTOR / lam_k
    p = float(order)
    goal = -SUN_FACTOR + p * math.log(p) - p  # log of 10⁻⁴ p^p e^{−p}
    lo, hi = p, p + SUN_FACTOR + 10 * p + 10
    for _ in range(100):  # p log x − x falls past x = p
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if p * math.log(mid) - mid > goal else (lo, mid)
    return hi / lam_k


def signature_scales(spectrum: Spectrum, count: int = 100, *, order: int | float = 0) -> np.ndarray:
    """Sun et al.'s geometric scales for a descriptor: (count,), from :func:`finest_scale` to
    4 ln 10 / λ_2 (λ_2 the first non-zero eigenvalue, λ_K the last held; spectrum units).

    Sun et al. (2009) sample t from 4 ln 10 / λ_K to 4 ln 10 / λ_2; the MHW's own finest scale is
    where its kernel at λ_K has fallen as far, a little coarser. At the finest scales what the pairs
    leave out is about 10⁻⁴ of the kernel's peak: the diagonal's tail bound
    (:meth:`mhw.Spectrum.tail_weights`) proves the pairs meet 1e-3 there, and where they do not
    (the MHW on a few meshes) :func:`mhw.kernel_diagonal` takes more pairs or adds the rest eigen-free, so
    every value is the complete operator's to its ``accuracy``, or a warning says otherwise.
    """
    count = _count(count)
    nz = _nonzero_values(spectrum)
    lo, hi = finest_scale(float(spectrum.values[-1]), order), SUN_FACTOR / float(nz[0])
    if not lo < hi:
        raise InputError(f"the pairs span too little of the spectrum for a range of scales (finest t={lo:.4g}, "
                         f"coarsest {hi:.4g}); make the spectrum with more pairs")
    return np.geomspace(lo, hi, count)


def _check_grid(base: float, steps: int) -> None:
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise InputError(f"steps must be a positive integer (scales per factor of base), got {steps!r}")
    if isinstance(base, bool) or not isinstance(base, (int, float, np.floating, np.integer)) \
            or not (np.isfinite(base) and base > 1):
        raise InputError(f"base must be a finite number above 1, got {base!r}")


def si_hks_scales(spectrum: Spectrum, *, base: float = 2.0, steps: int = 16) -> np.ndarray:
    """The SI-HKS's scales t_0 · base^{j/steps} over :func:`signature_scales`' range: (J,).

    Bronstein and Kokkinos take base 2 and 16 steps per factor 2.
    """
    _check_grid(base, steps)
    lo, hi = signature_scales(spectrum, 2)
    return lo * base ** (np.arange(math.floor(steps * math.log(hi / lo, base)) + 1) / steps)


def multiscale_mhw(spectrum: Spectrum, scales: npt.ArrayLike | None = None, *, count: int = 100,
                   order: int | float = 1,
                   divide_by_trace: bool = True, units: str = "physical", accuracy: float = ACCURACY,
                   method: str = "auto") -> KernelResult:
    """The multi-scale MHW descriptor: ψ_t(x, x) over a geometric set of scales, ``values`` (T, n).

    :func:`mhw_signature` on ``scales`` (default :func:`signature_scales` with
    ``count`` scales), each scale divided by its trace when ``divide_by_trace`` (as Sun
    et al. scale the HKS), so that no one scale dominates a Euclidean distance.
    """
    ts = as_scales(scales, lambda: signature_scales(spectrum, count, order=order))
    return mhw_signature(spectrum, ts, order=order, divide_by_trace=divide_by_trace, units=units,
                         accuracy=accuracy, method=method)


def scale_invariant_hks(spectrum: Spectrum, scales: npt.ArrayLike | None = None, *, frequencies: int = 6,
                        base: float = 2.0,
                        steps: int = 16, accuracy: float = ACCURACY, method: str = "auto") -> KernelResult:
    """The scale-invariant HKS of Bronstein and Kokkinos (2010): ``values`` (frequencies, n), unit-free.

    (The log-difference removes any unit factor of h, so ``units`` does not apply.)

    On scales t_j = t_0 · base^{j/steps} (default: :func:`si_hks_scales`), the HKS h_j(x)
    gives d_j = log h_{j+1} − log h_j
    (a uniform scaling of the shape multiplies h by a constant and shifts j, which the
    log-difference and then the modulus of the discrete Fourier transform remove);
    the descriptor is |Σ_j d_j e^{−2πi ωj/(J−1)}| for ω = 0 … ``frequencies`` − 1.
    Given ``scales`` must be geometric. The bound propagates the HKS's:
    |Δ log h| ≤ b / (h − b), summed over j.
    """
    frequencies = _count(frequencies)
    _check_grid(base, steps)
    if scales is None:
        ts = si_hks_scales(spectrum, base=base, steps=steps)
    else:
        ts = as_scales(scales, increasing=True)
        ratio = np.diff(np.log(ts))
        if ts.size < 3 or np.ptp(ratio) > 1e-6 * ratio.mean():
            raise InputError("scale_invariant_hks needs at least 3 geometric scales (a constant ratio)")
    if ts.size - 1 < frequencies:
        raise InputError(f"{ts.size} scales give {ts.size - 1} differences, fewer than the "
                         f"{frequencies} frequencies asked; use more scales or fewer frequencies")
    hks = heat_kernel_signature(spectrum, ts, units="normalized", accuracy=accuracy, method=method)
    h, b = hks.values, hks.bound
    with np.errstate(divide="ignore", invalid="ignore"):
        log_err = np.where((h > b) & (h > 0), b / (h - b), np.inf)
        d = np.diff(np.log(np.where(h > 0, h, np.nan)), axis=0)  # (J − 1, n)
    values = np.abs(np.fft.fft(d, axis=0))[:frequencies]
    bound = np.broadcast_to((log_err[1:] + log_err[:-1]).sum(axis=0), values.shape).copy()
    return _result(hks, values, bound)


def wks_energies(spectrum: Spectrum, count: int = 100, *,
                 variance: float = WKS_VARIANCE) -> tuple[np.ndarray, float]:
    """The WKS's energies and σ from the spectrum (Aubry et al. 2011; pyFM's constants).

    With e_1 = log λ_2 and e_K = log λ_K (spectrum units), σ = ``variance`` · (e_K − e_1) / count
    and the energies are ``count`` points from e_1 + 2σ to e_K − 2σ. Returns
    ``(energies (count,), sigma)``.
    """
    count = _count(count)
    nz = _nonzero_values(spectrum)
    lo, hi = math.log(float(nz[0])), math.log(float(nz[-1]))
    sigma = float(variance) * (hi - lo) / count
    if not sigma > 0 or hi - lo <= 2 * WKS_MARGIN * sigma:
        least = int(2 * WKS_MARGIN * float(variance)) + 1
        raise InputError(f"{count} WKS energies of variance {variance} leave no room between the margins of "
                         f"{WKS_MARGIN:g} σ (σ = variance × log-range / count): ask for at least {least} "
                         "energies, a smaller variance, or give energies= and sigma=")
    return np.linspace(lo + WKS_MARGIN * sigma, hi - WKS_MARGIN * sigma, count), sigma


def wave_kernel_signature(spectrum: Spectrum, energies: npt.ArrayLike | None = None, *, count: int = 100,
                          sigma: float | None = None,
                          accuracy: float = ACCURACY, method: str = "spectral") -> KernelResult:
    """The wave kernel signature of Aubry et al. (2011): ``values`` (E, n), normalized as in the module doc.

    WKS(x, e) = Σ_k g_e(λ_k) φ_k(x)² / Σ_k g_e(λ_k) with the log-normal band
    g_e(λ) = exp(−(e − log λ)² / 2σ²) (:func:`mhw.wavelets.kernels.wave_kernel`); the energies e
    and σ default to :func:`wks_energies` (``count`` of them), and given energies
    without ``sigma`` get σ = 7 steps of their grid.

    The WKS is defined by the spectrum's K pairs (its energies come from λ_2 … λ_K), and
    ``method="spectral"`` computes exactly that, without a warning. ``bound``
    still gives how far each value can be from the complete operator's wave kernel
    diagonal: at the top energies, whose band reaches past λ_K, by the same tail bound as
    every diagonal (:meth:`mhw.Spectrum.tail_weights`). On spot.obj with K = 200 it is
    0.52 of the largest value at the top energy and 0.04 a tenth below it, where the true
    difference is 0.05 and 0.0045 (``python benchmarks/bench_signatures.py --wks``); it is at
    most 1.4 times a value over the top tenth of the energies (with the mass weighed at λ_K
    it exceeded the values there).
    ``method="auto"`` asks for the complete operator's values instead, as the other
    signatures do.
    """
    if energies is None:
        es, default_sigma = wks_energies(spectrum, count)
        sigma = default_sigma if sigma is None else sigma
    else:
        es = np.atleast_1d(np.asarray(energies, dtype=np.float64))
        if es.ndim != 1 or not es.size or not np.isfinite(es).all():
            raise InputError(f"energies must be finite numbers (log λ), one or more, got {energies!r}")
        if sigma is None:
            if es.size < 2:
                raise InputError("one energy has no grid step: give sigma")
            sigma = WKS_VARIANCE * float(np.abs(np.diff(es)).mean())
    if not (isinstance(sigma, (int, float, np.floating)) and np.isfinite(sigma) and sigma > 0):
        raise InputError(f"sigma must be a positive number, got {sigma!r}")
    return _signature(spectrum, wave_kernel(es, float(sigma)), 0.0, True, "normalized", accuracy,
                      method, warn=method != "spectral")
