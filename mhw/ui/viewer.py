"""The interactive pyvista viewer: ``mhw.view(mesh)`` and ``mhw view FILE``.

What a person can do, on the desktop:

- drag the **t slider** (bottom; log scale over the scales where the fields change, the paper's
  t = 10 … 640 cut at Sun et al.'s 4 ln 10 / λ_2, beyond which every field is flat; its title shows t);
- press **k** to cycle the kernel (heat, Mexican hat, biharmonic) and **m** to
  cycle what is shown (the kernel at the centre vertex, the CWT magnitude of
  the coordinates, the mean curvature, the keypoints);
- **click** on the surface (press and release without moving) or press **p**
  with the mouse over it to move the kernel's centre there; dragging rotates;
- press **u** to turn which axis is up and **f** to turn which side faces you (the hint at the
  bottom says so); **q** closes it.

In keypoints mode the slider keeps the keypoints found at scale t and coarser, t taken down to the
nearest scale searched (all of them at its left end, or when none is that coarse), each drawn as
``mhw features --screenshot`` draws it (:mod:`mhw.ui.balls`), and a click or **p** names the
keypoint nearest the point. They are :func:`mhw.detect_features`' with its defaults: those of
``mhw features``, over scales the slider covers.

**Keeping up.** What depends on neither t nor the centre is computed once: the eigenvectors in
memory, the coordinates' coefficients Φᵀ M v, the normals, the actors. A change of t, kernel,
mode or centre then costs one matrix–vector product with Φ (a few milliseconds at 50,000
vertices), an in-place update of the scalars and one render. That fast view is the spectral
(truncated) field; where the pairs leave out more than the accuracy asks (small t), the
viewer says so on screen ("refining when the hand stops") and, once nothing has moved for
:data:`REFINE_SECONDS`, shows the library's result (:func:`mhw.apply_kernel`'s ``"hybrid"``
route: the pairs and the rest eigen-free, with its proven bound; never a new solve for more
pairs). The refinement holds the window while it runs (1-3 s at small t on 50,000 vertices,
``benchmarks/bench_viewer.py``): a drag that resumes then waits for it. The keypoints are found at the
first switch to that mode (a few seconds on 50,000 vertices). Whether the pairs are enough is an
on-screen status in the viewer's words, not a warning in the terminal.

Without a display it says so and exits 2 (use ``--screenshot``, or ``xvfb-run``). A spectrum is
passed as a keyword (``mhw.view(mesh, spectrum=s)``). A mesh of more than 400,000 faces
(``DISPLAY_FACES``) is drawn decimated (VTK's quadric decimation); every value and every pick stays
on the full mesh (its timings at 799,506 vertices are in benchmarks/README.md, bench_large.py).

In Jupyter (``pip install "mhw[notebook]"``: JupyterLab, ipywidgets and pyvista's trame backend,
``pyvista[jupyter]``) the same state is driven by ipywidgets above pyvista's trame widget: a t
slider, the kernel and what is shown as buttons (they take the place of the desktop keys, which the
browser keeps for itself), the centre vertex as a number, and a click on the surface moves the
centre; the 3D view rotates on drag in the browser. A status line says what is being computed.
The state is on the returned object (``v = mhw.view(mesh)``; ``v.kernel``, ``v.t``, ``v.center``);
as a cell's last line it shows the widget only. Every :mod:`mhw.ui.plot` figure's
``.show()`` is an interactive widget there too; executed without a browser
(``PYVISTA_JUPYTER_BACKEND=static jupyter nbconvert --execute``) the same figures are pictures.
trame-pyvista also brings trame-vtklocal, which downloads VTK's WebAssembly build in every session
for a "wasm" mode mhw does not use (offline, a traceback in the notebook): importing mhw points
``VTK_WASM_DIR_OVERRIDE`` at an empty folder so that nothing is fetched; set it yourself to use
that mode. The camera is :func:`mhw.ui.plot.orient`'s (``up``, ``front``; None: its default view).

The scene is built once and every change updates it in place (scalars,
colour range, titles, the centre ball): VTK widgets such as the slider keep
pointers into the renderer, so actors are never removed under them (removing
them was a segmentation fault on the first click). Every change of state is
logged once on the ``mhw.ui.viewer`` logger (``mhw -v view`` prints it), so a test
that drives the real window can read what happened; the stages of the start-up (the spectrum,
the scene) go to the ``mhw.progress`` log, which the command line shows.
"""

from __future__ import annotations

import contextlib
import html
import io
import logging
import math
import sys
import time
import warnings

import numpy as np

from mhw.apps.curvature import mean_curvature, vertex_normals
from mhw.apps.features import detect_features, paper_scale_range
from mhw.apps.pipeline import spectrum_for
from mhw.errors import AccuracyWarning, InputError, InputTypeError, MhwError, remedy, render
from mhw.mesh.convert import as_mesh
from mhw.mesh.mesh import Mesh
from mhw.spectral.budget import SPEAK_SECONDS, progress_log
from mhw.spectral.harmonics import Spectrum
from mhw.ui.camera import default_centre, default_view, orient
from mhw.ui.plot import (
    DIVERGING,
    SEQUENTIAL,
    add_title,
    feature_glyphs,
    has_display,
    in_jupyter,
    label_colour_bar,
    new_plotter,
    screenshot,
    symmetric_range,
    use_font,
    vtk_text,
)
from mhw.ui.saliency import vertex_saliency
from mhw.wavelets.apply import ACCURACY, apply_kernel
from mhw.wavelets.kernels import biharmonic, heat, mexican_hat
from mhw.wavelets.transforms import cwt, kernel_rows

__all__ = ["Viewer", "view", "KERNELS", "MODES", "AXES", "DEFAULT_K"]

log = logging.getLogger("mhw.ui.viewer")

KERNELS = {"heat": heat, "mexican_hat": mexican_hat, "biharmonic": biharmonic}
MODES = ("kernel", "cwt", "curvature", "keypoints")
#: The pairs the viewer computes by default (the paper's K).
DEFAULT_K = 300
#: The axes u and f turn through (up, then the side that faces the viewer).
AXES = ("+y", "+z", "+x", "-y", "-z", "-x")
HELP = ("drag: rotate   click or p: move the centre   k: kernel   m: what is shown   slider: t   "
        "u / f: turn up / front")
#: How much of the window the shape fills (the colour bar takes the right edge).
FILL = 0.72
#: Seconds without a change after which the fast (spectral) view is refined.
REFINE_SECONDS = 0.3
#: How often the window's timer looks whether to refine or to show a refinement.
TICK_SECONDS = 0.1
#: Above this many vertices the slider recomputes on release only, not while it moves (eigen-free).
LIVE_SLIDER_LIMIT = 200_000
#: A press and release closer than this (pixels) is a click, not a drag.
CLICK_PIXELS = 3


#: The most faces the viewer draws; a larger mesh is shown decimated (see :class:`Viewer`).
DISPLAY_FACES = 400_000


def _field_kernel(mode: str, kernel: str, t: float):
    """The kernel whose truncation the field of ``mode`` suffers (the CWT and curvature: a wavelet)."""
    if mode == "curvature":
        return mexican_hat(t)
    return KERNELS[kernel](t)


class SpectralFields:
    """The viewer's fast fields: what depends on neither t nor the centre, computed once.

    ``phi`` (n, K) the eigenvectors in memory, ``lam`` (K,), ``coords`` (K, 3) = Φᵀ M v, the
    normals (n, 3). Each field is then one product with Φ: the spectral (truncated) field of
    Eq. 21, which :func:`mhw.apply_kernel` computes with ``method="spectral"``.
    """

    def __init__(self, spectrum: Spectrum, mesh: Mesh) -> None:
        self.k = spectrum.k
        self.lam = np.asarray(spectrum.values, dtype=np.float64)
        self.phi = np.array(spectrum.vectors, order="C")  # out of the memory map, once
        self.coords = spectrum.forward(mesh.vertices)
        self.vertices = mesh.vertices
        self.normals = vertex_normals(mesh) if mesh.dim == 2 else None
        self.unit2 = spectrum.length_unit ** 2

    def row(self, kernel: str, t: float, center: int) -> np.ndarray:
        """θ_t(center, ·) from the pairs: Φ (g(λ) ⊙ φ(center)), (n,)."""
        g = np.asarray(KERNELS[kernel](t)(self.lam), dtype=np.float64).reshape(-1)
        return self.phi @ (g * self.phi[center]).astype(self.phi.dtype)

    def transform(self, kernel, t: float) -> np.ndarray:
        """The kernel applied to the coordinates from the pairs: (n, 3)."""
        g = np.asarray(kernel(t)(self.lam), dtype=np.float64).reshape(-1)
        return np.asarray(self.phi @ (g[:, None] * self.coords).astype(self.phi.dtype), dtype=np.float64)

    def field(self, mode: str, kernel: str, t: float, center: int) -> np.ndarray:
        """The field of ``mode`` (n,), as :meth:`Viewer.field` has it, from the pairs alone."""
        if mode == "kernel":
            return np.asarray(self.row(kernel, t, center), dtype=np.float64)
        if mode == "cwt" and kernel == "heat":
            return np.linalg.norm(self.transform(heat, t) - self.vertices, axis=1)
        if mode == "cwt":
            return np.linalg.norm(self.transform(KERNELS[kernel], t), axis=1)
        w = self.transform(mexican_hat, t)  # the curvature: H = ±‖W_v‖ / 2 (mhw.mean_curvature)
        h = np.linalg.norm(w, axis=1) / self.unit2
        if self.normals is None:
            return h
        sign = np.sign(np.einsum("nc,nc->n", w, self.normals))
        sign[sign == 0] = 1.0
        return h / 2.0 * sign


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
    center : int, optional
        Vertex index of the kernel's centre; default :func:`mhw.ui.camera.default_centre`, the most
        salient vertex the first view sees facing it.
    laplacian : str
        The operator, when the spectrum is made here (see :func:`mhw.laplace_beltrami`).
    accuracy : float
        The relative accuracy of the refined fields (:func:`mhw.apply_kernel`).
    up, front : str or None
        The camera (see :func:`mhw.ui.plot.orient`; None: its default view); u and f turn them.
    off_screen : bool
        Render without a window (for tests and screenshots).
    display_faces : int
        Above this many faces the surface is drawn decimated (VTK's quadric decimation)
        so that the window stays responsive; every value is still computed on the full
        mesh, a display vertex shows its nearest full vertex's value, and a click picks
        the full mesh's vertex nearest the point clicked.
    vertex_numbers : int array (n,), optional
        The number shown and logged for each vertex (``mhw view --clean``: the file's vertex
        that a vertex of the cleaned mesh was).

    On a mesh whose eigenbasis would not fit or take too long (:func:`mhw.apps.pipeline.spectrum_for`)
    the viewer is eigen-free: ``spectrum.k`` is then 0, and every field is the library's.

    The callbacks (``set_t``, ``set_kernel``, ``set_mode``, ``pick``, ``cycle_kernel``,
    ``cycle_mode``, ``cycle_up``, ``cycle_front``) are plain methods: the widgets, the keys,
    the Jupyter controls and scripts all call them. ``refine_delay`` is None (each change
    shows the refined field at once: scripts) or the seconds without a change after which the
    fast view is refined (:func:`view` sets it, so that the first picture is fast too; the window's
    and Jupyter's timers call :meth:`refine`, which a script may call itself; a screenshot
    refines first). ``status`` is the line shown under the title.
    """

    def __init__(self, mesh: Mesh, *, spectrum: Spectrum | None = None, k: int = DEFAULT_K,
                 t: float = 20.0, kernel: str = "mexican_hat", mode: str = "kernel",
                 center: int | None = None, off_screen: bool | None = None, cache=True,
                 laplacian: str = "cotan", accuracy: float = ACCURACY, up=None, front=None,
                 window_size=(900, 700), notebook: bool = False,
                 display_faces: int = DISPLAY_FACES, vertex_numbers=None,
                 refine_delay: float | None = None) -> None:
        mesh = as_mesh(mesh, caller="mhw.view")  # pyvista, trimesh, meshio, (V, F): as a Mesh
        if spectrum is None:
            spectrum = spectrum_for(mesh, k=k, laplacian=laplacian, cache=cache)
        elif not isinstance(spectrum, Spectrum):
            raise InputTypeError(f"Viewer's spectrum must be an mhw.Spectrum ({remedy('spectrum')}), got "
                                 f"{type(spectrum).__name__}")
        if not (isinstance(accuracy, (int, float)) and 0 < accuracy < 1):
            raise InputError(f"accuracy must be a number in (0, 1), got {accuracy!r}")
        self.mesh, self.spectrum, self.accuracy = mesh, spectrum, float(accuracy)
        self.up, self.front = up, front
        self.t, self.kernel, self.mode = float(t), kernel, mode
        self.center = None if center is None else int(center)
        self.vertex_numbers = None if vertex_numbers is None else np.asarray(vertex_numbers, dtype=np.int64)
        if self.vertex_numbers is not None and self.vertex_numbers.shape != (mesh.n_vertices,):
            raise InputError(f"vertex_numbers must have one number per vertex ({mesh.n_vertices}), got "
                             f"shape {self.vertex_numbers.shape}")
        self.features = None
        self.refine_delay = refine_delay
        self.status = ""
        self._listeners: list = []
        self._slider = self._help = self._logged = self._features_thread = None
        self._refined_state = None
        self.display_faces = int(display_faces)
        self._check()
        self._fast = self._prepare_spectrum()
        self.plotter = new_plotter(off_screen=off_screen, window_size=window_size, notebook=notebook)
        self._build_scene()
        self.render()

    def __repr__(self) -> str:
        return (f"Viewer({self.mesh.n_vertices} vertices, {self.spectrum.describe()}: kernel={self.kernel!r}, "
                f"mode={self.mode!r}, center={self.vertex_number(self.center)}, t={self.t:.4g})")

    def _ipython_display_(self) -> None:
        """As a cell's last line: nothing under the widget :func:`view` has just shown; the widget
        for a viewer made in code; in a later cell the current state (never a stale one)."""
        from IPython.display import display

        shell = sys.modules["IPython"].get_ipython()
        count = getattr(shell, "execution_count", None)
        if getattr(self, "_widget", None) is None:
            display(self.widget())
        elif count != getattr(self, "_shown_in", None):
            display({"text/plain": repr(self)}, raw=True)

    def vertex_number(self, vertex: int) -> int:
        """The number a person reads for a vertex: the file's with ``vertex_numbers``."""
        return int(vertex if self.vertex_numbers is None else self.vertex_numbers[vertex])

    def _prepare_spectrum(self) -> SpectralFields | None:
        """Compute the pairs (saying so on the ``mhw.progress`` log, which the command line shows,
        where the library's own estimate line and bar do not) and the fast tables."""
        s = self.spectrum
        if s.k == 0:
            return None
        start = time.perf_counter()
        store = s._store
        cached = s._values is not None or (store is not None and store.pairs(s.operator.key, s.dtype) >= s.k)
        # no figure of time here: below SPEAK_SECONDS the estimate is rough (nefertiti, K=300: 5.8 s
        # estimated, 10.5 s on a shared machine); above it mhw.spectrum states its own estimate
        guess = s.estimate.seconds if s.estimate is not None else None
        if not cached and (guess is None or guess <= SPEAK_SECONDS):
            progress_log.info("viewer: computing %d pairs of %s vertices ...", s.k, f"{s.n:,}")
        s.values  # noqa: B018 (the solve, or the cache's read)
        took = time.perf_counter() - start
        if not cached:
            progress_log.info("viewer: %d pairs in %.1f s", s.k, took)
        fast = SpectralFields(s, self.mesh)
        log.info("viewer: %d pairs (%s) and the fast tables in %.2f s", s.k, "cached" if cached else "computed",
                 time.perf_counter() - start)
        return fast

    # -- what is shown ---------------------------------------------------------
    @property
    def t_range(self) -> tuple[float, float]:
        """Scales the slider offers: those of the default feature scales
        (:func:`mhw.apps.features.paper_scale_range`, the paper's t = 10 … 640 cut at Sun et al.'s
        4 ln 10 / λ_2 where every field is flat), widened to hold the initial t."""
        lo, hi = paper_scale_range(self.spectrum)
        return min(lo, self.t), max(hi, self.t)

    def _check(self) -> None:
        if self.kernel not in KERNELS:
            raise InputError(f"kernel must be one of {', '.join(KERNELS)}, got {self.kernel!r}")
        if self.mode not in MODES:
            raise InputError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.center is not None and not 0 <= self.center < self.mesh.n_vertices:
            raise InputError(f"center must be a vertex index in 0..{self.mesh.n_vertices - 1}")

    def _title_of(self) -> str:
        t = self.t
        if self.mode == "kernel":
            return f"{self.kernel} at vertex {self.vertex_number(self.center)}, t = {t:.4g}"
        if self.mode == "cwt":
            return (f"‖h_t * v − v‖, t = {t:.4g}" if self.kernel == "heat"
                    else f"‖W_v(x, t)‖, {self.kernel}, t = {t:.4g}")
        if self.mode == "curvature":
            return f"mean curvature, t = {t:.4g}"
        return "keypoints"

    def field(self) -> tuple[np.ndarray, str]:
        """The scalars of the current state (n,) and a title: the library's result
        (:func:`mhw.apply_kernel`: ``"hybrid"`` where the pairs leave out more than the accuracy,
        else ``"auto"``), with its AccuracyWarnings kept for the status."""
        values, self._short = self._library_field(self._state())
        return values, self._title_of()

    def _state(self) -> tuple:
        """What the field depends on: (mode, kernel, t, centre; None where the mode ignores it)."""
        return (self.mode, self.kernel, self.t, self.center if self.mode == "kernel" else None)

    def _library_field(self, state) -> tuple[np.ndarray, bool]:
        """The field of ``state`` by the library, and whether its bound missed the accuracy."""
        mode, kernel, t, center = state
        s, m = self.spectrum, self.mesh
        # the hybrid where the pairs fall short: "auto" could grow the pairs, a solve that would
        # hold the window for seconds
        kw = {"accuracy": self.accuracy,
              "method": "hybrid" if s.k and self._needs_refining(mode, kernel, t) else "auto"}
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", AccuracyWarning)
            if mode == "kernel":
                values = kernel_rows(s, KERNELS[kernel](t), center, **kw).values
            elif mode == "cwt" and kernel == "heat":
                values = np.linalg.norm(apply_kernel(s, m.vertices, heat(t), **kw).values - m.vertices, axis=1)
            elif mode == "cwt":
                order = 1 if kernel == "mexican_hat" else 2
                values = np.linalg.norm(cwt(s, m.vertices, [t], order=order, **kw).coefficients[0], axis=1)
            elif mode == "curvature":
                values = mean_curvature(s, m, t, **kw).values
            else:
                values = np.zeros(m.n_vertices)
        for w in caught:  # anything but the accuracy goes on as a warning
            if not issubclass(w.category, AccuracyWarning):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return np.asarray(values, dtype=np.float64), any(issubclass(w.category, AccuracyWarning) for w in caught)

    def _needs_refining(self, mode=None, kernel=None, t=None) -> bool:
        """Whether the pairs leave out more of the field's kernel than the accuracy (the current
        state's by default): sup of |g| beyond λ_K against its peak (the fast view is then the
        truncated field)."""
        mode, kernel, t = mode or self.mode, kernel or self.kernel, self.t if t is None else t
        s = self.spectrum
        if self._fast is None or s.complete or mode == "keypoints":
            return False
        g = _field_kernel(mode, kernel, t)
        peak = float(np.max(g.sup(0.0)))
        return bool(peak > 0 and float(np.max(g.sup(s.lambda_tail))) > self.accuracy * peak)

    def _build_scene(self) -> None:
        """Every actor, once: the surface, its scalar bar, the title, the status, the centre ball."""
        import pyvista as pv

        p = self.plotter
        # software OpenGL (Xvfb, remote desktops) spends most of a frame on 4x multi-sampling
        # (nefertiti: 190 ms a frame with it, 50 without); FXAA is SSAA in VTK's EGL build, dearer still
        p.render_window.SetMultiSamples(0)
        self._poly, self._shown = display_surface(self.mesh, self.display_faces)
        self._poly.point_data["values"] = np.zeros(self._poly.n_points)
        self._surface = p.add_mesh(
            self._poly, scalars="values", cmap=DIVERGING, clim=(-1.0, 1.0), name="surface",
            smooth_shading=False, show_scalar_bar=True,
            scalar_bar_args={"title": "", "color": "black", "vertical": True,
                             "position_x": 0.84, "position_y": 0.2, "height": 0.6, "width": 0.06})
        if self.mesh.dim == 2:  # the normals are in the data (display_surface): no filter runs per frame
            self._surface.prop.interpolation = "gouraud"
        self._scalar_bar = next(iter(p.scalar_bars.values()))
        use_font(self._scalar_bar.GetTitleTextProperty(), self._scalar_bar.GetLabelTextProperty())
        self._title = add_title(p, "", position=(0.01, 0.95), viewport=True, font_size=11)
        self._status = add_title(p, "", position=(0.01, 0.91), viewport=True, font_size=9, name="status")
        diag = float(np.linalg.norm(np.ptp(self.mesh.vertices, axis=0)))
        self._ball_shape = pv.Sphere(radius=0.015 * diag, center=(0.0, 0.0, 0.0))
        self._ball_base = np.array(self._ball_shape.points)
        self._ball = p.add_mesh(self._ball_shape, color="black", name="center", pickable=False)
        self._features_poly = self._features_actor = None
        self._orient(self.up, self.front)
        if self.center is None:  # the most salient vertex this first view sees facing it
            cam = p.camera
            toward = np.asarray(cam.position, dtype=np.float64) - np.asarray(cam.focal_point, dtype=np.float64)
            self.center = default_centre(self.mesh, toward, np.asarray(cam.up, dtype=np.float64),
                                         saliency=self.saliency)

    def _show_features(self, visible: bool) -> None:
        """The keypoints found at the searched scale at or below t and coarser (every scale at the
        slider's left end, or when none is that coarse), in place: their balls are
        :func:`mhw.ui.balls.feature_glyphs`' of the keypoints shown (merged, capped and sized as
        ``mhw features --screenshot`` draws them), made once for each set the slider can show."""
        if visible and self.features is None:
            self._status.input = vtk_text("finding the keypoints over every scale (once: a few seconds on a "
                                          "large mesh) …")
            self.plotter.render()  # say so before the search holds the window
            log.info("viewer: finding the keypoints")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", AccuracyWarning)
                self.features = detect_features(self.spectrum, self.mesh, accuracy=self.accuracy)
            self._glyphs_of = {}
        if visible and len(self.features):
            f = self.features
            below = f.scales[f.scales <= self.t * (1 + 1e-9)]  # the searched scale at or below t
            keep = f.t >= (float(below.max()) if below.size else 0.0) * (1 - 1e-9)
            if self.t <= self.t_range[0] * 1.001 or not keep.any():
                keep = np.ones(len(f), bool)
            level = float(f.t[keep].min())
            self._shown_level = level
            if level not in self._glyphs_of:
                self._glyphs_of[level] = feature_glyphs(self.mesh, _subset(f, keep))
            shown = self._glyphs_of[level]
            if self._features_actor is None:
                self._features_poly = shown.copy()
                self._features_actor = self.plotter.add_mesh(self._features_poly, color="limegreen",
                                                             name="features", pickable=False)
            else:
                self._features_poly.copy_from(shown)
            self._shown_features = int(keep.sum())
        if self._features_actor is not None:
            self._features_actor.SetVisibility(bool(visible))

    def _keypoints_title(self) -> str:
        f = self.features
        if not len(f):
            self._shown_features = 0
            return "no keypoints found"
        scales = ", ".join(f"{s:.3g}" for s in f.scales)
        where = ("every scale" if self._shown_features == len(f)
                 else f"scales t ≥ {self._shown_level:.3g} (slide left for the finer)")
        text = f"{self._shown_features} of {len(f)} keypoints: {where}; scales {scales}"
        if getattr(self, "_named", None) is not None:
            near = int(np.argmin(np.linalg.norm(f.position - self.mesh.vertices[self._named], axis=1)))
            text += (f"\nnearest keypoint to vertex {self.vertex_number(self._named)}: vertex "
                     f"{self.vertex_number(int(f.vertex[near]))}, t = {f.t[near]:.3g}")
        return text

    def _values(self, state) -> tuple[np.ndarray, bool]:
        """The field of ``state`` and whether it is final: the library's result (cached for the
        state), or the fast spectral one while a refinement waits for the hand to stop."""
        if self._refined_state is not None and self._refined_state[0] == state:
            return self._refined_state[1], True
        if self._fast is not None and self._fast.k != self.spectrum.k:  # the "auto" route grew the pairs
            self._fast = SpectralFields(self.spectrum, self.mesh)
        refine = self._fast is None or self._needs_refining()
        if refine and (self.refine_delay is None or self._fast is None):
            values, short = self._library_field(state)
            self._refined_state = (state, values, short)
            return values, True
        return self._fast.field(self.mode, self.kernel, self.t, self.center), not refine

    def _status_text(self, final: bool) -> str:
        s = self.spectrum
        if self.mode == "keypoints":
            return "the slider keeps the keypoints of scale t and coarser; a click or p names the nearest"
        if not final:
            return f"fast view from the {s.k} pairs; refining when the hand stops ..."
        refined = self._refined_state
        if refined is not None and refined[0] == self._state() and refined[2]:  # its bound missed the accuracy
            from mhw.wavelets.bounds import required_k

            need = int(min(required_k(s.n, self.t, self.accuracy), s.n))
            t_ok = math.log(1 / self.accuracy) / s.lambda_tail if s.k else float("nan")
            how = render(remedy("k", need))
            return (f"fine scales need more pairs: start with {how}"
                    + (f", or slide to t ≥ {t_ok:.3g}" if math.isfinite(t_ok) else ""))
        if s.k == 0:
            return "eigen-free (no pairs): each change takes a moment"
        return "refined: the pairs and the rest eigen-free" if self._needs_refining() else ""

    def render(self) -> None:
        """Update the scene in place for the current state and redraw it, once.

        Only the kernel mode depends on the centre: in the others a click that moves the
        centre reuses the field. The state line is logged when it changes."""
        keypoints = self.mode == "keypoints"
        state = self._state()
        if keypoints:
            values, final = np.zeros(self.mesh.n_vertices), True
        else:
            values, final = self._values(state)
        self.values, self.pending = values, not final
        self._show_features(keypoints)
        title = self._keypoints_title() if keypoints else self._title_of()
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
            cmap = DIVERGING if signed else SEQUENTIAL
            if cmap != getattr(self, "_cmap", None):  # rebuilding the table costs a frame's upload
                mapper.lookup_table.cmap, self._cmap = cmap, cmap
            mapper.scalar_range = clim
            label_colour_bar(self._scalar_bar, clim, values, title="")
        ball_at = self.center if not keypoints else getattr(self, "_named", None)
        self._ball.SetVisibility(ball_at is not None and self.mode in ("kernel", "keypoints"))
        self._ball_shape.points[:] = self._ball_base + self.mesh.vertices[ball_at or 0]
        self._ball_shape.Modified()
        self.title, self.status = title, self._status_text(final)
        self._title.input = vtk_text(title)
        self._status.input = vtk_text(self.status)
        if self._slider is not None:
            self._slider.GetRepresentation().SetTitleText(f"t = {self.t:.3g}")
        self.plotter.render()
        self._log_state()
        if self.pending:
            self._schedule_refine()
        for listener in self._listeners:
            listener()

    def _log_state(self) -> None:
        line = (f"viewer: kernel={self.kernel} mode={self.mode} center={self.vertex_number(self.center)} "
                f"t={self.t:.6g}")
        if line != self._logged:
            log.info("%s", line)
            self._logged = line
        if self.status != getattr(self, "_logged_status", None):
            log.info("viewer: status: %s", self.status or "-")
            self._logged_status = self.status

    def _schedule_refine(self) -> None:
        """Refine after ``refine_delay`` s without a change (the window's or the notebook's timer)."""
        self._refine_at = time.monotonic() + (self.refine_delay or 0.0)
        scheduler = getattr(self, "_scheduler", None)
        if scheduler is not None:
            scheduler(self.refine_delay)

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
        window's thread (a thread of its own starved VTK's event loop: the slider froze while the
        hybrid ran). True while a refinement is still to come."""
        due = getattr(self, "_refine_at", None)
        if not getattr(self, "pending", False) or due is None:
            return False
        if time.monotonic() < due:
            return True
        self._refine_at = None
        self.refine()
        return False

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

    def _camera_axes(self) -> tuple[str, str]:
        """The signed axes nearest the camera's up and the side that faces it now."""
        cam = self.plotter.camera
        up = np.asarray(cam.up, dtype=np.float64)
        toward = np.asarray(cam.position, dtype=np.float64) - np.asarray(cam.focal_point, dtype=np.float64)

        def nearest(v, besides=None):
            v = np.array(v)
            if besides is not None:
                v[besides] = 0.0
            i = int(np.argmax(np.abs(v)))
            return i, ("+" if v[i] >= 0 else "-") + "xyz"[i]

        i, u = nearest(up)
        return u, nearest(toward, besides=i)[1]

    @property
    def saliency(self) -> np.ndarray:
        """The mesh's saliency (n,) that chooses the first view and centre
        (:func:`mhw.ui.saliency.vertex_saliency`), computed once."""
        if getattr(self, "_saliency", None) is None:
            self._saliency = vertex_saliency(self.mesh)
        return self._saliency

    def _orient(self, up, front) -> None:
        """orient's view, the shape moved left of the colour bar (VTK's window centre)."""
        view = None if front is not None else default_view(self.mesh, up, centre=self.center,
                                                            saliency=self.saliency)
        orient(self.plotter, self.mesh, up=up, front=front, view=view, fill=FILL)
        self.plotter.camera.SetWindowCenter(0.16, 0.0)

    def _turn(self, up: str, front: str) -> None:
        self.up, self.front = up, front
        self._orient(up, front)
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

    def pick(self, point_or_vertex) -> None:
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

    def screenshot(self, path, *, overwrite: bool = False) -> str:
        """The picture, refined first, saved to ``path`` (PNG) atomically; an existing file only with
        ``overwrite=True``."""
        self.refine()
        return screenshot(self.plotter, path, overwrite=overwrite)

    # -- desktop widgets -----------------------------------------------------------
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
        self._slider.GetRepresentation().SetShowSliderLabel(False)  # it would show log10 t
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

    def _on_timer(self, _interactor, _event) -> None:
        self._tick()

    def _observe_clicks(self) -> None:
        """A click (press and release in one place) picks; a drag is left to the camera."""
        iren = self.plotter.iren
        if iren is not None:
            iren.add_observer("LeftButtonPressEvent", self._on_press)
            iren.add_observer("LeftButtonReleaseEvent", self._on_release)

    def _blank_char(self, interactor, _event) -> None:
        if interactor.GetKeyCode() in ("p", "P", "f", "F", "u", "U"):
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
                lines = [html.escape(line) for line in (self.title + "\n" + self.status).strip().split("\n")]
                status.value = "<br>".join(f"<code>{line}</code>" for line in lines)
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


def _subset(features, keep: np.ndarray):
    """The keypoints of ``features`` where ``keep`` (N,) is True, in their order (strongest first)."""
    import dataclasses

    return dataclasses.replace(features, vertex=features.vertex[keep], t=features.t[keep],
                               scale_index=features.scale_index[keep], response=features.response[keep],
                               strength=features.strength[keep], position=features.position[keep])


def display_surface(mesh: Mesh, max_faces: int = DISPLAY_FACES):
    """``(polydata, shown)``: the mesh as drawn, and for each drawn vertex the index of the
    full mesh's vertex whose value it shows (None when every vertex is drawn once, in order).

    Above ``max_faces`` faces the mesh is drawn decimated (each drawn vertex shows its nearest
    full vertex). A surface gets its point normals here, once, split at sharp edges (30°) as
    pyvista's ``smooth_shading`` would; pyvista does that in a filter that runs again at every
    change of the scalars (230 ms a frame on nefertiti)."""
    poly = mesh.to_pyvista()
    shown = None
    if mesh.dim == 2 and mesh.n_faces > max_faces:
        from scipy.spatial import cKDTree

        poly = poly.decimate(1.0 - max_faces / mesh.n_faces)
        log.info("viewer: %d faces drawn decimated to %d", mesh.n_faces, poly.n_cells)
        shown = cKDTree(mesh.vertices).query(np.asarray(poly.points, dtype=np.float64))[1].astype(np.int64)
    if mesh.dim != 2:
        return poly, shown
    poly.point_data["drawn_from"] = np.arange(poly.n_points)
    poly = poly.compute_normals(split_vertices=True, feature_angle=30.0, cell_normals=False,
                                auto_orient_normals=False)
    drawn_from = np.asarray(poly.point_data.pop("drawn_from"), dtype=np.int64)
    if shown is None and np.array_equal(drawn_from, np.arange(mesh.n_vertices)):
        return poly, None
    return poly, drawn_from if shown is None else shown[drawn_from]


def view(mesh: Mesh, *, spectrum: Spectrum | None = None, show: bool = True, **kw) -> Viewer:
    """Open the interactive viewer on ``mesh`` (see :class:`Viewer` for the options): an
    :class:`mhw.Mesh` or any mesh :func:`mhw.mesh.as_mesh` takes (pyvista, trimesh, meshio, (V, F)).

    On the desktop this opens a window (it needs a display: on a machine without
    one, use ``Viewer(..., off_screen=True).screenshot(path)`` or ``xvfb-run``); in
    Jupyter it shows a status line while the spectrum is computed, then the controls and the
    3D widget in its place. Returns the :class:`Viewer`, whose state (``t``, ``kernel``,
    ``mode``, ``center``) can be read and set from code; as a cell's last line it adds nothing
    under the widget.
    """
    if show and in_jupyter():
        from IPython.display import HTML, display

        handle = display(HTML("<code>mhw.view: computing the spectrum and the scene ...</code>"),
                         display_id=True)
        v = Viewer(mesh, spectrum=spectrum, notebook=True, refine_delay=REFINE_SECONDS, **kw)
        handle.update(v.widget())
        return v
    if show and not kw.get("off_screen") and not has_display():
        raise MhwError("no display to open the viewer's window on (DISPLAY is not set); run it "
                       "under a desktop session or 'xvfb-run', or save a picture instead "
                       "(mhw view FILE --screenshot out.png)")
    v = Viewer(mesh, spectrum=spectrum, refine_delay=REFINE_SECONDS, **kw)
    v.add_widgets()
    if show:
        v.plotter.show()
    return v
