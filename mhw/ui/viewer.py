"""The interactive pyvista viewer: ``mhw.view(mesh)`` and ``mhw view FILE``.

What a person can do, on the desktop:

- drag the **t slider** (bottom; log scale, its title shows t);
- press **k** to cycle the kernel (heat, Mexican hat, biharmonic) and **m** to
  cycle what is shown (the kernel at the centre vertex, the CWT magnitude of
  the coordinates, the mean curvature, the keypoints);
- **click** on the surface (press and release without moving) or press **p**
  with the mouse over it to move the kernel's centre there; dragging rotates;
  **q** closes it.

Without a display it says so and exits 2 (use ``--screenshot``, or ``xvfb-run``). A spectrum is
passed as a keyword (``mhw.view(mesh, spectrum=s)``). A mesh of more than 400,000 faces
(``DISPLAY_FACES``) is drawn decimated (VTK's quadric decimation); every value and every pick stays
on the full mesh (its timings at 799,506 vertices are in benchmarks/README.md, bench_large.py).

In Jupyter (``pip install "mhw[notebook]"``: JupyterLab, ipywidgets and pyvista's trame backend,
``pyvista[jupyter]``) the same state is driven by ipywidgets above pyvista's trame widget: a t
slider, the kernel and what is shown as buttons (they take the place of the desktop keys, which the
browser keeps for itself), the centre vertex as a number, and a click on the surface moves the
centre; the 3D view rotates on drag in the browser. The state is on the returned object
(``v = mhw.view(mesh)``; ``v.kernel``, ``v.t``, ``v.center``). Every :mod:`mhw.ui.plot` figure's
``.show()`` is an interactive widget there too; executed without a browser
(``PYVISTA_JUPYTER_BACKEND=static jupyter nbconvert --execute``) the same figures are pictures.
trame-pyvista also brings trame-vtklocal, which downloads VTK's WebAssembly build in every session
for a "wasm" mode mhw does not use (offline, a traceback in the notebook): importing mhw points
``VTK_WASM_DIR_OVERRIDE`` at an empty folder so that nothing is fetched; set it yourself to use
that mode. Figures stand the mesh upright with ``up`` (default ``"y"``, the OBJ convention) and
``front`` (default ``"+z"``); scans are often z-up (``up="z", front="-y"``).

The scene is built once and every change updates it in place (scalars,
colour range, titles, the centre ball): VTK widgets such as the slider keep
pointers into the renderer, so actors are never removed under them (removing
them was a segmentation fault on the first click). Every state change is
logged on the ``mhw.ui.viewer`` logger (``mhw -v view`` prints it), so a test
that drives the real window can read what happened.
"""

from __future__ import annotations

import contextlib
import html
import io
import logging
import math
import os
import sys

import numpy as np

from mhw.apps.curvature import mean_curvature
from mhw.apps.features import detect_features
from mhw.apps.pipeline import spectrum_for
from mhw.errors import InputError, InputTypeError, MhwError, accuracy_warnings_ignored, remedy
from mhw.mesh.mesh import Mesh
from mhw.spectral.harmonics import Spectrum
from mhw.ui.plot import (
    DIVERGING,
    SEQUENTIAL,
    add_title,
    feature_glyphs,
    new_plotter,
    orient,
    screenshot,
    symmetric_range,
    use_font,
    vtk_text,
)
from mhw.wavelets.kernels import biharmonic, heat, mexican_hat
from mhw.wavelets.transforms import convolve, cwt, kernel_rows

__all__ = ["Viewer", "view", "KERNELS", "MODES", "has_display", "in_jupyter"]

log = logging.getLogger("mhw.ui.viewer")

KERNELS = {"heat": heat, "mexican_hat": mexican_hat, "biharmonic": biharmonic}
MODES = ("kernel", "cwt", "curvature", "keypoints")
HELP = "drag: rotate   click or p: move the centre   k: kernel   m: what is shown   slider: t"
#: Above this many vertices the slider recomputes on release only, not while it moves.
LIVE_SLIDER_LIMIT = 200_000
#: A press and release closer than this (pixels) is a click, not a drag.
CLICK_PIXELS = 3


def in_jupyter() -> bool:
    """True inside a Jupyter (IPython) kernel."""
    shell = sys.modules.get("IPython")
    if shell is None:
        return False
    ip = shell.get_ipython()
    return ip is not None and hasattr(ip, "kernel")


def has_display() -> bool:
    """Whether a desktop window can open (an X or Wayland display on Linux)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


#: The most faces the viewer draws; a larger mesh is shown decimated (see :class:`Viewer`).
DISPLAY_FACES = 400_000


class Viewer:
    """State and callbacks of the interactive viewer.

    Parameters
    ----------
    mesh : Mesh
    spectrum : Spectrum, optional
        Made (through the spectral cache) with ``k`` pairs if not given
        (:func:`mhw.apps.pipeline.spectrum_for`).
    t : float
        Initial scale (normalized units).
    kernel : {"heat", "mexican_hat", "biharmonic"}
    mode : {"kernel", "cwt", "curvature", "keypoints"}
    center : int
        Vertex index of the kernel's centre.
    laplacian : str
        The operator, when the spectrum is made here (see :func:`mhw.laplace_beltrami`).
    up, front : str
        The camera (see :func:`mhw.ui.plot.orient`): ``up="z", front="-y"`` for z-up scans.
    off_screen : bool
        Render without a window (for tests and screenshots).
    display_faces : int
        Above this many faces the surface is drawn decimated (VTK's quadric decimation)
        so that the window stays responsive; every value is still computed on the full
        mesh, a display vertex shows its nearest full vertex's value, and a click picks
        the full mesh's vertex nearest the point clicked.

    On a mesh whose eigenbasis would not fit or take too long (:func:`mhw.apps.pipeline.spectrum_for`)
    the viewer is eigen-free: ``spectrum.k`` is then 0.

    The callbacks (``set_t``, ``set_kernel``, ``set_mode``, ``pick``,
    ``cycle_kernel``, ``cycle_mode``) are plain methods: the widgets, the
    keys, the Jupyter controls and scripts all call them.
    """

    def __init__(self, mesh: Mesh, *, spectrum: Spectrum | None = None, k: int = 300,
                 t: float = 20.0, kernel: str = "mexican_hat", mode: str = "kernel",
                 center: int = 0, off_screen: bool | None = None, cache=True,
                 laplacian: str = "cotan", up="y", front="+z",
                 window_size=(900, 700), notebook: bool = False,
                 display_faces: int = DISPLAY_FACES) -> None:
        if not isinstance(mesh, Mesh):
            raise InputTypeError(f"Viewer expects an mhw.Mesh, got {type(mesh).__name__}")
        if spectrum is None:
            spectrum = spectrum_for(mesh, k=k, laplacian=laplacian, cache=cache)
        elif not isinstance(spectrum, Spectrum):
            raise InputTypeError(f"Viewer's spectrum must be an mhw.Spectrum ({remedy('spectrum')}), got "
                                 f"{type(spectrum).__name__}")
        self.mesh, self.spectrum = mesh, spectrum
        self.up, self.front = up, front
        self.t = float(t)
        self.kernel = kernel
        self.mode = mode
        self.center = int(center)
        self.features = None
        self._listeners: list = []
        self.display_faces = int(display_faces)
        self._check()
        self.plotter = new_plotter(off_screen=off_screen, window_size=window_size,
                                   notebook=notebook)
        self._build_scene()
        self.render()

    def __repr__(self) -> str:
        return (f"Viewer({self.mesh.n_vertices} vertices, {self.spectrum.describe()}: kernel={self.kernel!r}, "
                f"mode={self.mode!r}, center={self.center}, t={self.t:.4g})")

    # -- what is shown ---------------------------------------------------------
    @property
    def t_range(self) -> tuple[float, float]:
        """Scales the slider offers: from the smallest the pairs resolve to λ_1·t = 10
        (eigen-free: from t = 0.5, a vertex's ring, to Weyl's 10/λ_1 ≈ area)."""
        if self.spectrum.k == 0:
            area = float(self.spectrum.mass.sum())
            return 0.5, max(area / (4 * math.pi) * 10.0 / 3.0, 5.0)
        lam = self.spectrum.values
        nonzero = lam[self.spectrum.zero_count:]
        lam1 = float(nonzero[0]) if nonzero.size else 1.0
        lo = math.log(100.0) / float(lam[-1]) / 4
        return lo, max(10.0 / lam1, lo * 10)

    def _check(self) -> None:
        if self.kernel not in KERNELS:
            raise InputError(f"kernel must be one of {', '.join(KERNELS)}, got {self.kernel!r}")
        if self.mode not in MODES:
            raise InputError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if not 0 <= self.center < self.mesh.n_vertices:
            raise InputError(f"center must be a vertex index in 0..{self.mesh.n_vertices - 1}")

    def field(self) -> tuple[np.ndarray, str]:
        """The scalars of the current state (n,) and a title."""
        s, m, t = self.spectrum, self.mesh, self.t
        with accuracy_warnings_ignored():
            if self.mode == "kernel":
                values = kernel_rows(s, KERNELS[self.kernel](t), self.center)
                return values, f"{self.kernel} at vertex {self.center}, t = {t:.4g}"
            if self.mode == "cwt":
                if self.kernel == "heat":
                    w = convolve(s, m.vertices, heat(t)) - m.vertices
                    return np.linalg.norm(w, axis=1), f"‖h_t * v − v‖, t = {t:.4g}"
                order = 1 if self.kernel == "mexican_hat" else 2
                w = cwt(s, m.vertices, [t], order=order).coefficients[0]
                return np.linalg.norm(w, axis=1), f"‖W_v(x, t)‖, {self.kernel}, t = {t:.4g}"
            if self.mode == "curvature":
                return mean_curvature(s, m, t), f"mean curvature, t = {t:.4g}"
        return np.zeros(m.n_vertices), "keypoints"

    def _build_scene(self) -> None:
        """Every actor, once: the surface, its scalar bar, the title, the centre ball, the help."""
        import pyvista as pv

        p = self.plotter
        self._poly, self._shown = display_surface(self.mesh, self.display_faces)
        self._poly.point_data["values"] = np.zeros(self._poly.n_points)
        smooth = self.mesh.dim == 2
        self._surface = p.add_mesh(
            self._poly, scalars="values", cmap=DIVERGING, clim=(-1.0, 1.0), name="surface",
            smooth_shading=smooth, split_sharp_edges=smooth, show_scalar_bar=True,
            scalar_bar_args={"title": "", "color": "black", "vertical": True,
                             "position_x": 0.88, "position_y": 0.2, "height": 0.6, "width": 0.06,
                             "fmt": "%.3g"})
        self._scalar_bar = next(iter(p.scalar_bars.values()))
        use_font(self._scalar_bar.GetTitleTextProperty(), self._scalar_bar.GetLabelTextProperty())
        self._title = add_title(p, "", position=(0.01, 0.95), viewport=True, font_size=11)
        diag = float(np.linalg.norm(np.ptp(self.mesh.vertices, axis=0)))
        self._ball_shape = pv.Sphere(radius=0.015 * diag, center=(0.0, 0.0, 0.0))
        self._ball_base = np.array(self._ball_shape.points)
        self._ball = p.add_mesh(self._ball_shape, color="black", name="center", pickable=False)
        self._features_actor = None
        self._help = None
        orient(p, self.mesh, self.up, self.front)

    def _show_features(self, visible: bool) -> None:
        if visible and self._features_actor is None:
            with accuracy_warnings_ignored():
                self.features = detect_features(self.spectrum, self.mesh)
            glyphs = feature_glyphs(self.mesh, self.features)
            if glyphs is not None:
                self._features_actor = self.plotter.add_mesh(glyphs, color="limegreen",
                                                             name="features", pickable=False)
        if self._features_actor is not None:
            self._features_actor.SetVisibility(bool(visible))

    def render(self) -> None:
        """Update the scene in place for the current state and redraw it.

        Only the kernel mode depends on the centre: in the others a click that moves the
        centre reuses the field (on a large mesh eigen-free fields take seconds)."""
        state = (self.mode, self.kernel, self.t, None if self.mode != "kernel" else self.center)
        if getattr(self, "_field_state", None) == state:
            values, title = self._field
        else:
            values, title = self.field()
            self._field_state, self._field = state, (values, title)
        self.values = values
        keypoints = self.mode == "keypoints"
        self._show_features(keypoints)
        if keypoints:
            title = f"{len(self.features)} keypoints"
        mapper = self._surface.mapper
        mapper.scalar_visibility = not keypoints
        self._scalar_bar.SetVisibility(not keypoints)
        if not keypoints:
            self._poly.point_data["values"][:] = values if self._shown is None else values[self._shown]
            self._poly.point_data["values"].Modified()
            signed = bool(values.min() < 0 < values.max())
            if signed:
                clim = symmetric_range(values)
            else:
                lo, hi = float(values.min()), float(values.max())
                clim = (lo, hi if hi > lo else lo + 1.0)
            mapper.lookup_table.cmap = DIVERGING if signed else SEQUENTIAL
            mapper.scalar_range = clim
        self._ball.SetVisibility(self.mode == "kernel")
        self._ball_shape.points[:] = self._ball_base + self.mesh.vertices[self.center]
        self._ball_shape.Modified()
        self.title = title
        self._title.input = vtk_text(title)
        if getattr(self, "_slider", None) is not None:
            self._slider.GetRepresentation().SetTitleText(f"t = {self.t:.3g}")
        self.plotter.render()
        log.info("viewer: kernel=%s mode=%s center=%d t=%.6g", self.kernel, self.mode,
                 self.center, self.t)
        for listener in self._listeners:
            listener()

    # -- callbacks (plain methods: tests drive them) ----------------------------
    def set_t(self, t: float) -> None:
        t = float(t)
        if not (math.isfinite(t) and t > 0):
            raise InputError(f"t must be a positive number, got {t}")
        self.t = t
        self.render()

    def set_log_t(self, log10_t: float) -> None:
        """The slider's callback: t = 10**value."""
        self.set_t(10.0 ** float(log10_t))

    def _set(self, attribute: str, value) -> None:
        """Set one piece of state, keep the old value if it is refused, and redraw."""
        old = getattr(self, attribute)
        setattr(self, attribute, value)
        try:
            self._check()
        except InputError:
            setattr(self, attribute, old)
            raise
        self.render()

    def set_kernel(self, name: str) -> None:
        self._set("kernel", name)

    def set_mode(self, name: str) -> None:
        self._set("mode", name)

    def cycle_kernel(self) -> None:
        names = list(KERNELS)
        self.set_kernel(names[(names.index(self.kernel) + 1) % len(names)])

    def cycle_mode(self) -> None:
        self.set_mode(MODES[(MODES.index(self.mode) + 1) % len(MODES)])

    def pick(self, point_or_vertex) -> None:
        """Move the kernel's centre to a vertex index or to the vertex nearest a 3D point."""
        p = np.asarray(point_or_vertex)
        if p.ndim == 0:
            c = int(p)
        else:  # the full mesh's vertex, also when the surface is drawn decimated
            c = int(self._tree().query(np.asarray(p, dtype=np.float64).reshape(-1)[:3])[1])
        if not 0 <= c < self.mesh.n_vertices:
            raise InputError(f"center must be a vertex index in 0..{self.mesh.n_vertices - 1}")
        self.center = c
        self.render()

    def _tree(self):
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

    def screenshot(self, path) -> str:
        return screenshot(self.plotter, path)

    # -- desktop widgets -----------------------------------------------------------
    def add_widgets(self) -> None:
        """The t slider, the keys k, m and p, and picking by a click."""
        p = self.plotter
        lo, hi = self.t_range
        live = self.mesh.n_vertices <= LIVE_SLIDER_LIMIT
        self._slider = p.add_slider_widget(
            self.set_log_t, [math.log10(lo), math.log10(hi)],
            value=math.log10(min(max(self.t, lo), hi)), title=f"t = {self.t:.3g}",
            pointa=(0.1, 0.1), pointb=(0.6, 0.1), color="black", style="modern",
            interaction_event="always" if live else "end", title_height=0.025)
        self._slider.GetRepresentation().SetShowSliderLabel(False)  # it would show log10 t
        p.add_key_event("k", self.cycle_kernel)
        p.add_key_event("m", self.cycle_mode)
        p.add_key_event("p", self._pick_under_pointer)
        self._help = add_title(p, HELP, position=(0.01, 0.01), viewport=True, font_size=8, name="help")
        self._observe_clicks()
        if p.iren is not None:
            # VTK's own 'p' (a CharEvent) picks through the style and draws a red box around the
            # whole actor; our 'p' is a KeyPressEvent, so the char is blanked before the style sees it.
            p.iren.interactor.AddObserver("CharEvent", self._blank_p_char, 1.0)
        self.render()

    def _observe_clicks(self) -> None:
        """A click (press and release in one place) picks; a drag is left to the camera."""
        iren = self.plotter.iren
        if iren is not None:
            iren.add_observer("LeftButtonPressEvent", self._on_press)
            iren.add_observer("LeftButtonReleaseEvent", self._on_release)

    def _blank_p_char(self, interactor, _event) -> None:
        if interactor.GetKeyCode() in ("p", "P"):
            interactor.SetKeyCode("\0")

    def _event_position(self) -> tuple[int, int]:
        x, y = self.plotter.iren.interactor.GetEventPosition()
        return int(x), int(y)

    def _on_press(self, *_args) -> None:
        self._press_at = self._event_position()

    def _on_release(self, *_args) -> None:
        start = getattr(self, "_press_at", None)
        self._press_at = None
        if start is None:
            return
        x, y = self._event_position()
        if abs(x - start[0]) <= CLICK_PIXELS and abs(y - start[1]) <= CLICK_PIXELS:
            self.pick_at_pixel(x, y)

    def _pick_under_pointer(self) -> None:
        self.pick_at_pixel(*self._event_position())

    # -- Jupyter ------------------------------------------------------------------------
    def widget(self):
        """An ipywidgets box: controls for t, kernel, mode and centre above pyvista's trame view.

        Needs the ``notebook`` extra (``pip install "mhw[notebook]"``). The buttons take the
        place of the desktop keys (the browser does not pass keys to the view) and call the
        same methods; in the 3D view a drag rotates and a click moves the centre.
        """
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
        self._observe_clicks()  # trame sends the browser's mouse to this interactor; keys it keeps
        # trame-vtklocal prints "Using wasm_dir: …" when pyvista starts its trame server
        # (see mhw.ui.plot._no_wasm_download): not a line for the user's notebook
        with contextlib.redirect_stdout(io.StringIO()):
            view3d = self.plotter.show(jupyter_backend="trame", return_viewer=True)
        trame_viewer = getattr(view3d, "viewer", None)
        syncing = []

        def sync() -> None:
            syncing.append(True)
            try:
                t_slider.value, kernel.value, mode.value = self.t, self.kernel, self.mode
                center.value = self.center
                status.value = f"<code>{html.escape(self.title)}</code>"
            finally:
                syncing.pop()
            if trame_viewer is not None:
                trame_viewer.update()

        def on(handler):
            def callback(change):
                if not syncing:
                    handler(change["new"])
            return callback

        t_slider.observe(on(self.set_t), names="value")
        kernel.observe(on(self.set_kernel), names="value")
        mode.observe(on(self.set_mode), names="value")
        center.observe(on(self.pick), names="value")
        self._listeners.append(sync)
        sync()
        return w.VBox([w.HBox([t_slider, center]), kernel, mode, status, view3d])


def display_surface(mesh: Mesh, max_faces: int = DISPLAY_FACES):
    """``(polydata, shown)``: the mesh as drawn, and for each drawn vertex the index of the
    full mesh's vertex whose value it shows (None when the mesh is drawn whole)."""
    poly = mesh.to_pyvista()
    if mesh.dim != 2 or mesh.n_faces <= max_faces:
        return poly, None
    from scipy.spatial import cKDTree

    reduced = poly.decimate(1.0 - max_faces / mesh.n_faces)
    log.info("viewer: %d faces drawn decimated to %d", mesh.n_faces, reduced.n_cells)
    shown = cKDTree(mesh.vertices).query(np.asarray(reduced.points, dtype=np.float64))[1]
    return reduced, shown.astype(np.int64)


def view(mesh: Mesh, *, spectrum: Spectrum | None = None, show: bool = True, **kw) -> Viewer:
    """Open the interactive viewer on ``mesh`` (see :class:`Viewer` for the options).

    On the desktop this opens a window (it needs a display: on a machine without
    one, use ``Viewer(..., off_screen=True).screenshot(path)`` or ``xvfb-run``); in
    Jupyter it displays the controls and the 3D widget in the notebook.
    Returns the :class:`Viewer`, whose state (``t``, ``kernel``, ``mode``,
    ``center``) can be read and set from code.
    """
    if show and in_jupyter():
        from IPython.display import display

        v = Viewer(mesh, spectrum=spectrum, notebook=True, **kw)
        display(v.widget())
        return v
    if show and not kw.get("off_screen") and not has_display():
        raise MhwError("no display to open the viewer's window on (DISPLAY is not set); run it "
                       "under a desktop session or 'xvfb-run', or save a picture instead "
                       "(mhw view FILE --screenshot out.png)")
    v = Viewer(mesh, spectrum=spectrum, **kw)
    v.add_widgets()
    if show:
        v.plotter.show()
    return v
