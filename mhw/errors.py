"""The exception and warning hierarchy of mhw.

Every error that mhw raises on purpose derives from :class:`MhwError`, and every
message names the problem and what to do about it.

The remedies have one vocabulary, :data:`REMEDIES`: each has one Python spelling (an
argument or a function of the API) and one command-line spelling (a flag). A message
writes a remedy as a marker, ``remedy("clean")``, resolved when it is shown: ``str(exc)``
gives the Python spelling, :func:`render` ``(exc, "cli")`` the flags (the CLI and the
batch's manifest). Inside ``with surface("cli"):`` ``str`` renders the flags too.

The errors are :class:`InputError`, :class:`MeshError`, :class:`MeshIOError`, :class:`OperatorError`,
:class:`SolverError`, :class:`CacheError` and :class:`OutputExistsError`. A bad argument is an
InputError, which is a ValueError (almost every bad argument is a bad value: a shape, a range, a
NaN); a wrong type is its subclass :class:`InputTypeError`, also a TypeError, so ``except
mhw.InputError`` catches both. Warnings are :class:`MhwWarning` (:class:`MeshWarning`,
:class:`CacheWarning`). Every file mhw writes (meshes, CSV, npz, screenshots, cache files) is
written atomically (a temporary file, fsync, rename): a writer failing half-way leaves the old file.

What mhw does with hostile input, and the tests that check it:

- Files (tests/test_hostile.py, tests/mesh/test_io.py): empty, truncated or garbage OBJ / OFF / PLY /
  STL, a wrong suffix, random bytes and random OBJ text give a Mesh or a MeshIOError naming the file
  and the problem, in a child process with a time limit (so memory corruption would crash it). An
  OFF header declaring 1e9 elements is refused before libigl allocates; PLY is read with plyfile,
  which checks the data against the header (libigl's and VTK's readers corrupt the heap on a
  truncated PLY). PLY tristrips are decoded; a PLY face element mhw cannot decode is an error, never
  a silent point cloud. OBJ negative indices, polygons, ``l`` polylines and duplicate faces load.
- Mesh arrays (tests/mesh/test_mesh.py): NaN / Inf coordinates, bad or out-of-range indices, wrong
  shapes or dtypes: a MeshError (a ValueError) naming the first bad entry.
- The operator (tests/mesh/test_repair.py, tests/spectral/test_operator.py, tests/test_hostile.py):
  unreferenced vertices, zero-area faces or a repeated vertex in a face give an OperatorError naming
  clean_mesh (``--clean``) or ``laplacian="robust"`` (robust too refuses unreferenced vertices);
  needles and inconsistent orientation give a correct result, non-manifold meshes a MeshWarning
  and a correct result. Every command on every raw shared mesh exits 0, or 2 naming ``--clean`` or
  ``--laplacian robust`` (tests/ui/test_cli.py).
- The eigen-solve (tests/test_hostile.py, tests/spectral/test_eigen.py): a single triangle, two
  vertices or k >= n get a dense solve (k lowered to n with a warning); coordinates scaled by 1e-6
  or 1e6 an identical normalized spectrum; hundreds of tiny components every zero eigenvalue;
  symmetric shapes exact multiplicities; a solver not converging one retry with a larger Krylov
  space, then a SolverError naming the remedies.
- The cache (tests/spectral/test_cache.py): a file truncated, bit-flipped, of another version,
  shape or key, pickled or garbage gives a CacheWarning and is recomputed, never returned; an
  unwritable or read-only folder or a full disk a CacheWarning and an uncached result, no partial
  file; a process killed while writing leaves only its temporary file, never read; two processes
  filling one key both get correct eigenpairs.
- Outputs (tests/mesh/test_io.py, tests/ui/test_cli_contract.py): writing over an existing file is
  refused unless asked (``overwrite=False``; ``--force`` on the CLI), and the CLI never writes over
  an input, symlinks and hard links included.
"""

from __future__ import annotations

import contextlib
import contextvars
import re
import warnings
from collections.abc import Iterator
from dataclasses import dataclass

__all__ = [
    "MhwError",
    "InputError",
    "InputTypeError",
    "OutputExistsError",
    "MeshError",
    "MeshIOError",
    "OperatorError",
    "SolverError",
    "CacheError",
    "MhwWarning",
    "CacheWarning",
    "MeshWarning",
    "AccuracyWarning",
    "accuracy_warnings_ignored",
    "warn",
    "Remedy",
    "REMEDIES",
    "SURFACES",
    "remedy",
    "render",
    "surface",
    "Message",
]


@dataclass(frozen=True)
class Remedy:
    """One way out, spelled for each surface; ``{value}`` is the marker's value.

    ``python_bare`` and ``cli_bare`` are the spellings of a marker without a value (by
    default the same as with one). ``cli`` None: no command-line route reaches the messages
    that name it, and the Python spelling stays.
    """

    python: str
    cli: str | None
    python_bare: str | None = None
    cli_bare: str | None = None


#: Every remedy a message of mhw names, by name: (Python spelling, command-line spelling).
REMEDIES: dict[str, Remedy] = {
    "clean": Remedy("mhw.clean_mesh(mesh)", "--clean"),
    "screenshot": Remedy("mhw.plot.screenshot(plotter, 'figure.png')", "--screenshot FILE"),
    "clean_map": Remedy("mhw.clean_mesh(mesh), which removes them and returns the map back to your vertices",
                        "--clean, which removes them and gives the results on the file's vertices"),
    "robust": Remedy("laplacian='robust'", "--laplacian robust"),
    "intrinsic_delaunay": Remedy("laplacian='intrinsic_delaunay'", "--laplacian intrinsic_delaunay"),
    "k": Remedy("k={value}", "-k {value}", "k=...", "-k N"),
    "more_pairs": Remedy("more pairs (spectrum.grow(k), a new spectrum of k pairs; mhw.wavelets.required_k "
                         "gives K for a t and an accuracy)",
                         "more pairs (-k N)"),
    "fewer_pairs": Remedy("fewer pairs (k={value} fits)", "fewer pairs (-k {value} fits)",
                          "fewer pairs (a smaller k)", "fewer pairs (a smaller -k N)"),
    "eigen_free": Remedy("the eigen-free spectrum mhw.spectrum(mesh, 0), which every kernel, transform and "
                         "application accepts and which needs no eigenpairs",
                         "the eigen-free route: --method chebyshev (mhw cwt, dwt, features, filter; no "
                         "eigenbasis)"),
    "float32": Remedy("dtype='float32'", "--float32"),
    "diagnose": Remedy("mhw.diagnose(mesh)", "mhw info FILE"),
    "no_cache": Remedy("cache=False", "--no-cache"),
    "cache_dir": Remedy("MHW_CACHE_DIR (or the cache argument)", "--cache-dir (or MHW_CACHE_DIR)"),
    "workers_1": Remedy("MHW_WORKERS=1", "MHW_WORKERS=1"),
    "cluster": Remedy("a bigger machine, for instance through `mhw batch --scheduler ADDRESS` on a cluster",
                      "a bigger machine, for instance through `mhw batch --scheduler ADDRESS` on a cluster"),
    # the batch's options (mhw.batch.run / mhw batch), for a mesh larger than a worker's memory
    "batch_out": Remedy("the output folder", "-o/--out"),  # the batch's folder, as each surface names it
    "batch_workers_n": Remedy("workers={value}", "--workers {value}"),
    "batch_workers": Remedy("fewer workers (workers=1)", "fewer workers (--workers 1)"),
    "batch_memory_limit": Remedy("a larger memory_limit per worker (memory_limit='8GB')",
                                 "a larger --memory-limit per worker (--memory-limit 8GB)"),
    "batch_no_memory_limit": Remedy("memory_limit=None to share out the machine's memory",
                                    "no --memory-limit to share out the machine's memory"),
    "batch_scheduler": Remedy("scheduler='tcp://HOST:8786'", "--scheduler tcp://HOST:8786"),
    "batch_force": Remedy("force=True", "--force"),
    "batch_cluster": Remedy("a cluster with larger workers (client= or scheduler='tcp://host:8786')",
                            "a cluster with larger workers (--scheduler ADDRESS)"),
    "largest_component": Remedy("mhw.mesh.largest_component(mhw.clean_mesh(mesh)[0])[0]", None),
    # the Python API's own arguments: no command-line route reaches these messages
    "solver_auto": Remedy(" (solver='auto')", ""),  # the command line's default solver is auto
    "solver_dense": Remedy("solver='dense'", "--solver dense"),
    "method_auto": Remedy("method='auto'", "--method auto"),
    "method_chebyshev": Remedy("method='chebyshev'", "--method chebyshev"),
    "method_polyline": Remedy("laplacian='polyline'", "--laplacian polyline"),
    "kernels": Remedy("mhw.heat(t), mhw.mexican_hat(t), ...", None),
    "spectrum": Remedy("mhw.spectrum(mesh, k); k=0 for eigen-free", None),
    "load_mesh": Remedy("mhw.load_mesh(path)", None),
    "kernels_ts": Remedy("mhw.heat(ts), mhw.mexican_hat(ts)", None),
}

#: The surfaces a message is rendered for.
SURFACES = ("python", "cli")
_MARKER = re.compile(r"\u27e6([a-z_0-9]+)(?:\|([^\u27e7]*))?\u27e7")
_surface: contextvars.ContextVar[str] = contextvars.ContextVar("mhw_surface", default="python")


def remedy(name: str, value: object = None) -> str:
    """The marker of the remedy ``name`` of :data:`REMEDIES` (with its ``value``), for a message."""
    if name not in REMEDIES:
        raise KeyError(f"unknown remedy {name!r}; add it to mhw.errors.REMEDIES")
    return f"\u27e6{name}\u27e7" if value is None else f"\u27e6{name}|{value}\u27e7"


class Message(str):
    """A message with remedy markers kept outside an exception (a diagnosis' findings): the
    string is its Python rendering, :func:`render` gives it for another surface."""

    marked: str

    def __new__(cls, marked: str) -> Message:
        self = super().__new__(cls, _resolve(marked, "python"))
        self.marked = marked
        return self


def _resolve(text: str, where: str) -> str:
    def one(m: re.Match) -> str:
        r, value = REMEDIES[m.group(1)], m.group(2)
        if where == "cli" and r.cli is not None:
            spelling = r.cli if value is not None or r.cli_bare is None else r.cli_bare
        else:
            spelling = r.python if value is not None or r.python_bare is None else r.python_bare
        return spelling if value is None else spelling.replace("{value}", value)

    return _MARKER.sub(one, text)


def render(message: object, where: str | None = None) -> str:
    """The text of an exception, a warning or a message string for a surface.

    ``where`` is ``"python"`` (the API's spellings) or ``"cli"`` (flags: the command line and
    the batch's manifest); by default the current :func:`surface`. Anything that is not
    mhw's is ``str(message)``.
    """
    where = _surface.get() if where is None else where
    if where not in SURFACES:
        raise ValueError(f"surface must be one of {SURFACES}, got {where!r}")
    if isinstance(message, Message):
        return _resolve(message.marked, where)
    if isinstance(message, str):
        return _resolve(message, where)
    with surface(where):
        return str(message)


@contextlib.contextmanager
def surface(where: str) -> Iterator[None]:
    """Within it, ``str`` of an mhw error or warning spells its remedies for ``where``."""
    if where not in SURFACES:
        raise ValueError(f"surface must be one of {SURFACES}, got {where!r}")
    token = _surface.set(where)
    try:
        yield
    finally:
        _surface.reset(token)


def _rendered_str(self: BaseException) -> str:
    if len(self.args) == 1 and isinstance(self.args[0], str):
        return _resolve(self.args[0], _surface.get())
    return _resolve(Exception.__str__(self), _surface.get())


class MhwError(Exception):
    """Root of all errors raised by mhw; ``str`` spells its remedies for the current :func:`surface`."""

    __str__ = _rendered_str


class InputError(MhwError, ValueError):
    """An argument's value is not what the function takes (shape, range, NaN); the message says which.

    A ``ValueError``: almost every bad argument is a bad value (an array of the wrong shape,
    a negative scale). A wrong *type* is :class:`InputTypeError`, an ``InputError`` that is
    also a ``TypeError``, as Python's own conventions have it; ``except mhw.InputError``
    catches both.
    """


class InputTypeError(InputError, TypeError):
    """An argument is of the wrong type (a list where an mhw.Mesh is taken, ...)."""


class OutputExistsError(MhwError, FileExistsError):
    """The file to write exists and overwriting was not asked for."""


class MeshError(MhwError, ValueError):
    """The arrays given cannot be a mesh (shape, dtype, NaN, bad indices, ...)."""


class MeshIOError(MhwError, OSError):
    """A mesh file could not be read or written."""


class OperatorError(MhwError, ValueError):
    """The Laplace–Beltrami operator cannot be built on this mesh as asked."""


class SolverError(MhwError, RuntimeError):
    """The eigen-solver failed; the message says which remedy to try."""


class CacheError(MhwError, OSError):
    """The spectral cache cannot be used as asked."""


class MhwWarning(UserWarning):
    """Root of all warnings issued by mhw; ``str`` spells its remedies for the current :func:`surface`."""

    __str__ = _rendered_str


class MeshWarning(MhwWarning):
    """The mesh is usable but troublesome (non-manifold, several components, ...)."""


class CacheWarning(MhwWarning):
    """A cache file was damaged or the cache folder is unusable; work goes on."""


class AccuracyWarning(MhwWarning):
    """A result's proven bound exceeds the accuracy asked for; the message quotes it and says what to do."""


@contextlib.contextmanager
def accuracy_warnings_ignored() -> Iterator[None]:
    """No :class:`AccuracyWarning` in the block, every other warning as before: for callers that
    compute many results the user sees at once (the viewer's fields, the demo's comparisons)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AccuracyWarning)
        yield


def warn(message: str, category: type[Warning] = MhwWarning) -> None:
    """Issue a warning attributed to the caller's first line outside mhw.

    Python shows the source line a warning is attributed to; for a call that goes
    through several mhw functions a fixed ``stacklevel`` points into mhw's own
    code. This walks up to the user's line instead.
    """
    import os
    import sys
    import types
    import warnings

    if not (isinstance(category, type) and issubclass(category, MhwWarning)):
        message = _resolve(message, _surface.get())  # a DeprecationWarning... cannot render later
    package = os.path.dirname(os.path.abspath(__file__))
    frame: types.FrameType | None
    frame, level = sys._getframe(1), 2  # stacklevel 1 would be this function itself
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(package + os.sep):
        frame, level = frame.f_back, level + 1
    warnings.warn(message, category, stacklevel=level)
