"""The ``mhw`` command line (also ``python -m mhw``): info, eigen, cwt, dwt, features, filter, view,
cache, batch, demo.

Every command that builds an operator takes ``--laplacian`` (cotan, intrinsic_delaunay, robust) and
``--clean``: the mesh is repaired first (unused vertices, degenerate and duplicate faces removed; the
command says how many), and the results are given on the file's own vertices: NaN rows in the .npz
files for removed vertices, the file's vertex numbers in the features CSV, and for filter the file's
vertex list with removed vertices left where they were (``mhw features --clean stanford-bunny.obj``
works on the raw scan). The cwt and dwt files hold the proven error bound per scale and coordinate as
``bound`` (also under its 0.1 name ``truncation_bound``, for one release).

Errors exit with status 2 and a message that names a command-line remedy; warnings are one line
each; ``-v`` logs what mhw does (``mhw -v view`` logs every change of state). Every output is checked
before any work (its folder exists and takes a file; it is not a folder, not an input, symlinks and
hard links included, and not another output); an input file is never overwritten, an existing file
only with ``--force``, and a command's outputs appear together when it has succeeded (written to
temporary files and renamed), or not at all. Every value is checked in its flag's words before any
work; a negative value may follow its flag (``--front -y``; ``--scales -1,2`` is then refused in
``--scales``' words, for being negative).

Routes: a command goes eigen-free by itself when the eigenpairs are not cached and the scales need
more pairs than a pipeline computes by itself (``mhw.apps.pipeline.MAX_K``), or the solve would not
fit in memory or take more than 2 minutes; ``--eigen-free`` / ``--eigenbasis`` decide it, and the
command says which route it took and why. A solve estimated above 5 s first says so
("mhw: computing 2,000 eigenpairs of 25,000 vertices: about 2 min, 1.2 GB").

``--accuracy`` (every command that computes a transform: cwt, dwt, features, filter, view) is the one
knob of how exact a result must be: the relative bound each result meets (``accuracy=`` of the
library, default 1e-3). ``-k`` larger than the mesh's vertices is refused in -k's words. The
commands that render (view, ``features --screenshot``, ``demo --screenshot``) take ``--up`` and
``--front``; without them the camera is :func:`mhw.ui.plot.orient`'s default view.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import sys
import time
import warnings
from dataclasses import dataclass, replace

import numpy as np

from mhw import _stop
from mhw._files import Outputs
from mhw._sizes import parse_size
from mhw._version import __version__
from mhw.apps import pipeline, processing
from mhw.apps.curvature import mean_curvature
from mhw.batch import collection
from mhw.errors import MhwError, MhwWarning, accuracy_warnings_ignored, render, surface
from mhw.mesh import shapes
from mhw.mesh.io import MESH_FORMATS, load_mesh, save_mesh
from mhw.mesh.mesh import Mesh
from mhw.mesh.repair import clean_mesh, diagnose, to_input_vertices
from mhw.spectral import budget
from mhw.spectral.cache import SpectralCache
from mhw.spectral.harmonics import spectrum
from mhw.spectral.operator import LAPLACIANS
from mhw.ui import plot, viewer
from mhw.wavelets.transforms import cwt, dwt, idwt

__all__ = ["main"]


def _cli_message(exc) -> str:
    """An exception or warning as the command line shows it: its remedies spelled as flags
    (:data:`mhw.errors.REMEDIES`, rendered by :func:`mhw.errors.render`)."""
    return render(exc, "cli")


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning on the command line: one line, no Python source, command-line remedies."""
    kind = "warning" if issubclass(category, MhwWarning) else category.__name__
    print(f"mhw: {kind}: {_cli_message(message)}", file=sys.stderr)


# -- arguments: every value checked when it is parsed, in its flag's own words ----------------
# (argparse prefixes each message with "argument --flag:"; _Parser prints it as one line)


def _number(text: str) -> float:
    """A finite number, or ArgumentTypeError."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not np.isfinite(x):
        raise argparse.ArgumentTypeError(f"takes a finite number, got {text!r}")
    return x


def _numbers(text: str, what: str, example: str) -> tuple[float, ...]:
    items = [x.strip() for x in text.split(",")]
    if not text.strip() or any(not x for x in items):
        raise argparse.ArgumentTypeError(f"takes {what}, e.g. {example}; got {text!r}"
                                         + (" (an empty value)" if text.strip() else ""))
    values = []
    for x in items:
        try:
            values.append(_number(x))
        except argparse.ArgumentTypeError:
            raise argparse.ArgumentTypeError(f"takes {what}, e.g. {example}; got {text!r} "
                                             f"({x!r} is not a finite number)") from None
    return tuple(values)


def _scales_type(text: str) -> tuple[float, ...]:
    """--scales: comma-separated finite positive scales t (the same message for every command)."""
    what = "comma-separated finite positive scales t (normalized units)"
    values = _numbers(text, what, "10,40,160")
    bad = [x for x in values if not x > 0]
    if bad:
        raise argparse.ArgumentTypeError(f"takes {what}, e.g. 10,40,160; got {text!r} "
                                         f"({bad[0]:g} is not positive)")
    return values


def _gains_type(text: str) -> tuple[float, ...]:
    return _numbers(text, "comma-separated finite numbers, one gain per band", "2,1,1,1")


def _threshold_type(text: str):
    if text.strip().lower() == "mean":
        return "mean"
    try:
        return _number(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"takes 'mean' (the paper's) or a finite number, got {text!r}") from None


def _positive(text: str) -> float:
    x = _number(text)
    if not x > 0:
        raise argparse.ArgumentTypeError(f"takes a finite number > 0, got {text!r}")
    return x


def _accuracy_type(text: str) -> float:
    """--accuracy: a relative accuracy in (0, 1), e.g. 1e-3."""
    x = _number(text)
    if not 0 < x < 1:
        raise argparse.ArgumentTypeError(f"takes a relative accuracy between 0 and 1, e.g. 1e-3; got {text!r}")
    return x


def _integer(text: str, low: int, what: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"takes {what}, got {text!r}") from None
    if n < low:
        raise argparse.ArgumentTypeError(f"takes {what}, got {text!r}")
    return n


def _positive_int(text: str) -> int:
    return _integer(text, 1, "a positive integer (1, 2, ...)")


def _count(text: str) -> int:
    return _integer(text, 0, "an integer >= 0")


#: The pairs ``mhw eigen`` computes without -k.
DEFAULT_EIGEN_K = 100

#: The demo's finest icosphere: 163,842 vertices (each subdivision has 4x the vertices of the last).
MAX_SUBDIVISIONS = 7


def _subdivisions(text: str) -> int:
    what = (f"an integer >= 2 and <= {MAX_SUBDIVISIONS} (2: 162 vertices, the demo's 49 eigenpairs need them; "
            f"{MAX_SUBDIVISIONS}: {10 * 4 ** MAX_SUBDIVISIONS + 2:,}; each step 4x as many)")
    n = _integer(text, 2, what)
    if n > MAX_SUBDIVISIONS:
        raise argparse.ArgumentTypeError(f"takes {what}, got {text!r}")
    return n


def _exaggerate_type(text: str) -> tuple[int, float]:
    band, _, factor = text.partition(":")
    try:
        b = int(band)
        f = _number(factor) if factor else 2.0
    except (ValueError, argparse.ArgumentTypeError):
        b = f = None
    if b is None or b < 0:
        raise argparse.ArgumentTypeError(f"takes BAND:FACTOR (band 0 is the finest, FACTOR a finite number), "
                                         f"e.g. 1:3; got {text!r}")
    return b, f


def _axis_type(text: str) -> str:
    axis = text.strip().lower()
    if axis.lstrip("+-") not in ("x", "y", "z") or len(axis) - len(axis.lstrip("+-")) > 1:
        raise argparse.ArgumentTypeError(f"takes an axis: x, y or z with an optional sign (-y, +z), got {text!r}")
    return axis


def _memory_type(text: str) -> str:
    if text.strip().lower() == "auto":
        return "auto"
    try:  # the one reader of sizes (mhw.spectral.budget.parse_size), with a unit: "4" is a slip
        value = parse_size(text, "it", unit=True, error=argparse.ArgumentTypeError)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"takes a size with a unit, e.g. 4GB, 512MB or 2GiB; got {text!r}") \
            from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"takes a size > 0, e.g. 4GB; got {text!r}")
    return text.strip()


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``mhw: error: ...`` and exit status 2."""

    def error(self, message: str):
        self.exit(2, f"mhw: error: {message} (see {self.prog} --help)\n")


#: A value that argparse would take for an option: a negative number (-10,40 or -.5) or a signed axis.
_LOOKS_LIKE_A_VALUE = r"-(?:\d|\.\d|inf|nan|[xyz]$)"


def _join_option_values(argv: list[str], parser: argparse.ArgumentParser) -> list[str]:
    """``--scales -10,40`` as ``--scales=-10,40``, ``--front -y`` as ``--front=-y``.

    argparse reads a word that starts with '-' after an option as another option ("expected
    one argument"), so a value written as README writes it would never reach its check.
    """
    import re

    takes_value = set()
    parsers = [parser]
    while parsers:
        p = parsers.pop()
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                parsers.extend(action.choices.values())
            elif action.option_strings and action.nargs is None and action.const is None:
                takes_value.update(action.option_strings)
    out = []
    i = 0
    while i < len(argv):
        word = argv[i]
        if (word in takes_value and i + 1 < len(argv)
                and re.match(_LOOKS_LIKE_A_VALUE, argv[i + 1], re.I)):
            out.append(f"{word}={argv[i + 1]}")
            i += 2
            continue
        out.append(word)
        i += 1
    return out


@dataclass
class _Input:
    """The mesh a command works on, and the way back to the vertices of the file it came from."""

    mesh: Mesh  # what the operator is built on (cleaned with --clean)
    source: Mesh  # as read from the file
    index_map: np.ndarray | None = None  # clean vertex i is input vertex index_map[i]

    def to_input(self, values, axis: int = 0) -> np.ndarray:
        """Per-vertex values (along ``axis``) on the file's vertices; NaN where --clean removed one."""
        if self.index_map is None:
            return np.asarray(values)
        return to_input_vertices(np.asarray(values, dtype=np.float64), self.index_map,
                                     self.source.n_vertices, axis=axis)


def _check_k(args, mesh: Mesh) -> None:
    """-k: at most one pair per vertex (a mesh of n vertices has n)."""
    k = getattr(args, "k", None)
    if k is not None and k > mesh.n_vertices:
        cleaned = " after --clean" if args.clean else ""
        n = mesh.n_vertices
        raise MhwError(f"-k {k}: {args.file} has {n:,} vertices{cleaned}, so at most {n:,} pairs; "
                       f"give -k {min(300, n)} or another number up to {n:,}")


def _prepare(args) -> _Input:
    """Read the file; with --clean repair it and say what was removed; check -k against it."""
    source = load_mesh(args.file)
    if not getattr(args, "clean", False):
        _check_k(args, source)
        return _Input(source, source)
    clean, index_map = clean_mesh(source)
    _check_k(args, clean)
    dv, df = source.n_vertices - clean.n_vertices, source.n_faces - clean.n_faces
    if dv or df:
        where = ("the filtered mesh keeps the file's vertex numbering (a removed vertex is left where it was, "
                 "a removed face is left out)" if args.command == "filter"
                 else "results are given on the file's vertices, NaN where one was removed")
        print(f"--clean: removed {dv} vertices and {df} faces (unused vertices, degenerate and "
              f"duplicate faces); {where}")
    else:
        print("--clean: nothing to remove")
    return _Input(clean, source, index_map)


def _accuracy(args) -> dict:
    """--accuracy as the library's accuracy= (nothing when not given: the library's default)."""
    return {} if getattr(args, "accuracy", None) is None else {"accuracy": args.accuracy}


def _camera(args) -> dict:
    """--up and --front as the plotting functions take them (None: the default view)."""
    return {"up": getattr(args, "up", None), "front": getattr(args, "front", None)}


def _cmd_info(args) -> int:
    mesh = load_mesh(args.file)
    print(f"{args.file}: {mesh!r}")
    print(diagnose(mesh))
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    print(f"bounding box: {np.array2string(lo, precision=4)} .. {np.array2string(hi, precision=4)}")
    return 0


def _cmd_eigen(args) -> int:
    inp = _prepare(args)
    t0 = time.perf_counter()
    basis = spectrum(inp.mesh, args.k or min(DEFAULT_EIGEN_K, inp.mesh.n_vertices), laplacian=args.laplacian,
                     cache=_cache_arg(args),
                     dtype=np.float32 if args.float32 else np.float64)
    dt = time.perf_counter() - t0
    where = basis.meta.get("cache", "computed")
    print(f"{basis.k} eigenpairs of {args.file} in {dt:.2f} s ({where})")
    print(f"λ (normalized, mean vertex area 1): {np.array2string(basis.values[:min(10, basis.k)], precision=5)}"
          f"{' ...' if basis.k > 10 else ''}")
    print(f"area unit (mean vertex area): {basis.area_unit:.6g}")
    if args.out:
        _save_npz(args.outputs.temporary(args.out), values=basis.values, vectors=inp.to_input(basis.vectors),
                  mass=inp.to_input(basis.mass), area_unit=np.array(basis.area_unit))
        print(f"wrote {args.out}")
    return 0


def _eigen_free(args):
    """--eigen-free (True), --eigenbasis (False) or neither (None: chosen from the estimate)."""
    return getattr(args, "eigen_free", None)


def _dtype(args):
    """--float32: the eigenvectors' dtype."""
    return np.float32 if getattr(args, "float32", False) else np.float64


def _cache_arg(args):
    return False if getattr(args, "no_cache", False) else (getattr(args, "cache_dir", None) or True)


def _save_npz(tmp, **arrays) -> None:
    """Write the arrays to the output's temporary file (the output contract renames it)."""
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)


def _scales(values):
    """The parsed --scales (or --gains) as an array, None when not given."""
    return None if values is None else np.array(values, dtype=np.float64)


def _features_screenshot(mesh, feats, args, title: str) -> None:
    p = plot.features(mesh, feats, off_screen=True, title=title, **_camera(args))
    plot.screenshot(p, args.outputs.temporary(args.screenshot), overwrite=True)  # our own temporary
    p.close()
    print(f"wrote {args.screenshot}")


# -- the output contract: every output declared and checked before any work ------------------

#: What each command writes: (the attribute of args, the flag it was given with, what it is).
_OUTPUTS = {
    "eigen": (("out", "-o/--out", "npz"),),
    "cwt": (("out", "-o/--out", "npz"),),
    "dwt": (("out", "-o/--out", "npz"),),
    "features": (("out", "-o/--out", "csv"), ("screenshot", "--screenshot", "image")),
    "filter": (("output", "-o/--output", "mesh"),),
    "view": (("screenshot", "--screenshot", "image"),),
    "demo": (("screenshot", "--screenshot", "image"),),
}

_IMAGE_FORMATS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
#: The suffix of the file name a message suggests for each kind of output.
_EXAMPLE_SUFFIX = {"npz": ".npz", "csv": ".csv", "image": ".png", "mesh": ".obj"}


def _declare_outputs(args):
    """The command's :class:`mhw._files.Outputs`, every output checked (before any work)."""
    from pathlib import Path

    inputs = [args.file] if getattr(args, "file", None) else []
    outputs = Outputs(inputs, force=getattr(args, "force", False))
    declared = [(attr, flag, kind, getattr(args, attr, None))
                for attr, flag, kind in _OUTPUTS.get(args.command, ())]
    for _, flag, kind, path in declared:  # the names first: no temporary file is made for a bad one
        suffix = Path(path or "").suffix.lower()
        if path is not None and kind == "image" and suffix not in _IMAGE_FORMATS:
            raise MhwError(f"{flag} {path}: a screenshot is a PNG, JPEG, BMP or TIFF file; give a name "
                           f"ending in {', '.join(_IMAGE_FORMATS)}")
        if path is not None and kind == "mesh" and suffix not in MESH_FORMATS:
            raise MhwError(f"{flag} {path}: unsupported mesh format {suffix or '(none)'}; give a name "
                           f"ending in one of {', '.join(MESH_FORMATS)}")
    try:
        for _, flag, kind, path in declared:
            if path is not None:
                outputs.add(path, flag, f"{args.command}{_EXAMPLE_SUFFIX[kind]}")
    except BaseException:
        outputs.discard()
        raise
    return outputs


def _cmd_cwt(args) -> int:
    inp = _prepare(args)
    ts = _scales(args.scales)
    used = pipeline.spectrum_for(inp.mesh, t_min=float(ts.min()), k=args.k, laplacian=args.laplacian,
                                 cache=_cache_arg(args), eigen_free=_eigen_free(args), dtype=_dtype(args))
    res = cwt(used, inp.mesh.vertices, ts, order=args.order, **_accuracy(args))
    _save_npz(args.outputs.temporary(args.out), coefficients=inp.to_input(res.coefficients, axis=1),
              scales=res.scales, residual=inp.to_input(res.residual), bound=res.bound, truncation_bound=res.bound,
              eigenpairs=np.array(used.k))
    print(f"CWT of the coordinates at {ts.size} scale{'s' * (ts.size != 1)} ({used.describe()}) -> {args.out}")
    return 0


def _cmd_dwt(args) -> int:
    inp = _prepare(args)
    dec = pipeline.decompose(inp.mesh, _scales(args.scales), k=args.k, laplacian=args.laplacian,
                             cache=_cache_arg(args), eigen_free=_eigen_free(args), dtype=_dtype(args),
                             **_accuracy(args))
    res = dec.dwt
    _save_npz(args.outputs.temporary(args.out), details=inp.to_input(res.details, axis=1),
              residual=inp.to_input(res.residual), scales=res.scales, bound=res.bound, truncation_bound=res.bound,
              eigenpairs=np.array(dec.spectrum.k))
    bands = f"{len(res)} band" + ("s" if len(res) != 1 else "")
    print(f"DWT of the coordinates into {bands} ({dec.spectrum.describe()}) -> {args.out}")
    return 0


def _cmd_features(args) -> int:
    inp = _prepare(args)
    found = pipeline.keypoints(inp.mesh, _scales(args.scales), k=args.k, threshold=args.threshold,
                               top=args.top, laplacian=args.laplacian, cache=_cache_arg(args),
                               eigen_free=_eigen_free(args), dtype=_dtype(args), **_accuracy(args))
    feats = found.features
    print(f"{len(feats)} features on {args.file} ({found.spectrum.describe()}, scales "
          f"{np.array2string(feats.scales, precision=3)})")
    if args.out:
        on_input = feats if inp.index_map is None else replace(feats, vertex=inp.index_map[feats.vertex])
        on_input.to_csv(args.outputs.temporary(args.out), overwrite=True)
        print(f"wrote {args.out}")
    if args.screenshot:
        _features_screenshot(inp.mesh, feats, args, f"{len(feats)} MHW keypoints")
    return 0


def _filter_options(args) -> dict:
    """The one filter asked for (--smooth, --enhance, --exaggerate or --gains), checked against the bands."""
    kw = {name: getattr(args, name) for name in ("smooth", "enhance", "exaggerate", "gains")
          if getattr(args, name) is not None}
    if not kw:
        raise MhwError("choose a filter: --smooth A, --enhance A, --exaggerate BAND:FACTOR or --gains G1,G2,...")
    bands = len(args.scales) if args.scales is not None else processing.filter_scales().size
    where = (f"--scales {','.join(f'{t:g}' for t in args.scales)}" if args.scales
             else "the default --scales 5,10,20,40")
    if "exaggerate" in kw and kw["exaggerate"][0] >= bands:
        raise MhwError(f"--exaggerate {kw['exaggerate'][0]}:...: there are {bands} bands ({where}), "
                       f"numbered 0 (finest) to {bands - 1}")
    if "gains" in kw:
        if len(kw["gains"]) != bands:
            raise MhwError(f"--gains gives {len(kw['gains'])} gains for {bands} bands ({where}); "
                           "give one per band")
        kw["gains"] = _scales(kw["gains"])
    return kw


def _cmd_filter(args) -> int:
    kw = _filter_options(args)
    inp = _prepare(args)
    shaped = pipeline.filter_shape(inp.mesh, _scales(args.scales), k=args.k, laplacian=args.laplacian,
                                   cache=_cache_arg(args), eigen_free=_eigen_free(args), dtype=_dtype(args),
                                   **_accuracy(args), **kw)
    out = shaped.filtered
    if inp.index_map is not None:  # the file's vertex numbering; removed vertices stay where they were
        v = np.array(inp.source.vertices)
        v[inp.index_map] = out.vertices
        out = Mesh(v, inp.index_map[out.faces])
    save_mesh(args.outputs.temporary(args.output), out, overwrite=True)
    print(f"filtered {args.file} ({shaped.spectrum.describe()}) -> {args.output}")
    return 0


def _cmd_view(args) -> int:
    inp = _prepare(args)
    opts = dict(k=args.k or min(viewer.DEFAULT_K, inp.mesh.n_vertices), t=args.t, mode=args.mode,
                kernel=args.kernel, laplacian=args.laplacian, cache=_cache_arg(args),
                vertex_numbers=inp.index_map, **_camera(args), **_accuracy(args))
    if args.screenshot:
        v = viewer.Viewer(inp.mesh, off_screen=True, **opts)
        v.screenshot(args.outputs.temporary(args.screenshot), overwrite=True)
        v.plotter.close()
        print(f"wrote {args.screenshot}")
        return 0
    viewer.view(inp.mesh, **opts)
    return 0


def _cmd_cache(args) -> int:
    store = SpectralCache(args.cache_dir) if args.cache_dir else SpectralCache()
    if args.action == "info":
        info = store.info()
        print(f"spectral cache: {info.directory}")
        cap = "no cap" if info.cap == float("inf") else f"{info.cap / 1e6:.1f} MB"
        share = f" ({100 * info.bytes / info.cap:.0f} % of the cap)" if 0 < info.cap < float("inf") else ""
        how = "" if info.cap_source == "MHW_CACHE_MAX" else "; MHW_CACHE_MAX sets it: 500MB, 0 keeps nothing, none"
        print(f"{info.files} eigenbases, {info.bytes / 1e6:.1f} MB{share}; cap {cap} ({info.cap_source}{how})")
        if info.bytes > info.cap:  # the cap is kept when the cache is written, not when it is read
            print("over the cap: the least recently used eigenbases are removed when the next one is stored; "
                  "`mhw cache clear` empties it now")
        for e in info.entries:
            print(f"  {e.key[:16]}…  n={e.n:<8d} k={e.k:<5d} {e.dtype:<8s} {e.bytes / 1e6:8.1f} MB")
    else:
        n = store.clear()
        print(f"removed {n} files from {store.directory}")
    return 0


def _cmd_demo(args) -> int:
    """Spectrum of a generated unit sphere against the analytic l(l+1)."""
    mesh = shapes.icosphere(args.subdivisions)
    print(f"unit sphere: {mesh!r}")
    t0 = time.perf_counter()
    basis = spectrum(mesh, 49, cache=_cache_arg(args))
    dt = time.perf_counter() - t0
    lam = basis.physical_values
    print(f"49 Laplace–Beltrami eigenpairs in {dt:.2f} s ({basis.meta.get('cache', 'computed')})")
    print(" l   multiplicity   analytic l(l+1)   mhw mean λ   relative error")
    start = 0
    for ell in range(7):
        mult = 2 * ell + 1
        block = lam[start : start + mult]
        exact = ell * (ell + 1)
        err = abs(block.mean() - exact) / exact if exact else abs(block.mean())
        print(f"{ell:2d}   {mult:12d}   {exact:15d}   {block.mean():10.4f}   {err:14.2e}")
        start += mult
    gram = basis.vectors.T @ (basis.mass[:, None] * basis.vectors)
    print(f"M-orthonormality error: {np.abs(gram - np.eye(basis.k)).max():.1e}")

    torus = shapes.torus(2.0, 1.0, 96, 48)
    tb = spectrum(torus, 300, cache=_cache_arg(args))
    with accuracy_warnings_ignored():  # the demo compares against the exact values itself
        h = mean_curvature(tb, torus, 1.0).values
    v = torus.vertices
    cos_v = np.hypot(v[:, 0], v[:, 1]) - 2.0
    exact = (2.0 + 2 * cos_v) / (2 * (2.0 + cos_v))
    print(f"torus (R=2, r=1): mean curvature from the MHW at t=1 vs analytic H: "
          f"correlation {np.corrcoef(h, exact)[0, 1]:.4f}, max error {np.abs(h - exact).max():.3f}")
    with accuracy_warnings_ignored():
        res = dwt(tb, v, [10.0, 40.0, 160.0])
    err = np.abs(idwt(res) - v).max() / np.abs(v).max()
    print(f"DWT into 3 bands and back: relative error {err:.1e}")
    box = shapes.box(n=15)
    feats = pipeline.keypoints(box, k=100, cache=_cache_arg(args)).features
    print(f"box: {len(feats)} MHW keypoints, the strongest at "
          f"{np.array2string(feats.position[0], precision=3)}")
    if args.screenshot:
        _features_screenshot(box, feats, args, f"{len(feats)} keypoints on a box")
    return 0


def _operator_options(s) -> None:
    s.add_argument("--laplacian", default="cotan", choices=LAPLACIANS,
                   help="Laplace-Beltrami operator (robust: non-manifold meshes, point clouds)")
    s.add_argument("--clean", action="store_true",
                   help="remove unused vertices, degenerate and duplicate faces first; results "
                        "are mapped back to the file's vertices")


def _cache_options(s) -> None:
    s.add_argument("--no-cache", action="store_true", help="do not use the spectral cache")
    s.add_argument("--cache-dir", help="cache folder (default: MHW_CACHE_DIR or the user cache)")


def _analysis_options(s, scales_help: str = "comma-separated scales t (normalized units)") -> None:
    """The options every analysis command shares: the file, the operator, the scales, K, the cache."""
    s.add_argument("file")
    _operator_options(s)
    s.add_argument("--scales", type=_scales_type, help=scales_help)
    s.add_argument("-k", type=_positive_int, default=None,
                   help="how many eigenpairs of the spectrum (at most one per vertex; default: enough for "
                        "the smallest scale)")
    _accuracy_option(s)
    route = s.add_mutually_exclusive_group()
    route.add_argument("--eigen-free", dest="eigen_free", action="store_const", const=True, default=None,
                       help="no pairs: Chebyshev polynomials of the operator (large meshes); by "
                            "default chosen when the pairs would not fit in memory or take long")
    route.add_argument("--eigenbasis", dest="eigen_free", action="store_const", const=False,
                       help="always compute the pairs of the spectrum")
    s.add_argument("--float32", action="store_true",
                   help="keep the eigenvectors in float32 (half the memory; results stay float64)")
    _cache_options(s)


def _accuracy_option(s) -> None:
    s.add_argument("--accuracy", type=_accuracy_type, default=None, metavar="EPS",
                   help="the relative accuracy every result meets (a proven bound; default 1e-3)")


def _camera_options(s) -> None:
    s.add_argument("--up", type=_axis_type, default=None,
                   help="the axis that points up on screen: x, y, z, -z, ... (default: y, or z when "
                        "--front is along y)")
    s.add_argument("--front", type=_axis_type, default=None,
                   help="the axis that faces the viewer, not along --up (default: the side across --up "
                        "that shows the most of the shape)")


def _force_option(s) -> None:
    s.add_argument("--force", action="store_true",
                   help="replace output files that exist (an input file is never replaced)")


def _filter_choice(s) -> None:
    g = s.add_argument_group("filters (choose one)").add_mutually_exclusive_group()
    g.add_argument("--smooth", type=_positive, metavar="A", help="low-pass of strength A > 0 (1: strong)")
    g.add_argument("--enhance", type=_positive, metavar="A", help="boost fine bands by up to 1+A (A > 0)")
    g.add_argument("--exaggerate", type=_exaggerate_type, metavar="BAND:FACTOR",
                   help="scale one band (0: the finest) by FACTOR")
    g.add_argument("--gains", type=_gains_type, metavar="G1,G2,...", help="comma-separated gain per band")


def _mesh_commands(sub) -> None:
    s = sub.add_parser("info", help="mesh facts and diagnosis")
    s.add_argument("file")
    s.set_defaults(func=_cmd_info)

    s = sub.add_parser("eigen", help="compute the pairs of the spectrum (fills the spectral cache)")
    s.add_argument("file")
    s.add_argument("-k", type=_positive_int, default=None,
                   help=f"how many eigenpairs (default {DEFAULT_EIGEN_K}, or every vertex's on a smaller mesh)")
    _operator_options(s)
    s.add_argument("--float32", action="store_true", help="store vectors in float32")
    _cache_options(s)
    s.add_argument("-o", "--out", help="also write values and vectors to this .npz")
    _force_option(s)
    s.set_defaults(func=_cmd_eigen)

    s = sub.add_parser("cache", help="inspect or clear the spectral cache")
    s.add_argument("action", choices=("info", "clear"))
    s.add_argument("--cache-dir", help="cache folder (default: MHW_CACHE_DIR or the user cache)")
    s.set_defaults(func=_cmd_cache)


def _analysis_commands(sub) -> None:
    s = sub.add_parser("cwt", help="continuous MHW transform of the coordinates (.npz)")
    _analysis_options(s)
    s.add_argument("--order", type=_positive, default=1, help="wavelet order p > 0 (2: biharmonic)")
    s.add_argument("-o", "--out", default="cwt.npz", help="the .npz to write (default cwt.npz)")
    _force_option(s)
    s.set_defaults(func=_cmd_cwt)

    s = sub.add_parser("dwt", help="discrete MHW transform of the coordinates (.npz)")
    _analysis_options(s, "t_1,...,t_J (default 10,40,160,640)")
    s.add_argument("-o", "--out", default="dwt.npz", help="the .npz to write (default dwt.npz)")
    _force_option(s)
    s.set_defaults(func=_cmd_dwt)

    s = sub.add_parser("features", help="multi-scale MHW keypoints")
    _analysis_options(s)
    s.add_argument("--threshold", type=_threshold_type, default="mean",
                   help="'mean' (the paper's) or a number")
    s.add_argument("--top", type=_positive_int, help="keep the strongest N")
    s.add_argument("-o", "--out", help="write the features as CSV")
    s.add_argument("--screenshot", help="write a PNG of the mesh with its keypoints")
    _camera_options(s)
    _force_option(s)
    s.set_defaults(func=_cmd_features)

    s = sub.add_parser("filter", help="filter the geometry band by band")
    _analysis_options(s, "t_1,...,t_J (default 5,10,20,40: detail bands that keep the shape's size)")
    _filter_choice(s)
    s.add_argument("-o", "--output", required=True, help="the filtered mesh file")
    _force_option(s)
    s.set_defaults(func=_cmd_filter)


def _cmd_batch(args) -> int:
    params = dict(k=args.k, scales=_scales(args.scales), laplacian=args.laplacian, clean=args.clean,
                  order=args.order, top=args.top, threshold=args.threshold,
                  smooth=args.smooth, enhance=args.enhance, gains=_scales(args.gains),
                  dtype="float32" if args.float32 else "float64", cache=_cache_arg(args))
    if args.accuracy is not None:
        params["accuracy"] = args.accuracy
    if args.exaggerate is not None:
        params["exaggerate"] = args.exaggerate
    report = collection.run(args.task, args.inputs, args.out, scheduler=args.scheduler, workers=args.workers,
                   memory_limit=args.memory_limit, retries=args.retries, retry_failed=args.retry_failed,
                   progress=not args.no_progress, force=args.force, **params)
    print(report.summary())
    print(f"manifest: {report.manifest}")
    return 0 if report.ok else 1


def _batch_commands(sub) -> None:
    s = sub.add_parser("batch", help="one task over many meshes, on Dask (local workers or a cluster)",
                       description="Run a task over many meshes (files, folders, globs or .txt lists of "
                                   "paths) on a Dask LocalCluster, or on a cluster with --scheduler. "
                                   "Results go to OUT/results.zarr and OUT/manifest.parquet; a rerun "
                                   "skips what is complete.")
    s.add_argument("task", choices=collection.TASKS)
    s.add_argument("inputs", nargs="+", help="mesh files, folders, globs, or text files listing paths")
    s.add_argument("-o", "--out", required=True, help="the output folder")
    _operator_options(s)
    s.add_argument("--scales", type=_scales_type, help="comma-separated scales t (normalized units)")
    s.add_argument("-k", type=_positive_int, default=None,
                   help="how many eigenpairs of the spectrum (default: as the single-mesh command)")
    _cache_options(s)
    s.add_argument("--order", type=_positive, default=1, help="cwt: wavelet order p > 0")
    s.add_argument("--threshold", type=_threshold_type, default="mean", help="features: 'mean' or a number")
    s.add_argument("--top", type=_positive_int, help="features: keep the strongest N")
    _filter_choice(s)
    s.add_argument("--float32", action="store_true", help="eigen: store vectors in float32")
    _accuracy_option(s)
    d = s.add_argument_group("Dask")
    d.add_argument("--workers", type=_positive_int, help="local worker processes (default: the cores)")
    d.add_argument("--memory-limit", type=_memory_type,
                   help="per local worker, e.g. 4GB (default: the memory shared out)")
    d.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler (tcp://host:8786)")
    d.add_argument("--retries", type=_count, default=2, help="tries again for a task whose worker died")
    d.add_argument("--retry-failed", action="store_true", help="also run the meshes that failed before")
    s.add_argument("--force", action="store_true",
                   help="replace the results of another task or other parameters in the output folder")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_batch)


def _interactive_commands(sub) -> None:
    s = sub.add_parser(
        "view", help="the interactive viewer",
        description="The interactive viewer: a kernel, a transform or the keypoints on the mesh. In the "
                    "window: drag the t slider; k cycles the kernel, m what is shown; a click or p moves "
                    "the kernel's centre; u and f (or the buttons) turn up and front; q quits.")
    s.add_argument("file")
    _operator_options(s)
    _camera_options(s)
    s.add_argument("-k", type=_positive_int, default=None,
                   help=f"how many eigenpairs of the spectrum are computed (default {viewer.DEFAULT_K}; at most "
                        "one per vertex): more pairs show finer scales at once, fewer start faster")
    s.add_argument("-t", type=_positive, default=20.0,
                   help="the scale t > 0 shown first (normalized units: mean vertex area 1; the slider offers "
                        "the paper's 10 to 640; default 20)")
    s.add_argument("--mode", default="kernel", choices=viewer.MODES,
                   help="what is shown first: kernel, the kernel at the centre vertex; cwt, the magnitude of "
                        "the transform of the coordinates; curvature, the mean curvature at t; keypoints, the "
                        "multi-scale keypoints (default kernel; m cycles)")
    s.add_argument("--kernel", default="mexican_hat", choices=tuple(viewer.KERNELS),
                   help="the kernel shown first (default mexican_hat; k cycles)")
    _accuracy_option(s)
    s.add_argument("--screenshot", help="render off-screen to this PNG instead of opening a window")
    _force_option(s)
    _cache_options(s)
    s.set_defaults(func=_cmd_view)

    s = sub.add_parser("demo", help="the demo on generated shapes (no input needed)")
    s.add_argument("--subdivisions", type=_subdivisions, default=4, help="of the icosphere (default 4)")
    s.add_argument("--no-cache", action="store_true", help="do not use the spectral cache")
    s.add_argument("--screenshot", help="also write a PNG of the box's keypoints")
    _camera_options(s)
    _force_option(s)
    s.set_defaults(func=_cmd_demo)


def build_parser() -> argparse.ArgumentParser:
    """The ``mhw`` command line: one sub-command per task (``mhw --help`` lists them)."""
    p = _Parser(prog="mhw", description="Mexican hat wavelets on manifolds.")
    p.add_argument("-v", "--verbose", action="store_true", help="log what mhw does")
    p.add_argument("--version", action="version", version=f"mhw {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    _mesh_commands(sub)
    _analysis_commands(sub)
    _batch_commands(sub)
    _interactive_commands(sub)
    return p


def _check_args(args) -> None:
    """What one flag's type cannot check alone: flags against each other, the batch's folder."""
    if args.command == "filter":
        _filter_options(args)
    if args.command == "cwt" and args.scales is None:
        raise MhwError("cwt needs --scales, e.g. --scales 10,20,40")
    up, front = getattr(args, "up", None), getattr(args, "front", None)
    if up is not None and front is not None and up.lstrip("+-") == front.lstrip("+-"):
        raise MhwError(f"--front {front} is along --up {up}; the front must be another axis "
                       "(e.g. --up z --front -y)")
    if args.command == "batch":  # its folder, workers and memory: mhw.batch.collection.validate_batch
        if args.task == "filter" and all(getattr(args, n) is None for n in ("smooth", "enhance", "exaggerate",
                                                                             "gains")):
            raise MhwError("the filter task needs a filter: --smooth A, --enhance A, --exaggerate BAND:FACTOR "
                           "or --gains G1,G2,...")
        if args.task == "filter":
            _filter_options(args)  # --exaggerate's band and the number of --gains, against the bands
        if args.task in ("cwt", "signatures") and args.scales is None:
            raise MhwError(f"the {args.task} task needs --scales, e.g. --scales 10,20,40")


def main(argv: list[str] | None = None) -> int:
    """Run the command line; every expected failure is one line ``mhw: error: ...`` and status 2."""
    parser = build_parser()
    as_program = argv is None
    argv = _join_option_values(list(sys.argv[1:] if argv is None else argv), parser)
    try:
        args, extra = parser.parse_known_args(argv)
    except SystemExit as exc:  # --help, --version, or a bad argument (its one line is printed)
        return exc.code if isinstance(exc.code, int) else 2
    if extra:  # the sub-command's help lists what it takes (argparse would point at mhw --help)
        print(f"mhw: error: unrecognized arguments: {' '.join(extra)} (see mhw {args.command} --help)",
              file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    _stop.sweep(os.getcwd())  # what a command killed outright here left (mhw._stop)
    try:
        with _stop.handled():  # SIGINT, SIGTERM, SIGHUP alike; a second one ends it at once
            return _run_command(args)
    finally:
        if as_program:  # the work is done: a Ctrl-C from now on (exit of Dask's threads) ends quietly
            signal.signal(signal.SIGINT, signal.SIG_DFL)


def _run_command(args) -> int:
    """Run the parsed command: its status, 2 with one line for an expected failure, 128 + the
    signal when stopped (mhw._stop)."""
    outputs = None
    try:
        # remedies spelled as flags; a long solve's estimate and progress on stderr
        with warnings.catch_warnings(), surface("cli"), budget.progress_lines():
            warnings.showwarning = _show_warning
            _check_args(args)
            args.outputs = outputs = _declare_outputs(args)
            status = args.func(args)
            if status == 0:
                outputs.commit()
            return status
    except BrokenPipeError:  # `mhw info FILE | head`: the reader has what it wanted; end quietly
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no error at exit's flush
        return 141
    except (MhwError, ValueError, OSError) as exc:
        text = _cli_message(exc)
        if outputs is not None:
            text = outputs.user_text(text)
        print(f"mhw: error: {' '.join(text.split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print(f"mhw: {_stop.describe(exc)}", file=sys.stderr)
        return _stop.exit_status(exc)
    finally:
        if outputs is not None:
            outputs.discard()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
