"""Kernels and wavelets on a spectrum: Table 1's kernels, the one way they are applied, the transforms.

Holds ``kernels`` (the heat kernel, the MHW of any order, the biharmonic one, DWT bands, the wave
kernel: functions g(λ) of one or many scales, Eqs. 10–12), ``apply`` (:func:`apply_kernel`, the one
way a kernel is applied to a signal, and :class:`KernelResult`, every result with its proven bound),
``diagonal`` (:func:`kernel_diagonal`, θ(x, x) with a bound per vertex), ``bounds`` (the suprema and
norms a bound is made of, the one accuracy warning, :func:`required_k`), ``chebyshev`` (the
eigen-free side: the Chebyshev fits and the recurrences of the operator), ``routes`` (the choice
among the pairs, the hybrid and more pairs, and its budgets), ``transforms`` (kernel rows, the CWT
and DWT and their inverses, Eqs. 19–25) and ``chunked`` (transforms written into Zarr a group of
scales at a time).

May import: numpy, scipy, mhw.errors, mhw.mesh, mhw.spectral.
"""

from mhw.wavelets.apply import METHODS, KernelResult, apply_kernel
from mhw.wavelets.bounds import ACCURACY, required_k
from mhw.wavelets.diagonal import kernel_diagonal
from mhw.wavelets.kernels import (
    Kernel,
    biharmonic,
    dwt_band,
    heat,
    laplace_beltrami_kernel,
    mexican_hat,
    spectral_kernel,
    stack,
    wave_kernel,
)
from mhw.wavelets.transforms import (
    CWTResult,
    DWTResult,
    cwt,
    cwt_scales,
    dwt,
    dwt_of,
    geometric_scales,
    icwt,
    icwt_error,
    idwt,
    kernel_matrix,
    kernel_rows,
    truncation_bound,
    truncation_curve,
)

__all__ = ["ACCURACY", "METHODS", "KernelResult", "apply_kernel", "kernel_diagonal", "required_k", "Kernel",
           "biharmonic", "dwt_band", "heat", "laplace_beltrami_kernel", "mexican_hat", "spectral_kernel", "stack",
           "wave_kernel", "CWTResult", "DWTResult", "cwt", "cwt_scales", "dwt", "dwt_of",
           "geometric_scales", "icwt", "icwt_error", "idwt", "kernel_matrix", "kernel_rows", "truncation_bound",
           "truncation_curve"]
