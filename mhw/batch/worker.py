"""The task on one mesh, as a Dask worker runs it (:func:`process_mesh`), and a large mesh's slices as tasks."""

from __future__ import annotations

import contextlib
import logging
import os
import threading
import time
import warnings
from collections.abc import Iterator
from typing import TYPE_CHECKING, Literal, TypedDict

import numpy as np

from mhw._periodic import Periodic
from mhw.apps.outputs import Attrs
from mhw.apps.tasks import TASKS, on_file
from mhw.batch.params import BatchParams
from mhw.errors import MhwError, MhwWarning
from mhw.mesh.io import load_mesh
from mhw.mesh.repair import clean_mesh
from mhw.spectral.inertia import inertia_below
from mhw.spectral.lanczos import solve_slice
from mhw.spectral.workers import PARALLEL_MIN_N, slices_on

if TYPE_CHECKING:
    import scipy.sparse as sp
    from distributed import Client, Future
    from typing_extensions import Required

    from mhw.mesh.mesh import Mesh

__all__ = ["process_mesh"]

log = logging.getLogger("mhw")


def _marked(message: object) -> str:
    """The text of an mhw error or warning with its remedy markers (mhw.errors.remedy) kept.

    A worker sends this back; the client spells the remedies for the surface it runs on
    (:func:`_shown`): flags when the batch was started from the command line.
    """
    if isinstance(message, BaseException):
        return BaseException.__str__(message)
    return str(message)


class _PeakMemory(Periodic):
    """The peak resident memory of this process while the block runs (sampled every 50 ms)."""

    def __init__(self) -> None:
        import psutil

        self._proc = psutil.Process()
        self.peak = self._proc.memory_info().rss
        super().__init__(self._sample, 0.05, final=True, name="mhw-peak-memory")

    def _sample(self) -> None:
        self.peak = max(self.peak, self._proc.memory_info().rss)


def _compute(mesh: Mesh, source: Mesh, index_map: np.ndarray | None,
             params: BatchParams) -> tuple[dict[str, np.ndarray], Attrs]:
    """The task's arrays (on the file's vertices) and attributes for one mesh, by its declaration."""
    task = TASKS[params.task]
    computed = task.compute(mesh, **{k: v for k, v in params.values if k != "clean"})
    return on_file(task, computed.arrays, source, index_map), dict(computed.attrs)


def _in_a_worker() -> None:
    """Once in each Dask worker process, before mhw runs there: tqdm's lock is a thread lock.

    tqdm makes a multiprocessing RLock with its first bar (even a disabled one), and in a
    worker process (Dask starts them by spawn) that is a named semaphore registered with
    multiprocessing's resource tracker. A worker stopped before it exits normally (its
    nanny terminates it while it computes, after Ctrl-C; a worker killed) never
    unregisters it, and the tracker warns "There appear to be 1 leaked semaphore objects
    to clean up at shutdown" as the batch ends. A worker's bars are off and its threads
    its own: a lock of its threads is all tqdm needs there.
    """
    global _WORKER_READY
    if _WORKER_READY:
        return
    try:
        from distributed import get_worker

        get_worker()
    except (ImportError, ValueError):
        return  # not in a Dask worker (a test calling process_mesh): leave tqdm as it is
    from tqdm import tqdm

    tqdm.set_lock(threading.RLock())
    _WORKER_READY = True


_WORKER_READY = False


#: what a worker of Dask logs when its heartbeat meets a scheduler that is closing
HEARTBEAT_FAILED = "Failed to communicate with scheduler during heartbeat"


class _ClosingHeartbeat(logging.Filter):
    """Drops Dask's "failed to communicate with scheduler during heartbeat" traceback on the workers of
    the batch's own LocalCluster. Their scheduler lives in the batch's process, so the message only
    means that the batch closed its cluster while a heartbeat was on its way (a race of Dask's
    shutdown, seen under load): the results are stored by then, and it is no news."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith(HEARTBEAT_FAILED)


def dask_setup(worker: object) -> None:
    """Dask's preload hook (``distributed.worker.preload``), on each worker of the batch's own
    LocalCluster as it starts: :class:`_ClosingHeartbeat` on the worker's logger."""
    logging.getLogger("distributed.worker").addFilter(_ClosingHeartbeat())


def _slice_task(a: sp.csc_matrix, sigma: float, size: int) -> tuple[str, object]:
    """One slice of a large mesh's spectrum as a Dask task (:class:`_DaskSlices`)."""
    _in_a_worker()
    try:
        return "ok", solve_slice(a, sigma, size)
    except Exception as exc:  # sent back as text, like the forked workers do
        return "error", f"{type(exc).__name__}: {exc}"


def _count_task(a: sp.csc_matrix, cut: float) -> int | None:
    _in_a_worker()
    return inertia_below(a, cut)


class _DaskSlices:
    """The slices of one large mesh as Dask tasks on the cluster its own task runs on.

    The runner of :func:`mhw.spectral.slices.sliced_pairs` inside a worker: the matrix is
    scattered once, every slice is a task of high priority (ahead of the meshes
    waiting), and while the mesh's task waits for them it secedes from its worker's
    thread pool, so that this worker runs slices too. The plan is that of the
    single-mesh API on this machine (rounds of as many slices as there are workers).
    """

    PRIORITY = 10**9

    def __init__(self, client: Client, a: sp.csc_matrix, workers: int) -> None:
        from distributed import secede

        self.client, self.workers = client, workers
        # on every worker, so that the matrix's place does not draw all slices to one of them
        self.a = client.scatter(a, broadcast=True)
        self.addresses = sorted(client.scheduler_info(n_workers=-1)["workers"])
        # out of the worker's thread pool for the whole solve: the scheduler then sees this
        # worker free when it places each round's slices (rejoining between rounds made it
        # place them all on the other worker, one after the other)
        secede()
        self.seceded = True

    def slice(self, sigma: float, size: int, slot: int) -> Future:
        # the slices of a round on different workers where they can (any worker if one is gone)
        where = [self.addresses[slot % len(self.addresses)]] if self.addresses else None
        return self.client.submit(_slice_task, self.a, sigma, size, priority=self.PRIORITY, pure=False,
                                  workers=where, allow_other_workers=True)

    def count(self, cut: float) -> Future:
        return self.client.submit(_count_task, self.a, cut, priority=self.PRIORITY, pure=False)

    def gather(self, futures: list[Future]) -> list[object]:
        return self.client.gather(futures)

    @staticmethod
    def unpack(value: tuple, slot: int) -> tuple:
        return value

    @staticmethod
    def release(slot: int) -> None:  # the vectors came back as arrays of their own: nothing to free
        pass

    def close(self) -> None:
        from distributed import rejoin

        self.client.cancel([self.a])
        if self.seceded:
            self.seceded = False
            rejoin()


@contextlib.contextmanager
def _slices_on_the_cluster(spread: bool) -> Iterator[None]:
    """Inside a Dask worker, when ``spread``: a large mesh's spectrum slices go to the cluster as tasks."""
    if not spread:
        yield
        return
    try:
        from distributed import get_client, get_worker

        get_worker()
    except (ImportError, ValueError):
        yield
        return
    client = get_client()
    workers = len(client.scheduler_info(n_workers=-1)["workers"])

    def factory(a: sp.csc_matrix, ks: int) -> _DaskSlices | None:
        return _DaskSlices(client, a, workers) if a.shape[0] >= PARALLEL_MIN_N and workers > 1 else None

    with slices_on(factory):
        yield


class MeshDone(TypedDict):
    """:func:`process_mesh`'s result for a mesh its task computed: the arrays on the file's vertices."""

    path: str
    vertices: int
    warnings: str
    status: Literal["done"]
    arrays: dict[str, np.ndarray]
    attrs: Attrs
    error: str
    seconds: float
    peak_memory: int


class MeshFailed(TypedDict, total=False):
    """:func:`process_mesh`'s result for a mesh that failed: its ``error`` (the rest where known)."""

    status: Required[Literal["failed"]]
    error: Required[str]
    path: str
    vertices: int | None
    warnings: str
    seconds: float
    peak_memory: int


#: What a mesh's task returns to the client.
MeshResult = MeshDone | MeshFailed


def process_mesh(path: str, params: BatchParams, spread_slices: bool = False) -> MeshResult:
    """One mesh's task, as a Dask worker runs it: a dict with ``status`` "done" or "failed".

    Never raises for a bad mesh: an :class:`~mhw.MhwError` (or any other error, named
    with its type) becomes ``status="failed"`` with the message. The eigen-solver starts no
    processes here (``MHW_WORKERS=1``: a Dask worker is daemonic and may not have children).
    With ``spread_slices`` (the batch sets it when it has fewer meshes than workers, so that
    workers would idle) a large mesh's spectrum slices run as tasks on the same cluster
    (:class:`_DaskSlices`); with more meshes than workers, spreading them measured slower
    (benchmarks/bench_batch.py: the slices' rounds wait for workers busy with other meshes).
    """
    os.environ.setdefault("MHW_WORKERS", "1")
    os.environ.setdefault("MHW_PROGRESS", "0")
    _in_a_worker()
    start = time.perf_counter()
    vertices: int | None = None
    done: tuple[dict[str, np.ndarray], Attrs] | None = None
    error = ""
    with _PeakMemory() as mem, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MhwWarning)
        try:
            source = load_mesh(path)
            vertices = source.n_vertices
            mesh, index_map = (clean_mesh(source) if params.clean else (source, None))
            with _slices_on_the_cluster(spread_slices):
                done = _compute(mesh, source, index_map, params)
        except MhwError as exc:  # its remedies are spelled when shown, for the batch's surface
            error = f"{type(exc).__name__}: {_marked(exc)}"
        except Exception as exc:  # not an mhw error: a bug, but it stays this mesh's failure
            log.exception("batch: %s failed unexpectedly", path)
            error = f"unexpected {type(exc).__name__}: {exc}"
    shown = " | ".join(dict.fromkeys(_marked(w.message) for w in caught if issubclass(w.category, MhwWarning)))
    seconds, peak = time.perf_counter() - start, int(mem.peak)
    if done is not None and vertices is not None:
        arrays, attrs = done
        return MeshDone(path=path, vertices=vertices, warnings=shown, status="done", arrays=arrays, attrs=attrs,
                        error="", seconds=seconds, peak_memory=peak)
    return MeshFailed(path=path, vertices=vertices, warnings=shown, status="failed", error=error, seconds=seconds,
                      peak_memory=peak)
