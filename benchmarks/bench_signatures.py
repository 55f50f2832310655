"""The default HKS and MHW signature over Sun et al.'s full range, timed (issue 27).

    python benchmarks/bench_signatures.py [--mesh nefertiti] [--k 300] [--count 16] [--small spot]

On ``--mesh`` (K pairs, from the spectral cache: the first run computes and stores them), the
default ``heat_kernel_signature`` and ``mhw_signature`` at ``--count`` scales of
:func:`mhw.apps.signature_scales` (Sun et al.'s range from 4 ln 10 / λ_K, and the MHW's own
finest scale), timed twice: cold (a fresh spectrum object: the selected inversion of
:meth:`mhw.Spectrum.tail_weights` included) and warm (the same spectrum again). Beside them the
spectral route alone (the pairs' sum with the old bound's cost, no tail weights). Printed: the
seconds, the largest relative bound over the scales, and whether any warned. Then the same on
``--small``, whose complete basis (dense LAPACK) gives the true error of every value.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import scipy.linalg as la

import mhw


def both(spectrum, method="auto"):
    h_scales = mhw.apps.signature_scales(spectrum, ARGS.count)
    m_scales = mhw.apps.signature_scales(spectrum, ARGS.count, order=1)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t0 = time.perf_counter()
        h = mhw.kernel_diagonal(spectrum, mhw.heat(h_scales), method=method)
        m = mhw.kernel_diagonal(spectrum, mhw.mexican_hat(m_scales), method=method)
        seconds = time.perf_counter() - t0
    warned = sum(issubclass(c.category, mhw.MhwWarning) for c in caught)
    return seconds, h, m, warned, (h_scales, m_scales)


def main() -> None:
    global ARGS
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--mesh", default="nefertiti")
    p.add_argument("--k", type=int, default=300)
    p.add_argument("--count", type=int, default=16)
    p.add_argument("--small", default="spot")
    p.add_argument("--wks", action="store_true", help="only the WKS's bound at its top energies on --small")
    ARGS = p.parse_args()
    if ARGS.wks:
        return wks()
    mesh = mhw.data.load(ARGS.mesh)
    mhw.spectrum(mesh, ARGS.k)  # into the cache
    print(f"{ARGS.mesh}: n = {mesh.n_vertices:,}, K = {ARGS.k} (cached), {ARGS.count} scales each")
    inverse_diagonal_cost(mesh)
    for label, method in (("default, cold", "auto"), ("default, warm", "auto"), ("spectral", "spectral")):
        if label != "default, warm":
            spec = mhw.spectrum(mesh, ARGS.k)
        sec, h, m, warned, (hs, ms) = both(spec, method)
        print(f"  {label:>14}: {sec:6.2f} s  HKS rel. bound ≤ {np.max(h.relative_bound):.1e}, "
              f"MHW ≤ {np.max(m.relative_bound):.1e}, pairs used {spec.extended_k}, warnings {warned}")
        if label == "default, cold":
            print(f"  {'':>14}  HKS t = {hs[0]:.4g} … {hs[-1]:.4g}, MHW t = {ms[0]:.4g} … {ms[-1]:.4g}")
    small = mhw.data.load(ARGS.small)
    op = mhw.laplace_beltrami(small)
    w, y = la.eigh(op.symmetric().toarray())
    phi2 = (y / np.sqrt(op.mass)[:, None]) ** 2
    spec = mhw.spectrum(small, ARGS.k)
    sec, h, m, warned, (hs, ms) = both(spec)
    for name, res, kern in (("HKS", h, mhw.heat(hs)), ("MHW", m, mhw.mexican_hat(ms))):
        exact = kern(np.maximum(w, 0.0)) @ phi2.T
        err = np.abs(res.values - exact).max(axis=1) / np.abs(exact).max(axis=1)
        print(f"  {ARGS.small} (n = {small.n_vertices:,}, K = {ARGS.k}) {name}: true error ≤ {err.max():.1e} "
              f"of the largest value, bound ≤ {np.max(res.relative_bound):.1e}, within bound: "
              f"{bool((np.abs(res.values - exact) <= res.bound + 1e-13 * np.abs(exact).max()).all())}")
    print(f"  {ARGS.small}: {sec:.2f} s, warnings {warned}")


def inverse_diagonal_cost(mesh) -> None:
    """diag (A − σI)⁻¹ by selected inversion, against n columns solved by the shift-invert factor."""
    from mhw.spectral.factor import factorize, inverse_diagonal

    spec = mhw.spectrum(mesh, ARGS.k)
    a, sigma = spec.operator.symmetric(), 0.97 * float(spec.values[-1])
    t0 = time.perf_counter()
    inverse_diagonal(a, sigma)
    selected = time.perf_counter() - t0
    factor = factorize(a, sigma)
    cols = np.zeros((a.shape[0], 64))
    cols[np.arange(64), np.arange(64)] = 1.0
    t0 = time.perf_counter()
    factor.solve(cols)
    per_column = (time.perf_counter() - t0) / 64
    factor.close()
    print(f"  diag (A − σI)⁻¹: selected inversion {selected:.2f} s; n columns by {factor.backend}'s solves "
          f"{per_column * 1e3:.2f} ms each, {per_column * a.shape[0]:.0f} s for all {a.shape[0]:,}")


def wks() -> None:
    """The WKS (100 energies, K = 200) on --small against its complete basis: the relative bound and
    the true difference at the top ten energies."""
    mesh = mhw.data.load(ARGS.small)
    op = mhw.laplace_beltrami(mesh)
    w, y = la.eigh(op.symmetric().toarray())
    w, phi2 = np.maximum(w, 0.0), (y / np.sqrt(op.mass)[:, None]) ** 2
    spec = mhw.spectrum(mesh, 200)
    es, sigma = mhw.apps.signatures.wks_energies(spec, 100)
    values, bound = (r := mhw.apps.wave_kernel_signature(spec)).values, r.bound
    g = mhw.wavelets.kernels.wave_kernel(es, sigma)(w)
    exact = (g @ phi2.T) / g.sum(axis=1)[:, None]
    err = np.abs(values - exact)
    big = np.abs(exact).max(axis=1)
    print(f"{ARGS.small}, K = 200, WKS at the top ten of 100 energies: relative bound / relative true difference")
    for i in range(90, 100):
        print(f"  e = {es[i]:7.3f}: {bound[i].max() / big[i]:.3g} / {err[i].max() / big[i]:.3g}")
    print(f"  largest bound / value over the top tenth: {(bound[90:] / np.abs(values[90:])).max():.2f}; "
          f"bounds below the true difference: {int((bound < err - 1e-13 * big[:, None]).sum())}")


if __name__ == "__main__":
    main()
