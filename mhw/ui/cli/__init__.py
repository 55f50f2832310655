"""The ``mhw`` command line (also ``python -m mhw``): info, cache, the tasks (eigen, cwt, dwt, features,
filter, signatures: one sub-command each, made from :data:`mhw.apps.tasks.TASKS`), batch, view, demo.

The modules: :mod:`~mhw.ui.cli.options` (the parser and every flag's reader),
:mod:`~mhw.ui.cli.tasks` (the tasks' sub-commands and the output contract),
:mod:`~mhw.ui.cli.commands` (info, cache, view, demo), :mod:`~mhw.ui.cli.batch` (``mhw batch``).

Every command that builds an operator takes ``--laplacian`` (cotan, intrinsic_delaunay, robust) and
``--clean``: the mesh is repaired first (unused vertices, degenerate and duplicate faces removed; the
command says how many), and the results are given on the file's own vertices: NaN rows in the .npz
files for removed vertices, the file's vertex numbers in the features CSV, and for filter the file's
vertex list with removed vertices left where they were (``mhw features --clean stanford-bunny.obj``
works on the raw scan). The .npz of a task holds the arrays the batch stores for it, and ``k``, the
pairs used; the cwt and dwt files hold the proven error bound per scale and coordinate as ``bound``.
An output's suffix chooses its writer; a suffix the task cannot write is refused before any work.

Errors exit with status 2 and a message that names a command-line remedy; warnings are one line
each; ``-v`` logs what mhw does (``mhw -v view`` logs every change of state). Every output is checked
before any work (its folder exists and takes a file; it is not a folder, not an input, symlinks and
hard links included, and not another output); an input file is never overwritten, an existing file
only with ``--force``, and a command's outputs appear together when it has succeeded (written to
temporary files and renamed), or not at all. Every value is checked in its flag's words before any
work; a negative value may follow its flag (``--front -y``; ``--scales -1,2`` is then refused in
``--scales``' words, for being negative).

Routes: a command goes eigen-free by itself when the eigenpairs are not cached and the scales need
more pairs than a pipeline computes by itself (``mhw.apps.pipeline.MAX_K``), or the solve would not
fit in memory or take more than 2 minutes; ``--method`` decides it (chebyshev: eigen-free; spectral,
hybrid, spatial: with the pairs), and the command says which route it took and why. ``--solver``
chooses the eigen-solver (:data:`mhw.spectral.eigen.SOLVERS`). A solve estimated above 5 s first says so
("mhw: computing 2,000 eigenpairs of 25,000 vertices: about 2 min, 1.2 GB").

``--accuracy`` (every command that computes a transform: cwt, dwt, features, filter, view) is the one
knob of how exact a result must be: the relative bound each result meets (``accuracy=`` of the
library, default 1e-3). ``-k`` larger than the mesh's vertices is refused in -k's words. The
commands that render (view, ``features --screenshot``, ``demo --screenshot``) take ``--up`` and
``--front``; without them the camera is :func:`mhw.ui.plot.orient`'s default view.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import warnings
from typing import TYPE_CHECKING, TextIO

from mhw import _stop
from mhw._version import __version__
from mhw.apps.tasks import TASKS
from mhw.errors import MhwError, MhwWarning, render, surface
from mhw.spectral import budget
from mhw.ui.cli.batch import batch_command
from mhw.ui.cli.commands import interactive_commands, mesh_commands
from mhw.ui.cli.options import Parser, join_option_values
from mhw.ui.cli.tasks import declare_outputs, task_commands, task_values

if TYPE_CHECKING:
    import argparse

__all__ = ["main", "build_parser"]


def _cli_message(exc: BaseException | str) -> str:
    """An exception or warning as the command line shows it: its remedies spelled as flags
    (:data:`mhw.errors.REMEDIES`, rendered by :func:`mhw.errors.render`)."""
    return render(exc, "cli")


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: TextIO | None = None, line: str | None = None) -> None:
    """A warning on the command line: one line, no Python source, command-line remedies."""
    kind = "warning" if issubclass(category, MhwWarning) else category.__name__
    print(f"mhw: {kind}: {_cli_message(message)}", file=sys.stderr)


def build_parser() -> Parser:
    """The ``mhw`` command line: one sub-command per task (``mhw --help`` lists them)."""
    p = Parser(prog="mhw", description="Mexican hat wavelets on manifolds.")
    p.add_argument("-v", "--verbose", action="store_true", help="log what mhw does")
    p.add_argument("--version", action="version", version=f"mhw {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    mesh_commands(sub)
    task_commands(sub)
    batch_command(sub)
    interactive_commands(sub)
    return p


def _check_args(args: argparse.Namespace) -> None:
    """What one flag's type cannot check alone: a task's flags together, the camera's axes."""
    if args.command in TASKS:
        task_values(TASKS[args.command], args)
    if args.command == "batch":  # its folder, workers and memory: mhw.batch.params.validate_batch
        task_values(TASKS[args.task], args)
    up, front = getattr(args, "up", None), getattr(args, "front", None)
    if up is not None and front is not None and up.lstrip("+-") == front.lstrip("+-"):
        raise MhwError(f"--front {front} is along --up {up}; the front must be another axis "
                       "(e.g. --up z --front -y)")


def main(argv: list[str] | None = None) -> int:
    """Run the command line; every expected failure is one line ``mhw: error: ...`` and status 2."""
    parser = build_parser()
    as_program = argv is None
    argv = join_option_values(list(sys.argv[1:] if argv is None else argv), parser)
    try:
        args, extra = parser.parse_known_args(argv)
    except SystemExit as exc:  # --help, --version, or a bad argument (its one line is printed)
        return exc.code if isinstance(exc.code, int) else 2
    if extra:  # the sub-command's help lists what it takes (argparse would point at mhw --help)
        print(f"mhw: error: unrecognized arguments: {' '.join(extra)} (see mhw {args.command} --help)",
              file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    _stop.sweep(os.getcwd())  # what a command killed outright here left (mhw._stop)
    # SIGINT, SIGTERM, SIGHUP alike; a second one ends it at once; as a program, once the work is done a
    # signal (during the exit of Dask's threads) ends it quietly, from the same instant
    with _stop.handled(then_quiet=as_program):
        return _run_command(args)


def _run_command(args: argparse.Namespace) -> int:
    """Run the parsed command: its status, 2 with one line for an expected failure, 128 + the
    signal when stopped (mhw._stop)."""
    outputs = None
    try:
        # remedies spelled as flags; a long solve's estimate and progress on stderr
        with warnings.catch_warnings(), surface("cli"), budget.progress_lines():
            warnings.showwarning = _show_warning
            _check_args(args)
            args.outputs = outputs = declare_outputs(args)
            status = args.func(args)
            if status == 0:
                outputs.commit()
            return status
    except BrokenPipeError:  # `mhw info FILE | head`: the reader has what it wanted; end quietly
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no error at exit's flush
        return 141
    except (MhwError, ValueError, OSError) as exc:
        text = _cli_message(exc)
        if outputs is not None:
            text = outputs.user_text(text)
        print(f"mhw: error: {' '.join(text.split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print(f"mhw: {_stop.describe(exc)}", file=sys.stderr)
        return _stop.exit_status(exc)
    finally:
        if outputs is not None:
            outputs.discard()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
