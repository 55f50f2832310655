"""How tight a weighted bound of the kernel diagonal's tail is, against the complete basis (issue 27).

    python benchmarks/diagonal_weights.py [--mesh spot.obj] [--k 200]

What the pairs left out add to θ(x, x) is Σ_{k≥K} g(λ_k) φ_k(x)². mhw bounds it today by
sup_{λ≥λ_K} |g| · (1/m_x − Σ_{k<K} φ_k(x)²), all the remaining mass weighted as if it sat at λ_K.
With a weight w > 0 whose diagonal can be computed, Σ_{k≥K} g φ_k² ≤ sup_{λ≥λ_K} |g / w| · Σ_{k≥K}
w(λ_k) φ_k(x)². Printed, for the heat kernel and the MHW at t = ¼, 1, 4, 16 × Sun et al.'s lower end
4 ln 10 / λ_K: the median over the vertices of bound / true tail, for today's bound and for the
resolvent weights w = 1/(λ + σ)^j, j = 1 … 4 (the best of five σ per vertex). The complete basis
comes from dense LAPACK, so the mesh must be small (a few thousand vertices).
"""

from __future__ import annotations

import argparse

import numpy as np
import scipy.linalg as la

import mhw


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--mesh", default="spot.obj")
    p.add_argument("--k", type=int, default=200)
    args = p.parse_args()
    mesh = mhw.load_mesh(mhw.data.data_dir() / args.mesh)
    op = mhw.laplace_beltrami(mesh)
    w, y = la.eigh(op.symmetric().toarray())
    w, m, k = np.maximum(w, 0.0), op.mass, args.k
    lam_k = w[k - 1]
    lam = np.geomspace(lam_k, w[-1], 20000)
    print(f"{args.mesh}: n={op.n}, K={k}; median bound / true tail over the vertices")
    print(f"{'kernel':>8} {'t':>8} {'today':>8}" + "".join(f"{f'j={j}':>8}" for j in range(1, 5)))
    for name, g in (("heat", lambda x, t: np.exp(-x * t)), ("mhw", lambda x, t: x * np.exp(-x * t))):
        for factor in (0.25, 1.0, 4.0, 16.0):
            t = factor * 4 * np.log(10) / lam_k
            true = (g(w[k:], t)[None, :] * y[:, k:] ** 2).sum(axis=1) / m
            today = np.abs(g(lam, t)).max() * (y[:, k:] ** 2).sum(axis=1) / m
            row = [np.median(today / true)]
            for j in range(1, 5):
                best = np.full(m.size, np.inf)
                for sigma in (0.25 * lam_k, 0.5 * lam_k, lam_k, 2 * lam_k, 4 * lam_k):
                    mass_left = (y[:, k:] ** 2 / (w[k:] + sigma)[None, :] ** j).sum(axis=1) / m
                    best = np.minimum(best, ((lam + sigma) ** j * np.abs(g(lam, t))).max() * mass_left)
                row.append(np.median(best / true))
            print(f"{name:>8} {t:8.2f}" + "".join(f"{x:8.1f}" for x in row))


if __name__ == "__main__":
    main()
