"""mhw.spectrum's time against scipy's eigsh, and cache hit against compute, in one run.

    python benchmarks/bench_eigen_cache.py [--mesh nefertiti.obj] [--k 300] [--repeat 1]

Both solvers get the same normalized cotangent operator (S, M). scipy runs with
its default settings: eigsh(S, k, M, sigma=...). Printed: seconds for each
(every run with --repeat, then the medians), the ratio scipy / mhw, the
largest relative eigenvalue difference, the largest backward error of mhw's
pairs, and the cache hit time and its speed-up over the computation (a hit
includes building the operator to find the key).
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

import mhw


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--mesh", default="nefertiti.obj")
    p.add_argument("--k", type=int, default=300)
    p.add_argument("--repeat", type=int, default=1)
    args = p.parse_args()
    data = mhw.data.data_dir()
    mesh = mhw.load_mesh(data / args.mesh)
    op = mhw.laplace_beltrami(mesh)
    k = args.k
    print(f"{args.mesh}: n={mesh.n_vertices}, k={k}")

    rows = []
    for _ in range(args.repeat):
        t = time.perf_counter()
        w_ref = sla.eigsh(op.stiffness.tocsc(), k, sp.diags(op.mass).tocsc(), sigma=-1e-8,
                          return_eigenvectors=True)[0]
        t_scipy = time.perf_counter() - t
        t = time.perf_counter()
        basis = mhw.spectrum(op, k, cache=False)
        t_mhw = time.perf_counter() - t
        rows.append((t_scipy, t_mhw))
        if args.repeat > 1:
            print(f"  run {len(rows)}: scipy {t_scipy:6.2f} s, mhw {t_mhw:5.2f} s, ratio {t_scipy / t_mhw:.2f}")
    t_scipy, t_mhw = np.median(np.array(rows), axis=0)
    w_ref = np.sort(w_ref)
    rel = np.abs(basis.values - w_ref) / np.maximum(np.abs(w_ref), 1e-12 * w_ref.max())
    print(f"scipy eigsh(S, k, M, sigma) : {t_scipy:8.2f} s")
    print(f"mhw.spectrum                : {t_mhw:8.2f} s   ratio scipy/mhw = {t_scipy / t_mhw:.2f}")
    print(f"max relative eigenvalue difference (λ > 0): {rel[w_ref > 1e-10].max():.2e}")
    print(f"max backward error of mhw's pairs: {basis.residuals().max():.2e}")

    with tempfile.TemporaryDirectory() as folder:
        t = time.perf_counter()
        mhw.spectrum(mesh, k, cache=folder)
        t_fill = time.perf_counter() - t
        t = time.perf_counter()
        hit = mhw.spectrum(mesh, k, cache=folder)
        t_hit = time.perf_counter() - t
        assert "cache" in hit.meta
    print(f"compute + store in cache    : {t_fill:8.2f} s")
    print(f"cache hit (operator + load) : {t_hit:8.2f} s   speed-up = {t_fill / t_hit:.1f}x")


if __name__ == "__main__":
    main()
