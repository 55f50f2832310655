"""Where the time of a k = 300 eigen-solve goes: scipy, mhw, and a BLAS-3 block Lanczos, in one run.

    python benchmarks/eigen_routes.py [--mesh nefertiti.obj] [--k 300] [--blocks 16 32] [--pardiso]
    python benchmarks/eigen_routes.py --sweep        # slicing's pairs per slice and overlap
    python benchmarks/eigen_routes.py --thresholds   # where slicing beats one ARPACK solve

How much faster than scipy's eigsh(S, k, M, sigma) can an eigenbasis be here? This
script is the evidence behind the route mhw takes (spectrum slicing, mhw.spectral.slices)
and behind the limit README reports. It times, side by side:

- scipy's eigsh with its default settings (the reference);
- mhw.spectrum (no cache), with its slices in parallel worker processes and,
  with MHW_WORKERS=1, one after the other;
- one slice (the 60 pairs nearest one shift, on one factorization, one BLAS
  thread) by ARPACK, as scipy runs it, and by mhw.spectral.lanczos.lanczos, the
  semi-orthogonal Lanczos without restarts that mhw's slices use;
- a shift-invert *block* Lanczos with full reorthogonalization, the textbook
  BLAS-3 alternative to ARPACK: blocks of b vectors, classical Gram-Schmidt
  twice against the whole basis, Cholesky-QR twice within the block, the
  constant vector deflated, and a stop on the true residual of every wanted
  pair. Its phases (factorization, solves, orthogonalization, convergence
  checks, Ritz vectors) are printed separately, with a lower bound for any
  fully reorthogonalized Krylov method with a basis of that size: the measured
  factorization, solves, first projection pass (two GEMMs per block against
  the whole basis) and Ritz vectors, nothing else.

With --pardiso the shifted matrix is factorized by MKL PARDISO (pip install
pypardiso; not a dependency of mhw) instead of SuperLU, to show how much a
faster sparse factorization changes.

--sweep times mhw.spectrum over mhw.spectral.slices's KS (pairs per slice) and
OVERLAP (the part of a slice's width that overlaps the one below), twice each;
--thresholds times one ARPACK solve against slicing for several meshes and k,
the measurements behind mhw.spectral.eigen's SLICES_MIN_N and SLICES_MIN_K.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as sla

import mhw
from mhw.spectral import lanczos, slices
from mhw.spectral.operator import one_norm


def _cholqr2(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """W = Q R with orthonormal Q, by Cholesky-QR applied twice (BLAS-3)."""
    r = np.eye(w.shape[1])
    for _ in range(2):
        c = la.cholesky(w.T @ w, lower=False)
        w = la.solve_triangular(c, w.T, trans="T", lower=False).T
        r = c @ r
    return np.asfortranarray(w), r


def _factor(shifted: sp.csc_matrix, pardiso: bool):
    if pardiso:
        import pypardiso

        upper = sp.triu(shifted, format="csr")
        upper.sort_indices()
        solver = pypardiso.PyPardisoSolver(mtype=2)  # real symmetric positive definite
        solver.factorize(upper)
        solver.set_phase(33)
        return lambda x: solver._call_pardiso(upper, np.asfortranarray(x))
    lu = sla.splu(shifted, permc_spec="MMD_AT_PLUS_A", options={"SymmetricMode": True})
    return lambda x: lu.solve(np.asfortranarray(x))


def block_lanczos(a: sp.csc_matrix, k: int, null: np.ndarray, b: int, pardiso: bool, tol: float = 1e-9):
    """The k smallest pairs of the PSD ``a`` whose null space is ``null``; returns (w, y, phases)."""
    n = a.shape[0]
    anorm = one_norm(a)
    shift = 1e-8 * float(np.mean(a.diagonal()))
    phases = dict.fromkeys(("factor", "solves", "orth", "pass1", "checks", "ritz"), 0.0)
    t = time.perf_counter()
    shifted = (a + shift * sp.identity(n, format="csc")).tocsc()
    solve = _factor(shifted, pardiso)
    phases["factor"] = time.perf_counter() - t
    want = k - 1 + max(10, k // 20)  # pairs beyond the null vector, with a guard
    dmax = min(n - 1, 5 * want + 2 * b)
    q = np.empty((n, dmax + b), order="F")
    tri = np.zeros((dmax + b, dmax + b))  # the projected operator, block tridiagonal
    x = np.random.default_rng(0).standard_normal((n, b))
    q[:, :b], _ = _cholqr2(x - np.outer(null, null @ x))
    hi, check_at = b, int(2.6 * want)
    while True:
        lo = hi - b
        t = time.perf_counter()
        w = solve(q[:, lo:hi])
        phases["solves"] += time.perf_counter() - t
        t = time.perf_counter()
        w -= np.outer(null, null @ w)
        basis = q[:, :hi]
        t1 = time.perf_counter()
        h = basis.T @ w
        w -= basis @ h
        phases["pass1"] += time.perf_counter() - t1
        h2 = basis.T @ w
        w -= basis @ h2
        tri[:hi, lo:hi] = h + h2
        q[:, hi:hi + b], r = _cholqr2(w)
        tri[hi:hi + b, lo:hi] = r
        tri[lo:hi, hi:hi + b] = r.T
        hi += b
        phases["orth"] += time.perf_counter() - t
        d = hi - b
        if d >= check_at or d + b > dmax:
            t = time.perf_counter()
            theta, s = la.eigh(0.5 * (tri[:d, :d] + tri[:d, :d].T), subset_by_index=[d - want, d - 1])
            theta, s = theta[::-1], s[:, ::-1]
            # true residual of each pair: (A + shift) applied to the next block, weighted
            c = shifted @ q[:, d:hi]
            v = tri[d:hi, d - b:d] @ s[d - b:d, :]
            res = np.sqrt(np.maximum(np.einsum("ik,ij,jk->k", v, c.T @ c, v), 0.0)) / theta / anorm
            converged = int(np.sum(res[:k - 1] < tol))
            phases["checks"] += time.perf_counter() - t
            if converged >= k - 1 or d + b > dmax:
                break
            check_at = d + max(b, int(1.5 * (k - 1 - converged)) // b * b)
    t = time.perf_counter()
    y = np.column_stack([null, q[:, :d] @ s[:, :k - 1]])
    phases["ritz"] = time.perf_counter() - t
    phases["dim"] = d
    phases["rhs"] = d
    return np.concatenate([[0.0], 1.0 / theta[:k - 1] - shift]), y, phases


def _sweep(op) -> None:
    print(f"{'KS':>4} {'OVERLAP':>8}   seconds (two runs)   slices")
    defaults = slices.KS, slices.OVERLAP
    for ks in (40, 60, 80, 100):
        for overlap in (0.06, 0.12, 0.2):
            slices.KS, slices.OVERLAP = ks, overlap
            times = []
            for _ in range(2):
                t = time.perf_counter()
                basis = mhw.spectrum(op, 300, cache=False, solver="slices")
                times.append(time.perf_counter() - t)
            print(f"{ks:>4} {overlap:>8.2f}   {times[0]:6.2f} {times[1]:6.2f}        {basis.meta['slices']}")
    slices.KS, slices.OVERLAP = defaults


def _one_slice(a: sp.csc_matrix, sigma: float, ks: int = 60) -> None:
    """One slice by ARPACK (as scipy runs it) and by mhw's Lanczos, same factorization, one thread."""
    from threadpoolctl import threadpool_limits

    n = a.shape[0]
    solve, _below = lanczos.factor_at(a, sigma)
    counts = {"arpack": 0, "lanczos": 0}

    def counted(name):
        def apply(x):
            counts[name] += 1
            return solve(x)
        return apply

    with threadpool_limits(1):
        t = time.perf_counter()
        op = sla.LinearOperator((n, n), matvec=counted("arpack"), dtype=np.float64)
        w_ar, y_ar = sla.eigsh(a, ks, sigma=sigma, OPinv=op, v0=lanczos.start_vector(n))
        t_ar = time.perf_counter() - t
        t = time.perf_counter()
        theta, y = lanczos.lanczos(counted("lanczos"), lanczos.start_vector(n), ks, 4 * ks + 20)
        y = lanczos.orthonormalize(y)
        t_la = time.perf_counter() - t
    w = sigma + 1.0 / theta
    for name, key, secs, vals, vecs in (("ARPACK", "arpack", t_ar, w_ar, y_ar),
                                        ("semi-orthogonal Lanczos", "lanczos", t_la, w, y)):
        res = (np.linalg.norm(a @ vecs - vecs * vals, axis=0) / one_norm(a)).max()
        orth = np.abs(vecs.T @ vecs - np.eye(ks)).max()
        print(f"    {name:<24} {secs:6.2f} s  {counts[key]:4d} solves "
              f"({1e3 * secs / counts[key]:.1f} ms per solve in all), residual {res:.1e}, "
              f"orthogonality {orth:.1e}")
    print(f"    same values: {np.abs(np.sort(w) - np.sort(w_ar)).max() / np.abs(w_ar).max():.1e} "
          f"(relative), ARPACK / Lanczos = {t_ar / t_la:.2f}")


def _thresholds(data: Path) -> None:
    for name, ks in (("nefertiti.obj", (30, 50, 100, 200)), ("rocker-arm.obj", (50, 100, 200, 300)),
                     ("cheburashka.obj", (50, 100, 200)), ("spot.obj", (50, 100, 300)),
                     ("cow.obj", (50, 100, 300)), ("alligator.obj", (50, 100, 300))):
        op = mhw.laplace_beltrami(mhw.load_mesh(data / name))
        for k in ks:
            row = {}
            for solver in ("arpack", "slices"):
                t = time.perf_counter()
                basis = mhw.spectrum(op, k, cache=False, solver=solver)
                row[solver] = time.perf_counter() - t
            print(f"{name:<16} n={op.n:<6} k={k:<4} one ARPACK solve {row['arpack']:6.2f} s   "
                  f"slices {row['slices']:6.2f} s ({basis.meta['workers']} worker(s))")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--mesh", default="nefertiti.obj")
    p.add_argument("--k", type=int, default=300)
    p.add_argument("--blocks", type=int, nargs="+", default=[16, 32])
    p.add_argument("--pardiso", action="store_true")
    p.add_argument("--sweep", action="store_true")
    p.add_argument("--thresholds", action="store_true")
    args = p.parse_args()
    data = mhw.data.data_dir()
    if args.thresholds:
        _thresholds(data)
        return
    mesh = mhw.load_mesh(data / args.mesh)
    op = mhw.laplace_beltrami(mesh)
    if args.sweep:
        _sweep(op)
        return
    a = op.symmetric().tocsc()
    k = args.k
    print(f"{args.mesh}: n={mesh.n_vertices}, k={k}, solver for the block Lanczos: "
          f"{'PARDISO' if args.pardiso else 'SuperLU'}")

    t = time.perf_counter()
    w_ref = np.sort(sla.eigsh(op.stiffness.tocsc(), k, sp.diags(op.mass).tocsc(), sigma=-1e-8)[0])
    t_scipy = time.perf_counter() - t
    print(f"scipy eigsh(S, k, M, sigma)      {t_scipy:7.2f} s")
    for workers in (None, "1"):
        if workers:
            os.environ["MHW_WORKERS"] = workers
        t = time.perf_counter()
        basis = mhw.spectrum(op, k, cache=False)
        t_mhw = time.perf_counter() - t
        os.environ.pop("MHW_WORKERS", None)
        label = f"mhw.spectrum, {basis.meta.get('workers', 1)} worker(s)"
        print(f"{label:<32}{t_mhw:7.2f} s   scipy/mhw = {t_scipy / t_mhw:.2f}   "
              f"{basis.meta.get('slices')} slices")

    sigma = float(np.mean(np.sort(w_ref)[k // 5:k // 5 + 2]))  # between two eigenvalues, as slices are
    print(f"one slice of 60 pairs at σ = {sigma:.4g}, between λ_{k // 5} and the next:")
    _one_slice(a, sigma)

    null = np.sqrt(op.mass) / np.linalg.norm(np.sqrt(op.mass))
    scale = np.maximum(np.abs(w_ref), 1e-12 * w_ref.max())
    for b in args.blocks:
        t = time.perf_counter()
        w, y, ph = block_lanczos(a, k, null, b, args.pardiso)
        total = time.perf_counter() - t
        res = np.linalg.norm(a @ y - y * w, axis=0) / one_norm(a)
        rel = (np.abs(w - w_ref) / scale)[w_ref > 1e-10].max()
        floor = ph["factor"] + ph["solves"] + ph["pass1"] + ph["ritz"]
        print(f"{'block Lanczos b=' + str(b):<32}{total:7.2f} s   scipy/this = {t_scipy / total:.2f}   "
              f"basis {ph['dim']} vectors, residual {res.max():.1e}, eigenvalues {rel:.1e}")
        print(f"    factor {ph['factor']:.2f} s, solves {ph['solves']:.2f} s "
              f"({1e3 * ph['solves'] / ph['rhs']:.2f} ms per right-hand side), "
              f"orthogonalization {ph['orth']:.2f} s (first pass {ph['pass1']:.2f} s), "
              f"checks {ph['checks']:.2f} s, Ritz vectors {ph['ritz']:.2f} s")
        print(f"    bound for full reorthogonalization (factor + solves + one pass + Ritz): "
              f"{floor:.2f} s   scipy/bound = {t_scipy / floor:.2f}")


if __name__ == "__main__":
    main()
