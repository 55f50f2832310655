"""A batch's folder: the Zarr store (a group per mesh, written whole), the failures, the Parquet tables."""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, TypedDict

import numpy as np

from mhw._files import atomic_path, atomic_write_text
from mhw.apps.tasks import TASKS
from mhw.batch.params import JSON, BatchParams
from mhw.errors import InputError, remedy, render
from mhw.wavelets.chunked import chunk_shape

if TYPE_CHECKING:
    import dask.array as da

    from mhw.batch.worker import MeshDone

__all__ = ["open_results", "validate", "STORE", "MANIFEST", "PARTIAL", "FAILED", "MANIFEST_COLUMNS"]

log = logging.getLogger("mhw")

STORE, MANIFEST, PARTIAL, FAILED = "results.zarr", "manifest.parquet", ".partial", ".failed"


MANIFEST_COLUMNS = ("path", "hash", "vertices", "status", "seconds", "peak_memory", "error", "warnings")




def _shown(text: str | None) -> str | None:
    """A stored message with its remedies spelled for the current surface (``python`` or ``cli``)."""
    return text if not text else render(text)


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("mhw")
    except PackageNotFoundError:
        return "unknown"


def _write_group(out: Path, digest: str, result: MeshDone, params: BatchParams) -> None:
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
    attrs: dict[str, JSON] = dict(result["attrs"], source=result["path"], vertices=int(result["vertices"]),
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
        # what the replaced results wrote beside the store
        stored_task = stored.get("task") if isinstance(stored, Mapping) else None
        task = TASKS.get(stored_task) if isinstance(stored_task, str) else None
        folders = [o.batch_folder for o in task.outputs if o.batch_folder] if task is not None else []
        tables = [f"{task.name}.parquet"] if task is not None and task.table else []
        for name in (STORE, FAILED, PARTIAL, *folders):
            shutil.rmtree(out / name, ignore_errors=True)
        for name in (MANIFEST, *tables):
            with contextlib.suppress(FileNotFoundError):
                (out / name).unlink()
    group = zarr.open_group(str(root), mode="w")
    group.attrs.update({"params": params.record(), "layout": "one group per mesh, named by its SHA-256"})


def _record_failure(out: Path, digest: str, path: str, error: str, vertices: int | None = None) -> None:
    (out / FAILED).mkdir(parents=True, exist_ok=True)
    record = {"path": path, "error": error, "vertices": vertices}
    atomic_write_text(out / FAILED / f"{digest}.json", json.dumps(record))


def _table_arrays(task: str | None) -> tuple[str, ...]:
    """The arrays of a task's table (:attr:`mhw.apps.tasks.Task.table`), kept of each group written
    in this run so that they are not read back (none for a store whose task is not known)."""
    return tuple(dict.fromkeys(array for _, array, _ in TASKS[task].table)) if task in TASKS else ()


class _Summary(TypedDict):
    """What the tables hold of a mesh done: its manifest's columns, and the ``arrays`` of its task's table."""

    vertices: JSON
    seconds: JSON
    peak_memory: JSON
    warnings: str | None
    arrays: dict[str, np.ndarray]


def _summary(result: MeshDone, task: str) -> _Summary:
    a = result["arrays"]
    return _Summary(vertices=int(result["vertices"]), seconds=float(result["seconds"]),
                    peak_memory=int(result["peak_memory"]), warnings=result["warnings"],
                    arrays={name: np.asarray(a[name]) for name in _table_arrays(task)})


def _read_summary(group_path: Path, task: str | None) -> _Summary:
    import zarr

    g = zarr.open_group(str(group_path), mode="r")
    attrs = dict(g.attrs)
    wanted = _table_arrays(task)
    warnings = attrs["warnings"]  # as _write_group stored it: text, or None
    return _Summary(vertices=attrs["vertices"], seconds=attrs["seconds"], peak_memory=attrs["peak_memory"],
                    warnings=warnings if isinstance(warnings, str) else None,
                    arrays={name: np.asarray(a[:]) for name, a in g.arrays() if name in wanted})


def _write_tables(out: Path, inputs: list[tuple[Path, str | None]], errors: dict[str, str],
                  fresh: dict[str, _Summary] | None = None) -> None:
    """manifest.parquet (a row per input) and the task's table (``features.parquet``: a row per
    keypoint; :attr:`mhw.apps.tasks.Task.table`), atomically.

    ``fresh`` holds the summaries of the groups written in this run; the others are read
    from the store.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    fresh = fresh or {}
    task = _task_of(out)
    columns = TASKS[task].table if task in TASKS else ()
    rows: dict[str, list[JSON]] = {c: [] for c in MANIFEST_COLUMNS}
    table: dict[str, list[JSON]] = {c: [] for c in ("path", "hash", *(column for column, _, _ in columns))}
    for path, digest in inputs:
        if digest and (digest in fresh or _complete(out / STORE / digest)):
            a = fresh[digest] if digest in fresh else _read_summary(out / STORE / digest, task)
            row = (str(path), digest, a["vertices"], "done", a["seconds"], a["peak_memory"], "",
                   _shown(a["warnings"]))
            if columns:
                n_rows = len(a["arrays"][columns[0][1]])
                table["path"] += [str(path)] * n_rows
                table["hash"] += [digest] * n_rows
                for column, array, index in columns:
                    values = np.asarray(a["arrays"][array])
                    table[column].extend((values if index is None else values[:, index]).tolist())
        else:
            record = _failure(out, digest)
            error = _shown(errors.get(str(path)) or _error_of(record))
            status = "failed" if error else "interrupted"  # stopped before it was done: the next run computes it
            row = (str(path), digest or "", record.get("vertices"), status, None, None,
                   error or "not computed (interrupted); the next run computes it", "")
        for c, v in zip(MANIFEST_COLUMNS, row, strict=True):
            rows[c].append(v)
    tables = [(MANIFEST, pa.table(rows))]
    if columns:
        tables.append((f"{task}.parquet", pa.table(table)))
    for name, table in tables:
        with atomic_path(out / name) as tmp:
            pq.write_table(table, tmp)


def _failure(out: Path, digest: str | None) -> dict[str, JSON]:
    if not digest:
        return {}
    try:
        return json.loads((out / FAILED / f"{digest}.json").read_text())
    except (OSError, ValueError):
        return {}


def _error_of(record: dict[str, JSON]) -> str | None:
    """The message of a failure's record (:func:`_record_failure` writes it as text)."""
    error = record.get("error")
    return error if isinstance(error, str) else None


def _failure_message(out: Path, digest: str | None) -> str | None:
    return _error_of(_failure(out, digest))


def _task_of(out: Path) -> str | None:
    try:
        return json.loads((out / STORE / "zarr.json").read_text())["attributes"]["params"]["task"]
    except (OSError, ValueError, KeyError):
        return None


#: The arrays given on a file's vertices, NaN where --clean removed one (mhw.apps.tasks.on_file).
_PER_VERTEX = {name for t in TASKS.values() for name in (*t.per_vertex, t.vertex_list) if name}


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
        for name, a in g.arrays():
            if a.ndim and not np.isfinite(np.asarray(a[(slice(0, 1),) * a.ndim], dtype=float)).all() \
                    and name not in _PER_VERTEX:
                problems.append(f"group {child.name}: {name} is not finite")
    if (out / MANIFEST).exists():
        manifest = pq.read_table(out / MANIFEST).to_pydict()
        for path, digest, status in zip(manifest["path"], manifest["hash"], manifest["status"], strict=True):
            if status == "done" and not _complete(root / digest):
                problems.append(f"manifest says {path} is done, but its group {digest} is not complete")
    return problems


def open_results(out: str | os.PathLike) -> dict[str, dict[str, da.Array]]:
    """Every complete group of a batch folder as lazy Dask arrays: {hash: {name: dask.array}}."""
    import dask.array as da
    import zarr

    root = Path(out) / STORE
    found = {}
    for child in sorted(p for p in root.iterdir() if p.is_dir() and _complete(p)):
        g = zarr.open_group(str(child), mode="r")
        found[child.name] = {name: da.from_zarr(g[name]) for name in g.array_keys()}
    return found


def _save_outputs(out: Path, path: Path, digest: str, result: MeshDone, task: str) -> None:
    """The files the task writes per mesh beside the store (:attr:`mhw.apps.outputs.Output.batch_folder`):
    named after the input and its digest, in the input's format where the output writes it."""
    for o in TASKS[task].outputs:
        if o.batch_folder is None:
            continue
        suffix = path.suffix.lower() if path.suffix.lower() in o.writers else o.suffix
        target = out / o.batch_folder / f"{path.stem}-{digest[:12]}{suffix}"
        target.parent.mkdir(parents=True, exist_ok=True)
        # atomic, in the batch's own folder; the filtered mesh needs neither the result object nor the file's mesh
        o.writer(target)(target, result["arrays"], result["attrs"], None, None)
