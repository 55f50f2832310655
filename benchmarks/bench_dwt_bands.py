"""Why mhw.dwt forms its bands as differences of smoothed signals, not band kernel by band kernel.

    python benchmarks/bench_dwt_bands.py [--mesh spot.obj] [--k 300]

The band W(·, t_j) of Eq. 22 is the kernel h_{t_{j−1}} − h_{t_j} (mhw.wavelets.dwt_band). mhw.dwt
applies it as h_{t_{j−1}} * f − h_{t_j} * f from one set of smoothed signals, so that
idwt (the sum of the bands and the residual) returns f to round-off. Applied band by band
through mhw.apply_kernel, each band is within its own (tighter) bound, but their sum is
not f. Printed: both reconstruction errors (relative, M-norm of the non-constant part),
the methods used, and per band the difference between the two and both bounds.
"""

from __future__ import annotations

import argparse

import numpy as np

import mhw


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--mesh", default="spot.obj")
    p.add_argument("--k", type=int, default=300)
    args = p.parse_args()
    # K pairs stay K pairs, as measured before mhw.Spectrum could grow: method="auto" adds what
    # they leave out eigen-free instead of growing the spectrum (mhw.Spectrum.growth_pays)
    mesh = mhw.load_mesh(mhw.data.data_dir() / args.mesh)
    basis = mhw.spectrum(mesh, args.k, cache=False, extend=False)
    ts = np.array([1.0, 4.0, 16.0, 64.0])
    f = mesh.vertices
    res = mhw.dwt(basis, f, ts)
    bands = mhw.apply_kernel(basis, f, mhw.wavelets.dwt_band(np.r_[0.0, ts[:-1]], ts))
    residual = mhw.apply_kernel(basis, f, mhw.heat(ts[-1:]))
    m = basis.mass[:, None]

    def norm(x):
        return np.sqrt((m * x * x).sum(axis=0)).max()

    size = norm(f - (m * f).sum(axis=0) / m.sum())
    print(f"{args.mesh}, K={args.k}, scales {ts.tolist()}")
    print(f"idwt of mhw.dwt (differences):        relative error {norm(mhw.idwt(res) - f) / size:.1e} "
          f"(methods {res.method})")
    print(f"sum of the bands applied one by one:  relative error "
          f"{norm(bands.values.sum(axis=0) + residual.values[0] - f) / size:.1e} (methods {bands.method})")
    for j in range(ts.size):
        print(f"band {j}: |difference| {norm(bands.values[j] - res.details[j]):.2e}, bounds "
              f"{np.max(bands.bound[j]):.2e} (band kernel) and {np.max(res.bound[j]):.2e} (differences)")


if __name__ == "__main__":
    main()
