"""The meshes people already hold, as an :class:`mhw.Mesh`: pyvista, trimesh, meshio, (V, F).

:func:`as_mesh` is the one door every top-level function (``mhw.spectrum``, the pipelines,
``mhw.view``, ``mhw.plot``) takes a mesh through. The vertex numbering of what is handed in is
kept, so that fields computed on the Mesh are fields on the user's own vertices. Polygons are
fan-triangulated (libigl), lines become a polyline, points alone a point cloud; volume cells
(tetrahedra, hexahedra, ...) are not a surface and are refused with the way to their boundary.
pyvista, trimesh and meshio are recognised by their types' modules, so none of them is imported
unless the object comes from it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from mhw.errors import InputTypeError, MeshError, remedy
from mhw.mesh.cells import faces_of_blocks, vtk_blocks, weld
from mhw.mesh.mesh import Mesh

if TYPE_CHECKING:
    import meshio
    import pyvista
    import trimesh

__all__ = ["as_mesh", "from_cells", "from_meshio", "from_trimesh", "from_vtk_cells", "weld_coincident"]

#: What :func:`as_mesh` takes, as its messages say it.
MESHES_TAKEN = ("a mesh: an mhw.Mesh, a pyvista PolyData or UnstructuredGrid, a trimesh.Trimesh, a "
                "meshio.Mesh or a (vertices, faces) pair")


def _named(what: str, make: Callable[[], Mesh]) -> Mesh:
    """``make()``, its MeshError starting with ``what``."""
    try:
        return make()
    except MeshError as exc:
        if str(exc).startswith(what):
            raise
        raise MeshError(f"{what}: {exc}") from None


def weld_coincident(mesh: Mesh, what: str = "the mesh") -> Mesh:
    """``mesh`` with the vertices at exactly equal positions made one (:func:`mhw.mesh.cells.weld`);
    ``mesh`` itself when none coincide or it is a point cloud (whose points are what they are)."""
    if mesh.dim == 0:
        return mesh
    welded = weld(mesh.vertices, mesh.faces, what)
    return mesh if welded is None else Mesh(*welded)


def from_cells(points: npt.ArrayLike, blocks: Iterable[tuple[str, Any]], what: str = "the mesh") -> Mesh:
    """A Mesh of ``points`` (n, 2|3) and cell ``blocks`` (:func:`mhw.mesh.cells.faces_of_blocks`: surface
    cells make triangles, else lines a polyline, else a point cloud); the points' numbering is kept."""
    return _named(what, lambda: Mesh(points, faces_of_blocks(blocks, what)))


def from_vtk_cells(grid: pyvista.UnstructuredGrid, what: str = "the pyvista.UnstructuredGrid") -> Mesh:
    """A Mesh of a pyvista (VTK) ``UnstructuredGrid`` on its own points (see :func:`from_cells`)."""
    return from_cells(np.asarray(grid.points, dtype=np.float64), vtk_blocks(grid), what)


def from_meshio(mesh: meshio.Mesh, what: str = "the meshio.Mesh") -> Mesh:
    """A Mesh of a ``meshio.Mesh`` (its points and cell blocks, see :func:`from_cells`)."""
    blocks = [(block.type, block.data) for block in mesh.cells]
    return from_cells(np.asarray(mesh.points), blocks, what)


def from_trimesh(mesh: trimesh.Trimesh | trimesh.PointCloud, what: str = "the trimesh.Trimesh") -> Mesh:
    """A Mesh of a ``trimesh.Trimesh`` (its vertices and faces; a ``PointCloud`` as points)."""
    faces = getattr(mesh, "faces", None)
    try:
        return Mesh(np.asarray(mesh.vertices), None if faces is None or len(faces) == 0 else np.asarray(faces))
    except MeshError as exc:
        raise MeshError(f"{what}: {exc}") from None


def _module(obj: object) -> str:
    return type(obj).__module__.split(".")[0]


def _pair(obj: object) -> bool:
    """Whether ``obj`` is a (vertices, faces) pair: two items, the first a 2-D array of coordinates."""
    if not isinstance(obj, (tuple, list)) or len(obj) != 2:
        return False
    try:
        return np.ndim(obj[0]) == 2
    except Exception:  # ragged: not a pair of arrays
        return False


def as_mesh(obj: Any, what: str | None = None, *, caller: str | None = None, paths: bool = False) -> Mesh:
    """``obj`` as an :class:`mhw.Mesh`, on its own vertices, in their order.

    Accepts an :class:`mhw.Mesh` (returned as it is), a ``pyvista.PolyData`` or
    ``UnstructuredGrid`` (triangles, quads and polygons; lines for polylines; points alone for a
    point cloud), a ``trimesh.Trimesh`` (or ``PointCloud``), a ``meshio.Mesh`` and a
    ``(vertices, faces)`` pair of arrays, (n, 3) and (m, 3) or (m, 2) (``faces`` None: a point
    cloud). Each goes through the checks of :class:`mhw.Mesh` (NaN coordinates, indices out of
    range, ...), whose messages start with ``what`` (by default what was given). A file path is
    refused here (read it with :func:`mhw.load_mesh`, which the pipelines do for you); ``caller``
    names the function in the message that refuses an object which is not a mesh, and ``paths``
    says that it reads file paths itself.

    >>> import numpy as np
    >>> as_mesh((np.eye(3), [[0, 1, 2]]))
    Mesh(n_vertices=3, triangles=1)
    """
    import os

    if isinstance(obj, Mesh):
        return obj
    module = _module(obj)
    name = f"{module}.{type(obj).__name__}" if module != "builtins" else type(obj).__name__
    what = what or f"the {name}"
    if module == "pyvista":
        from mhw.mesh.mesh import from_pyvista

        try:
            return from_pyvista(obj)
        except MeshError as exc:
            raise MeshError(str(exc) if str(exc).startswith(what) else f"{what}: {exc}") from None
    if module == "trimesh" and hasattr(obj, "vertices"):
        return from_trimesh(obj, what)
    if module == "meshio" and hasattr(obj, "cells") and hasattr(obj, "points"):
        return from_meshio(obj, what)
    if _pair(obj):
        v, f = obj
        try:
            return Mesh(v, f)
        except MeshError as exc:
            raise MeshError(f"the (vertices, faces) pair: {exc}") from None
    hint = ""
    if isinstance(obj, (str, os.PathLike)):
        hint = (f"; read the file with {remedy('load_mesh')} first (the pipelines, such as mhw.decompose, "
                "take paths)")
    elif isinstance(obj, np.ndarray):
        hint = "; pass (vertices, faces), or mhw.Mesh(vertices) for a point cloud"
    taken = f"a file path or {MESHES_TAKEN}" if paths else MESHES_TAKEN
    raise InputTypeError(f"{caller + ' expects' if caller else 'expected'} {taken}; got {name}{hint}")
