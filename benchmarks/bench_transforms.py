"""CWT and DWT of the coordinates against the two-GEMM floor, measured side by side.

    python benchmarks/bench_transforms.py [--mesh nefertiti.obj] [--k 300]

With a cached basis a multi-scale transform is two dense products, Φᵀ(M f) and
Φ·(g(λ) ⊙ f̂) for all T scales at once. Printed: the time of those two products
alone (the floor), of mhw.cwt and mhw.dwt, and the ratios, for T = 5 and T = 50
(median of 7 runs each), and the paper's Table 2 WT column for comparison.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from pathlib import Path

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
    data = Path(os.environ.get("MHW_DATA_DIR", Path(__file__).resolve().parents[2] / "shared" / "meshes"))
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
        t_cwt = median_time(lambda s=scales: mhw.cwt(basis, f, s, warn_tol=None))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mhw.MhwWarning)  # t = 20 is below the basis' reach
            t_cwt_checked = median_time(lambda s=scales: mhw.cwt(basis, f, s))
        t_dwt = median_time(lambda s=scales: mhw.dwt(basis, f, s, warn_tol=None))
        print(f"T={t_count:>3}: two GEMMs {t_floor * 1e3:7.1f} ms | cwt {t_cwt * 1e3:7.1f} ms "
              f"({t_cwt / t_floor:4.2f}x) | cwt with truncation warning {t_cwt_checked * 1e3:7.1f} ms "
              f"({t_cwt_checked / t_floor:4.2f}x) | dwt {t_dwt * 1e3:7.1f} ms ({t_dwt / t_floor:4.2f}x)")
    print("paper, Table 2: 1.09 s for a 5-level WT at V = 50,000, K = 300 (2012 hardware)")


if __name__ == "__main__":
    main()
