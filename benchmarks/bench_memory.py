"""Peak memory of an eigenbasis on a large mesh, float32 against float64 vectors.

    python benchmarks/bench_memory.py [--dtype float32] [--k 300]

The mesh is the cleaned Stanford bunny after one midpoint subdivision (about
139,000 vertices). Each dtype runs in a fresh process; printed: vertices, K,
time, the solver, and the peak resident memory (ru_maxrss) of that process and
of its largest slicing worker; "total" adds one such worker per worker process
to the main one, an upper bound (forked workers share the main process's pages).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

import mhw

CHILD = """
import os, resource, sys, time
import numpy as np
import igl
import mhw
data, k, dtype = sys.argv[1], int(sys.argv[2]), sys.argv[3]
bunny, _ = mhw.clean_mesh(mhw.load_mesh(os.path.join(data, "stanford-bunny.obj")))
v, f = igl.upsample(np.array(bunny.vertices), np.array(bunny.faces), 1)
mesh = mhw.Mesh(v, f)
t = time.perf_counter()
basis = mhw.spectrum(mesh, k, cache=False, dtype=dtype)
dt = time.perf_counter() - t
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 / 1024
child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024 / 1024
workers = basis.meta.get("workers", 1) if child > 0 else 0
print(f"{dtype:8s} n={mesh.n_vertices} k={basis.k} {dt:7.1f} s solver={basis.meta['solver']} "
      f"vectors {basis.vectors.nbytes / 1e6:6.0f} MB  peak RSS {peak:5.2f} GB, "
      f"{workers} worker(s) {child:5.2f} GB each, total at most {peak + workers * child:5.2f} GB")
"""


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--k", type=int, default=300)
    p.add_argument("--dtype", nargs="+", default=["float32", "float64"])
    args = p.parse_args()
    data = str(mhw.data.data_dir())
    for dtype in args.dtype:
        subprocess.run([sys.executable, "-c", CHILD, data, str(args.k), dtype], check=True,
                       env={**os.environ, "MHW_PROGRESS": "0"})


if __name__ == "__main__":
    main()
