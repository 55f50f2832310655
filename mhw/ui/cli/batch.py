"""``mhw batch TASK INPUTS -o OUT``: a task of :data:`mhw.apps.tasks.TASKS` over many meshes (:mod:`mhw.batch`).

Its flags are those of every task's parameters (a task reads its own), and Dask's.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mhw.apps.tasks import PARAMS, TASKS
from mhw.batch import run
from mhw.ui.cli.options import add_params, count, memory, param_values, positive_int

if TYPE_CHECKING:
    import argparse

__all__ = ["batch_command"]

#: Every parameter of some task, in the order of the tasks' declarations.
_ALL = tuple(dict.fromkeys(name for task in TASKS.values() for name in task.params))


def _help(name: str) -> str:
    """A parameter's help, prefixed with the tasks that take it when not all of them do."""
    users = [t.name for t in TASKS.values() if name in t.params]
    return PARAMS[name].help if len(users) == len(TASKS) else f"{', '.join(users)}: {PARAMS[name].help}"


def _cmd_batch(args: argparse.Namespace) -> int:
    task = TASKS[args.task]
    values = param_values(args, task.params)
    report = run(args.task, args.inputs, args.out, scheduler=args.scheduler, workers=args.workers,
                 memory_limit=args.memory_limit, retries=args.retries, retry_failed=args.retry_failed,
                 progress=not args.no_progress, force=args.force, **values)
    print(report.summary())
    print(f"manifest: {report.manifest}")
    return 0 if report.ok else 1


def batch_command(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("batch", help="one task over many meshes, on Dask (local workers or a cluster)",
                       description="Run a task over many meshes (files, folders, globs or .txt lists of "
                                   "paths) on a Dask LocalCluster, or on a cluster with --scheduler. "
                                   "Results go to OUT/results.zarr and OUT/manifest.parquet; a rerun "
                                   "skips what is complete.")
    s.add_argument("task", choices=tuple(TASKS))
    s.add_argument("inputs", nargs="+", help="mesh files, folders, globs, or text files listing paths")
    s.add_argument("-o", "--out", required=True, help="the output folder")
    add_params(s, _ALL, {name: _help(name) for name in _ALL})
    d = s.add_argument_group("Dask")
    d.add_argument("--workers", type=positive_int, help="local worker processes (default: the cores)")
    d.add_argument("--memory-limit", type=memory,
                   help="per local worker, e.g. 4GB (default: the memory shared out)")
    d.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler (tcp://host:8786)")
    d.add_argument("--retries", type=count, default=2, help="tries again for a task whose worker died")
    d.add_argument("--retry-failed", action="store_true", help="also run the meshes that failed before")
    s.add_argument("--force", action="store_true",
                   help="replace the results of another task or other parameters in the output folder")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_batch)
