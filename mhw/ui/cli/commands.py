"""The commands that are not tasks: info, cache, view and demo."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from mhw.apps import pipeline
from mhw.apps.curvature import mean_curvature
from mhw.errors import accuracy_warnings_ignored
from mhw.mesh import shapes
from mhw.mesh.io import load_mesh
from mhw.mesh.repair import diagnose
from mhw.spectral.cache import SpectralCache
from mhw.spectral.harmonics import spectrum
from mhw.ui import viewer
from mhw.ui.cli.options import (
    add_params,
    cache_options,
    camera_options,
    force_option,
    operator_options,
    positive,
    positive_int,
    subdivisions,
)
from mhw.ui.cli.tasks import camera, features_screenshot, prepare
from mhw.wavelets.transforms import dwt, idwt

if TYPE_CHECKING:
    import argparse

__all__ = ["mesh_commands", "interactive_commands"]


def _cache_arg(args: argparse.Namespace) -> bool | str:
    return False if getattr(args, "no_cache", False) else (getattr(args, "cache_dir", None) or True)


def _cmd_info(args: argparse.Namespace) -> int:
    mesh = load_mesh(args.file)
    print(f"{args.file}: {mesh!r}")
    print(diagnose(mesh))
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    print(f"bounding box: {np.array2string(lo, precision=4)} .. {np.array2string(hi, precision=4)}")
    return 0


def _cmd_cache(args: argparse.Namespace) -> int:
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


def _cmd_view(args: argparse.Namespace) -> int:
    inp = prepare(args)
    opts = dict(k=args.k or min(pipeline.DEFAULT_K, inp.mesh.n_vertices), t=args.t, mode=args.mode,
                kernel=args.kernel, laplacian=args.laplacian, cache=_cache_arg(args),
                vertex_numbers=inp.index_map, accuracy=args.accuracy, **camera(args))
    if args.screenshot:
        v = viewer.Viewer(inp.mesh, off_screen=True, **opts)
        v.screenshot(args.outputs.temporary(args.screenshot), overwrite=True)
        v.plotter.close()
        print(f"wrote {args.screenshot}")
        return 0
    viewer.view(inp.mesh, **opts)
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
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
        features_screenshot(box, feats, args, f"{len(feats)} keypoints on a box")
    return 0


def mesh_commands(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("info", help="mesh facts and diagnosis")
    s.add_argument("file")
    s.set_defaults(func=_cmd_info)

    s = sub.add_parser("cache", help="inspect or clear the spectral cache")
    s.add_argument("action", choices=("info", "clear"))
    s.add_argument("--cache-dir", help="cache folder (default: MHW_CACHE_DIR or the user cache)")
    s.set_defaults(func=_cmd_cache)


def interactive_commands(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser(
        "view", help="the interactive viewer",
        description="The interactive viewer: a kernel, a transform or the keypoints on the mesh. In the "
                    "window: drag the t slider; k cycles the kernel, m what is shown; a click or p moves "
                    "the kernel's centre; u and f (or the buttons) turn up and front; q quits.")
    s.add_argument("file")
    operator_options(s)
    camera_options(s)
    s.add_argument("-k", type=positive_int, default=None,
                   help=f"how many eigenpairs of the spectrum are computed (default {pipeline.DEFAULT_K}; at most "
                        "one per vertex): more pairs show finer scales at once, fewer start faster")
    s.add_argument("-t", type=positive, default=20.0,
                   help="the scale t > 0 shown first (normalized units: mean vertex area 1; the slider offers "
                        "the paper's 10 to 640; default 20)")
    s.add_argument("--mode", default="kernel", choices=viewer.MODES,
                   help="what is shown first: kernel, the kernel at the centre vertex; cwt, the magnitude of "
                        "the transform of the coordinates; curvature, the mean curvature at t; keypoints, the "
                        "multi-scale keypoints (default kernel; m cycles)")
    s.add_argument("--kernel", default="mexican_hat", choices=tuple(viewer.KERNELS),
                   help="the kernel shown first (default mexican_hat; k cycles)")
    add_params(s, ("accuracy",))
    s.add_argument("--screenshot", help="render off-screen to this PNG instead of opening a window")
    force_option(s)
    cache_options(s)
    s.set_defaults(func=_cmd_view)

    s = sub.add_parser("demo", help="the demo on generated shapes (no input needed)")
    s.add_argument("--subdivisions", type=subdivisions, default=4, help="of the icosphere (default 4)")
    s.add_argument("--no-cache", action="store_true", help="do not use the spectral cache")
    s.add_argument("--screenshot", help="also write a PNG of the box's keypoints")
    camera_options(s)
    force_option(s)
    s.set_defaults(func=_cmd_demo)
