"""The tasks a user can run on a mesh (eigen, cwt, dwt, features, filter, signatures), each declared once.

A :class:`Task` holds its parameters (:class:`Param`: a name, a :class:`~mhw.apps.params.Kind`
that reads the flag and checks the Python value, a default, a help text), the checks of its
parameters together (:attr:`Task.needs`), what it computes from a mesh (through
:mod:`mhw.apps.pipeline`), its arrays and how they map back to the vertices of the file the mesh
came from (:func:`on_file`, the one renumbering after ``clean_mesh``), and its outputs
(:class:`~mhw.apps.outputs.Output`: one writer per file suffix, in :mod:`mhw.apps.outputs`). The
command line (:mod:`mhw.ui.cli`) makes one sub-command per task of :data:`TASKS`, the batch
(:mod:`mhw.batch`) one task per mesh, and the tests their command tables, all from this table: a new
task is one entry here and its test.

Each parameter's name also has a remedy (:data:`mhw.errors.REMEDIES`, ``arg_NAME`` and
``arg_NAME_eg``), so that the checks of several parameters together name ``--scales`` on the
command line and ``scales=`` in Python.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Generic, TypedDict, TypeVar

import numpy as np

from mhw.apps import pipeline
from mhw.apps.outputs import (
    FIELD_SUFFIXES,
    NPZ,
    Attrs,
    FieldsOf,
    Output,
    cwt_fields,
    dwt_fields,
    eigen_fields,
    field_writer,
    response_fields,
    signatures_fields,
    write_features_csv,
    write_features_points,
    write_mesh,
    write_npz,
)
from mhw.apps.params import (
    ACCURACY_KIND,
    AMOUNT,
    CACHE,
    DTYPE,
    EXAGGERATE,
    FLAG,
    GAINS,
    POSITIVE,
    SCALES,
    THRESHOLD,
    WHOLE,
    Kind,
    choice,
    scales_text,
)
from mhw.apps.processing import filter_scales
from mhw.apps.signatures import heat_kernel_signature, mhw_signature
from mhw.errors import REMEDIES, InputError, Remedy, remedy
from mhw.mesh.io import MESH_FORMATS
from mhw.mesh.mesh import Mesh
from mhw.mesh.repair import to_input_vertices
from mhw.spectral.eigen import SOLVER_NAMES
from mhw.spectral.harmonics import spectrum
from mhw.spectral.operator import LAPLACIANS, laplace_beltrami
from mhw.wavelets.apply import ACCURACY, METHODS
from mhw.wavelets.kernels import as_scales
from mhw.wavelets.transforms import cwt

if TYPE_CHECKING:
    from typing_extensions import Unpack

    from mhw.spectral.harmonics import Spectrum

__all__ = ["Param", "Task", "Computed", "Values", "TASKS", "PARAMS", "on_file", "task_named",
           "example_argv"]

#: The type of what a task's computation returns beside its arrays (:attr:`Computed.result`).
R = TypeVar("R")


@dataclass(frozen=True)
class Param:
    """One parameter of a task: ``name=`` in Python, ``flag`` on the command line.

    ``cli`` says how the command line takes it: "option" (``flag VALUE``, read by
    ``kind.parse``), "switch" (``flag`` alone: True), "float32" (``--float32``: dtype
    "float32") or "cache" (``--no-cache`` / ``--cache-dir DIR``). ``label`` is how a Python
    message names it; ``group`` joins the parameters of which exactly one is given (filter).
    ``example`` is a value as each surface writes it (python, cli), for messages.
    """

    name: str
    kind: Kind
    default: object = None
    help: str = ""
    flag: str | None = None
    cli: str = "option"
    label: str | None = None
    group: str | None = None
    example: tuple[str, str] | None = None

    @property
    def option(self) -> str:
        return self.flag or "--" + self.name.replace("_", "-")

    def check(self, value: object) -> object:
        """The value, checked and in plain Python form (an InputError naming the parameter)."""
        return self.kind.check(value, self.label or self.name)


#: Every parameter a task takes, by name: one meaning per name across the tasks.
PARAMS: dict[str, Param] = {p.name: p for p in (
    Param("scales", SCALES, None, "comma-separated scales t (normalized units)",
          example=("scales=[10, 20, 40]", "--scales 10,20,40")),
    Param("k", WHOLE, None, "how many eigenpairs of the spectrum (at most one per vertex; default: enough for "
          "the smallest scale)", flag="-k"),
    Param("laplacian", choice(LAPLACIANS), "cotan",
          "Laplace-Beltrami operator (robust: non-manifold meshes, point clouds)"),
    Param("clean", FLAG, False, "remove unused vertices, degenerate and duplicate faces first; results are "
          "mapped back to the file's vertices", cli="switch"),
    Param("accuracy", ACCURACY_KIND, ACCURACY, "the relative accuracy every result meets (a proven bound; "
          f"default {ACCURACY:g})"),
    Param("method", choice(METHODS), "auto", "the kernel route: auto (chosen per scale), spectral (the "
          "pairs), hybrid (pairs and an eigen-free tail), chebyshev (eigen-free: no pairs, for large "
          "meshes), spatial; auto goes eigen-free when the pairs would not fit in memory or take long"),
    Param("solver", choice(SOLVER_NAMES), "auto", "the eigen-solver: auto, or one of "
          f"{', '.join(SOLVER_NAMES[1:])} (mhw.spectral.eigen.SOLVERS)"),
    Param("dtype", DTYPE, "float64", "keep the eigenvectors in float32 (half the memory; results stay float64)",
          cli="float32"),
    Param("cache", CACHE, True, "the spectral cache: True (MHW_CACHE_DIR or the user cache), a folder, or False",
          cli="cache"),
    Param("order", POSITIVE, 1.0, "wavelet order p > 0 (2: biharmonic)", label="order (the wavelet order p)"),
    Param("threshold", THRESHOLD, "mean", "'mean' (the paper's) or a number"),
    Param("top", WHOLE, None, "keep the strongest N"),
    Param("smooth", AMOUNT, None, "low-pass of strength A > 0 (1: strong)", group="filter",
          example=("smooth=amount", "--smooth A")),
    Param("enhance", AMOUNT, None, "boost fine bands by up to 1+A (A > 0)", group="filter",
          example=("enhance=amount", "--enhance A")),
    Param("exaggerate", EXAGGERATE, None, "scale one band (0: the finest) by FACTOR", group="filter",
          example=("exaggerate=(band, factor)", "--exaggerate BAND:FACTOR")),
    Param("gains", GAINS, None, "comma-separated gain per band", group="filter",
          example=("gains=[g1, g2, ...]", "--gains G1,G2,...")),
)}

for _p in PARAMS.values():  # the parameters' names as remedies, spelled per surface (mhw.errors)
    REMEDIES.setdefault(f"arg_{_p.name}", Remedy(_p.name, _p.option))
    if _p.example:
        REMEDIES.setdefault(f"arg_{_p.name}_eg", Remedy(*_p.example))


class Values(TypedDict, total=False):
    """A task's parameters as :meth:`Task.values` checked them (each :class:`Param`'s kind): the
    keywords of its ``compute`` and ``needs``. A task takes the ones its :attr:`Task.params` name."""

    scales: tuple[float, ...] | None
    k: int | None
    laplacian: str
    clean: bool
    accuracy: float
    method: str
    solver: str
    dtype: str
    cache: bool | str | None
    order: float
    threshold: str | float | None
    top: int | None
    smooth: float | None
    enhance: float | None
    exaggerate: tuple[int, float] | None
    gains: tuple[float, ...] | None


@dataclass(frozen=True)
class Computed(Generic[R]):
    """What a task computed on one mesh: its ``arrays`` (on the mesh computed on), scalar ``attrs``
    and the pipeline's ``result`` object."""

    arrays: dict[str, np.ndarray]
    attrs: Attrs
    result: R


@dataclass(frozen=True)
class Task(Generic[R]):
    """One task: its parameters, their joint checks, its computation, its arrays and outputs.

    ``compute(mesh, **values) -> Computed``; ``needs(**values)`` raises an InputError when the
    parameters do not go together; ``per_vertex`` maps each per-vertex array to its vertex axis,
    ``vertex_numbers`` names the arrays of vertex numbers and ``vertex_list`` the array that is a
    whole vertex list (see :func:`on_file`); ``report(computed, name)`` is the command line's line;
    ``example`` the values of a small run beside the defaults (the tests run every task with them);
    ``table`` the columns of the batch's table of the task's rows (``NAME.parquet``, a row per
    entry of every mesh): (column, array, index of the array's column or None).
    """

    name: str
    help: str
    params: tuple[str, ...]
    compute: Callable[..., Computed[R]]  # compute(mesh, **values): the keywords of Values
    outputs: tuple[Output[R], ...]
    report: Callable[[Computed[R], str], str]
    needs: Callable[..., None] = lambda **values: None  # needs(**values): the keywords of Values
    per_vertex: dict[str, int] = field(default_factory=dict)
    vertex_numbers: tuple[str, ...] = ()
    vertex_list: str | None = None
    scales_help: str | None = None
    example: dict[str, object] = field(default_factory=dict)
    table: tuple[tuple[str, str, int | None], ...] = ()

    def values(self, given: dict[str, object]) -> dict[str, object]:
        """The task's parameters: ``given`` checked, the rest at their defaults; then :attr:`needs`."""
        unknown = set(given) - set(self.params)
        if unknown:
            raise InputError(f"the {self.name} task takes no {', '.join(sorted(unknown))}; its parameters are "
                             f"{', '.join(self.params)}")
        values = {name: PARAMS[name].check(given.get(name, PARAMS[name].default)) for name in self.params}
        self.needs(**values)
        return values


def on_file(task: Task[Any], arrays: dict[str, np.ndarray], file_mesh: Mesh,
            index_map: np.ndarray | None) -> dict[str, np.ndarray]:
    """A task's arrays on the vertices of ``file_mesh`` (as read from the file) that ``clean_mesh`` cleaned.

    ``index_map[i]`` is the file's vertex of the cleaned mesh's vertex i (None: not cleaned).
    Per-vertex values get NaN rows for the vertices cleaning removed; vertex numbers are the
    file's; a vertex list is the file's, a removed vertex left where it was.
    """
    if index_map is None:
        return dict(arrays)
    out = dict(arrays)
    for name, axis in task.per_vertex.items():
        if name not in arrays:  # an array this run did not make
            continue
        out[name] = to_input_vertices(np.asarray(arrays[name], dtype=np.float64), index_map,
                                      file_mesh.n_vertices, axis=axis)
    for name in task.vertex_numbers:
        out[name] = index_map[np.asarray(arrays[name])]
    if task.vertex_list is not None:
        v = np.array(file_mesh.vertices)
        v[index_map] = arrays[task.vertex_list]
        out[task.vertex_list] = v
    return out


# -- the checks of several parameters together -------------------------------------------


def _needs_scales(task: str) -> Callable[..., None]:
    def needs(**values: Unpack[Values]) -> None:
        if values["scales"] is None:
            raise InputError(f"the {task} task needs {remedy('arg_scales_eg')}")
    return needs


def _filter_needs(**values: Unpack[Values]) -> None:
    """Exactly one filter, its band and its gains against the bands of the scales."""
    given = [name for name in ("smooth", "enhance", "exaggerate", "gains") if values[name] is not None]
    if len(given) != 1:
        ways = [remedy(f"arg_{name}_eg") for name in ("smooth", "enhance", "exaggerate", "gains")]
        raise InputError(f"the filter task needs exactly one filter: {', '.join(ways[:-1])} or {ways[-1]}"
                         + (f" (got {', '.join(given)})" if given else ""))
    scales = values["scales"]
    bands = len(scales) if scales is not None else filter_scales().size
    where = (f"{remedy('arg_scales')} {scales_text(scales)}" if scales is not None
             else f"the default {remedy('arg_scales')} {scales_text(filter_scales())}")
    if values["exaggerate"] is not None and values["exaggerate"][0] >= bands:
        raise InputError(f"{remedy('arg_exaggerate')} {values['exaggerate'][0]}:...: there are {bands} bands "
                         f"({where}), numbered 0 (finest) to {bands - 1}")
    if values["gains"] is not None and len(values["gains"]) != bands:
        raise InputError(f"{remedy('arg_gains')} gives {len(values['gains'])} gains for {bands} bands ({where}); "
                         "give one per band")


# -- what each task computes ------------------------------------------------------------


class _Route(TypedDict):
    """The parameters of a task that choose its spectrum and its route (:func:`pipeline.spectrum_for`)."""

    k: int | None
    laplacian: str
    cache: bool | str | None
    method: str
    solver: str
    dtype: str


def _route(v: Values, method: str | None = None) -> _Route:
    """The route's parameters of ``v`` (``method`` instead of ``v``'s where given)."""
    return _Route(k=v["k"], laplacian=v["laplacian"], cache=v["cache"], method=method or v["method"],
                  solver=v["solver"], dtype=v["dtype"])


def _scales_or_none(values: tuple[float, ...] | None) -> np.ndarray | None:
    return None if values is None else np.array(values, dtype=np.float64)


def _eigen(mesh: Mesh, **v: Unpack[Values]) -> Computed[Spectrum]:
    op = laplace_beltrami(mesh, laplacian=v["laplacian"])
    basis = spectrum(op, v["k"] or min(pipeline.DEFAULT_K, mesh.n_vertices), cache=v["cache"], dtype=v["dtype"],
                     solver=v["solver"])
    return Computed({"values": basis.values, "vectors": basis.vectors, "mass": basis.mass},
                    {"k": basis.k, "area_unit": float(basis.area_unit), "solver": str(basis.meta.get("solver")),
                     "operator_key": op.key}, basis)


def _eigen_report(c: Computed[Spectrum], name: str) -> str:
    basis = c.result
    lam = np.array2string(basis.values[:min(10, basis.k)], precision=5)
    return (f"{basis.k} eigenpairs of {name} ({basis.meta.get('cache', 'computed')})\n"
            f"λ (normalized, mean vertex area 1): {lam}{' ...' if basis.k > 10 else ''}\n"
            f"area unit (mean vertex area): {basis.area_unit:.6g}")


def _cwt(mesh: Mesh, **v: Unpack[Values]) -> Computed[Spectrum]:
    ts = as_scales(v["scales"])
    used = pipeline.spectrum_for(mesh, t_min=float(ts.min()), **_route(v))
    r = cwt(used, mesh.vertices, ts, order=v["order"], method=v["method"], accuracy=v["accuracy"])
    return Computed({"coefficients": np.asarray(r.coefficients), "residual": r.residual, "scales": r.scales,
                     "bound": r.bound}, {"k": used.k, "order": r.order}, used)


def _cwt_report(c: Computed[Spectrum], name: str) -> str:
    return f"CWT of the coordinates at {_plural(c.arrays['scales'].size, 'scale')} ({c.result.describe()})"


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'s' * (n != 1)}"


def _dwt(mesh: Mesh, **v: Unpack[Values]) -> Computed[pipeline.Decomposition]:
    dec = pipeline.decompose(mesh, _scales_or_none(v["scales"]), accuracy=v["accuracy"], **_route(v))
    r = dec.dwt
    return Computed({"details": np.asarray(r.details), "residual": r.residual, "scales": r.scales,
                     "bound": r.bound, "residual_bound": r.residual_bound}, {"k": dec.spectrum.k}, dec)


def _dwt_report(c: Computed[pipeline.Decomposition], name: str) -> str:
    return f"DWT of the coordinates into {_plural(len(c.result.dwt), 'band')} ({c.result.spectrum.describe()})"


def _features(mesh: Mesh, **v: Unpack[Values]) -> Computed[pipeline.Keypoints]:
    found = pipeline.keypoints(mesh, _scales_or_none(v["scales"]), threshold=v["threshold"], top=v["top"],
                               accuracy=v["accuracy"], **_route(v))
    f = found.features
    w = np.asarray(found.cwt.coefficients)
    field = np.linalg.norm(w, axis=2) if w.ndim == 3 else np.abs(w)  # (T, n): what the extrema are of
    return Computed({"vertex": f.vertex, "t": f.t, "scale_index": f.scale_index, "response": f.response,
                     "strength": f.strength, "position": f.position, "scales": f.scales, "bound": f.bound,
                     "response_field": field}, {"k": found.spectrum.k}, found)


def _features_report(c: Computed[pipeline.Keypoints], name: str) -> str:
    feats = c.result.features
    return (f"{len(feats)} features on {name} ({c.result.spectrum.describe()}, scales "
            f"{np.array2string(feats.scales, precision=3)})")


def _filter(mesh: Mesh, **v: Unpack[Values]) -> Computed[pipeline.FilteredShape]:
    shaped = pipeline.filter_shape(mesh, _scales_or_none(v["scales"]), gains=_scales_or_none(v["gains"]),
                                   smooth=v["smooth"], enhance=v["enhance"], exaggerate=v["exaggerate"],
                                   accuracy=v["accuracy"], **_route(v))
    return Computed({"vertices": shaped.filtered.vertices, "faces": shaped.filtered.faces, "scales": shaped.scales,
                     "gains": shaped.gains, "bound": shaped.bound}, {"k": shaped.spectrum.k}, shaped)


def _filter_report(c: Computed[pipeline.FilteredShape], name: str) -> str:
    return f"filtered {name} ({c.result.spectrum.describe()})"


def _signatures(mesh: Mesh, **v: Unpack[Values]) -> Computed[Spectrum]:
    ts = as_scales(v["scales"])
    # the signatures are diagonals of the kernels: by default they take the eigenpairs
    route = _route(v, method="spectral" if v["method"] == "auto" else None)
    used = pipeline.spectrum_for(mesh, t_min=float(ts.min()), **route)
    hks = heat_kernel_signature(used, ts, accuracy=v["accuracy"], method=v["method"])
    msig = mhw_signature(used, ts, accuracy=v["accuracy"], method=v["method"])
    return Computed({"hks": hks.values, "hks_bound": hks.bound, "mhw": msig.values, "mhw_bound": msig.bound,
                     "scales": ts}, {"k": used.k}, used)


def _signatures_report(c: Computed[Spectrum], name: str) -> str:
    return f"HKS and MHW signatures at {_plural(c.arrays['scales'].size, 'scale')} ({c.result.describe()})"


_SOLVE = ("k", "laplacian", "clean", "solver", "dtype", "cache")
_ANALYSIS = ("scales", "k", "laplacian", "clean", "accuracy", "method", "solver", "dtype", "cache")


def _fields_output(default: str | None, what: str, fields_of: FieldsOf, columns: str) -> tuple[Output[R], ...]:
    """-o: the .npz (``what``), or the mesh with the arrays as fields (``columns``) in a field file."""
    writer = field_writer(fields_of)
    suffixes = ", ".join(FIELD_SUFFIXES)
    return (Output(("-o", "--out"), "npz", {**NPZ, **dict.fromkeys(FIELD_SUFFIXES, writer)}, default=default,
                   help=f"{what}; a name ending in {suffixes} writes the mesh with {columns} (VTK point data "
                        "for ParaView and pyvista, PLY vertex properties for MeshLab)",
                   mesh_suffixes=FIELD_SUFFIXES),)


#: The tasks, by name.
TASKS: dict[str, Task] = {t.name: t for t in (
    Task("eigen", "compute the pairs of the spectrum (fills the spectral cache; -o .npz, .vtp, .vtu, .ply)",
         _SOLVE, _eigen,
         _fields_output(None, "also write values and vectors to this .npz", eigen_fields,
                        "the eigenfunctions as fields phi_0, phi_1, ..., the vertex mass as mass and the "
                        "eigenvalues as field data"), _eigen_report,
         per_vertex={"vectors": 0, "mass": 0}),
    Task("cwt", "continuous MHW transform of the coordinates (.npz, or the mesh with fields: .vtp, .vtu, .ply)",
         (*_ANALYSIS, "order"), _cwt,
         _fields_output("cwt.npz", "the .npz to write (default cwt.npz)", cwt_fields,
                        "a column per scale and coordinate (cwt_t40_x, ...; the residual cwt_residual_x, ...) "
                        "and the scales, bounds and K as field data"),
         _cwt_report,
         needs=_needs_scales("cwt"), per_vertex={"coefficients": 1, "residual": 0}, example={"scales": (20, 80)}),
    Task("dwt", "discrete MHW transform of the coordinates (.npz, or the mesh with fields: .vtp, .vtu, .ply)",
         _ANALYSIS, _dwt,
         _fields_output("dwt.npz", "the .npz to write (default dwt.npz)", dwt_fields,
                        "a column per band and coordinate (dwt_t40_x, ...; the residual dwt_residual_x, ...) "
                        "and the scales, bounds and K as field data"),
         _dwt_report,
         per_vertex={"details": 1, "residual": 0}, scales_help="t_1,...,t_J (default 10,40,160,640)",
         example={"scales": (20, 80)}),
    Task("features", "multi-scale MHW keypoints", (*_ANALYSIS, "threshold", "top"), _features,
         (Output[pipeline.Keypoints](
             ("-o", "--out"), "csv", {".csv": write_features_csv, ".npz": write_npz,
                                      **dict.fromkeys(FIELD_SUFFIXES, write_features_points)},
                 help="write the features as CSV (vertex, t, response, strength, x, y, z), their arrays as "
                      f".npz, or the keypoints as a point set ({', '.join(FIELD_SUFFIXES)}: a point per "
                      "keypoint with its vertex, t, scale_index, response and strength, for ParaView's "
                      "glyphs or MeshLab; no keypoints: an empty .vtp or .vtu)"),
          Output[pipeline.Keypoints](
              ("--response",), "mesh", dict.fromkeys(FIELD_SUFFIXES, field_writer(response_fields)),
                 help=f"also write the mesh with the response field the keypoints are the extrema of "
                      f"({', '.join(FIELD_SUFFIXES)}: response_t10, ... one column per scale)",
                 mesh_suffixes=FIELD_SUFFIXES)),
         _features_report, vertex_numbers=("vertex",), per_vertex={"response_field": 1},
         table=(("vertex", "vertex", None), ("t", "t", None), ("response", "response", None),
                ("strength", "strength", None), ("x", "position", 0), ("y", "position", 1), ("z", "position", 2))),
    Task("filter", "filter the geometry band by band", (*_ANALYSIS, "smooth", "enhance", "exaggerate", "gains"),
         _filter, (Output[pipeline.FilteredShape](
             ("-o", "--output"), "mesh", dict.fromkeys((".obj", *MESH_FORMATS), write_mesh),
                          required=True, help="the filtered mesh file", batch_folder="filtered",
                          mesh_suffixes=(".obj", *MESH_FORMATS)),),
         _filter_report,
         needs=_filter_needs, vertex_numbers=("faces",), vertex_list="vertices",
         scales_help="t_1,...,t_J (default 5,10,20,40: detail bands that keep the shape's size)",
         example={"smooth": 1.0}),
    Task("signatures", "HKS and MHW signature per vertex, with their bounds (.npz, or the mesh with fields: "
         ".vtp, .vtu, .ply)", _ANALYSIS, _signatures,
         _fields_output("signatures.npz", "the .npz to write (default signatures.npz)", signatures_fields,
                        "a column per scale of each signature and its bound (hks_t40, hks_bound_t40, "
                        "mhw_t40, mhw_bound_t40, ...)"),
         _signatures_report,
         needs=_needs_scales("signatures"), per_vertex={"hks": 1, "hks_bound": 1, "mhw": 1, "mhw_bound": 1},
         example={"scales": (20, 80)}),
)}


def task_named(name: str) -> Task:
    """The task ``name``, or an InputError naming the tasks."""
    if name not in TASKS:
        raise InputError(f"unknown task {name!r}; choose one of {', '.join(TASKS)}")
    return TASKS[name]


def example_argv(task: Task, values: dict | None = None) -> list[str]:
    """The flags of ``values`` (default: the task's :attr:`~Task.example`) as the command line takes them."""
    argv = []
    for name, value in (task.example if values is None else values).items():
        p = PARAMS[name]
        if p.cli == "switch":
            argv += [p.option] if value else []
        elif isinstance(value, (tuple, list)):
            argv += [p.option, ",".join(f"{x:g}" for x in value)]
        else:
            argv += [p.option, f"{value:g}" if isinstance(value, float) else str(value)]
    return argv
