"""Reading and writing mesh files (libigl's readers and writers; pyvista for VTK)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from mhw._files import atomic_path
from mhw.errors import MeshError, MeshIOError
from mhw.mesh import Mesh, from_pyvista, to_pyvista

__all__ = ["load_mesh", "save_mesh", "MESH_FORMATS"]

#: Triangle-mesh formats read and written by libigl.
_IGL_FORMATS = {".obj", ".off", ".ply", ".stl", ".wrl", ".mesh"}
#: Formats handled by pyvista (these also carry polylines and point clouds).
_VTK_FORMATS = {".vtk", ".vtp"}
MESH_FORMATS = tuple(sorted(_IGL_FORMATS | _VTK_FORMATS))


def _suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in _IGL_FORMATS | _VTK_FORMATS:
        raise MeshIOError(
            f"{path}: unsupported mesh format {suffix or '(none)'}; "
            f"use one of {', '.join(MESH_FORMATS)}"
        )
    return suffix


def load_mesh(path: str | os.PathLike) -> Mesh:
    """Read a mesh file into a :class:`Mesh`.

    OBJ, OFF, PLY, STL, WRL and MESH files are read with libigl's
    ``read_triangle_mesh`` (polygons are fan-triangulated by the reader; STL
    corner soups are welded at exactly equal positions). VTK and VTP files are
    read with pyvista and may hold polylines or point clouds.

    Raises
    ------
    MeshIOError
        The file is missing, unreadable, of an unknown format or not a mesh.
    MeshError
        The file was read but its content cannot be a mesh (NaN coordinates,
        indices out of range, ...).
    """
    p = Path(path)
    suffix = _suffix(p)
    if not p.is_file():
        raise MeshIOError(f"{p}: no such file")
    if p.stat().st_size == 0:
        raise MeshIOError(f"{p}: the file is empty")
    if suffix in _VTK_FORMATS:
        import pyvista as pv

        try:
            data = pv.read(p)
        except Exception as exc:
            raise MeshIOError(f"{p}: pyvista could not read it ({exc})") from None
        return from_pyvista(data)

    import igl

    try:
        v, f = igl.read_triangle_mesh(str(p))
    except Exception as exc:
        raise MeshIOError(
            f"{p}: libigl could not read it as a {suffix[1:].upper()} mesh ({exc}); "
            "check that the file is complete and in that format"
        ) from None
    if v.size == 0:
        raise MeshIOError(
            f"{p}: no vertices could be read; the file is empty, truncated or not a "
            f"{suffix[1:].upper()} mesh"
        )
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshIOError(f"{p}: vertices read with shape {v.shape}, expected (n, 3)")
    if f.size == 0:
        f = np.zeros((0, 3), dtype=np.int64)
    if suffix == ".stl" and f.size:
        v, _, _, f = igl.remove_duplicate_vertices(v, f, 0.0)
    try:
        return Mesh(v, f)
    except MeshError as exc:
        raise MeshError(f"{p}: {exc}") from None


def save_mesh(path: str | os.PathLike, mesh: Mesh, *, overwrite: bool = True) -> Path:
    """Write ``mesh`` to ``path`` atomically (temporary file, then rename).

    Triangle meshes go through libigl (OBJ, OFF, PLY, STL, WRL, MESH) or pyvista
    (VTK, VTP); polylines and point clouds need VTK or VTP. With
    ``overwrite=False`` an existing file is never replaced.
    """
    p = Path(path)
    suffix = _suffix(p)
    if not isinstance(mesh, Mesh):
        raise MeshError(f"save_mesh expects an mhw.Mesh, got {type(mesh).__name__}")
    if mesh.dim != 2 and suffix not in _VTK_FORMATS:
        raise MeshIOError(
            f"{p}: a {'polyline' if mesh.dim == 1 else 'point cloud'} cannot be stored "
            f"as {suffix}; save it as .vtp or .vtk"
        )
    if not overwrite and p.exists():
        raise MeshIOError(f"{p} exists; pass overwrite=True to replace it")
    try:
        with atomic_path(p) as tmp:
            if suffix in _VTK_FORMATS:
                to_pyvista(mesh).save(tmp)
            else:
                import igl

                igl.write_triangle_mesh(str(tmp), mesh.vertices, mesh.faces)
    except OSError as exc:
        raise MeshIOError(f"{p}: could not write the mesh ({exc})") from None
    except RuntimeError as exc:
        raise MeshIOError(f"{p}: libigl could not write the mesh ({exc})") from None
    return p
