"""The paper's Table 2 on our meshes: eigen-decomposition and wavelet-transform times.

    python benchmarks/bench_table2.py [--meshes ...] [--k 300]

K = 300 as in the paper. For each mesh, measured side by side in this run:
scipy's eigsh(S, K, M, sigma) with default settings, mhw.spectrum (no cache)
and their ratio; then a DWT of the coordinates with the paper's number of levels,
and a CWT at the same scales. The paper's numbers (2012 hardware) are printed
for reference only: ratios, not absolute times, are comparable.
"""

from __future__ import annotations

import argparse
import time
import warnings

import scipy.sparse as sp
import scipy.sparse.linalg as sla

import mhw

ROWS = [  # our mesh, levels, the paper's row it stands in for: (name, V, eigen s, WT s)
    ("nefertiti.obj", 5, ("Armadillo", 50000, 139.93, 1.09)),
    ("rocker-arm.obj", 5, ("Rocker", 10044, 30.16, 0.12)),
    ("homer.obj", 3, ("Woman", 9971, 28.36, 0.11)),
    ("cheburashka.obj", 4, ("Lion", 23889, 64.38, 0.29)),
    ("fandisk.obj", 4, ("Fish", 24975, 67.59, 0.34)),
]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--k", type=int, default=300)
    p.add_argument("--meshes", nargs="+", default=[r[0] for r in ROWS])
    args = p.parse_args()
    # K pairs stay K pairs, as measured before mhw.Spectrum could grow: method="auto" adds what
    # they leave out eigen-free instead of growing the spectrum (mhw.Spectrum.growth_pays)
    data = mhw.data.data_dir()
    print(f"{'mesh':<16}{'V':>7}{'J':>3}{'scipy s':>9}{'mhw s':>8}{'ratio':>7}{'DWT ms':>8}{'CWT ms':>8}"
          f"   paper: {'data':<10}{'V':>7}{'eigen':>8}{'WT':>6}")
    for name, levels, paper in ROWS:
        if name not in args.meshes:
            continue
        mesh = mhw.load_mesh(data / name)
        op = mhw.laplace_beltrami(mesh)
        t = time.perf_counter()
        sla.eigsh(op.stiffness.tocsc(), args.k, sp.diags(op.mass).tocsc(), sigma=-1e-8)
        t_scipy = time.perf_counter() - t
        t = time.perf_counter()
        basis = mhw.spectrum(op, args.k, cache=False, extend=False)
        t_mhw = time.perf_counter() - t
        scales = mhw.wavelets.geometric_scales(10.0, 4.0, levels)
        with warnings.catch_warnings():  # times only
            warnings.simplefilter("ignore", mhw.MhwWarning)
            t = time.perf_counter()
            mhw.dwt(basis, mesh.vertices, scales)
            t_dwt = time.perf_counter() - t
            t = time.perf_counter()
            mhw.cwt(basis, mesh.vertices, scales)
            t_cwt = time.perf_counter() - t
        pn, pv, pe, pw = paper
        print(f"{name:<16}{mesh.n_vertices:>7}{levels:>3}{t_scipy:>9.2f}{t_mhw:>8.2f}"
              f"{t_scipy / t_mhw:>7.2f}{t_dwt * 1e3:>8.1f}{t_cwt * 1e3:>8.1f}   paper: {pn:<10}{pv:>7}"
              f"{pe:>8.2f}{pw:>6.2f}")


if __name__ == "__main__":
    main()
