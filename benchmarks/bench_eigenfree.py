"""Eigen-free heat and Mexican hat at small t (Chebyshev, mhw.apply_kernel on mhw.Spectrum(op)) on a large mesh.

    python benchmarks/bench_eigenfree.py [--mesh nefertiti.obj]

For small t a truncated basis is inaccurate (Fig. 5) and needs the whole eigen-solve
first. Printed per t: the polynomial degree, the time of mhw.apply_kernel(spectrum, f, kernel)
on the coordinates, with the eigen-free spectrum mhw.Spectrum(operator) (K = 0), its M-norm
error bound relative to ‖f‖_M, and, side by side, the time of the K = 300 eigen-solve it
avoids together with that basis' own truncation bound at the same t (relative to sup|g|·‖f‖_M).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import mhw


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--mesh", default="nefertiti.obj")
    args = p.parse_args()
    data = mhw.data.data_dir()
    mesh = mhw.load_mesh(data / args.mesh)
    op = mhw.laplace_beltrami(mesh)
    free = mhw.Spectrum(op)  # K = 0: the eigen-free spectrum of the same operator
    f = mesh.vertices
    fnorm = float(np.sqrt(np.sum(op.mass[:, None] * f * f, axis=0)).max())
    t = time.perf_counter()
    basis = mhw.spectrum(op, 300, cache=False)
    t_eig = time.perf_counter() - t
    print(f"{args.mesh}: n={mesh.n_vertices}; the K=300 eigen-solve takes {t_eig:.2f} s")
    print(f"{'kernel':<14}{'t':>6}{'degree':>8}{'time s':>9}{'bound/|f|':>11}   basis K=300: bound/|f|")
    for name, make in (("heat", mhw.heat), ("mexican_hat", mhw.mexican_hat)):
        for tt in (0.5, 2.0, 8.0):
            kernel = make(tt)
            t = time.perf_counter()
            res = mhw.apply_kernel(free, f, kernel, method="chebyshev", accuracy=1e-8)
            dt = time.perf_counter() - t
            peak = float(kernel.sup(0.0))
            trunc = np.max(mhw.wavelets.truncation_bound(basis, kernel, f=f)) / (peak * fnorm)
            rel = res.bound.max() / (peak * fnorm)
            print(f"{name:<14}{tt:>6g}{int(res.degree):>8d}{dt:>9.3f}{rel:>11.1e}   {trunc:.1e}")


if __name__ == "__main__":
    main()
