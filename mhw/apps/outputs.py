"""How a task's results are written: one writer per file suffix (:class:`Output`), each
``writer(path, arrays, attrs, result, mesh)`` on the arrays already mapped to the file's vertices.

.npz (the arrays and the attributes: what the batch's store holds), the keypoints' .csv and point
sets, the filtered mesh, and the input's mesh with a task's arrays as fields (.vtp, .vtu: VTK point
data; .ply: vertex properties) through :func:`mhw.save_mesh`. The tasks of :mod:`mhw.apps.tasks`
name their outputs from here.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Generic, TypeVar

import numpy as np

from mhw.apps import pipeline
from mhw.apps.features import Features
from mhw.errors import InputError, remedy
from mhw.mesh.io import FIELD_FORMATS, save_mesh
from mhw.mesh.mesh import Mesh
from mhw.wavelets.transforms import CWTResult, DWTResult

__all__ = ["Attrs", "Writer", "Output", "FIELD_SUFFIXES", "NPZ", "write_npz", "write_features_csv", "write_mesh",
           "write_features_points", "field_writer", "FieldsOf", "cwt_fields", "dwt_fields", "eigen_fields",
           "response_fields", "signatures_fields"]

#: The type of what a task's computation returns beside its arrays, which a writer may read.
R = TypeVar("R")

#: A task's scalar attributes (numbers and text: JSON, as the batch stores them): ``k``, the pairs
#: used, and what the task adds.
Attrs = dict[str, int | float | str]



#: Writes a task's arrays (on the file's vertices) to a path:
#: ``writer(path, arrays, attrs, result, mesh)``, ``mesh`` being the file's mesh as read (None where
#: the writer needs none: the batch's per-mesh files).
Writer = Callable[[str | os.PathLike, dict[str, np.ndarray], Attrs, R, "Mesh | None"], None]

#: What a field file (-o .vtp, .vtu or .ply) of each task holds, for --help.
FIELD_SUFFIXES = tuple(s for s in FIELD_FORMATS if s != ".vtk")


def write_npz(path: str | os.PathLike, arrays: dict[str, np.ndarray], attrs: Attrs, result: object,
              mesh: Mesh | None) -> None:
    """The arrays and the attributes (as 0-d arrays) in one .npz: what the batch's store holds."""
    with open(path, "wb") as fh:
        # numpy's stub reads **kwds as if they could hold its allow_pickle flag (bool); they hold arrays
        np.savez(fh, **arrays, **{name: np.asarray(value) for name, value in attrs.items()})  # type: ignore[arg-type]


def write_features_csv(path: str | os.PathLike, arrays: dict[str, np.ndarray], attrs: Attrs,
                       result: pipeline.Keypoints, mesh: Mesh | None) -> None:
    """The keypoints as ``vertex, t, response, strength, x, y, z`` rows (the file's vertex numbers)."""
    replace(result.features, vertex=arrays["vertex"]).to_csv(path, overwrite=True)


def write_mesh(path: str | os.PathLike, arrays: dict[str, np.ndarray], attrs: Attrs, result: object,
               mesh: Mesh | None) -> None:
    """The filtered mesh on the file's vertex list (a vertex --clean removed is left where it was)."""
    save_mesh(path, Mesh(arrays["vertices"], arrays["faces"]), overwrite=True)


#: The keyword arguments of :func:`mhw.save_mesh` (fields, scales, field_data) of a task's arrays on
#: the file's vertices and its attributes: ``fields_of(arrays, attrs)``.
FieldsOf = Callable[[dict[str, np.ndarray], Attrs], dict[str, Any]]


def cwt_fields(arrays: dict[str, np.ndarray], attrs: Attrs) -> dict[str, Any]:
    """``cwt_t40_x`` … and ``cwt_residual_x`` … (:meth:`mhw.wavelets.CWTResult.point_fields`)."""
    r = CWTResult(coefficients=arrays["coefficients"], scales=arrays["scales"], residual=arrays["residual"],
                  bound=arrays["bound"], order=float(attrs["order"]))
    return r.point_fields(k=int(attrs["k"]))


def dwt_fields(arrays: dict[str, np.ndarray], attrs: Attrs) -> dict[str, Any]:
    """``dwt_t40_x`` … and ``dwt_residual_x`` … (:meth:`mhw.wavelets.DWTResult.point_fields`)."""
    r = DWTResult(details=arrays["details"], scales=arrays["scales"], residual=arrays["residual"],
                  bound=arrays["bound"], residual_bound=arrays["residual_bound"])
    return r.point_fields(k=int(attrs["k"]))


def eigen_fields(arrays: dict[str, np.ndarray], attrs: Attrs) -> dict[str, Any]:
    """The eigenfunctions φ_0 … φ_{K−1} as ``phi_0`` … (M-orthonormal, the constant first), the
    lumped mass as ``mass``; the eigenvalues (normalized units) and the area unit as field data."""
    vectors = np.asarray(arrays["vectors"])
    fields = {f"phi_{j}": vectors[:, j] for j in range(vectors.shape[1])}
    fields["mass"] = np.asarray(arrays["mass"])
    return {"fields": fields, "field_data": {"eigenvalues": arrays["values"], "k": attrs["k"],
                                             "area_unit": attrs["area_unit"]}}


def response_fields(arrays: dict[str, np.ndarray], attrs: Attrs) -> dict[str, Any]:
    """``response_t40`` …: the MHW response ‖W_v(x, t)‖ at every vertex, one column per scale searched,
    the field whose space–scale extrema the keypoints are (Fig. 8)."""
    return {"fields": {"response": arrays["response_field"]}, "scales": arrays["scales"],
            "field_data": {"k": attrs["k"]}}


def signatures_fields(arrays: dict[str, np.ndarray], attrs: Attrs) -> dict[str, Any]:
    """``hks_t40``, ``hks_bound_t40``, ``mhw_t40``, ``mhw_bound_t40`` … (one column per scale)."""
    names = ("hks", "hks_bound", "mhw", "mhw_bound")
    return {"fields": {name: arrays[name] for name in names}, "scales": dict.fromkeys(names, arrays["scales"]),
            "field_data": {"k": attrs["k"]}}


def _file_mesh(mesh: Mesh | None, path: str | os.PathLike) -> Mesh:
    """The file's mesh, which the writer of ``path`` needs (the batch writes only files that need none)."""
    if mesh is None:
        raise ValueError(f"{path}: this file holds the input's mesh, and its writer was given none")
    return mesh


def field_writer(fields_of: FieldsOf) -> Writer[object]:
    """The writer of the file's mesh with a task's arrays as fields (.vtp, .vtu: point data; .ply:
    vertex properties), named by :mod:`mhw.mesh.fields`, through :func:`mhw.save_mesh`."""

    def write(path: str | os.PathLike, arrays: dict[str, np.ndarray], attrs: Attrs, result: object,
              mesh: Mesh | None) -> None:
        save_mesh(path, _file_mesh(mesh, path), **fields_of(arrays, attrs), overwrite=True)

    return write


def write_features_points(path: str | os.PathLike, arrays: dict[str, np.ndarray], attrs: Attrs,
                          result: pipeline.Keypoints, mesh: Mesh | None) -> None:
    """The keypoints as a point set (one point per keypoint, at its vertex) with ``vertex`` (the
    file's numbers), ``t``, ``scale_index``, ``response`` and ``strength`` per point
    (:meth:`mhw.Features.point_fields`). No keypoints: an empty point set (.vtp, .vtu), or an
    InputError for .ply (a PLY point set of mhw needs a point)."""
    feats: Features = replace(result.features, vertex=arrays["vertex"])
    suffix = os.path.splitext(str(path))[1].lower()
    if len(feats):
        save_mesh(path, Mesh(feats.position), **feats.point_fields(k=int(attrs["k"])), overwrite=True)
    elif suffix == ".ply":
        raise InputError(f"{path}: no keypoints were found, and a PLY point set needs a point; write an "
                         f"empty point set to .vtp or .vtu, or lower {remedy('arg_threshold')}")
    else:
        poly = feats.to_pyvista(_file_mesh(mesh, path), k=int(attrs["k"]))
        (poly.cast_to_unstructured_grid() if suffix == ".vtu" else poly).save(str(path))


@dataclass(frozen=True)
class Output(Generic[R]):
    """A file a task writes: given with ``flags`` (the first is the short one), one writer per suffix.

    ``kind`` names the file in messages ("npz", "csv", "mesh"); ``default`` is the file written
    when the flag is not given (None: none); ``required``: the flag must be given. ``batch_folder``:
    the batch writes this file for every mesh into that folder of its output (the store holds the
    arrays; None: nothing more). ``mesh_suffixes``: the suffixes whose file holds the input's mesh.
    A writer of None: the command writes that file itself (the command line's screenshot).
    """

    flags: tuple[str, ...]
    kind: str
    writers: dict[str, Writer[R] | None]
    default: str | None = None
    required: bool = False
    help: str = ""
    batch_folder: str | None = None
    mesh_suffixes: tuple[str, ...] = ()

    def writes_the_mesh(self, path: str | os.PathLike) -> bool:
        """Whether the file ``path`` holds the input's mesh (and so lacks what mhw does not read of it)."""
        return os.path.splitext(str(path))[1].lower() in self.mesh_suffixes

    @property
    def dest(self) -> str:
        return self.flags[-1].lstrip("-").replace("-", "_")

    @property
    def named(self) -> str:
        return "/".join(self.flags)

    @property
    def suffix(self) -> str:
        """The suffix of the first writer: what a message or a test names the file with."""
        return next(iter(self.writers))

    def writer(self, path: str | os.PathLike) -> Writer[R]:
        """The writer of ``path``'s suffix, or an InputError in the flag's words naming the suffixes."""
        suffix = os.path.splitext(str(path))[1].lower()
        if suffix not in self.writers:
            raise InputError(f"{self.named} {path}: this command writes {', '.join(self.writers)}, not "
                             f"{suffix or 'a file without a suffix'}; give a name ending in one of them")
        writer = self.writers[suffix]
        if writer is None:
            raise ValueError(f"{self.named} {path}: the command writes this file itself, not a writer of the task")
        return writer


NPZ: dict[str, Writer[object]] = {".npz": write_npz}
