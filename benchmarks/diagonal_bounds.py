"""The kernel diagonal's bound against the complete basis, on the grid of issue 27.

    python benchmarks/diagonal_bounds.py [--meshes spot fandisk homer rocker-arm] [--ks 50 100 200 300]

For each mesh the complete basis comes from dense LAPACK (kept in ``--dense-dir`` between runs:
minutes for 10,000 vertices). For K pairs (mhw's solver), the heat kernel, the MHW and the
biharmonic MHW, at eight t from Sun et al.'s lower end / 4 to 640, it prints

- ``spectral``: the pairs alone (``method="spectral"``): the median over the vertices of
  bound / true error, the worst such ratio below 1 (a bound that fails; there is none), and the
  relative error (of the largest value);
- ``auto``: the default result's relative error, its relative bound, the pairs it ended with, and
  whether it warned, so that "within accuracy everywhere, or warns" can be read off;
- ``term``: which part of the bound dominates at the median vertex: ``tail`` (what the pairs leave
  out, bounded through :meth:`mhw.Spectrum.tail_weights`) or ``floor`` (the pairs' own errors).

The true error at a vertex is |mhw − dense|; where it is below 10⁻¹³ of the largest value it is the
dense reference's own round-off and such vertices are left out of the ratio.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np
import scipy.linalg as la

import mhw
from mhw.wavelets.diagonal import _diagonal_of_pairs


def dense_basis(name: str, folder: Path):
    path = folder / f"{name}.npz"
    mesh = mhw.data.load(name)
    op = mhw.laplace_beltrami(mesh)
    if path.exists():
        z = np.load(path)
        return mesh, z["w"], z["phi2"]
    t0 = time.perf_counter()
    w, y = la.eigh(op.symmetric().toarray(), overwrite_a=True, check_finite=False)
    phi2 = (y / np.sqrt(op.mass)[:, None]) ** 2
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f".{name}.tmp.npz"
    np.savez(tmp, w=np.maximum(w, 0.0), phi2=phi2)
    tmp.replace(path)
    print(f"  (dense basis of {name}: {time.perf_counter() - t0:.0f} s)", flush=True)
    return mesh, np.maximum(w, 0.0), phi2


def kernels(t: float):
    return {"heat": mhw.heat(t), "MHW": mhw.mexican_hat(t, 1), "biharmonic": mhw.mexican_hat(t, 2)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--meshes", nargs="+", default=["spot", "fandisk", "homer", "rocker-arm"])
    p.add_argument("--ks", nargs="+", type=int, default=[50, 100, 200, 300])
    p.add_argument("--dense-dir", type=Path, default=Path("/tmp/mhw-dense"))
    args = p.parse_args()
    medians, violations, tail_medians = [], 0, []
    print(f"{'mesh':>10} {'K':>4} {'kernel':>10} {'t':>8} {'×Sun':>6} | {'median':>7} {'fails':>5} {'rel err':>8} "
          f"{'term':>5} | {'auto err':>8} {'auto bnd':>8} {'K after':>7} {'warned':>6}")
    for name in args.meshes:
        mesh, w, phi2 = dense_basis(name, args.dense_dir)
        for k in args.ks:
            base = mhw.spectrum(mesh, k)
            sun = 4 * np.log(10) / float(base.values[-1])
            for t in np.geomspace(sun / 4, 640.0, 8):
                for kname, kern in kernels(float(t)).items():
                    exact = phi2 @ kern(w)
                    big = np.abs(exact).max()
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore", mhw.MhwWarning)
                        res = mhw.kernel_diagonal(base, kern, method="spectral")
                    err = np.abs(res.values - exact)
                    keep = err > 1e-13 * big
                    ratio = res.bound[keep] / err[keep]
                    fails = int((res.bound < err - 1e-13 * big).sum())
                    violations += fails
                    med = float(np.median(ratio)) if ratio.size else float("nan")
                    _, _, floor, _, _ = _diagonal_of_pairs(base, kern, tight=True)
                    term = "tail" if np.median(res.bound - floor) > np.median(floor) else "floor"
                    if ratio.size:
                        medians.append(med)
                        if term == "tail":
                            tail_medians.append(med)
                    grown = mhw.spectrum(mesh, k)
                    with warnings.catch_warnings(record=True) as caught:
                        warnings.simplefilter("always")
                        auto = mhw.kernel_diagonal(grown, kern)
                    warned = any(issubclass(c.category, mhw.MhwWarning) for c in caught)
                    a_err = np.abs(auto.values - exact).max() / big
                    print(f"{name:>10} {k:>4} {kname:>10} {t:8.3g} {t / sun:6.2f} | {med:7.2f} {fails:>5} "
                          f"{err.max() / big:8.1e} {term:>5} | {a_err:8.1e} {float(auto.relative_bound):8.1e} "
                          f"{grown.k:>7} {warned!s:>6}", flush=True)
    m, tm = np.array(medians), np.array(tail_medians)
    print(f"\nbounds below the true error: {violations}")
    print(f"median bound/error over the vertices, every case: median {np.median(m):.2f}, "
          f"largest {m.max():.1f}, cases above 10: {(m > 10).sum()} of {m.size}")
    print(f"where the tail dominates the bound: median {np.median(tm):.2f}, largest {tm.max():.1f}, "
          f"cases above 10: {(tm > 10).sum()} of {tm.size}")


if __name__ == "__main__":
    main()
