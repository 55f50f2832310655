"""What an eigen-solve will cost, known before it starts (memory and time), and the refusal.

:func:`estimate_eigenbasis` predicts the peak memory of all processes together and the
wall time of ``mhw.eigenbasis(mesh, k)`` from n, K, the storage type and the number of
slicing workers, without factorizing anything; :func:`eigenbasis` asks it first and,
when the estimate exceeds the memory available, raises :class:`MemoryBudgetError` with
the estimate and the ways out, before any large allocation, instead of being killed by
the kernel's out-of-memory handler halfway through.

The model counts the copies the solver really holds (see :mod:`mhw.slicing`):

- per slicing worker: one sparse LU of A − σI (SuperLU keeps L and U, each with
  ``fill(n)`` entries of 8-byte values and 4-byte indices), its Lanczos vectors
  (``LANCZOS_VECTORS_PER_PAIR`` per pair of a slice, plus 40) and the slice's Ritz vectors;
- in the main process: the operator, the returned (n, K) vectors in their dtype, the
  float64 columns of the slot each worker sends its vectors back through, and one slice of
  float64 vectors being stitched.

The fill and the speeds are power laws fitted to the factorizations of nefertiti
subdivided once and twice (199,878 and 799,506 vertices) on the reference machine (2
cores): ``python benchmarks/bench_large.py`` prints the estimate beside the measurement.
The estimate is a planning figure, not a bound; it errs on the large side.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from mhw.errors import MhwError

__all__ = ["SolveEstimate", "MemoryBudgetError", "estimate_eigenbasis", "available_memory", "check_fits"]

#: nnz(L) of SuperLU's LU of A − σI (MMD on AᵀA + A): 45.3 per vertex at 199,878 vertices,
#: times (n / 199,878)^0.2 (60.1 per vertex at 799,506).
FILL_PER_VERTEX = 45.3
FILL_EXPONENT = 0.2
FILL_AT = 199_878
#: Seconds of one factorization and of one solve at FILL_AT vertices, and their growth with n.
FACTOR_SECONDS, FACTOR_EXPONENT = 2.7, 1.41
SOLVE_SECONDS, SOLVE_EXPONENT = 0.052, 1.22
#: Lanczos solves per pair found (measured: 2.2 to 2.5).
SOLVES_PER_PAIR = 2.5
#: Lanczos vectors a slice keeps per pair it is asked for (its steps), plus 40.
LANCZOS_VECTORS_PER_PAIR = 2.5
#: What the solver may use of the memory available: the rest is the user's.
MEMORY_SHARE = 0.85


class MemoryBudgetError(MhwError, MemoryError):
    """An eigen-solve that would not fit in the memory available; the message has the ways out."""


@dataclass(frozen=True)
class SolveEstimate:
    """The predicted cost of an eigen-solve (:func:`estimate_eigenbasis`).

    ``peak_bytes`` is all processes together, ``main_bytes`` and ``worker_bytes`` its
    parts, ``seconds`` the wall time; ``fill`` the entries of one factor.
    """

    n: int
    k: int
    dtype: str
    workers: int
    slice_pairs: int
    fill: float
    main_bytes: float
    worker_bytes: float
    seconds: float
    available_bytes: float | None = None

    @property
    def peak_bytes(self) -> float:
        return self.main_bytes + self.workers * self.worker_bytes

    @property
    def fits(self) -> bool:
        return self.available_bytes is None or self.peak_bytes <= MEMORY_SHARE * self.available_bytes

    def __str__(self) -> str:
        return (f"about {self.peak_bytes / 1e9:.1f} GB (all processes) and {_duration(self.seconds)} "
                f"for K={self.k} on n={self.n:,} vertices ({self.dtype}, {self.workers} "
                f"worker{'s' if self.workers != 1 else ''})")


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} min"


def available_memory() -> float | None:
    """Bytes the system can give without swapping (``MemAvailable``), or None if not known.

    ``MHW_MEMORY_LIMIT`` (bytes, or with a suffix K/M/G) overrides it: a job's own limit.
    """
    env = os.environ.get("MHW_MEMORY_LIMIT")
    if env:
        return _parse_bytes(env)
    try:
        import psutil

        return float(psutil.virtual_memory().available)
    except Exception:  # psutil cannot read this system: no estimate of what is free
        return None


def _parse_bytes(text: str) -> float:
    units = {"K": 1e3, "M": 1e6, "G": 1e9, "T": 1e12}
    t = text.strip().upper().rstrip("B")
    try:
        if t and t[-1] in units:
            return float(t[:-1]) * units[t[-1]]
        return float(t)
    except ValueError:
        raise MhwError(f"MHW_MEMORY_LIMIT must be a number of bytes such as 8G, got {text!r}") from None


def fill(n: int) -> float:
    """Predicted entries of L (and of U) in SuperLU's factorization of an n-vertex surface."""
    return FILL_PER_VERTEX * n * (max(n, 1) / FILL_AT) ** FILL_EXPONENT


def estimate_eigenbasis(n: int, k: int, *, dtype=np.float64, workers: int | None = None,
                        nnz: int | None = None, slice_pairs: int | None = None) -> SolveEstimate:
    """The memory and time ``mhw.eigenbasis`` will take for ``k`` pairs of an n-vertex mesh.

    ``workers`` defaults to what slicing would use (:func:`mhw.slicing.slice_workers`),
    ``nnz`` (the operator's entries) to 7n, ``slice_pairs`` to :data:`mhw.slicing.KS`.
    Small problems (dense, or a single ARPACK solve) are estimated the same way, which
    overstates them a little.
    """
    from mhw.slicing import KS, OVERLAP, slice_workers

    n, k = int(n), int(min(k, n))
    workers = slice_workers(n) if workers is None else max(1, int(workers))
    ks = int(min(KS if slice_pairs is None else slice_pairs, max(2, n // 4)))
    nnz = 7 * n if nnz is None else int(nnz)
    itemsize = np.dtype(dtype).itemsize
    lu = fill(n)
    lu_bytes = 2 * lu * 12 + 16 * n  # L and U: values and row indices, plus column pointers
    lanczos = (LANCZOS_VECTORS_PER_PAIR * ks + 41) * n * 8
    worker = lu_bytes + lanczos + 2 * ks * n * 8 + 3 * nnz * 12
    main = 3 * nnz * 12 + n * k * itemsize + workers * ks * n * 8 + ks * n * 8 + 40 * n * 8
    if workers == 1:  # the slices run in this process: its peak is one slice's plus the result
        main, worker, workers = main + worker, 0.0, 1
    slices = math.ceil((k + 3) / ((1 - OVERLAP) * ks)) + 1  # and the proving count
    scale = max(n, 1) / FILL_AT
    factor_s = FACTOR_SECONDS * scale**FACTOR_EXPONENT
    solve_s = SOLVE_SECONDS * scale**SOLVE_EXPONENT
    seconds = (slices * factor_s + SOLVES_PER_PAIR * k * (1 + OVERLAP) * solve_s) / max(workers, 1)
    return SolveEstimate(n=n, k=k, dtype=np.dtype(dtype).name, workers=workers, slice_pairs=ks, fill=lu,
                         main_bytes=float(main), worker_bytes=float(worker), seconds=float(seconds),
                         available_bytes=available_memory())


def check_fits(estimate: SolveEstimate) -> None:
    """Raise :class:`MemoryBudgetError` (the estimate and the ways out) unless it fits."""
    if estimate.fits:
        return
    ways = ["analyse without an eigenbasis: mhw.analyze, mhw.cwt, mhw.dwt, mhw.detect_features and "
            "mhw.mean_curvature accept the operator (mhw.laplace_beltrami(mesh)) and are eigen-free"]
    smaller = [k for k in (estimate.k // 2, estimate.k // 4, estimate.k // 8, 20) if 1 <= k < estimate.k
               and estimate_eigenbasis(estimate.n, k, dtype=estimate.dtype, workers=estimate.workers).fits]
    if smaller:
        ways.append(f"fewer pairs (k={smaller[0]} fits)")
    if estimate.dtype == "float64":
        ways.insert(1, "dtype='float32' (half the memory of the returned vectors)")
    if estimate.workers > 1 and estimate_eigenbasis(estimate.n, estimate.k, dtype=estimate.dtype,
                                                    workers=1).fits:
        ways.append("MHW_WORKERS=1 (slices one after another: less memory, more time)")
    ways.append("a bigger machine, for instance through `mhw batch --scheduler ADDRESS` on a cluster")
    raise MemoryBudgetError(
        f"this eigen-solve needs {estimate} but {estimate.available_bytes / 1e9:.1f} GB is available "
        f"(MHW_MEMORY_LIMIT overrides it). Ways out: " + "; ".join(ways) + ".")
