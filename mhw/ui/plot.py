"""Plots: pyvista for surfaces (Figs. 2–4, 7–11), matplotlib for curves (Figs. 1, 5, 6).

Every surface function draws into a ``pyvista.Plotter`` (a new one unless
``plotter=`` is given) and returns it, so calls compose and the caller
decides: ``.show()`` in a window or a notebook, ``.screenshot(path)``
off-screen. Pass ``off_screen=True`` (or set ``pyvista.OFF_SCREEN``) on a
machine without a display.
"""

from __future__ import annotations

import contextlib
import os
import sys

import numpy as np

from mhw._files import atomic_path
from mhw.errors import InputError
from mhw.mesh.mesh import Mesh

__all__ = [
    "new_plotter",
    "correspondence_curves",
    "scalar_field",
    "kernel_at",
    "look_at",
    "features",
    "feature_glyphs",
    "symmetric_range",
    "mesh_row",
    "screenshot",
    "curve_functions",
    "spectrum",
    "truncation_curves",
]

@contextlib.contextmanager
def _headless_rendering():
    """On a Linux machine without a display, create the render window for EGL directly.

    VTK's default window first tries X and prints "bad X server connection" on every
    render before it falls back to EGL; asking for EGL at once is the same picture
    without the noise. The variable is set only while mhw creates a plotter, so that
    neither the user's choice nor a child process with a display is affected.
    """
    key = "VTK_DEFAULT_OPENGL_WINDOW"
    headless = sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if not headless or key in os.environ:
        yield
        return
    os.environ[key] = "vtkEGLRenderWindow"
    try:
        yield
    finally:
        os.environ.pop(key, None)


def _no_wasm_download() -> None:
    """Keep pyvista's Jupyter backend from downloading VTK's WebAssembly build at run time.

    trame-pyvista (the ``notebook`` extra) requires trame-vtklocal and enables it in every
    Jupyter session; it then fetches a VTK WebAssembly bundle from the web, for a "wasm"
    rendering mode that mhw does not use. Offline the fetch fails with a traceback in the
    notebook. trame-vtklocal copies from ``VTK_WASM_DIR_OVERRIDE`` instead when that folder
    exists, so mhw points it at an empty folder of its own, unless the variable is set.
    """
    if "VTK_WASM_DIR_OVERRIDE" in os.environ:
        return
    import tempfile

    folder = os.path.join(tempfile.gettempdir(), "mhw-no-vtk-wasm")
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError:
        return
    os.environ["VTK_WASM_DIR_OVERRIDE"] = folder


_no_wasm_download()

#: Diverging colormap for signed fields (wavelets, detail bands), centred on 0.
DIVERGING = "RdBu_r"
SEQUENTIAL = "viridis"


def new_plotter(*, off_screen: bool | None = None, window_size=(800, 600), shape=(1, 1), **kw):
    """A ``pyvista.Plotter`` with mhw's defaults (white background)."""
    import pyvista as pv

    if off_screen is None:
        off_screen = bool(pv.OFF_SCREEN)
    with _headless_rendering():
        p = pv.Plotter(off_screen=off_screen, window_size=list(window_size), shape=shape, **kw)
    p.set_background("white")
    return p


def scalar_field(mesh: Mesh, values=None, *, plotter=None, diverging: bool | None = None,
                 cmap: str | None = None, clim=None, title: str | None = None,
                 show_edges: bool = False, scalar_bar: bool = True, bar_title: str = "",
                 name: str = "field", up="y", front="+z",
                 off_screen: bool | None = None, **mesh_kw):
    """A scalar field (n,) on the mesh; signed fields get a diverging colormap centred on 0.

    ``diverging`` defaults to True when the values take both signs. The camera is set by
    :func:`orient` (``up``, ``front``; ``up=None`` leaves it alone).
    """
    p = plotter if plotter is not None else new_plotter(off_screen=off_screen)
    poly = mesh.to_pyvista()
    kw = dict(show_edges=show_edges, smooth_shading=mesh.dim == 2,
              split_sharp_edges=mesh.dim == 2, name=name)
    if values is None:
        mesh_kw.pop("scalar_bar_args", None)
        p.add_mesh(poly, color="lightgray", **kw, **mesh_kw)
    else:
        v = np.asarray(values, dtype=np.float64)
        if v.shape != (mesh.n_vertices,):
            raise InputError(f"values must have shape ({mesh.n_vertices},), got {v.shape}")
        if diverging is None:
            diverging = bool(v.min() < 0 < v.max())
        if clim is None:
            if diverging:
                clim = symmetric_range(v)
            else:
                clim = (float(v.min()), float(v.max()) if v.max() > v.min() else float(v.min()) + 1)
        poly.point_data["values"] = v
        bar_args = {"title": bar_title, "color": "black", **mesh_kw.pop("scalar_bar_args", {})}
        bar_args["title"] = vtk_text(bar_args["title"])
        p.add_mesh(poly, scalars="values", cmap=cmap or (DIVERGING if diverging else SEQUENTIAL),
                   clim=clim, show_scalar_bar=scalar_bar, scalar_bar_args=bar_args, **kw, **mesh_kw)
        if scalar_bar:
            bar = p.scalar_bars[bar_args["title"]]
            use_font(bar.GetTitleTextProperty(), bar.GetLabelTextProperty())
    if title:
        add_title(p, title, name=f"{name}-title")
    if up is not None:  # after the actors: the clipping range is set from them
        orient(p, mesh, up, front)
    return p


def vtk_text(text: str) -> str:
    """``text`` as VTK draws it: VTK's text renderer drops an ASCII "|", so it becomes "∣" (U+2223)."""
    return str(text).replace("|", "\u2223")


def _font_file() -> str | None:
    """DejaVu Sans (shipped with matplotlib): VTK's own fonts lack ‖, ∣, ψ and λ."""
    global _FONT
    if _FONT is None:
        from matplotlib import font_manager

        try:
            _FONT = font_manager.findfont("DejaVu Sans", fallback_to_default=True)
        except Exception:  # no font at all: keep VTK's
            _FONT = ""
    return _FONT or None


_FONT: str | None = None


def use_font(*props) -> None:
    """Draw these VTK text properties with :func:`_font_file`'s font."""
    path = _font_file()
    if path is None:
        return
    for prop in props:
        prop.SetFontFamily(4)  # VTK_FONT_FILE
        prop.SetFontFile(path)


def add_title(plotter, text: str, *, name: str = "title", font_size: int = 10, **kw):
    """A title at the top left of the current panel, in the font that draws every symbol."""
    actor = plotter.add_text(vtk_text(text), font_size=font_size, color="black", name=name, **kw)
    prop = actor.prop if hasattr(actor, "prop") else actor.GetTextProperty()
    use_font(prop)
    return actor


def symmetric_range(values, balance: float = 1.5) -> tuple[float, float]:
    """A colour range (-m, m) centred on 0 for a signed field, in which both signs show.

    m is max |values|, but at most ``balance`` times the extreme of the weaker sign:
    a Mexican hat's negative lobe is several times weaker than its peak, and with
    m = peak it would be drawn nearly white. Values beyond ±m take the end colours.
    """
    v = np.asarray(values, dtype=np.float64)
    m = float(np.abs(v).max()) or 1.0
    weaker = min(float(v.max()), float(-v.min()))
    if weaker > 0:
        m = min(m, balance * weaker)
    return -m, m


def _ball_radius(mesh: Mesh, factor: float) -> float:
    diag = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    return factor * diag


def kernel_at(mesh: Mesh, values, center: int, *, plotter=None, ball: float = 0.015,
              title: str | None = None, focus: bool = True, off_screen: bool | None = None, **kw):
    """A kernel θ(x, ·) centred at vertex ``center``, with a black ball there (Figs. 2–3).

    With ``focus`` the camera looks at the centre from outside the shape.
    """
    import pyvista as pv

    p = scalar_field(mesh, values, plotter=plotter, title=title, off_screen=off_screen, **kw)
    c = np.asarray(mesh.vertices[int(center)], dtype=np.float64)
    sphere = pv.Sphere(radius=_ball_radius(mesh, ball), center=c)
    p.add_mesh(sphere, color="black", name="center")
    if focus:
        look_at(p, mesh, c)
    return p


_AXES = {"x": 0, "y": 1, "z": 2}


def _axis(name) -> np.ndarray:
    """"x", "+y", "-z" (or a 3-vector) as a unit vector."""
    if isinstance(name, str):
        text = name.strip().lower()
        sign = -1.0 if text.startswith("-") else 1.0
        axis = text.lstrip("+-")
        if axis not in _AXES:
            raise InputError(f"an axis is 'x', 'y' or 'z' with an optional sign, got {name!r}")
        v = np.zeros(3)
        v[_AXES[axis]] = sign
        return v
    v = np.asarray(name, dtype=np.float64).reshape(3)
    if not np.linalg.norm(v) > 0:
        raise InputError("an axis vector must not be zero")
    return v / np.linalg.norm(v)


def orient(plotter, mesh: Mesh, up="y", front="+z") -> None:
    """Stand the mesh upright: axis ``up`` points up the screen, its ``front`` side faces us.

    The camera looks from the front, a little from the right and from above, at the
    whole shape. OBJ files are usually y-up (the default); scans are often z-up
    (``up="z", front="-y"``).
    """
    u, f = _axis(up), _axis(front)
    f = f - (f @ u) * u
    if np.linalg.norm(f) < 1e-9:
        raise InputError(f"front {front!r} must not be along up {up!r}")
    f /= np.linalg.norm(f)
    right = np.cross(u, f)
    d = f + 0.35 * right + 0.25 * u
    d /= np.linalg.norm(d)
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    centre = (lo + hi) / 2
    diag = float(np.linalg.norm(hi - lo)) or 1.0
    plotter.camera_position = [tuple(centre + 2.2 * diag * d), tuple(centre), tuple(u)]
    plotter.renderer.ResetCameraClippingRange()


def look_at(plotter, mesh: Mesh, point) -> None:
    """Place the camera outside the shape on the ray from its centroid through ``point``."""
    centroid = mesh.vertices.mean(axis=0)
    d = np.asarray(point, dtype=np.float64) - centroid
    if np.linalg.norm(d) < 1e-12:
        d = np.array([1.0, 1.0, 1.0])
    d = d / np.linalg.norm(d)
    diag = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    up = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    plotter.camera_position = [tuple(centroid + 2.2 * diag * d), tuple(centroid), tuple(up)]


def feature_glyphs(mesh: Mesh, feats, *, size: float = 0.01):
    """Balls at the keypoints whose radius grows with the scale, as one ``pyvista.PolyData``.

    The radius is ``size · diag · (1 + log2(t / t_min))``; None when there are no keypoints.
    """
    import pyvista as pv

    if not len(feats):
        return None
    t = np.asarray(feats.t, dtype=np.float64)
    radii = _ball_radius(mesh, size) * (1 + np.log2(t / t.min()))
    cloud = pv.PolyData(np.asarray(feats.position, dtype=np.float64))
    cloud.point_data["radius"] = radii
    return cloud.glyph(scale="radius", orient=False,
                       geom=pv.Sphere(radius=1.0, theta_resolution=16, phi_resolution=16))


def features(mesh: Mesh, feats, *, plotter=None, values=None, color: str = "limegreen",
             size: float = 0.01, title: str | None = None, off_screen: bool | None = None, **kw):
    """Keypoints as balls whose radius grows with the scale (Fig. 8; see :func:`feature_glyphs`)."""
    p = scalar_field(mesh, values, plotter=plotter, title=title, off_screen=off_screen, **kw)
    glyphs = feature_glyphs(mesh, feats, size=size)
    if glyphs is not None:
        p.add_mesh(glyphs, color=color, name="features")
    return p


def mesh_row(meshes, titles=None, scalars=None, *, off_screen: bool | None = None,
             window_size=None, link_views: bool = True, shared_range: bool = False,
             up="y", front="+z", **kw):
    """A row of meshes (residual shapes, filtered shapes, bands: Figs. 2–4, 7, 9–11).

    Every panel with scalars gets its own colour bar under it, titled like the panel
    (``shared_range=True`` gives all panels the colour range of the whole row, so
    that their colours compare). Signed fields use a diverging map centred on 0.
    """
    meshes = list(meshes)
    n = len(meshes)
    if titles is not None and len(titles) != n:
        raise InputError(f"{n} meshes but {len(titles)} titles")
    if scalars is not None and len(scalars) != n:
        raise InputError(f"{n} meshes but {len(scalars)} scalar fields")
    clim = None
    if shared_range and scalars is not None:
        allv = np.concatenate([np.ravel(s) for s in scalars])
        signed = bool(allv.min() < 0 < allv.max())
        clim = symmetric_range(allv) if signed else (float(allv.min()), float(allv.max()))
    p = new_plotter(off_screen=off_screen, shape=(1, n),
                    window_size=window_size or (320 * n, 400))
    for i, m in enumerate(meshes):
        p.subplot(0, i)
        s = None if scalars is None else scalars[i]
        title = None if titles is None else str(titles[i])
        # a colour bar is keyed by its title in pyvista: each panel's must be its own
        bar = {"title": title or f"panel {i + 1}", "color": "black", "vertical": False,
               "position_x": 0.1, "position_y": 0.03, "width": 0.8, "height": 0.08,
               "fmt": "%.2g", "n_labels": 3, "title_font_size": 12, "label_font_size": 10}
        scalar_field(m, s, plotter=p, title=title if s is None else None, name=f"mesh{i}",
                     clim=clim, scalar_bar=s is not None, up=up, front=front,
                     scalar_bar_args=bar, **kw)
    if link_views:
        p.link_views()
    return p


def screenshot(plotter, path: str | os.PathLike, *, overwrite: bool = True) -> str:
    """Save the plotter's picture to ``path`` (PNG) atomically; returns the path."""
    with atomic_path(path, overwrite=overwrite) as tmp:
        plotter.screenshot(str(tmp))
    return str(path)


# -- curves (matplotlib) ---------------------------------------------------------


def curve_functions(x, functions, labels=None, *, ax=None, title: str | None = None,
                    xlabel: str = "arc length"):
    """Functions on a 1D manifold (Fig. 1 left): one line per row of ``functions`` (T, n)."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.5))
    f = np.atleast_2d(functions)
    for i, row in enumerate(f):
        ax.plot(x, row, label=None if labels is None else labels[i])
    if labels is not None:
        ax.legend()
    ax.set_xlabel(xlabel)
    if title:
        ax.set_title(title)
    return ax


def spectrum(values, kernels, labels=None, *, ax=None, title: str | None = None):
    """Kernels in the Fourier domain against the eigenvalue index (Fig. 1 right)."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.5))
    g = np.atleast_2d(kernels)
    for i, row in enumerate(g):
        ax.plot(np.arange(len(values)), row, label=None if labels is None else labels[i])
    if labels is not None:
        ax.legend()
    ax.set_xlabel("k")
    if title:
        ax.set_title(title)
    return ax


def truncation_curves(percent, errors, labels, *, ax=None, title: str | None = None):
    """Accuracy against the percentage of eigenfunctions used (Fig. 5), log scale."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.5))
    for row, lab in zip(np.atleast_2d(errors), labels, strict=True):
        ax.semilogy(percent, np.maximum(row, 1e-17), marker="o", label=lab)
    ax.set_xlabel("eigenfunctions used (%)")
    ax.set_ylabel("relative error of ψ_t(x, x)")
    ax.legend()
    if title:
        ax.set_title(title)
    return ax


def correspondence_curves(thresholds, curves, labels, *, ax=None, title: str | None = None):
    """Kim et al.'s curves: the fraction of matches within each geodesic error (√area units).

    ``curves`` (D, m) from :func:`mhw.apps.correspondence.error_curve` at ``thresholds`` (m,).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.5))
    for row, lab in zip(np.atleast_2d(curves), labels, strict=True):
        ax.plot(thresholds, row, label=lab)
    ax.set_xlabel("geodesic error / √area")
    ax.set_ylabel("fraction of correspondences")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend()
    if title:
        ax.set_title(title)
    return ax
