"""Running a batch: the cluster, the tasks largest first, each result stored as it arrives, the report."""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import sys
import time
import uuid
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mhw import _stop
from mhw._cores import available_cores
from mhw.apps import pipeline
from mhw.batch.inputs import _file_digest, _vertex_estimate
from mhw.batch.interrupts import _interrupt_deferred, _quiet_logs, _sigint_blocked
from mhw.batch.params import BatchParams, estimate_memory, validate_batch
from mhw.batch.store import (
    FAILED,
    MANIFEST,
    PARTIAL,
    STORE,
    _complete,
    _failure_message,
    _open_store,
    _record_failure,
    _save_outputs,
    _shown,
    _summary,
    _write_group,
    _write_tables,
)
from mhw.batch.worker import process_mesh
from mhw.errors import InputError, MhwError, remedy
from mhw.spectral.eigen import SLICES_MIN_K
from mhw.spectral.workers import PARALLEL_MIN_N

if TYPE_CHECKING:
    from distributed import Client, Future, LocalCluster

    from mhw.batch.store import _Summary
    from mhw.batch.worker import MeshResult

#: A mesh to compute: its path, its digest and its estimated vertices.
_Item = tuple[Path, str, int]

__all__ = ["run", "BatchReport"]

def _need_dask() -> None:
    try:
        import distributed  # noqa: F401
        import pyarrow  # noqa: F401
        import zarr  # noqa: F401
    except ImportError as exc:
        raise MhwError(f"mhw batch needs Dask distributed, Zarr and pyarrow ({exc.name} is missing): "
                       'pip install "mhw[batch]"') from None


log = logging.getLogger("mhw")


@dataclass(frozen=True)
class BatchReport:
    """What :func:`run` did: counts, the failures with their messages, and the files it wrote."""

    out: Path
    computed: int
    skipped: int
    failed: tuple[tuple[str, str], ...]
    seconds: float
    manifest: Path
    store: Path
    dashboard: str | None = None
    total: int = 0

    @property
    def ok(self) -> bool:
        return not self.failed

    def summary(self) -> str:
        lines = [f"{self.total} meshes: {self.computed} computed, {self.skipped} already complete, "
                 f"{len(self.failed)} failed ({self.seconds:.1f} s) -> {self.out}"]
        lines += [f"  failed: {path}: {why}" for path, why in self.failed]
        return "\n".join(lines)


class _SchedulerUnreachable(InputError):
    """The scheduler given could not be reached: nothing was computed."""


@contextlib.contextmanager
def _removed_if_unreached(out: Path) -> Iterator[None]:
    """Remove the output folder this batch created when its scheduler could not be reached."""
    created = not out.exists()
    try:
        yield
    except _SchedulerUnreachable:
        if created:
            shutil.rmtree(out, ignore_errors=True)
        raise


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    from filelock import FileLock, Timeout

    out.mkdir(parents=True, exist_ok=True)
    lock = FileLock(str(out / ".lock"))
    try:
        lock.acquire(timeout=0)
    except Timeout:
        raise MhwError(f"another mhw batch is writing {out} (its lock {out / '.lock'} is held); wait for "
                       "it to finish, or choose another output folder") from None
    try:
        yield
    finally:
        lock.release()


def _local_cluster(workers: int | None, memory_limit: float | str | None, retries: int) -> LocalCluster:
    import dask
    from distributed import LocalCluster

    n = int(workers or available_cores())
    if not log.isEnabledFor(logging.INFO):  # Dask's own INFO lines only with mhw -v
        for name in ("distributed", "bokeh", "tornado"):
            logging.getLogger(name).setLevel(logging.ERROR)
    single = {v: "1" for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    # Dask's statistical profiler samples each task's stack every 10 ms: 5–10 % of a mesh's
    # time here, for a dashboard view a batch does not need
    # its workers drop the traceback of a heartbeat that meets the closing scheduler (worker.dask_setup)
    with dask.config.set({"distributed.scheduler.allowed-failures": int(retries),
                          "distributed.worker.profile.enabled": False,
                          "distributed.worker.preload": ["mhw.batch.worker"],
                          "distributed.nanny.pre-spawn-environ": {**single, "MHW_WORKERS": "1",
                                                                   "MHW_PROGRESS": "0"}}):
        # the workers (and the event loop's thread that starts and restarts them) block SIGINT:
        # a terminal's Ctrl-C reaches the whole process group, and only the client should answer
        with warnings.catch_warnings(), _sigint_blocked():
            warnings.simplefilter("ignore")  # "port 8787 is in use": another dashboard is fine
            return LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                memory_limit=memory_limit or "auto", dashboard_address=":0",
                                silence_logs=logging.ERROR)


def _worker_memory(client: Client) -> float | None:
    """The smallest memory a worker has: its limit, or its declared ``memory`` resource if smaller."""
    limits = []
    for w in client.scheduler_info(n_workers=-1)["workers"].values():
        limits += [x for x in (w.get("memory_limit"), (w.get("resources") or {}).get("memory")) if x]
    return float(min(limits)) if limits else None


def _memory_resources(client: Client) -> bool:
    """Whether every worker declares a ``memory`` resource (``dask worker --resources memory=8e9``).

    Then each mesh asks for its estimated bytes of it, so that a worker with several
    threads is never handed meshes whose estimates add up to more than its memory.
    """
    workers = client.scheduler_info(n_workers=-1)["workers"].values()
    return bool(workers) and all("memory" in (w.get("resources") or {}) for w in workers)


def run(task: str, inputs: str | os.PathLike | Iterable[str | os.PathLike], out: str | os.PathLike, *,
        client: Any = None, scheduler: str | None = None,
        workers: int | None = None, memory_limit: float | str | None = None, retries: int = 2,
        retry_failed: bool = False,
        progress: bool = True, force: bool = False, **params: object) -> BatchReport:
    """Run ``task`` over many meshes on Dask and store the results in the folder ``out``.

    Parameters
    ----------
    task : str
        A task of :data:`mhw.apps.tasks.TASKS`: "eigen", "cwt", "dwt", "features", "filter",
        "signatures".
    inputs : path, or sequence of paths, folders, globs and text files listing paths
        (:func:`mhw.batch.inputs.collect_inputs`).
    out : folder
        ``results.zarr``, ``manifest.parquet`` (and ``features.parquet``, ``filtered/``).
    client : distributed.Client, optional
        Run on this cluster; else on ``scheduler`` (an address), else on a new
        LocalCluster of ``workers`` processes (default: the cores) with
        ``memory_limit`` each (default: the memory shared out).
    retries : int
        How often a task whose worker died is tried again before it is recorded as failed.
    retry_failed : bool
        Run again the meshes that failed before (otherwise a rerun skips them).
    force : bool
        Replace the results of another task or other parameters that ``out`` holds (a rerun with
        ``clean=True`` after meshes failed for want of it); without it such a folder is refused.
    **params
        The task's parameters, as its declaration names them (:attr:`mhw.apps.tasks.Task.params`:
        ``k``, ``scales``, ``laplacian``, ``clean``, ``accuracy``, ``method``, ``solver``,
        ``dtype``, ``cache``, and the task's own: ``order``, ``threshold``, ``top``, ``smooth``,
        ``enhance``, ``exaggerate``, ``gains``); a parameter of another task is refused.

    Returns a :class:`BatchReport`. An interrupted run (Ctrl-C) writes its tables and
    re-raises KeyboardInterrupt; the next run goes on where it stopped.
    """
    # every parameter and the folder checked before a file is written or a cluster started
    spec, paths, out = validate_batch(task, inputs, out, workers=workers, memory_limit=memory_limit,
                                      retries=retries, client=client, scheduler=scheduler, **params)
    _need_dask()
    start = time.perf_counter()
    with _removed_if_unreached(out), _locked(out):
        _open_store(out, spec, force)
        shutil.rmtree(out / PARTIAL, ignore_errors=True)  # what an interrupted run left unfinished
        (out / PARTIAL).mkdir(parents=True, exist_ok=True)
        listed = [(p, _file_digest(p)) for p in paths]
        errors = {str(p): "the file cannot be read (missing or no permission)" for p, d in listed if d is None}
        todo, skipped = _plan(out, listed, retry_failed)
        if not todo:
            _write_tables(out, listed, errors)
            return _report(out, listed, errors, 0, skipped, start, None)
        advice = _memory_advice(client is None and scheduler is None, workers, memory_limit)
        fresh: dict[str, _Summary] = {}
        dashboard = None
        try:
            with _client(client, scheduler, workers, memory_limit, retries) as on:
                dashboard = getattr(on, "dashboard_link", None)
                computed = _run(on, out, todo, spec, errors, progress, fresh, advice)
        except KeyboardInterrupt:
            with _interrupt_deferred():
                _write_tables(out, listed, errors, fresh)
            raise
        with _interrupt_deferred():
            _write_tables(out, listed, errors, fresh)
    return _report(out, listed, errors, computed, skipped, start, dashboard)


@contextlib.contextmanager
def _client(client: Client | None, scheduler: str | None, workers: int | None, memory_limit: float | str | None,
            retries: int) -> Iterator[Client]:
    """The batch's Dask client: ``client``, one of ``scheduler``, or one of a new LocalCluster.

    What it started it closes, also after Ctrl-C (then quietly: the shutdown of a cluster
    whose tasks were cancelled is no news). Ctrl-C while the cluster starts takes effect
    once it is up, so that it is never left half started for the interpreter to close.
    """
    if client is not None:
        yield client
        return
    from distributed import Client

    with _interrupt_deferred():
        if scheduler:
            try:
                own, cluster = Client(scheduler), None
            except (OSError, ValueError) as exc:  # no scheduler there (a timeout), or not an address
                raise _SchedulerUnreachable(
                    f"could not reach a Dask scheduler at {scheduler} ({exc}); check the address "
                    f"({remedy('batch_scheduler')}) and that the scheduler runs, or leave it out to run "
                    "local workers") from None
        else:
            cluster = _local_cluster(workers, memory_limit, retries)
            try:
                own = Client(cluster)
            except BaseException:
                cluster.close()
                raise
    interrupted = False
    try:
        yield own
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        with _interrupt_deferred(), (_quiet_logs() if interrupted else contextlib.nullcontext()):
            own.close()
            if cluster is not None:
                cluster.close()


def _report(out: Path, listed: list[tuple[Path, str | None]], errors: dict[str, str], computed: int, skipped: int,
            start: float, dashboard: str | None) -> BatchReport:
    failed = tuple((str(p), _shown(errors.get(str(p)) or _failure_message(out, d)) or "not computed")
                   for p, d in listed if not (d and _complete(out / STORE / d)))
    return BatchReport(out, computed, skipped, failed, time.perf_counter() - start, out / MANIFEST,
                       out / STORE, dashboard, len(listed))


def _plan(out: Path, listed: list[tuple[Path, str | None]], retry_failed: bool) -> tuple[list[_Item], int]:
    """The (path, digest, estimated vertices) to compute, largest first, and how many are complete."""
    todo: list[_Item] = []
    skipped, seen = 0, set()
    for path, digest in listed:
        if digest is None:
            continue
        if _complete(out / STORE / digest):
            skipped += 1
            continue
        if digest in seen:  # a duplicate of a file already planned: one task serves both
            continue
        if not retry_failed and _failure_message(out, digest) is not None:
            continue
        seen.add(digest)
        todo.append((path, digest, _vertex_estimate(path)))
    todo.sort(key=lambda x: -x[2])
    return todo, skipped


def _run(client: Client, out: Path, todo: list[_Item], spec: BatchParams, errors: dict[str, str], progress: bool,
         fresh: dict[str, _Summary], advice: str | None = None) -> int:
    """Submit the tasks, largest first, and write each result as it arrives; the count computed.

    With fewer meshes than workers, a large mesh's spectrum slices are spread over the
    workers (:func:`_spreads`), which would otherwise idle. With more, every mesh is one
    task on one core: spreading the slices of the largest first, the others after it,
    measured slower: two slices at once run slower each, and the others wait
    (benchmarks/bench_batch.py measures it).
    """
    from distributed import as_completed
    from tqdm import tqdm

    workers = max(1, _n_workers(client))
    limit = _worker_memory(client)
    advice = advice or _memory_advice(False, None, None)
    todo = [item for item in todo if _fits(limit, out, item, spec, errors, advice)]
    by_memory = _memory_resources(client)
    futures: dict[Future, tuple[Path, str]] = {}
    for path, digest, n in todo:
        key = f"mhw-{spec.task}-{digest[:16]}-{uuid.uuid4().hex[:6]}"
        spread = len(todo) < workers and _spreads(n, spec, workers)
        need = {"memory": estimate_memory(n, spec.k, len(spec.scales or ()) or 5)} if by_memory else None
        fut = client.submit(process_mesh, str(path), spec, spread, key=key, priority=n, pure=False,
                            resources=need)
        futures[fut] = (path, digest)
    if getattr(client, "dashboard_link", None):
        log.info("batch: dashboard at %s", client.dashboard_link)
        if progress:  # part of the progress display, on its stream
            tqdm.write(f"mhw batch: dashboard at {client.dashboard_link}", file=sys.stderr)
    done = failed = 0
    bar = tqdm(total=len(futures), desc=f"mhw batch {spec.task}", unit=" meshes", disable=not progress,
               mininterval=0.5)
    try:
        for fut in as_completed(list(futures)):
            # a group is written whole or not at all; and the future is let go of here, where
            # Ctrl-C waits (its release, in __del__, would swallow a KeyboardInterrupt)
            with _interrupt_deferred():
                path, digest = futures.pop(fut)
                result = _result_of(fut)
                ok = _store(out, path, digest, result, spec, errors)
                del fut
            if result["status"] == "done":  # ok: _store wrote its group
                fresh[digest] = _summary(result, spec.task)
            done, failed = done + ok, failed + (not ok)
            bar.update(1)
            bar.set_postfix(done=done, failed=failed, running=min(len(futures), workers))
    except BaseException:
        with _interrupt_deferred(), contextlib.suppress(Exception):
            client.cancel(list(futures))
        raise
    finally:
        bar.close()
    return done


def _spreads(n: int, spec: BatchParams, workers: int) -> bool:
    """Whether a mesh of about ``n`` vertices has its spectrum slices spread over the workers."""
    return workers > 1 and n >= PARALLEL_MIN_N and (spec.k or pipeline.DEFAULT_K) >= SLICES_MIN_K


def _memory_advice(local: bool, workers: int | None, memory_limit: float | str | None) -> str:
    """What to do when a mesh needs more memory than a worker has (remedy markers, see mhw.errors).

    Fewer workers helps only on a LocalCluster that shares out the memory among more than
    one worker; a limit given by hand is raised; a smaller K and a larger machine always help.
    """
    ways = []
    if local and memory_limit is not None:
        ways.append(remedy("batch_memory_limit"))
    elif local and ((workers is None and available_cores() > 1) or (workers or 1) > 1):
        ways.append(remedy("batch_workers"))
    ways += [remedy("fewer_pairs"), remedy("batch_cluster")]
    return ", ".join(ways[:-1]) + " or " + ways[-1]


def _fits(limit: float | None, out: Path, item: _Item, spec: BatchParams, errors: dict[str, str],
          advice: str) -> bool:
    """False (and a failed row with the estimate) when the mesh would not fit in ``limit`` bytes."""
    path, digest, n = item
    need = estimate_memory(n, spec.k, len(spec.scales or ()) or 5)
    if limit is None or need <= limit:
        return True
    message = (f"needs about {need / 1e9:.1f} GB for about {n} vertices, more than a worker's "
               f"{limit / 1e9:.1f} GB; use {advice}")
    errors[str(path)] = message
    _record_failure(out, digest, str(path), message)
    return False


def _store(out: Path, path: Path, digest: str, result: MeshResult, spec: BatchParams,
           errors: dict[str, str]) -> bool:
    """Write a finished mesh's group (or its failure); True when it succeeded."""
    if result["status"] == "done":
        _write_group(out, digest, result, spec)
        with contextlib.suppress(FileNotFoundError):
            (out / FAILED / f"{digest}.json").unlink()
        _save_outputs(out, path, digest, result, spec.task)
        return True
    if _stop.stopping() is not None:  # its worker was stopped with the batch: interrupted, not failed
        return False
    errors[str(path)] = result["error"]
    _record_failure(out, digest, str(path), result["error"], result.get("vertices"))
    return False


def _n_workers(client: Client) -> int:
    try:
        return len(client.scheduler_info(n_workers=-1)["workers"])
    except Exception:
        return 0


def _result_of(fut: Future) -> MeshResult:
    """The task's result, or a failed one when its worker died more often than allowed."""
    try:
        return fut.result()
    except Exception as exc:  # KilledWorker and what a broken cluster raises
        name = type(exc).__name__
        why = ("its worker died each time it ran it (killed, or out of memory)" if name == "KilledWorker"
               else f"{name}: {exc}")
        return {"status": "failed", "error": why}
