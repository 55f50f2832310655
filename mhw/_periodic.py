"""A function called every few seconds on a background thread while a ``with`` block runs.

One place for the two samplers mhw keeps: the clock of a long solve's progress bar
(:mod:`mhw.spectral.eigen`) and a batch task's peak memory (:mod:`mhw.batch.worker`). It imports nothing
else of mhw.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TypeVar

_P = TypeVar("_P", bound="Periodic")


class Periodic:
    """``tick()`` every ``interval`` seconds on a daemon thread while the block runs; with
    ``final``, once more when it ends (a sample of the block's last moment)."""

    def __init__(self, tick: Callable[[], object], interval: float, *, final: bool = False,
                 name: str = "mhw-periodic") -> None:
        self.tick, self.interval, self.final = tick, interval, final
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(self.interval):
            self.tick()

    def __enter__(self: _P) -> _P:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        if self.final:
            self.tick()
