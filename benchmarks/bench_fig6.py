"""The paper's Fig. 6: a wavelet transform by convolution (Eq. 19) against the Fourier
method (Eq. 21) as the number of vertices V grows, with 10 % of the eigenfunctions.

    python benchmarks/bench_fig6.py

Shapes: icospheres of 642 to 10,242 vertices. Printed per V: both times, their
ratio, and the largest difference between the two results (they agree to round-off).
"""

from __future__ import annotations

import time
import warnings

import numpy as np

import mhw


def main() -> None:
    print(f"{'V':>7}{'K':>6}{'convolution s':>15}{'Fourier s':>11}{'ratio':>9}{'max rel diff':>14}")
    for s in (3, 4, 5):
        mesh = mhw.shapes.icosphere(s)
        k = mesh.n_vertices // 10
        basis = mhw.spectrum(mesh, k, cache=False)
        kernel = mhw.mexican_hat(20.0)
        f = mesh.vertices
        with warnings.catch_warnings():  # both routes use the 10 % of pairs alone, as the paper's figure
            warnings.simplefilter("ignore", mhw.MhwWarning)
            t = time.perf_counter()
            a = mhw.apply_kernel(basis, f, kernel, method="spatial").values
            t_conv = time.perf_counter() - t
            t = time.perf_counter()
            b = mhw.apply_kernel(basis, f, kernel, method="spectral").values
            t_four = time.perf_counter() - t
        diff = np.abs(a - b).max() / np.abs(b).max()
        print(f"{mesh.n_vertices:>7}{k:>6}{t_conv:>15.3f}{t_four:>11.4f}{t_conv / t_four:>9.0f}{diff:>14.1e}")


if __name__ == "__main__":
    main()
