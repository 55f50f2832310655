"""Large meshes: the eigenbasis at 200K and 800K vertices, and the eigen-free analysis beside it.

    python benchmarks/bench_large.py [--sizes 1 2] [--skip-eigen] [--skip-eigsh] [--blocks]
                                      [--slice-pairs 30 60]

The meshes are nefertiti.obj subdivided once (199,878 vertices) and twice (799,506), and the
cleaned Stanford bunny subdivided twice (libigl's ``upsample``). Every measurement runs in a
fresh child process, whose memory is sampled every 0.3 s: "peak" is the largest sum over the
process and all its children (slicing workers) of their proportional set size (shared pages
counted once). Before each figure, the share of CPU time the host took from this virtual
machine while it ran (``steal`` in /proc/stat): at 48 % a run takes about twice as long.
Printed per mesh:

- ``mhw.spectrum(mesh, 300)`` in float64 and in float32: time, peak memory, and the
  estimate ``mhw.spectral.budget`` made before it started;
- at 200K, in the same run, scipy's ``eigsh(S, 300, M, sigma=-1e-8, which="LM")`` (one
  shift-invert ARPACK solve on the generalized problem), time and peak;
- ``mhw.analyze(mesh, scales, method="chebyshev", laplacian="intrinsic_delaunay")``: the MHW CWT
  at 5 scales, the DWT at the same scales, keypoints and mean curvature from one Chebyshev
  recurrence, timed from loading the mesh; at 200K its difference from the spectral route
  (K = 300 basis of the same operator, with the eigen-free tail where the basis misses the
  accuracy) against the sum of both bounds. The intrinsic Delaunay operator, because the
  scan's cotan operator has λ_max ≤ 124,741 at 800K (a few slivers; 2,043 for iDT), and the
  eigen-free cost grows as √λ_max (mhw warns about such operators);
- with ``--slice-pairs 30 60``, the eigenbasis with those pairs per slice instead of mhw's choice;
- with ``--blocks``, PARDISO's seconds per solved column with 1×1 and with Bunch–Kaufman pivots
  (one right-hand side, a block of 8), and one interior slice's Lanczos at block sizes 1 and 8.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

SCALES = [1.0, 2.0, 4.0, 8.0, 16.0]

CHILD_HEADER = textwrap.dedent('''
    import json, sys, threading, time
    import numpy as np, psutil
    peak = [0]
    stop = threading.Event()
    def sample():
        me = psutil.Process()
        while not stop.is_set():
            try:
                peak[0] = max(peak[0], sum(p.memory_full_info().pss for p in [me] + me.children(recursive=True)))
            except Exception:
                pass
            stop.wait(0.3)
    threading.Thread(target=sample, daemon=True).start()
    cpu0 = psutil.cpu_times()  # the host's steal time: this machine is a shared virtual one
    import mhw
    t0 = time.perf_counter()
    d = np.load(sys.argv[1])
    mesh = mhw.Mesh(d["v"], d["f"])
    del d
    out = {}
''')

CHILD_TAIL = textwrap.dedent('''
    stop.set()
    out["peak_gb"] = peak[0] / 1e9
    cpu1 = psutil.cpu_times()
    out["steal"] = (cpu1.steal - cpu0.steal) / max(sum(cpu1) - sum(cpu0), 1e-9)
    print("RESULT " + json.dumps(out))
''')

EIGEN = '''
if len(sys.argv) > 3:  # pairs per slice other than mhw's choice
    mhw.spectral.slices.KS = mhw.spectral.slices.KS_LARGE = int(sys.argv[3])
op = mhw.laplace_beltrami(mesh)
est = mhw.spectral.budget.estimate_eigenbasis(op.n, 300, dtype=sys.argv[2], nnz=op.stiffness.nnz)
t = time.perf_counter()
basis = mhw.spectrum(op, 300, cache=False, dtype=sys.argv[2])
out.update(seconds=time.perf_counter() - t, estimate_gb=est.peak_bytes / 1e9, estimate_s=est.seconds,
           solver=basis.meta.get("solver"), solve_peak_gb=peak[0] / 1e9,  # before the check below
           slices=basis.meta.get("slices"), slice_pairs=mhw.spectral.slices.slice_pairs(op.n, sys.argv[2]))
out["residual"] = float(basis.residuals().max())
'''

EIGSH = '''
import scipy.sparse as sp, scipy.sparse.linalg as sla
op = mhw.laplace_beltrami(mesh)
t = time.perf_counter()
w, v = sla.eigsh(op.stiffness.tocsc(), 300, M=sp.diags(op.mass).tocsc(), sigma=-1e-8, which="LM")
out.update(seconds=time.perf_counter() - t)
'''

ANALYZE = '''
scales = json.loads(sys.argv[2])
res = mhw.analyze(mesh, scales, method="chebyshev", laplacian="intrinsic_delaunay")
out.update(seconds=time.perf_counter() - t0, features=len(res.features))
if len(sys.argv) > 3:  # compare with the spectral route
    np.savez(sys.argv[3], cwt=res.cwt.coefficients, cwt_bound=res.cwt.bound, dwt=np.asarray(res.dwt.details),
             dwt_bound=res.dwt.bound, mass=res.spectrum.mass)
'''

SPECTRAL = '''
scales = json.loads(sys.argv[2])
op = mhw.laplace_beltrami(mesh, laplacian="intrinsic_delaunay")
basis = mhw.spectrum(op, 300, cache=False, extend=False)  # auto adds the rest eigen-free
# the spectral route as a user meets it ("auto"): where the 300 pairs leave too much out it adds
# the rest eigen-free (the hybrid); the methods it chose are printed
class res:
    cwt = mhw.cwt(basis, mesh.vertices, scales)
    dwt = mhw.dwt(basis, mesh.vertices, scales)
ref = np.load(sys.argv[3])
m = ref["mass"]
def err(a, b):
    d = a - b
    return np.sqrt(np.einsum("tnc,n,tnc->tc", d, m, d))
e_cwt = err(res.cwt.coefficients, ref["cwt"]); b_cwt = np.asarray(res.cwt.bound) + ref["cwt_bound"]
e_dwt = err(np.asarray(res.dwt.details), ref["dwt"]); b_dwt = np.asarray(res.dwt.bound) + ref["dwt_bound"]
size = np.sqrt(np.einsum("tnc,n,tnc->tc", res.cwt.coefficients, m, res.cwt.coefficients))
out.update(seconds=time.perf_counter() - t0, cwt_rel_err=float((e_cwt / size).max()),
           cwt_within=bool(np.all(e_cwt <= b_cwt)), dwt_within=bool(np.all(e_dwt <= b_dwt)),
           methods=list(res.cwt.method))
'''

BLOCKS = '''
sys.path.insert(0, sys.argv[3])  # this folder: block_lanczos below
from bench_large import block_lanczos
from mhw.spectral import factor, lanczos
from threadpoolctl import threadpool_limits
threadpool_limits(1)
a = mhw.laplace_beltrami(mesh).symmetric().tocsc()
sigma = float(sys.argv[2])
rng = np.random.default_rng(0)
# PARDISO's pivots: 1×1 (mhw's first choice) and Bunch–Kaufman's 2×2; one solve and a block of 8
for name, pivots in (("1x1", 0), ("bunch-kaufman", 1)):
    factor._IPARM[20] = pivots
    f = factor.factorize(a, sigma)
    for b in (1, 8):
        x = rng.standard_normal((a.shape[0], b)) if b > 1 else rng.standard_normal(a.shape[0])
        f.solve(x)
        t = time.perf_counter()
        for _ in range(5):
            f.solve(x)
        out[f"{name} solve{b}"] = (time.perf_counter() - t) / 5 / b
    # one interior slice of 60 pairs: a single vector (1×1 pivots) and a block of 8 (Bunch–Kaufman,
    # whose block solves are the faster ones)
    b = 1 if pivots == 0 else 8
    cols = [0]
    def apply(x):
        cols[0] += 1 if x.ndim == 1 else x.shape[1]
        return f.solve(x)
    t = time.perf_counter()
    if b == 1:
        lanczos.lanczos(apply, lanczos.start_vector(a.shape[0]), 60, 2000)
    else:
        block_lanczos(apply, np.random.default_rng(lanczos.START_SEED).standard_normal((a.shape[0], b)), 60, 2000)
    out[f"block{b}"] = [cols[0], time.perf_counter() - t]
    f.close()
    factor._ANALYSES.clear()
'''


def block_lanczos(apply, v0, ks: int, max_steps: int):
    """The ks Ritz pairs of largest |θ| of ``apply`` by block Lanczos from the block ``v0`` (n, b), or None.

    What :func:`mhw.spectral.lanczos.lanczos` does for one vector, on blocks: no restarts, each new
    block's overlaps with the whole basis measured (one product with it) and reorthogonalized
    against it only above ``SEMI_ORTHOGONALITY``, the block after such a reorthogonalization not
    measured below ``SKIP_BELOW`` unless its recurrence cancelled most of it (``SKIP_CANCELLATION``),
    and from step ks on the block tridiagonal diagonalized at every step. A block's solves share one
    pass over the factor; ``--blocks`` measures whether that pays for the larger Krylov space it needs.
    Returns ``(theta, vectors (n, ks))`` sorted by decreasing |θ|.
    """
    import numpy as np
    import scipy.linalg as la

    from mhw.spectral.lanczos import LANCZOS_TOL, SEMI_ORTHOGONALITY, SKIP_BELOW, SKIP_CANCELLATION, orthonormalize

    n, b = v0.shape
    eps = np.finfo(np.float64).eps
    max_cols = int(max(b, min(max_steps, n) // b * b))
    basis = np.empty((max_cols + b, n))  # rows: Lanczos vectors
    basis[:b] = la.qr(v0, mode="economic")[0].T
    t = np.zeros((max_cols + b, max_cols + b))
    r_prev, m, norm_op, skip, applied = None, 0, 0.0, False, 0.0
    while m + b <= max_cols:
        w = np.ascontiguousarray(np.asarray(apply(basis[m:m + b].T), dtype=np.float64).reshape(n, b).T)  # (b, n)
        if skip:
            applied = float(np.linalg.norm(w))
        if m:
            w -= r_prev @ basis[m - b:m]
        alpha = basis[m:m + b] @ w.T
        w -= alpha @ basis[m:m + b]
        measure = not skip or applied > SKIP_CANCELLATION * float(np.linalg.norm(w))
        skip = False
        if measure:
            overlap = basis[:m + b] @ w.T  # (m + b, b): one pass over the basis
            level = np.abs(overlap).max() / max(float(np.linalg.norm(w, axis=1).min()), 1e-300)
            if level > SEMI_ORTHOGONALITY:
                w -= overlap.T @ basis[:m + b]
                alpha += overlap[m:m + b].T
                skip = level <= SKIP_BELOW
        alpha = 0.5 * (alpha + alpha.T)
        t[m:m + b, m:m + b] = alpha
        q, r = la.qr(w.T, mode="economic", check_finite=False)
        norm_op = max(norm_op, float(np.abs(alpha).sum(axis=1).max() + np.abs(r).sum(axis=0).max()))
        broke = np.abs(np.diag(r)).min() <= n * eps * norm_op  # an invariant subspace
        m += b
        if not broke and m + b <= t.shape[0]:
            t[m:m + b, m - b:m] = r
            t[m - b:m, m:m + b] = r.T
            basis[m:m + b] = q.T
        r_prev = r
        if m >= ks:
            theta, z = la.eigh(t[:m, :m])
            wanted = np.argsort(-np.abs(theta), kind="stable")[:ks]
            res = np.abs(z[m - b:m, wanted]) if broke else np.linalg.norm(r @ z[m - b:m, wanted], axis=0)
            if broke or np.all(res <= LANCZOS_TOL * np.abs(theta[wanted])):
                return theta[wanted], orthonormalize(basis[:m].T @ z[:, wanted])
        if broke:
            return None
    return None


def run(body: str, *args: str, env: dict | None = None) -> dict:
    import os

    code = CHILD_HEADER + textwrap.dedent(body) + CHILD_TAIL
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})})
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            result = json.loads(line[7:])
            print(f"  [the host took {result['steal']:.0%} of the CPU time during the next figure]")
            return result
    raise RuntimeError(f"child failed:\n{proc.stderr[-3000:]}")


def make_meshes(folder: Path, sizes: list[int]) -> dict[str, Path]:
    import igl
    import numpy as np

    import mhw

    data = mhw.data.data_dir()
    out = {}
    nef = mhw.load_mesh(data / "nefertiti.obj")
    v, f = np.asarray(nef.vertices), np.asarray(nef.faces)
    for level in range(1, max(sizes) + 1):
        v, f = igl.upsample(v, f, 1)
        if level in sizes:
            out[f"nefertiti x{level}"] = folder / f"nefertiti{level}.npz"
            np.savez(out[f"nefertiti x{level}"], v=v, f=f)
    bunny, _ = mhw.clean_mesh(mhw.load_mesh(data / "stanford-bunny.obj"))
    bv, bf = igl.upsample(np.asarray(bunny.vertices), np.asarray(bunny.faces), 2)
    out["bunny (cleaned) x2"] = folder / "bunny2.npz"
    np.savez(out["bunny (cleaned) x2"], v=bv, f=bf)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 2], help="subdivision levels of nefertiti")
    p.add_argument("--skip-eigen", action="store_true")
    p.add_argument("--skip-eigsh", action="store_true")
    p.add_argument("--blocks", action="store_true")
    p.add_argument("--slice-pairs", type=int, nargs="+", default=None,
                   help="pairs per slice to compare (default: mhw's choice only)")
    args = p.parse_args()
    from mhw.spectral.slices import slice_pairs

    with tempfile.TemporaryDirectory() as tmp:
        meshes = make_meshes(Path(tmp), args.sizes)
        scales = json.dumps(SCALES)
        print(f"eigen-free scales: {SCALES} (normalized units: mean vertex area 1)")
        for name, path in meshes.items():
            import numpy as np

            n = int(np.load(path)["v"].shape[0])
            print(f"\n== {name}: {n:,} vertices")
            if not args.skip_eigen and name.startswith("nefertiti"):
                mhw_s = None
                for dtype in ("float64", "float32"):
                    for ks in args.slice_pairs or [None]:
                        r = run(EIGEN, str(path), dtype, *([str(ks)] if ks else []))
                        print(f"eigenbasis K=300 {dtype}: {r['seconds']:.1f} s, peak {r['solve_peak_gb']:.2f} GB "
                              f"(estimated beforehand: {r['estimate_s']:.0f} s, {r['estimate_gb']:.2f} GB); "
                              f"max residual {r['residual']:.1e}, solver {r['solver']}, {r['slices']} slices "
                              f"of {r['slice_pairs']} pairs" + ("" if ks else " (mhw's choice)"))
                        if dtype == "float64" and (ks is None or ks == slice_pairs(n) or mhw_s is None):
                            mhw_s = r["seconds"]  # the eigsh ratio is to mhw's own choice where it ran
                if name.endswith("x1") and not args.skip_eigsh:
                    r = run(EIGSH, str(path))
                    print(f"scipy eigsh K=300 (one shift-invert ARPACK): {r['seconds']:.1f} s, peak "
                          f"{r['peak_gb']:.2f} GB; ratio eigsh / mhw = {r['seconds'] / mhw_s:.2f}")
            ref = str(Path(tmp) / f"{path.stem}-free.npz")
            r = run(ANALYZE, str(path), scales, ref)
            print(f"eigen-free analyze (CWT x5 + DWT x5 + keypoints + curvature) from loading: "
                  f"{r['seconds']:.1f} s, peak {r['peak_gb']:.2f} GB, {r['features']} keypoints")
            if name.endswith("x1"):
                s = run(SPECTRAL, str(path), scales, ref)
                print(f"spectral route (K=300 solve + CWT + DWT, hybrid): {s['seconds']:.1f} s; "
                      f"methods {s['methods']}; "
                      f"eigen-free vs spectral: CWT relative difference {s['cwt_rel_err']:.1e}, within the "
                      f"sum of both bounds: CWT {s['cwt_within']}, DWT {s['dwt_within']}; ratio "
                      f"spectral / eigen-free time = {s['seconds'] / r['seconds']:.2f}")
            if args.blocks and name.startswith("nefertiti"):
                here = str(Path(__file__).resolve().parent)
                r = run(BLOCKS, str(path), "0.0025" if n > 500000 else "0.0115", here)
                print("PARDISO, seconds per solved column, one thread: " + ", ".join(
                    f"{p} pivots {r[f'{p} solve1']:.3f} (one), {r[f'{p} solve8']:.3f} (block of 8)"
                    for p in ("1x1", "bunch-kaufman")))
                print("one interior slice of 60 pairs, one thread: " + ", ".join(
                    f"block {b}: {r[f'block{b}'][0]} columns in {r[f'block{b}'][1]:.1f} s" for b in (1, 8)))


if __name__ == "__main__":
    main()
