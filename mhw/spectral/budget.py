"""What an eigen-solve will cost, known before it starts (memory and time), and the refusal.

:func:`estimate_eigenbasis` predicts the peak memory of all processes together and the wall time
of ``mhw.spectrum(mesh, k)`` from n, K, the storage type and the number of slicing workers,
without factorizing anything; :func:`mhw.spectrum` asks it first and, when the estimate exceeds
the memory available (or ``MHW_MEMORY_LIMIT``), raises :class:`MemoryBudgetError` before any large
allocation, with the estimate and the ways out (eigen-free, float32, fewer pairs, one worker, a
cluster through ``mhw batch``). :func:`polynomial_seconds` is the same for a Chebyshev recurrence.

The model counts the copies the solver holds (:mod:`mhw.spectral.slices`): per slicing worker,
one factorization of A − σI (:mod:`mhw.spectral.factor`), its Lanczos vectors
(:data:`LANCZOS_VECTORS_PER_PAIR` per pair of a slice, plus 16) and its copies of the sparse
matrix; in the main process, the operator, the returned (n, K + 8) vectors in their dtype and one
slot of a slice's vectors per worker. It counts every part at once, which overstates the peak (a
worker frees its factor before it fills its slot). Factor sizes and speeds are power laws in n
fitted at :data:`FIT_AT` vertices, one thread per worker; the wall time divides the work by
1 + :data:`WORKER_SPEEDUP` per extra worker. The estimate is a planning figure, not a bound, and
errs on the large side; ``python benchmarks/bench_large.py`` prints it beside the measurement.

A solve longer than two seconds shows a progress bar (``MHW_PROGRESS=0`` turns it off; where
stderr is not a terminal, a line every 15 s), and one estimated above :data:`SPEAK_SECONDS` first
says so on the ``mhw.progress`` log ("computing 2,000 eigenpairs of 25,000 vertices: about 2 min,
1.2 GB"). The pipelines use the estimate to go eigen-free by themselves
(:func:`mhw.apps.pipeline.spectrum_for`).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TextIO

import numpy as np
import numpy.typing as npt

from mhw._sizes import parse_size
from mhw.errors import MhwError, remedy
from mhw.spectral.factor import backend
from mhw.spectral.slices import OVERLAP, slice_pairs
from mhw.spectral.workers import slice_workers

__all__ = ["SolveEstimate", "MemoryBudgetError", "estimate_eigenbasis", "estimate_task", "polynomial_seconds",

           "available_memory",
           "check_fits",
           "speaks", "progress_lines", "SPEAK_SECONDS"]

#: Progress of long work (the estimate of a long solve, then its progress where no bar is
#: drawn) goes to this logger at INFO; the CLI shows it (:func:`progress_lines`).
progress_log = logging.getLogger("mhw.progress")
#: A solve predicted to take longer than this says so (an estimate line, then a bar or lines).
SPEAK_SECONDS = 5.0

#: Bytes of one factorization per vertex at FIT_AT vertices, and their growth with n (PARDISO's LDLᵀ,
#: SuperLU's L and U), fitted to ``python benchmarks/bench_large.py``.
FACTOR_BYTES = {"pardiso": (680.0, 0.068), "superlu": (1090.0, 0.2)}
#: Seconds at FIT_AT vertices (one thread), and their growth with n: the symbolic analysis
#: (PARDISO does it once per worker; SuperLU has none apart), a numerical factorization
#: (SuperLU's whole one), and one solve (PARDISO with 1×1 pivots); fitted to
#: ``python benchmarks/bench_large.py --blocks``.
ANALYSIS_SECONDS = {"pardiso": (1.3, 1.04), "superlu": (0.0, 1.0)}
FACTOR_SECONDS = {"pardiso": (0.37, 1.0), "superlu": (2.7, 1.41)}
SOLVE_SECONDS = {"pardiso": (0.0325, 1.05), "superlu": (0.052, 1.22)}
FIT_AT = 199_878
#: Lanczos solves per pair found: 2.0 + SOLVES_PER_SLICE / pairs per slice, and the time around
#: them (orthogonalization, the Ritz vectors) as a fraction of the solves'
#: (``python benchmarks/eigen_routes.py`` counts both).
SOLVES_PER_PAIR, SOLVES_PER_SLICE = 2.0, 20.0
OVERHEAD = 0.3
#: Lanczos vectors a slice keeps per pair it is asked for, plus 16.
LANCZOS_VECTORS_PER_PAIR = 2.3
#: The wall-time speed-up of each worker beyond the first, less than 1 because the solves share
#: the memory bus (``python benchmarks/bench_slicing.py`` measures one solve alone and beside another).
WORKER_SPEEDUP = 0.55
#: What the solver may use of the memory available: the rest is the user's.
MEMORY_SHARE = 0.85


class MemoryBudgetError(MhwError, MemoryError):
    """An eigen-solve that would not fit in the memory available; the message has the ways out."""


@dataclass(frozen=True)
class SolveEstimate:
    """The predicted cost of an eigen-solve (:func:`estimate_eigenbasis`).

    ``peak_bytes`` is all processes together, ``main_bytes`` and ``worker_bytes`` its
    parts, ``seconds`` the wall time; ``fill`` the bytes of one factorization.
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

    def summary(self) -> str:
        """``"2,000 eigenpairs of 25,000 vertices: about 2 min, 1.2 GB"``: what a user reads first."""
        return (f"{self.k:,} eigenpairs of {self.n:,} vertices: about {_duration(self.seconds)}, "
                f"{_bytes(self.peak_bytes)}")

    def __str__(self) -> str:
        return (f"about {_bytes(self.peak_bytes)} (all processes) and {_duration(self.seconds)} "
                f"for K={self.k} on n={self.n:,} vertices ({self.dtype}, {self.workers} "
                f"worker{'s' if self.workers != 1 else ''})")


def speaks(estimate: SolveEstimate) -> bool:
    """Whether a solve is long enough to say so: its estimate is above :data:`SPEAK_SECONDS`."""
    return estimate.seconds > SPEAK_SECONDS


class _StderrHandler(logging.StreamHandler):
    """Lines on whatever ``sys.stderr`` is when they are written."""

    @property
    def stream(self) -> TextIO:
        return sys.stderr

    @stream.setter
    def stream(self, value: object) -> None:
        pass


@contextlib.contextmanager
def progress_lines() -> Iterator[None]:
    """Within it, the ``mhw.progress`` lines show on stderr as ``mhw: ...`` (the CLI's commands)."""
    handler = _StderrHandler()
    handler.setFormatter(logging.Formatter("mhw: %(message)s"))
    level, propagate = progress_log.level, progress_log.propagate
    progress_log.addHandler(handler)
    progress_log.setLevel(logging.INFO)
    progress_log.propagate = False  # not twice under -v
    try:
        yield
    finally:
        progress_log.removeHandler(handler)
        progress_log.setLevel(level)
        progress_log.propagate = propagate


def _bytes(n: float) -> str:
    """``"2.4 GB"``, or ``"85 MB"`` below 1 GB (where one decimal of GB says nothing)."""
    return f"{n / 1e9:.1f} GB" if n >= 1e9 else f"{n / 1e6:.0f} MB"


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} min"


def available_memory() -> float | None:
    """Bytes the system can give without swapping (``MemAvailable``), or None if not known.

    ``MHW_MEMORY_LIMIT`` (bytes, or with a suffix K/M/G) overrides it: a job's own limit.
    """
    env = os.environ.get("MHW_MEMORY_LIMIT")
    if env:
        return parse_size(env, "MHW_MEMORY_LIMIT", error=MhwError)
    try:
        import psutil

        return float(psutil.virtual_memory().available)
    except Exception:  # psutil cannot read this system: no estimate of what is free
        return None


def _law(table: dict, backend: str, n: int) -> float:
    base, exponent = table[backend]
    return base * (max(n, 1) / FIT_AT) ** exponent


def estimate_eigenbasis(n: int, k: int, *, dtype: npt.DTypeLike = np.float64, workers: int | None = None,
                        nnz: int | None = None, pairs: int | None = None) -> SolveEstimate:
    """The memory and time ``mhw.spectrum`` will take for ``k`` pairs of an n-vertex mesh.

    ``workers`` defaults to what slicing would use (:func:`mhw.spectral.workers.slice_workers`),
    ``nnz`` (the operator's entries) to 7n, ``pairs`` (per slice) to :func:`mhw.spectral.slices.slice_pairs`.
    Small problems (dense, or a single ARPACK solve) are estimated the same way, which
    overstates them a little.
    """

    n, k = int(n), int(min(k, n))
    workers = slice_workers(n) if workers is None else max(1, int(workers))
    ks = int(min(slice_pairs(n, dtype) if pairs is None else pairs, max(2, n // 4)))
    nnz = 7 * n if nnz is None else int(nnz)
    itemsize = np.dtype(dtype).itemsize
    using = backend()
    factor = _law(FACTOR_BYTES, using, n) * n
    matrices = 3 * nnz * 12
    worker: float = factor + (LANCZOS_VECTORS_PER_PAIR * ks + 16) * n * 8 + matrices
    main: float = matrices + n * (k + 8) * itemsize + workers * ks * n * itemsize
    if workers == 1:  # the slices run in this process: it holds both parts, and a slice in float64
        main, worker = main + worker + ks * n * 8, 0.0
    slices = math.ceil((k + 3) / ((1 - OVERLAP) * ks)) + 1  # and the proving count
    solves = (SOLVES_PER_PAIR + SOLVES_PER_SLICE / ks) * k * (1 + OVERLAP)
    work = (workers * _law(ANALYSIS_SECONDS, using, n) + slices * _law(FACTOR_SECONDS, using, n)
            + (1 + OVERHEAD) * solves * _law(SOLVE_SECONDS, using, n))
    seconds = work / (1 + WORKER_SPEEDUP * (workers - 1))
    return SolveEstimate(n=n, k=k, dtype=np.dtype(dtype).name, workers=workers, slice_pairs=ks, fill=factor,
                         main_bytes=float(main), worker_bytes=float(worker), seconds=float(seconds),
                         available_bytes=available_memory())


#: Seconds per stored entry of the operator per column, and per entry of a scale's sum, in one
#: step of a Chebyshev recurrence (one sparse product; one block product per 8 steps), fitted to
#: what ``python benchmarks/bench_transforms.py`` prints.
SPARSE_SECONDS = 2.0e-9
SUM_SECONDS = 0.4e-9


def polynomial_seconds(nnz: int, columns: int, degree: int, scales: int, n: int) -> float:
    """The time of a Chebyshev recurrence of ``degree`` steps on ``columns`` columns of n values,
    summed into ``scales`` series (the eigen-free routes of :mod:`mhw.wavelets.chebyshev`)."""
    return float(degree) * (nnz * columns * SPARSE_SECONDS + scales * n * columns * SUM_SECONDS)


#: What a Python process running a mesh task holds besides its arrays (the interpreter, numpy,
#: scipy, libigl and the mesh).
PROCESS_BYTES = 200e6


def estimate_task(n: int, k: int | None, scales: int = 5, *, dtype: npt.DTypeLike = np.float64) -> float:
    """Bytes one mesh task of a batch needs at most (:mod:`mhw.batch`): the eigen-solve of ``k`` pairs
    in one process (:func:`estimate_eigenbasis` with one worker; none for k = 0, eigen-free), and a
    multi-scale transform of the coordinates, (T + 2) · 3 arrays of n floats, twice."""
    solve = estimate_eigenbasis(n, k, dtype=dtype, workers=1).peak_bytes if k else 0.0
    return float(solve + 8 * n * 3 * (scales + 2) * 2 + PROCESS_BYTES)


def check_fits(estimate: SolveEstimate) -> None:
    """Raise :class:`MemoryBudgetError` (the estimate and the ways out) unless it fits."""
    if estimate.fits or estimate.available_bytes is None:
        return
    ways = [remedy("eigen_free")]
    smaller = [k for k in (estimate.k // 2, estimate.k // 4, estimate.k // 8, 20) if 1 <= k < estimate.k
               and estimate_eigenbasis(estimate.n, k, dtype=estimate.dtype, workers=estimate.workers).fits]
    if smaller:
        ways.append(remedy("fewer_pairs", smaller[0]))
    if estimate.dtype == "float64":
        ways.insert(1, f"{remedy('float32')} (half the memory of the returned vectors)")
    if estimate.workers > 1 and estimate_eigenbasis(estimate.n, estimate.k, dtype=estimate.dtype,
                                                    workers=1).fits:
        ways.append(f"{remedy('workers_1')} (slices one after another: less memory, more time)")
    ways.append(remedy("cluster"))
    raise MemoryBudgetError(
        f"this eigen-solve needs {estimate} but {_bytes(estimate.available_bytes)} is available "
        f"(MHW_MEMORY_LIMIT overrides it). Ways out: " + "; ".join(ways) + ".")
