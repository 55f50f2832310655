"""Spectrum slicing: the k smallest eigenpairs from several small shift-invert solves.

ARPACK's cost grows with the square of its Krylov space (about 2k vectors), so one
solve for k = 300 spends most of its time orthogonalizing. Slicing asks each of
several shifts σ_j for only ``ks`` eigenpairs (band by band, as Vallet & Lévy 2008
do) and stitches the slices by intervals:

- each slice is a Lanczos run on (A − σ_j I)⁻¹ without restarts, kept
  semi-orthogonal (:func:`lanczos`): it reorthogonalizes a vector only when its
  measured overlap with the basis has grown, where ARPACK does it at every step
  and restarts, and so takes half ARPACK's time for the same pairs;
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

Slices run in parallel worker processes (:func:`slice_workers`). If anything does
not check out, the caller falls back to one plain solve. :func:`complete_by_inertia`
gives that one solve the same proof of completeness.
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

from mhw.errors import InputError, SolverError

log = logging.getLogger("mhw")

__all__ = [
    "complete_by_inertia", "inertia_below", "slice_workers", "sliced_pairs", "SlicingUnproven", "ForkedSlices",
    "slices_on",
    "solve_slice",
    "lanczos", "orthonormalize", "rayleigh_ritz", "start_vector",
]

#: Pairs per slice; the fraction of a slice's width that overlaps the part already covered;
#: the smallest last slice. Measured on a 50K-vertex mesh at k = 300
#: (benchmarks/eigen_routes.py --sweep).
KS = 60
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


def factor_at(a: sp.csc_matrix, sigma: float):
    """``(solve, below)`` for A − σI: a solve function and the number of eigenvalues below σ.

    One SuperLU factorization with symmetric-mode (diagonal) pivoting; ``below``
    comes from the same factorization (Sylvester's inertia: the negative pivots)
    and is None when the pivoting was not symmetric. RuntimeError if A − σI is
    singular to working precision.

    Why the count is valid: with ``SymmetricMode`` SuperLU applies the column
    ordering Pc to the rows as well, and ``diag_pivot_thresh=0`` makes it take the
    diagonal entry as the pivot whenever that is non-zero. When the row permutation
    it reports equals the column one (``perm_r == perm_c``), no row interchange
    happened, so P (A − σI) Pᵀ = L U with L unit lower triangular; the symmetry and
    the uniqueness of an LDU factorization give U = D Lᵀ with D = diag(U). Then
    A − σI = (PᵀL) D (PᵀL)ᵀ is congruent to D, and Sylvester's law of inertia says
    the number of negative entries of D is the number of eigenvalues below σ. When
    the permutations differ (a zero pivot forced an interchange), U is not D Lᵀ and
    its diagonal says nothing about the inertia: we return None, and the caller moves
    the shift (:func:`mhw.eigenvalue_count`) or proves completeness another way.
    Without pivoting for size, D can be computed with a large element growth; a count
    that is then wrong cannot go unnoticed, because every count is compared with the
    eigenvalues actually found (:func:`complete_by_inertia`, :func:`_proof_point`),
    and a mismatch leads to another solve or an error, never to a result.
    """
    n = a.shape[0]
    lu = sla.splu((a - sigma * sp.identity(n, format="csc")).tocsc(), permc_spec="MMD_AT_PLUS_A",
                  diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    below = int(np.sum(lu.U.diagonal() < 0)) if np.array_equal(lu.perm_r, lu.perm_c) else None
    return (lambda x: lu.solve(np.asarray(x, dtype=np.float64))), below


def inertia_below(a: sp.csc_matrix, c: float) -> int | None:
    """Number of eigenvalues of ``a`` below ``c`` (None if the factorization cannot prove it)."""
    try:
        return factor_at(a, c)[1]
    except RuntimeError:
        return None


def solve_slice(a: sp.csc_matrix, sigma: float, ks: int, progress=None,
                deflate: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, int | None]:
    """The ks eigenpairs of ``a`` nearest ``sigma`` (shift-invert Lanczos), sorted by value.

    :func:`lanczos` on (A − σI)⁻¹, its Ritz vectors made orthonormal; should it
    not converge within its steps (σ within round-off of an eigenvalue, say),
    ARPACK solves the slice instead.

    Returns ``(values, vectors, below)``, ``below`` being the number of
    eigenvalues of ``a`` under σ read off the same factorization (Sylvester's
    inertia; None when the pivoting was not symmetric). ``deflate`` (orthonormal
    columns, eigenvectors already found) is projected out of the operator, so
    that the pairs returned are the nearest *others*: this finds the missing
    copies of a repeated eigenvalue, which a single-vector Krylov space can miss.
    """
    n = a.shape[0]
    solve_shifted, below = factor_at(a, sigma)

    def project(x):  # onto the complement of the deflated vectors
        return x if deflate is None else x - deflate @ (deflate.T @ x)

    def solve(x):
        if progress is not None:
            progress.update(1)
        return project(solve_shifted(project(np.asarray(x, dtype=np.float64))))

    room = n - 1 - (0 if deflate is None else deflate.shape[1])
    ks = int(min(ks, room - 1))
    v0 = project(start_vector(n))
    got = lanczos(solve, v0, ks, max_steps=int(min(room, MAX_STEPS_FACTOR * ks + 20)))
    if got is not None:
        theta, v = got
        order = np.argsort(sigma + 1.0 / theta)
        return sigma + 1.0 / theta[order], orthonormalize(v[:, order]), below
    log.info("slices: Lanczos at σ=%.6g did not converge in its steps; ARPACK instead", sigma)
    op = sla.LinearOperator((n, n), matvec=solve, dtype=np.float64)
    ncv = int(min(room, max(ks + 10, 2 * ks + 1)))
    w, v = sla.eigsh(a, ks, sigma=sigma, which="LM", OPinv=op, tol=0.0, ncv=ncv,
                     maxiter=max(1000, 20 * ks), v0=v0)
    order = np.argsort(w)
    return w[order], v[:, order], below


def lanczos(apply, v0: np.ndarray, ks: int, max_steps: int, tol: float = LANCZOS_TOL,
            semi: float = SEMI_ORTHOGONALITY):
    """The ks Ritz pairs of largest |θ| of the symmetric operator ``apply``, or None.

    Lanczos without restarts, kept semi-orthogonal (Simon 1984): each new
    vector's overlaps with all earlier ones are measured (one matrix–vector
    product with the basis), and only when one exceeds ``semi`` is it
    reorthogonalized against them (one classical Gram–Schmidt pass removes
    overlaps that small to round-off; the next step measures again). ARPACK
    orthogonalizes every vector and restarts, which on a 50K-vertex mesh
    costs twice the solves themselves. Simon's ω-recurrence would estimate the
    overlaps for free, but it assumes round-off of ε‖OP‖ per step, and an LU
    solve's is orders above that. Semi-orthogonality keeps the Ritz values
    accurate to working precision; the Ritz vectors come out orthogonal to
    about ``semi``, which the caller restores (:func:`orthonormalize`). Every
    5 steps the tridiagonal is diagonalized; the ks values of largest |θ| have
    converged when β_{m+1}|z_m,i| <= tol·|θ_i| (for θ = 1/(λ − σ) this bounds
    ‖(A − λ)y‖ by about tol·‖A‖). Returns ``(theta, vectors (n, ks))``, or
    None if not converged in ``max_steps``.
    """
    n = v0.size
    eps = np.finfo(np.float64).eps
    max_steps = int(max(1, min(max_steps, n)))
    basis = np.empty((min(max_steps, 2 * ks + 40) + 1, n))  # rows: Lanczos vectors; grows
    alpha, beta = np.zeros(max_steps), np.zeros(max_steps + 1)
    basis[0] = v0 / np.linalg.norm(v0)
    norm_op = 0.0
    for j in range(max_steps):
        r = apply(basis[j])
        if j:
            r -= beta[j] * basis[j - 1]
        alpha[j] = basis[j] @ r
        r -= alpha[j] * basis[j]
        overlap = basis[:j + 1] @ r
        b = float(np.linalg.norm(r))
        if np.abs(overlap).max() > semi * b:
            r -= overlap @ basis[:j + 1]
            alpha[j] += overlap[j]
            b = float(np.linalg.norm(r))
        norm_op = max(norm_op, abs(alpha[j]) + b + beta[j])
        m = j + 1
        broke = b <= n * eps * norm_op  # an invariant subspace: its Ritz pairs are exact
        if not broke:
            beta[m] = b
            if m >= basis.shape[0]:
                basis = np.concatenate([basis, np.empty((min(max_steps + 1, 2 * m) - m, n))])
            basis[m] = r / b
        if m >= ks and (broke or m % 5 == 0 or m == max_steps):
            theta, z = la.eigh_tridiagonal(alpha[:m], beta[1:m])
            wanted = np.argsort(-np.abs(theta), kind="stable")[:ks]
            if broke or np.all(b * np.abs(z[-1, wanted]) <= tol * np.abs(theta[wanted])):
                return theta[wanted], (z[:, wanted].T @ basis[:m]).T
        if broke:
            return None
    return None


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


def start_vector(n: int) -> np.ndarray:
    """The Krylov starting vector of every shift-invert solve: fixed, so that results repeat.

    ARPACK's own default draws from a random stream that persists between calls,
    so a solve's result would depend on what ran before it in the process.
    """
    return np.random.default_rng(20120).standard_normal(n)


#: A worker process's state, inherited from the parent when the pool forks it
#: (:func:`_init_worker`): the matrix, and the shared buffer the slices' vectors come back in.
_WORKER: dict = {}


def _init_worker(a: sp.csc_matrix, buffer, slot_cols: int) -> None:
    """Keep the parent's matrix and buffer, and limit BLAS to one thread for the worker's life
    (the workers share the cores)."""
    from threadpoolctl import threadpool_limits

    _WORKER.update(a=a, buffer=buffer, slot_cols=slot_cols, blas=threadpool_limits(1))


def _slot(buffer, n: int, slot: int, slot_cols: int, cols: int) -> np.ndarray:
    """The (n, cols) view of slot ``slot`` of the shared buffer (slots of n × slot_cols)."""
    return np.ndarray((n, cols), dtype=np.float64, buffer=buffer, offset=slot * n * slot_cols * 8, order="F")


def _slice_task(args: tuple) -> tuple:
    """One slice in a worker process (:func:`_init_worker`).

    The vectors go back through the worker's slot of the shared buffer (pickling
    tens of megabytes through a pipe costs about 0.05 s per slice); a slice
    larger than a slot sends them pickled.
    """
    sigma, ks, slot = args
    a = _WORKER["a"]
    try:
        w, v, below = solve_slice(a, sigma, ks)
    except Exception as exc:  # sent back as text: an exception may not survive pickling
        return "error", f"{type(exc).__name__}: {exc}"
    if v.shape[1] <= _WORKER["slot_cols"]:
        _slot(_WORKER["buffer"], a.shape[0], slot, _WORKER["slot_cols"], v.shape[1])[...] = v
        v = None
    return "ok", (w, v, below)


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
    env = os.environ.get("MHW_WORKERS")
    if env is not None:
        try:
            wanted = max(1, int(env))
        except ValueError:
            raise InputError(f"MHW_WORKERS must be a whole number, got {env!r}") from None
    else:
        wanted = 2 if n >= PARALLEL_MIN_N else 1
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if "fork" not in mp.get_all_start_methods():
        return 1
    return int(max(1, min(wanted, cores)))


class ForkedSlices:
    """Slices in forked worker processes; their vectors come back through a shared buffer.

    The runner interface of :func:`sliced_pairs` (another is ``mhw.collection``'s, which
    runs slices as Dask tasks): ``workers``, ``slice(sigma, size, slot)`` and
    ``count(cut)`` return futures, ``gather(futures)`` their results, ``unpack`` a
    slice's result as (values, vectors, below), and ``close()``.
    """

    def __init__(self, a: sp.csc_matrix, workers: int, ks: int) -> None:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        self.workers, self.n, self.ks = workers, a.shape[0], ks
        self.buffer = mmap.mmap(-1, workers * self.n * ks * 8)  # anonymous, shared with the forked workers
        self.pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("fork"), initializer=_init_worker,
                                        initargs=(a, self.buffer, ks))

    def slice(self, sigma: float, size: int, slot: int):
        with warnings.catch_warnings():
            # Python >= 3.12 warns about fork() in a process with threads (here BLAS's own);
            # the workers only run numpy/scipy code, whose BLAS re-initializes itself after fork
            warnings.filterwarnings("ignore", message=".*multi-threaded.*fork", category=DeprecationWarning)
            return self.pool.submit(_slice_task, (sigma, size, slot))

    def count(self, cut: float):
        return self.pool.submit(_count_task, cut)

    @staticmethod
    def gather(futures: list) -> list:
        return [f.result() for f in futures]

    def unpack(self, value: tuple, slot: int) -> tuple:
        w, v, below = value
        if v is None:
            v = _slot(self.buffer, self.n, slot, self.ks, w.size).copy(order="F")
        return w, v, below

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)
        try:
            self.buffer.close()
        except BufferError:  # a view still alive (in a traceback): the collector frees it
            pass


#: A function (a, ks) -> runner or None that :func:`sliced_pairs` asks first (see :func:`slices_on`).
_RUNNER: contextvars.ContextVar = contextvars.ContextVar("mhw_slice_runner", default=None)


@contextlib.contextmanager
def slices_on(factory):
    """Within the block, :func:`sliced_pairs` runs its slices on ``factory(a, ks)``'s runner.

    ``factory`` returns a runner (see :class:`ForkedSlices`) or None (then the slices run
    as without it). Per thread: ``mhw.collection`` uses it to send a large mesh's slices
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
                 workers: int | None = None, progress=None) -> tuple[np.ndarray, np.ndarray, dict]:
    """The k smallest eigenpairs of the symmetric PSD ``a`` (connected) by spectrum slicing.

    The slices are placed in rounds of ``workers`` slices that run at once
    (:func:`slice_workers`; :func:`_cover`). The first slice sits near the middle
    of the ks smallest values as Weyl's law N(λ) ≈ area·λ/4π places them
    (``area`` being the total mass, n by default), low enough to reach below 0;
    every next shift is placed from the eigenvalue density the latest slice
    measured. The stitched pairs are proven complete by one inertia count
    (:func:`_proof_point`); a pair found missing is found by a deflated slice
    (:func:`_fill_missing`).

    Returns ``(values, vectors, report)``; raises :class:`SlicingUnproven` when the
    result cannot be proven complete.
    """
    n = a.shape[0]
    ks = int(min(KS if ks is None else ks, max(2, n // 4)))
    area = float(n if area is None else area)
    factory = _RUNNER.get() if workers is None else None
    pool = factory(a, ks) if factory is not None else None
    if pool is not None:
        workers = pool.workers
    else:
        workers = slice_workers(n) if workers is None else max(1, int(workers))
        pool = ForkedSlices(a, workers, ks) if workers > 1 else None
    try:
        results, picks, covered = _cover(a, k, ks, area, workers, pool, progress)
        # the picks are in increasing order of value (slice by slice, each sorted): no sorting
        values = np.concatenate([results[sg][0][take] for sg, take in picks])
        cut, count = _proof_point(results, values, k, covered)
        if cut is None:
            raise SlicingUnproven("no gap above the k-th value to place the proving count in")
        # the count at the cut (one factorization) runs in a worker while the parent joins
        # the vectors and checks their orthogonality, on the bet that the count will agree
        pending = pool.count(cut) if count is None and pool is not None else None
        vectors = _join(results, picks, n, values.size)
        first = _first_k(a, values, vectors, k)
        if count is None and pending is not None:
            try:
                count = pool.gather([pending])[0]
            except Exception as exc:  # a worker that died: the count is made here instead
                log.warning("slices: the count in a worker failed (%s)", exc)
        if count is None:
            count = inertia_below(a, cut)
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
        filled = _fill_missing(a, values, vectors, [(-np.inf, 0)] + marks + [(cut, count)], progress)
        if filled is None:
            raise SlicingUnproven("the pairs found do not match the inertia counts")
        first = _first_k(a, filled[0], filled[1], k)
    return first[0], first[1], {"solver": "slices", "slices": len(results), "workers": workers}


def _cover(a, k: int, ks: int, area: float, workers: int, pool, progress):
    """Rounds of slices until their intervals cover the k smallest values: ``(results, picks, covered)``.

    ``results`` maps each shift σ to its (values, vectors, below); ``picks`` and
    ``covered`` are those of :func:`_stitch`. A misplaced slice leaves a gap,
    which the next round fills.
    """
    density = area / (4 * math.pi)  # eigenvalues per unit λ, until a slice has measured it
    results: dict[float, tuple] = {}
    covered, total = 0.0, 0
    boost = 1  # doubles while rounds add nothing: a slice inside one cluster of equal values
    for _round in range(2 * math.ceil(k / ks) + 8):
        plan = _plan_round(results, covered, total, k, ks, density, workers, boost, a.shape[0])
        try:
            solved = _run_round(a, plan, pool, progress)
        except RuntimeError as exc:
            raise SlicingUnproven(f"slicing failed ({exc})") from None
        results.update(solved)
        w = solved[max(solved)][0]
        width = float(w.max() - max(float(w.min()), 0.0))
        if w.size > 1 and width > 1e-6 * float(np.abs(w).max()):
            density = (w.size - 1) / width
        before = total
        picks, covered, total = _stitch(results, k)
        if picks is not None:
            return results, picks, covered
        # no progress above 0: the slices saw one cluster only (below 0 a definite slice helps)
        boost = 1 if total > before or covered <= 0 else min(2 * boost, 8)
        log.info("slices: covered up to λ=%.6g (%d pairs)", covered, total)
    raise SlicingUnproven(f"the slices did not cover the {k} smallest values in their rounds")


def _join(results: dict, picks: list, n: int, size: int) -> np.ndarray:
    """The picked vectors of all slices side by side, (n, size) in Fortran order."""
    vectors = np.empty((n, size), order="F")
    start = 0
    for sg, take in picks:
        cols = np.flatnonzero(take)  # a slice's picks are consecutive: copy a block, once
        if cols.size == 0:
            continue
        vectors[:, start:start + cols.size] = results[sg][1][:, cols[0]:cols[-1] + 1]
        start += cols.size
    return vectors


def _count_task(cut: float) -> int | None:
    """An inertia count in a worker process (:func:`_init_worker`)."""
    return inertia_below(_WORKER["a"], cut)


def _first_k(a, values: np.ndarray, vectors: np.ndarray, k: int):
    """The first k pairs, made orthonormal where two slices left them only nearly so.

    Two pairs found by two slices are orthogonal only to about residual/gap.
    Those with an overlap above 3e-11 are orthonormalized together
    (:func:`orthonormalize`, from the Gram matrix already at hand): each moves
    by about its overlap δ, so its residual grows by about δ·gap, the residual
    it had. An overlap above 0.1 (two slices that found nearly the same vector)
    gets a Rayleigh–Ritz step on the span instead.
    """
    values, vectors = values[:k].copy(), np.asfortranarray(vectors[:, :k])
    gram = vectors.T @ vectors
    off = np.abs(gram - np.eye(k)) > 3e-11
    if off.any():
        idx = np.flatnonzero(off.any(axis=0))
        sub = gram[np.ix_(idx, idx)]
        if np.abs(sub - np.eye(idx.size)).max() > 0.1:
            values[idx], vectors[:, idx] = rayleigh_ritz(a, vectors[:, idx])
            order = np.argsort(values, kind="stable")
            values, vectors = values[order], np.asfortranarray(vectors[:, order])
        else:
            vectors[:, idx] = orthonormalize(vectors[:, idx], sub)
    return values, vectors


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


def _stitch(results: dict, k: int):
    """Cover [0, ...) with the slices' intervals: ``(picks, covered, total)``, picks None while incomplete.

    Each slice holds every eigenvalue of (σ − r, σ + r), r being its farthest
    value. From the slices that reach down to what is covered, the one reaching
    highest contributes its values in [covered, σ + r − tol) (greedy interval
    cover; a slice that reaches neither down nor up adds nothing). When none
    reaches down there is a gap, and ``covered`` tells where the next slice must
    start. ``picks`` lists (σ, boolean mask) per slice used, once more than k
    values are covered with a gap above the k-th (:func:`_gap_after`).
    """
    spans = {}
    for sigma, (w, *_rest) in results.items():
        r = float(np.abs(w - sigma).max())
        tol = 1e-8 * max(abs(sigma + r), float(np.abs(w).max()), 1e-300)
        spans[sigma] = (sigma - r, sigma + r - tol)
    covered = 0.0  # a PSD matrix has no eigenvalue below 0 (its zero is at most round-off)
    picks, values, total = [], [], 0
    while True:
        reach = [sg for sg, (low, top) in spans.items() if low <= covered and top > covered]
        if not reach:
            return None, covered, total  # nothing proves there is no eigenvalue above `covered`
        best = max(reach, key=lambda sg: spans[sg][1])
        w, top = results[best][0], spans.pop(best)[1]
        take = (w >= (covered if picks else -np.inf)) & (w < top)
        picks.append((best, take))
        values.append(w[take])
        total += int(take.sum())
        covered = top
        if total > k and _gap_after(np.concatenate(values), k):
            return picks, covered, total
