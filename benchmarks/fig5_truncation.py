"""The paper's Fig. 5 as data: accuracy of ψ_t(x, x) on the 400-point circle
against the percentage of eigenfunctions used, for several t.

    python benchmarks/fig5_truncation.py [--out data/fig5_truncation.csv]

The reference is the complete basis (all 400 pairs). Printed: the relative
max-error of the diagonal for each t (rows) and percentage (columns); small t
(high frequencies) needs more eigenfunctions, as the paper says.
"""

from __future__ import annotations

import argparse

import mhw
from mhw._files import atomic_write_text

SCALES = (1.0, 4.0, 16.0, 64.0, 256.0)
PERCENT = (5, 10, 20, 30, 40, 50, 60, 70, 80, 90, 100)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", help="write the table as CSV here")
    args = p.parse_args()
    circle = mhw.shapes.circle(400)
    full = mhw.spectrum(circle, 400, cache=False)
    curves = mhw.wavelets.truncation_curve(full, mhw.mexican_hat(list(SCALES)), [q / 100 for q in PERCENT])
    print("relative error of ψ_t(x, x), 400-point circle (normalized units)")
    print("t \\ %    " + " ".join(f"{q:>8d}" for q in PERCENT))
    for t, row in zip(SCALES, curves, strict=True):
        print(f"{t:<8g} " + " ".join(f"{e:8.1e}" for e in row))
    if args.out:
        lines = ["t," + ",".join(f"pct{q}" for q in PERCENT)]
        lines += [f"{t:g}," + ",".join(f"{e:.6e}" for e in row) for t, row in zip(SCALES, curves, strict=True)]
        atomic_write_text(args.out, "\n".join(lines) + "\n")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
