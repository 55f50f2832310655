"""The spectral side: the Laplace–Beltrami operator and its eigenpairs (Eq. 3), as one :class:`Spectrum`.

Holds ``operator`` (the cotangent, intrinsic-Delaunay, robust or polyline operator ``(S, M)``),
``harmonics`` (:class:`Spectrum`, made by :func:`spectrum`: the operator with its first K pairs,
K = 0 eigen-free, computed lazily and never changed once made), ``accuracy`` (how far the pairs
can be trusted and what they leave out: residuals, error angles and values, tail weights, λ_K),
``eigen`` (the eigen-solvers: dense LAPACK, one ARPACK solve, and the choice among them and
spectrum slicing, one component at a time), ``slices`` (spectrum slicing: the slices' placement
and their stitching), ``lanczos`` (one slice: semi-orthogonal shift-invert Lanczos, its
reorthogonalization and Rayleigh–Ritz), ``workers`` (the worker processes a round of slices runs
in, their shared-memory slots and their bounded shutdown), ``inertia`` (the proof of completeness
by Sylvester's inertia counts, and the pairs a solve missed found again), ``factor`` (the sparse
LDLᵀ factorizations), ``cache`` (the on-disk spectral cache) and ``budget`` (what a solve or a
recurrence will cost, known before it starts).

May import: numpy, scipy, libigl, mhw.errors, mhw._files, mhw._cores, mhw._periodic, mhw._stop,
mhw.mesh.
"""

from mhw.spectral.budget import MemoryBudgetError, SolveEstimate, estimate_eigenbasis
from mhw.spectral.cache import SpectralCache, default_cache_dir
from mhw.spectral.eigen import eigenvalue_count, solve_eigenproblem
from mhw.spectral.harmonics import Spectrum, constant_part, mass_norm, spectrum
from mhw.spectral.operator import LAPLACIANS, LaplaceBeltrami, laplace_beltrami

__all__ = ["Spectrum", "spectrum", "LaplaceBeltrami", "laplace_beltrami", "LAPLACIANS", "SpectralCache",
           "default_cache_dir", "eigenvalue_count", "solve_eigenproblem", "constant_part", "mass_norm",
           "MemoryBudgetError", "SolveEstimate", "estimate_eigenbasis"]
