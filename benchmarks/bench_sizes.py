"""The eigenbasis at every size: mhw against scipy's eigsh and pyFM, side by side in one process.

    python benchmarks/bench_sizes.py [--meshes spot homer ...] [--k 100 200 300] [--repeats 3]
                                     [--big-repeats 1] [--threads 1] [--check] [--skip pyfm]
    python benchmarks/bench_sizes.py --routes [--meshes spot rocker-arm] [--k 10 20 35 50]
    python benchmarks/bench_sizes.py --floor [--meshes spot homer] [--k 100]

For each mesh and K, three calls run in turn, ``--repeats`` times (alternating, so that
what the other processes of the machine take falls on all three alike), and the medians
are printed with their ratios:

- mhw: ``mhw.spectrum(mesh, K, cache=False)``, from the mesh (the operator is built
  inside the timing);
- scipy: ``scipy.sparse.linalg.eigsh(S, K, M, sigma=-1e-3)`` on mhw's own operator
  (S its stiffness, M its lumped mass; the operator's construction is not timed);
- pyFM: ``TriMesh(vertices, faces).process(k=K, intrinsic=False, verbose=False)`` (its own
  cotangent operator and eigsh; the TriMesh is made before the timing, a new one each time,
  since a processed TriMesh keeps its spectrum).

The meshes are the shared ones (MHW_DATA_DIR or ../shared/meshes) and ``nefertiti-200k``,
nefertiti.obj subdivided once by libigl's ``upsample`` (199,878 vertices), whose rows run
``--big-repeats`` times (default 1: a scipy solve there takes minutes). ``--check`` also
prints the largest relative difference of mhw's eigenvalues from scipy's.

``--routes`` instead times mhw's two sparse routes on the same operator, ``solver="slices"``
against ``solver="arpack"`` (one shift-invert ARPACK solve), in CPU seconds of this process
with BLAS on one thread (medians of ``--repeats``): the measurements behind
``mhw.spectral.eigen.SLICES_MIN_K``.

``--floor`` prints, in CPU seconds with BLAS on one thread (medians of ``--repeats``), mhw's
eigenbasis and the part of it no overhead can remove: its factorizations (mhw.spectral.factor) and
its solves, counted by wrapping them (sequential slicing only: below 20,000 vertices).

``--threads 1`` runs all three with BLAS on one thread (threadpoolctl). On a machine whose
cores other processes keep busy, ARPACK with two OpenBLAS threads waits for the second one at
every one of its small products: scipy's eigsh on spot at K = 100 took 3.1–5.8 s with two
threads and 0.55 s with one, in the same minute. One thread is scipy's (and pyFM's) best
there; the default (no limit) is what a user gets.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

import mhw

MESHES = ["spot", "homer", "cheburashka", "rocker-arm", "nefertiti", "nefertiti-200k"]


def load(name: str) -> mhw.Mesh:
    if name == "nefertiti-200k":
        import igl

        base = mhw.load_mesh(mhw.data.data_dir() / "nefertiti.obj")
        v, f = igl.upsample(np.asarray(base.vertices, dtype=np.float64), np.asarray(base.faces, dtype=np.int64))
        return mhw.Mesh(v, f)
    return mhw.load_mesh(mhw.data.data_dir() / f"{name}.obj")


def run_mhw(mesh: mhw.Mesh, k: int, _op) -> tuple[float, np.ndarray]:
    t = time.perf_counter()
    basis = mhw.spectrum(mesh, k, cache=False)
    return time.perf_counter() - t, basis.values


def run_scipy(_mesh, k: int, op) -> tuple[float, np.ndarray]:
    s, m = op.stiffness.tocsc(), sp.diags(op.mass).tocsc()
    t = time.perf_counter()
    w, _ = sla.eigsh(s, k, m, sigma=-1e-3)
    return time.perf_counter() - t, np.sort(w)


def run_pyfm(mesh: mhw.Mesh, k: int, _op) -> tuple[float, None]:
    from pyFM.mesh import TriMesh

    tri = TriMesh(np.array(mesh.vertices), np.array(mesh.faces))
    t = time.perf_counter()
    tri.process(k=k, intrinsic=False, verbose=False)
    return time.perf_counter() - t, None


def routes(args) -> None:
    from threadpoolctl import threadpool_limits

    print("| mesh | n | K | slices CPU s | ARPACK CPU s | slices / ARPACK |")
    print("|---|---|---|---|---|---|", flush=True)
    for name in args.meshes:
        op = mhw.laplace_beltrami(load(name))
        for k in args.k:
            cpu = {}
            for solver in ("slices", "arpack"):
                mhw.spectrum(op, k, cache=False, solver=solver)  # warm: the factor's analysis, imports
                runs = []
                with threadpool_limits(1):
                    for _ in range(args.repeats):
                        t = time.process_time()
                        mhw.spectrum(op, k, cache=False, solver=solver)
                        runs.append(time.process_time() - t)
                cpu[solver] = statistics.median(runs)
            print(f"| {name} | {op.n:,} | {k} | {cpu['slices']:.3f} | {cpu['arpack']:.3f} | "
                  f"{cpu['slices'] / cpu['arpack']:.2f} |", flush=True)


def floor(args) -> None:
    from threadpoolctl import threadpool_limits

    from mhw.spectral import factor, inertia, lanczos

    spent = {"factor": 0.0, "solve": 0.0, "factors": 0, "solves": 0}
    solve, factorize = factor.ShiftedFactor.solve, factor.factorize
    users = (lanczos, inertia)  # the modules of the slicing that factorize (each imports it by name)

    def timed_solve(self, x):
        t = time.process_time()
        out = solve(self, x)
        spent["solve"] += time.process_time() - t
        spent["solves"] += 1
        return out

    def timed_factorize(*a, **kw):
        t = time.process_time()
        out = factorize(*a, **kw)
        spent["factor"] += time.process_time() - t
        spent["factors"] += 1
        return out

    factor.ShiftedFactor.solve = timed_solve
    for module in users:
        module.factorize = timed_factorize
    print("| mesh | n | K | eigenbasis CPU s | factorizations | CPU s | solves | CPU s | floor share |")
    print("|---|---|---|---|---|---|---|---|---|", flush=True)
    try:
        for name in args.meshes:
            mesh = load(name)
            for k in args.k:
                mhw.spectrum(mesh, k, cache=False)
                runs = []
                with threadpool_limits(1):
                    for _ in range(args.repeats):
                        spent.update(factor=0.0, solve=0.0, factors=0, solves=0)
                        t = time.process_time()
                        mhw.spectrum(mesh, k, cache=False)
                        runs.append((time.process_time() - t, dict(spent)))
                total, part = sorted(runs, key=lambda r: r[0])[len(runs) // 2]
                share = (part["factor"] + part["solve"]) / total
                print(f"| {name} | {mesh.n_vertices:,} | {k} | {total:.3f} | {part['factors']} | "
                      f"{part['factor']:.3f} | {part['solves']} | {part['solve']:.3f} | {share:.2f} |", flush=True)
    finally:
        factor.ShiftedFactor.solve = solve
        for module in users:
            module.factorize = factorize


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--meshes", nargs="+", default=MESHES, choices=MESHES)
    p.add_argument("--k", nargs="+", type=int, default=[100, 200, 300])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--big-repeats", type=int, default=1, help="repeats of the 200K rows")
    p.add_argument("--check", action="store_true", help="print mhw's eigenvalues' difference from scipy's")
    p.add_argument("--skip", nargs="*", default=[], choices=["scipy", "pyfm"], help="leave a reference out")
    p.add_argument("--threads", type=int, default=None, help="BLAS threads for all three (default: no limit)")
    p.add_argument("--floor", action="store_true", help="mhw's time against its factorizations and solves")
    p.add_argument("--routes", action="store_true", help="time solver='slices' against solver='arpack'")
    args = p.parse_args()
    if args.routes:
        routes(args)
        return
    if args.floor:
        floor(args)
        return
    if args.threads is not None:
        from threadpoolctl import threadpool_limits

        threadpool_limits(args.threads)
    runners = {"mhw": run_mhw, "scipy": run_scipy, "pyfm": run_pyfm}
    for name in args.skip:
        runners.pop(name)
    print("| mesh | n | K | repeats | mhw s | scipy s | pyFM s | mhw / scipy | mhw / pyFM |"
          + (" max rel. diff |" if args.check else ""))
    print("|---|---|---|---|---|---|---|---|---|" + ("---|" if args.check else ""), flush=True)
    for name in args.meshes:
        mesh = load(name)
        op = mhw.laplace_beltrami(mesh)
        repeats = args.big_repeats if mesh.n_vertices > 100_000 else args.repeats
        for k in args.k:
            times: dict[str, list[float]] = {r: [] for r in runners}
            values = {}
            for _ in range(repeats):
                for label, run in runners.items():
                    seconds, w = run(mesh, k, op)
                    times[label].append(seconds)
                    if w is not None:
                        values[label] = w
            med = {r: statistics.median(t) for r, t in times.items()}

            cell = {r: f"{med[r]:.2f}" if r in med else "—" for r in ("mhw", "scipy", "pyfm")}
            ratio = {r: f"{med['mhw'] / med[r]:.2f}" if r in med else "—" for r in ("scipy", "pyfm")}
            row = (f"| {name} | {mesh.n_vertices:,} | {k} | {repeats} | {cell['mhw']} | {cell['scipy']} | "
                   f"{cell['pyfm']} | {ratio['scipy']} | {ratio['pyfm']} |")
            if args.check and "scipy" in values:
                w_ref = values["scipy"]
                row += f" {np.abs(values['mhw'] - w_ref).max() / w_ref[-1]:.1e} |"
            print(row, flush=True)


if __name__ == "__main__":
    main()
