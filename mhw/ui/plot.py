"""Plots: pyvista for surfaces (Figs. 2–4, 7–11), matplotlib for curves (Figs. 1, 5, 6).

Every surface function draws into a ``pyvista.Plotter`` (a new one unless
``plotter=`` is given) and returns it, so calls compose and the caller
decides: ``.show()`` in a window or a notebook, ``.screenshot(path)``
off-screen. Pass ``off_screen=True`` (or set ``pyvista.OFF_SCREEN``) on a
machine without a display.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Literal, ParamSpec, TypeVar, overload

import numpy as np
import numpy.typing as npt

from mhw._files import atomic_path
from mhw.errors import InputError, InputTypeError, MhwWarning, remedy, warn
from mhw.mesh.convert import as_mesh
from mhw.mesh.mesh import Mesh
from mhw.ui.balls import feature_glyphs
from mhw.ui.camera import default_centre, default_up, default_view, look_at, orient
from mhw.ui.display import display_problem, headless_rendering, in_jupyter, quiet_wasm_setup

if TYPE_CHECKING:
    import pyvista
    from matplotlib.axes import Axes
    from vtkmodules.vtkCommonCore import vtkLookupTable
    from vtkmodules.vtkRenderingAnnotation import vtkScalarBarActor
    from vtkmodules.vtkRenderingCore import vtkTextProperty

    from mhw.apps.features import Features

__all__ = [
    "new_plotter",
    "correspondence_curves",
    "scalar_field",
    "kernel_at",
    "look_at",
    "orient",
    "default_view",
    "default_centre",
    "default_up",
    "colour_bar_labels",
    "label_colour_bar",
    "features",
    "feature_glyphs",
    "symmetric_range",
    "mesh_row",
    "screenshot",
    "curve_functions",
    "spectrum",
    "truncation_curves",
]

#: The colormaps mhw draws with (matplotlib's names, as pyvista's hints spell them).
MhwColormap = Literal["RdBu_r", "viridis"]
#: Diverging colormap for signed fields (wavelets, detail bands), centred on 0.
DIVERGING: MhwColormap = "RdBu_r"
SEQUENTIAL: MhwColormap = "viridis"


def new_plotter(*, off_screen: bool | None = None, window_size: tuple[int, int] = (800, 600),
                shape: tuple[int, int] = (1, 1), **kw: Any) -> pyvista.Plotter:
    """A ``pyvista.Plotter`` with mhw's defaults (white background).

    ``off_screen`` defaults to pyvista's setting, and to True where no window can open (no display,
    outside Jupyter): there ``.show()`` draws the figure off-screen and warns, in mhw's words, how
    to keep it (:func:`screenshot`), instead of VTK's "cannot start event loop"."""
    import pyvista as pv

    headless = off_screen is None and not pv.OFF_SCREEN and not in_jupyter() and display_problem() is not None
    if off_screen is None:
        off_screen = bool(pv.OFF_SCREEN) or headless
    quiet_wasm_setup()
    with headless_rendering():
        p = pv.Plotter(off_screen=off_screen, window_size=list(window_size), shape=shape, **kw)
    p.set_background("white")
    if headless:
        p.show = _told_headless(p.show)  # type: ignore[method-assign]  # this plotter's own show, on purpose
    return p


_P = ParamSpec("_P")
_R = TypeVar("_R")


def _told_headless(show: Callable[_P, _R]) -> Callable[_P, _R]:
    """``show`` that first says that nothing can be shown here, and what to do instead."""
    def headless_show(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        warn(f"no display here ({display_problem() or 'no window'}, not in Jupyter): the figure is drawn "
             f"off-screen and not shown; save it with {remedy('screenshot')}, or run under xvfb-run", MhwWarning)
        return show(*args, **kwargs)
    return headless_show


def scalar_field(mesh: Mesh, values: npt.ArrayLike | None = None, *, plotter: pyvista.Plotter | None = None,
                 diverging: bool | None = None,
                 cmap: str | None = None, clim: tuple[float, float] | None = None, title: str | None = None,
                 show_edges: bool = False, scalar_bar: bool = True, bar_title: str = "",
                 name: str = "field", up: str | npt.ArrayLike | None = None,
                 front: str | npt.ArrayLike | None = None, view: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
                 camera: bool = True,
                 bar_labels: int = 5, off_screen: bool | None = None, **mesh_kw: Any) -> pyvista.Plotter:
    """A scalar field (n,) on the mesh (an :class:`mhw.Mesh` or any mesh :func:`mhw.mesh.as_mesh`
    takes, as every figure here); signed fields get a diverging colormap centred on 0.

    ``diverging`` defaults to True when the values take both signs. The colour bar's labels
    come from :func:`colour_bar_labels` (distinct, with a shared power of ten, "≥"/"≤" at a
    clipped end). With ``camera`` the view is set by :func:`orient` (``up``, ``front``, ``view``;
    None chooses, see there).
    """
    mesh = as_mesh(mesh, caller="mhw.plot.scalar_field")
    p = plotter if plotter is not None else new_plotter(off_screen=off_screen)
    poly = mesh.to_pyvista()
    kw: dict[str, Any] = dict(show_edges=show_edges, smooth_shading=mesh.dim == 2,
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
        bar_args = {"title": bar_title, "color": "black", "vertical": False, "position_x": 0.15,
                    "position_y": 0.09, "width": 0.7, "height": 0.05,
                    **mesh_kw.pop("scalar_bar_args", {})}
        bar_args["title"] = vtk_text(bar_args["title"])
        # pyvista's hints name only its own colour maps and a TypedDict of the bar's arguments
        p.add_mesh(poly, scalars="values", cmap=cmap or (DIVERGING if diverging else SEQUENTIAL),  # type: ignore[arg-type]
                   clim=clim, show_scalar_bar=scalar_bar, scalar_bar_args=bar_args,  # type: ignore[arg-type]
                   **kw, **mesh_kw)
        if scalar_bar:
            label_colour_bar(p.scalar_bars[bar_args["title"]], clim, v, n_labels=bar_labels)
    if title:
        add_title(p, title, name=f"{name}-title")
    if camera:  # after the actors: the clipping range is set from them; room for the bar
        barred = values is not None and scalar_bar
        orient(p, mesh, up, front, view=view, fill=0.66 if barred else 0.85, lift=0.07 if barred else 0.0)
    return p


def colour_bar_labels(lo: float, hi: float, *, below: bool = False, above: bool = False,
                      n: int = 5) -> tuple[np.ndarray, list[str], int]:
    """Where a colour bar of the range [lo, hi] is labelled, the labels, and their power of ten.

    Returns ``(positions, labels, exponent)``: the ends and round values between them (at most
    ``n`` in all, in data units), each label written as value / 10**exponent with as many
    decimals as make the labels distinct; ``exponent`` is 0 for ranges between 0.01 and 10⁴,
    else the power of ten of the larger end (the caller writes "×10ᵉ" once, in the title).
    ``below`` / ``above`` say that values lie beyond an end (a clipped range): that end's
    label gets "≤" / "≥". Minus signs are U+2212.
    """
    from matplotlib.ticker import MaxNLocator

    lo, hi = float(lo), float(hi)
    if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
        raise InputError(f"a colour range needs finite lo < hi, got ({lo}, {hi})")
    big = max(abs(lo), abs(hi))
    exponent = int(np.floor(np.log10(big)))
    exponent = 0 if -2 <= exponent <= 3 else exponent
    scale = 10.0 ** exponent
    a, b = lo / scale, hi / scale
    width = b - a
    margin = min(0.35, 0.7 / max(n - 1, 1)) * width  # a round value near an end would collide with it
    inner = [t for t in MaxNLocator(nbins=max(n - 1, 1), steps=[1, 2, 2.5, 5, 10]).tick_values(a, b)
             if a + margin < t < b - margin][: max(n - 2, 0)]
    ticks = np.array([a, *inner, b])
    step = np.diff(ticks).min()
    decimals = max(0, -int(np.floor(np.log10(step))))
    while decimals < 15:
        labels = [_signed(f"{t:.{decimals}f}") for t in ticks]
        exact = all(abs(round(t, decimals) - t) <= 1e-9 * width for t in inner) and \
            all(abs(round(t, decimals) - t) <= 0.02 * width for t in (a, b))
        if len(set(labels)) == len(labels) and exact:
            break
        decimals += 1
    if below:
        labels[0] = "≤ " + labels[0]
    if above:
        labels[-1] = "≥ " + labels[-1]
    return np.array([lo, *(np.asarray(inner) * scale), hi]), labels, exponent  # the ends exactly


def _signed(text: str) -> str:
    """A number as printed, with a typographic minus and without "-0"."""
    if text.startswith("-") and not text.strip("-0."):
        text = text[1:]
    return text.replace("-", "\u2212")


_SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")


def power_of_ten(exponent: int) -> str:
    """"×10⁻⁹" for -9; "" for 0."""
    return "" if exponent == 0 else "\u00d710" + str(exponent).translate(_SUPERSCRIPT)


def label_colour_bar(bar: vtkScalarBarActor, clim: tuple[float, float], values: npt.ArrayLike | None = None, *,
                     n_labels: int = 5, title: str | None = None) -> list[str]:
    """Label a ``vtkScalarBarActor`` of range ``clim`` by :func:`colour_bar_labels`; returns the labels.

    Values beyond the range are drawn in the bar's end colours (:func:`pin_end_colours`).
    The labels are the lookup table's annotations (VTK's own tick labels, printed with one C
    format, repeat "0.000341" on a nearly flat field and run past the panel's edge); the power
    of ten joins the title, and "nearly constant" where the range is below 0.1 % of its
    values (a heat kernel at a large t). ``values`` (n,) mark a clipped end with "≥"/"≤".
    ``title`` defaults to the bar's title before an earlier labelling's additions.
    """
    lo, hi = float(clim[0]), float(clim[1])
    if not hi > lo:
        hi = lo + 1.0
    below = above = False
    if values is not None and np.size(values):
        v = np.asarray(values, dtype=np.float64)
        tol = 1e-6 * (hi - lo)
        below, above = bool(v.min() < lo - tol), bool(v.max() > hi + tol)
    ticks, labels, exponent = colour_bar_labels(lo, hi, below=below, above=above, n=n_labels)
    from vtkmodules.vtkCommonCore import vtkLookupTable

    lut = bar.GetLookupTable()
    if isinstance(lut, vtkLookupTable):  # pyvista's bars' (a colour transfer function has no ends to pin)
        pin_end_colours(lut)
    lut.ResetAnnotations()
    for t, text in zip(ticks, labels, strict=True):
        lut.SetAnnotation(float(t), text)
    bar.SetDrawTickLabels(False)
    bar.SetDrawAnnotations(True)
    bar.SetAnnotationTextScaling(False)
    if title is None:
        title = bar.GetTitle().split("  ")[0]
    flat = "nearly constant" if hi - lo < 1e-3 * max(abs(lo), abs(hi)) else ""
    bar.SetTitle("  ".join(s for s in (title.strip(), power_of_ten(exponent), flat) if s))
    for prop in (bar.GetAnnotationTextProperty(), bar.GetTitleTextProperty()):
        prop.SetColor(0.0, 0.0, 0.0)
        prop.SetBold(False)
        prop.SetShadow(False)
    use_font(bar.GetTitleTextProperty(), bar.GetAnnotationTextProperty())
    return labels


def pin_end_colours(lut: vtkLookupTable) -> None:
    """Values below or above the range take the table's first or last colour, the bar's ends
    (which :func:`label_colour_bar` marks "≤"/"≥"), whatever VTK's default for out-of-range
    colours: every colour drawn has its place on the bar."""
    n = lut.GetNumberOfTableValues()
    lut.SetBelowRangeColor(lut.GetTableValue(0))
    lut.SetAboveRangeColor(lut.GetTableValue(n - 1))
    lut.SetUseBelowRangeColor(True)
    lut.SetUseAboveRangeColor(True)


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


def use_font(*props: vtkTextProperty) -> None:
    """Draw these VTK text properties with :func:`_font_file`'s font."""
    path = _font_file()
    if path is None:
        return
    for prop in props:
        prop.SetFontFamily(4)  # VTK_FONT_FILE
        prop.SetFontFile(path)


#: The places ``pyvista.Plotter.add_text`` names (a ``CornerAnnotation`` there).
Corner = Literal["lower_left", "lower_right", "upper_left", "upper_right",
                 "lower_edge", "upper_edge", "right_edge", "left_edge"]


@overload
def add_title(plotter: pyvista.Plotter, text: str, *, position: Sequence[float], name: str = ...,
              font_size: int = ..., **kw: Any) -> pyvista.Text: ...
@overload
def add_title(plotter: pyvista.Plotter, text: str, *, position: Corner = ..., name: str = ...,
              font_size: int = ..., **kw: Any) -> pyvista.CornerAnnotation: ...
def add_title(plotter: pyvista.Plotter, text: str, *, position: Corner | Sequence[float] = "upper_left",
              name: str = "title", font_size: int = 10, **kw: Any) -> pyvista.CornerAnnotation | pyvista.Text:
    """A title at the top left of the current panel (or at ``position``: a corner or an edge's name,
    a ``CornerAnnotation``; or a point, a ``Text``, as ``pyvista.Plotter.add_text`` has it), in the
    font that draws every symbol."""
    actor = plotter.add_text(vtk_text(text), position=position, font_size=font_size, color="black", name=name,
                             **kw)
    prop = actor.prop if hasattr(actor, "prop") else actor.GetTextProperty()
    use_font(prop)
    return actor


def symmetric_range(values: npt.ArrayLike, balance: float = 1.5, keep: float = 0.95) -> tuple[float, float]:
    """A colour range (-m, m) centred on 0 for a signed field, in which both signs show.

    m is max |values|, but at most ``balance`` times the extreme of the weaker sign:
    a Mexican hat's negative lobe is several times weaker than its peak, and with
    m = peak it would be drawn nearly white. Values beyond ±m take the end colours (the
    colour bar marks that end "≥"/"≤"). m is never below the ``keep`` quantile of |values|,
    so at most 1 − ``keep`` of the vertices are clipped: a weaker sign that is only a faint
    ripple (a broad wavelet's at large t) would otherwise draw the whole field in one dark colour.
    """
    v = np.asarray(values, dtype=np.float64)
    a = np.abs(v)
    peak = float(a.max()) or 1.0
    weaker = min(float(v.max()), float(-v.min()))
    m = peak
    if weaker > 0:
        m = min(peak, max(balance * weaker, float(np.quantile(a, keep))))
    return -m, m


def _ball_radius(mesh: Mesh, factor: float) -> float:
    diag = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    return factor * diag


def kernel_at(mesh: Mesh, values: npt.ArrayLike, center: int, *, plotter: pyvista.Plotter | None = None,
              ball: float = 0.015,
              title: str | None = None, focus: bool = True, off_screen: bool | None = None,
              **kw: Any) -> pyvista.Plotter:
    """A kernel θ(x, ·) centred at vertex ``center``, with a black ball there (Figs. 2–3).

    With ``focus`` the camera looks at the centre from outside the shape.
    """
    import pyvista as pv

    mesh = as_mesh(mesh, caller="mhw.plot.kernel_at")
    p = scalar_field(mesh, values, plotter=plotter, title=title, off_screen=off_screen, **kw)
    c = np.asarray(mesh.vertices[int(center)], dtype=np.float64)
    sphere = pv.Sphere(radius=_ball_radius(mesh, ball), center=c)
    p.add_mesh(sphere, color="black", name="center")
    if focus:
        look_at(p, mesh, c)
    return p


def features(mesh: Mesh, feats: Features, *, plotter: pyvista.Plotter | None = None,
             values: npt.ArrayLike | None = None, color: str = "limegreen",
             title: str | None = None, off_screen: bool | None = None, **kw: Any) -> pyvista.Plotter:
    """Keypoints as balls whose radius follows the scale, none hiding another or the shape (Fig. 8;
    see :mod:`mhw.ui.balls`).

    The title defaults to the count and the scales, e.g. "34 features, t = 5 … 80".
    """
    mesh = as_mesh(mesh, caller="mhw.plot.features")
    if title is None:
        title = f"{len(feats)} features"
        if len(feats):
            t = np.asarray(feats.t, dtype=np.float64)
            title += f", t = {t.min():.3g}" + (f" \u2026 {t.max():.3g}" if t.max() > t.min() else "")
    p = scalar_field(mesh, values, plotter=plotter, title=title, off_screen=off_screen, **kw)
    glyphs = feature_glyphs(mesh, feats)
    if glyphs is not None:
        p.add_mesh(glyphs, color=color, name="features")
    return p


def grid_shape(n: int) -> tuple[int, int]:
    """Rows and columns of :func:`mesh_row`'s panels: one row up to 3, else 2 rows (3 for more than 8)."""
    rows = 1 if n <= 3 else 2 if n <= 8 else 3
    return rows, -(-n // rows)


def mesh_row(meshes: Sequence[Mesh], titles: Sequence[str] | None = None,
             scalars: Sequence[npt.ArrayLike] | None = None, *, off_screen: bool | None = None,
             window_size: tuple[int, int] | None = None, link_views: bool = True, shared_range: bool = False,
             up: str | npt.ArrayLike | None = None, front: str | npt.ArrayLike | None = None,
             **kw: Any) -> pyvista.Plotter:
    """Panels of meshes (residual shapes, filtered shapes, bands: Figs. 2–4, 7, 9–11).

    Up to 3 panels in a row, more in a grid (:func:`grid_shape`), each 320 × 400
    pixels. Each panel's title is at its top; every panel with scalars gets its own colour
    bar under the shape, on its own range (``shared_range=True`` gives all panels the range
    of the whole set, so that their colours compare). Signed fields use a diverging map
    centred on 0. The camera is :func:`orient`'s, the same for all panels.
    """
    meshes = [as_mesh(m, caller="mhw.plot.mesh_row") for m in meshes]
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
    rows, cols = grid_shape(n)
    p = new_plotter(off_screen=off_screen, shape=(rows, cols),
                    window_size=window_size or (320 * cols, 400 * rows))
    view = default_view(meshes[0], up) if front is None and n else None  # one camera, chosen on the first
    for i, m in enumerate(meshes):
        p.subplot(i // cols, i % cols)
        s = None if scalars is None else scalars[i]
        title = None if titles is None else str(titles[i])
        # pyvista keys a colour bar by its title: each panel's key is its own (blank) title
        bar = {"title": " " * (i + 1), "color": "black", "vertical": False,
               "position_x": 0.12, "position_y": 0.07, "width": 0.76, "height": 0.08}
        scalar_field(m, s, plotter=p, name=f"mesh{i}", clim=clim, scalar_bar=s is not None,
                     up=up, front=front, view=view, scalar_bar_args=bar, bar_labels=3, **kw)
        if title:
            add_title(p, title, name=f"mesh{i}-title", position="upper_edge")
    if link_views:
        p.link_views()
    return p


#: What :func:`screenshot` writes (what VTK's image writers take).
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def screenshot(plotter: pyvista.Plotter, path: str | os.PathLike, *, overwrite: bool = False) -> str:
    """Save the plotter's picture to ``path`` (PNG) atomically; returns the path. An existing file
    is replaced only with ``overwrite=True`` (as every writer of mhw: :func:`mhw.save_mesh`,
    :meth:`mhw.Features.to_csv`, the transforms' stores, the command line's ``--force``)."""
    if isinstance(plotter, (str, os.PathLike)):
        raise InputTypeError("screenshot takes the plotter first: screenshot(plotter, path)")
    if not isinstance(path, (str, os.PathLike)):
        raise InputTypeError(f"screenshot's path must be a file path, got {type(path).__name__}")
    suffix = os.path.splitext(str(path))[1].lower()
    if suffix not in IMAGE_SUFFIXES:
        raise InputError(f"{path}: a screenshot is written as {', '.join(IMAGE_SUFFIXES)}; give a path "
                         "ending in one of them (for example figure.png)")
    with atomic_path(path, overwrite=overwrite) as tmp:
        plotter.screenshot(str(tmp))
    return str(path)


# -- curves (matplotlib) ---------------------------------------------------------


def curve_functions(x: npt.ArrayLike, functions: npt.ArrayLike,
                    labels: Sequence[str] | None = None, *, ax: Axes | None = None, title: str | None = None,
                    xlabel: str = "arc length") -> Axes:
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


def spectrum(values: np.ndarray, kernels: npt.ArrayLike, labels: Sequence[str] | None = None, *,
             ax: Axes | None = None, title: str | None = None) -> Axes:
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


def truncation_curves(percent: npt.ArrayLike, errors: npt.ArrayLike, labels: Sequence[str], *,
                      ax: Axes | None = None, title: str | None = None) -> Axes:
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


def correspondence_curves(thresholds: npt.ArrayLike, curves: npt.ArrayLike, labels: Sequence[str], *,
                          ax: Axes | None = None, title: str | None = None) -> Axes:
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
