"""One way to stop: SIGINT, SIGTERM and SIGHUP end a command alike, and its processes with it.

A job scheduler, ``timeout``, a closing terminal and a notebook's "interrupt kernel" each stop a
long solve in the way they know. Whatever the signal:

- the first one raises :class:`Stopped` (a :class:`KeyboardInterrupt`, so that every ``finally``
  and ``except KeyboardInterrupt`` on the way out runs): the workers are ended, the temporary
  files removed, and the command line exits with 128 + the signal's number (130 for SIGINT,
  143 for SIGTERM, 129 for SIGHUP, as shells expect) after one line (:func:`handled`,
  :func:`exit_status`, :func:`describe`);
- a second one, while the first is being handled, ends everything at once: the processes
  registered here (:func:`track_processes`) and every descendant are killed, the temporary
  files registered here (:func:`track_file`) removed, and the process exits at once;
- a worker process dies with its parent however the parent dies, SIGKILL included
  (:func:`tie_to_parent`: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` on Linux, a thread that watches
  the parent's pid elsewhere), and ignores Ctrl-C and hang-ups itself (:func:`ignore_in_worker`):
  a terminal's signals reach the whole process group, and the parent, which answers them, ends
  its workers (:func:`end_processes`: join with a timeout, then terminate, then kill).

After SIGKILL nothing can run: the temporary files of :mod:`mhw._files` carry their owner's pid
in their names (:func:`temporary_prefix`), and :func:`sweep` removes those whose owner is dead
the next time a command writes in, or starts from, their folder.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from types import FrameType

__all__ = ["SIGNALS", "Stopped", "handled", "handler", "stopping", "exit_status", "describe", "tie_to_parent",
           "ignore_in_worker", "signals_blocked", "end_processes", "track_processes", "track_file",
           "untrack_file", "temporary_prefix", "sweep"]

#: The signals that stop a command, each handled alike (those the platform has).
SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))

#: Seconds a worker is given to end by itself, then after terminate(), before it is killed. Two
#: such waits and the kill stay within the 2 s after which no process of mhw may outlive its
#: command.
JOIN_TIMEOUT = 0.5

#: How often the watchdog of a worker on a platform without PR_SET_PDEATHSIG looks at its parent.
WATCH_INTERVAL = 0.25


class Stopped(KeyboardInterrupt):
    """The command was stopped by ``signum`` (SIGINT, SIGTERM or SIGHUP)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


_STATE: dict = {"stopping": None}  # the signal being handled, once the first has arrived
#: id(owner) -> a callable giving the pids to kill on a second signal
_PROCESSES: dict[int, Callable[[], Iterable[int]]] = {}
_FILES: set[str] = set()
_LOCK = threading.Lock()


def stopping() -> int | None:
    """The stop signal being handled in this process (None before any)."""
    return _STATE["stopping"]


def exit_status(exc: BaseException) -> int:
    """The exit status of a command ended by ``exc`` (a KeyboardInterrupt): 128 + the signal."""
    return 128 + (exc.signum if isinstance(exc, Stopped) else int(signal.SIGINT))


def describe(exc: BaseException) -> str:
    """The one line a stopped command prints: "interrupted", with the signal unless it is SIGINT."""
    signum = exc.signum if isinstance(exc, Stopped) else int(signal.SIGINT)
    return "interrupted" if signum == signal.SIGINT else f"interrupted by {signal.Signals(signum).name}"


def _on_signal(signum: int, frame: FrameType | None) -> None:
    if _STATE["stopping"] is not None:
        _end_now(signum)
    _STATE["stopping"] = signum
    raise Stopped(signum)


def _end_now(signum: int) -> None:
    """A second signal: kill every process this one started, remove its temporaries, exit."""
    pids: set[int] = set()
    for source in list(_PROCESSES.values()):
        with contextlib.suppress(Exception):
            pids.update(source())
    with contextlib.suppress(Exception):  # the descendants this process knows nothing of (a Dask cluster)
        import psutil

        pids.update(p.pid for p in psutil.Process().children(recursive=True))
    for pid in pids:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
    for name in list(_FILES):
        with contextlib.suppress(OSError):
            os.unlink(name)
    with contextlib.suppress(Exception):
        sys.stderr.write(f"mhw: {describe(Stopped(signum))} again; ended at once\n")
        sys.stderr.flush()
    os._exit(128 + int(signum))


def _exit_quietly(signum: int, frame: FrameType | None) -> None:
    os._exit(128 + int(signum))


def handler() -> Callable[[int, FrameType | None], None]:
    """The signal handler :func:`handled` installs (to tell whether it is the one in place)."""
    return _on_signal


@contextlib.contextmanager
def handled(then_quiet: bool = False) -> Iterator[None]:
    """Within the block (in the main thread), every stop signal raises :class:`Stopped`; a second ends
    the process at once (:func:`_end_now`). The previous handlers are given back after it, or, with
    ``then_quiet`` (a program's main, about to exit: its work done or stopped, its outputs committed
    or removed), in the same step a handler that ends the process at once with 128 + the signal, as
    shells expect, without a traceback: no signal after the block meets Python's default (a
    KeyboardInterrupt during the interpreter's exit).

    A signal ignored when the block starts stays ignored: ``nohup`` ignores SIGHUP so that the
    command outlives its terminal, and a shell's background job ignores SIGINT.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, _on_signal) for sig in SIGNALS
                if signal.getsignal(sig) is not signal.SIG_IGN}
    _STATE["stopping"] = None
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, _exit_quietly if then_quiet else handler)
        _STATE["stopping"] = None


# -- worker processes -------------------------------------------------------------------


def _set_parent_death_signal(signum: int = signal.SIGKILL) -> bool:
    """``prctl(PR_SET_PDEATHSIG, signum)``: the kernel sends this process ``signum`` when its parent
    dies."""
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(1, int(signum), 0, 0, 0) == 0  # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return False


def watch_parent(parent: int, interval: float = WATCH_INTERVAL) -> threading.Thread:
    """A daemon thread that ends this process (``os._exit``) as soon as its parent is not ``parent``:
    an orphan is adopted by another process, so its parent's pid changes."""
    def watch() -> None:
        while os.getppid() == parent:
            threading.Event().wait(interval)
        os._exit(1)

    thread = threading.Thread(target=watch, name="mhw-parent-watch", daemon=True)
    thread.start()
    return thread


def tie_to_parent(parent: int, signum: int = signal.SIGKILL) -> None:
    """Make this (worker) process die with ``parent``, its parent, however that one dies.

    The kernel's parent-death signal (``signum``: SIGKILL, or one the process handles to clean up
    first) where there is one, else :func:`watch_parent`; if the parent died before this ran, the
    process ends now.
    """
    if not _set_parent_death_signal(signum):
        watch_parent(parent)
    if os.getppid() != parent:
        os._exit(1)


def ignore_in_worker() -> None:
    """A worker process's stop signals, unblocked (:func:`signals_blocked`): SIGINT and SIGHUP
    ignored (a terminal's Ctrl-C and hang-up reach the whole group; the parent answers them, or
    ignores them under ``nohup``, and ends its workers), SIGTERM ends the worker at once, silently,
    as the parent's :func:`end_processes` asks."""
    for sig in SIGNALS:
        signal.signal(sig, signal.SIG_DFL if sig == signal.SIGTERM else signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, set(SIGNALS))


@contextlib.contextmanager
def signals_blocked() -> Iterator[None]:
    """The stop signals blocked in this thread while the block forks workers: a child inherits the
    mask, so that no signal reaches it before it ignores them (:func:`ignore_in_worker`). A signal
    that arrives meanwhile is delivered to this process as the block ends."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, set(SIGNALS))
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def end_processes(processes: Iterable[Any], timeout: float = JOIN_TIMEOUT) -> None:
    """End ``processes`` (multiprocessing.Process): join each with ``timeout``, then terminate those
    still alive, join again, then kill. Bounded by three timeouts whatever the processes do."""
    processes = list(processes)
    for step in ("join", "terminate", "kill"):
        alive = []
        for p in processes:
            with contextlib.suppress(Exception):
                if p.is_alive():
                    alive.append(p)
        if not alive:
            return
        for p in alive:
            with contextlib.suppress(Exception):
                if step != "join":
                    getattr(p, step)()
        for p in alive:
            with contextlib.suppress(Exception):
                p.join(timeout / len(alive) if step == "join" else timeout)


def track_processes(owner: object, pids: Callable[[], Iterable[int]] | None) -> None:
    """Register ``pids()`` (a callable giving pids) as processes of ``owner`` that a second signal
    kills at once; None forgets them."""
    with _LOCK:
        if pids is None:
            _PROCESSES.pop(id(owner), None)
        else:
            _PROCESSES[id(owner)] = pids


def track_file(path: str | os.PathLike) -> None:
    """Register a temporary file that a second signal removes before the process exits."""
    with _LOCK:
        _FILES.add(os.fspath(path))


def untrack_file(path: str | os.PathLike) -> None:
    with _LOCK:
        _FILES.discard(os.fspath(path))


# -- temporaries that outlive a SIGKILL ---------------------------------------------------


#: The part of a temporary file's name that names its owner: ``.NAME.mhw-PID-XXXXXXXX.tmp.SUFFIX``
#: (:mod:`mhw._files`), or of a Zarr store being written, a folder ``.NAME.partial-PID``
#: (:class:`mhw.wavelets.chunked.ScaleStore`).
_OWNED = re.compile(r"\.mhw-(\d+)-[A-Za-z0-9_]+\.tmp|\.partial-(\d+)$")


def temporary_prefix(stem: str) -> str:
    """The prefix of a temporary file of this process for the output ``stem`` (for mkstemp)."""
    return f".{stem}.mhw-{os.getpid()}-"


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive
        return True
    return True


def sweep(folder: str | os.PathLike) -> list[Path]:
    """Remove the temporary files in ``folder`` whose owner process is dead (killed outright, where
    nothing could remove them); the files removed. A pid reused by a live process keeps its files
    until that one ends: a file is removed only when it cannot be in use."""
    removed: list[Path] = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        if not name.startswith("."):
            continue
        match = _OWNED.search(name)
        if match is None or _alive(int(match[1] or match[2])):
            continue
        path = Path(folder) / name
        with contextlib.suppress(OSError):
            if path.is_dir() and not path.is_symlink():
                import shutil

                shutil.rmtree(path)
            else:
                path.unlink()
            removed.append(path)
    return removed
