"""Where a shape is telling, and what a view sees of it: the default camera's measure.

Lee, Varshney and Jacobs (Mesh saliency, 2005) choose the view that shows the most salient
surface, saliency being a centre–surround difference of the mean curvature over a few scales.
mhw's measure is the Mexican hat's own: at a small scale t the MHW of the coordinates tends to
t Δv, whose half norm is the mean curvature (Section 6.2), and a broader wavelet is that of a
smoothed shape. So :func:`vertex_saliency` takes Lee et al.'s centre–surround of ‖Δv‖ (twice
the mean curvature) at three widths. It is eigen-free and needs about a hundred sparse products
of a vector: a heuristic for a camera, not a result with a bound.

What a view sees is depth-tested by an orthographic z-buffer of points spread over the surface
by area (:func:`surface_samples`, :func:`visible`): a point counts when nothing lies in front
of it in its cell of a grid across the view.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from mhw.mesh.mesh import Mesh
from mhw.mesh.repair import vertex_adjacency

__all__ = ["vertex_saliency", "surface_samples", "visible", "vertex_normals3", "SurfaceSamples"]

#: The widths of the centre at each scale, as fractions of the mesh's width in rings (√n): Lee et
#: al.'s 2ε … 6ε of the diagonal, roughly; the surround is twice as wide.
LEVELS = (0.01, 0.02, 0.04)
#: The most one-ring averagings the widest surround takes (a vertex's value spreads about √(k/2) rings).
MAX_AVERAGINGS = 256


def _averagings(n: int) -> list[int]:
    """The one-ring averagings of each level's centre for n vertices (its surround: four times as many)."""
    return [max(1, min(MAX_AVERAGINGS // 4, round(2 * (width * np.sqrt(n)) ** 2))) for width in LEVELS]


def points3(mesh: Mesh) -> np.ndarray:
    """The vertices (n, 3): planar meshes at z = 0."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    return v if v.shape[1] == 3 else np.column_stack([v, np.zeros(len(v))])


def _faces(mesh: Mesh) -> np.ndarray:
    f = np.asarray(mesh.faces, dtype=np.int64)
    return f if mesh.dim == 2 and f.ndim == 2 and f.shape[1] == 3 else np.zeros((0, 3), np.int64)


def _face_cross(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(F, 3): twice each face's area times its unit normal."""
    return np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])


def vertex_normals3(mesh: Mesh) -> np.ndarray:
    """Area-weighted vertex normals (n, 3), unit length (zero at a vertex of no face or off a surface)."""
    v, f = points3(mesh), _faces(mesh)
    n = np.zeros_like(v)
    if len(f):
        cross = _face_cross(v, f)
        for j in range(3):
            np.add.at(n, f[:, j], cross)
    length = np.linalg.norm(n, axis=1)
    return n / np.where(length > 0, length, 1.0)[:, None]


def _boundary_vertices(f: np.ndarray, n: int) -> np.ndarray:
    """(n,) bool: the vertices on an edge that only one face uses (a hole's or a sheet's rim)."""
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    key = edges[:, 0] * n + edges[:, 1]
    unique, count = np.unique(key, return_counts=True)
    rim = unique[count == 1]
    out = np.zeros(n, dtype=bool)
    out[rim // n] = True
    out[rim % n] = True
    return out


def vertex_saliency(mesh: Mesh) -> np.ndarray:
    """A saliency per vertex (n,) ≥ 0 (see the module).

    h = ‖M⁻¹ L v‖ (libigl's cotangent L, the lumped barycentric M) is twice the mean curvature,
    the MHW's limit at t → 0. At each of :data:`LEVELS` h averaged over each vertex's one-ring
    (half the vertex, half its neighbours' mean) as often as makes it that wide
    (:func:`_averagings`) is compared with h averaged four times as often (twice as wide), and
    |centre − surround| is divided by the area-weighted mean of h (each value at most its 99th
    percentile, so that a lone spike does not decide): a departure from the shape's own
    curvature, about 0 on a sphere and about 1 where the curvature doubles. The levels are
    summed. On the rims of holes (and their ring) h is set to its mean: the cotangent Laplacian
    there is not a curvature. A mesh without triangles, or a flat one, gets a constant.
    """
    import igl

    v, f = points3(mesh), _faces(mesh)
    n = len(v)
    if not len(f):
        return np.ones(n)
    cross = _face_cross(v, f)
    mass = np.bincount(f.ravel(), weights=np.repeat(np.linalg.norm(cross, axis=1) / 6, 3), minlength=n)
    on = mass > 0
    if not on.any():
        return np.ones(n)
    lap = sp.csr_matrix(igl.cotmatrix(v, f))
    lap.resize((n, n))
    lap.data = np.nan_to_num(lap.data, nan=0.0, posinf=0.0, neginf=0.0)  # degenerate triangles
    adj = vertex_adjacency(mesh)
    degree = np.asarray(adj.sum(axis=1)).ravel()
    average = sp.diags(np.where(degree > 0, 0.5 / np.maximum(degree, 1), 0.0)) @ adj \
        + sp.diags(np.where(degree > 0, 0.5, 1.0))
    rim = _boundary_vertices(f, n)
    rim |= (adj @ rim.astype(np.float64)) > 0  # and their ring: the rim's value leaks into it
    h = np.linalg.norm(lap @ v, axis=1) / np.where(on, mass, 1.0)  # |Δv| = 2|H|
    inner = on & ~rim
    if not inner.any():
        return np.where(on, 1.0, 0.0)
    scale = float(mass[inner] @ h[inner] / mass[inner].sum())
    if not scale > 0:
        return np.where(on, 1.0, 0.0)
    h[~inner] = scale  # no step at a rim or a loose vertex for the surround to find
    total = np.zeros(n)
    smoothed, done = {0: h}, 0
    x = h
    levels = _averagings(n)
    for steps in sorted({k for level in levels for k in (level, 4 * level)}):
        for _ in range(steps - done):
            x = average @ x
        smoothed[steps], done = x, steps
    for level in levels:
        c = np.abs(smoothed[level] - smoothed[4 * level])
        c[rim | ~on] = 0.0
        if c.any():
            total += np.minimum(c, np.quantile(c[on], 0.99)) / scale
    return total if total.any() else np.where(on, 1.0, 0.0)


@dataclass(frozen=True)
class SurfaceSamples:
    """Points spread over the surface by area (fixed seed): ``points`` (s, 3), their faces' unit
    ``normals`` (s, 3), the ``faces`` (s,) they lie on and their barycentric ``weights`` (s, 3),
    so that a vertex field x reads ``(weights * x[mesh.faces[faces]]).sum(1)`` at them. A mesh
    without triangles is sampled at its vertices (normals zero, ``faces`` −1)."""

    points: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    weights: np.ndarray

    def of(self, mesh: Mesh, values: np.ndarray) -> np.ndarray:
        """A vertex field (n,) at the samples (s,)."""
        values = np.asarray(values, dtype=np.float64)
        if self.faces.size and self.faces[0] < 0:
            return values
        return np.einsum("sk,sk->s", self.weights, values[np.asarray(mesh.faces)[self.faces]])


def surface_samples(mesh: Mesh, count: int = 12000) -> SurfaceSamples:
    """``count`` points over the surface, each face drawn in proportion to its area (seed 0)."""
    v, f = points3(mesh), _faces(mesh)
    if not len(f):
        return SurfaceSamples(v, np.zeros_like(v), np.full(len(v), -1), np.ones((len(v), 3)) / 3)
    cross = _face_cross(v, f)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    normal = cross / np.maximum(2 * area, 1e-300)[:, None]
    rng = np.random.default_rng(0)
    total = float(area.sum())
    pick = rng.choice(len(f), size=count, p=area / total) if total > 0 else rng.integers(0, len(f), count)
    r1, r2 = np.sqrt(rng.random(count)), rng.random(count)
    w = np.column_stack([1 - r1, r1 * (1 - r2), r1 * r2])
    points = np.einsum("sk,skd->sd", w, v[f[pick]])
    return SurfaceSamples(points, normal[pick], pick, w)


def view_frame(direction: npt.ArrayLike, up: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up, direction) unit vectors of a view along −``direction`` with ``up`` on screen."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    u = np.asarray(up, dtype=np.float64) - (np.asarray(up, dtype=np.float64) @ d) * d
    u /= np.linalg.norm(u)
    return np.cross(u, d), u, d


def visible(points: np.ndarray, direction: npt.ArrayLike, up: npt.ArrayLike, *, cells: int = 96,
            extent: float | None = None,
            depth_cells: float = 1.5) -> tuple[np.ndarray, int]:
    """Which points (s, 3) the camera along ``direction`` (towards it) sees, and the silhouette.

    An orthographic z-buffer: the view is cut into square cells (``cells`` across ``extent``,
    by default the points' bounding diagonal); a point is visible when it is within
    ``depth_cells`` cells of the nearest point of its cell. Returns ``(visible (s,) bool, covered)``,
    ``covered`` being the number of cells any point falls in (the silhouette's area in cells).
    """
    r, u, d = view_frame(direction, up)
    p = np.asarray(points, dtype=np.float64)
    diag = extent or float(np.linalg.norm(np.ptp(p, axis=0))) or 1.0
    size = diag / cells
    x = np.floor((p @ r) / size).astype(np.int64)
    y = np.floor((p @ u) / size).astype(np.int64)
    x -= x.min()
    y -= y.min()
    key = x * (int(y.max()) + 1) + y
    cell, index = np.unique(key, return_inverse=True)
    z = p @ d
    nearest = np.full(cell.size, -np.inf)
    np.maximum.at(nearest, index, z)
    return z >= nearest[index] - depth_cells * size, int(cell.size)
