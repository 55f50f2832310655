"""A batch's task and parameters, its output folder and its workers' memory, checked before anything starts."""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mhw._cores import available_cores
from mhw._sizes import parse_size
from mhw.apps import pipeline
from mhw.apps.params import real, whole
from mhw.apps.tasks import PARAMS, task_named
from mhw.batch.inputs import collect_inputs
from mhw.errors import InputError, remedy
from mhw.spectral import budget

__all__ = ["BatchParams", "validate_batch", "estimate_memory", "WORKER_BASE_MEMORY", "JSON"]

#: A value JSON holds: what the store's attributes and the failure records are made of.
JSON = str | int | float | None | Mapping[str, "JSON"] | Sequence["JSON"]

@dataclass(frozen=True)
class BatchParams:
    """The task and its parameters (:data:`mhw.apps.tasks.TASKS`), checked by its declaration.

    ``values`` holds every parameter of the task, given or at its default, in plain Python
    form; they are checked here, in the client, before a cluster starts or a mesh is read.
    """

    task: str
    values: tuple[tuple[str, object], ...] = ()

    @classmethod
    def of(cls, task: str, params: dict[str, object]) -> BatchParams:
        unknown = set(params) - set(PARAMS)
        if unknown:
            raise InputError(f"unknown batch parameters: {', '.join(sorted(unknown))}")
        values = task_named(task).values(params)
        return cls(task, tuple(values.items()))

    def __getattr__(self, name: str) -> object:
        return self._value(name)

    def _value(self, name: str) -> object:
        """A parameter's value: the task's, as checked; None for a parameter of another task."""
        values = dict(object.__getattribute__(self, "values"))
        if name in values:
            return values[name]
        if name in PARAMS:
            return None  # a parameter of another task
        raise AttributeError(name)

    @property
    def k(self) -> int | None:
        """``k`` as checked (None: the default, or a task without it)."""
        return whole(self._value("k"), "k")

    @property
    def scales(self) -> tuple[float, ...] | None:
        """``scales`` as checked, a tuple of floats (None: the default, or a task without them)."""
        scales = self._value("scales")
        return scales if isinstance(scales, tuple) else None

    @property
    def clean(self) -> bool:
        """``clean`` as checked (False: not asked for, or a task without it)."""
        return self._value("clean") is True

    def record(self) -> dict[str, JSON]:
        """The parameters that decide the results (JSON), stored on the store and each group."""
        out = {"task": self.task, **{k: v for k, v in self.values if k != "cache"}}
        return json.loads(json.dumps(out))


#: The memory a worker process needs before it reads any mesh (Python, NumPy, SciPy, Dask, mhw).
WORKER_BASE_MEMORY = 200e6


def _memory_bytes(memory_limit: float | str | None) -> int | None:
    """``memory_limit`` (None, "auto", bytes, or a size such as "4GB") in bytes; None for the default."""
    if memory_limit is None or memory_limit == "auto":
        return None
    value: object = memory_limit
    if isinstance(memory_limit, str):
        try:
            value = parse_size(memory_limit, "memory_limit", error=InputError)
        except InputError:
            value = None
    if not real(value) or not 0 < value < float("inf"):
        raise InputError(f"the memory limit {memory_limit!r} is not a size; give one per worker such as 4GB "
                         f"or 500MB, or {remedy('batch_no_memory_limit')}")
    if value < WORKER_BASE_MEMORY:
        raise InputError(f"a memory limit of {memory_limit} per worker is less than the "
                         f"{WORKER_BASE_MEMORY / 1e6:.0f} MB a worker needs before it reads any mesh; give "
                         f"1GB or more per worker, or {remedy('batch_no_memory_limit')}")
    return int(value)


def _output_folder(out: str | os.PathLike[str]) -> Path:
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


def validate_batch(task: str, inputs: str | os.PathLike | Iterable[str | os.PathLike], out: str | os.PathLike, *,
                   workers: int | None = None, memory_limit: float | str | None = None,
                   retries: int = 2, client: Any = None, scheduler: str | None = None,
                   **params: object) -> tuple[BatchParams, list[Path], Path]:
    """Check a batch's task, parameters, inputs and output folder before anything starts.

    What :func:`run` does first, before it writes a file or starts a cluster; the
    command line calls it too. Raises an :class:`~mhw.InputError` naming the parameter
    and what to give instead. Returns the parameters, the input files (those inside
    ``out`` left out) and the output folder.
    """
    spec = BatchParams.of(task, params)
    whole(workers, "workers", 1)
    cores = available_cores()
    if workers is not None and client is None and scheduler is None and workers > cores:
        raise InputError(f"{workers} local workers are more than this machine's {cores} cores (each runs one "
                         f"mesh on one core; more would only compete for memory); give at most "
                         f"{remedy('batch_workers_n', cores)}, or {remedy('batch_scheduler')} for a cluster")
    whole(retries, "retries", 0)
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


def estimate_memory(n: int, k: int | None, scales: int = 5) -> int:
    """Bytes one mesh task needs at most, from its vertex count ``n``, K and the number of scales.

    The one estimate of :mod:`mhw.spectral.budget` (:func:`~mhw.spectral.budget.estimate_task`:
    the eigen-solve in one process, and the transform's arrays); K defaults to that of the
    single-mesh pipelines (:data:`mhw.apps.pipeline.DEFAULT_K`), in float64 (the larger).
    """
    k = pipeline.DEFAULT_K if k is None else int(k)
    return int(budget.estimate_task(int(n), k, int(scales)))
