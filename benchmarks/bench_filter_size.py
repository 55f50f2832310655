"""Do the global filters (Fig. 10) change detail or size? The best-fit scale of the filtered shape.

For the rocker arm (K from the pipeline's rule at the smallest scale) this prints, for the
gains of mhw 0.1 (the coarsest band boosted too) and for today's (the coarsest band and the
residual at gain 1), on the decomposition scales 10 … 640 and on the filter scales 5 … 40,
the mass-weighted least-squares factor s in  v' − v̄' ≈ s (v − v̄): 1 means the size is kept.
Run: python benchmarks/bench_filter_size.py [--mesh rocker-arm] [--amount 1]
"""

from __future__ import annotations

import argparse

import numpy as np

import mhw
from mhw.apps.processing import enhance_gains, filter_scales, smooth_gains


def best_fit_scale(a, b, w):
    ac, bc = a - np.average(a, 0, w), b - np.average(b, 0, w)
    return float((w[:, None] * ac * bc).sum() / (w[:, None] * ac * ac).sum())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh", default="rocker-arm")
    ap.add_argument("--amount", type=float, default=1.0)
    args = ap.parse_args()
    # K pairs stay K pairs, as measured before mhw.Spectrum could grow: method="auto" adds what
    # they leave out eigen-free instead of growing the spectrum (mhw.Spectrum.growth_pays)
    mesh = mhw.data.load(args.mesh)
    j = np.arange(4)
    old = {"enhance": 1 + args.amount * (1 - j / 4), "smooth": np.clip(1 - args.amount * (1 - j / 4), 0, None)}
    new = {"enhance": enhance_gains(4, args.amount), "smooth": smooth_gains(4, args.amount)}
    for label, scales in (("10 … 640", mhw.wavelets.geometric_scales()), ("5 … 40", filter_scales())):
        basis = mhw.apps.pipeline.spectrum_for(mesh, t_min=float(scales.min()))
        basis.extends = False  # K as the pipeline chose it
        res = mhw.dwt(basis, mesh.vertices, scales)
        for gains_name, gains in (("mhw 0.1", old), ("today", new)):
            sizes = {k: best_fit_scale(mesh.vertices, mhw.idwt(res, g), basis.mass) for k, g in gains.items()}
            print(f"scales {label:9s} gains of {gains_name:7s}: enhanced {sizes['enhance']:.3f}, "
                  f"smoothed {sizes['smooth']:.3f}  (K = {basis.k})")


if __name__ == "__main__":
    main()
