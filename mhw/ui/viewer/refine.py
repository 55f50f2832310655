"""When the viewer refines: once nothing has moved for :data:`REFINE_SECONDS`, in the window's thread.

A change shows the fast (spectral) field at once and schedules the library's; the window's and
the notebook's timers call :meth:`RefineMixin._tick`, which refines when the hand has stopped.
"""

from __future__ import annotations

import logging
import time

from mhw.ui.viewer.base import ViewerBase

log = logging.getLogger("mhw.ui.viewer")

#: Seconds without a change after which the fast (spectral) view is refined.
REFINE_SECONDS = 0.3
#: How often the window's timer looks whether to refine or to show a refinement.
TICK_SECONDS = 0.1


class RefineMixin(ViewerBase):
    """The :class:`mhw.ui.viewer.Viewer`'s refinement of the fast view when the hand stops."""

    def _schedule_refine(self) -> None:
        """Refine after ``refine_delay`` s without a change (the window's or the notebook's timer)."""
        delay = self.refine_delay or 0.0
        self._refine_at = time.monotonic() + delay
        scheduler = getattr(self, "_scheduler", None)
        if scheduler is not None:
            scheduler(delay)

    def refine(self) -> None:
        """Replace the fast view by the library's result now, in this thread (a no-op when it is final)."""
        if not getattr(self, "pending", False):
            return
        start = time.perf_counter()
        state = self._state()
        values, short = self._library_field(state)
        self._refined_state = (state, values, short)
        log.info("viewer: refined in %.0f ms", 1e3 * (time.perf_counter() - start))
        self.render()

    def _tick(self) -> bool:
        """The timers' work: refine once the hand has stopped for ``refine_delay``. It runs in the
        window's thread (a thread of its own would starve VTK's event loop, and the slider would
        freeze while the hybrid runs). True while a refinement is still to come."""
        due = getattr(self, "_refine_at", None)
        if not getattr(self, "pending", False) or due is None:
            return False
        if time.monotonic() < due:
            return True
        self._refine_at = None
        self.refine()
        return False
