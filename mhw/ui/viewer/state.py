"""The :class:`Viewer`: the state (mesh, spectrum, t, kernel, mode, centre), the callbacks that
change it, and :func:`view`, which opens it on the desktop or in Jupyter.

The class is composed of one mixin per idea: its fields (:mod:`mhw.ui.viewer.fields`), its scene
(:mod:`~mhw.ui.viewer.scene`), the keypoints mode (:mod:`~mhw.ui.viewer.keypoints`), the
refinement when the hand stops (:mod:`~mhw.ui.viewer.refine`), the desktop controls
(:mod:`~mhw.ui.viewer.controls`) and the Jupyter side (:mod:`~mhw.ui.viewer.jupyter`).
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from mhw.apps.features import paper_scale_range
from mhw.apps.pipeline import DEFAULT_K, spectrum_for
from mhw.errors import InputError, InputTypeError, MhwError, remedy
from mhw.mesh.convert import as_mesh
from mhw.mesh.mesh import Mesh
from mhw.spectral.harmonics import Spectrum
from mhw.ui.display import display_problem, in_jupyter
from mhw.ui.plot import new_plotter
from mhw.ui.viewer.controls import ControlsMixin
from mhw.ui.viewer.fields import KERNELS, MODES, FieldsMixin
from mhw.ui.viewer.jupyter import JupyterMixin
from mhw.ui.viewer.keypoints import KeypointsMixin
from mhw.ui.viewer.refine import REFINE_SECONDS, RefineMixin
from mhw.ui.viewer.scene import DISPLAY_FACES, SceneMixin
from mhw.wavelets.bounds import ACCURACY

if TYPE_CHECKING:
    from mhw.spectral.cache import SpectralCache


class Viewer(FieldsMixin, SceneMixin, KeypointsMixin, RefineMixin, ControlsMixin, JupyterMixin):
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
                 center: int | None = None, off_screen: bool | None = None,
                 cache: bool | str | os.PathLike | SpectralCache | None = True,
                 laplacian: str = "cotan", accuracy: float = ACCURACY, up: str | npt.ArrayLike | None = None,
                 front: str | npt.ArrayLike | None = None,
                 window_size: tuple[int, int] = (900, 700), notebook: bool = False,
                 display_faces: int = DISPLAY_FACES, vertex_numbers: npt.ArrayLike | None = None,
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
        start = None if center is None else int(center)  # None: _build_scene chooses it
        self.vertex_numbers = None if vertex_numbers is None else np.asarray(vertex_numbers, dtype=np.int64)
        if self.vertex_numbers is not None and self.vertex_numbers.shape != (mesh.n_vertices,):
            raise InputError(f"vertex_numbers must have one number per vertex ({mesh.n_vertices}), got "
                             f"shape {self.vertex_numbers.shape}")
        self.features = None
        self.refine_delay = refine_delay
        self.status = ""
        self._listeners = []
        self._slider = self._help = self._logged = None
        self._refined_state = None
        self.display_faces = int(display_faces)
        self._check()
        if start is not None and not 0 <= start < mesh.n_vertices:
            raise InputError(f"center must be a vertex index in 0..{mesh.n_vertices - 1}")
        self._fast = self._prepare_spectrum()
        self.plotter = new_plotter(off_screen=off_screen, window_size=window_size, notebook=notebook)
        self._build_scene(start)
        self.render()

    def __repr__(self) -> str:
        return (f"Viewer({self.mesh.n_vertices} vertices, {self.spectrum.describe()}: kernel={self.kernel!r}, "
                f"mode={self.mode!r}, center={self.vertex_number(self.center)}, t={self.t:.4g})")

    def vertex_number(self, vertex: int) -> int:
        """The number a person reads for a vertex: the file's with ``vertex_numbers``."""
        return int(vertex if self.vertex_numbers is None else self.vertex_numbers[vertex])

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

    def _set(self, attribute: str, value: str) -> None:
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


def view(mesh: Mesh, *, spectrum: Spectrum | None = None, show: bool = True, **kw: Any) -> Viewer:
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
    problem = display_problem() if show and not kw.get("off_screen") else None
    if problem:
        raise MhwError(f"no display to open the viewer's window on ({problem}); run it "
                       "under a desktop session or 'xvfb-run', or save a picture instead "
                       "(mhw view FILE --screenshot out.png)")
    v = Viewer(mesh, spectrum=spectrum, refine_delay=REFINE_SECONDS, **kw)
    v.add_widgets()
    if show:
        v.plotter.show()
    return v
