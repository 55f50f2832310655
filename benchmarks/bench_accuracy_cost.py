"""What accuracy by default costs: the default path (method="auto") against the spectral one.

nefertiti (50K vertices), K = 300, t = 0.5 (Mexican hat and heat, the coordinates): the
spectral path is two matrix products and is far off at this t; the default adds what the
basis leaves out eigen-free. Both are timed side by side in one run, several times, with
their proven relative bounds. Run: python benchmarks/bench_accuracy_cost.py [--mesh M] [--t T]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import mhw


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh", default="nefertiti")
    ap.add_argument("--k", type=int, default=300)
    ap.add_argument("--t", type=float, default=0.5)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    # K pairs stay K pairs, as measured before mhw.Spectrum could grow: method="auto" adds what
    # they leave out eigen-free instead of growing the spectrum (mhw.Spectrum.growth_pays)
    mesh = mhw.data.load(args.mesh)
    basis = mhw.spectrum(mesh, args.k, extend=False)  # through the cache
    t0 = time.perf_counter()
    basis.solver_floor()  # once per spectrum (orthogonality and backward error)
    print(f"{args.mesh}: n = {mesh.n_vertices}, K = {basis.k}; solver floor computed once in "
          f"{time.perf_counter() - t0:.2f} s")
    for name, kernel in (("mexican_hat", mhw.mexican_hat(args.t)), ("heat", mhw.heat(args.t))):
        for method in ("spectral", "auto"):
            times = []
            for _ in range(args.repeat):
                t1 = time.perf_counter()
                with warnings.catch_warnings():  # the bound is printed: no warning quoting it
                    warnings.simplefilter("ignore", mhw.MhwWarning)
                    res = mhw.apply_kernel(basis, mesh.vertices, kernel, method=method)
                times.append(time.perf_counter() - t1)
            print(f"{name:12s} t = {args.t:g} {method:8s}: median {np.median(times):.3f} s "
                  f"(runs {', '.join(f'{x:.3f}' for x in times)}), method {res.method[0]}, degree "
                  f"{int(np.atleast_1d(res.degree)[0])}, proven relative bound "
                  f"{np.max(res.relative_bound):.2e}")
    t1 = time.perf_counter()
    h = mhw.mean_curvature(basis, mesh, args.t).values
    print(f"mean_curvature(basis, mesh, {args.t:g}) with the defaults: {time.perf_counter() - t1:.3f} s "
          f"(median |H| {np.median(np.abs(h)):.4g})")


if __name__ == "__main__":
    main()
