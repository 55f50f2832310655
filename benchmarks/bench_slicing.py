"""The parts of one spectrum slice, measured side by side on a large mesh.

    python benchmarks/bench_slicing.py [--size 2]

On nefertiti.obj subdivided ``--size`` times (1: 199,878 vertices, 2: 799,506), one thread per
process, at one interior shift:

- one slice of 60 pairs by :func:`mhw.spectral.lanczos.lanczos`, measuring the overlaps of every vector
  (``SKIP_BELOW = 0``) against mhw's way (the vector after a reorthogonalization is not
  measured): seconds, solves, and the largest relative residual ‖A y − λ y‖ / ‖A‖₁;
- one solve, and one pass over 60 basis vectors, in one process alone and in each of two
  processes running at once (they share the memory bus: how slicing's two workers run);
- the projection that makes the constants exact (:func:`mhw.spectral.eigen._exact_constants`, one BLAS
  rank-1 update in place) against the blocks of ``np.outer`` it replaced, on (n, 300).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import tempfile
import time
from pathlib import Path

import numpy as np

from mhw.spectral import lanczos
from mhw.spectral.factor import factorize
from mhw.spectral.operator import one_norm


def _operator(path: Path):
    import mhw

    d = np.load(path)
    return mhw.laplace_beltrami(mhw.Mesh(d["v"], d["f"])).symmetric().tocsc()


#: The barrier of the processes of :func:`bus` (inherited when the pool forks them).
_BARRIER: list = []


def _bus(args) -> tuple[float, float]:
    """Seconds of one solve and of one pass over 60 vectors, after all processes are ready."""
    path, sigma = args
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    a = _operator(path)
    f = factorize(a, sigma)
    x = np.random.default_rng(0).standard_normal(a.shape[0])
    basis = np.random.default_rng(1).standard_normal((60, a.shape[0]))
    f.solve(x)
    _BARRIER[0].wait()
    t = time.perf_counter()
    for _ in range(10):
        f.solve(x)
    solve = (time.perf_counter() - t) / 10
    t = time.perf_counter()
    for _ in range(10):
        basis @ x
    return solve, (time.perf_counter() - t) / 10


def bus(path: Path, sigma: float) -> dict:
    ctx = mp.get_context("fork")
    out = {}
    for count in (1, 2):
        _BARRIER[:] = [ctx.Barrier(count)]
        with ctx.Pool(count) as pool:
            got = pool.map(_bus, [(path, sigma * (1 + 0.2 * i)) for i in range(count)], chunksize=1)
        out[count] = (max(s for s, _ in got), max(g for _, g in got))
    return out


def slice_with_and_without_skipping(path: Path, sigma: float) -> dict:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        a = _operator(path)
        f = factorize(a, sigma)
        out = {}
        default = lanczos.SKIP_BELOW
        for name, skip in (("every vector measured", 0.0), ("mhw (skips after a reorthogonalization)", default)):
            lanczos.SKIP_BELOW = skip
            counted = _Counted(f.solve)
            t = time.perf_counter()
            theta, y = lanczos.lanczos(counted, lanczos.start_vector(a.shape[0]), 60, 2000)
            seconds = time.perf_counter() - t
            lam = sigma + 1.0 / theta
            resid = float((np.linalg.norm(a @ y - y * lam, axis=0) / one_norm(a)).max())
            out[name] = (seconds, counted.calls, resid)
        lanczos.SKIP_BELOW = default
        f.close()
    return out


class _Counted:
    """A solve that counts its calls."""

    def __init__(self, solve) -> None:
        self.solve, self.calls = solve, 0

    def __call__(self, x):
        self.calls += 1
        return self.solve(x)


def constants(n: int) -> tuple[float, float]:
    from mhw.spectral.eigen import _exact_constants

    rng = np.random.default_rng(2)
    y = np.asfortranarray(rng.standard_normal((n, 300)))
    null = np.abs(rng.standard_normal(n)) + 0.1
    t = time.perf_counter()
    _exact_constants(y, null)
    ours = time.perf_counter() - t
    u = null / np.linalg.norm(null)
    t = time.perf_counter()
    for start in range(1, y.shape[1], 64):  # what it replaced
        block = y[:, start:start + 64]
        block -= np.outer(u, u @ block)
    return ours, time.perf_counter() - t


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--size", type=int, default=2, choices=(1, 2), help="subdivision level of nefertiti")
    args = p.parse_args()
    from bench_large import make_meshes  # the same meshes

    with tempfile.TemporaryDirectory() as tmp:
        path = make_meshes(Path(tmp), [args.size])[f"nefertiti x{args.size}"]
        n = int(np.load(path)["v"].shape[0])
        sigma = 0.0025 if args.size == 2 else 0.0115  # inside the 300 smallest values
        print(f"nefertiti x{args.size}: {n:,} vertices, shift {sigma}")
        for name, (seconds, cols, resid) in slice_with_and_without_skipping(path, sigma).items():
            print(f"one slice of 60 pairs, {name}: {seconds:.1f} s, {cols} solves, largest relative "
                  f"residual {resid:.1e}")
        b = bus(path, sigma)
        print(f"one solve: {b[1][0]:.3f} s alone, {b[2][0]:.3f} s with a second process beside it; "
              f"one pass over 60 vectors: {1e3 * b[1][1]:.1f} ms alone, {1e3 * b[2][1]:.1f} ms beside")
        ours, old = constants(n)
        print(f"exact constants on ({n:,}, 300): BLAS ger {ours:.2f} s, blocks of np.outer {old:.2f} s")


if __name__ == "__main__":
    main()
