"""One slice: the eigenpairs of A nearest a shift σ, by semi-orthogonal shift-invert Lanczos.

:func:`solve_slice` factors A − σI once (:mod:`mhw.spectral.factor`, which also gives the number of
eigenvalues below σ) and runs :func:`lanczos` on (A − σI)⁻¹: the three-term recurrence without
restarts, each new vector reorthogonalized against the whole basis only when its measured overlap
with it has grown past :data:`SEMI_ORTHOGONALITY` (Simon 1984), where ARPACK orthogonalizes every
vector and restarts. Its Ritz vectors are made orthonormal (:func:`orthonormalize`); should the
recurrence not converge within its steps, ARPACK solves the slice instead. Pairs that separate
solves found are made orthonormal together by :func:`orthonormal_first_k` (Rayleigh–Ritz where two
solves found nearly the same vector).

Every shift-invert solve starts from the same vector (:func:`start_vector`), so that results repeat.
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from mhw.spectral.factor import factorize

log = logging.getLogger("mhw")

__all__ = ["lanczos", "solve_slice", "factor_at", "start_vector", "orthonormalize", "rayleigh_ritz",
           "orthonormal_first_k", "one_blas_thread"]

#: A slice's Lanczos stops when its Ritz pairs have relative residuals below LANCZOS_TOL
#: (about ‖(A − λ)y‖ / ‖A‖), or gives up after MAX_STEPS_FACTOR·ks + 22 steps (ARPACK then).
LANCZOS_TOL = 1e-12
MAX_STEPS_FACTOR = 4
#: A Lanczos vector is reorthogonalized when its overlap with an earlier one exceeds this.
SEMI_ORTHOGONALITY = 1e-11
#: After a reorthogonalization whose overlap was at most SKIP_BELOW, the next vector is not
#: measured, unless the recurrence cancelled more than SKIP_CANCELLATION of the vector the
#: operator returned (‖OP q‖ / ‖w‖ larger). Shift-invert Lanczos loses orthogonality by orders of
#: magnitude per step, so the vector right after a reorthogonalization is still below
#: SEMI_ORTHOGONALITY and the one after it is measured (and reorthogonalized): each skip saves a
#: pass over the Krylov basis, which costs about as much as a solve when two slices share the
#: memory bus. Cancellation makes a vector lose more, as near an eigenvalue (the first slice of
#: tests/spectral/test_slicing.py::test_slices_match_dense_lapack), where such a vector is measured
#: after all. ``python benchmarks/bench_slicing.py`` measures the overlaps, the residuals and the
#: time with and without skipping (figures in benchmarks/README.md).
SKIP_BELOW = 1e-8
SKIP_CANCELLATION = 4.0
#: Float64 pairs whose overlap exceeds this are orthonormalized together by
#: :func:`orthonormal_first_k`, so that a stitched basis is about as orthonormal as one solve's:
#: its M-orthonormality floor limits the accuracy the signatures can reach at their coarsest
#: scales (benchmarks/README.md, figures behind constants).
STITCH_OVERLAP = 1e-12
#: The seed of :func:`start_vector`.
START_SEED = 20120


def factor_at(a: sp.csc_matrix, sigma: float) -> tuple[Callable[[np.ndarray], np.ndarray], int | None]:
    """``(solve, below)`` for A − σI: a solve function and the number of eigenvalues below σ.

    One factorization (:func:`mhw.spectral.factor.factorize`: PARDISO or SuperLU); ``below`` is
    Sylvester's inertia read off it, None when it cannot prove the count. RuntimeError
    if A − σI is singular to working precision.
    """
    f = factorize(a, sigma)
    return f.solve, f.below


def start_vector(n: int) -> np.ndarray:
    """The Krylov starting vector (n,) of every shift-invert solve: fixed, so that results repeat.

    ARPACK's own default draws from a random stream that persists between calls,
    so a solve's result would depend on what ran before it in the process.
    """
    return np.random.default_rng(START_SEED).standard_normal(n)


def solve_slice(a: sp.csc_matrix, sigma: float, ks: int, progress: Any = None,
                deflate: np.ndarray | None = None,
                out: Callable[[int], np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, int | None]:
    """The ks eigenpairs of ``a`` nearest ``sigma`` (shift-invert Lanczos), sorted by value.

    :func:`lanczos` on (A − σI)⁻¹, its Ritz vectors made orthonormal; should it not converge
    within its steps (σ within round-off of an eigenvalue, say), ARPACK solves the slice instead.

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

    def project(x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        # onto the complement of the deflated vectors
        return x if deflate is None else x - deflate @ (deflate.T @ x)

    def solve(x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        if progress is not None:
            progress.update(1 if x.ndim == 1 else x.shape[1])
        return project(factor.solve(project(np.asarray(x, dtype=np.float64))))

    room = n - 1 - (0 if deflate is None else deflate.shape[1])
    ks = int(min(ks, room - 1))
    v0 = project(start_vector(n))
    try:
        got = lanczos(solve, v0, ks, max_steps=int(min(room, MAX_STEPS_FACTOR * ks + 22)),
                      out=out, converged=factor.close)
        if got is not None:
            theta, v = got
            order = np.argsort(sigma + 1.0 / theta)
            return sigma + 1.0 / theta[order], v[:, order] if out is None else v, below
        log.info("slices: Lanczos at σ=%.6g did not converge in its steps; ARPACK instead", sigma)
        op = sla.LinearOperator((n, n), matvec=solve, dtype=np.float64)
        ncv = int(min(room, max(ks + 10, 2 * ks + 1)))
        w, v = sla.eigsh(a, ks, sigma=sigma, which="LM", OPinv=op, tol=0.0, ncv=ncv,
                         maxiter=max(1000, 20 * ks), v0=v0)
    finally:
        factor.close()
    order = np.argsort(w)
    v = v[:, order]
    if out is not None:
        target = out(v.shape[1])
        target[...] = v
        v = target
    return w[order], v, below


def lanczos(apply: Callable[[np.ndarray], np.ndarray], v0: np.ndarray, ks: int, max_steps: int,
            tol: float = LANCZOS_TOL, semi: float = SEMI_ORTHOGONALITY,
            out: Callable[[int], np.ndarray] | None = None,
            converged: Callable[[], object] | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """The ks Ritz pairs of largest |θ| of the symmetric operator ``apply``, or None.

    Lanczos from the vector ``v0`` (n,) without restarts, kept semi-orthogonal (Simon 1984):
    each new vector's overlaps with all earlier ones are measured (one pass over the basis),
    and only when one exceeds ``semi`` is it reorthogonalized against them (one classical
    Gram–Schmidt pass removes overlaps that small to round-off). The vector after a
    reorthogonalization whose overlaps were at most :data:`SKIP_BELOW` is not measured, unless
    its recurrence cancelled most of it (:data:`SKIP_CANCELLATION`); the one after it is.
    Semi-orthogonality keeps the Ritz values accurate to working precision; the Ritz vectors
    come out orthogonal to about ``semi``, and are made orthonormal here (:func:`orthonormalize`).
    ``max_steps`` counts applications of the operator.

    Two costs are made proportional to what they decide:

    - the convergence check diagonalizes the tridiagonal T_m by LAPACK's tridiagonal divide and
      conquer (``stevd``), and runs only when the cost model :func:`_steps_to_next_check` expects
      it may succeed. The ks values of largest |θ| have converged when
      β_m |z_{m, i}| <= tol·|θ_i| (for θ = 1/(λ − σ) this bounds ‖(A − λ)y‖ by about tol·‖A‖);
    - the products are BLAS calls (``daxpy``, ``ddot``, ``dnrm2``, ``dgemv`` on the basis in
      place) on one thread (:func:`one_blas_thread`), with no temporary n-vectors.

    ``converged()``, if given, is called once the pairs have converged and before their
    vectors are formed: :func:`solve_slice` frees its factor there, so that a worker never
    holds the factor, the whole Krylov basis and the Ritz vectors at once.

    Returns ``(theta, vectors (n, ks))`` sorted by decreasing |θ| (or, with ``out``, in
    increasing 1/θ order, written into ``out(ks)``), or None if not converged.
    """
    v0 = np.asarray(v0, dtype=np.float64)
    with one_blas_thread():
        return _recurrence(apply, v0.reshape(v0.shape[0]), ks, max_steps, tol, semi, out, converged)


def _recurrence(apply: Callable[[np.ndarray], np.ndarray], v0: np.ndarray, ks: int, max_steps: int, tol: float,
                semi: float, out: Callable[[int], np.ndarray] | None,
                converged: Callable[[], object] | None) -> tuple[np.ndarray, np.ndarray] | None:
    """The loop of :func:`lanczos` (its arguments as given there)."""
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
                # scipy accepts the driver "stevd"; scipy-stubs do not list it
                theta, z = la.eigh_tridiagonal(alphas[:m], betas[:m - 1], lapack_driver="stevd",  # type: ignore[call-overload]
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


def _steps_to_next_check(m: int, unconverged: int, worst: float, last_check: tuple[int, float] | None,
                         ks: int) -> int:
    """Steps from step m until the next convergence check of :func:`lanczos` (its cost model).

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


def _ritz_vectors(basis: np.ndarray, z: np.ndarray, out: Callable[[int], np.ndarray] | None) -> np.ndarray:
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

    For Ritz vectors orthogonal to about :data:`SEMI_ORTHOGONALITY` (a semi-orthogonal Lanczos
    basis) this moves each by about its overlaps and so keeps the residuals; two products of
    n × k by k × k (one if ``gram`` = yᵀy is given), a fraction of a Rayleigh–Ritz step.
    """
    g = y.T @ y if gram is None else gram
    w, z = la.eigh((g + g.T) * 0.5, check_finite=False)
    return y @ ((z / np.sqrt(w)) @ z.T)


def orthonormal_first_k(a: sp.csc_matrix, values: np.ndarray, vectors: np.ndarray,
                        k: int) -> tuple[np.ndarray, np.ndarray]:
    """The first k pairs, made orthonormal where separate solves left them only nearly so.

    Two pairs found by two slices are orthogonal only to about residual/gap.
    Those with an overlap above :data:`STITCH_OVERLAP` (float64; 1e-6 for float32 vectors,
    whose own rounding is 6e-8) are orthonormalized together (:func:`orthonormalize`, from the
    Gram matrix, computed in float64 in blocks of rows), in float64 and in place: each
    moves by about its overlap δ, so its residual grows by about δ·gap, the residual
    it had. An overlap above 0.1 (two slices that found nearly the same vector) gets a
    Rayleigh–Ritz step on the span instead. Returns ``(values (k,), vectors (n, k))``.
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


_CONTROLLER: list = []


def one_blas_thread() -> contextlib.AbstractContextManager:
    """A context in which BLAS runs on one thread. A Lanczos step's products are a few
    vectors long: a second BLAS thread saves nothing on them, and when the cores are busy
    (other processes, or two slices at once) waking it costs more than the product
    (benchmarks/README.md, figures behind constants)."""
    if not _CONTROLLER:
        from threadpoolctl import ThreadpoolController

        _CONTROLLER.append(ThreadpoolController())  # made once: listing the libraries takes ms
    return _CONTROLLER[0].limit(limits=1, user_api="blas")
