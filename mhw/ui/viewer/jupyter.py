"""The viewer in Jupyter: ipywidgets controls above pyvista's trame view, and the notebook's timer.

The buttons take the place of the desktop keys (the browser keeps keys for itself) and call the
same methods; the kernel's asyncio loop drives the refinement when the hand stops.
"""

from __future__ import annotations

import contextlib
import html
import io
import math
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

from mhw.errors import MhwError
from mhw.ui.viewer.base import ViewerBase
from mhw.ui.viewer.fields import KERNELS, MODES
from mhw.ui.viewer.refine import REFINE_SECONDS, TICK_SECONDS

if TYPE_CHECKING:
    import ipywidgets

_T = TypeVar("_T")


class JupyterMixin(ViewerBase):
    """The :class:`mhw.ui.viewer.Viewer`'s widget, its timer and its display as a cell's last line."""

    def _ipython_display_(self) -> None:
        """As a cell's last line: nothing under the widget :func:`mhw.view` has just shown; the widget
        for a viewer made in code; in a later cell the current state (never a stale one)."""
        from IPython.display import display

        shell = sys.modules["IPython"].get_ipython()
        count = getattr(shell, "execution_count", None)
        if getattr(self, "_widget", None) is None:
            display(self.widget())
        elif count != getattr(self, "_shown_in", None):
            display({"text/plain": repr(self)}, raw=True)

    _widget: ipywidgets.VBox | None

    def widget(self) -> ipywidgets.VBox:
        """An ipywidgets box: controls for t, kernel, mode and centre above pyvista's trame view.

        Needs the ``notebook`` extra (``pip install "mhw[notebook]"``). The buttons take the
        place of the desktop keys (the browser does not pass keys to the view) and call the
        same methods; in the 3D view a drag rotates and a click moves the centre. The status
        line under the buttons says what is shown and whether it is being refined. Made once:
        the same box again on later calls.
        """
        if getattr(self, "_widget", None) is not None:
            return self._widget
        try:
            import ipywidgets as w
        except ImportError:
            raise MhwError('the Jupyter viewer needs ipywidgets and trame: '
                           'pip install "mhw[notebook]"') from None
        lo, hi = self.t_range
        t_slider = w.FloatLogSlider(value=min(max(self.t, lo), hi), base=10, min=math.log10(lo),
                                    max=math.log10(hi), step=0.01, description="t",
                                    readout_format=".3g", continuous_update=False)
        kernel = w.ToggleButtons(options=list(KERNELS), value=self.kernel, description="kernel")
        mode = w.ToggleButtons(options=list(MODES), value=self.mode, description="show")
        center = w.BoundedIntText(value=self.center, min=0, max=self.mesh.n_vertices - 1,
                                  description="centre")
        status = w.HTML()
        self._title.SetVisibility(False)  # the status line says it; trame's menu would cover it
        self._status.SetVisibility(False)
        self._observe_clicks()  # trame sends the browser's mouse to this interactor; keys it keeps
        # trame-vtklocal prints "Using wasm_dir: …" when pyvista starts its trame server
        # (see mhw.ui.display._no_wasm_download): not a line for the user's notebook
        with contextlib.redirect_stdout(io.StringIO()):
            view3d = self.plotter.show(jupyter_backend="trame", return_viewer=True)
        trame_viewer = getattr(view3d, "viewer", None)
        syncing: list[bool] = []

        def sync() -> None:
            syncing.append(True)
            try:
                t_slider.value, kernel.value, mode.value = self.t, self.kernel, self.mode
                center.value = self.center
                lines = [html.escape(line) for line in (self.title + "\n" + self.status).strip().split("\n")]
                status.value = "<br>".join(f"<code>{line}</code>" for line in lines)
            finally:
                syncing.pop()
            if trame_viewer is not None:
                trame_viewer.update()

        def on(handler: Callable[[_T], None]) -> Callable[[dict[str, Any]], None]:
            def callback(change: dict[str, Any]) -> None:  # traitlets' change: "new", "old", "owner", ...
                if not syncing:
                    handler(change["new"])
            return callback

        t_slider.observe(on(self.set_t), names="value")
        kernel.observe(on(self.set_kernel), names="value")
        mode.observe(on(self.set_mode), names="value")
        center.observe(on(self.pick), names="value")
        self._listeners.append(sync)
        self.refine_delay, self._scheduler = REFINE_SECONDS, self._event_loop_timer
        sync()
        if self.pending:
            self._schedule_refine()
        self._widget = w.VBox([w.HBox([t_slider, center]), kernel, mode, status, view3d])
        shell = sys.modules["IPython"].get_ipython() if "IPython" in sys.modules else None
        self._shown_in = getattr(shell, "execution_count", None)
        return self._widget

    def _event_loop_timer(self, seconds: float) -> None:
        """The notebook's timer: the kernel's asyncio loop calls :meth:`_tick` (in its thread) until
        nothing is left to wait for."""
        import asyncio

        if getattr(self, "_ticking", False):
            return
        try:
            loop = asyncio.get_event_loop()
        except RuntimeError:  # no loop in this thread: refine now
            self.refine()
            return

        def tick() -> None:
            if self._tick():
                loop.call_later(TICK_SECONDS, tick)
            else:
                self._ticking = False

        self._ticking = True
        loop.call_later(TICK_SECONDS, tick)
