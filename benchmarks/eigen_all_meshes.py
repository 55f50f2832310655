"""mhw.spectrum on every shared mesh against scipy's eigsh, at k = 100 and 300.

    python benchmarks/eigen_all_meshes.py [--k 100 300]

For each mesh in the shared folder (cleaned first where the operator refuses
the raw mesh) and each k below a third of its vertices: the solver mhw chose,
its time, the largest relative difference of its eigenvalues from those of
scipy's eigsh(S, k, M, sigma) with default settings (λ > 1e-10), the number of
zero eigenvalues of each (one per connected component), and the largest
backward error of mhw's pairs.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

import mhw


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--k", type=int, nargs="+", default=[100, 300])
    args = p.parse_args()
    data = mhw.data.data_dir()
    for path in sorted(data.glob("*.obj")):
        name = path.name
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mhw.MhwWarning)
            mesh = mhw.load_mesh(path)
            try:
                op = mhw.laplace_beltrami(mesh)
            except mhw.MhwError:
                op = mhw.laplace_beltrami(mhw.clean_mesh(mesh)[0])
                name += " (cleaned)"
        for k in args.k:
            if k >= op.n // 3:
                continue
            t = time.perf_counter()
            basis = mhw.spectrum(op, k, cache=False)
            elapsed = time.perf_counter() - t
            ref = np.sort(sla.eigsh(op.stiffness.tocsc(), k, sp.diags(op.mass).tocsc(), sigma=-1e-8)[0])
            nonzero = ref > 1e-10
            rel = np.abs(basis.values - ref)[nonzero] / ref[nonzero]
            print(f"{name:<28} n={op.n:<6} k={k:<4} {basis.meta.get('solver'):<13} {elapsed:6.2f} s   "
                  f"eigenvalues {rel.max() if rel.size else 0.0:.1e}   zeros {int(np.sum(basis.values == 0))}"
                  f"/{int(np.sum(~nonzero))}   backward error {basis.residuals().max():.1e}", flush=True)


if __name__ == "__main__":
    main()
