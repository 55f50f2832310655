"""Cells to faces: the arrays of polygons, strips, lines and VTK's cell types, as a Mesh's faces.

Pure functions of index arrays (no Mesh here), shared by the readers (:mod:`mhw.mesh.io`), the
pyvista conversion (:func:`mhw.mesh.from_pyvista`) and :func:`mhw.mesh.as_mesh`.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from mhw.errors import MeshError

if TYPE_CHECKING:
    import pyvista

__all__ = ["triangle_strips", "polygons_to_triangles", "faces_of_blocks", "vtk_blocks", "weld",
           "SURFACE_CELLS", "VTK_CELLS"]

log = logging.getLogger("mhw")

#: Cell types (meshio's names; VTK's are mapped to them) that make a surface, a polyline or points.
SURFACE_CELLS = ("triangle", "quad", "polygon")
POINT_CELLS = ("vertex",)
#: VTK cell type numbers by meshio name (vtkCellType.h): the linear cells mhw reads.
VTK_CELLS = {1: "vertex", 3: "line", 4: "polyline", 5: "triangle", 6: "triangle_strip", 7: "polygon", 8: "pixel",
             9: "quad", 10: "tetra", 11: "voxel", 12: "hexahedron", 13: "wedge", 14: "pyramid"}



def triangle_strips(strips: Iterable[npt.ArrayLike]) -> np.ndarray:
    """Triangles (m, 3) of triangle strips, each a sequence of vertex indices.

    In a strip every three consecutive indices make a triangle, and every second
    triangle is flipped so that all keep the strip's orientation: a, b, c, d gives
    (a, b, c) and (c, b, d). An index of -1 ends a strip and starts a new one (the
    PLY convention); triangles that repeat a vertex, which strips use to join
    pieces, are left out.

    >>> triangle_strips([[0, 1, 2, 3, -1, 4, 5, 6]]).tolist()
    [[0, 1, 2], [2, 1, 3], [4, 5, 6]]
    """
    pieces = [np.append(np.asarray(s, dtype=np.int64).ravel(), -1) for s in strips]
    x = np.concatenate(pieces) if pieces else np.zeros(0, dtype=np.int64)
    if x.size < 3:
        return np.zeros((0, 3), dtype=np.int64)
    a, b, c = x[:-2], x[1:-1], x[2:]
    k = np.arange(a.size)
    # where the strip that holds position k started: one past the last -1 at or before k
    start = np.maximum.accumulate(np.where(x[:-2] == -1, k + 1, 0))
    odd = (k - start) % 2 == 1
    tri = np.stack([np.where(odd, b, a), np.where(odd, a, b), c], axis=1)
    keep = (a >= 0) & (b >= 0) & (c >= 0) & (a != b) & (b != c) & (a != c)
    return tri[keep]


def polygons_to_triangles(polys: list[np.ndarray]) -> np.ndarray:
    """Triangles (m, 3) of polygons (each a 1-D index array), fan-triangulated by libigl."""
    if not polys:
        return np.zeros((0, 3), dtype=np.int64)
    sizes = np.array([len(p) for p in polys])
    if (sizes < 3).any():
        raise MeshError("a polygon has fewer than three vertices")
    if (sizes == 3).all():
        return np.vstack(polys).astype(np.int64)
    import igl

    corners = np.concatenate(polys).astype(np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    f, _ = igl.polygons_to_triangles(corners, offsets)
    return np.asarray(f, dtype=np.int64)


def faces_of_blocks(blocks: Iterable[tuple[str, Any]], what: str = "the mesh") -> np.ndarray | None:
    """The faces of cell ``blocks``, a list of (type, indices) with meshio's type names (or
    "polyline", a list of index sequences): triangles (m, 3) of the surface cells (triangles,
    quads, polygons, triangle strips), else the edges (m, 2) of the lines, else None (points).

    Cells of other types beside a surface are left out with one log line; volume cells alone are
    refused (a MeshError starting with ``what``, naming the way to their boundary surface).
    """
    tris: list[np.ndarray] = []
    lines: list[np.ndarray] = []
    other: dict[str, int] = {}
    for kind, data in blocks:
        if kind in SURFACE_CELLS:
            rows = [np.asarray(r, dtype=np.int64).ravel() for r in data]
            tris.append(polygons_to_triangles(rows) if rows else np.zeros((0, 3), dtype=np.int64))
        elif kind == "triangle_strip":
            tris.append(triangle_strips(data))
        elif kind == "line":
            lines.append(np.asarray(data, dtype=np.int64).reshape(-1, 2))
        elif kind == "polyline":
            for ids in data:
                ids = np.asarray(ids, dtype=np.int64).ravel()
                lines.append(np.column_stack([ids[:-1], ids[1:]]))
        elif kind not in POINT_CELLS and len(data):
            other[kind] = other.get(kind, 0) + len(data)
    n_tris = sum(len(t) for t in tris)
    if n_tris:
        left = {**other, "line": sum(map(len, lines))}
        if any(left.values()):
            log.info("%s: %s left out; mhw reads the surface's %d triangles", what,
                     ", ".join(f"{c} {k} cells" for k, c in left.items() if c), n_tris)
        return np.vstack(tris)
    if other:
        raise MeshError(
            f"{what} holds only volume cells ({', '.join(f'{c} {k}' for k, c in other.items())}), not a "
            "surface; give its boundary surface (for example pyvista's grid.extract_surface(), or the "
            "triangles of its boundary in gmsh)")
    if sum(len(e) for e in lines):
        return np.vstack(lines)
    return None


def vtk_blocks(grid: pyvista.UnstructuredGrid) -> list:
    """The cell blocks (type, indices) of a pyvista (VTK) ``UnstructuredGrid``, by meshio's type names."""
    conn = np.asarray(grid.cell_connectivity, dtype=np.int64)
    offsets = grid.cell_offsets if hasattr(type(grid), "cell_offsets") else grid.offset  # pyvista < 0.47
    offset = np.asarray(offsets, dtype=np.int64)
    types = np.asarray(grid.celltypes)
    blocks = []
    for t in np.unique(types).tolist():
        idx = np.flatnonzero(types == t)
        start, sizes = offset[idx], offset[idx + 1] - offset[idx]
        data: np.ndarray | list[np.ndarray]
        if sizes.size and (sizes == sizes[0]).all():
            data = conn[start[:, None] + np.arange(sizes[0])]
        else:
            data = [conn[a:a + k] for a, k in zip(start.tolist(), sizes.tolist(), strict=True)]
        kind = VTK_CELLS.get(t, f"VTK type {t}")
        if kind == "pixel":  # an axis-aligned quad whose corners go 0, 1, 3, 2 around it
            kind, data = "quad", np.asarray(data)[:, [0, 1, 3, 2]]
        blocks.append((kind, data))
    return blocks


def weld(vertices: np.ndarray, faces: np.ndarray, what: str = "the mesh") -> tuple[np.ndarray, np.ndarray] | None:
    """``(vertices, faces)`` with the vertices at exactly equal positions made one (the first kept, in
    the order of first occurrence), and one log line saying how many; None when none coincide.

    >>> v, f = weld(np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0]]), np.array([[0, 1, 2], [3, 2, 0]]))
    >>> len(v), f.tolist()
    (3, [[0, 1, 2], [1, 2, 0]])
    """
    _, first, inverse = np.unique(vertices, axis=0, return_index=True, return_inverse=True)
    if first.size == len(vertices):
        return None
    rank = np.empty(first.size, dtype=np.int64)
    rank[np.argsort(first)] = np.arange(first.size)
    log.info("%s: %d points at exactly equal positions merged into %d vertices", what, len(vertices), first.size)
    return vertices[np.sort(first)], rank[np.ravel(inverse)][faces]
