"""One sub-command per task of :data:`mhw.apps.tasks.TASKS`, and the output contract of every command.

A task's sub-command is made from its declaration: the file, its parameters' flags, its outputs'
flags (a writer per suffix: a suffix the task cannot write is refused before any work, in the
flag's words) and ``--force``. It reads the file (``--clean`` repairs it first and says what it
removed), computes the task, maps its arrays to the file's vertices (:func:`mhw.apps.tasks.on_file`)
and writes each output through the output contract (:class:`mhw._files.Outputs`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypedDict

import numpy as np

from mhw._files import Outputs
from mhw.apps import pipeline
from mhw.apps.outputs import Output
from mhw.apps.tasks import TASKS, Task, on_file
from mhw.errors import MhwError
from mhw.mesh.io import load_mesh, unread_parts
from mhw.mesh.mesh import Mesh
from mhw.mesh.repair import clean_mesh
from mhw.ui.cli.options import add_params, camera_options, force_option, param_values
from mhw.ui.plot import IMAGE_SUFFIXES as IMAGE_FORMATS

if TYPE_CHECKING:
    import argparse

    from mhw.apps.features import Features

__all__ = ["task_commands", "prepare", "declare_outputs", "task_values", "IMAGE_FORMATS", "camera",
           "features_screenshot"]

#: The outputs of the commands that are not tasks, and a task's outputs beyond its declaration's
#: (the screenshot's command writes it: no writer).
SCREENSHOT: Output[object] = Output(("--screenshot",), "image", dict.fromkeys(IMAGE_FORMATS))
EXTRA_OUTPUTS = {"features": (SCREENSHOT,), "view": (SCREENSHOT,), "demo": (SCREENSHOT,)}


@dataclass
class Input:
    """The mesh a command works on, and the way back to the vertices of the file it came from."""

    mesh: Mesh  # what the operator is built on (cleaned with --clean)
    source: Mesh  # as read from the file
    index_map: np.ndarray | None = None  # clean vertex i is input vertex index_map[i]


def _check_k(args: argparse.Namespace, mesh: Mesh) -> None:
    """-k: at most one pair per vertex (a mesh of n vertices has n)."""
    k = getattr(args, "k", None)
    if k is not None and k > mesh.n_vertices:
        cleaned = " after --clean" if args.clean else ""
        n = mesh.n_vertices
        raise MhwError(f"-k {k}: {args.file} has {n:,} vertices{cleaned}, so at most {n:,} pairs; "
                       f"give -k {min(pipeline.DEFAULT_K, n)} or another number up to {n:,}")


def prepare(args: argparse.Namespace) -> Input:
    """Read the file; with --clean repair it and say what was removed; check -k against it."""
    source = load_mesh(args.file)
    if not getattr(args, "clean", False):
        _check_k(args, source)
        return Input(source, source)
    clean, index_map = clean_mesh(source)
    _check_k(args, clean)
    dv, df = source.n_vertices - clean.n_vertices, source.n_faces - clean.n_faces
    if dv or df:
        where = ("the filtered mesh keeps the file's vertex numbering (a removed vertex is left where it was, "
                 "a removed face is left out)" if args.command == "filter"
                 else "results are given on the file's vertices, NaN where one was removed")
        print(f"--clean: removed {dv} vertices and {df} faces (unused vertices, degenerate and "
              f"duplicate faces); {where}")
    else:
        print("--clean: nothing to remove")
    return Input(clean, source, index_map)


class Camera(TypedDict):
    """The view's axes as the plotting functions take them: ``up`` and ``front`` ("z", "-y", ...;
    None: the default view)."""

    up: str | None
    front: str | None


def camera(args: argparse.Namespace) -> Camera:
    """--up and --front as the plotting functions take them (None: the default view)."""
    return {"up": getattr(args, "up", None), "front": getattr(args, "front", None)}


def features_screenshot(mesh: Mesh, feats: Features, args: argparse.Namespace, title: str) -> None:
    from mhw.ui import plot

    p = plot.features(mesh, feats, off_screen=True, title=title, **camera(args))
    plot.screenshot(p, args.outputs.temporary(args.screenshot), overwrite=True)  # our own temporary
    p.close()
    print(f"wrote {args.screenshot}")


def task_values(task: Task[Any], args: argparse.Namespace) -> dict[str, object]:
    """The task's Python values from the command line, checked together (before any work)."""
    return task.values(param_values(args, task.params))


def _outputs_of(args: argparse.Namespace) -> tuple[Output[Any], ...]:
    task = TASKS.get(args.command)
    return (task.outputs if task is not None else ()) + EXTRA_OUTPUTS.get(args.command, ())


def declare_outputs(args: argparse.Namespace) -> Outputs:
    """The command's :class:`mhw._files.Outputs`, every output checked (before any work)."""
    inputs = [args.file] if getattr(args, "file", None) else []
    outputs = Outputs(inputs, force=getattr(args, "force", False))
    declared = [(o, getattr(args, o.dest, None)) for o in _outputs_of(args)]
    for o, path in declared:  # the names first: no temporary file is made for a bad one
        if path is not None and o.kind == "image" and Path(path).suffix.lower() not in IMAGE_FORMATS:
            raise MhwError(f"{o.named} {path}: a screenshot is a PNG, JPEG, BMP or TIFF file; give a name "
                           f"ending in {', '.join(IMAGE_FORMATS)}")
    try:
        for o, path in declared:
            if path is not None:
                outputs.add(path, o.named, f"{args.command}{o.suffix if o.kind != 'image' else '.png'}")
        for o, path in declared:  # a suffix the task cannot write (the path itself is checked above)
            if path is not None and o.kind != "image":
                o.writer(path)
    except BaseException:
        outputs.discard()
        raise
    return outputs


def _not_carried(output: Output[Any], path: str, source: str) -> str:
    """What the input file holds that the mesh written to ``path`` lacks, in a few words (or nothing)."""
    parts = unread_parts(source) if output.writes_the_mesh(path) else []
    return f" (without what mhw does not carry from {source}: {'; '.join(parts)})" if parts else ""


def _run_task(args: argparse.Namespace) -> int:
    task = TASKS[args.command]
    values = task_values(task, args)
    inp = prepare(args)
    start = time.perf_counter()
    computed = task.compute(inp.mesh, **values)
    seconds = time.perf_counter() - start
    arrays = on_file(task, computed.arrays, inp.source, inp.index_map)
    print(f"{task.report(computed, args.file)}\ncomputed in {seconds:.2f} s")
    for o in task.outputs:
        path = getattr(args, o.dest, None)
        if path is not None:
            o.writer(path)(args.outputs.temporary(path), arrays, computed.attrs, computed.result, inp.source)
            print(f"wrote {path}{_not_carried(o, path, args.file)}")
    if task.name == "features" and args.screenshot:
        feats = computed.result.features
        features_screenshot(inp.mesh, feats, args, f"{len(feats)} MHW keypoints")
    return 0


def task_commands(sub: argparse._SubParsersAction) -> None:
    """One sub-command per task: the file, the task's flags, its outputs, --force."""
    for task in TASKS.values():
        s = sub.add_parser(task.name, help=task.help)
        s.add_argument("file")
        helps = {"scales": task.scales_help} if task.scales_help else {}
        if task.name == "eigen":
            helps["k"] = (f"how many eigenpairs (default {pipeline.DEFAULT_K}, or every vertex's on a "
                          "smaller mesh)")
        add_params(s, task.params, helps)
        for o in task.outputs:
            s.add_argument(*o.flags, dest=o.dest, default=o.default, required=o.required, help=o.help)
        if task.name == "features":
            s.add_argument("--screenshot", help="write a PNG of the mesh with its keypoints")
            camera_options(s)
        force_option(s)
        s.set_defaults(func=_run_task)
