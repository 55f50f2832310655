"""CWT and DWT of the coordinates against the two-GEMM floor, measured side by side.

    python benchmarks/bench_transforms.py [--mesh nefertiti.obj] [--k 300]

With a cached basis a multi-scale transform is two dense products, Φᵀ(M f) and
Φ·(g(λ) ⊙ f̂) for all T scales at once. Printed: the time of those two products
alone (the floor); of mhw.cwt with method="spectral" (the same products plus the proven
bound: the part of f outside the basis and two sparse products with it); of mhw.cwt and
mhw.dwt by default (method="auto", which adds the rest eigen-free at scales the basis
cannot give to 1e-3), and the ratios, for T = 5 and T = 50 (median of 7 runs each), and
the paper's Table 2 WT column for comparison.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import mhw


def median_time(fn, repeat=7):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--mesh", default="nefertiti.obj")
    p.add_argument("--k", type=int, default=300)
    args = p.parse_args()
    data = mhw.data.data_dir()
    mesh = mhw.load_mesh(data / args.mesh)
    basis = mhw.eigenbasis(mesh, args.k)
    f = np.asarray(mesh.vertices)
    phi = np.asarray(basis.vectors)
    print(f"{args.mesh}: n={mesh.n_vertices}, K={basis.k}")
    for t_count in (5, 50):
        scales = np.geomspace(20.0, 2000.0, t_count)
        g = mhw.mexican_hat(scales)(basis.values)

        def floor(g=g):
            f_hat = phi.T @ (basis.mass[:, None] * f)
            coeff = (g[:, :, None] * f_hat[None]).transpose(1, 0, 2).reshape(basis.k, -1)
            return phi @ coeff

        t_floor = median_time(floor)
        t_spectral = median_time(lambda s=scales: mhw.cwt(basis, f, s, method="spectral", warn_tol=None))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mhw.MhwWarning)
            res = mhw.cwt(basis, f, scales)
            t_cwt = median_time(lambda s=scales: mhw.cwt(basis, f, s))
            t_dwt = median_time(lambda s=scales: mhw.dwt(basis, f, s))
        hybrid = sum(m == "hybrid" for m in res.method)
        print(f"T={t_count:>3}: two GEMMs {t_floor * 1e3:7.1f} ms | cwt spectral with its bound "
              f"{t_spectral * 1e3:7.1f} ms ({t_spectral / t_floor:4.2f}x) | cwt default {t_cwt * 1e3:7.1f} ms "
              f"({t_cwt / t_floor:4.2f}x; {hybrid} of {t_count} scales hybrid) | dwt default "
              f"{t_dwt * 1e3:7.1f} ms ({t_dwt / t_floor:4.2f}x)")
    print("paper, Table 2: 1.09 s for a 5-level WT at V = 50,000, K = 300 (2012 hardware)")


if __name__ == "__main__":
    main()
