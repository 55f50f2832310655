"""Collections of meshes: one task over many files on Dask distributed (``mhw.batch.run``, ``mhw batch``).

    mhw batch features ~/shapes/ -o out/                 # every mesh file below the folder
    mhw batch cwt "scans/*.ply" list.txt -o cwt/ --scales 5,10,20,40,80 --clean

    report = mhw.batch.run("features", "shapes/", "out/")   # a LocalCluster on this machine
    print(report.summary())
    client = distributed.Client("tcp://head-node:8786")   # or any Dask cluster you have
    report = mhw.batch.run("dwt", ["a.obj", "b.ply"], "out-dwt/", client=client, scales=[10, 40, 160])

A batch runs one of :data:`TASKS` over many meshes: ``eigen`` (fills the spectral cache),
``features`` (keypoints), ``signatures`` (HKS and MHW signature per vertex, with their bounds),
``cwt`` and ``dwt`` (of the coordinates) and ``filter``, with the single-mesh commands' options.
Inputs are files, folders (every mesh file below them), globs and .txt files of one path a line.
Each mesh is a Dask task that calls the single-mesh functions of the CLI (:mod:`mhw.apps.pipeline`),
so its results are theirs (tests/batch/test_collection.py compares them to 1e-12).

Where it runs. By default on a ``LocalCluster`` of worker processes on this machine (one per
core, one thread and one BLAS thread each, the memory shared out among them: ``--workers``,
``--memory-limit``; the dashboard's address is printed). ``client=`` or ``--scheduler ADDRESS``
runs the same batch on any Dask cluster (dask-jobqueue, Kubernetes, dask-gateway). For one shared
spectral cache start every worker with ``MHW_CACHE_DIR=/shared/mhw-cache`` in its environment
(e.g. ``SLURMCluster(job_script_prologue=["export MHW_CACHE_DIR=/shared/mhw-cache"])``), or pass
``--cache-dir``, which travels with each task.
Inside a worker the eigen-solver runs in that process (a Dask worker is daemonic and may not have
children); one large mesh's slices are spread over several workers only when there are fewer
meshes than workers. The largest meshes go first. On workers of several threads, start them with a
memory resource (``dask worker ... --nthreads 4 --resources memory=16e9``): each mesh then asks for
its estimate, so that the meshes a worker runs at once fit in its memory together.

The output folder holds

- ``results.zarr``: one Zarr group per mesh, named by the SHA-256 of the file's
  bytes (a copy of a file is computed once), with the task's arrays in chunks of whole scales of
  at most 8 MB (:func:`mhw.wavelets.chunked.chunk_shape`: a few files per array, not one per vertex)
  and, as attributes, the source path, the vertex count, the task's parameters, the mhw version
  and the seconds and peak memory; :func:`open_results` opens them all as lazy Dask arrays;
- ``manifest.parquet``: a row per input (path, hash, vertices, status, seconds, peak memory,
  error, warnings); ``features.parquet``: a row per keypoint of every mesh (the columns of
  ``mhw features --out``); ``filtered/``: the filtered meshes of task ``filter``.

**Safe and resumable.** A group is written in ``.partial/`` and renamed into the
store once complete, so a run interrupted at any moment leaves nothing in the
store that looks complete and is not; a rerun of the same command skips every mesh whose group is
complete (and, unless ``retry_failed`` / ``--retry-failed``, every mesh that failed before);
:func:`validate` checks a folder. One batch at a time writes a folder (a lock file; a second one is
refused), and a store made with other parameters is refused unless ``force`` / ``--force``, which
replaces its results. Only the client writes: the workers compute and send their arrays back.

**Checked first, interrupted cleanly.** Every parameter, the memory limit and the output folder are
checked (:func:`validate_batch`) before a file is written or a cluster started. The workers block
SIGINT, so a terminal's Ctrl-C (sent to the whole process group) reaches the client alone:
it writes its tables, closes the cluster and raises KeyboardInterrupt (the CLI prints one
line, "mhw: interrupted", and exits 130; 0 when everything succeeded, 1 when something failed).
SIGTERM and SIGHUP stop it alike (:mod:`mhw._stop`; exit 143 and 129). A mesh that a stop left
unfinished is "interrupted" in the manifest, not failed, and the next run computes it.

**Failures stay local.** A mesh that cannot be read or solved becomes a failed
row with its :class:`~mhw.MhwError` message, and the batch goes on; a worker that dies (killed, out
of memory) has its task retried up to ``retries`` times (``--retries``, default 2), then recorded as
failed (on a cluster of your own, its ``distributed.scheduler.allowed-failures`` decides). A mesh
whose estimated memory (from its vertex count and K) exceeds a worker's limit is refused before it
runs, with the estimate. The measured figures (task time per mesh, the cluster's start) are in
benchmarks/README.md, each with its command (``bench_batch.py``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import glob
import hashlib
import json
import logging
import os
import shutil
import signal
import sys
import threading
import time
import uuid
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mhw import _stop
from mhw._cores import available_cores
from mhw._files import atomic_path, atomic_write_text
from mhw._periodic import Periodic
from mhw._sizes import parse_size
from mhw.apps import pipeline
from mhw.apps.signatures import heat_kernel_signature, mhw_signature
from mhw.errors import InputError, MhwError, MhwWarning, remedy, render
from mhw.mesh.io import load_mesh, save_mesh
from mhw.mesh.repair import clean_mesh, to_input_vertices
from mhw.spectral import budget
from mhw.spectral.eigen import SLICES_MIN_K
from mhw.spectral.harmonics import spectrum
from mhw.spectral.inertia import inertia_below
from mhw.spectral.lanczos import solve_slice
from mhw.spectral.operator import LAPLACIANS, laplace_beltrami
from mhw.spectral.workers import PARALLEL_MIN_N, slices_on
from mhw.wavelets.apply import ACCURACY
from mhw.wavelets.chunked import chunk_shape
from mhw.wavelets.kernels import as_scales
from mhw.wavelets.transforms import cwt

__all__ = ["TASKS", "BatchParams", "BatchReport", "run", "open_results", "validate", "validate_batch",
           "estimate_memory", "collect_inputs", "process_mesh"]

log = logging.getLogger("mhw")

TASKS = ("eigen", "features", "signatures", "cwt", "dwt", "filter")
#: Files a folder or a glob contributes (what mhw.load_mesh reads).
MESH_SUFFIXES = (".obj", ".off", ".ply", ".stl", ".vtp", ".vtk")
STORE, MANIFEST, FEATURES, FILTERED, PARTIAL, FAILED = (
    "results.zarr", "manifest.parquet", "features.parquet", "filtered", ".partial", ".failed")
MANIFEST_COLUMNS = ("path", "hash", "vertices", "status", "seconds", "peak_memory", "error", "warnings")
FEATURE_COLUMNS = ("path", "hash", "vertex", "t", "response", "strength", "x", "y", "z")


def _need_dask():
    try:
        import distributed  # noqa: F401
        import pyarrow  # noqa: F401
        import zarr  # noqa: F401
    except ImportError as exc:
        raise MhwError(f"mhw batch needs Dask distributed, Zarr and pyarrow ({exc.name} is missing): "
                       'pip install "mhw[batch]"') from None


@dataclass(frozen=True)
class BatchParams:
    """The task and its parameters: those of the single-mesh commands (``mhw features -k ...``)."""

    task: str
    k: int | None = None
    scales: tuple[float, ...] | None = None
    laplacian: str = "cotan"
    clean: bool = False
    order: float = 1.0  # cwt: the wavelet order p
    threshold: str | float = "mean"  # features
    top: int | None = None  # features
    smooth: float | None = None  # filter presets, one of four
    enhance: float | None = None
    exaggerate: tuple[int, float] | None = None
    gains: tuple[float, ...] | None = None
    dtype: str = "float64"  # eigen: the stored vectors
    cache: str | bool = True  # True: MHW_CACHE_DIR on the worker; a folder; False: no cache
    accuracy: float = ACCURACY  # every task but eigen: the relative accuracy its results meet

    def __post_init__(self) -> None:
        """Every parameter checked here, in the client, before a cluster starts or a mesh is read."""
        if self.task not in TASKS:
            raise InputError(f"unknown task {self.task!r}; choose one of {', '.join(TASKS)}")
        if self.task in ("signatures", "cwt") and self.scales is None:
            raise InputError(f"the {self.task} task needs scales (for example 5,10,20)")
        for name in ("scales", "gains"):
            values = getattr(self, name)
            if values is not None and not len(values):
                raise InputError(f"{name} is empty; give one number or more (for example 5,10,20)")
        if self.scales is not None and not all(np.isfinite(t) and t > 0 for t in self.scales):
            raise InputError(f"scales must be finite and positive, got {','.join(map(_number, self.scales))}")
        if self.gains is not None and not all(np.isfinite(g) for g in self.gains):
            raise InputError(f"gains must be finite numbers, got {','.join(map(_number, self.gains))}")
        presets = [n for n in ("smooth", "enhance", "exaggerate", "gains") if getattr(self, n) is not None]
        if self.task == "filter" and len(presets) != 1:
            raise InputError("the filter task needs exactly one filter: smooth, enhance, exaggerate or gains"
                             + (f" (got {', '.join(presets)})" if presets else ""))
        _whole(self.k, "k", 1)
        _whole(self.top, "top", 1)
        if not (_real(self.accuracy) and 0 < self.accuracy < 1):
            raise InputError(f"accuracy must be a number in (0, 1), such as 1e-3; got {self.accuracy!r}")
        for name in ("smooth", "enhance"):
            value = getattr(self, name)
            if value is not None and not (_real(value) and value > 0):
                raise InputError(f"{name} must be a finite amount > 0, got {value!r}")
        if self.exaggerate is not None:
            band, factor = self.exaggerate
            _whole(band, "the exaggerated band", 0)
            if not _real(factor):
                raise InputError(f"the exaggeration factor must be a finite number, got {factor!r}")
        if not (_real(self.order) and self.order > 0):
            raise InputError(f"order (the wavelet order p) must be a finite number > 0, got {self.order!r}")
        if not (self.threshold is None or self.threshold == "mean" or _real(self.threshold)):
            raise InputError(f"threshold must be 'mean' or a finite number, got {self.threshold!r}")
        if self.laplacian not in LAPLACIANS:
            raise InputError(f"unknown laplacian {self.laplacian!r}; choose one of {', '.join(LAPLACIANS)}")
        if self.dtype not in ("float32", "float64"):
            raise InputError(f"dtype must be 'float32' or 'float64', got {self.dtype!r}")
        if not isinstance(self.clean, bool):
            raise InputError(f"clean must be True or False, got {self.clean!r}")

    def record(self) -> dict:
        """The parameters that decide the results (JSON), stored on the store and each group."""
        out = dataclasses.asdict(self)
        out.pop("cache")
        return json.loads(json.dumps(out))


def _real(x) -> bool:
    """A finite real number (not a bool, not a string)."""
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool) and np.isfinite(x)


def _number(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def _whole(value, name: str, least: int) -> None:
    """``value`` is None or a whole number ≥ ``least`` (an InputError naming ``name`` otherwise)."""
    if value is None:
        return
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < least:
        what = "a positive whole number" if least == 1 else f"a whole number ≥ {least}"
        raise InputError(f"{name} must be {what}, got {value!r}")


#: The memory a worker process needs before it reads any mesh (Python, NumPy, SciPy, Dask, mhw).
WORKER_BASE_MEMORY = 200e6


def _memory_bytes(memory_limit) -> int | None:
    """``memory_limit`` (None, "auto", bytes, or a size such as "4GB") in bytes; None for the default."""
    if memory_limit is None or memory_limit == "auto":
        return None
    value = memory_limit
    if isinstance(memory_limit, str):
        try:
            value = parse_size(memory_limit, "memory_limit", error=InputError)
        except InputError:
            value = None
    if not _real(value) or not 0 < value < float("inf"):
        raise InputError(f"the memory limit {memory_limit!r} is not a size; give one per worker such as 4GB "
                         f"or 500MB, or {remedy('batch_no_memory_limit')}")
    if value < WORKER_BASE_MEMORY:
        raise InputError(f"a memory limit of {memory_limit} per worker is less than the "
                         f"{WORKER_BASE_MEMORY / 1e6:.0f} MB a worker needs before it reads any mesh; give "
                         f"1GB or more per worker, or {remedy('batch_no_memory_limit')}")
    return int(value)


def _output_folder(out) -> Path:
    """The batch's folder ``out``, checked before any work: a folder (new or existing) one can write."""
    try:
        out = Path(out).expanduser()
    except TypeError:
        raise InputError(f"the output folder must be a path, got {type(out).__name__}") from None
    if out.exists() and not out.is_dir():
        raise InputError(f"{remedy('batch_out')} {out} is a file, not a folder; the batch writes a folder "
                         "(results.zarr, manifest.parquet): name a new folder, or the folder of an earlier batch")
    parent = out
    while not parent.exists():  # the nearest part of the path that exists must be a folder
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{remedy('batch_out')} {out} would lie inside the file {parent}; name a folder "
                         "outside it")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"cannot write in {parent} (no permission), so not {out} either; name a folder "
                         "you can write")
    return out


def validate_batch(task: str, inputs, out, *, workers: int | None = None, memory_limit=None,
                   retries: int = 2, client=None, scheduler: str | None = None,
                   **params) -> tuple[BatchParams, list[Path], Path]:
    """Check a batch's task, parameters, inputs and output folder before anything starts.

    What :func:`run` does first, before it writes a file or starts a cluster; the
    command line calls it too. Raises an :class:`~mhw.InputError` naming the parameter
    and what to give instead. Returns the parameters, the input files (those inside
    ``out`` left out) and the output folder.
    """
    spec = BatchParams(task=task, **_normalized(params))
    _whole(workers, "workers", 1)
    cores = available_cores()
    if workers is not None and client is None and scheduler is None and workers > cores:
        raise InputError(f"{workers} local workers are more than this machine's {cores} cores (each runs one "
                         f"mesh on one core; more would only compete for memory); give at most "
                         f"{remedy('batch_workers_n', cores)}, or {remedy('batch_scheduler')} for a cluster")
    _whole(retries, "retries", 0)
    _memory_bytes(memory_limit)
    if client is not None and scheduler is not None:
        raise InputError("give either client= or scheduler=, not both")
    if scheduler is not None and not isinstance(scheduler, str):
        raise InputError(f"scheduler must be an address such as tcp://host:8786, got {scheduler!r}")
    out = _output_folder(out)
    # never the batch's own outputs (filtered meshes) as inputs, when OUT lies below an input folder
    paths = [p for p in collect_inputs(inputs) if not p.resolve().is_relative_to(out.resolve())]
    if not paths:
        raise InputError(f"every input lies inside the output folder {out}; choose another output folder")
    return spec, paths, out


# -- messages: their remedies spelled for the surface the batch was started from ------


def _marked(message) -> str:
    """The text of an mhw error or warning with its remedy markers (mhw.errors.remedy) kept.

    A worker sends this back; the client spells the remedies for the surface it runs on
    (:func:`_shown`): flags when the batch was started from the command line.
    """
    if isinstance(message, BaseException):
        return BaseException.__str__(message)
    return str(message)


def _shown(text: str | None) -> str | None:
    """A stored message with its remedies spelled for the current surface (``python`` or ``cli``)."""
    return text if not text else render(text)


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("mhw")
    except PackageNotFoundError:
        return "unknown"


# -- a clean interrupt --------------------------------------------------------------


@contextlib.contextmanager
def _interrupt_deferred():
    """Ctrl-C waits until the block is done: a group half written, a cluster half started.

    In the main thread, SIGINT only notes itself inside the block; KeyboardInterrupt is
    raised as the block ends (the files it writes are then whole, the cluster it starts
    is then one that can be closed). A second Ctrl-C inside the block interrupts at once
    (what a group left half written is in .partial/, which the next run clears).
    Elsewhere (a thread) nothing changes.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list = []

    def note(sig, frame) -> None:
        if caught:
            raise KeyboardInterrupt
        caught.append(sig)

    # SIGTERM and SIGHUP alike where mhw._stop handles them (the command line)
    signals = [signal.SIGINT] + [s for s in _stop.SIGNALS if s != signal.SIGINT
                                 and signal.getsignal(s) is _stop.handler()]
    previous = {s: signal.signal(s, note) for s in signals}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if caught:
        handler = previous[caught[0]]
        if callable(handler):
            handler(caught[0], None)
        elif handler == signal.SIG_DFL:
            raise KeyboardInterrupt


@contextlib.contextmanager
def _sigint_blocked():
    """SIGINT and SIGHUP blocked in this thread, and so in the threads and processes started inside the block.

    A terminal's Ctrl-C (and its hang-up) goes to the whole process group, the workers too: a worker process
    (or the thread of the cluster's event loop, which starts and restarts them) created
    here inherits the blocked signal, so that it is the client alone that is interrupted,
    and then closes the cluster: the workers print no traceback of their own.
    """
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    from multiprocessing import resource_tracker

    # started now, SIGINT unblocked: started later (by the first semaphore of a worker's queues) it
    # would unblock SIGINT again in the thread that starts it (multiprocessing does so); it ignores
    # SIGINT and SIGTERM itself, and a terminal's hang-up (SIGHUP) is blocked in it, as in the workers
    hangup = {signal.SIGHUP} if hasattr(signal, "SIGHUP") else set()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, hangup)
    try:
        resource_tracker.ensure_running()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT} | hangup)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextlib.contextmanager
def _quiet_logs(names=("distributed", "tornado", "bokeh")):
    """Dask's loggers silent while a cluster is closed after an interrupt (its shutdown is not news)."""
    loggers = [logging.getLogger(n) for n in names]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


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


# -- inputs --------------------------------------------------------------------------


def collect_inputs(items) -> list[Path]:
    """Mesh files from files, folders (every mesh file below them), globs and text files of paths.

    A ``.txt`` or ``.lst`` file lists one path per line (blank lines and ``#`` comments
    skipped; relative paths are relative to the list). A path that does not exist is
    an :class:`~mhw.InputError`, except inside a list, where it becomes a failed row.
    """
    if isinstance(items, (str, os.PathLike)):
        items = [items]
    found: list[Path] = []
    for item in items:
        text = str(item)
        path = Path(text).expanduser()
        if any(c in text for c in "*?["):
            matches = sorted(Path(p) for p in glob.glob(os.path.expanduser(text), recursive=True))
            found += [p for p in matches if p.is_file()]
        elif path.is_dir():
            found += sorted(p for p in path.rglob("*") if p.is_file() and p.suffix.lower() in MESH_SUFFIXES)
        elif path.is_file() and path.suffix.lower() in (".txt", ".lst"):
            for line in path.read_text().splitlines():
                line = line.strip()
                if line and not line.startswith("#"):
                    listed = Path(line).expanduser()
                    found.append(listed if listed.is_absolute() else path.parent / listed)
        elif path.is_file():
            found.append(path)
        else:
            raise InputError(f"{text} is neither a mesh file, a folder, a glob nor a list of paths")
    # absolute, but as the user named them (a symbolic link stays a link); one entry per real file
    unique, seen = [], set()
    for p in found:
        if p.resolve() not in seen:
            seen.add(p.resolve())
            unique.append(p.absolute())
    if not unique:
        raise InputError(f"no mesh files found in {', '.join(map(str, items))}")
    return unique


def _file_digest(path: Path) -> str | None:
    """SHA-256 of the file's bytes (None when it cannot be read)."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    except OSError:
        return None
    return h.hexdigest()


def _vertex_estimate(path: Path) -> int:
    """A quick count of the vertices a file holds, to order and size the tasks (no parsing)."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(4096)
        if path.suffix.lower() == ".obj":
            with open(path, "rb") as fh:
                return sum(chunk.count(b"\nv ") for chunk in iter(lambda: fh.read(1 << 22), b"")) + 1
        if path.suffix.lower() == ".ply" and b"element vertex" in head:
            return int(head.split(b"element vertex", 1)[1].split()[0])
        if path.suffix.lower() == ".off":
            words = head.split()
            return int(words[1]) if words and words[0].upper().endswith(b"OFF") and len(words) > 1 else size // 40
        return size // 40
    except (OSError, ValueError, IndexError):
        return 0


def estimate_memory(n: int, k: int | None, scales: int = 5) -> int:
    """Bytes one mesh task needs at most, from its vertex count ``n``, K and the number of scales.

    The one estimate of :mod:`mhw.spectral.budget` (:func:`~mhw.spectral.budget.estimate_task`:
    the eigen-solve in one process, and the transform's arrays); K defaults to that of the
    single-mesh pipelines (:data:`mhw.apps.pipeline.DEFAULT_K`), in float64 (the larger).
    """
    k = pipeline.DEFAULT_K if k is None else int(k)
    return int(budget.estimate_task(int(n), k, int(scales)))


# -- the task on one mesh (runs in a worker) ------------------------------------------


class _PeakMemory(Periodic):
    """The peak resident memory of this process while the block runs (sampled every 50 ms)."""

    def __init__(self) -> None:
        import psutil

        self._proc = psutil.Process()
        self.peak = self._proc.memory_info().rss
        super().__init__(self._sample, 0.05, final=True, name="mhw-peak-memory")

    def _sample(self) -> None:
        self.peak = max(self.peak, self._proc.memory_info().rss)


def _on_input(values, index_map, n_input: int, axis: int = 0) -> np.ndarray:
    """Per-vertex values of a cleaned mesh on the file's vertices (NaN where cleaning removed one)."""
    if index_map is None:
        return np.asarray(values)
    return to_input_vertices(np.asarray(values, dtype=np.float64), index_map, n_input, axis=axis)


def _compute(mesh, source, index_map, params: BatchParams) -> tuple[dict, dict]:
    """The task's arrays and attributes for one mesh, from the single-mesh functions."""
    p, scales, n_in = params, params.scales, source.n_vertices
    common = dict(k=p.k, laplacian=p.laplacian, cache=p.cache, accuracy=p.accuracy)
    if p.task == "eigen":
        op = laplace_beltrami(mesh, laplacian=p.laplacian)
        pairs = spectrum(op, p.k or pipeline.DEFAULT_K, cache=p.cache, dtype=p.dtype)
        return {"values": pairs.values}, {"k": pairs.k, "solver": str(pairs.meta.get("solver")),
                                          "operator_key": op.key}
    if p.task == "features":
        found = pipeline.keypoints(mesh, scales, threshold=p.threshold, top=p.top, **common)
        f = found.features
        vertex = f.vertex if index_map is None else index_map[f.vertex]
        return ({"vertex": vertex, "t": f.t, "scale_index": f.scale_index, "response": f.response,
                 "strength": f.strength, "position": f.position, "scales": f.scales, "bound": f.bound},
                {"k": found.spectrum.k})
    if p.task == "filter":
        shaped = pipeline.filter_shape(mesh, scales, gains=p.gains, smooth=p.smooth, enhance=p.enhance,
                                  exaggerate=p.exaggerate, **common)
        v = np.array(source.vertices)
        v[index_map if index_map is not None else slice(None)] = shaped.filtered.vertices
        return ({"vertices": v, "scales": shaped.scales, "gains": shaped.gains},
                {"k": shaped.spectrum.k})
    if p.task == "dwt":
        dec = pipeline.decompose(mesh, scales, **common)
        r = dec.dwt
        return ({"details": _on_input(r.details, index_map, n_in, 1),
                 "residual": _on_input(r.residual, index_map, n_in), "scales": r.scales, "bound": r.bound,
                 "residual_bound": r.residual_bound}, {"k": dec.spectrum.k})
    ts = as_scales(scales)
    # the signatures are diagonals of the kernels: they need the eigenpairs
    used = pipeline.spectrum_for(mesh, t_min=float(ts.min()), k=p.k, laplacian=p.laplacian, cache=p.cache,
                                 eigen_free=None if p.task == "cwt" else False)
    if p.task == "cwt":
        r = cwt(used, mesh.vertices, ts, order=p.order, accuracy=p.accuracy)
        return ({"coefficients": _on_input(r.coefficients, index_map, n_in, 1),
                 "residual": _on_input(r.residual, index_map, n_in), "scales": r.scales, "bound": r.bound},
                {"k": used.k})
    hks = heat_kernel_signature(used, ts, accuracy=p.accuracy)
    msig = mhw_signature(used, ts, accuracy=p.accuracy)
    return ({"hks": _on_input(hks.values, index_map, n_in, 1),
             "hks_bound": _on_input(hks.bound, index_map, n_in, 1),
             "mhw": _on_input(msig.values, index_map, n_in, 1),
             "mhw_bound": _on_input(msig.bound, index_map, n_in, 1),
             "scales": ts}, {"k": used.k})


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


def _slice_task(a, sigma: float, size: int) -> tuple:
    """One slice of a large mesh's spectrum as a Dask task (:class:`_DaskSlices`)."""
    _in_a_worker()
    try:
        return "ok", solve_slice(a, sigma, size)
    except Exception as exc:  # sent back as text, like the forked workers do
        return "error", f"{type(exc).__name__}: {exc}"


def _count_task(a, cut: float):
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

    def __init__(self, client, a, workers: int) -> None:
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

    def slice(self, sigma: float, size: int, slot: int):
        # the slices of a round on different workers where they can (any worker if one is gone)
        where = [self.addresses[slot % len(self.addresses)]] if self.addresses else None
        return self.client.submit(_slice_task, self.a, sigma, size, priority=self.PRIORITY, pure=False,
                                  workers=where, allow_other_workers=True)

    def count(self, cut: float):
        return self.client.submit(_count_task, self.a, cut, priority=self.PRIORITY, pure=False)

    def gather(self, futures: list) -> list:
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
def _slices_on_the_cluster(spread: bool):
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

    def factory(a, ks):
        return _DaskSlices(client, a, workers) if a.shape[0] >= PARALLEL_MIN_N and workers > 1 else None

    with slices_on(factory):
        yield


def process_mesh(path: str, params: BatchParams, spread_slices: bool = False) -> dict:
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
    out: dict = {"path": path, "vertices": None, "warnings": ""}
    with _PeakMemory() as mem, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MhwWarning)
        try:
            source = load_mesh(path)
            out["vertices"] = source.n_vertices
            mesh, index_map = (clean_mesh(source) if params.clean else (source, None))
            with _slices_on_the_cluster(spread_slices):
                arrays, attrs = _compute(mesh, source, index_map, params)
            out.update(status="done", arrays=arrays, attrs=attrs, error="")
        except MhwError as exc:  # its remedies are spelled when shown, for the batch's surface
            out.update(status="failed", error=f"{type(exc).__name__}: {_marked(exc)}")
        except Exception as exc:  # not an mhw error: a bug, but it stays this mesh's failure
            log.exception("batch: %s failed unexpectedly", path)
            out.update(status="failed", error=f"unexpected {type(exc).__name__}: {exc}")
    out["warnings"] = " | ".join(dict.fromkeys(_marked(w.message) for w in caught if
                                               issubclass(w.category, MhwWarning)))
    out.update(seconds=time.perf_counter() - start, peak_memory=int(mem.peak))
    return out


# -- the store ---------------------------------------------------------------------


def _write_group(out: Path, digest: str, result: dict, params: BatchParams) -> None:
    """Write one mesh's group in .partial/ and rename it into the store, complete."""
    import zarr

    tmp = out / PARTIAL / f"{digest}-{uuid.uuid4().hex[:8]}"
    group = zarr.open_group(str(tmp), mode="w")
    for name, value in result["arrays"].items():
        a = np.asarray(value)
        if a.dtype == object:
            a = a.astype(np.float64)
        # chunks of megabytes (a few files per array), not of rows: mhw.wavelets.chunked.chunk_shape
        group.create_array(name, data=np.ascontiguousarray(a), chunks=chunk_shape(a.shape, a.itemsize))
    attrs = dict(result["attrs"], source=result["path"], vertices=int(result["vertices"]),
                 params=params.record(), mhw_version=_version(), seconds=float(result["seconds"]),
                 peak_memory=int(result["peak_memory"]), warnings=_shown(result["warnings"]), complete=True)
    group.attrs.update(attrs)  # the flag goes in with the rest, after every array is written
    target = out / STORE / digest
    try:
        os.rename(tmp, target)  # atomic on one filesystem: the store never holds half a group
    except OSError:
        shutil.rmtree(tmp, ignore_errors=True)  # the same content is already there
        if not _complete(target):
            raise


def _complete(group_path: Path) -> bool:
    try:
        meta = json.loads((group_path / "zarr.json").read_text())
    except (OSError, ValueError):
        return False
    return bool(meta.get("attributes", {}).get("complete"))


def _open_store(out: Path, params: BatchParams, force: bool = False) -> None:
    """Create the store, or check that an existing one holds this task with these parameters; with
    ``force``, one that holds others is replaced (the store, the tables and the failures)."""
    import zarr

    root = out / STORE
    if (root / "zarr.json").exists():
        stored = dict(zarr.open_group(str(root), mode="r").attrs).get("params")
        if stored == params.record():
            return
        if not force:
            raise InputError(f"{root} holds the results of another task or other parameters ({stored}); "
                             f"pass {remedy('batch_force')} to replace them, or choose another output folder "
                             "for this batch")
        log.info("batch: replacing the results of %s in %s", stored, out)
        for name in (STORE, FAILED, PARTIAL, FILTERED):
            shutil.rmtree(out / name, ignore_errors=True)
        for name in (MANIFEST, FEATURES):
            with contextlib.suppress(FileNotFoundError):
                (out / name).unlink()
    group = zarr.open_group(str(root), mode="w")
    group.attrs.update({"params": params.record(), "layout": "one group per mesh, named by its SHA-256"})


def _record_failure(out: Path, digest: str, path: str, error: str, vertices: int | None = None) -> None:
    (out / FAILED).mkdir(parents=True, exist_ok=True)
    record = {"path": path, "error": error, "vertices": vertices}
    atomic_write_text(out / FAILED / f"{digest}.json", json.dumps(record))


#: What _write_tables needs of each group written in this run, kept so that it is not read back.
_SUMMARY_ARRAYS = ("vertex", "t", "response", "strength", "position")


def _summary(result: dict) -> dict:
    a = result["arrays"]
    return {"vertices": int(result["vertices"]), "seconds": float(result["seconds"]),
            "peak_memory": int(result["peak_memory"]), "warnings": result["warnings"],
            **{name: np.asarray(a[name]) for name in _SUMMARY_ARRAYS if name in a}}


def _read_summary(group_path: Path) -> dict:
    import zarr

    g = zarr.open_group(str(group_path), mode="r")
    attrs = dict(g.attrs)
    return {**{k: attrs[k] for k in ("vertices", "seconds", "peak_memory", "warnings")},
            **{name: g[name][:] for name in _SUMMARY_ARRAYS if name in g}}


def _write_tables(out: Path, inputs: list[tuple[Path, str | None]], errors: dict[str, str],
                  fresh: dict | None = None) -> None:
    """manifest.parquet (a row per input) and features.parquet (a row per keypoint), atomically.

    ``fresh`` holds the summaries of the groups written in this run; the others are read
    from the store.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    fresh = fresh or {}
    rows = {c: [] for c in MANIFEST_COLUMNS}
    feats = {c: [] for c in FEATURE_COLUMNS}
    for path, digest in inputs:
        if digest and (digest in fresh or _complete(out / STORE / digest)):
            a = fresh[digest] if digest in fresh else _read_summary(out / STORE / digest)
            row = (str(path), digest, a["vertices"], "done", a["seconds"], a["peak_memory"], "",
                   _shown(a["warnings"]))
            if "vertex" in a:
                n_f = len(a["vertex"])
                for name, col in (("path", [str(path)] * n_f), ("hash", [digest] * n_f), ("vertex", a["vertex"]),
                                  ("t", a["t"]), ("response", a["response"]), ("strength", a["strength"]),
                                  ("x", a["position"][:, 0]), ("y", a["position"][:, 1]),
                                  ("z", a["position"][:, 2])):
                    feats[name].extend(np.asarray(col).tolist())
        else:
            record = _failure(out, digest)
            error = _shown(errors.get(str(path)) or record.get("error"))
            status = "failed" if error else "interrupted"  # stopped before it was done: the next run computes it
            row = (str(path), digest or "", record.get("vertices"), status, None, None,
                   error or "not computed (interrupted); the next run computes it", "")
        for c, v in zip(MANIFEST_COLUMNS, row, strict=True):
            rows[c].append(v)
    tables = [(MANIFEST, pa.table(rows))]
    if any(feats["path"]) or (out / FEATURES).exists() or _task_of(out) == "features":
        tables.append((FEATURES, pa.table(feats)))
    for name, table in tables:
        with atomic_path(out / name) as tmp:
            pq.write_table(table, tmp)


def _failure(out: Path, digest: str | None) -> dict:
    if not digest:
        return {}
    try:
        return json.loads((out / FAILED / f"{digest}.json").read_text())
    except (OSError, ValueError):
        return {}


def _failure_message(out: Path, digest: str | None) -> str | None:
    return _failure(out, digest).get("error")


def _task_of(out: Path) -> str | None:
    try:
        return json.loads((out / STORE / "zarr.json").read_text())["attributes"]["params"]["task"]
    except (OSError, ValueError, KeyError):
        return None


def validate(out: str | os.PathLike) -> list[str]:
    """Problems of a batch folder (empty when valid): every group complete and readable, the tables agree."""
    import pyarrow.parquet as pq
    import zarr

    out = Path(out)
    problems = []
    root = out / STORE
    if not (root / "zarr.json").exists():
        return [f"{root} is not a Zarr store"]
    for child in sorted(p for p in root.iterdir() if p.is_dir()):
        if not _complete(child):
            problems.append(f"group {child.name} is not marked complete")
            continue
        g = zarr.open_group(str(child), mode="r")
        for name in g.array_keys():
            a = g[name]
            if a.ndim and not np.isfinite(np.asarray(a[(slice(0, 1),) * a.ndim], dtype=float)).all() \
                    and name not in ("details", "residual", "coefficients", "hks", "mhw", "hks_bound",
                                     "mhw_bound", "vertices"):
                problems.append(f"group {child.name}: {name} is not finite")
    if (out / MANIFEST).exists():
        manifest = pq.read_table(out / MANIFEST).to_pydict()
        for path, digest, status in zip(manifest["path"], manifest["hash"], manifest["status"], strict=True):
            if status == "done" and not _complete(root / digest):
                problems.append(f"manifest says {path} is done, but its group {digest} is not complete")
    return problems


def open_results(out: str | os.PathLike) -> dict:
    """Every complete group of a batch folder as lazy Dask arrays: {hash: {name: dask.array}}."""
    import dask.array as da
    import zarr

    root = Path(out) / STORE
    found = {}
    for child in sorted(p for p in root.iterdir() if p.is_dir() and _complete(p)):
        g = zarr.open_group(str(child), mode="r")
        found[child.name] = {name: da.from_zarr(g[name]) for name in g.array_keys()}
    return found


# -- the run ------------------------------------------------------------------------


class _SchedulerUnreachable(InputError):
    """The scheduler given could not be reached: nothing was computed."""


@contextlib.contextmanager
def _removed_if_unreached(out: Path):
    """Remove the output folder this batch created when its scheduler could not be reached."""
    created = not out.exists()
    try:
        yield
    except _SchedulerUnreachable:
        if created:
            shutil.rmtree(out, ignore_errors=True)
        raise


@contextlib.contextmanager
def _locked(out: Path):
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


def _local_cluster(workers: int | None, memory_limit, retries: int):
    import dask
    from distributed import LocalCluster

    n = int(workers or available_cores())
    if not log.isEnabledFor(logging.INFO):  # Dask's own INFO lines only with mhw -v
        for name in ("distributed", "bokeh", "tornado"):
            logging.getLogger(name).setLevel(logging.ERROR)
    single = {v: "1" for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    # Dask's statistical profiler samples each task's stack every 10 ms: 5–10 % of a mesh's
    # time here, for a dashboard view a batch does not need
    with dask.config.set({"distributed.scheduler.allowed-failures": int(retries),
                          "distributed.worker.profile.enabled": False,
                          "distributed.nanny.pre-spawn-environ": {**single, "MHW_WORKERS": "1",
                                                                   "MHW_PROGRESS": "0"}}):
        # the workers (and the event loop's thread that starts and restarts them) block SIGINT:
        # a terminal's Ctrl-C reaches the whole process group, and only the client should answer
        with warnings.catch_warnings(), _sigint_blocked():
            warnings.simplefilter("ignore")  # "port 8787 is in use": another dashboard is fine
            return LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                memory_limit=memory_limit or "auto", dashboard_address=":0",
                                silence_logs=logging.ERROR)


def _worker_memory(client) -> float | None:
    """The smallest memory a worker has: its limit, or its declared ``memory`` resource if smaller."""
    limits = []
    for w in client.scheduler_info(n_workers=-1)["workers"].values():
        limits += [x for x in (w.get("memory_limit"), (w.get("resources") or {}).get("memory")) if x]
    return float(min(limits)) if limits else None


def _memory_resources(client) -> bool:
    """Whether every worker declares a ``memory`` resource (``dask worker --resources memory=8e9``).

    Then each mesh asks for its estimated bytes of it, so that a worker with several
    threads is never handed meshes whose estimates add up to more than its memory.
    """
    workers = client.scheduler_info(n_workers=-1)["workers"].values()
    return bool(workers) and all("memory" in (w.get("resources") or {}) for w in workers)


def run(task: str, inputs, out: str | os.PathLike, *, client=None, scheduler: str | None = None,
        workers: int | None = None, memory_limit=None, retries: int = 2, retry_failed: bool = False,
        progress: bool = True, force: bool = False, **params) -> BatchReport:
    """Run ``task`` over many meshes on Dask and store the results in the folder ``out``.

    Parameters
    ----------
    task : {"eigen", "features", "signatures", "cwt", "dwt", "filter"}
    inputs : path, or sequence of paths, folders, globs and text files listing paths
        (:func:`collect_inputs`).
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
        The task's parameters (:class:`BatchParams`): ``k``, ``scales``, ``laplacian``,
        ``clean``, ``order``, ``threshold``, ``top``, ``smooth``, ``enhance``,
        ``exaggerate``, ``gains``, ``dtype``, ``cache``.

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
        fresh: dict = {}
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
def _client(client, scheduler: str | None, workers: int | None, memory_limit, retries: int):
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


def _report(out, listed, errors, computed, skipped, start, dashboard) -> BatchReport:
    failed = tuple((str(p), _shown(errors.get(str(p)) or _failure_message(out, d)) or "not computed")
                   for p, d in listed if not (d and _complete(out / STORE / d)))
    return BatchReport(out, computed, skipped, failed, time.perf_counter() - start, out / MANIFEST,
                       out / STORE, dashboard, len(listed))


def _normalized(params: dict) -> dict:
    """Tuples where the parameters are sequences (they are stored as JSON and compared)."""
    p = dict(params)
    for name in ("scales", "gains"):
        if p.get(name) is not None:
            try:
                values = np.asarray(p[name], dtype=float)
            except (ValueError, TypeError):
                raise InputError(f"{name} must be numbers (for example 5,10,20), got {p[name]!r}") from None
            if values.ndim > 1:
                raise InputError(f"{name} must be one number per scale (a sequence), got an array of shape "
                                 f"{values.shape}")
            p[name] = tuple(float(x) for x in np.atleast_1d(values))
    if p.get("exaggerate") is not None:
        try:
            band, factor = p["exaggerate"]
            if isinstance(band, (float, np.floating)) and float(band).is_integer():
                band = int(band)
            p["exaggerate"] = (band, float(factor))
        except (ValueError, TypeError):
            raise InputError(f"exaggerate must be (band, factor), for example (2, 3.0), got "
                             f"{p['exaggerate']!r}") from None
    # plain Python numbers: the parameters are stored as JSON and compared with a store's
    for name in ("smooth", "enhance", "order", "threshold"):
        if isinstance(p.get(name), (int, float, np.integer, np.floating)) and not isinstance(p[name], bool):
            p[name] = float(p[name])
    for name in ("k", "top"):
        if isinstance(p.get(name), np.integer):
            p[name] = int(p[name])
    if isinstance(p.get("cache"), os.PathLike):
        p["cache"] = str(p["cache"])
    unknown = set(p) - {f.name for f in dataclasses.fields(BatchParams)}
    if unknown:
        raise InputError(f"unknown batch parameters: {', '.join(sorted(unknown))}")
    return p


def _plan(out: Path, listed, retry_failed: bool):
    """The (path, digest, estimated vertices) to compute, largest first, and how many are complete."""
    todo, skipped, seen = [], 0, set()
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


def _run(client, out: Path, todo: list, spec: BatchParams, errors: dict, progress: bool, fresh: dict,
         advice: str | None = None) -> int:
    """Submit the tasks, largest first, and write each result as it arrives; the count computed.

    With fewer meshes than workers, a large mesh's spectrum slices are spread over the
    workers (:func:`_spreads`), which would otherwise idle. With more, every mesh is one
    task on one core: spreading the slices of the largest first, the others after it,
    measured slower on this project's 2-core machine (30.4 s against 22.3 s for the shared
    meshes): two slices at once ran 1.6× slower each, and the others waited
    (benchmarks/bench_batch.py).
    """
    from distributed import as_completed
    from tqdm import tqdm

    workers = max(1, _n_workers(client))
    limit = _worker_memory(client)
    advice = advice or _memory_advice(False, None, None)
    todo = [item for item in todo if _fits(limit, out, item, spec, errors, advice)]
    by_memory = _memory_resources(client)
    futures: dict = {}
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
                fut = None
            if ok:
                fresh[digest] = _summary(result)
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


def _memory_advice(local: bool, workers: int | None, memory_limit) -> str:
    """What to do when a mesh needs more memory than a worker has (remedy markers, see mhw.errors).

    Fewer workers helps only on a LocalCluster that shares out the memory among more than
    one worker; a limit given by hand is raised; a smaller K and a larger machine always help.
    """
    ways = []
    if local and memory_limit is not None:
        ways.append(remedy("batch_memory_limit"))
    elif local and (workers is None and available_cores() > 1 or (workers or 1) > 1):
        ways.append(remedy("batch_workers"))
    ways += [remedy("fewer_pairs"), remedy("batch_cluster")]
    return ", ".join(ways[:-1]) + " or " + ways[-1]


def _fits(limit: float | None, out: Path, item, spec: BatchParams, errors: dict, advice: str) -> bool:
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


def _store(out: Path, path: Path, digest: str, result: dict, spec: BatchParams, errors: dict) -> bool:
    """Write a finished mesh's group (or its failure); True when it succeeded."""
    if result["status"] == "done":
        _write_group(out, digest, result, spec)
        with contextlib.suppress(FileNotFoundError):
            (out / FAILED / f"{digest}.json").unlink()
        if spec.task == "filter":
            _save_filtered(out, path, digest, result)
        return True
    if _stop.stopping() is not None:  # its worker was stopped with the batch: interrupted, not failed
        return False
    errors[str(path)] = result["error"]
    _record_failure(out, digest, str(path), result["error"], result.get("vertices"))
    return False


def _n_workers(client) -> int:
    try:
        return len(client.scheduler_info(n_workers=-1)["workers"])
    except Exception:
        return 0


def _result_of(fut) -> dict:
    """The task's result, or a failed one when its worker died more often than allowed."""
    try:
        return fut.result()
    except Exception as exc:  # KilledWorker and what a broken cluster raises
        name = type(exc).__name__
        why = ("its worker died each time it ran it (killed, or out of memory)" if name == "KilledWorker"
               else f"{name}: {exc}")
        return {"status": "failed", "error": why}


def _save_filtered(out: Path, path: Path, digest: str, result: dict) -> None:
    source = load_mesh(path)
    target = out / FILTERED / f"{path.stem}-{digest[:12]}{path.suffix.lower() if path.suffix else '.ply'}"
    target.parent.mkdir(parents=True, exist_ok=True)
    save_mesh(target, source.with_vertices(result["arrays"]["vertices"]), overwrite=True)  # the batch's own folder
