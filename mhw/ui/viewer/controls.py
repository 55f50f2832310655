"""The viewer's desktop controls: the t slider, the keys, the up and front buttons, picking by a click.

Each control calls one of :class:`mhw.ui.viewer.Viewer`'s plain methods (``set_log_t``,
``cycle_kernel``, ``cycle_mode``, ``cycle_up``, ``cycle_front``, ``pick``), as scripts and the
Jupyter controls do.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from mhw.errors import InputError
from mhw.ui.plot import add_title
from mhw.ui.viewer.base import ViewerBase
from mhw.ui.viewer.refine import REFINE_SECONDS, TICK_SECONDS

if TYPE_CHECKING:
    from scipy.spatial import cKDTree
    from vtkmodules.vtkRenderingCore import vtkRenderWindowInteractor

log = logging.getLogger("mhw.ui.viewer")

#: The axes u and f turn through (up, then the side that faces the viewer).
AXES = ("+y", "+z", "+x", "-y", "-z", "-x")
HELP = ("drag: rotate   click or p: move the centre   k: kernel   m: what is shown   slider: t   "
        "u / f: turn up / front")
#: Above this many vertices the slider recomputes on release only, not while it moves (eigen-free).
LIVE_SLIDER_LIMIT = 200_000
#: A press and release closer than this (pixels) is a click, not a drag.
CLICK_PIXELS = 3


class ControlsMixin(ViewerBase):
    """The :class:`mhw.ui.viewer.Viewer`'s camera turns, picking, and the desktop widgets."""

    def _camera_axes(self) -> tuple[str, str]:
        """The signed axes nearest the camera's up and the side that faces it now."""
        cam = self.plotter.camera
        up = np.asarray(cam.up, dtype=np.float64)
        toward = np.asarray(cam.position, dtype=np.float64) - np.asarray(cam.focal_point, dtype=np.float64)

        def nearest(direction: npt.NDArray[np.float64], besides: int | None = None) -> tuple[int, str]:
            v = np.array(direction)
            if besides is not None:
                v[besides] = 0.0
            i = int(np.argmax(np.abs(v)))
            return i, ("+" if v[i] >= 0 else "-") + "xyz"[i]

        i, u = nearest(up)
        return u, nearest(toward, besides=i)[1]

    def _turn(self, up: str, front: str) -> None:
        self.up, self.front = up, front
        self._orient(up, front, self.center)
        log.info("viewer: up=%s front=%s", up, front)
        self.plotter.render()

    def cycle_up(self) -> None:
        """Turn the axis that points up the screen to the next of :data:`AXES` (not along the front)."""
        up, front = self._camera_axes()
        i = AXES.index(up)
        nxt = next(a for a in AXES[i + 1:] + AXES[:i] if a[1] != front[1])
        self._turn(nxt, front)

    def cycle_front(self) -> None:
        """Turn the side that faces the viewer to the next of :data:`AXES` (not along up)."""
        up, front = self._camera_axes()
        i = AXES.index(front)
        nxt = next(a for a in AXES[i + 1:] + AXES[:i] if a[1] != up[1])
        self._turn(up, nxt)

    def pick(self, point_or_vertex: int | npt.ArrayLike) -> None:
        """Move the kernel's centre to a vertex index or to the vertex nearest a 3D point
        (in keypoints mode: name the keypoint nearest it)."""
        p = np.asarray(point_or_vertex)
        if p.ndim == 0:
            c = int(p)
        else:  # the full mesh's vertex, also when the surface is drawn decimated
            c = int(self._tree().query(np.asarray(p, dtype=np.float64).reshape(-1)[:3])[1])
        if not 0 <= c < self.mesh.n_vertices:
            raise InputError(f"center must be a vertex index in 0..{self.mesh.n_vertices - 1}")
        self.center = c
        self._named = c if self.mode == "keypoints" else None
        self.render()

    def _tree(self) -> cKDTree:
        if getattr(self, "_kdtree", None) is None:
            from scipy.spatial import cKDTree

            self._kdtree = cKDTree(self.mesh.vertices)
        return self._kdtree

    def pick_at_pixel(self, x: int, y: int) -> bool:
        """Move the centre to the surface point under display pixel (x, y); False off the surface."""
        from vtkmodules.vtkRenderingCore import vtkCellPicker

        picker = vtkCellPicker()
        picker.SetTolerance(0.0005)
        picker.PickFromListOn()
        picker.AddPickList(self._surface)
        if not picker.Pick(x, y, 0, self.plotter.renderer) or picker.GetCellId() < 0:
            log.info("viewer: nothing under pixel (%d, %d)", x, y)
            return False
        self.pick(np.array(picker.GetPickPosition()))
        return True

    def add_widgets(self) -> None:
        """The t slider, the keys k, m, p, u and f, two buttons for up and front, picking by a
        click, and the timer that refines the fast view when the hand stops."""
        p = self.plotter
        lo, hi = self.t_range
        live = self._fast is not None or self.mesh.n_vertices <= LIVE_SLIDER_LIMIT
        self._slider = p.add_slider_widget(
            self.set_log_t, [math.log10(lo), math.log10(hi)],
            value=math.log10(min(max(self.t, lo), hi)), title=f"t = {self.t:.3g}",
            pointa=(0.1, 0.1), pointb=(0.6, 0.1), color="black", style="modern",
            interaction_event="always" if live else "end", title_height=0.025)
        self._slider.GetSliderRepresentation().SetShowSliderLabel(False)  # it would show log10 t
        for key, action in (("k", self.cycle_kernel), ("m", self.cycle_mode), ("p", self._pick_under_pointer),
                            ("u", self.cycle_up), ("f", self.cycle_front)):
            p.add_key_event(key, action)
        size = 22
        w, h = p.window_size
        for i, (label, action) in enumerate((("up", self.cycle_up), ("front", self.cycle_front))):
            x = int(w * 0.70) + i * (size + 60)
            p.add_checkbox_button_widget(lambda _on, act=action: act(), size=size, position=(x, int(h * 0.08)),
                                         color_on="lightgray", color_off="lightgray", background_color="gray")
            add_title(p, label, position=(x + size + 4, int(h * 0.08) + 4), font_size=8, name=f"button-{label}")
        self._help = add_title(p, HELP, position=(0.01, 0.01), viewport=True, font_size=8, name="help")
        self._observe_clicks()
        if p.iren is not None:
            # VTK's own 'p', 'f' and 'u' (CharEvents) pick, fly or call the user; ours are KeyPressEvents,
            # so the char is blanked before the style sees it.
            p.iren.interactor.AddObserver("CharEvent", self._blank_char, 1.0)
            p.iren.interactor.AddObserver("TimerEvent", self._on_timer)
            p.iren.interactor.CreateRepeatingTimer(int(1e3 * TICK_SECONDS))
            self.refine_delay = self.refine_delay or REFINE_SECONDS
        self.render()

    def _on_timer(self, _interactor: object, _event: str) -> None:
        self._tick()

    def _observe_clicks(self) -> None:
        """A click (press and release in one place) picks; a drag is left to the camera."""
        iren = self.plotter.iren
        if iren is not None:
            iren.add_observer("LeftButtonPressEvent", self._on_press)
            iren.add_observer("LeftButtonReleaseEvent", self._on_release)

    def _blank_char(self, interactor: vtkRenderWindowInteractor, _event: str) -> None:
        if interactor.GetKeyCode() in ("p", "P", "f", "F", "u", "U"):
            interactor.SetKeyCode("\0")

    def _event_position(self) -> tuple[int, int] | None:
        """The display pixel of the interactor's last event (None once the window is closed)."""
        iren = self.plotter.iren
        if iren is None:
            return None
        x, y = iren.interactor.GetEventPosition()
        return int(x), int(y)

    def _on_press(self, *_args: object) -> None:
        self._press_at = self._event_position()

    def _on_release(self, *_args: object) -> None:
        start: tuple[int, int] | None = getattr(self, "_press_at", None)
        self._press_at = None
        end = self._event_position()
        if start is None or end is None:
            return
        x, y = end
        if abs(x - start[0]) <= CLICK_PIXELS and abs(y - start[1]) <= CLICK_PIXELS:
            self.pick_at_pixel(x, y)

    def _pick_under_pointer(self) -> None:
        at = self._event_position()
        if at is not None:
            self.pick_at_pixel(*at)
