"""CWT and DWT of the coordinates against the two-GEMM floor, measured side by side.

    python benchmarks/bench_transforms.py [--mesh nefertiti.obj] [--k 300] [--scales 10 640]

With cached pairs a multi-scale transform is two dense products, Φᵀ(M f) and
Φ·(g(λ) ⊙ f̂) for all T scales at once. Printed, for T = 5 and T = 50 scales log-spaced over
``--scales`` (the paper's 10…640 by default; median of 7 runs each):

- the time of those two products alone (the floor);
- mhw.cwt with method="spectral": the same products plus the proven bound (the part of f
  outside the pairs and two sparse products with it), and its ratio to the floor;
- mhw.cwt and mhw.dwt by default (method="auto": the cheapest way to 1e-3 per scale, adding
  the rest eigen-free where the pairs cannot give it, or taking more pairs where that costs less
  than the eigen-free rest would over mhw.spectral.harmonics.GROW_CALLS calls): the first call
  and the repeated call, the scales that took the hybrid, the largest polynomial degree, and
  how many pairs the routes used (Spectrum.extended_k; the spectrum's own K never changes);
- the paper's Table 2 WT column for comparison.

The default call's floor: its eigen-free part runs one Chebyshev recurrence to the largest
degree any scale needs, one sparse product of the operator with the n × 3 coordinates per
degree; that time is printed too ("recurrence floor": the degree × one product). And the other
way to the accuracy, growing the pairs: how many the finest scales need (an exact inertia count,
``mhw.wavelets.required_k``) and what the two GEMMs cost with that many (random arrays of that
size, T = 50).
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
    p.add_argument("--scales", type=float, nargs=2, default=(10.0, 640.0), metavar=("FIRST", "LAST"))
    args = p.parse_args()
    data = mhw.data.data_dir()
    mesh = mhw.load_mesh(data / args.mesh)
    f = np.asarray(mesh.vertices)
    print(f"{args.mesh}: n={mesh.n_vertices}, K={args.k} (cached), scales {args.scales[0]:g}…{args.scales[1]:g}")
    a = mhw.spectrum(mesh, 0).operator.symmetric().tocsr()
    y = np.ascontiguousarray(f)
    t_product = median_time(lambda: a @ y, 21)
    for t_count in (5, 50):
        basis = mhw.spectrum(mesh, args.k)  # a fresh spectrum of the cached pairs for each T
        phi = np.asarray(basis.vectors)
        scales = np.geomspace(args.scales[0], args.scales[1], t_count)
        g = mhw.mexican_hat(scales)(basis.values)

        def floor(g=g, phi=phi, basis=basis):
            f_hat = phi.T @ (basis.mass[:, None] * f)
            coeff = (g[:, :, None] * f_hat[None]).transpose(1, 0, 2).reshape(basis.k, -1)
            return phi @ coeff

        t_floor = median_time(floor)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mhw.MhwWarning)
            t_spectral = median_time(lambda s=scales, b=basis: mhw.cwt(b, f, s, method="spectral"))
            start = time.perf_counter()
            res = mhw.apply_kernel(basis, f, mhw.mexican_hat(scales))
            t_first = time.perf_counter() - start
            t_cwt = median_time(lambda s=scales, b=basis: mhw.cwt(b, f, s))
            t_dwt = median_time(lambda s=scales, b=basis: mhw.dwt(b, f, s))
        hybrid = sum(m == "hybrid" for m in res.method)
        degree = int(np.max(res.degree)) if hybrid else 0
        grew = f"used K={basis.extended_k}" if basis.extended_k > args.k else "used no more pairs"
        print(f"T={t_count:>3}: two GEMMs {t_floor * 1e3:7.1f} ms | cwt spectral with its bound "
              f"{t_spectral * 1e3:7.1f} ms ({t_spectral / t_floor:4.2f}x) | cwt default first call "
              f"{t_first:6.2f} s, repeated {t_cwt:6.2f} s ({t_cwt / t_floor:5.1f}x; {hybrid} of {t_count} "
              f"scales hybrid, degree ≤ {degree}, recurrence floor {degree * t_product:5.2f} s; spectrum {grew}) "
              f"| dwt default {t_dwt:6.2f} s ({t_dwt / t_floor:5.1f}x)")
    print(f"one sparse product A·f (n × 3): {t_product * 1e3:.2f} ms")
    free = mhw.spectrum(mesh, 0)
    need = {t: mhw.wavelets.required_k(free, t, 1e-3, order=1) for t in (args.scales[0], 2 * args.scales[0],
                                                                          4 * args.scales[0])}
    print("pairs the MHW needs for a tail below 1e-3 of its peak: "
          + ", ".join(f"K={k:,} at t={t:g}" for t, k in need.items()))
    k = need[args.scales[0]]
    rng = np.random.default_rng(0)
    phi, coeff = np.asfortranarray(rng.normal(size=(mesh.n_vertices, k))), rng.normal(size=(k, 50 * 3))
    t_big = median_time(lambda: (phi.T @ f, phi @ coeff), 3)
    print(f"two GEMMs with K={k:,} pairs, T = 50: {t_big:.2f} s")
    print("paper, Table 2: 1.09 s for a 5-level WT at V = 50,000, K = 300 (2012 hardware)")


if __name__ == "__main__":
    main()
