"""The camera of every figure and of the viewer: which way is up, which side faces us, where to look.

:func:`orient` stands a mesh upright with a given ``up`` and ``front``, or, without ``front``,
takes :func:`default_view`: among views around the up axis, from above and from below, the one
that sees the most of the shape's saliency (:func:`mhw.ui.saliency.vertex_saliency`,
depth-tested), as Lee, Varshney and Jacobs (2005) choose a viewpoint; the silhouette only breaks
near ties, and a view along a markedly longest axis is never taken (a rod end-on).
:func:`default_centre` is the vertex the viewer's kernel starts at: the strongest keypoint, or
the most salient vertex, that this view sees facing it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from mhw.errors import InputError
from mhw.mesh.mesh import Mesh
from mhw.ui.saliency import points3, surface_samples, vertex_normals3, vertex_saliency, view_frame, visible

if TYPE_CHECKING:
    import pyvista

    from mhw.apps.features import Features

__all__ = ["orient", "look_at", "default_up", "default_view", "default_centre", "axis_vector"]

_AXES = {"x": 0, "y": 1, "z": 2}

#: Elevations (degrees above the horizon of ``up``) of the candidate views, the first preferred on a tie.
ELEVATIONS = (20.0, -20.0, 50.0, -50.0)
#: What a view from each elevation's saliency counts: a person looks at a shape from a little above
#: rather than from below or from steeply above, unless that shows clearly more.
ELEVATION_WEIGHTS = (1.0, 0.8, 0.85, 0.7)
#: Candidate views around the up axis at each elevation.
AZIMUTHS = 12
#: Views within this fraction of the best visible saliency tie; the largest silhouette wins among them.
TIE = 0.03
#: An axis this many times longer than the next is never looked along (within :data:`END_ON_DEGREES`).
ELONGATED = 1.3
END_ON_DEGREES = 50.0


def axis_vector(name: str | npt.ArrayLike) -> np.ndarray:
    """"x", "+y", "-z" (a typographic minus "−z" too) or a 3-vector, as a unit vector."""
    if isinstance(name, str):
        text = name.strip().lower().replace("\u2212", "-")
        sign, axis = text[:-1].strip(), text[-1:]
        if axis not in _AXES or sign not in ("", "+", "-"):
            raise InputError(f"an axis is 'x', 'y' or 'z' with an optional sign ('-y', '+z'), got {name!r}")
        v = np.zeros(3)
        v[_AXES[axis]] = -1.0 if sign == "-" else 1.0
        return v
    try:
        v = np.asarray(name, dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise InputError(f"an axis is 'x', 'y' or 'z' with an optional sign, or a 3-vector; got {name!r}") \
            from None
    if not np.linalg.norm(v) > 0:
        raise InputError("an axis vector must not be zero; give e.g. (0, 0, 1) or 'z'")
    return v / np.linalg.norm(v)


def _three_quarter(front: np.ndarray, up: np.ndarray) -> np.ndarray:
    """From the front, a little from the right and from above (a three-quarter view)."""
    d = front + 0.35 * np.cross(up, front) + 0.25 * up
    return d / np.linalg.norm(d)


def default_up(mesh: Mesh, front: str | npt.ArrayLike | None = None) -> str:
    """The up :func:`orient` chooses: "y" (OBJ files are y-up), or "z" for a shape on a flat base.

    "z" when ``front`` is along y, when the mesh is flat across y, or when it stands on a flat
    cut facing −z (a scan's base): the faces within 11° of facing −z make at least 4 % of the
    area, three times those facing +z and more than those facing −y (a y-up shape's own base).
    """
    if front is not None:
        return "z" if abs(float(axis_vector(front)[1])) > 0.9 else "y"
    v = points3(mesh)
    extent = np.ptp(v, axis=0)
    if extent[1] <= 1e-9 * max(float(extent.max()), 1e-300):  # flat across y: y up would show its edge
        return "z"
    f = np.asarray(mesh.faces)
    if mesh.dim != 2 or not len(f):
        return "y"
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    area = np.linalg.norm(cross, axis=1)
    total = float(area.sum())
    if not total > 0:
        return "y"
    normal = cross / np.maximum(area, 1e-300)[:, None]

    def flat(axis: int, sign: float) -> float:
        return float(area[sign * normal[:, axis] > 0.98].sum()) / total

    base = flat(2, -1.0)
    return "z" if base >= 0.04 and base >= 3 * flat(2, 1.0) and base > flat(1, -1.0) else "y"


def _candidates(up: np.ndarray) -> np.ndarray:
    """(C, 3) unit view directions (towards the camera) around ``up``: :data:`AZIMUTHS` at each of
    :data:`ELEVATIONS`, starting from the usual front of OBJ files and scans (+z, else −y)."""
    f0 = np.array([0.0, 0.0, 1.0]) if abs(up[2]) < 0.9 else np.array([0.0, -1.0, 0.0])
    f0 = f0 - (f0 @ up) * up
    f0 /= np.linalg.norm(f0)
    r0 = np.cross(up, f0)
    out = []
    for e in np.radians(ELEVATIONS):
        for a in np.linspace(0, 2 * np.pi, AZIMUTHS, endpoint=False):
            out.append(np.cos(e) * (np.cos(a) * f0 + np.sin(a) * r0) + np.sin(e) * up)
    return np.array(out)


def _longest_axis(v: np.ndarray) -> np.ndarray | None:
    """The principal axis of the vertices when it is :data:`ELONGATED` times the next, else None."""
    c = v - v.mean(axis=0)
    _, sing, axes = np.linalg.svd(c, full_matrices=False)
    return axes[0] if sing.size > 1 and sing[0] > ELONGATED * sing[1] else None


def default_view(mesh: Mesh, up: str | npt.ArrayLike | None = None, *, centre: int | None = None,
                 saliency: npt.ArrayLike | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The view :func:`orient` takes without a front: ``(direction, up)`` unit 3-vectors
    (``direction`` from the shape towards the camera).

    Each candidate around ``up`` (default :func:`default_up`; :data:`AZIMUTHS` directions at each
    of :data:`ELEVATIONS`, so from below as well as from above) is scored by the saliency it
    sees: the sum over the surface samples visible from it (:func:`mhw.ui.saliency.visible`) of
    ``saliency`` (n,) (default :func:`mhw.ui.saliency.vertex_saliency`) times |n · direction|,
    the area the sample shows, times its elevation's weight (:data:`ELEVATION_WEIGHTS`).
    Views within :data:`TIE` of the best tie, and the largest
    silhouette among them wins, then the candidates' order (above before below). Views within
    :data:`END_ON_DEGREES` of a markedly longest axis are left out. With ``centre`` only views
    that see that vertex facing them are taken, if any does.
    """
    u = axis_vector(up if up is not None else default_up(mesh))
    v = points3(mesh)
    samples = surface_samples(mesh)
    s = vertex_saliency(mesh) if saliency is None else np.asarray(saliency, dtype=np.float64)
    if s.shape != (mesh.n_vertices,):
        raise InputError(f"saliency must have one value per vertex ({mesh.n_vertices}), got shape {s.shape}")
    at = samples.of(mesh, s)
    points = samples.points
    normals = vertex_normals3(mesh)
    if centre is not None:
        if not 0 <= int(centre) < mesh.n_vertices:
            raise InputError(f"centre {centre} is not a vertex (the mesh has {mesh.n_vertices})")
        points = np.vstack([points, v[int(centre)]])
    extent = float(np.linalg.norm(np.ptp(v, axis=0))) or 1.0
    longest = _longest_axis(v)
    scored = []
    weights = np.repeat(ELEVATION_WEIGHTS, AZIMUTHS)
    for rank, d in enumerate(_candidates(u)):
        if longest is not None and abs(float(d @ longest)) > np.cos(np.radians(END_ON_DEGREES)):
            continue
        seen, covered = visible(points, d, u, extent=extent)
        sees_centre = centre is None or bool(seen[-1] and normals[int(centre)] @ d > 0)
        seen = seen[: len(at)]
        score = weights[rank] * float(at[seen] @ np.abs(samples.normals[seen] @ d)) if at.size else 0.0
        scored.append((sees_centre, score, covered, -rank, d))
    if not scored:  # every candidate looks along the long axis (it is up itself): the usual front
        return _three_quarter(_candidates(u)[0], u), u
    if any(c[0] for c in scored):
        scored = [c for c in scored if c[0]]
    best = max(c[1] for c in scored)
    near = [c for c in scored if c[1] >= (1 - TIE) * best]
    return max(near, key=lambda c: c[2:4])[4], u


def default_centre(mesh: Mesh, direction: npt.ArrayLike, up: npt.ArrayLike, *,
                   saliency: npt.ArrayLike | None = None, features: Features | None = None) -> int:
    """The vertex a kernel is first shown at, seen from ``direction`` (towards the camera) with ``up``.

    The strongest of ``features`` (a :class:`mhw.Features`, strongest first) whose vertex this
    view sees facing it; without features (or none seen), the visible vertex facing the view
    whose ``saliency`` (default :func:`mhw.ui.saliency.vertex_saliency`) times its facing
    (n · direction) times exp(−(r / R)²) is largest, r being its distance from the middle of
    the picture and R half the picture's width: a wavelet there is seen whole. Never a fixed
    index: the visible vertex most central and facing when no saliency is seen.
    """
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    v = points3(mesh)
    samples = surface_samples(mesh)
    extent = float(np.linalg.norm(np.ptp(v, axis=0))) or 1.0
    seen, _ = visible(np.vstack([samples.points, v]), d, up, extent=extent, depth_cells=0.5)
    seen = seen[len(samples.points):]
    facing = vertex_normals3(mesh) @ d
    candidates = seen & (facing > 0.5)
    right, upward, _ = view_frame(d, up)
    screen = np.column_stack([v @ right, v @ upward])
    middle = (screen.max(axis=0) + screen.min(axis=0)) / 2
    half = max(float(np.ptp(screen, axis=0).max()) / 2, 1e-300)
    central = np.exp(-(np.linalg.norm(screen - middle, axis=1) / half) ** 2)
    if features is not None and len(features):
        good = candidates[np.asarray(features.vertex, dtype=np.int64)]
        if good.any():
            return int(features.vertex[int(np.argmax(good))])
    s = vertex_saliency(mesh) if saliency is None else np.asarray(saliency, dtype=np.float64)
    score = np.where(candidates, s * facing * central, -np.inf)
    if np.isfinite(score).any() and score.max() > 0:
        return int(np.argmax(score))
    return int(np.argmax(np.where(seen, central + facing, -np.inf)))


def orient(plotter: pyvista.Plotter, mesh: Mesh, up: str | npt.ArrayLike | None = None,
           front: str | npt.ArrayLike | None = None, *, centre: int | None = None,
           view: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
           fill: float = 0.8, lift: float = 0.0) -> None:
    """Stand the mesh upright: axis ``up`` points up the screen, its ``front`` side faces us.

    With ``front`` the camera looks from the front, a little from the right and from above;
    ``up`` then defaults to y (z when ``front`` is along y). Without ``front`` the view is
    :func:`default_view`'s (the side that shows the most saliency, facing vertex ``centre`` if
    one is given), or ``view``, a ``(direction, up)`` pair it returned. The camera is placed so
    that the shape fills ``fill`` of the panel's height or width, its centre ``lift`` of the
    height above the panel's (room for a colour bar below). Axes are "x", "-y", "+z" or
    3-vectors; scans are often z-up (``up="z"``).
    """
    if front is not None:
        u = axis_vector(up if up is not None else default_up(mesh, front))
        f = axis_vector(front)
        f = f - (f @ u) * u
        if np.linalg.norm(f) < 1e-9:
            raise InputError(f"front {front!r} must not be along up {up!r}; choose another axis for one of them")
        d = _three_quarter(f / np.linalg.norm(f), u)
    elif view is not None:
        d, u = (np.asarray(x, dtype=np.float64) for x in view)
    else:
        d, u = default_view(mesh, up, centre=centre)
    _fit_camera(plotter, points3(mesh), d, u, fill, lift)


def _fit_camera(plotter: pyvista.Plotter, points: np.ndarray, d: np.ndarray, up: np.ndarray, fill: float,
                lift: float = 0.0) -> None:
    """Look along -d at the points' projected centre from the distance at which they fill ``fill``,
    the camera moved down by ``lift`` of the visible height (the shape moves up)."""
    u = up - (up @ d) * d
    u /= np.linalg.norm(u)
    r = np.cross(u, d)
    x, y, z = points @ r, points @ u, points @ d
    centre = r * (x.max() + x.min()) / 2 + u * (y.max() + y.min()) / 2 + d * (z.max() + z.min()) / 2
    half_w, half_h = max(np.ptp(x) / 2, 1e-12), max(np.ptp(y) / 2, 1e-12)
    x0, y0, x1, y1 = plotter.renderer.GetViewport()
    width, height = plotter.window_size
    aspect = ((x1 - x0) * width) / max((y1 - y0) * height, 1)
    tan = np.tan(np.radians(plotter.camera.view_angle) / 2)
    dist = max(half_h, half_w / aspect) / (fill * tan) + np.ptp(z) / 2
    centre = centre - u * (lift * 2 * tan * (dist - np.ptp(z) / 2))
    plotter.camera_position = [tuple(centre + dist * d), tuple(centre), tuple(u)]
    plotter.renderer.ResetCameraClippingRange()


def look_at(plotter: pyvista.Plotter, mesh: Mesh, point: npt.ArrayLike, *, fill: float = 0.66,
            lift: float = 0.07) -> None:
    """Place the camera outside the shape on the ray from its centroid through ``point``.

    The shape fills ``fill`` of the panel's height or width, ``lift`` above its centre (see
    :func:`orient`): room for a colour bar.
    """
    v = points3(mesh)
    centroid = v.mean(axis=0)
    d = np.asarray(point, dtype=np.float64) - centroid
    if np.linalg.norm(d) < 1e-12:
        d = np.array([1.0, 1.0, 1.0])
    d = d / np.linalg.norm(d)
    up = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    _fit_camera(plotter, v, d, up, fill, lift)
