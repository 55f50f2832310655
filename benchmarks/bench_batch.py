"""mhw batch against the loops a user would write, on every mesh of ../shared/meshes, in one run.

    python benchmarks/bench_batch.py [--workers 2] [--k 300] [--without nefertiti.obj stanford-bunny.obj]

The task is ``features`` (multi-scale MHW keypoints with the default settings) on
each mesh. Three ways, each in a fresh process and with a fresh spectral cache
(so that nothing is served from an earlier run):

- (a) a serial loop of the Python API, ``mhw.keypoints(path)``, as a user writes it:
  BLAS on all cores, and the eigen-solver's own worker processes on large meshes;
- (b) the same loop held to one core: one BLAS thread, ``MHW_WORKERS=1``;
- (c) ``mhw batch features FOLDER -o OUT --workers N`` (a LocalCluster, from the
  command line, cluster start-up included);
- (d) the machine's ceiling for per-mesh parallelism: the meshes split by hand into N
  lists balanced by vertex count, N one-core loops at once (no Dask, no start-up).

Printed: the wall time of each, the ratios (a)/(c) and (b)/(c), the sum of the
per-mesh task times the manifest records, and Dask's own cost per mesh, measured
by round-tripping trivial tasks through the same kind of cluster.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mhw

LOOP = """
import json, sys, time, warnings
import mhw
warnings.simplefilter("ignore")
times, failed = {}, []
for path in sys.argv[2:]:
    t = time.perf_counter()
    try:
        mhw.keypoints(path, k=int(sys.argv[1]))
    except mhw.MhwError as exc:
        failed.append(path)
    times[path] = time.perf_counter() - t
print(json.dumps({"times": times, "failed": failed}))
"""

ONE_CORE = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MHW_WORKERS": "1"}


def _timed(cmd, env) -> tuple[float, str]:
    t = time.perf_counter()
    run = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if run.returncode not in (0, 1):
        raise SystemExit(f"{cmd[:4]} failed:\n{run.stderr[-2000:]}")
    return time.perf_counter() - t, run.stdout


def _vertices(path: str) -> int:
    from mhw.batch.inputs import _vertex_estimate

    return _vertex_estimate(Path(path))


def dask_overhead(workers: int, tasks: int = 200) -> float:
    """Seconds per task that Dask itself adds: trivial tasks through a LocalCluster like batch's."""
    from distributed import Client, as_completed

    from mhw.batch.runner import _local_cluster

    with _local_cluster(workers, None, 2) as cluster, Client(cluster) as client:
        client.submit(len, "warm").result()
        t = time.perf_counter()
        futures = [client.submit(dict, status="done", arrays={}, pure=False) for _ in range(tasks)]
        for f in as_completed(futures):
            f.result()
        return (time.perf_counter() - t) * workers / tasks


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--k", type=int, default=300)
    p.add_argument("--without", nargs="*", default=[], help="leave these meshes out")
    args = p.parse_args()
    shared = mhw.data.data_dir()
    with tempfile.TemporaryDirectory() as chosen:
        folder = Path(chosen)
        for x in sorted(shared.glob("*.obj")):
            if x.name not in args.without:
                (folder / x.name).symlink_to(x)
        _compare(args, folder)


def _compare(args, folder: Path) -> None:
    paths = sorted(str(x) for x in folder.glob("*.obj"))
    print(f"{len(paths)} meshes of {mhw.data.data_dir()}" + (f" without {', '.join(args.without)}" if args.without
          else "") + f", task features, K={args.k}, {args.workers} workers")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, extra in (("(b) serial loop, one core", ONE_CORE), ("(a) serial loop, defaults", {})):
            env = {**os.environ, "MHW_PROGRESS": "0", "MHW_CACHE_DIR": str(Path(tmp) / name[:3]), **extra}
            wall, out = _timed([sys.executable, "-c", LOOP, str(args.k), *paths], env)
            got = json.loads(out.strip().splitlines()[-1])
            results[name] = wall
            print(f"{name}: {wall:7.1f} s   ({len(got['failed'])} meshes failed: "
                  f"{', '.join(Path(x).name for x in got['failed']) or 'none'})")
        # (d) the machine's own ceiling: the meshes split by hand into one list per core (balanced
        # by vertex count, largest first), each list a one-core loop, all at once
        lists = [[] for _ in range(args.workers)]
        load = [0] * args.workers
        for path in sorted(paths, key=lambda x: -_vertices(x)):
            i = load.index(min(load))
            lists[i].append(path)
            load[i] += _vertices(path)
        env = {**os.environ, "MHW_PROGRESS": "0", "MHW_CACHE_DIR": str(Path(tmp) / "d"), **ONE_CORE}
        t = time.perf_counter()
        procs = [subprocess.Popen([sys.executable, "-c", LOOP, str(args.k), *chunk], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for chunk in lists]
        for proc in procs:
            proc.wait()
        results["(d) by hand"] = time.perf_counter() - t
        print(f"(d) {args.workers} one-core loops at once, meshes split by hand: {results['(d) by hand']:7.1f} s")
        env = {**os.environ, "MHW_PROGRESS": "0", "MHW_CACHE_DIR": str(Path(tmp) / "c")}
        out_dir = Path(tmp) / "out"
        wall, out = _timed([sys.executable, "-m", "mhw", "batch", "features", str(folder), "-o", str(out_dir),
                            "-k", str(args.k), "--workers", str(args.workers), "--no-progress"], env)
        results["(c) mhw batch"] = wall
        import pandas as pd

        manifest = pd.read_parquet(out_dir / "manifest.parquet")
        done = manifest[manifest.status == "done"]
        n_failed = int((manifest.status == "failed").sum())
        print(f"(c) mhw batch, {args.workers} workers: {wall:7.1f} s   ({n_failed} failed; "
              f"task time summed over meshes {done.seconds.sum():.1f} s, largest "
              f"{done.seconds.max():.1f} s; peak memory of a task {done.peak_memory.max() / 1e9:.2f} GB)")
    c = results["(c) mhw batch"]
    b = results["(b) serial loop, one core"]
    print(f"speed-up over (a): {results['(a) serial loop, defaults'] / c:.2f}x   over (b): {b / c:.2f}x   "
          f"(the split by hand, (d), over (b): {b / results['(d) by hand']:.2f}x)")
    per_mesh = done.seconds.sum() / max(len(done), 1)
    overhead = dask_overhead(args.workers)
    print(f"Dask's own cost per mesh (round trip of a trivial task, per worker): {overhead * 1e3:.1f} ms")
    print(f"mean task time {per_mesh:.2f} s for a mean of {done.vertices.mean():.0f} vertices; "
          f"10,000 such meshes in one hour need {10000 * per_mesh / 3600:.0f} single-core workers")


if __name__ == "__main__":
    main()
