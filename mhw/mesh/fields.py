"""Per-vertex fields named for the files other programs open (ParaView, MeshLab, pyvista).

One naming rule serves :func:`mhw.save_mesh` (.vtp, .vtu, .vtk point data; .ply vertex
properties) and every result's ``to_pyvista`` (:class:`mhw.wavelets.CWTResult`,
:class:`mhw.wavelets.DWTResult`, :class:`mhw.Features`, :class:`mhw.wavelets.apply.KernelResult`):
a field ``name`` becomes one scalar column per scale and per channel,

- (n,): ``name``;
- (n, c): ``name_x``, ``name_y``, ``name_z`` for c = 3 (coordinates), ``name_0`` … otherwise;
- (T, n) and (T, n, c), with their scales t: ``name_t40`` and ``name_t40_x`` (the scale as ``%g``,
  with every digit of the float where two scales would print alike); without scales
  ``name_s0``, ``name_s1`` … (the scale's index).

A 2-D array is (n, c) when its first axis has n entries and no scales are given, (T, n) when
scales are given or only its second axis has n. Beside the columns goes the *field data*,
values that describe the whole file: ``mhw_version``, each field's ``<name>_scales``, and what
the caller adds (the K used, the bounds).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from mhw._version import __version__
from mhw.errors import InputError, InputTypeError

if TYPE_CHECKING:
    import pyvista

    from mhw.mesh.mesh import Mesh

__all__ = ["field_columns", "vertex_fields", "field_record", "fields_to_pyvista", "COORDINATE_NAMES"]

#: The channel names of a field of three channels (positions, normals, the coordinates' transform).
COORDINATE_NAMES = ("x", "y", "z")


def _scale_labels(scales: np.ndarray) -> list[str]:
    """``t40``, ``t2.5`` …: ``%g`` where that tells the scales apart, every digit where it does not."""
    short = [f"t{t:g}" for t in scales.tolist()]
    if len(set(short)) == len(short):
        return short
    return [f"t{t!r}" for t in scales.tolist()]


def _channel_labels(c: int) -> list[str]:
    return list(COORDINATE_NAMES) if c == 3 else [str(i) for i in range(c)]


def _as_values(name: str, values: npt.ArrayLike) -> np.ndarray:
    try:
        a = np.asarray(values)
    except Exception as exc:  # ragged lists and the like
        raise InputError(f"field {name!r} could not be read as an array ({exc})") from None
    if a.dtype == bool:
        a = a.astype(np.uint8)
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise InputError(f"field {name!r} must hold real numbers, got dtype {a.dtype}; pass a float array")
    return a if np.issubdtype(a.dtype, np.integer) else a.astype(np.float64, copy=False)


def field_columns(name: str, values: npt.ArrayLike, n_vertices: int, *,
                  scales: npt.ArrayLike | None = None) -> dict[str, np.ndarray]:
    """The scalar columns, each of shape (n,), of one field (the naming rule of this module).

    ``values`` is (n,), (n, c), (T, n) or (T, n, c); ``scales`` (T,) names the first axis of the
    last two (see the module's docstring). Integer fields stay integers, the rest is float64.

    >>> import numpy as np
    >>> sorted(field_columns("cwt", np.zeros((2, 4, 3)), 4, scales=[10.0, 40.0]))
    ['cwt_t10_x', 'cwt_t10_y', 'cwt_t10_z', 'cwt_t40_x', 'cwt_t40_y', 'cwt_t40_z']
    >>> list(field_columns("mhw", np.zeros((1, 4)), 4, scales=[40.0]))
    ['mhw_t40']
    """
    if not isinstance(name, str) or not name:
        raise InputTypeError(f"a field's name must be a non-empty string, got {name!r}")
    a = _as_values(name, values)
    n = int(n_vertices)
    shape = a.shape
    if scales is not None:
        ts = np.atleast_1d(np.asarray(scales, dtype=np.float64))
        if ts.ndim != 1 or a.ndim not in (2, 3) or shape[0] != ts.size or shape[1] != n:
            raise InputError(f"field {name!r} has shape {shape}; with {ts.size} scales it must be "
                             f"({ts.size}, {n}) or ({ts.size}, {n}, c)")
        labels = _scale_labels(ts)
    elif a.ndim == 3 or (a.ndim == 2 and shape[0] != n and shape[1] == n):
        labels = [f"s{i}" for i in range(shape[0])]
    else:
        labels = None
    if labels is None:  # one per-vertex field: (n,) or (n, c)
        if a.ndim not in (1, 2) or shape[0] != n:
            raise InputError(f"field {name!r} has shape {shape}, which is not per vertex: give (n,), (n, c), "
                             f"(T, n) or (T, n, c) arrays with n = {n}, the mesh's vertex count")
        if a.ndim == 1:
            return {name: a}
        return {f"{name}_{c}": a[:, i] for i, c in enumerate(_channel_labels(shape[1]))}
    if a.ndim == 3 and shape[1] != n:
        raise InputError(f"field {name!r} has shape {shape}; a field at several scales is (T, {n}) or "
                         f"(T, {n}, c), n being the mesh's vertex count")
    out: dict[str, np.ndarray] = {}
    for s, label in enumerate(labels):
        out.update(field_columns(f"{name}_{label}", a[s], n))
    return out


def _scales_of(name: str, values: np.ndarray, n_vertices: int,
               scales: npt.ArrayLike | Mapping[str, npt.ArrayLike] | None) -> npt.ArrayLike | None:
    """The scales of field ``name``: its own from a mapping; the one array of all fields where
    the field has a scale axis of that length ((T, n) or (T, n, c)); None otherwise."""
    if isinstance(scales, Mapping):
        return scales.get(name)
    if scales is None:
        return None
    shape = np.shape(values)
    t = np.size(scales)
    scaled = len(shape) == 3 or (len(shape) == 2 and shape[0] == t and shape[1] == n_vertices)
    return scales if scaled else None


def vertex_fields(fields: Mapping | None, n_vertices: int, *,
                  scales: dict[str, npt.ArrayLike] | None = None) -> dict[str, np.ndarray]:
    """Every field of ``fields`` ({name: array}) as named scalar columns (n,) (:func:`field_columns`).

    ``scales`` is {name: (T,)} per field, or one (T,) array for every field with a scale axis of T
    entries ((T, n) or (T, n, c)).
    Two fields whose columns would share a name are refused.
    """
    if fields is None:
        return {}
    if not isinstance(fields, Mapping):
        raise InputTypeError(f"fields must be a mapping {{name: array}}, got {type(fields).__name__}")
    if isinstance(scales, Mapping) and (extra := set(scales) - set(fields)):
        raise InputError(f"scales are given for {sorted(extra)}, which are not among the fields {sorted(fields)}")
    out: dict[str, np.ndarray] = {}
    for name, values in fields.items():
        cols = field_columns(name, values, n_vertices, scales=_scales_of(name, values, n_vertices, scales))
        if clash := set(cols) & set(out):
            raise InputError(f"fields name the column {sorted(clash)[0]!r} twice; rename one of the fields")
        out.update(cols)
    return out


def version_numbers(version: str = __version__) -> np.ndarray:
    """The numbers of a version's release, ``[0, 1, 0]`` for 0.1.0: how a file's field data names mhw's
    version (numbers, since meshio's VTU reader refuses VTK's string arrays).

    >>> version_numbers("1.2.3.dev4").tolist()
    [1, 2, 3]
    """
    release = re.match(r"\d+(\.\d+)*", version)
    return np.array([int(x) for x in release.group(0).split(".")] if release else [], dtype=np.int64)


def field_record(fields: Mapping | None = None, n_vertices: int = 0, *,
                 scales: dict[str, npt.ArrayLike] | None = None,
                 field_data: Mapping | None = None) -> dict[str, np.ndarray]:
    """The field data of a file: ``mhw_version`` (:func:`version_numbers`), ``<name>_scales`` of each
    field with a scale axis, then ``field_data`` ({name: number or array of numbers}: the K used, the
    bounds, ...), each as a 1-D array."""
    record: dict[str, np.ndarray] = {"mhw_version": version_numbers()}
    for name, values in (fields or {}).items():
        ts = _scales_of(name, values, n_vertices, scales)
        if ts is not None:
            record[f"{name}_scales"] = np.atleast_1d(np.asarray(ts, dtype=np.float64))
    for name, value in (field_data or {}).items():
        if not isinstance(name, str) or not name:
            raise InputTypeError(f"a field-data name must be a non-empty string, got {name!r}")
        a = np.asarray(value)
        if a.dtype == object or not (np.issubdtype(a.dtype, np.number) or a.dtype == bool) \
                or a.dtype.kind == "c":
            raise InputError(f"field data {name!r} must be real numbers, got dtype {a.dtype}")
        record[name] = np.ravel(a).astype(np.float64 if a.dtype.kind in "fc" else np.int64)
    return record


def fields_to_pyvista(mesh: Mesh | pyvista.DataSet, fields: Mapping | None = None, *,
                      scales: dict[str, npt.ArrayLike] | None = None,
                      field_data: Mapping | None = None) -> pyvista.DataSet:
    """The mesh as a ``pyvista.PolyData`` with ``fields`` as point data (:func:`vertex_fields`) and
    :func:`field_record` as field data: what :func:`mhw.save_mesh` writes to .vtp, and what each
    result's ``to_pyvista`` returns."""
    from mhw.mesh.mesh import Mesh, to_pyvista

    if not isinstance(mesh, Mesh):
        raise InputTypeError(f"expected an mhw.Mesh, got {type(mesh).__name__} (mhw.mesh.as_mesh converts "
                             "pyvista, trimesh and meshio meshes)")
    columns = vertex_fields(fields, mesh.n_vertices, scales=scales)
    poly = to_pyvista(mesh)
    for name, column in columns.items():
        poly.point_data[name] = column
    for name, value in field_record(fields, mesh.n_vertices, scales=scales, field_data=field_data).items():
        poly.field_data[name] = value
    return poly
