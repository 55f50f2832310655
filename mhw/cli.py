"""The ``mhw`` command line (also ``python -m mhw``)."""

from __future__ import annotations

import argparse
import logging
import sys
import time

import numpy as np

import mhw
from mhw.errors import MhwError

__all__ = ["main"]


def _load(path: str) -> mhw.Mesh:
    return mhw.load_mesh(path)


def _cmd_info(args) -> int:
    mesh = _load(args.file)
    print(f"{args.file}: {mesh!r}")
    print(mhw.diagnose(mesh))
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    print(f"bounding box: {np.array2string(lo, precision=4)} .. {np.array2string(hi, precision=4)}")
    return 0


def _cmd_eigen(args) -> int:
    mesh = _load(args.file)
    cache = False if args.no_cache else (args.cache_dir or True)
    t0 = time.perf_counter()
    basis = mhw.eigenbasis(mesh, args.k, method=args.method, cache=cache,
                           dtype=np.float32 if args.float32 else np.float64)
    dt = time.perf_counter() - t0
    where = basis.meta.get("cache", "computed")
    print(f"{basis.k} eigenpairs of {args.file} in {dt:.2f} s ({where})")
    print(f"λ (normalized, mean vertex area 1): {np.array2string(basis.values[:min(10, basis.k)], precision=5)}"
          f"{' ...' if basis.k > 10 else ''}")
    print(f"area unit (mean vertex area): {basis.area_unit:.6g}")
    if args.out:
        from mhw._files import atomic_path

        with atomic_path(args.out) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, values=basis.values, vectors=basis.vectors, mass=basis.mass,
                     area_unit=np.array(basis.area_unit))
        print(f"wrote {args.out}")
    return 0


def _cmd_cache(args) -> int:
    store = mhw.SpectralCache(args.cache_dir) if args.cache_dir else mhw.SpectralCache()
    if args.action == "info":
        info = store.info()
        print(f"spectral cache: {info['directory']}")
        print(f"{info['files']} eigenbases, {info['bytes'] / 1e6:.1f} MB")
        for e in info["entries"]:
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
    basis = mhw.eigenbasis(mesh, 49, cache=False if args.no_cache else True)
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
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mhw", description="Mexican hat wavelets on manifolds.")
    p.add_argument("-v", "--verbose", action="store_true", help="log what mhw does")
    p.add_argument("--version", action="version", version=f"mhw {mhw.__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("info", help="mesh facts and diagnosis")
    s.add_argument("file")
    s.set_defaults(func=_cmd_info)

    s = sub.add_parser("eigen", help="compute the eigenbasis (fills the spectral cache)")
    s.add_argument("file")
    s.add_argument("-k", type=int, default=100, help="number of eigenpairs (default 100)")
    s.add_argument("--method", default="cotan", choices=mhw.operator.METHODS)
    s.add_argument("--float32", action="store_true", help="store vectors in float32")
    s.add_argument("--no-cache", action="store_true", help="do not use the spectral cache")
    s.add_argument("--cache-dir", help="cache folder (default: MHW_CACHE_DIR or the user cache)")
    s.add_argument("-o", "--out", help="also write values and vectors to this .npz")
    s.set_defaults(func=_cmd_eigen)

    s = sub.add_parser("cache", help="inspect or clear the spectral cache")
    s.add_argument("action", choices=("info", "clear"))
    s.add_argument("--cache-dir", help="cache folder (default: MHW_CACHE_DIR or the user cache)")
    s.set_defaults(func=_cmd_cache)

    s = sub.add_parser("demo", help="run the demo on a generated sphere")
    s.add_argument("--subdivisions", type=int, default=4)
    s.add_argument("--no-cache", action="store_true")
    s.set_defaults(func=_cmd_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except MhwError as exc:
        print(f"mhw: error: {exc}", file=sys.stderr)
        return 2
    except (ValueError, OSError) as exc:
        print(f"mhw: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mhw: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
