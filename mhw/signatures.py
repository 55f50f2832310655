"""Per-vertex multi-scale shape signatures (paper Fig. 4; Sun et al. 2009).

The MHW signature is the diagonal ψ_t(x, x) = Σ_k λ_k e^{−λ_k t} φ_k(x)² at
several scales; the heat kernel signature (HKS) is h_t(x, x). Both depend
only on the intrinsic geometry: invariant to rigid motion and renumbering,
to uniform scale when the basis is normalized, and stable under
near-isometric bending (Theorem 4, informativeness).
"""

from __future__ import annotations

import numpy as np

from mhw.eigen import Eigenbasis
from mhw.kernels import heat, mexican_hat
from mhw.transforms import kernel_diagonal

__all__ = ["mhw_signature", "heat_kernel_signature"]


def _signature(basis: Eigenbasis, kernel, normalize: bool) -> np.ndarray:
    d = kernel_diagonal(basis, kernel)  # (T, n)
    if normalize:
        trace = kernel(basis.values).sum(axis=1)  # Σ_k g(λ_k) = ∫ θ(x, x) dμ
        d = d / trace[:, None]
    return d


def mhw_signature(basis: Eigenbasis, scales, *, order: int | float = 1,
                  normalize: bool = False) -> np.ndarray:
    """ψ_t(x, x) at T scales: (T, n) (Fig. 4).

    ``normalize=True`` divides each scale by the trace Σ_k λ_k e^{−λ_k t}, as
    Sun et al. do for the HKS, so that every scale has unit integral.
    """
    return _signature(basis, mexican_hat(np.atleast_1d(scales), order), normalize)


def heat_kernel_signature(basis: Eigenbasis, scales, *, normalize: bool = False) -> np.ndarray:
    """The heat kernel signature h_t(x, x) at T scales: (T, n); ``normalize`` as above."""
    return _signature(basis, heat(np.atleast_1d(scales)), normalize)
