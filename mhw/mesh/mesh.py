"""Meshes: triangle surfaces, polylines (1D manifolds) and point clouds.

A :class:`Mesh` is a thin, immutable holder of two validated arrays. Everything
else in mhw is a function of ``(mesh.vertices, mesh.faces)``.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from mhw.errors import MeshError

if TYPE_CHECKING:  # pragma: no cover
    import pyvista

__all__ = ["Mesh", "from_pyvista", "to_pyvista"]


def _as_array(values: npt.ArrayLike, what: str, kinds: tuple, remedy: tuple[str, str]) -> np.ndarray:
    """``values`` as an array of one of the dtype ``kinds``, or a MeshError naming the remedy."""
    try:
        a = np.asarray(values)
    except Exception as exc:  # ragged lists and the like
        raise MeshError(f"{what} could not be read as an array: {exc}") from None
    if a.dtype == object or not (any(np.issubdtype(a.dtype, k) for k in kinds) or a.size == 0):
        raise MeshError(f"{what} must be {remedy[0]}, got dtype {a.dtype}; {remedy[1]}")
    return a


def _as_vertices(vertices: npt.ArrayLike) -> np.ndarray:
    v = _as_array(vertices, "vertices", (np.floating, np.integer),
                  ("real numbers (float or int)", "pass a float64 array of shape (n, 3)"))
    if v.ndim != 2 or v.shape[1] not in (2, 3):
        raise MeshError(
            f"vertices must have shape (n, 3) (or (n, 2) for planar data), got {v.shape}"
        )
    if v.shape[0] == 0:
        raise MeshError("the mesh has no vertices; pass at least one vertex")
    v = v.astype(np.float64, copy=True)
    if v.shape[1] == 2:
        v = np.column_stack([v, np.zeros(len(v))])
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        idx = np.flatnonzero(bad)
        raise MeshError(
            f"{idx.size} vertices have NaN or infinite coordinates (first: vertex "
            f"{idx[0]}); remove or repair them before building a Mesh"
        )
    return np.ascontiguousarray(v)


def _as_faces(faces: npt.ArrayLike | None, n_vertices: int) -> np.ndarray:
    if faces is None:
        return np.zeros((0, 3), dtype=np.int64)
    f = _as_array(faces, "faces", (np.integer,),
                  ("an integer array", "cast with faces.astype(int) if the values are whole numbers"))
    if f.size == 0:
        f = f.reshape(0, f.shape[1] if f.ndim == 2 and f.shape[1] in (2, 3) else 3)
    if f.ndim != 2 or f.shape[1] not in (2, 3):
        raise MeshError(
            f"faces must have shape (m, 3) for triangles or (m, 2) for polyline edges, "
            f"got {f.shape}; triangulate polygons first (mhw.mesh.from_pyvista does this)"
        )
    f = f.astype(np.int64, copy=True)
    if f.size:
        lo, hi = int(f.min()), int(f.max())
        if lo < 0:
            raise MeshError(
                f"faces contain the negative index {lo}; indices must be in 0..{n_vertices - 1}"
            )
        if hi >= n_vertices:
            raise MeshError(
                f"faces refer to vertex {hi}, but there are only {n_vertices} vertices "
                f"(valid indices 0..{n_vertices - 1})"
            )
    return np.ascontiguousarray(f)


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh, a polyline or a point cloud.

    Parameters
    ----------
    vertices : array_like, shape (n, 3) or (n, 2)
        Vertex positions (converted to float64; planar data gets z = 0).
    faces : array_like, shape (m, 3) or (m, 2), optional
        Triangles as vertex indices, or edges of a polyline (a 1D manifold,
        open or closed). ``None`` makes a point cloud, usable with
        ``laplace_beltrami(..., method="robust")``.

    Raises
    ------
    MeshError
        For anything that cannot be a mesh: no vertices, NaN or infinite
        coordinates, wrong shapes or dtypes, negative or out-of-range indices.

    Meshes that are valid but troublesome (unreferenced vertices, zero-area
    faces, non-manifold edges, several components, boundaries) are accepted;
    :func:`mhw.diagnose` reports them and :func:`mhw.clean_mesh` repairs them.

    Examples
    --------
    >>> import mhw
    >>> tri = mhw.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    >>> tri.n_vertices, tri.n_faces, tri.dim
    (3, 1, 2)
    """

    vertices: np.ndarray
    if TYPE_CHECKING:  # the arguments as given; __post_init__ makes them the read-only arrays declared here
        faces: np.ndarray

        def __init__(self, vertices: npt.ArrayLike, faces: npt.ArrayLike | None = None) -> None: ...
    else:
        faces: np.ndarray = field(default=None)

    def __post_init__(self) -> None:
        v = _as_vertices(self.vertices)
        f = _as_faces(self.faces, len(v))
        v.setflags(write=False)
        f.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)

    # -- shape facts ---------------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    @property
    def dim(self) -> int:
        """Intrinsic dimension: 2 for a triangle mesh, 1 for a polyline, 0 for points."""
        if self.n_faces == 0:
            return 0
        return 2 if self.faces.shape[1] == 3 else 1

    @property
    def is_polyline(self) -> bool:
        return self.dim == 1

    @property
    def is_point_cloud(self) -> bool:
        return self.dim == 0

    @property
    def edges(self) -> np.ndarray:
        """Unique undirected edges, shape (e, 2), each row sorted."""
        if self.dim == 0 or self.n_faces == 0:
            return np.zeros((0, 2), dtype=np.int64)
        import igl

        e = np.sort(igl.edges(self.faces), axis=1)  # libigl's unique edges, each row sorted here
        e = e[e[:, 0] != e[:, 1]]
        return e[np.lexsort((e[:, 1], e[:, 0]))]

    def content_hash(self) -> str:
        """SHA-256 of the vertex and face arrays (dtype, shape and bytes).

        Two meshes with the same arrays have the same hash, whatever file they
        came from; a change of any coordinate or index changes it.
        """
        h = hashlib.sha256()
        for a in (self.vertices, self.faces):
            h.update(f"{a.dtype.str}{a.shape}".encode())
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()

    def with_vertices(self, vertices: npt.ArrayLike) -> Mesh:
        """A new mesh with the same faces and new vertex positions (n, 3)."""
        v = np.asarray(vertices)
        if v.shape[0] != self.n_vertices:
            raise MeshError(
                f"with_vertices needs {self.n_vertices} vertices, got {v.shape[0]}"
            )
        return Mesh(v, self.faces)

    def __repr__(self) -> str:
        kind = {2: "triangles", 1: "edges", 0: "points"}[self.dim]
        count = self.n_faces if self.dim else self.n_vertices
        return f"Mesh(n_vertices={self.n_vertices}, {kind}={count})"

    # -- pyvista -------------------------------------------------------------
    @classmethod
    def from_pyvista(cls, poly: pyvista.DataSet) -> Mesh:
        return from_pyvista(poly)

    def to_pyvista(self) -> pyvista.PolyData:
        return to_pyvista(self)


def from_pyvista(poly: pyvista.DataSet) -> Mesh:
    """Build a :class:`Mesh` from a ``pyvista.PolyData`` (or any pyvista dataset).

    Polygons are triangulated; a dataset with only lines becomes a polyline; one
    with neither becomes a point cloud. An ``UnstructuredGrid`` is read by its cells
    (:func:`mhw.mesh.cells.vtk_blocks`); other datasets (images, structured grids) give
    their outer surface. Points at exactly equal positions are one vertex
    (:func:`mhw.mesh.cells.weld`): VTK's OBJ reader gives each triangle its own
    corners where the file has texture coordinates, which would make every triangle a component
    of its own; otherwise the points keep their numbering.
    """
    import pyvista as pv

    from mhw.mesh.cells import faces_of_blocks, vtk_blocks, weld

    def welded(mesh: Mesh, what: str) -> Mesh:
        pair = weld(mesh.vertices, mesh.faces, what) if mesh.dim else None
        return mesh if pair is None else Mesh(*pair)

    if not isinstance(poly, pv.DataSet):
        raise MeshError(f"from_pyvista expects a pyvista dataset, got {type(poly).__name__}")
    if poly.n_points == 0:
        raise MeshError("the pyvista dataset has no points")
    if isinstance(poly, pv.UnstructuredGrid):
        what = "the pyvista.UnstructuredGrid"
        faces = faces_of_blocks(vtk_blocks(poly), what)
        return welded(Mesh(np.asarray(poly.points, dtype=np.float64), faces), what)
    if not isinstance(poly, pv.PolyData):
        poly = poly.extract_surface()
    if poly.n_points == 0:
        raise MeshError("the pyvista dataset has no points")
    points = np.asarray(poly.points, dtype=np.float64)
    if np.asarray(poly.faces).size > 0 or poly.n_strips > 0:
        tri = poly.triangulate()
        faces = np.asarray(tri.faces).reshape(-1, 4)
        if not (faces[:, 0] == 3).all():  # pragma: no cover - triangulate guarantees it
            raise MeshError("triangulation of the pyvista faces failed")
        mesh = Mesh(np.asarray(tri.points, dtype=np.float64), faces[:, 1:])
    elif poly.n_lines > 0:
        edges = []
        cells = np.asarray(poly.lines)
        i = 0
        while i < len(cells):
            k = int(cells[i])
            ids = cells[i + 1 : i + 1 + k]
            edges.append(np.column_stack([ids[:-1], ids[1:]]))
            i += k + 1
        mesh = Mesh(points, np.concatenate(edges))
    else:
        return Mesh(points)
    return welded(mesh, "the pyvista.PolyData")


def to_pyvista(mesh: Mesh) -> pyvista.PolyData:
    """The mesh as a ``pyvista.PolyData`` (triangles, lines or vertices)."""
    import pyvista as pv

    if mesh.dim == 2:
        cells = np.column_stack([np.full(mesh.n_faces, 3), mesh.faces]).ravel()
        return pv.PolyData(np.array(mesh.vertices), faces=cells)
    if mesh.dim == 1:
        cells = np.column_stack([np.full(mesh.n_faces, 2), mesh.faces]).ravel()
        return pv.PolyData(np.array(mesh.vertices), lines=cells)
    return pv.PolyData(np.array(mesh.vertices))
