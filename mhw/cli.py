"""The ``mhw`` command line (also ``python -m mhw``)."""

from __future__ import annotations

import argparse
import logging
import sys
import time
import warnings
from dataclasses import dataclass, replace

import numpy as np

import mhw
from mhw.errors import MhwError, MhwWarning

__all__ = ["main"]


#: Remedies the library names in Python, and what a command-line user types instead.
_CLI_REMEDIES = (
    ("mhw.clean_mesh(mesh)", "--clean"),
    ("method='robust'", "--method robust"),
    ('method="robust"', "--method robust"),
    ("pass k=...", "pass -k N"),
    ("mhw.required_k gives K for a t and a tolerance", "-k N sets K"),
)


def _cli_message(exc: Exception) -> str:
    text = str(exc)
    for python, cli in _CLI_REMEDIES:
        text = text.replace(python, cli)
    return text


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning on the command line: one line, no Python source, command-line remedies."""
    kind = "warning" if issubclass(category, MhwWarning) else category.__name__
    print(f"mhw: {kind}: {_cli_message(message)}", file=sys.stderr)


@dataclass
class _Input:
    """The mesh a command works on, and the way back to the vertices of the file it came from."""

    mesh: mhw.Mesh  # what the operator is built on (cleaned with --clean)
    source: mhw.Mesh  # as read from the file
    index_map: np.ndarray | None = None  # clean vertex i is input vertex index_map[i]

    def to_input(self, values, axis: int = 0) -> np.ndarray:
        """Per-vertex values (along ``axis``) on the file's vertices; NaN where --clean removed one."""
        if self.index_map is None:
            return np.asarray(values)
        return mhw.to_input_vertices(np.asarray(values, dtype=np.float64), self.index_map,
                                     self.source.n_vertices, axis=axis)


def _prepare(args) -> _Input:
    """Read the file; with --clean repair it and say what was removed."""
    source = mhw.load_mesh(args.file)
    if not getattr(args, "clean", False):
        return _Input(source, source)
    clean, index_map = mhw.clean_mesh(source)
    dv, df = source.n_vertices - clean.n_vertices, source.n_faces - clean.n_faces
    if dv or df:
        print(f"--clean: removed {dv} vertices and {df} faces (unused vertices, degenerate and "
              "duplicate faces); results are given on the file's vertices, NaN where one was removed")
    else:
        print("--clean: nothing to remove")
    return _Input(clean, source, index_map)


def _cmd_info(args) -> int:
    mesh = mhw.load_mesh(args.file)
    print(f"{args.file}: {mesh!r}")
    print(mhw.diagnose(mesh))
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    print(f"bounding box: {np.array2string(lo, precision=4)} .. {np.array2string(hi, precision=4)}")
    return 0


def _cmd_eigen(args) -> int:
    inp = _prepare(args)
    t0 = time.perf_counter()
    basis = mhw.eigenbasis(inp.mesh, args.k, method=args.method, cache=_cache_arg(args),
                           dtype=np.float32 if args.float32 else np.float64)
    dt = time.perf_counter() - t0
    where = basis.meta.get("cache", "computed")
    print(f"{basis.k} eigenpairs of {args.file} in {dt:.2f} s ({where})")
    print(f"λ (normalized, mean vertex area 1): {np.array2string(basis.values[:min(10, basis.k)], precision=5)}"
          f"{' ...' if basis.k > 10 else ''}")
    print(f"area unit (mean vertex area): {basis.area_unit:.6g}")
    if args.out:
        _save_npz(args.out, values=basis.values, vectors=inp.to_input(basis.vectors),
                  mass=inp.to_input(basis.mass), area_unit=np.array(basis.area_unit))
        print(f"wrote {args.out}")
    return 0


def _eigen_free(args):
    """--eigen-free (True), --eigenbasis (False) or neither (None: chosen from the estimate)."""
    return getattr(args, "eigen_free", None)


def _cache_arg(args):
    return False if getattr(args, "no_cache", False) else (getattr(args, "cache_dir", None) or True)


def _save_npz(path, **arrays) -> None:
    from mhw._files import atomic_path

    with atomic_path(path, overwrite=True) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)


def _scales(text: str | None):
    if text is None:
        return None
    try:
        return np.array([float(x) for x in text.split(",") if x.strip()])
    except ValueError:
        raise ValueError(f"--scales takes comma-separated numbers, got {text!r}") from None


def _features_screenshot(mesh, feats, path, title: str) -> None:
    from mhw import plot

    p = plot.features(mesh, feats, off_screen=True, title=title)
    plot.screenshot(p, path)
    p.close()
    print(f"wrote {path}")


def _cmd_cwt(args) -> int:
    inp = _prepare(args)
    ts = _scales(args.scales)
    if ts is None:
        raise ValueError("cwt needs --scales, e.g. --scales 10,20,40")
    basis = mhw.pipeline.basis_for(inp.mesh, t_min=float(ts.min()), k=args.k, method=args.method,
                                   cache=_cache_arg(args), eigen_free=_eigen_free(args))
    res = mhw.cwt(basis, inp.mesh.vertices, ts, order=args.order)
    _save_npz(args.out, coefficients=inp.to_input(res.coefficients, axis=1), scales=res.scales,
              residual=inp.to_input(res.residual), bound=res.bound, truncation_bound=res.bound,
              eigenpairs=np.array(mhw.pipeline.pairs_used(basis)))
    print(f"CWT of the coordinates at {ts.size} scales ({mhw.pipeline.describe(basis)}) -> {args.out}")
    return 0


def _cmd_dwt(args) -> int:
    inp = _prepare(args)
    dec = mhw.decompose(inp.mesh, _scales(args.scales), k=args.k, method=args.method,
                        cache=_cache_arg(args), eigen_free=_eigen_free(args))
    res, basis = dec.dwt, dec.basis
    _save_npz(args.out, details=inp.to_input(res.details, axis=1), residual=inp.to_input(res.residual),
              scales=res.scales, bound=res.bound, truncation_bound=res.bound,
              eigenpairs=np.array(mhw.pipeline.pairs_used(basis)))
    print(f"DWT of the coordinates into {len(res)} bands ({mhw.pipeline.describe(basis)}) -> {args.out}")
    return 0


def _cmd_features(args) -> int:
    inp = _prepare(args)
    threshold = "mean" if args.threshold == "mean" else float(args.threshold)
    found = mhw.keypoints(inp.mesh, _scales(args.scales), k=args.k, threshold=threshold,
                          top=args.top, method=args.method, cache=_cache_arg(args),
                          eigen_free=_eigen_free(args))
    feats, basis = found.features, found.basis
    print(f"{len(feats)} features on {args.file} ({mhw.pipeline.describe(basis)}, scales "
          f"{np.array2string(feats.scales, precision=3)})")
    if args.out:
        on_input = feats if inp.index_map is None else replace(feats, vertex=inp.index_map[feats.vertex])
        on_input.to_csv(args.out)
        print(f"wrote {args.out}")
    if args.screenshot:
        _features_screenshot(inp.mesh, feats, args.screenshot, f"{len(feats)} MHW keypoints")
    return 0


def _cmd_filter(args) -> int:
    from pathlib import Path

    src, dst = Path(args.file).resolve(), Path(args.output).resolve()
    if src == dst and not args.force:
        raise ValueError(f"{args.output} is the input file; pass --force to overwrite it")
    if dst.exists() and not (args.force or args.overwrite):
        raise ValueError(f"{args.output} exists; pass --overwrite to replace it")
    kw = {}
    if args.smooth is not None:
        kw["smooth"] = args.smooth
    if args.enhance is not None:
        kw["enhance"] = args.enhance
    if args.exaggerate is not None:
        band, factor = args.exaggerate.split(":") if ":" in args.exaggerate else (args.exaggerate, 2)
        try:
            kw["exaggerate"] = (int(band), float(factor))
        except ValueError:
            raise ValueError(f"--exaggerate takes BAND:FACTOR, e.g. 1:3, got {args.exaggerate!r}") from None
    if args.gains is not None:
        kw["gains"] = _scales(args.gains)
    if not kw:
        raise ValueError("choose a filter: --smooth A, --enhance A, --exaggerate BAND:FACTOR or --gains")
    inp = _prepare(args)
    shaped = mhw.filter_shape(inp.mesh, _scales(args.scales), k=args.k, method=args.method,
                              cache=_cache_arg(args), eigen_free=_eigen_free(args), **kw)
    out, basis = shaped.filtered, shaped.basis
    if inp.index_map is not None:  # the file's vertex numbering; removed vertices stay where they were
        v = np.array(inp.source.vertices)
        v[inp.index_map] = out.vertices
        out = mhw.Mesh(v, inp.index_map[out.faces])
    mhw.save_mesh(args.output, out)
    print(f"filtered {args.file} ({mhw.pipeline.describe(basis)}) -> {args.output}")
    return 0


def _cmd_view(args) -> int:
    inp = _prepare(args)
    opts = dict(k=args.k, t=args.t, mode=args.mode, method=args.method, up=args.up,
                front=args.front, cache=_cache_arg(args))
    if args.screenshot:
        v = mhw.viewer.Viewer(inp.mesh, off_screen=True, **opts)
        v.screenshot(args.screenshot)
        v.plotter.close()
        print(f"wrote {args.screenshot}")
        return 0
    mhw.view(inp.mesh, **opts)
    return 0


def _cmd_cache(args) -> int:
    store = mhw.SpectralCache(args.cache_dir) if args.cache_dir else mhw.SpectralCache()
    if args.action == "info":
        info = store.info()
        print(f"spectral cache: {info.directory}")
        print(f"{info.files} eigenbases, {info.bytes / 1e6:.1f} MB")
        for e in info.entries:
            print(f"  {e.key[:16]}…  n={e.n:<8d} k={e.k:<5d} {e.dtype:<8s} {e.bytes / 1e6:8.1f} MB")
    else:
        n = store.clear()
        print(f"removed {n} files from {store.directory}")
    return 0


def _cmd_demo(args) -> int:
    """Spectrum of a generated unit sphere against the analytic l(l+1)."""
    mesh = mhw.shapes.icosphere(args.subdivisions)
    print(f"unit sphere: {mesh!r}")
    t0 = time.perf_counter()
    basis = mhw.eigenbasis(mesh, 49, cache=_cache_arg(args))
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

    torus = mhw.shapes.torus(2.0, 1.0, 96, 48)
    tb = mhw.eigenbasis(torus, 300, cache=_cache_arg(args))
    h = mhw.mean_curvature(tb, torus, 1.0, warn_tol=None)
    v = torus.vertices
    cos_v = np.hypot(v[:, 0], v[:, 1]) - 2.0
    exact = (2.0 + 2 * cos_v) / (2 * (2.0 + cos_v))
    print(f"torus (R=2, r=1): mean curvature from the MHW at t=1 vs analytic H: "
          f"correlation {np.corrcoef(h, exact)[0, 1]:.4f}, max error {np.abs(h - exact).max():.3f}")
    res = mhw.dwt(tb, v, [10.0, 40.0, 160.0], warn_tol=None)
    err = np.abs(mhw.idwt(res) - v).max() / np.abs(v).max()
    print(f"DWT into 3 bands and back: relative error {err:.1e}")
    box = mhw.shapes.box(n=15)
    feats = mhw.keypoints(box, k=100, cache=_cache_arg(args)).features
    print(f"box: {len(feats)} MHW keypoints, the strongest at "
          f"{np.array2string(feats.position[0], precision=3)}")
    if args.screenshot:
        _features_screenshot(box, feats, args.screenshot, f"{len(feats)} keypoints on a box")
    return 0


def _operator_options(s) -> None:
    s.add_argument("--method", default="cotan", choices=mhw.operator.METHODS,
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
    s.add_argument("--scales", help=scales_help)
    s.add_argument("-k", type=int, default=None, help="eigenpairs (default: enough for the smallest scale)")
    route = s.add_mutually_exclusive_group()
    route.add_argument("--eigen-free", dest="eigen_free", action="store_const", const=True, default=None,
                       help="no eigenbasis: Chebyshev polynomials of the operator (large meshes); by "
                            "default chosen when the eigenbasis would not fit in memory or take long")
    route.add_argument("--eigenbasis", dest="eigen_free", action="store_const", const=False,
                       help="always compute the eigenbasis")
    _cache_options(s)


def _mesh_commands(sub) -> None:
    s = sub.add_parser("info", help="mesh facts and diagnosis")
    s.add_argument("file")
    s.set_defaults(func=_cmd_info)

    s = sub.add_parser("eigen", help="compute the eigenbasis (fills the spectral cache)")
    s.add_argument("file")
    s.add_argument("-k", type=int, default=100, help="number of eigenpairs (default 100)")
    _operator_options(s)
    s.add_argument("--float32", action="store_true", help="store vectors in float32")
    _cache_options(s)
    s.add_argument("-o", "--out", help="also write values and vectors to this .npz")
    s.set_defaults(func=_cmd_eigen)

    s = sub.add_parser("cache", help="inspect or clear the spectral cache")
    s.add_argument("action", choices=("info", "clear"))
    s.add_argument("--cache-dir", help="cache folder (default: MHW_CACHE_DIR or the user cache)")
    s.set_defaults(func=_cmd_cache)


def _analysis_commands(sub) -> None:
    s = sub.add_parser("cwt", help="continuous MHW transform of the coordinates (.npz)")
    _analysis_options(s)
    s.add_argument("--order", type=float, default=1, help="wavelet order p (2: biharmonic)")
    s.add_argument("-o", "--out", default="cwt.npz")
    s.set_defaults(func=_cmd_cwt)

    s = sub.add_parser("dwt", help="discrete MHW transform of the coordinates (.npz)")
    _analysis_options(s, "t_1,...,t_J (default 10,40,160,640)")
    s.add_argument("-o", "--out", default="dwt.npz")
    s.set_defaults(func=_cmd_dwt)

    s = sub.add_parser("features", help="multi-scale MHW keypoints")
    _analysis_options(s)
    s.add_argument("--threshold", default="mean", help="'mean' (the paper's) or a number")
    s.add_argument("--top", type=int, help="keep the strongest N")
    s.add_argument("--out", help="write the features as CSV")
    s.add_argument("--screenshot", help="write a PNG of the mesh with its keypoints")
    s.set_defaults(func=_cmd_features)

    s = sub.add_parser("filter", help="filter the geometry band by band")
    _analysis_options(s, "t_1,...,t_J (default 5,10,20,40: detail bands that keep the shape's size)")
    g = s.add_argument_group("filters (choose one)")
    g.add_argument("--smooth", type=float, metavar="A", help="low-pass of strength A (1: strong)")
    g.add_argument("--enhance", type=float, metavar="A", help="boost fine bands by up to 1+A")
    g.add_argument("--exaggerate", metavar="BAND:FACTOR", help="scale one band")
    g.add_argument("--gains", help="comma-separated gain per band")
    s.add_argument("-o", "--output", required=True, help="the filtered mesh file")
    s.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    s.add_argument("--force", action="store_true", help="allow writing over the input file")
    s.set_defaults(func=_cmd_filter)


def _cmd_batch(args) -> int:
    from mhw.collection import batch

    params = dict(k=args.k, scales=_scales(args.scales), method=args.method, clean=args.clean,
                  order=args.order, top=args.top,
                  threshold="mean" if args.threshold == "mean" else float(args.threshold),
                  smooth=args.smooth, enhance=args.enhance, gains=_scales(args.gains),
                  dtype="float32" if args.float32 else "float64", cache=_cache_arg(args))
    if args.exaggerate is not None:
        band, factor = args.exaggerate.split(":") if ":" in args.exaggerate else (args.exaggerate, 2)
        params["exaggerate"] = (int(band), float(factor))
    report = batch(args.task, args.inputs, args.out, scheduler=args.scheduler, workers=args.workers,
                   memory_limit=args.memory_limit, retries=args.retries, retry_failed=args.retry_failed,
                   progress=not args.no_progress, **params)
    print(report.summary())
    print(f"manifest: {report.manifest}")
    return 0 if report.ok else 1


def _batch_commands(sub) -> None:
    from mhw.collection import TASKS

    s = sub.add_parser("batch", help="one task over many meshes, on Dask (local workers or a cluster)",
                       description="Run a task over many meshes (files, folders, globs or .txt lists of "
                                   "paths) on a Dask LocalCluster, or on a cluster with --scheduler. "
                                   "Results go to OUT/results.zarr and OUT/manifest.parquet; a rerun "
                                   "skips what is complete.")
    s.add_argument("task", choices=TASKS)
    s.add_argument("inputs", nargs="+", help="mesh files, folders, globs, or text files listing paths")
    s.add_argument("-o", "--out", required=True, help="the output folder")
    _operator_options(s)
    s.add_argument("--scales", help="comma-separated scales t (normalized units)")
    s.add_argument("-k", type=int, default=None, help="eigenpairs (default: as the single-mesh command)")
    _cache_options(s)
    s.add_argument("--order", type=float, default=1, help="cwt: wavelet order p")
    s.add_argument("--threshold", default="mean", help="features: 'mean' or a number")
    s.add_argument("--top", type=int, help="features: keep the strongest N")
    g = s.add_argument_group("filter (choose one)")
    g.add_argument("--smooth", type=float, metavar="A")
    g.add_argument("--enhance", type=float, metavar="A")
    g.add_argument("--exaggerate", metavar="BAND:FACTOR")
    g.add_argument("--gains", help="comma-separated gain per band")
    s.add_argument("--float32", action="store_true", help="eigen: store vectors in float32")
    d = s.add_argument_group("Dask")
    d.add_argument("--workers", type=int, help="local worker processes (default: the cores)")
    d.add_argument("--memory-limit", help="per local worker, e.g. 4GB (default: the memory shared out)")
    d.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler (tcp://host:8786)")
    d.add_argument("--retries", type=int, default=2, help="tries again for a task whose worker died")
    d.add_argument("--retry-failed", action="store_true", help="also run the meshes that failed before")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_batch)


def _interactive_commands(sub) -> None:
    s = sub.add_parser("view", help="the interactive viewer")
    s.add_argument("file")
    _operator_options(s)
    s.add_argument("--up", default="y", help="the axis that points up on screen: x, y, z, -z, ... (default y)")
    s.add_argument("--front", default="+z", help="the axis that faces the viewer (default +z)")
    s.add_argument("-k", type=int, default=300)
    s.add_argument("-t", type=float, default=20.0)
    s.add_argument("--mode", default="kernel", choices=("kernel", "cwt", "curvature", "keypoints"))
    s.add_argument("--screenshot", help="render off-screen to this PNG instead of opening a window")
    _cache_options(s)
    s.set_defaults(func=_cmd_view)

    s = sub.add_parser("demo", help="the demo on generated shapes (no input needed)")
    s.add_argument("--subdivisions", type=int, default=4)
    s.add_argument("--no-cache", action="store_true", help="do not use the spectral cache")
    s.add_argument("--screenshot", help="also write a PNG of the box's keypoints")
    s.set_defaults(func=_cmd_demo)


def build_parser() -> argparse.ArgumentParser:
    """The ``mhw`` command line: one sub-command per task (``mhw --help`` lists them)."""
    p = argparse.ArgumentParser(prog="mhw", description="Mexican hat wavelets on manifolds.")
    p.add_argument("-v", "--verbose", action="store_true", help="log what mhw does")
    p.add_argument("--version", action="version", version=f"mhw {mhw.__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    _mesh_commands(sub)
    _analysis_commands(sub)
    _batch_commands(sub)
    _interactive_commands(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            return args.func(args)
    except (MhwError, ValueError, OSError) as exc:
        print(f"mhw: error: {_cli_message(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mhw: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
