"""Where the slices of a round run: forked worker processes with shared-memory slots, or another runner.

From :data:`PARALLEL_MIN_N` vertices on, the slices of a round run at once in forked worker
processes (:func:`slice_workers`; ``MHW_WORKERS=1`` keeps them in this one). The workers write
their vectors into shared-memory slots, which the parent stitches straight into the result in its
dtype (no second copy); a worker frees its factor's numerical part (keeping the analysis for the
next shift) before it forms the Ritz vectors, and the parent gives a slot's pages back
(``madvise(MADV_REMOVE)``) once it has copied them, so the factors, the Krylov bases and the slots
are never held at once (:mod:`mhw.spectral.budget` counts these copies). The workers ignore
Ctrl-C, die with the parent however it dies, and are ended within a bounded time when the solve
ends or is interrupted (:mod:`mhw._stop`, :meth:`ForkedSlices.close`).

A runner is what :func:`mhw.spectral.slices.sliced_pairs` sends its slices to:
:class:`ForkedSlices`, or whatever :func:`slices_on` installs (``mhw.batch.worker`` sends a
large mesh's slices to the Dask cluster its own task runs on).
"""

from __future__ import annotations

import contextlib
import contextvars
import mmap
import os
import warnings
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from mhw import _stop
from mhw._cores import available_cores, requested_count
from mhw.spectral.inertia import inertia_below
from mhw.spectral.lanczos import one_blas_thread, solve_slice

if TYPE_CHECKING:
    from concurrent.futures import Future

_A = TypeVar("_A")
_R = TypeVar("_R")

__all__ = ["slice_workers", "blas_threads", "ForkedSlices", "SliceRunner", "slices_on", "runner_factory"]

#: From this many vertices on the slices of a round run in parallel worker processes.
PARALLEL_MIN_N = 20000


def slice_workers(n: int) -> int:
    """How many slices run at once: ``MHW_WORKERS``, else the cores for n >= PARALLEL_MIN_N.

    Worker processes are forked (POSIX only), so the matrix is not re-imported;
    where fork is unavailable, and inside a daemonic worker process (a Dask worker),
    the slices run one after the other in this process.
    """
    import multiprocessing as mp

    if mp.current_process().daemon:
        # a daemonic process (a Dask or multiprocessing worker) may not have children:
        # the slices run one after the other in it
        return 1
    wanted = requested_count("MHW_WORKERS")
    if wanted is None:
        wanted = 2 if n >= PARALLEL_MIN_N else 1
    if "fork" not in mp.get_all_start_methods():
        return 1
    return int(max(1, min(wanted, available_cores())))


def blas_threads(n: int) -> contextlib.AbstractContextManager:
    """The BLAS threads of a sparse eigen-solve on n vertices, as a context: one below
    :data:`PARALLEL_MIN_N` (all its products are small: see
    :func:`mhw.spectral.lanczos.one_blas_thread`), BLAS's own choice from there on (the parent's
    Gram matrix and Ritz products of many slices, while the workers run one thread each)."""
    return one_blas_thread() if n < PARALLEL_MIN_N else contextlib.nullcontext()


#: A worker process's state, inherited from the parent when the pool forks it
#: (:func:`_init_worker`): the matrix, and the shared buffer the slices' vectors come back in.
_WORKER: dict = {}


def _init_worker(a: sp.csc_matrix, buffer: mmap.mmap, slot_cols: int, dtype: npt.DTypeLike = np.float64,
                 parent: int | None = None) -> None:
    """Keep the parent's matrix and buffer, and limit BLAS to one thread for the worker's life
    (the workers share the cores). The worker dies with ``parent`` however it dies and ignores the
    stop signals, which its parent answers by ending it (:mod:`mhw._stop`)."""
    from threadpoolctl import threadpool_limits

    if parent is not None:
        _stop.tie_to_parent(parent)
        _stop.ignore_in_worker()

    _WORKER.update(a=a, buffer=buffer, slot_cols=slot_cols, dtype=np.dtype(dtype), blas=threadpool_limits(1))


def _slot(buffer: mmap.mmap, n: int, slot: int, slot_cols: int, cols: int,
          dtype: npt.DTypeLike = np.float64) -> np.ndarray:
    """The (n, cols) view of slot ``slot`` of the shared buffer (slots of n × slot_cols of dtype)."""
    size = np.dtype(dtype).itemsize
    return np.ndarray((n, cols), dtype=dtype, buffer=buffer, offset=slot * n * slot_cols * size, order="F")


def _slice_task(args: tuple) -> tuple:
    """One slice in a worker process (:func:`_init_worker`).

    The vectors go back through the worker's slot of the shared buffer, not pickled through a
    pipe (tens of megabytes a slice); a slice larger than a slot sends them pickled.
    """
    sigma, ks, slot = args
    a = _WORKER["a"]
    n, slot_cols = a.shape[0], _WORKER["slot_cols"]

    def into_slot(cols: int) -> np.ndarray:  # the vectors are formed in the slot itself
        if cols > slot_cols:
            return np.empty((n, cols), order="F", dtype=_WORKER["dtype"])  # too large for a slot: pickled
        return _slot(_WORKER["buffer"], n, slot, slot_cols, cols, _WORKER["dtype"])

    try:
        w, v, below = solve_slice(a, sigma, ks, out=into_slot)
    except Exception as exc:  # sent back as text: an exception may not survive pickling
        return "error", f"{type(exc).__name__}: {exc}"
    return "ok", (w, None if v.shape[1] <= slot_cols else v, below)


def _count_task(cut: float) -> int | None:
    """An inertia count in a worker process (:func:`_init_worker`)."""
    return inertia_below(_WORKER["a"], cut)


class ForkedSlices:
    """Slices in forked worker processes; their vectors come back through a shared buffer.

    The runner interface of :func:`mhw.spectral.slices.sliced_pairs` (another is
    ``mhw.batch.worker``'s, which runs slices as Dask tasks): ``workers``,
    ``slice(sigma, size, slot)`` and ``count(cut)`` return futures, ``gather(futures)`` their
    results, ``unpack`` a slice's result as (values, vectors, below), ``release(slot)`` once
    nothing reads a slot's vectors any more, and ``close()``.
    """

    def __init__(self, a: sp.csc_matrix, workers: int, ks: int, dtype: npt.DTypeLike = np.float64) -> None:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        self.workers, self.n, self.ks, self.dtype = workers, a.shape[0], ks, np.dtype(dtype)
        # anonymous, shared with the forked workers; in the dtype of the result, which the
        # workers write their vectors in (float32 slots are half the memory)
        self.buffer: mmap.mmap | None = mmap.mmap(-1, workers * self.n * ks * self.dtype.itemsize)
        self.pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("fork"), initializer=_init_worker,
                                        initargs=(a, self.buffer, ks, self.dtype, os.getpid()))
        self._abandoned = False
        _stop.track_processes(self, self._pids)

    def _pids(self) -> list[int]:
        return [p.pid for p in self._processes()]

    def _processes(self) -> list:
        return list((getattr(self.pool, "_processes", None) or {}).values())

    def _submit(self, task: Callable[[_A], _R], arg: _A) -> Future[_R]:
        # the workers are forked by the first submit: with the stop signals blocked until they
        # ignore them, and tied to this process (_init_worker)
        with warnings.catch_warnings(), _stop.signals_blocked():
            # Python >= 3.12 warns about fork() in a process with threads (here BLAS's own);
            # the workers only run numpy/scipy code, whose BLAS re-initializes itself after fork
            warnings.filterwarnings("ignore", message=".*multi-threaded.*fork", category=DeprecationWarning)
            return self.pool.submit(task, arg)

    def slice(self, sigma: float, size: int, slot: int) -> Future[tuple]:
        return self._submit(_slice_task, (sigma, size, slot))

    def count(self, cut: float) -> Future[int | None]:
        return self._submit(_count_task, cut)

    def release(self, slot: int) -> None:
        """Give a slot's memory back to the system (its pages read as zeros until written again).

        A slot is written once per round and copied out by the parent; held until the next
        round writes it, the slots would be part of the peak, which comes at a round's last
        solves (``python benchmarks/bench_large.py`` measures the peak).
        """
        size = self.n * self.ks * self.dtype.itemsize
        page = mmap.PAGESIZE
        start = -(-slot * size // page) * page  # whole pages inside the slot
        stop = (slot + 1) * size // page * page
        if self.buffer is not None and stop > start and hasattr(mmap, "MADV_REMOVE"):
            with contextlib.suppress(OSError):
                self.buffer.madvise(mmap.MADV_REMOVE, start, stop - start)

    @staticmethod
    def gather(futures: list[Any]) -> list[Any]:
        return [f.result() for f in futures]

    def unpack(self, value: tuple, slot: int) -> tuple:
        w, v, below = value
        if v is None:  # a view of the slot, valid until the slot's next slice (see slices._cover)
            assert self.buffer is not None  # the pool is open while its slices come back
            v = _slot(self.buffer, self.n, slot, self.ks, w.size, self.dtype)
        return w, v, below

    def abandon(self) -> None:
        """The slices under way are not needed (an interrupt, a failure): :meth:`close` ends the workers
        without waiting for them."""
        self._abandoned = True

    def close(self) -> None:
        """End the workers, within a bounded time whatever they are doing (:func:`mhw._stop.end_processes`:
        an idle worker ends by itself, a busy or abandoned one is terminated, then killed)."""
        processes, manager = self._processes(), getattr(self.pool, "_executor_manager_thread", None)
        self.pool.shutdown(wait=False, cancel_futures=True)
        _stop.end_processes(processes, 0.0 if self._abandoned else _stop.JOIN_TIMEOUT)
        if manager is not None:
            manager.join(_stop.JOIN_TIMEOUT)
        _stop.track_processes(self, None)
        # the buffer is not closed here: slices unpacked from it are views of it, and it is
        # freed (unmapped) with the last of them
        self.buffer = None


class SliceRunner(Protocol):
    """What :func:`mhw.spectral.slices.sliced_pairs` runs its slices on: :class:`ForkedSlices`, or
    ``mhw.batch.worker``'s Dask tasks (the interface is described on :class:`ForkedSlices`). A future
    is one of its runner's (concurrent.futures' or Dask's): only its ``gather`` reads it."""

    workers: int

    def slice(self, sigma: float, size: int, slot: int) -> object: ...

    def count(self, cut: float) -> object: ...

    def gather(self, futures: list[Any]) -> list[Any]: ...

    def unpack(self, value: tuple, slot: int) -> tuple: ...

    def release(self, slot: int) -> None: ...

    def close(self) -> None: ...


#: A function (a, ks) -> runner or None that :func:`mhw.spectral.slices.sliced_pairs` asks first
#: (see :func:`slices_on`).
RunnerFactory = Callable[[sp.csc_matrix, int], "SliceRunner | None"]
_RUNNER: contextvars.ContextVar[RunnerFactory | None] = contextvars.ContextVar("mhw_slice_runner", default=None)


@contextlib.contextmanager
def slices_on(factory: RunnerFactory) -> Iterator[None]:
    """Within the block, :func:`mhw.spectral.slices.sliced_pairs` runs its slices on
    ``factory(a, ks)``'s runner.

    ``factory`` returns a runner (see :class:`ForkedSlices`) or None (then the slices run
    as without it). Per thread: ``mhw.batch.worker`` uses it to send a large mesh's slices
    to the Dask cluster the mesh's own task runs on.
    """
    token = _RUNNER.set(factory)
    try:
        yield
    finally:
        _RUNNER.reset(token)


def runner_factory() -> RunnerFactory | None:
    """The factory :func:`slices_on` installed in this context, or None."""
    return _RUNNER.get()
