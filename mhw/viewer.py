"""The interactive pyvista viewer: ``mhw.view(mesh)`` and ``mhw view FILE``.

A slider sets t on a log scale; keys (or the buttons) choose the kernel (heat,
Mexican hat, biharmonic) and what is shown (the kernel at the picked vertex,
the CWT magnitude, the mean curvature, the keypoints); picking a point moves
the kernel's centre. The state lives in :class:`Viewer`; every callback is a
plain method that tests call directly, off-screen, and screenshot.
"""

from __future__ import annotations

import math

import numpy as np

from mhw.curvature import mean_curvature
from mhw.eigen import Eigenbasis
from mhw.errors import InputError
from mhw.features import detect_features
from mhw.kernels import biharmonic, heat, mexican_hat
from mhw.mesh import Mesh
from mhw.plot import features as plot_features
from mhw.plot import kernel_at, new_plotter, scalar_field, screenshot
from mhw.transforms import cwt, kernel_rows

__all__ = ["Viewer", "view", "KERNELS", "MODES"]

KERNELS = {"heat": heat, "mexican_hat": mexican_hat, "biharmonic": biharmonic}
MODES = ("kernel", "cwt", "curvature", "keypoints")


class Viewer:
    """State and callbacks of the interactive viewer.

    Parameters
    ----------
    mesh : Mesh
    basis : Eigenbasis, optional
        Computed (through the spectral cache) with ``k`` pairs if not given.
    t : float
        Initial scale (normalized units).
    off_screen : bool
        Render without a window (for tests and screenshots).
    """

    def __init__(self, mesh: Mesh, basis: Eigenbasis | None = None, *, k: int = 300,
                 t: float = 20.0, kernel: str = "mexican_hat", mode: str = "kernel",
                 center: int = 0, off_screen: bool | None = None, cache=True,
                 window_size=(900, 700)) -> None:
        if basis is None:
            from mhw.pipeline import basis_for

            basis, _ = basis_for(mesh, k=k, cache=cache)
        self.mesh, self.basis = mesh, basis
        self.t = float(t)
        self.kernel = kernel
        self.mode = mode
        self.center = int(center)
        self._help = False
        self.plotter = new_plotter(off_screen=off_screen, window_size=window_size)
        self._check()
        self.render()

    # -- what is shown ---------------------------------------------------------
    @property
    def t_range(self) -> tuple[float, float]:
        """Scales the slider offers: from the smallest the basis resolves to λ_1·t = 10."""
        lam = self.basis.values
        lam1 = float(lam[lam > lam[-1] * 1e-9][0]) if (lam > lam[-1] * 1e-9).any() else 1.0
        lo = math.log(100.0) / float(lam[-1]) / 4
        return lo, max(10.0 / lam1, lo * 10)

    def _check(self) -> None:
        if self.kernel not in KERNELS:
            raise InputError(f"kernel must be one of {', '.join(KERNELS)}")
        if self.mode not in MODES:
            raise InputError(f"mode must be one of {', '.join(MODES)}")
        if not 0 <= self.center < self.mesh.n_vertices:
            raise InputError(f"center must be a vertex index in 0..{self.mesh.n_vertices - 1}")

    def field(self) -> tuple[np.ndarray, str]:
        """The scalars of the current state and a title."""
        b, m, t = self.basis, self.mesh, self.t
        if self.mode == "kernel":
            values = kernel_rows(b, KERNELS[self.kernel](t), self.center)
            return values, f"{self.kernel} at vertex {self.center}, t = {t:.4g}"
        if self.mode == "cwt":
            order = {"heat": None, "mexican_hat": 1, "biharmonic": 2}[self.kernel]
            if order is None:
                from mhw.transforms import convolve

                w = convolve(b, heat(t), m.vertices, warn_tol=None) - m.vertices
                return np.linalg.norm(w, axis=1), f"|h_t * v − v|, t = {t:.4g}"
            w = cwt(b, m.vertices, [t], order=order, warn_tol=None).coefficients[0]
            return np.linalg.norm(w, axis=1), f"|W_v(x, t)| ({self.kernel}), t = {t:.4g}"
        if self.mode == "curvature":
            return mean_curvature(b, m, t, warn_tol=None), f"mean curvature, t = {t:.4g}"
        return np.zeros(m.n_vertices), "keypoints"

    def render(self) -> None:
        """Redraw the plotter for the current state."""
        p = self.plotter
        p.clear_actors() if hasattr(p, "clear_actors") else p.clear()
        values, title = self.field()
        if self.mode == "keypoints":
            feats = detect_features(self.basis, self.mesh, warn_tol=None)
            self.features = feats
            plot_features(self.mesh, feats, plotter=p, title=f"{len(feats)} keypoints")
        elif self.mode == "kernel":
            kernel_at(self.mesh, values, self.center, plotter=p, title=title, focus=False)
        else:
            scalar_field(self.mesh, values, plotter=p, title=title)
        if self._help:
            p.add_text("k: kernel   m: what is shown   p: move the centre to the point under the mouse",
                       position="lower_left", font_size=8, color="black", name="help")
        self.values = values

    # -- callbacks (plain methods: tests drive them) ----------------------------
    def set_t(self, t: float) -> None:
        self.t = float(t)
        self.render()

    def set_log_t(self, log10_t: float) -> None:
        """The slider's callback: t = 10**value."""
        self.set_t(10.0 ** float(log10_t))

    def set_kernel(self, name: str) -> None:
        self.kernel = name
        self._check()
        self.render()

    def set_mode(self, name: str) -> None:
        self.mode = name
        self._check()
        self.render()

    def cycle_kernel(self) -> None:
        names = list(KERNELS)
        self.set_kernel(names[(names.index(self.kernel) + 1) % len(names)])

    def cycle_mode(self) -> None:
        self.set_mode(MODES[(MODES.index(self.mode) + 1) % len(MODES)])

    def pick(self, point_or_vertex) -> None:
        """Move the kernel's centre to a vertex index or to the vertex nearest a 3D point."""
        p = np.asarray(point_or_vertex)
        if p.ndim == 0:
            self.center = int(p)
        else:
            self.center = int(np.argmin(np.linalg.norm(self.mesh.vertices - p, axis=1)))
        self._check()
        self.render()

    def screenshot(self, path) -> str:
        return screenshot(self.plotter, path)

    # -- widgets ----------------------------------------------------------------
    def add_widgets(self) -> None:
        """Slider for log10 t, keys k (kernel) and m (mode), point picking."""
        p = self.plotter
        lo, hi = self.t_range
        p.add_slider_widget(self.set_log_t, [math.log10(lo), math.log10(hi)],
                            value=math.log10(min(max(self.t, lo), hi)), title="log10 t",
                            pointa=(0.6, 0.08), pointb=(0.95, 0.08), color="black")
        p.add_key_event("k", self.cycle_kernel)
        p.add_key_event("m", self.cycle_mode)
        self._help = True
        self.render()
        p.enable_point_picking(callback=self.pick, show_message=False, left_clicking=False)


def view(mesh: Mesh, basis: Eigenbasis | None = None, *, show: bool = True, **kw) -> Viewer:
    """Open the interactive viewer on ``mesh`` (see :class:`Viewer` for the options)."""
    v = Viewer(mesh, basis, **kw)
    v.add_widgets()
    if show:
        v.plotter.show()
    return v
