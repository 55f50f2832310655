"""Reading and writing mesh files (libigl's readers and writers; pyvista for VTK)."""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from mhw._files import atomic_path
from mhw.errors import InputTypeError, MeshError, MeshIOError
from mhw.mesh.mesh import Mesh, from_pyvista, to_pyvista

__all__ = ["load_mesh", "save_mesh", "triangle_strips", "MESH_FORMATS"]

#: Triangle-mesh formats read and written by libigl.
_IGL_FORMATS = {".obj", ".off", ".ply", ".stl", ".wrl", ".mesh"}
#: Formats handled by pyvista (these also carry polylines and point clouds).
_VTK_FORMATS = {".vtk", ".vtp"}
MESH_FORMATS = tuple(sorted(_IGL_FORMATS | _VTK_FORMATS))

log = logging.getLogger("mhw")


def _flush_c_streams() -> None:
    """Flush C's stdio buffers (libigl's printf), so that what they hold goes where fd 1/2 point now."""
    import ctypes

    with contextlib.suppress(Exception):  # no C library to call (an unusual platform): nothing to flush
        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def _c_stderr_to_log():
    """Send what C++ code prints on the process's stdout and stderr (libigl's reader notes, some
    of them printf'd to stdout, e.g. readOFF's "first line should be OFF") to the log."""
    fds = []
    for stream, default in ((sys.stdout, 1), (sys.stderr, 2)):
        try:
            fd = stream.fileno()
        except (AttributeError, OSError, ValueError):  # no real stream (some notebook front ends)
            fd = default
        if fd not in fds:
            fds.append(fd)
    sys.stdout.flush()
    sys.stderr.flush()
    _flush_c_streams()
    saved = [os.dup(fd) for fd in fds]
    with tempfile.TemporaryFile() as tmp:
        for fd in fds:
            os.dup2(tmp.fileno(), fd)
        try:
            yield
        finally:
            _flush_c_streams()
            for fd, old in zip(fds, saved, strict=True):
                os.dup2(old, fd)
                os.close(old)
            tmp.seek(0)
            text = tmp.read().decode(errors="replace").strip()
            if text:
                log.info("libigl: %s", " ".join(text.split()))


def _suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in _IGL_FORMATS | _VTK_FORMATS:
        raise MeshIOError(
            f"{path}: unsupported mesh format {suffix or '(none)'}; "
            f"use one of {', '.join(MESH_FORMATS)}"
        )
    return suffix


def _header_counts(path: Path, suffix: str) -> None:
    """Refuse OFF headers that declare more elements than the file can hold.

    libigl would try to allocate (or read) them all; a damaged header must give an
    error at once, not a hang or an out-of-memory crash.
    """
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(4096)
    declared: list[tuple[str, int, int]] = []  # (what, count, minimal bytes each)
    if suffix == ".off":
        tokens = []
        for line in head.split(b"\n"):
            line = line.split(b"#")[0].strip()
            if not line:
                continue
            tokens.extend(line.split())
            if len(tokens) >= 4:
                break
        if tokens and tokens[0].upper().endswith(b"OFF"):
            counts = tokens[1:4]
            try:
                nv, nf = int(counts[0]), int(counts[1])
            except (ValueError, IndexError):
                return  # let libigl report the malformed header
            declared = [("vertices", nv, 6), ("faces", nf, 6)]
    for what, count, each in declared:
        if count < 0 or count * each > size:
            raise MeshIOError(
                f"{path}: the header declares {count} {what}, which a file of {size} bytes cannot "
                "hold; the file is truncated or its header is damaged"
            )


def _read_ply(path: Path) -> Mesh:
    """A PLY file through plyfile, which checks the data against the header.

    (libigl's and VTK's PLY readers corrupt the heap on truncated files, so PLY
    does not go through them.) Polygons are fan-triangulated by libigl.
    """
    from plyfile import PlyData

    try:
        ply = PlyData.read(str(path))
    except Exception as exc:
        raise MeshIOError(
            f"{path}: not a readable PLY mesh ({type(exc).__name__}: {exc}); check that the "
            "file is complete"
        ) from None
    names = [e.name for e in ply.elements]
    if "vertex" not in names:
        raise MeshIOError(f"{path}: the PLY file has no 'vertex' element")
    vert = ply["vertex"].data
    try:
        v = np.column_stack([np.asarray(vert[c], dtype=np.float64) for c in ("x", "y", "z")])
    except (ValueError, KeyError):
        raise MeshIOError(f"{path}: the PLY vertices need x, y and z properties") from None
    if v.shape[0] == 0:
        raise MeshIOError(f"{path}: the PLY file has no vertices")
    blocks = []
    for element in ply.elements:
        if element.name == "vertex" or element.count == 0:
            continue
        data = element.data
        prop = next((c for c in ("vertex_indices", "vertex_index") if c in (data.dtype.names or ())),
                    None)
        if element.name == "face":
            if prop is None:
                raise MeshIOError(f"{path}: the PLY faces have no vertex_indices property")
            blocks.append(_ply_polygons(path, data[prop]))
        elif element.name == "tristrips":
            if prop is None:
                raise MeshIOError(f"{path}: the PLY triangle strips have no vertex_indices property")
            blocks.append(triangle_strips(data[prop]))
        elif prop is not None:  # e.g. a range grid: faces mhw cannot decode must not vanish
            raise MeshIOError(
                f"{path}: the PLY element '{element.name}' holds faces that mhw cannot decode "
                "(it reads 'face' and 'tristrips'); convert the file to face lists, for example "
                "with MeshLab or pyvista"
            )
    f = np.vstack(blocks) if blocks else np.zeros((0, 3), dtype=np.int64)
    _check_finite(path, v)
    try:
        return Mesh(v, f)
    except MeshError as exc:
        raise MeshError(f"{path}: {exc}") from None


def _ply_polygons(path: Path, lists) -> np.ndarray:
    """PLY face lists as triangles (polygons fan-triangulated by libigl)."""
    polys = [np.asarray(p, dtype=np.int64).ravel() for p in lists]
    sizes = np.array([len(p) for p in polys])
    if (sizes < 3).any():
        raise MeshIOError(f"{path}: a PLY face has fewer than three vertices")
    if (sizes == 3).all():
        return np.vstack(polys)
    import igl

    corners = np.concatenate(polys)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    f, _ = igl.polygons_to_triangles(corners, offsets)
    return np.asarray(f, dtype=np.int64)


def triangle_strips(strips) -> np.ndarray:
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


def _obj_elements(path: Path, kind: bytes) -> list[list[int]]:
    """The ``kind`` ("l" or "f") elements of an OBJ file as 0-based index lists."""
    out = []
    with open(path, "rb") as fh:
        for raw in fh:
            if raw.startswith(kind + b" "):
                ids = [int(tok.split(b"/")[0]) for tok in raw.split()[1:]]
                out.append(ids)
    return out


def _obj_polyline(path: Path, v: np.ndarray) -> Mesh | None:
    """An OBJ of ``l`` lines only, as a polyline (libigl reads faces only)."""
    try:
        lines = _obj_elements(path, b"l")
        faces = _obj_elements(path, b"f")
    except ValueError:
        raise MeshIOError(f"{path}: an element line has an index that is not a number") from None
    if faces:
        raise MeshIOError(
            f"{path}: it has {len(faces)} face lines but none could be read as polygons of three "
            "or more vertices; check the file"
        )
    if not lines:
        return None
    n = len(v)
    edges = []
    for ids in lines:
        ids = [i - 1 if i > 0 else n + i for i in ids]  # OBJ: 1-based, negatives are relative
        edges.extend(zip(ids[:-1], ids[1:], strict=False))
    return Mesh(v, np.array(edges, dtype=np.int64).reshape(-1, 2))


def _obj_check_finite(path: Path) -> None:
    """Raise the mesh's own NaN/infinity error if an OBJ's ``v`` lines hold such coordinates.

    libigl's OBJ reader fails on them with a message about the file's completeness; OFF and
    PLY files with the same values reach :class:`Mesh`, whose message names the vertices.
    """
    rows = []
    with open(path, "rb") as fh:
        for raw in fh:
            if raw.startswith(b"v ") or raw.startswith(b"v\t"):
                try:
                    rows.append([float(tok) for tok in raw.split()[1:4]])
                except ValueError:
                    return  # not a number at all: libigl's message stands
                if len(rows[-1]) != 3:
                    return
    _check_finite(path, np.array(rows, dtype=np.float64).reshape(-1, 3))


def _check_finite(path: Path, v) -> None:
    """Refuse a file's NaN or infinite coordinates with a remedy for the file (not for an array)."""
    v = np.asarray(v, dtype=np.float64)
    bad = ~np.isfinite(v.reshape(len(v), -1)).all(axis=1) if v.size else np.zeros(0, dtype=bool)
    if bad.any():
        idx = np.flatnonzero(bad)
        raise MeshError(f"{path}: {idx.size} vertices have NaN or infinite coordinates (first: vertex "
                        f"{idx[0]}); fix or delete them in the file (for example in "
                        "MeshLab or Blender)")


def load_mesh(path: str | os.PathLike) -> Mesh:
    """Read a mesh file into a :class:`Mesh`.

    OBJ, OFF, STL, WRL and MESH files are read with libigl's
    ``read_triangle_mesh`` (polygons are fan-triangulated by the reader; STL
    corner soups are welded at exactly equal positions); an OBJ of ``l`` lines
    only is read as a polyline. VTK and VTP files are read with pyvista and may
    hold polylines or point clouds. PLY files are read with plyfile, which
    checks the data against the header (libigl's PLY reader corrupts memory on
    truncated files). OFF headers that declare more elements than the file
    holds are refused before libigl reads them.

    Raises
    ------
    MeshIOError
        The file is missing, unreadable, of an unknown format or not a mesh.
    MeshError
        The file was read but its content cannot be a mesh (NaN coordinates,
        indices out of range, ...).
    """
    p = Path(path)
    if p.is_dir():
        raise MeshIOError(f"{p} is a folder, not a mesh file; give one of its mesh files (the batch "
                          "reads whole folders)")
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

    if suffix == ".ply":
        return _read_ply(p)

    import igl

    _header_counts(p, suffix)
    try:
        with _c_stderr_to_log():
            v, f = igl.read_triangle_mesh(str(p))
    except Exception as exc:
        if suffix == ".obj":  # libigl refuses "v NaN 0 1" and "v 1e999 0 1": say what is wrong
            _obj_check_finite(p)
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
        if suffix == ".obj":
            try:
                curve = _obj_polyline(p, v)
            except MeshError as exc:
                raise MeshError(f"{p}: {exc}") from None
            if curve is not None:
                return curve
    if suffix == ".stl" and f.size:
        v, _, _, f = igl.remove_duplicate_vertices(v, f, 0.0)
    _check_finite(p, v)
    try:
        return Mesh(v, f)
    except MeshError as exc:
        hint = " (OBJ indices start at 1)" if suffix == ".obj" and "negative" in str(exc) else ""
        raise MeshError(f"{p}: {exc}{hint}") from None


def save_mesh(path: str | os.PathLike, mesh: Mesh, *, overwrite: bool = False) -> Path:
    """Write ``mesh`` to ``path`` atomically (temporary file, then rename).

    Triangle meshes go through libigl (OBJ, OFF, PLY, STL, WRL, MESH) or pyvista
    (VTK, VTP); polylines go to OBJ (``l`` lines), VTK or VTP, point clouds to VTK or VTP. An
    existing file is replaced only with ``overwrite=True``, as by every writer of mhw.
    """
    if isinstance(path, Mesh) and isinstance(mesh, (str, os.PathLike)):
        raise InputTypeError("save_mesh takes the path first: save_mesh(path, mesh)")
    if not isinstance(path, (str, os.PathLike)):
        raise InputTypeError(f"save_mesh's path must be a file path, got {type(path).__name__}")
    p = Path(path)
    suffix = _suffix(p)
    if not isinstance(mesh, Mesh):
        raise MeshError(f"save_mesh expects an mhw.Mesh, got {type(mesh).__name__}")
    if mesh.dim != 2 and suffix not in _VTK_FORMATS and not (mesh.dim == 1 and suffix == ".obj"):
        raise MeshIOError(
            f"{p}: a {'polyline' if mesh.dim == 1 else 'point cloud'} cannot be stored "
            f"as {suffix}; save it as .vtp or .vtk" + (" (or .obj)" if mesh.dim == 1 else "")
        )
    if not overwrite and p.exists():
        raise MeshIOError(f"{p} exists; pass overwrite=True to replace it")
    try:
        with atomic_path(p) as tmp:
            if suffix in _VTK_FORMATS:
                to_pyvista(mesh).save(tmp)
            elif mesh.dim == 1:  # OBJ polyline: v and l lines (libigl writes faces only)
                with open(tmp, "w") as fh:
                    fh.writelines(f"v {x!r} {y!r} {z!r}\n" for x, y, z in mesh.vertices.tolist())
                    fh.writelines(f"l {a + 1} {b + 1}\n" for a, b in mesh.faces.tolist())
            else:
                import igl

                igl.write_triangle_mesh(str(tmp), mesh.vertices, mesh.faces)
    except OSError as exc:
        raise MeshIOError(f"{p}: could not write the mesh ({exc})") from None
    except RuntimeError as exc:
        raise MeshIOError(f"{p}: libigl could not write the mesh ({exc})") from None
    return p
