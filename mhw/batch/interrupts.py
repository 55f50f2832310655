"""A clean Ctrl-C in a batch: deferred while a file or a cluster is half made, blocked in the workers."""

from __future__ import annotations

import contextlib
import logging
import signal
import threading
from collections.abc import Iterable, Iterator
from types import FrameType

from mhw import _stop

__all__ = []

@contextlib.contextmanager
def _interrupt_deferred() -> Iterator[None]:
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
    caught: list[int] = []

    def note(sig: int, frame: FrameType | None) -> None:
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
def _sigint_blocked() -> Iterator[None]:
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
def _quiet_logs(names: Iterable[str] = ("distributed", "tornado", "bokeh")) -> Iterator[None]:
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
