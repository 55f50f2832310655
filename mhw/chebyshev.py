"""Eigen-free kernels by Chebyshev polynomials of the sparse operator (Hammond et al. 2011).

The polynomial machinery and its bounds live in :mod:`mhw.apply`, the one place where a
kernel is applied: ``mhw.apply_kernel(operator, f, kernel)`` is the eigen-free route and
``mhw.apply_kernel(basis, f, kernel)`` the hybrid one. This module keeps the names of
mhw 0.1 as thin aliases that warn, and the Gershgorin bound of λ_max.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mhw.apply import apply_kernel as _apply_kernel
from mhw.eigen import Eigenbasis
from mhw.errors import warn
from mhw.kernels import Kernel
from mhw.operator import LaplaceBeltrami, one_norm

__all__ = ["ChebyshevResult", "lambda_max_bound", "apply_kernel", "hybrid_convolve"]


@dataclass(frozen=True)
class ChebyshevResult:
    """g(L) f with its error bound (the result type of mhw 0.1's two functions below)."""

    values: np.ndarray
    error_bound: np.ndarray
    degree: np.ndarray


def lambda_max_bound(op: LaplaceBeltrami) -> float:
    """An upper bound of the largest eigenvalue: ‖A‖₁ of the symmetric form (Gershgorin)."""
    return one_norm(op.symmetric())


def _old(name: str) -> None:
    warn(f"mhw.chebyshev.{name} is mhw.apply_kernel now (f before the kernel); the old name goes "
         "in the next release", DeprecationWarning)


def apply_kernel(op: LaplaceBeltrami, kernel: Kernel, f, *, tol: float = 1e-8) -> ChebyshevResult:
    """Deprecated: ``mhw.apply_kernel(op, f, kernel, accuracy=tol)`` (eigen-free)."""
    _old("apply_kernel")
    res = _apply_kernel(op, f, kernel, method="chebyshev", accuracy=tol, warn_if_inaccurate=False)
    return ChebyshevResult(res.values, _worst_channel(res.bound, f), res.degree)


def hybrid_convolve(basis: Eigenbasis, op: LaplaceBeltrami, kernel: Kernel, f, *,
                    tol: float = 1e-8) -> ChebyshevResult:
    """Deprecated: ``mhw.apply_kernel(basis, f, kernel, accuracy=tol)`` (low band from the basis)."""
    _old("hybrid_convolve")
    if basis.operator is None:
        basis = replace(basis, operator=op)
    res = _apply_kernel(basis, f, kernel, method="auto", accuracy=tol, warn_if_inaccurate=False)
    return ChebyshevResult(res.values, _worst_channel(res.bound, f), res.degree)


def _worst_channel(bound: np.ndarray, f) -> np.ndarray:
    """mhw 0.1 reported one bound per scale: the largest over the channels of f."""
    b = np.asarray(bound)
    return b.max(axis=-1) if np.ndim(f) == 2 else b
