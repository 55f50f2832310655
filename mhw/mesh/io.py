"""Reading and writing mesh files: libigl, plyfile, pyvista (VTK) and meshio, and the fields beside them.

The formats are listed here once: :data:`READ_FORMATS` (what :func:`load_mesh` reads),
:data:`MESH_FORMATS` (what :func:`save_mesh` writes) and :data:`FIELD_FORMATS` (those of them
that carry per-vertex fields, named by :mod:`mhw.mesh.fields`). Every mesh is written without
loss of what a Mesh holds: coordinates with every digit of float64 (binary PLY and VTK; OBJ
and OFF text with Python's round-trip ``repr``), except STL, whose format stores float32.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import os
import sys
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from mhw._files import atomic_path
from mhw._version import __version__
from mhw.errors import InputError, InputTypeError, MeshError, MeshIOError
from mhw.mesh.cells import polygons_to_triangles, triangle_strips
from mhw.mesh.convert import as_mesh, from_meshio
from mhw.mesh.fields import field_record, fields_to_pyvista, vertex_fields
from mhw.mesh.mesh import Mesh, from_pyvista

__all__ = ["load_mesh", "save_mesh", "triangle_strips", "unread_parts", "MESH_FORMATS", "READ_FORMATS",
           "FIELD_FORMATS"]

#: Triangle-mesh formats read by libigl (PLY by plyfile); OBJ, OFF and STL are written by mhw, WRL
#: and MESH by libigl.
_IGL_FORMATS = {".obj", ".off", ".ply", ".stl", ".wrl", ".mesh"}
#: Formats read and written by pyvista (these also carry polylines and point clouds).
_VTK_FORMATS = {".vtk", ".vtp"}
#: Formats libigl and VTK's readers lack, read through meshio: gmsh, VTK's unstructured grids, XDMF, MED
#: (.vtu is written by pyvista).
_MESHIO_FORMATS = {".msh", ".vtu", ".xdmf", ".xmf", ".med"}
#: What :func:`save_mesh` writes.
MESH_FORMATS = tuple(sorted(_IGL_FORMATS | _VTK_FORMATS | {".vtu"}))
#: What :func:`load_mesh` reads.
READ_FORMATS = tuple(sorted(_IGL_FORMATS | _VTK_FORMATS | _MESHIO_FORMATS))
#: What carries per-vertex fields (VTK point data, PLY vertex properties) beside the mesh.
FIELD_FORMATS = (".ply", ".vtk", ".vtp", ".vtu")

log = logging.getLogger("mhw")


def _flush_c_streams() -> None:
    """Flush C's stdio buffers (libigl's printf), so that what they hold goes where fd 1/2 point now."""
    import ctypes

    with contextlib.suppress(Exception):  # no C library to call (an unusual platform): nothing to flush
        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def _c_stderr_to_log() -> Iterator[None]:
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


def _suffix(path: Path, formats: Iterable[str] = READ_FORMATS, doing: str = "reads") -> str:
    """The lower-case suffix of ``path``, or a MeshIOError naming the ``formats`` mhw ``doing``."""
    suffix = path.suffix.lower()
    if suffix not in formats:
        raise MeshIOError(
            f"{path}: unsupported mesh format {suffix or '(none)'}; mhw {doing} {', '.join(formats)}"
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
    blocks, edges = [], []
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
        elif element.name == "edge" and {"vertex1", "vertex2"} <= set(data.dtype.names or ()):
            edges.append(np.column_stack([data["vertex1"], data["vertex2"]]).astype(np.int64))
        elif prop is not None:  # e.g. a range grid: faces mhw cannot decode must not vanish
            raise MeshIOError(
                f"{path}: the PLY element '{element.name}' holds faces that mhw cannot decode "
                "(it reads 'face' and 'tristrips'); convert the file to face lists, for example "
                "with MeshLab or pyvista"
            )
    f = np.vstack(blocks) if blocks else np.vstack(edges) if edges else np.zeros((0, 3), dtype=np.int64)
    _check_finite(path, v)
    try:
        return Mesh(v, f)
    except MeshError as exc:
        raise MeshError(f"{path}: {exc}") from None


def _ply_polygons(path: Path, lists: Any) -> np.ndarray:
    """PLY face lists as triangles (polygons fan-triangulated by libigl)."""
    try:
        return polygons_to_triangles([np.asarray(p, dtype=np.int64).ravel() for p in lists])
    except MeshError:
        raise MeshIOError(f"{path}: a PLY face has fewer than three vertices") from None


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
    edges: list[tuple[int, int]] = []
    for ids in lines:
        ids = [i - 1 if i > 0 else n + i for i in ids]  # OBJ: 1-based, negatives are relative
        edges.extend(itertools.pairwise(ids))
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


def _check_finite(path: Path, v: np.ndarray) -> None:
    """Refuse a file's NaN or infinite coordinates with a remedy for the file (not for an array)."""
    v = np.asarray(v, dtype=np.float64)
    bad = ~np.isfinite(v.reshape(len(v), -1)).all(axis=1) if v.size else np.zeros(0, dtype=bool)
    if bad.any():
        idx = np.flatnonzero(bad)
        raise MeshError(f"{path}: {idx.size} vertices have NaN or infinite coordinates (first: vertex "
                        f"{idx[0]}); fix or delete them in the file (for example in "
                        "MeshLab or Blender)")


def _read_meshio(path: Path) -> Mesh:
    """A gmsh, VTU, XDMF or MED file through meshio (its points and cells, :func:`mhw.mesh.as_mesh`)."""
    import io

    import meshio

    said = io.StringIO()
    try:  # meshio prints what went wrong and exits (SystemExit) on a file it cannot read
        with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
            data = meshio.read(str(path))
    except ImportError as exc:  # MED and XDMF's HDF5 data need h5py
        raise MeshIOError(f"{path}: reading it needs the package {exc.name or 'h5py'} "
                          f"(pip install {exc.name or 'h5py'})") from None
    except (Exception, SystemExit) as exc:
        why = " ".join(said.getvalue().split()) if isinstance(exc, SystemExit) else f"{type(exc).__name__}: {exc}"
        raise MeshIOError(f"{path}: meshio could not read it ({why or 'no reason given'}); check that the "
                          f"file is complete and a {path.suffix[1:].upper()} mesh") from None
    if len(data.points) == 0:
        raise MeshIOError(f"{path}: the file has no points")
    _check_finite(path, np.asarray(data.points, dtype=np.float64))
    return from_meshio(data, str(path))


def unread_parts(path: str | os.PathLike) -> list[str]:
    """What the mesh file at ``path`` holds beyond a :class:`Mesh`'s positions and triangles (or
    edges), each in a few words: polygons triangulated, texture coordinates, normals, colours and
    other vertex properties (OBJ, OFF and PLY files; an empty list for the other formats).

    A writer that starts from a loaded mesh says this in one line, since what it writes lacks them.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    parts: list[str] = []
    try:
        if suffix == ".obj":
            counts = {b"vt": 0, b"vn": 0, b"polygon": 0}
            with open(p, "rb") as fh:
                for raw in fh:
                    head = raw[:3]
                    if head.startswith(b"vt"):
                        counts[b"vt"] += 1
                    elif head.startswith(b"vn"):
                        counts[b"vn"] += 1
                    elif head.startswith(b"f ") and len(raw.split()) > 4:
                        counts[b"polygon"] += 1
            parts += [f"{counts[b'polygon']:,} polygons of four or more vertices (triangulated)"] * bool(
                counts[b"polygon"])
            parts += [f"{counts[b'vt']:,} texture coordinates"] * bool(counts[b"vt"])
            parts += [f"{counts[b'vn']:,} normals"] * bool(counts[b"vn"])
        elif suffix == ".ply":
            from plyfile import PlyData

            ply = PlyData.read(str(p))
            names = [e.name for e in ply.elements]
            if "vertex" in names:
                extra = [q.name for q in ply["vertex"].properties if q.name not in ("x", "y", "z")]
                if extra:
                    parts.append(f"the vertex properties {', '.join(extra)}")
            if "face" in names:
                data = ply["face"].data
                prop = next((c for c in ("vertex_indices", "vertex_index") if c in (data.dtype.names or ())),
                            None)
                if prop is not None:
                    big = sum(len(q) > 3 for q in data[prop])
                    parts += [f"{big:,} polygons of four or more vertices (triangulated)"] * bool(big)
                extra = [q.name for q in ply["face"].properties if q.name != prop]
                if extra:
                    parts.append(f"the face properties {', '.join(extra)}")
        elif suffix == ".off":
            with open(p, "rb") as fh:
                lines = [ln.split(b"#")[0].split() for ln in fh]
            lines = [ln for ln in lines if ln]
            if lines and lines[0][0].upper().endswith(b"OFF"):
                sizes = lines[0][1:] or lines[1]
                nv = int(sizes[0])
                start = 1 + (not lines[0][1:])
                faces = lines[start + nv:]
                big = sum(int(ln[0]) > 3 for ln in faces if ln[0].isdigit())
                parts += [f"{big:,} polygons of four or more vertices (triangulated)"] * bool(big)
                colours = sum(len(ln) > int(ln[0]) + 1 for ln in faces if ln[0].isdigit())
                parts += ["face colours"] * bool(colours)
    except Exception:  # a file mhw read but cannot survey: nothing to add
        return parts
    return parts


def _logged_unread(path: Path, mesh: Mesh) -> Mesh:
    """``mesh``, after one log line naming what the file held that it does not (:func:`unread_parts`)."""
    parts = unread_parts(path)
    if parts:
        log.info("%s: mhw reads positions and %s; not carried: %s", path,
                 "triangles" if mesh.dim == 2 else "edges" if mesh.dim == 1 else "nothing else", "; ".join(parts))
    return mesh


def load_mesh(path: str | os.PathLike) -> Mesh:
    """Read a mesh file into a :class:`Mesh` (the formats of :data:`READ_FORMATS`).

    OBJ, OFF, STL, WRL and MESH files are read with libigl's
    ``read_triangle_mesh`` (polygons are fan-triangulated by the reader; STL
    corner soups are welded at exactly equal positions); an OBJ of ``l`` lines
    only is read as a polyline. VTK and VTP files are read with pyvista and may
    hold polylines or point clouds. PLY files are read with plyfile, which
    checks the data against the header (libigl's PLY reader corrupts memory on
    truncated files); an ``edge`` element without faces is a polyline. gmsh (.msh),
    VTU, XDMF and MED files are read with meshio, on their own point numbering
    (:func:`mhw.mesh.convert.from_cells`: triangles, quads and polygons, else lines).
    OFF headers that declare more elements than the file holds are refused before
    libigl reads them. What the file holds beyond positions and faces (texture
    coordinates, normals, colours, polygons triangulated) is named in one log line
    (:func:`unread_parts`).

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
        return _logged_unread(p, _read_ply(p))
    if suffix in _MESHIO_FORMATS:
        return _read_meshio(p)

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
        return _logged_unread(p, Mesh(v, f))
    except MeshError as exc:
        hint = " (OBJ indices start at 1)" if suffix == ".obj" and "negative" in str(exc) else ""
        raise MeshError(f"{p}: {exc}{hint}") from None


def _write_obj(path: Path, mesh: Mesh) -> None:
    """OBJ text: ``v`` lines with every digit (``repr``), then ``f`` (triangles) or ``l`` (edges) lines."""
    kind = "f" if mesh.dim == 2 else "l"
    with open(path, "w") as fh:
        fh.write(f"# written by mhw {__version__}\n")
        fh.writelines(f"v {x!r} {y!r} {z!r}\n" for x, y, z in mesh.vertices.tolist())
        fh.writelines(f"{kind} {' '.join(str(i + 1) for i in row)}\n" for row in mesh.faces.tolist())


def _write_off(path: Path, mesh: Mesh) -> None:
    """OFF text with every digit of the coordinates (``repr``)."""
    with open(path, "w") as fh:
        fh.write(f"OFF\n{mesh.n_vertices} {mesh.n_faces} 0\n")  # no comment line: not every reader takes one
        fh.writelines(f"{x!r} {y!r} {z!r}\n" for x, y, z in mesh.vertices.tolist())
        fh.writelines(f"3 {a} {b} {c}\n" for a, b, c in mesh.faces.tolist())


def facet_normals(mesh: Mesh) -> np.ndarray:
    """Unit normals (m, 3) of the triangles, by the right-hand rule of their vertex order; (0, 0, 0)
    for a triangle of zero area."""
    v = mesh.vertices
    a, b, c = (v[mesh.faces[:, i]] for i in range(3))
    n = np.cross(b - a, c - a)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def _write_stl(path: Path, mesh: Mesh) -> None:
    """Binary STL: a header naming mhw, each triangle's true unit normal and its corners (float32,
    the format's precision)."""
    header = f"binary STL written by mhw {__version__}".encode().ljust(80, b" ")[:80]
    rows = np.zeros(mesh.n_faces, dtype=[("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attr", "<u2")])
    rows["normal"] = facet_normals(mesh)
    rows["corners"] = mesh.vertices[mesh.faces]
    with open(path, "wb") as fh:
        fh.write(header)
        fh.write(np.uint32(mesh.n_faces).astype("<u4").tobytes())
        fh.write(rows.tobytes())


def _ply_type(column: np.ndarray) -> str:
    if np.issubdtype(column.dtype, np.integer):
        if column.size and (column.min() < -(2**31) or column.max() >= 2**31):
            return "f8"  # beyond PLY's int: as doubles (exact to 2⁵³)
        return "i4"
    return "f8"


def _write_ply(path: Path, mesh: Mesh, columns: dict[str, np.ndarray], record: dict[str, np.ndarray]) -> None:
    """Binary little-endian PLY through plyfile: x, y, z and every field column (double, or int)
    as vertex properties, triangles as ``face`` lists or a polyline's ``edge`` element, and the field
    data as ``comment`` lines (``name value value ...``, numbers with every digit)."""
    from plyfile import PlyData, PlyElement

    dtype = [("x", "f8"), ("y", "f8"), ("z", "f8")] + [(name, _ply_type(c)) for name, c in columns.items()]
    vertex = np.empty(mesh.n_vertices, dtype=dtype)
    for i, axis in enumerate("xyz"):
        vertex[axis] = mesh.vertices[:, i]
    for name, column in columns.items():
        vertex[name] = column
    elements = [PlyElement.describe(vertex, "vertex")]
    if mesh.dim == 2:
        face = np.empty(mesh.n_faces, dtype=[("vertex_indices", "i4", (3,))])
        face["vertex_indices"] = mesh.faces
        elements.append(PlyElement.describe(face, "face"))
    elif mesh.dim == 1:
        edge = np.empty(mesh.n_faces, dtype=[("vertex1", "i4"), ("vertex2", "i4")])
        edge["vertex1"], edge["vertex2"] = mesh.faces[:, 0], mesh.faces[:, 1]
        elements.append(PlyElement.describe(edge, "edge"))
    comments = [f"written by mhw {__version__}"]
    for name, values in record.items():
        if name == "mhw_version":
            continue
        text = " ".join(str(x) if isinstance(x, str) else repr(x) for x in values.tolist())
        comments.append(f"{name} {text}")
    PlyData(elements, text=False, byte_order="<", comments=comments).write(str(path))


def save_mesh(path: str | os.PathLike, mesh: Mesh, fields: dict[str, npt.ArrayLike] | None = None, *,
              scales: dict[str, npt.ArrayLike] | None = None, field_data: dict[str, Any] | None = None,
              overwrite: bool = False) -> Path:
    """Write ``mesh``, and per-vertex ``fields`` beside it, to ``path`` atomically (temporary file, rename).

    Parameters
    ----------
    path : path
        Its suffix decides the format, one of :data:`MESH_FORMATS`: OBJ and OFF as text with every
        digit of float64 (``repr``), PLY as binary with float64 coordinates, STL as binary with a
        header naming mhw and each triangle's unit normal (float32, as STL stores), VTP / VTK / VTU
        through pyvista, WRL and MESH through libigl. Polylines go to OBJ (``l`` lines), PLY
        (``edge``) and the VTK formats; point clouds to PLY and the VTK formats.
    mesh : Mesh, or any mesh :func:`mhw.mesh.as_mesh` takes
    fields : {name: array}, optional
        Per-vertex arrays (n,), (n, c), (T, n) or (T, n, c), written as VTK point data (.vtp,
        .vtu, .vtk) or PLY vertex properties (.ply), one scalar column per scale and channel,
        named by :func:`mhw.mesh.fields.field_columns` (``mhw_t40``, ``cwt_t40_x``); the formats
        in :data:`FIELD_FORMATS`.
    scales : (T,) array or {name: (T,) array}, optional
        The scales of the fields' first axis (see :func:`mhw.mesh.fields.vertex_fields`).
    field_data : {name: number, text or array}, optional
        Values for the whole file (the K used, the bounds, ...), written with ``mhw_version`` and
        each field's ``<name>_scales`` as VTK field data, or as PLY ``comment`` lines.
    overwrite : bool
        An existing file is replaced only with ``overwrite=True``, as by every writer of mhw.

    Returns the path written.
    """
    if isinstance(mesh, (str, os.PathLike)) and not isinstance(path, (str, os.PathLike)):
        raise InputTypeError("save_mesh takes the path first: save_mesh(path, mesh)")
    if not isinstance(path, (str, os.PathLike)):
        raise InputTypeError(f"save_mesh's path must be a file path, got {type(path).__name__}")
    p = Path(path)
    suffix = _suffix(p, MESH_FORMATS, "writes")
    mesh = as_mesh(mesh, caller="save_mesh")
    if mesh.dim != 2 and suffix not in FIELD_FORMATS and not (mesh.dim == 1 and suffix == ".obj"):
        raise MeshIOError(
            f"{p}: a {'polyline' if mesh.dim == 1 else 'point cloud'} cannot be stored "
            f"as {suffix}; save it as .vtp, .vtk or .ply" + (" (or .obj)" if mesh.dim == 1 else "")
        )
    if fields and suffix not in FIELD_FORMATS:
        raise MeshIOError(f"{p}: {suffix} files carry no per-vertex fields; write the fields to one of "
                          f"{', '.join(FIELD_FORMATS)}")
    columns = vertex_fields(fields, mesh.n_vertices, scales=scales)  # refused before anything is written
    record = field_record(fields, mesh.n_vertices, scales=scales, field_data=field_data)
    if suffix == ".ply" and (clash := {"x", "y", "z"} & set(columns)):
        raise InputError(f"{p}: a field column is named {sorted(clash)[0]!r}, as a PLY vertex coordinate is; "
                         "rename the field")
    if not overwrite and p.exists():
        raise MeshIOError(f"{p} exists; pass overwrite=True to replace it")
    try:
        with atomic_path(p) as tmp:
            if suffix in _VTK_FORMATS | {".vtu"}:
                poly = fields_to_pyvista(mesh, fields, scales=scales, field_data=field_data)
                (poly.cast_to_unstructured_grid() if suffix == ".vtu" else poly).save(tmp)
            elif suffix == ".ply":
                _write_ply(tmp, mesh, columns, record)
            elif suffix == ".obj":
                _write_obj(tmp, mesh)
            elif suffix == ".off":
                _write_off(tmp, mesh)
            elif suffix == ".stl":
                _write_stl(tmp, mesh)
            else:
                import igl

                igl.write_triangle_mesh(str(tmp), mesh.vertices, mesh.faces)
    except OSError as exc:
        raise MeshIOError(f"{p}: could not write the mesh ({exc})") from None
    except RuntimeError as exc:
        raise MeshIOError(f"{p}: libigl could not write the mesh ({exc})") from None
    return p
