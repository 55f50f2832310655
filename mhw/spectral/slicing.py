"""Spectrum slicing: the k smallest eigenpairs from several small shift-invert solves, proven complete.

S φ = λ M φ is solved as the standard problem for A = M^{-1/2} S M^{-1/2}, each connected component
on its own (:mod:`mhw.spectral.eigen`). Small problems and k close to n go to dense LAPACK; a component
of 2,000 vertices or more asking for 5 pairs or more comes here (``SLICES_MIN_N`` and ``SLICES_MIN_K``
of :mod:`mhw.spectral.eigen`); anything smaller is one ARPACK solve (:mod:`mhw.spectral.eigen`).

ARPACK's cost grows with the square of its Krylov space (about 2k vectors), so one
solve for k = 300 spends most of its time orthogonalizing. Slicing asks each of
several shifts σ_j for only ``ks`` eigenpairs (band by band, as Vallet & Lévy 2008
do) and stitches the slices by intervals:

- each slice is a Lanczos run on (A − σ_j I)⁻¹ without restarts, kept
  semi-orthogonal (:func:`lanczos`): it reorthogonalizes a vector only when its
  measured overlap with the basis has grown past 1e-11 (``SEMI_ORTHOGONALITY``), where ARPACK
  does it at every step and restarts, and so takes half ARPACK's time for the same pairs;
- the vector after a reorthogonalization is not measured (its overlaps were 1e-13 to 1e-11),
  which saves a third of the passes over the Krylov basis; it is measured after all where the
  three-term recurrence cancelled most of it (‖OP q‖ / ‖w‖ > ``SKIP_CANCELLATION`` = 4): near an
  eigenvalue such a skipped vector lost orthogonality to 1.8e-9 (tests/spectral/test_slicing.py);
- a slice asks for 60 pairs (``KS``: fewer solves per pair and fewer factorizations than 30);
  float32 for 45 from 400,000 vertices on (``KS_LARGE``: 60 would exceed 4 GB);
- slice j returns the ks eigenvalues nearest σ_j, so it holds *every* eigenvalue in
  the open interval (σ_j − r_j, σ_j + r_j), r_j being its farthest value;
- the slices' intervals cover [0, λ_k] from the bottom up, each contributing the values
  of its interval above what is already covered; an uncovered gap gets a new slice;
- completeness is proven at the end by Sylvester's inertia: the number of negative
  pivots of an LDLᵀ of A − cI, for a c above λ_k (a slice's own shift, or a cut in
  the first gap above λ_k), must equal the number of values found below c;
- a single-vector Krylov space can miss one copy of a repeated eigenvalue (meshes
  with symmetries have them): the counts at every slice's shift locate the interval
  that lacks it, and a slice there with the pairs found so far deflated finds it.

Every factorization comes with its inertia (:mod:`mhw.spectral.factor`: MKL PARDISO, or SuperLU with
``MHW_FACTOR=superlu``). From 20,000 vertices on (``PARALLEL_MIN_N``) two slices run at once in worker
processes (:func:`slice_workers`; ``MHW_WORKERS=1`` keeps them in this one). The workers write their
vectors into shared-memory slots, which the parent stitches straight into the result in its dtype (no
second copy); a worker frees its factor's numerical part (keeping the analysis for the next shift)
before it forms the Ritz vectors, and the parent gives a slot's pages back (``madvise(MADV_REMOVE)``)
once it has copied them, so the factors, the Krylov bases and the slots are never held at once
(:mod:`mhw.spectral.budget` counts these copies). The workers ignore Ctrl-C, die with the parent
however it dies, and are ended within a bounded time when the solve ends or is interrupted
(:mod:`mhw._stop`, :meth:`ForkedSlices.close`). If anything does not check out, the caller falls
back to ARPACK, for one slice or for the whole solve; :func:`complete_by_inertia` gives that one solve
the same proof of completeness.

Slicing is the faster route from 5 pairs on: at 2,930–10,044 vertices it took 0.43–0.97× the CPU time
of one ARPACK solve on the same operator
(``python benchmarks/bench_sizes.py --routes --meshes spot cheburashka rocker-arm --k 5 10 20 40``;
the table, and ``benchmarks/eigen_routes.py`` timing both side by side, are in benchmarks/README.md).
"""

from __future__ import annotations

import contextlib
import contextvars
import logging
import math
import mmap
import os
import warnings

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from mhw import _stop
from mhw._cores import available_cores, requested_count
from mhw.errors import SolverError
from mhw.spectral.factor import factorize

log = logging.getLogger("mhw")

__all__ = [
    "complete_by_inertia", "inertia_below", "slice_workers", "sliced_pairs", "SlicingUnproven", "ForkedSlices",
    "slices_on",
    "solve_slice",
    "lanczos", "orthonormalize", "rayleigh_ritz", "start_vector", "blas_threads",
]

#: Pairs per slice; the fraction of a slice's width that overlaps the part already covered;
#: the smallest last slice. Measured on a 50K-vertex mesh at k = 300
#: (benchmarks/eigen_routes.py --sweep).
KS = 60
#: From this many vertices on, slices of KS_LARGE pairs for a float32 basis. A slice's Lanczos
#: vectors (float64) and its factor are most of a worker's memory: about 135 vectors (0.86 GB)
#: and 0.58 GB at 800K vertices for 60 pairs. float32 is asked for to save memory, and its
#: slices of 45 keep the eigen-solve of 800K vertices at K = 300 within 4 GB, where slices of 60
#: just exceed it; float64 keeps 60 at every size. Fewer, larger slices take less time: 60
#: pairs take 2.2 solves each against 2.6 for 30, and each slice costs a factorization and a
#: round's wait for the slowest. Side by side: ``python benchmarks/bench_large.py --sizes 2
#: --skip-eigsh --slice-pairs 30 45 60`` (figures in README).
LARGE_N, KS_LARGE = 400_000, 45
OVERLAP = 0.12
MIN_KS = 12
#: From this many vertices on the slices of a round run in parallel worker processes.
PARALLEL_MIN_N = 20000
#: A slice's Lanczos stops when its Ritz pairs have relative residuals below LANCZOS_TOL
#: (about ‖(A − λ)y‖ / ‖A‖), or gives up after MAX_STEPS_FACTOR·ks + 20 steps (ARPACK then).
LANCZOS_TOL = 1e-12
MAX_STEPS_FACTOR = 4
#: A Lanczos vector is reorthogonalized when its overlap with an earlier one exceeds this.
SEMI_ORTHOGONALITY = 1e-11
#: After a reorthogonalization whose overlap was at most SKIP_BELOW, the next vector is not
#: measured, unless the recurrence cancelled more than SKIP_CANCELLATION of the vector the
#: operator returned (‖OP q‖ / ‖w‖ larger). Shift-invert Lanczos loses orthogonality about
#: 10³-fold per step: overlaps measured at 200K vertices alternate between 1e-13–1e-11 on the
#: step after a reorthogonalization and 1e-11–1e-8 on the one after that, which is
#: reorthogonalized. Skipping the first saves a third of the passes over the basis (each as
#: costly as a solve's pass over the factor when two slices share the memory bus). The Ritz
#: vectors are only as orthogonal as the basis, and making them orthonormal moves them, and
#: their residuals, by that much. Cancellation makes a vector lose more: the first slice of
#: tests/test_slicing.py::test_slices_match_dense_lapack sits within 1e-5 of an eigenvalue of its
#: icosphere, where a skipped vector with ‖OP q‖ / ‖w‖ = 455 reached an overlap of 1.8e-9 and the
#: slice's residuals 2.6e-9 of ‖A‖₁. With the cancellation check, over four slices there (one at
#: that shift) the skipped vectors' overlaps stayed at most 6.8e-11 (125 skipped, 28 measured
#: instead; residuals at most 4.3e-13 of ‖A‖₁ against 8.6e-11 without), and at 200K vertices
#: (three slices of 60) the ratio never exceeded 4: all 197 were skipped as before, overlaps at
#: most 7.1e-11, residuals 2.4e-15.
SKIP_BELOW = 1e-8
SKIP_CANCELLATION = 4.0


def factor_at(a: sp.csc_matrix, sigma: float):
    """``(solve, below)`` for A − σI: a solve function and the number of eigenvalues below σ.

    One factorization (:func:`mhw.spectral.factor.factorize`: PARDISO or SuperLU); ``below`` is
    Sylvester's inertia read off it, None when it cannot prove the count. RuntimeError
    if A − σI is singular to working precision. :func:`solve_slice` uses the factor
    object itself (its block size).
    """
    f = factorize(a, sigma)
    return f.solve, f.below


def inertia_below(a: sp.csc_matrix, c: float) -> int | None:
    """Number of eigenvalues of ``a`` below ``c`` (None if the factorization cannot prove it)."""
    try:
        f = factorize(a, c)
    except RuntimeError:
        return None
    f.close()
    return f.below


def solve_slice(a: sp.csc_matrix, sigma: float, ks: int, progress=None,
                deflate: np.ndarray | None = None, out=None) -> tuple[np.ndarray, np.ndarray, int | None]:
    """The ks eigenpairs of ``a`` nearest ``sigma`` (shift-invert Lanczos), sorted by value.

    :func:`lanczos` on (A − σI)⁻¹ with the factor's block size, its Ritz vectors made
    orthonormal; should it not converge within its steps (σ within round-off of an
    eigenvalue, say), ARPACK solves the slice instead.

    Returns ``(values, vectors, below)``, ``below`` being the number of
    eigenvalues of ``a`` under σ read off the same factorization (Sylvester's
    inertia; None when it cannot prove it). ``deflate`` (orthonormal
    columns, eigenvectors already found) is projected out of the operator, so
    that the pairs returned are the nearest *others*: this finds the missing
    copies of a repeated eigenvalue, which a single-vector Krylov space can miss.
    ``out(cols)``, if given, returns the (n, cols) Fortran-ordered array the vectors
    are written into (a worker's slot of shared memory: no copy of them is made).
    """
    n = a.shape[0]
    factor = factorize(a, sigma)
    below = factor.below

    def project(x):  # onto the complement of the deflated vectors
        return x if deflate is None else x - deflate @ (deflate.T @ x)

    def solve(x):
        if progress is not None:
            progress.update(1 if x.ndim == 1 else x.shape[1])
        return project(factor.solve(project(np.asarray(x, dtype=np.float64))))

    room = n - 1 - (0 if deflate is None else deflate.shape[1])
    ks = int(min(ks, room - 1))
    block = int(max(1, min(factor.block, ks // 4 or 1)))
    v0 = project(start_vector(n, block))
    try:
        got = lanczos(solve, v0, ks, max_steps=int(min(room, MAX_STEPS_FACTOR * ks + 20 + 2 * block)),
                      out=out, converged=factor.close)
        if got is not None:
            theta, v = got
            order = np.argsort(sigma + 1.0 / theta)
            return sigma + 1.0 / theta[order], v[:, order] if out is None else v, below
        log.info("slices: Lanczos at σ=%.6g did not converge in its steps; ARPACK instead", sigma)
        op = sla.LinearOperator((n, n), matvec=solve, dtype=np.float64)
        ncv = int(min(room, max(ks + 10, 2 * ks + 1)))
        w, v = sla.eigsh(a, ks, sigma=sigma, which="LM", OPinv=op, tol=0.0, ncv=ncv,
                         maxiter=max(1000, 20 * ks), v0=v0[:, 0] if v0.ndim == 2 else v0)
    finally:
        factor.close()
    order = np.argsort(w)
    v = v[:, order]
    if out is not None:
        target = out(v.shape[1])
        target[...] = v
        v = target
    return w[order], v, below


def lanczos(apply, v0: np.ndarray, ks: int, max_steps: int, tol: float = LANCZOS_TOL,
            semi: float = SEMI_ORTHOGONALITY, out=None, converged=None):
    """The ks Ritz pairs of largest |θ| of the symmetric operator ``apply``, or None.

    Block Lanczos without restarts (block size b = the columns of ``v0``; b = 1 is the
    classical one), kept semi-orthogonal (Simon 1984): each new block's overlaps with
    all earlier vectors are measured (one product with the basis), and only when one
    exceeds ``semi`` is it reorthogonalized against them (one classical Gram–Schmidt
    pass removes overlaps that small to round-off). The block after a reorthogonalization
    whose overlaps were at most :data:`SKIP_BELOW` is not measured, unless its recurrence
    cancelled most of it (:data:`SKIP_CANCELLATION`); the one after it is.
    ARPACK orthogonalizes every vector and restarts. A block costs more Krylov vectors
    than one vector for the same pairs but its solves share one pass over the factor,
    which for a supernodal factor (PARDISO) costs a third per column. Semi-orthogonality
    keeps the Ritz values accurate to working precision; the Ritz vectors come out
    orthogonal to about ``semi``, and are made orthonormal here (:func:`orthonormalize`).
    From step ks on, the block tridiagonal is diagonalized at every step (an m × m eigh, m ≤ a
    few hundred; for b = 1, :func:`_lanczos_vector` checks the tridiagonal T_m only when its
    cost model expects success); the ks values of largest
    |θ| have converged when ‖B_{j+1} Z_{last, i}‖ <= tol·|θ_i| (for θ = 1/(λ − σ) this
    bounds ‖(A − λ)y‖ by about tol·‖A‖). ``max_steps`` counts applications to one vector.

    ``converged()``, if given, is called once the pairs have converged and before their
    vectors are formed: :func:`solve_slice` frees its factor there, so that a worker never
    holds the factor, the whole Krylov basis and the Ritz vectors at once.

    Returns ``(theta, vectors (n, ks))`` sorted by decreasing |θ| (or, with ``out``, in
    increasing 1/θ order, written into ``out(ks)``), or None if not converged.
    """
    v0 = np.asarray(v0, dtype=np.float64)
    n = v0.shape[0]
    v0 = v0.reshape(n, -1)
    b = v0.shape[1]
    if b == 1:
        with _one_blas_thread():
            return _lanczos_vector(apply, v0[:, 0], ks, max_steps, tol, semi, out, converged)
    eps = np.finfo(np.float64).eps
    max_cols = int(max(b, min(max_steps, n) // b * b))
    # rows: Lanczos vectors; np.empty reserves address space only, pages are touched as used
    basis = np.empty((max_cols + b, n))
    q, _ = la.qr(v0, mode="economic")
    basis[:b] = q.T
    t = np.zeros((max_cols + b, max_cols + b))
    r_prev, m, norm_op, skip = None, 0, 0.0, False
    while m + b <= max_cols:
        w = np.ascontiguousarray(np.asarray(apply(basis[m:m + b].T), dtype=np.float64).reshape(n, b).T)  # (b, n)
        if skip:  # how much of the applied vector the recurrence cancels (see SKIP_CANCELLATION)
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
            if level > semi:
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
            if broke or np.all(res <= tol * np.abs(theta[wanted])):
                if converged is not None:
                    converged()
                if out is not None:
                    wanted = wanted[np.argsort(1.0 / theta[wanted], kind="stable")]
                return theta[wanted], _ritz_vectors(basis[:m], z[:, wanted], out)
        if broke:
            return None
    return None


_CONTROLLER: list = []


def _one_blas_thread():
    """A context in which BLAS runs on one thread. A Lanczos step's products are a few
    vectors long: a second BLAS thread saves nothing on them, and when the cores are busy
    (other processes, or two slices at once) waking it costs more than the product: the
    Gram matrix of spot's 100 pairs (2,930 × 100) took 0.15 s with two OpenBLAS threads on
    a busy machine, against 2 ms alone."""
    if not _CONTROLLER:
        from threadpoolctl import ThreadpoolController

        _CONTROLLER.append(ThreadpoolController())  # made once: listing the libraries takes ms
    return _CONTROLLER[0].limit(limits=1, user_api="blas")


def blas_threads(n: int):
    """The BLAS threads of a sparse eigen-solve on n vertices, as a context: one below
    :data:`PARALLEL_MIN_N` (all its products are small: see :func:`_one_blas_thread`),
    BLAS's own choice from there on (the parent's Gram matrix and Ritz products of many
    slices, while the workers run one thread each)."""
    return _one_blas_thread() if n < PARALLEL_MIN_N else contextlib.nullcontext()


def _lanczos_vector(apply, v0: np.ndarray, ks: int, max_steps: int, tol: float, semi: float,
                    out, converged):
    """:func:`lanczos` for one starting vector (b = 1), the case every factor of mhw takes.

    The same recurrence, measurements and reorthogonalizations as the block one, on vectors
    instead of (1, n) blocks, with two costs made proportional to what they decide:

    - the convergence check diagonalizes the tridiagonal T_m by LAPACK's tridiagonal
      divide and conquer (``stevd``: 1.2 ms against 5.5 ms for a dense ``eigh`` of T_m at
      m = 200), and runs only when the cost model :func:`_steps_to_next_check` expects it
      may succeed: about 7 checks in a slice of 60 pairs and 120–140 steps (rocker-arm,
      K = 300), where every step from ks on was checked (437 dense ``eigh`` calls, 2.5 of
      its 5.6 s). Each check is the same test as before, on every wanted pair;
    - the products are BLAS calls (``daxpy``, ``ddot``, ``dnrm2``, ``dgemv`` on the basis in
      place) on one thread (:func:`_one_blas_thread`), with no temporary n-vectors.

    The overlaps are still measured as in the block version (one pass over the basis, every
    vector but the skipped ones) and a vector is reorthogonalized against the whole basis
    when they exceed ``semi``.
    """
    n = v0.shape[0]
    eps = np.finfo(np.float64).eps
    max_cols = int(max(1, min(max_steps, n)))
    basis = np.empty((max_cols + 1, n))  # rows: Lanczos vectors (address space until touched)
    basis[0] = v0 / max(float(np.linalg.norm(v0)), 1e-300)
    alphas, betas = np.zeros(max_cols), np.zeros(max_cols)
    beta, norm_op, skip, m, next_check, applied = 0.0, 0.0, False, 0, max(ks, 1), 0.0
    last_check = None  # (step, the worst pair's residual over the tolerance) at the last check
    axpy, dot, nrm2, gemv = la.blas.daxpy, la.blas.ddot, la.blas.dnrm2, la.blas.dgemv
    while m < max_cols:
        w = np.array(apply(basis[m]), dtype=np.float64, copy=True).reshape(n)  # ours to update in place
        if skip:  # how much of the applied vector the recurrence cancels (see SKIP_CANCELLATION)
            applied = nrm2(w)
        if m:
            w = axpy(basis[m - 1], w, a=-beta)
        alpha = dot(basis[m], w)
        w = axpy(basis[m], w, a=-alpha)
        measure = not skip or applied > SKIP_CANCELLATION * nrm2(w)
        skip = False
        if measure:
            earlier = basis[:m + 1].T  # (n, m + 1), Fortran-ordered: BLAS reads it in place
            overlap = gemv(1.0, earlier, w, trans=1)  # one pass over the basis
            level = float(np.abs(overlap).max()) / max(nrm2(w), 1e-300)
            if level > semi:
                w = gemv(-1.0, earlier, overlap, beta=1.0, y=w, overwrite_y=True)
                alpha += float(overlap[m])
                skip = level <= SKIP_BELOW
        beta = nrm2(w)
        alphas[m] = alpha
        norm_op = max(norm_op, abs(alpha) + beta)
        broke = beta <= n * eps * norm_op  # an invariant subspace
        m += 1
        if not broke and m <= max_cols:
            betas[m - 1] = beta
            np.multiply(w, 1.0 / max(beta, 1e-300), out=basis[m])
        if m >= next_check or broke:
            if m == 1:
                theta, z = alphas[:1].copy(), np.ones((1, 1))
            else:
                theta, z = la.eigh_tridiagonal(alphas[:m], betas[:m - 1], lapack_driver="stevd",
                                               check_finite=False)
            wanted = np.argsort(-np.abs(theta), kind="stable")[:ks]
            excess = np.abs(z[m - 1, wanted]) * (1.0 if broke else beta) / (tol * np.abs(theta[wanted]))
            ok = excess <= 1.0
            if broke or ok.all():
                if converged is not None:
                    converged()
                if out is not None:
                    wanted = wanted[np.argsort(1.0 / theta[wanted], kind="stable")]
                return theta[wanted], _ritz_vectors(basis[:m], z[:, wanted], out)
            unconverged, worst = int(np.count_nonzero(~ok)), float(excess.max())
            log.debug("lanczos: step %d, %d of %d pairs not converged (worst %.3g× the tolerance)",
                      m, unconverged, ks, worst)
            next_check = m + _steps_to_next_check(m, unconverged, worst, last_check, ks)
            last_check = (m, worst)
        if broke:
            return None
    return None


def _steps_to_next_check(m: int, unconverged: int, worst: float, last_check, ks: int) -> int:
    """Steps from step m until the next convergence check of :func:`_lanczos_vector` (its cost
    model).

    A Ritz residual falls about geometrically with the steps: from the worst pair's residual
    (over the tolerance) at this check and at the last one (``(step, worst)``), the steps it
    still needs are extrapolated, and the next check comes after three quarters of them, so
    that it overshoots by about a quarter of the steps still to go at most; and at most
    ks // 4 steps later. Without a fall to extrapolate from, after a quarter as many steps as
    pairs not converged (each converges in about one step once its neighbours have). A check
    is a tridiagonal eigen-decomposition of T_m (O(m²)), a step a solve and a pass over the
    basis (O(m n)).
    """
    cap = max(1, ks // 4)
    if last_check is not None and last_check[1] > worst > 1.0 and m > last_check[0]:
        rate = math.log(last_check[1] / worst) / (m - last_check[0])  # per step
        return int(max(1, min(cap, math.floor(0.75 * math.log(worst) / rate))))
    return int(max(1, min(cap, unconverged // 4)))


def _ritz_vectors(basis: np.ndarray, z: np.ndarray, out) -> np.ndarray:
    """The orthonormal Ritz vectors basisᵀ z (yᵀy)^{-1/2}, (n, ks); into ``out(ks)`` if given.

    With ``out`` (a worker's slot, in the result's dtype) no (n, ks) float64 array is
    formed: a first pass over blocks of rows accumulates the Gram matrix yᵀy, a second
    writes each block of ``basisᵀ (z (yᵀy)^{-1/2})`` into the target, in its dtype.
    """
    if out is None:
        return orthonormalize(basis.T @ z)
    target = out(z.shape[1])
    n, rows = basis.shape[1], 32768
    g = np.zeros((z.shape[1], z.shape[1]))
    for start in range(0, n, rows):
        y = basis[:, start:start + rows].T @ z
        g += y.T @ y
    w, e = la.eigh((g + g.T) * 0.5, check_finite=False)
    zf = z @ ((e / np.sqrt(w)) @ e.T)
    for start in range(0, n, rows):
        target[start:start + rows] = basis[:, start:start + rows].T @ zf
    return target


def rayleigh_ritz(a: sp.spmatrix, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormalize the columns of ``y`` and diagonalize ``a`` on their span."""
    q, _ = la.qr(y, mode="economic", overwrite_a=False, check_finite=False)
    h = q.T @ (a @ q)
    w, z = la.eigh((h + h.T) * 0.5, check_finite=False)
    return w, q @ z


def orthonormalize(y: np.ndarray, gram: np.ndarray | None = None) -> np.ndarray:
    """``y (yᵀy)^{-1/2}``: the orthonormal columns nearest to nearly orthonormal ``y``.

    For Ritz vectors orthogonal to about 1e-11 (a semi-orthogonal Lanczos basis)
    this moves each by about its overlaps and so keeps the residuals; two
    products of n × k by k × k (one if ``gram`` = yᵀy is given), a fraction of
    a Rayleigh–Ritz step.
    """
    g = y.T @ y if gram is None else gram
    w, z = la.eigh((g + g.T) * 0.5, check_finite=False)
    return y @ ((z / np.sqrt(w)) @ z.T)


def start_vector(n: int, block: int = 1) -> np.ndarray:
    """The Krylov starting vector (n,), or block (n, b), of every shift-invert solve: fixed,
    so that results repeat.

    ARPACK's own default draws from a random stream that persists between calls,
    so a solve's result would depend on what ran before it in the process.
    """
    rng = np.random.default_rng(20120)
    return rng.standard_normal(n) if block == 1 else rng.standard_normal((n, block))


#: A worker process's state, inherited from the parent when the pool forks it
#: (:func:`_init_worker`): the matrix, and the shared buffer the slices' vectors come back in.
_WORKER: dict = {}


def _init_worker(a: sp.csc_matrix, buffer, slot_cols: int, dtype=np.float64, parent: int | None = None) -> None:
    """Keep the parent's matrix and buffer, and limit BLAS to one thread for the worker's life
    (the workers share the cores). The worker dies with ``parent`` however it dies and ignores the
    stop signals, which its parent answers by ending it (:mod:`mhw._stop`)."""
    from threadpoolctl import threadpool_limits

    if parent is not None:
        _stop.tie_to_parent(parent)
        _stop.ignore_in_worker()

    _WORKER.update(a=a, buffer=buffer, slot_cols=slot_cols, dtype=np.dtype(dtype), blas=threadpool_limits(1))


def _slot(buffer, n: int, slot: int, slot_cols: int, cols: int, dtype=np.float64) -> np.ndarray:
    """The (n, cols) view of slot ``slot`` of the shared buffer (slots of n × slot_cols of dtype)."""
    size = np.dtype(dtype).itemsize
    return np.ndarray((n, cols), dtype=dtype, buffer=buffer, offset=slot * n * slot_cols * size, order="F")


def _slice_task(args: tuple) -> tuple:
    """One slice in a worker process (:func:`_init_worker`).

    The vectors go back through the worker's slot of the shared buffer (pickling
    tens of megabytes through a pipe costs about 0.05 s per slice); a slice
    larger than a slot sends them pickled.
    """
    sigma, ks, slot = args
    a = _WORKER["a"]
    n, slot_cols = a.shape[0], _WORKER["slot_cols"]

    def into_slot(cols: int) -> np.ndarray:  # the vectors are formed in the slot itself
        if cols > slot_cols:
            return np.empty((n, cols), order="F", dtype=_WORKER["dtype"])  # too large for a slot: pickled
        return _slot(_WORKER["buffer"], n, slot, slot_cols, cols, _WORKER["dtype"])

    try:
        w, v, below = solve_slice(a, sigma, ks, out=into_slot)
    except Exception as exc:  # sent back as text: an exception may not survive pickling
        return "error", f"{type(exc).__name__}: {exc}"
    return "ok", (w, None if v.shape[1] <= slot_cols else v, below)


def slice_pairs(n: int, dtype=np.float64) -> int:
    """Pairs per slice for an n-vertex operator: :data:`KS`; for float32 vectors
    :data:`KS_LARGE` from :data:`LARGE_N` vertices on."""
    return KS_LARGE if n >= LARGE_N and np.dtype(dtype) == np.float32 else KS


def slice_workers(n: int) -> int:
    """How many slices run at once: ``MHW_WORKERS``, else the cores for n >= PARALLEL_MIN_N.

    Worker processes are forked (POSIX only), so the matrix is not re-imported;
    where fork is unavailable, and inside a daemonic worker process (a Dask worker),
    the slices run one after the other in this process.
    """
    import multiprocessing as mp

    if mp.current_process().daemon:
        # a daemonic process (a Dask or multiprocessing worker) may not have children:
        # the slices run one after the other in it
        return 1
    wanted = requested_count("MHW_WORKERS")
    if wanted is None:
        wanted = 2 if n >= PARALLEL_MIN_N else 1
    if "fork" not in mp.get_all_start_methods():
        return 1
    return int(max(1, min(wanted, available_cores())))


class ForkedSlices:
    """Slices in forked worker processes; their vectors come back through a shared buffer.

    The runner interface of :func:`sliced_pairs` (another is ``mhw.batch.collection``'s, which
    runs slices as Dask tasks): ``workers``, ``slice(sigma, size, slot)`` and
    ``count(cut)`` return futures, ``gather(futures)`` their results, ``unpack`` a
    slice's result as (values, vectors, below), ``release(slot)`` once nothing reads a
    slot's vectors any more, and ``close()``.
    """

    def __init__(self, a: sp.csc_matrix, workers: int, ks: int, dtype=np.float64) -> None:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        self.workers, self.n, self.ks, self.dtype = workers, a.shape[0], ks, np.dtype(dtype)
        # anonymous, shared with the forked workers; in the dtype of the result, which the
        # workers write their vectors in (float32 slots are half the memory)
        self.buffer = mmap.mmap(-1, workers * self.n * ks * self.dtype.itemsize)
        self.pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("fork"), initializer=_init_worker,
                                        initargs=(a, self.buffer, ks, self.dtype, os.getpid()))
        self._abandoned = False
        _stop.track_processes(self, self._pids)

    def _pids(self) -> list[int]:
        return [p.pid for p in self._processes()]

    def _processes(self) -> list:
        return list((getattr(self.pool, "_processes", None) or {}).values())

    def _submit(self, *args):
        # the workers are forked by the first submit: with the stop signals blocked until they
        # ignore them, and tied to this process (_init_worker)
        with warnings.catch_warnings(), _stop.signals_blocked():
            # Python >= 3.12 warns about fork() in a process with threads (here BLAS's own);
            # the workers only run numpy/scipy code, whose BLAS re-initializes itself after fork
            warnings.filterwarnings("ignore", message=".*multi-threaded.*fork", category=DeprecationWarning)
            return self.pool.submit(*args)

    def slice(self, sigma: float, size: int, slot: int):
        return self._submit(_slice_task, (sigma, size, slot))

    def count(self, cut: float):
        return self._submit(_count_task, cut)

    def release(self, slot: int) -> None:
        """Give a slot's memory back to the system (its pages read as zeros until written again).

        A slot is written once per round and copied out by the parent; held until the next
        round writes it, the slots would be part of the peak, which comes at a round's last
        solves (0.38 GB of float32 slices of 60 pairs at 800K vertices, two workers).
        """
        size = self.n * self.ks * self.dtype.itemsize
        page = mmap.PAGESIZE
        start = -(-slot * size // page) * page  # whole pages inside the slot
        stop = (slot + 1) * size // page * page
        if self.buffer is not None and stop > start and hasattr(mmap, "MADV_REMOVE"):
            with contextlib.suppress(OSError):
                self.buffer.madvise(mmap.MADV_REMOVE, start, stop - start)

    @staticmethod
    def gather(futures: list) -> list:
        return [f.result() for f in futures]

    def unpack(self, value: tuple, slot: int) -> tuple:
        w, v, below = value
        if v is None:  # a view of the slot, valid until the slot's next slice (see _cover)
            v = _slot(self.buffer, self.n, slot, self.ks, w.size, self.dtype)
        return w, v, below

    def abandon(self) -> None:
        """The slices under way are not needed (an interrupt, a failure): :meth:`close` ends the workers
        without waiting for them."""
        self._abandoned = True

    def close(self) -> None:
        """End the workers, within a bounded time whatever they are doing (:func:`mhw._stop.end_processes`:
        an idle worker ends by itself, a busy or abandoned one is terminated, then killed)."""
        processes, manager = self._processes(), getattr(self.pool, "_executor_manager_thread", None)
        self.pool.shutdown(wait=False, cancel_futures=True)
        _stop.end_processes(processes, 0.0 if self._abandoned else _stop.JOIN_TIMEOUT)
        if manager is not None:
            manager.join(_stop.JOIN_TIMEOUT)
        _stop.track_processes(self, None)
        # the buffer is not closed here: slices unpacked from it are views of it, and it is
        # freed (unmapped) with the last of them
        self.buffer = None


#: A function (a, ks) -> runner or None that :func:`sliced_pairs` asks first (see :func:`slices_on`).
_RUNNER: contextvars.ContextVar = contextvars.ContextVar("mhw_slice_runner", default=None)


@contextlib.contextmanager
def slices_on(factory):
    """Within the block, :func:`sliced_pairs` runs its slices on ``factory(a, ks)``'s runner.

    ``factory`` returns a runner (see :class:`ForkedSlices`) or None (then the slices run
    as without it). Per thread: ``mhw.batch.collection`` uses it to send a large mesh's slices
    to the Dask cluster the mesh's own task runs on.
    """
    token = _RUNNER.set(factory)
    try:
        yield
    finally:
        _RUNNER.reset(token)


class SlicingUnproven(SolverError):
    """Spectrum slicing could not prove its pairs complete (the caller solves in one piece)."""


def sliced_pairs(a: sp.csc_matrix, k: int, *, area: float | None = None, ks: int | None = None,
                 workers: int | None = None, progress=None,
                 dtype=np.float64) -> tuple[np.ndarray, np.ndarray, dict]:
    """The k smallest eigenpairs of the symmetric PSD ``a`` (connected) by spectrum slicing.

    The slices are placed in rounds of ``workers`` slices that run at once
    (:func:`slice_workers`; :func:`_cover`). The first slice sits near the middle
    of the ks smallest values as Weyl's law N(λ) ≈ area·λ/4π places them
    (``area`` being the total mass, n by default), low enough to reach below 0;
    every next shift is placed from the eigenvalue density the latest slice
    measured. The stitched pairs are proven complete by one inertia count
    (:func:`_proof_point`); a pair found missing is found by a deflated slice
    (:func:`_fill_missing`).

    The vectors are stitched straight into one (n, k + a few) array of ``dtype`` as the
    slices come in (:class:`_Stitched`): nothing but the slots the workers send their
    vectors through and that array holds them.

    Returns ``(values, vectors, report)``; raises :class:`SlicingUnproven` when the
    result cannot be proven complete.
    """
    n = a.shape[0]
    ks = int(min(slice_pairs(n, dtype) if ks is None else ks, max(2, n // 4)))
    area = float(n if area is None else area)
    factory = _RUNNER.get() if workers is None else None
    pool = factory(a, ks) if factory is not None else None
    if pool is not None:
        workers = pool.workers
    else:
        workers = slice_workers(n) if workers is None else max(1, int(workers))
        pool = ForkedSlices(a, workers, ks, dtype) if workers > 1 else None
    try:
        results, kept = _cover(a, k, ks, area, workers, pool, progress, dtype)
        values, vectors = kept.values(), kept.vectors()
        cut, count = _proof_point(results, values, k, kept.covered)
        if cut is None:
            raise SlicingUnproven("no gap above the k-th value to place the proving count in")
        # the count at the cut (one factorization) runs in a worker while the parent checks
        # the vectors' orthogonality, on the bet that the count will agree
        pending = pool.count(cut) if count is None and pool is not None else None
        first = _first_k(a, values, vectors, k)
        if count is None and pending is not None:
            try:
                count = pool.gather([pending])[0]
            except Exception as exc:  # a worker that died: the count is made here instead
                log.warning("slices: the count in a worker failed (%s)", exc)
        if count is None:
            count = inertia_below(a, cut)
    except BaseException:  # KeyboardInterrupt, mhw._stop.Stopped, a failure: the workers end now
        if isinstance(pool, ForkedSlices):
            pool.abandon()
        raise
    finally:
        if pool is not None:
            pool.close()
    if count is None:
        raise SlicingUnproven(f"the inertia count at {cut:.6g} needed off-diagonal pivots")
    if count != int(np.sum(values < cut)):
        # a pair was missed (one copy of a repeated eigenvalue): the counts every slice read
        # off its own factorization locate the interval that lacks it
        marks = [(sg, results[sg][2]) for sg in sorted(results) if sg < cut]
        if any(c is None for _, c in marks):
            raise SlicingUnproven("a slice's factorization could not count its interval")
        below_cut = int(np.sum(values < cut))
        if below_cut > vectors.shape[1]:
            raise SlicingUnproven("more values below the proving cut than vectors kept")
        filled = _fill_missing(a, values[:below_cut], np.asarray(vectors[:, :below_cut], dtype=np.float64),
                               [(-np.inf, 0)] + marks + [(cut, count)], progress)
        if filled is None:
            raise SlicingUnproven("the pairs found do not match the inertia counts")
        first = _first_k(a, filled[0], np.asarray(filled[1], dtype=dtype), k)
    return first[0], first[1], {"solver": "slices", "slices": len(results), "workers": workers}


def _cover(a, k: int, ks: int, area: float, workers: int, pool, progress, dtype=np.float64):
    """Rounds of slices until their intervals cover the k smallest values: ``(results, kept)``.

    ``results`` maps each shift σ to its (values, None, below): the vectors go into
    ``kept`` (:class:`_Stitched`) as soon as a slice's part of the cover is known, and
    are not kept otherwise. A misplaced slice leaves a gap, which the next round fills.
    """
    density = area / (4 * math.pi)  # eigenvalues per unit λ, until a slice has measured it
    results: dict[float, tuple] = {}
    kept = _Stitched(a.shape[0], k, dtype)
    waiting: dict[float, tuple] = {}  # slices above a gap, with their vectors
    boost = 1  # doubles while rounds add nothing: a slice inside one cluster of equal values
    for _round in range(2 * math.ceil(k / ks) + 8):
        plan = _plan_round(results, kept.covered, kept.total, k, ks, density, workers, boost, a.shape[0])
        try:
            solved = _run_round(a, plan, pool, progress)
        except RuntimeError as exc:
            raise SlicingUnproven(f"slicing failed ({exc})") from None
        for sg, (w, v, below) in solved.items():
            results[sg] = (w, None, below)
            waiting[sg] = (w, v)
        w = solved[max(solved)][0]
        width = float(w.max() - max(float(w.min()), 0.0))
        if w.size > 1 and width > 1e-6 * float(np.abs(w).max()):
            density = (w.size - 1) / width
        before = kept.total
        done = kept.take(waiting, k)
        if not done:
            for sg, (w_, v_) in waiting.items():  # the slots are reused by the next round
                if not v_.flags.owndata:
                    waiting[sg] = (w_, np.array(v_, order="F"))
        if pool is not None and len(plan) > 1:  # what the slots held is copied (_run_round)
            solved.clear()
            for slot in range(len(plan)):
                pool.release(slot)
        if done:
            return results, kept
        # no progress above 0: the slices saw one cluster only (below 0 a definite slice helps)
        boost = 1 if kept.total > before or kept.covered <= 0 else min(2 * boost, 8)
        log.info("slices: covered up to λ=%.6g (%d pairs)", kept.covered, kept.total)
    raise SlicingUnproven(f"the slices did not cover the {k} smallest values in their rounds")


#: Columns beyond k that :class:`_Stitched` keeps (copies of λ_k's cluster, for the proof).
EXTRA_COLUMNS = 8
#: Float64 pairs whose overlap exceeds this are orthonormalized together by :func:`_first_k`.
#: It was 3e-11: homer's K = 150 bases then had M-orthonormality floors of 1e-11 to 1e-10 from
#: run to run, and notebook 06's MHW signature at its coarsest scale fell just short of 1e-3
#: there; at 1e-12 the floors are 7e-12 to 1.2e-11.
STITCH_OVERLAP = 1e-12


class _Stitched:
    """The cover of [0, ...) by the slices' intervals, stitched into one array as it grows.

    Each slice holds every eigenvalue of (σ − r, σ + r), r being its farthest value.
    From the slices that reach down to what is covered, the one reaching highest
    contributes its values in [covered, σ + r − tol) (greedy interval cover; a slice
    that reaches neither down nor up adds nothing and is dropped). Its vectors are
    copied into one (n, k + EXTRA_COLUMNS) array of the requested dtype; columns past
    that width (the rest of the last slice, which the proof may need when λ_k's cluster
    extends beyond it) go to an overflow list.
    """

    def __init__(self, n: int, k: int, dtype) -> None:
        self._array = np.empty((n, k + EXTRA_COLUMNS), order="F", dtype=dtype)
        self._values: list[np.ndarray] = []
        self._overflow: list[np.ndarray] = []
        self.covered, self.total = 0.0, 0

    @staticmethod
    def _span(sigma: float, w: np.ndarray) -> tuple[float, float]:
        r = float(np.abs(w - sigma).max())
        tol = 1e-8 * max(abs(sigma + r), float(np.abs(w).max()), 1e-300)
        return sigma - r, sigma + r - tol

    def take(self, waiting: dict, k: int) -> bool:
        """Commit what the waiting slices add to the cover; True once it holds more than k
        values with a gap above the k-th (:func:`_gap_after`)."""
        while True:
            spans = {sg: self._span(sg, w) for sg, (w, _) in waiting.items()}
            for sg in [sg for sg, (_, top) in spans.items() if top <= self.covered]:
                del waiting[sg]  # entirely inside what is covered: nothing to add
            reach = [sg for sg in waiting if spans[sg][0] <= self.covered < spans[sg][1]]
            if not reach:
                return False  # nothing proves there is no eigenvalue above `covered`
            best = max(reach, key=lambda sg: spans[sg][1])
            (w, v), top = waiting.pop(best), spans[best][1]
            take = (w >= (self.covered if self.total else -np.inf)) & (w < top)
            self._put(w[take], v, np.flatnonzero(take))
            self.covered = top
            if self.total > k and _gap_after(self.values(), k):
                return True

    def _put(self, w: np.ndarray, v: np.ndarray, cols: np.ndarray) -> None:
        start, width = self.total, self._array.shape[1]
        self._values.append(w)
        self.total += int(w.size)
        if not cols.size:
            return
        block = v[:, cols[0]:cols[-1] + 1]  # a slice's picks are consecutive: copied once
        inside = max(0, min(block.shape[1], width - start))
        self._array[:, start:start + inside] = block[:, :inside]
        if inside < block.shape[1]:
            self._overflow.append(np.array(block[:, inside:], dtype=self._array.dtype, order="F"))

    def values(self) -> np.ndarray:
        return np.concatenate(self._values) if self._values else np.zeros(0)

    def vectors(self) -> np.ndarray:
        """The stitched vectors, (n, min(total, k + EXTRA_COLUMNS)) (a view), plus any overflow."""
        width = min(self.total, self._array.shape[1])
        if not self._overflow:
            return self._array[:, :width]
        return np.concatenate([self._array[:, :width]] + self._overflow, axis=1)


def _count_task(cut: float) -> int | None:
    """An inertia count in a worker process (:func:`_init_worker`)."""
    return inertia_below(_WORKER["a"], cut)


def _first_k(a, values: np.ndarray, vectors: np.ndarray, k: int):
    """The first k pairs, made orthonormal where two slices left them only nearly so.

    Two pairs found by two slices are orthogonal only to about residual/gap.
    Those with an overlap above 1e-12 (float64; 1e-6 for float32 vectors, whose own
    rounding is 6e-8) are orthonormalized together (:func:`orthonormalize`, from the
    Gram matrix, computed in float64 in blocks of rows), in float64 and in place: each
    moves by about its overlap δ, so its residual grows by about δ·gap, the residual
    it had. An overlap above 0.1 (two slices that found nearly the same vector) gets a
    Rayleigh–Ritz step on the span instead.
    """
    values, vectors = values[:k].copy(), vectors[:, :k]
    if not vectors.flags.f_contiguous:
        vectors = np.asfortranarray(vectors)
    gram = _gram(vectors)
    level = STITCH_OVERLAP if vectors.dtype == np.float64 else 1e-6
    off = np.abs(gram - np.eye(k)) > level
    if off.any():
        idx = np.flatnonzero(off.any(axis=0))
        sub = gram[np.ix_(idx, idx)]
        cols = np.asarray(vectors[:, idx], dtype=np.float64)
        if np.abs(sub - np.eye(idx.size)).max() > 0.1:
            values[idx], cols = rayleigh_ritz(a, cols)
            vectors[:, idx] = cols
            order = np.argsort(values, kind="stable")
            if np.any(order != np.arange(k)):
                values, vectors = values[order], np.asfortranarray(vectors[:, order])
        else:
            vectors[:, idx] = orthonormalize(cols, sub)
    return values, vectors


def _gram(y: np.ndarray, rows: int = 65536) -> np.ndarray:
    """yᵀy in float64 by BLAS syrk (one triangle: half the flops of a product), in blocks of
    rows for float32 columns (they are not upcast all at once)."""
    syrk = la.get_blas_funcs("syrk", dtype=np.float64)
    if y.dtype == np.float64:
        upper = syrk(1.0, np.asfortranarray(y), trans=1)
    else:
        upper = np.zeros((y.shape[1], y.shape[1]), order="F")
        for start in range(0, y.shape[0], rows):
            block = np.asfortranarray(y[start:start + rows], dtype=np.float64)
            upper = syrk(1.0, block, trans=1, beta=1.0, c=upper, overwrite_c=True)
    return np.triu(upper) + np.triu(upper, 1).T


def _proof_point(results: dict, values: np.ndarray, k: int, covered: float):
    """Where the stitched values are proven complete: ``(c, count below c or None)``.

    The proof is a count of the eigenvalues below some c above λ_k that equals
    the number found below c: at a slice's own shift (its count is free) if one
    lies above λ_k inside the covered part, else at a cut in the first gap above
    λ_k (:func:`_gap_after`), whose count takes one more factorization
    (count None). ``(None, None)`` when there is no such gap.
    """
    for sigma in sorted(results):
        below = results[sigma][2]
        if below is None or sigma <= values[k - 1] or sigma >= covered:
            continue
        if np.min(np.abs(values - sigma)) > 1e-8 * abs(sigma):
            return sigma, below
        break
    j = _gap_after(values, k)
    if j is None:
        return None, None
    return float(values[j - 1] + 0.5 * (values[j] - values[j - 1])), None


def complete_by_inertia(a: sp.csc_matrix, values: np.ndarray, vectors: np.ndarray, progress=None):
    """Prove that k pairs from one shift-invert solve are the k smallest; find any it missed.

    ``values`` (sorted) and ``vectors`` (orthonormal) are k genuine eigenpairs
    of the symmetric PSD ``a``. Lanczos with one starting vector can miss a copy
    of a repeated eigenvalue (meshes with symmetries have exact multiplicities)
    and return the next value in its place, which no residual reveals. One
    Sylvester count at c, a tenth of the mean spacing above λ_k, settles it: if it equals
    k, nothing was missed; if it is larger, the pairs below c not found yet
    are found with the found ones deflated (:func:`_fill_missing`), and the k
    smallest of all are returned. Returns ``(values, vectors, missed)``,
    ``missed`` being how many of the k were not among the pairs given, or None
    when the counts cannot be reconciled (fewer eigenvalues than pairs found).
    """
    k = values.size
    spacing = float(values[-1] - values[0]) / max(k - 1, 1)  # Weyl: about even on a surface
    if k < 2 or spacing <= 0:
        return values, vectors, 0  # one pair: 0, the smallest value of a PSD connected operator
    for nudge in (0.1, 0.07):  # just above λ_k: rarely another eigenvalue in between
        cut = float(values[-1] + nudge * spacing)
        count = inertia_below(a, cut)
        if count is not None:
            break
    else:
        log.warning("the eigenpairs could not be checked by an inertia count")
        return values, vectors, 0
    if count == k:
        return values, vectors, 0
    filled = _fill_missing(a, values, vectors, [(-np.inf, 0), (cut, count)], progress)
    if filled is None:
        return None
    values, vectors, new = filled
    missed = int(np.sum(new[:k]))
    if missed:
        log.info("the shift-invert solve had missed %d pair(s), found by a deflated solve", missed)
    return _first_k(a, values, vectors, k) + (missed,)


def _fill_missing(a, values: np.ndarray, vectors: np.ndarray, marks: list, progress):
    """Complete (values, vectors) below the last mark, from Sylvester counts at the marks.

    ``marks`` are ascending (σ, number of eigenvalues below σ). In every interval
    between two marks that holds fewer found values than its counts say, a
    slice at its middle with all pairs found so far deflated returns the
    nearest others, which are the missing ones (the interval's own values are
    nearer than any outside it). Up to four rounds (two lost copies of one
    value can need two). Returns (values, vectors, new) sorted, ``new`` marking
    the pairs added, or None when the counts cannot be reconciled.
    """
    new = np.zeros(values.size, dtype=bool)
    for attempt in range(5):
        gaps = []
        for (lo, c_lo), (hi, c_hi) in zip(marks[:-1], marks[1:], strict=True):
            missing = (c_hi - c_lo) - int(np.sum((values >= lo) & (values < hi)))
            if missing < 0 or missing > max(8, (c_hi - c_lo) // 2):
                # more found than exist, or more missing than lost copies explain: not repairable
                log.warning("slices: %d pairs counted in [%.6g, %.6g), %d found", c_hi - c_lo, lo, hi,
                            c_hi - c_lo - missing)
                return None
            if missing:
                gaps.append((lo, hi, missing))
        if not gaps:
            return values, vectors, new
        if attempt == 4:
            return None
        repaired = []
        for lo, hi, missing in gaps:
            mu = 0.5 * (max(lo, 0.0) + hi)
            log.info("slices: %d pair(s) missing in [%.6g, %.6g); a deflated slice at %.6g",
                     missing, lo, hi, mu)
            try:
                w, v, _ = solve_slice(a, mu, missing + 4, progress, deflate=vectors)
            except (RuntimeError, sla.ArpackError) as exc:
                log.warning("slices: the deflated slice failed (%s)", exc)
                return None
            take = (w >= lo) & (w < hi)
            repaired.append((w[take], v[:, take]))
        values = np.concatenate([values] + [w for w, _ in repaired])
        vectors = np.concatenate([vectors] + [v for _, v in repaired], axis=1)
        new = np.concatenate([new] + [np.ones(w.size, dtype=bool) for w, _ in repaired])
        order = np.argsort(values, kind="stable")
        values, vectors, new = values[order], vectors[:, order], new[order]
    return None


def _plan_round(results: dict, covered: float, total: int, k: int, ks: int, density: float,
                workers: int, boost: int, n: int) -> list[tuple[float, int]]:
    """The (σ, pairs) of the next round's slices, placed upwards from ``covered``.

    ``boost`` multiplies the pairs per slice after a round that added nothing:
    its slices saw only one cluster of (numerically) equal values, which a
    slice can take only whole, with a value beyond it.
    """
    missing = max(k + 1 - total, 1)
    new_per_slice = (1 - OVERLAP) * ks
    count = int(max(1, min(workers, math.ceil((missing + 3) / new_per_slice))))
    size = int(min(ks, max(MIN_KS, math.ceil((missing + 3) / ((1 - OVERLAP) * count)))))
    size = int(min(size * boost, max(2, n // 4)))
    plan, lower = [], max(covered, 0.0)
    for _ in range(count):
        if not results and not plan:
            # the first slice near the middle of the smallest values (from Weyl's law), low
            # enough that its interval reaches below 0 by OVERLAP: two-sided, it converges
            # like the others (a slice at 0 has the clustered values 1/λ to resolve)
            sigma = (0.5 - OVERLAP) * size / density
            top = (1 - OVERLAP) * size / density
        elif lower <= 0 and not plan:
            # the centred slice did not reach down to 0 (a wide gap above λ = 0): a slice just
            # below 0, where A − σI is definite, holds the smallest values whatever the gaps
            sigma = -1e-6 * size / density
            top = size / density
        else:
            half = 0.5 * size / density
            sigma = lower + (1 - 2 * OVERLAP) * half
            top = sigma + half
        plan.append((sigma, size))
        lower = top
    return plan


def _run_round(a: sp.csc_matrix, plan: list, pool, progress) -> dict:
    """Solve the planned slices, at once on the runner ``pool`` if there is one.

    Returns {σ: (values, vectors, below)}.
    """
    if pool is None or len(plan) == 1:
        out = {}
        for sigma, size in plan:
            try:
                out[sigma] = solve_slice(a, sigma, size, progress)
            except (RuntimeError, sla.ArpackError) as exc:
                raise RuntimeError(f"slice at {sigma:.6g}: {exc}") from None
        return out
    futures = [pool.slice(sigma, size, slot) for slot, (sigma, size) in enumerate(plan)]
    out = {}
    for slot, ((sigma, _), (status, value)) in enumerate(zip(plan, pool.gather(futures), strict=True)):
        if status != "ok":
            raise RuntimeError(f"slice at {sigma:.6g}: {value}")
        w, v, below = pool.unpack(value, slot)
        out[sigma] = w, v, below
        if progress is not None:
            progress.update(int(2.25 * w.size))  # about the solves a slice's Lanczos takes
    return out


def _gap_after(values: np.ndarray, k: int) -> int | None:
    """The smallest j >= k with a true gap between values[j-1] and values[j], or None.

    A count between two copies of a repeated eigenvalue (equal to round-off) is
    meaningless, so the proving cut goes into the first gap at or above λ_k
    wider than 1e-8 relative: the whole cluster that λ_k belongs to is proven.
    """
    if values.size <= k:
        return None
    scale = 1e-8 * np.maximum(np.abs(values[k:]), 1e-300)
    wide = np.flatnonzero(values[k:] - values[k - 1:-1] > scale)
    return int(k + wide[0]) if wide.size else None
