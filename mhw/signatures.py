"""Per-vertex multi-scale shape signatures (paper Fig. 4; Sun et al. 2009).

The MHW signature is the diagonal ψ_t(x, x) = Σ_k λ_k e^{−λ_k t} φ_k(x)² at
several scales; the heat kernel signature (HKS) is h_t(x, x). Both depend
only on the intrinsic geometry: invariant to rigid motion and renumbering,
to uniform scale when the basis is normalized, and stable under
near-isometric bending (Theorem 4, informativeness).

**Units.** The scales t are in the basis' units, normalized (mean vertex area
1) as everywhere in mhw: the physical time is ``t · basis.area_unit`` for a
surface. The values are physical by default (``units="physical"``: the
eigenfunctions orthonormal for the mesh's own areas and the eigenvalues in
1/length², like LaPy's HKS at the physical time), so that two meshes of one
shape at different resolutions compare; ``units="normalized"`` returns them in
the basis' units. ``normalize=True`` (Sun et al.) divides each scale by its
trace and makes the values unit-free.

**Accuracy.** At small t the K pairs hold only part of θ(x, x); there the
diagonal is computed without them or a warning quotes the bound and the K
needed (:func:`mhw.apply.kernel_diagonal_bounded`). ``return_bound=True``
returns ``(values, bound)``, the bound per vertex in the same units.
"""

from __future__ import annotations

import numpy as np

from mhw.apply import ACCURACY, kernel_diagonal_bounded
from mhw.eigen import Eigenbasis
from mhw.errors import InputError
from mhw.kernels import heat, mexican_hat

__all__ = ["mhw_signature", "heat_kernel_signature", "UNITS"]

UNITS = ("physical", "normalized")


def _signature(basis: Eigenbasis, kernel, order: float, normalize: bool, units: str,
               accuracy: float, return_bound: bool, method: str):
    if units not in UNITS:
        raise InputError(f"units must be one of {', '.join(UNITS)}, got {units!r}")
    res = kernel_diagonal_bounded(basis, kernel, method=method, accuracy=accuracy)
    d, bound = np.atleast_2d(res.values), np.atleast_2d(res.bound)  # (T, n)
    if normalize:  # ∫ θ(x, x) dμ of the diagonal computed (Σ_k g(λ_k) for a complete basis)
        trace = d @ basis.mass
        d, bound = d / trace[:, None], bound / np.abs(trace)[:, None]
    elif units == "physical":  # φ² ∝ 1/area and λ^p ∝ 1/length^(2p)
        factor = 1.0 / (basis.area_unit * basis.length_unit ** (2 * order))
        d, bound = d * factor, bound * factor
    return (d, bound) if return_bound else d


def mhw_signature(basis: Eigenbasis, scales, *, order: int | float = 1, normalize: bool = False,
                  units: str = "physical", accuracy: float = ACCURACY, method: str = "auto",
                  return_bound: bool = False):
    """ψ_t(x, x) at T scales: (T, n) (Fig. 4); units, accuracy and bound in the module doc.

    ``normalize=True`` divides each scale by the trace Σ_k λ_k e^{−λ_k t}, as
    Sun et al. do for the HKS, so that every scale has unit integral.
    """
    return _signature(basis, mexican_hat(np.atleast_1d(scales), order), float(order), normalize,
                      units, accuracy, return_bound, method)


def heat_kernel_signature(basis: Eigenbasis, scales, *, normalize: bool = False,
                          units: str = "physical", accuracy: float = ACCURACY, method: str = "auto",
                          return_bound: bool = False):
    """The heat kernel signature h_t(x, x) at T scales: (T, n); options as in the module doc."""
    return _signature(basis, heat(np.atleast_1d(scales)), 0.0, normalize, units, accuracy,
                      return_bound, method)
