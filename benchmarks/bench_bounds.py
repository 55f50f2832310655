"""Is every reported bound true, and how tight? The grid of the accuracy audit.

For spot, rocker-arm and fandisk, K = 50, 100, 200, 300 (computed independently, as a user
gets them), t = 0.01 … 640, the heat kernel, the Mexican hat and the biharmonic wavelet, and
f = the coordinates, the coordinates translated, a random signal: the default result
(method="auto") and the spectral one against the complete basis (dense LAPACK, every pair).
Prints, per mesh and method, how often bound ≥ error (it must be always), the median and the
range of bound / error, and that a translation changes neither. Run:
python benchmarks/bench_bounds.py [--meshes spot,rocker-arm,fandisk]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import mhw

KERNELS = {"heat": mhw.heat, "mexican_hat": mhw.mexican_hat, "biharmonic": mhw.biharmonic}
TIMES = (0.01, 0.1, 1.0, 10.0, 100.0, 640.0)


def mnorm(mass, x):
    return np.sqrt(np.sum(mass[:, None] * x * x, axis=0)) if x.ndim == 2 else np.atleast_1d(np.sqrt(mass @ x**2))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default="spot,rocker-arm,fandisk")
    ap.add_argument("--ks", default="50,100,200,300")
    args = ap.parse_args()
    # K pairs stay K pairs, as measured before mhw.Spectrum could grow: method="auto" adds what
    # they leave out eigen-free instead of growing the spectrum (mhw.Spectrum.growth_pays)
    print(f"{'mesh':<11} {'method':<9} {'ratios':>6} {'bound>=err':>10} {'median':>8} {'min':>7} {'max':>9} "
          f"{'translation: max change of error, of bound':>44}")
    print("(ratios: bound / error per result and channel; bound>=err: results whose bound holds in every "
          "channel, of all results)")
    for name in args.meshes.split(","):
        mesh = mhw.data.load(name)
        t0 = time.perf_counter()
        full = mhw.spectrum(mesh, mesh.n_vertices, extend=False)
        rng = np.random.default_rng(0)
        shift = np.array([10.0, -3.0, 5.0]) * np.abs(mesh.vertices).max()
        signals = {"coordinates": mesh.vertices, "translated": mesh.vertices + shift,
                   "random": rng.normal(size=mesh.n_vertices)}
        refs = {}
        for kname, make in KERNELS.items():
            for s, f in signals.items():
                refs[kname, s] = mhw.apply_kernel(full, f, make(TIMES), method="spectral").values
        print(f"# {name}: complete basis of {mesh.n_vertices} pairs in {time.perf_counter() - t0:.0f} s")
        for method in ("auto", "spectral"):
            ratios, held, worst_e, worst_b = [], 0, 0.0, 0.0
            for k in map(int, args.ks.split(",")):
                basis = mhw.spectrum(mesh, k, cache=False, extend=False)
                for kname, make in KERNELS.items():
                    out = {}
                    for s, f in signals.items():
                        with warnings.catch_warnings():  # the bounds are what is measured
                            warnings.simplefilter("ignore", mhw.MhwWarning)
                            res = mhw.apply_kernel(basis, f, make(TIMES), method=method)
                        for i in range(len(TIMES)):
                            err = mnorm(full.mass, res.values[i] - refs[kname, s][i])
                            bound = np.atleast_1d(res.bound[i])
                            held += int((bound >= err).all())
                            ratios += list(bound / np.maximum(err, 1e-300))
                            out[s, i] = (err, bound)
                    for i in range(len(TIMES)):
                        (e0, b0), (e1, b1) = out["coordinates", i], out["translated", i]
                        scale = np.maximum(b0, 1e-300)
                        worst_e = max(worst_e, float((np.abs(e1 - e0) / scale).max()))
                        worst_b = max(worst_b, float((np.abs(b1 - b0) / scale).max()))
            r = np.array(ratios)
            total = len(args.ks.split(",")) * len(KERNELS) * 3 * len(TIMES)
            print(f"{name:<11} {method:<9} {len(r):>6} {held:>4}/{total:<5} "
                  f"{np.median(r):8.2f} {r.min():7.2f} {r.max():9.2e} "
                  f"{worst_e:>20.1e} {worst_b:>12.1e}  (relative to the bound)")


if __name__ == "__main__":
    main()
