"""Generated shapes with known geometry: sphere, torus, box, flat rectangle, circle.

They serve the analytic tests (spectra, curvature) and the paper's figures
(the 400-point circle of Figs. 1 and 5, the box of Fig. 2).
"""

from __future__ import annotations

import numpy as np

from mhw.errors import InputError
from mhw.mesh.mesh import Mesh

__all__ = ["icosphere", "torus", "rectangle", "box", "circle"]


def icosphere(subdivisions: int = 3, radius: float = 1.0) -> Mesh:
    """An icosahedron refined ``subdivisions`` times (midpoint split), projected to a sphere.

    ``10 · 4**s + 2`` vertices. Eigenvalues of the unit sphere: l(l+1), with
    multiplicity 2l+1; mean curvature 1/radius.
    """
    import igl

    if subdivisions < 0:
        raise InputError("subdivisions must be >= 0")
    v, f = igl.icosahedron()
    for _ in range(subdivisions):  # one midpoint split at a time, each projected to the sphere
        v, f = igl.upsample(v, f, 1)
        v = v / np.linalg.norm(v, axis=1, keepdims=True)
    return Mesh(radius * v / np.linalg.norm(v, axis=1, keepdims=True), f)


def torus(major_radius: float = 2.0, minor_radius: float = 1.0, n_major: int = 64,
          n_minor: int = 32) -> Mesh:
    """A torus of revolution on a regular (u, v) grid.

    Point (u, v) maps to ((R + r cos v) cos u, (R + r cos v) sin u, r sin v);
    its mean curvature is H = (R + 2 r cos v) / (2 r (R + r cos v)).
    """
    if not 0 < minor_radius < major_radius:
        raise InputError("need 0 < minor_radius < major_radius")
    u = np.linspace(0, 2 * np.pi, n_major, endpoint=False)
    w = np.linspace(0, 2 * np.pi, n_minor, endpoint=False)
    uu, ww = np.meshgrid(u, w, indexing="ij")
    ring = major_radius + minor_radius * np.cos(ww)
    v = np.column_stack([(ring * np.cos(uu)).ravel(), (ring * np.sin(uu)).ravel(),
                         (minor_radius * np.sin(ww)).ravel()])
    ii, jj = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    i, j = ii.ravel(), jj.ravel()
    p00 = i * n_minor + j
    p10 = ((i + 1) % n_major) * n_minor + j
    p01 = i * n_minor + (j + 1) % n_minor
    p11 = ((i + 1) % n_major) * n_minor + (j + 1) % n_minor
    f = np.concatenate([np.column_stack([p00, p10, p11]), np.column_stack([p00, p11, p01])])
    return Mesh(v, f)


def rectangle(width: float = 1.0, height: float = 1.0, nx: int = 41, ny: int = 41) -> Mesh:
    """A flat ``width × height`` rectangle in the z = 0 plane, a regular grid of nx × ny vertices.

    With the free (Neumann) boundary its eigenvalues are π²(i²/width² + j²/height²).
    Each grid cell is split along alternating diagonals so the mesh has no
    preferred direction.
    """
    x = np.linspace(0, width, nx)
    y = np.linspace(0, height, ny)
    xx, yy = np.meshgrid(x, y, indexing="ij")
    v = np.column_stack([xx.ravel(), yy.ravel(), np.zeros(nx * ny)])
    ii, jj = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
    i, j = ii.ravel(), jj.ravel()
    p00, p10 = i * ny + j, (i + 1) * ny + j
    p01, p11 = i * ny + j + 1, (i + 1) * ny + j + 1
    flip = (i + j) % 2 == 1
    t1 = np.where(flip[:, None], np.column_stack([p00, p10, p01]), np.column_stack([p00, p10, p11]))
    t2 = np.where(flip[:, None], np.column_stack([p10, p11, p01]), np.column_stack([p00, p11, p01]))
    return Mesh(v, np.concatenate([t1, t2]))


def box(size: float | tuple[float, float, float] = (1.0, 1.0, 1.0), n: int = 11) -> Mesh:
    """The closed surface of an axis-aligned box centred at the origin (the paper's Fig. 2).

    Each side is an ``n × n`` grid; the six sides share their edge vertices.
    """
    sides = np.broadcast_to(np.asarray(size, dtype=np.float64), (3,))
    grid = rectangle(2.0, 2.0, n, n)
    g = grid.vertices[:, :2] - 1.0  # [-1, 1]²
    f = grid.faces
    verts: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    for axis in range(3):
        for side in (-1.0, 1.0):
            p = np.empty((len(g), 3))
            others = [a for a in range(3) if a != axis]
            p[:, axis] = side
            p[:, others[0]] = g[:, 0]
            p[:, others[1]] = g[:, 1]
            # orient outward: flip triangles on sides whose frame is left-handed
            normal = np.cross(np.eye(3)[others[0]], np.eye(3)[others[1]])[axis] * side
            faces.append((f if normal > 0 else f[:, ::-1]) + sum(len(x) for x in verts))
            verts.append(p)
    v = np.concatenate(verts) * (sides / 2.0)
    f = np.concatenate(faces)
    # weld the shared edge vertices (exactly equal by construction)
    key = np.round(v / (sides / 2.0) * (n - 1)).astype(np.int64)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return Mesh(v[first], inv.ravel()[f])


def circle(n: int = 400, radius: float = 1.0, closed: bool = True) -> Mesh:
    """``n`` uniformly spaced points on a circle joined into a polyline (Figs. 1 and 5).

    Closed, its eigenvalues are (2πk/L)² with L = 2π·radius, each k ≥ 1 twice.
    """
    if n < 3:
        raise InputError("a circle needs at least 3 points")
    a = 2 * np.pi * np.arange(n) / n
    v = np.column_stack([radius * np.cos(a), radius * np.sin(a), np.zeros(n)])
    i = np.arange(n if closed else n - 1)
    return Mesh(v, np.column_stack([i, (i + 1) % n]))
