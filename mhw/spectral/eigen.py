"""The eigen-system {λ_k, φ_k} of the Laplace–Beltrami operator (paper Eq. 3–4), one component at a time.

``S φ = λ M φ`` for the ``k`` smallest pairs is, with ``M = diag(m)``, the standard symmetric problem
``A y = λ y`` for ``A = M^{-1/2} S M^{-1/2}`` and ``φ = M^{-1/2} y``. The eigenvectors are orthonormal
in the **mass inner product**: ``vectors.T @ diag(mass) @ vectors = I``, *not* in the Euclidean one.

Three solvers of one component, each a function ``(a, k) -> (values, vectors, report)``: the ``k``
smallest eigenvalues of the symmetric positive semi-definite ``a`` (ascending), their orthonormal
eigenvectors as columns (n, k) and a small JSON-able dict saying how they were found;
:func:`solve_eigenproblem` chooses among them (:func:`choose_solver`):

- :func:`dense_pairs`: LAPACK on the dense matrix (small n, or k close to n);
- :func:`arpack_pairs`: one shift-invert Lanczos (ARPACK) around a small negative shift, with one
  sparse LU in a symmetric ordering reused for every solve: below :data:`SLICES_MIN_N` vertices or
  :data:`SLICES_MIN_K` pairs, and the fallback of slicing wherever slicing cannot prove its result;
- :func:`mhw.spectral.slices.sliced_pairs`: spectrum slicing, several shifts, in worker processes
  on large meshes.

Every sparse solve is proven complete by a Sylvester inertia count just above λ_k
(:func:`mhw.spectral.inertia.complete_by_inertia`); where ARPACK returned the next eigenvalue in place
of a copy of a repeated one, the pairs it missed are found with the found pairs deflated. Every solve
starts from the same vector, so the pairs are the same from run to run; the zero eigenvalue's vector
is made exactly the constants and the others exactly orthogonal to them.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as sla
from scipy.sparse.csgraph import connected_components

from mhw._periodic import Periodic
from mhw.errors import InputError, SolverError, remedy
from mhw.spectral.budget import (
    SOLVES_PER_PAIR,
    SOLVES_PER_SLICE,
    progress_log,
    speaks,
)
from mhw.spectral.inertia import complete_by_inertia, inertia_below
from mhw.spectral.lanczos import rayleigh_ritz, start_vector
from mhw.spectral.operator import LaplaceBeltrami, one_norm, symmetric_form
from mhw.spectral.slices import SlicingUnproven, sliced_pairs
from mhw.spectral.workers import blas_threads

if TYPE_CHECKING:
    from mhw.spectral.budget import SolveEstimate

__all__ = ["solve_eigenproblem", "eigenvalue_count", "choose_solver", "check_solver", "Solver", "SOLVERS",
           "SOLVER_NAMES", "dense_pairs", "arpack_pairs",
           "check_dense_fits", "DENSE_MAX_BYTES"]

log = logging.getLogger("mhw")

#: Below this many vertices ``solver="auto"`` is dense whatever k is.
DENSE_MAX_N = 1000
#: ``solver="auto"`` is dense for k above this fraction of n, while n ≤ DENSE_LIMIT_N.
DENSE_K_FRACTION = 0.3
#: The largest n for which ``solver="auto"`` goes dense because k is a large fraction of n
#: (a 12,000² matrix is 1.2 GB); beyond it only k ≥ n − 1 goes dense, up to the memory limit
#: of :func:`mhw.spectral.eigen.dense_pairs`.
DENSE_LIMIT_N = 12000
#: Spectrum slicing (mhw.spectral.slices) from this many vertices and pairs on: there one ARPACK
#: solve spends most of its time orthogonalizing a 2k-vector Krylov space, and a slice's
#: semi-orthogonal Lanczos half as much. With a slice's convergence checks and its BLAS calls
#: costing what they save (mhw.spectral.lanczos.lanczos), slicing is the faster route from
#: these sizes on (``python benchmarks/bench_sizes.py --routes --meshes spot cheburashka rocker-arm
#: --k 5 10 20 40``).
SLICES_MIN_N = 2000
SLICES_MIN_K = 5


# -- dense LAPACK and one ARPACK solve ---------------------------------------------


#: The largest dense matrix :func:`dense_pairs` forms (n = 24,000 in float64: 4.6 GB).
DENSE_MAX_BYTES = 8 * 24000**2


def check_dense_fits(n: int) -> None:
    """SolverError naming the remedy when a dense solve of n vertices would not fit."""
    if 8 * n * n > DENSE_MAX_BYTES:
        raise SolverError(
            f"a dense eigen-solve on n={n} vertices would need {8 * n * n / 1e9:.1f} GB; "
            f"ask for {remedy('fewer_pairs')}: k well below n is solved sparsely{remedy('solver_auto')}"
        )


def dense_pairs(a: sp.csc_matrix, k: int, *, progress: Any = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """The ``k`` smallest pairs of ``a`` by dense LAPACK (``eigh`` on an index subset).

    Exact to round-off and complete by construction; costs O(n³) time and n² floats.
    """
    check_dense_fits(a.shape[0])
    dense = a.toarray() if sp.issparse(a) else np.array(a, dtype=np.float64)
    w, y = la.eigh(dense, subset_by_index=[0, k - 1], check_finite=False, overwrite_a=True)
    return w, y, {"solver": "dense"}


def _shifted_lu(a: sp.csc_matrix, shift: float) -> sla.SuperLU:
    """SuperLU of ``a + shift·I`` (definite for shift > 0), or a SolverError naming the remedy."""
    n = a.shape[0]
    try:
        return sla.splu((a + shift * sp.identity(n, format="csc")).tocsc(),
                        permc_spec="MMD_AT_PLUS_A", options={"SymmetricMode": True})
    except RuntimeError as exc:
        raise SolverError(
            f"the shifted operator could not be factorized ({exc}); the mesh is probably "
            f"degenerate: try {remedy('clean')} or {remedy('robust')}"
        ) from None


def arpack_pairs(a: sp.csc_matrix, k: int, *, tol: float = 0.0, maxiter: int | None = None,
                 progress: Any = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """The ``k`` smallest pairs of ``a`` by one shift-invert Lanczos solve (ARPACK).

    The shift is −1e-8 × the mean diagonal, below 0, so that ``a − σI`` is
    definite and one LU serves every solve. ARPACK gets a fixed starting vector
    (results repeat) and, should it not converge, a second attempt with a larger
    Krylov space. Its Ritz vectors are made orthonormal by Rayleigh–Ritz when they
    are not to 1e-12, and one inertia count proves that they are the ``k``
    smallest, or finds the copies of a repeated eigenvalue that a single-vector
    Krylov space missed. ``report`` holds the shift, the solves and the pairs
    recovered.
    """
    n = a.shape[0]
    if k >= n - 1:
        raise SolverError(f"ARPACK needs k < n - 1 (k={k}, n={n}); use {remedy('solver_dense')}")
    diag_scale = float(np.mean(a.diagonal()))
    shift = 1e-8 * diag_scale if diag_scale > 0 else 1e-8
    lu = _shifted_lu(a, shift)
    solves = 0

    def solve(x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        nonlocal solves  # counted here: a disabled progress bar does not count
        solves += 1
        if progress is not None:
            progress.update(1)
        return lu.solve(np.asarray(x, dtype=np.float64))

    op = sla.LinearOperator((n, n), matvec=solve, dtype=np.float64)
    attempts: list[dict[str, Any]] = [
        dict(ncv=None, maxiter=maxiter or max(1000, 10 * k)),
        dict(ncv=min(n - 1, max(4 * k + 1, 40)), maxiter=(maxiter or 1000) * 5),
    ]
    w: np.ndarray | None = None
    y: np.ndarray | None = None
    last_error: sla.ArpackError | None = None
    for i, opts in enumerate(attempts):
        try:
            w, y = sla.eigsh(a, k, sigma=-shift, which="LM", OPinv=op, tol=tol, v0=start_vector(n), **opts)
            break
        except sla.ArpackNoConvergence as exc:
            last_error = exc
            log.warning("ARPACK did not converge (attempt %d); retrying with ncv=%s", i + 1,
                        attempts[-1]["ncv"])
        except sla.ArpackError as exc:
            last_error = exc
            break
    if w is None or y is None:
        raise SolverError(
            f"the eigen-solver did not converge for k={k} on n={n} ({last_error}); ask for "
            f"{remedy('fewer_pairs')}, or check the mesh with {remedy('diagnose')} and follow its remedy "
            f"({remedy('clean')}, {remedy('robust')})"
        )
    if np.abs(y.T @ y - np.eye(k)).max() > 1e-12:
        w, y = rayleigh_ritz(a, y)
    order = np.argsort(w, kind="stable")
    # Lanczos can miss a copy of a repeated eigenvalue without a trace in the residuals:
    # one inertia count proves the k pairs are the k smallest, or finds the missed ones
    proven = complete_by_inertia(a, w[order], y[:, order], progress)
    if proven is None:
        raise SolverError(
            f"the {k} eigenpairs do not match Sylvester's count of the eigenvalues below "
            f"{w.max():.6g} on n={n}; check the mesh with {remedy('diagnose')}"
        )
    w, y, missed = proven
    report = {"solver": "arpack", "solves": solves, "shift": -shift}
    if missed:
        report["recovered"] = missed
    return w, y, report


# -- solver ------------------------------------------------------------------


def _progress_enabled() -> bool:
    """MHW_PROGRESS=0/1 decides; by default on in a terminal and in Jupyter, off in logs."""
    env = os.environ.get("MHW_PROGRESS")
    if env is not None:
        return env != "0"
    import sys

    if "ipykernel" in sys.modules:
        return True
    return bool(getattr(sys.stderr, "isatty", lambda: False)())


def _progress(desc: str, estimate: SolveEstimate | None = None) -> Any:
    """A tqdm bar of solves; with an estimate, its total is the solves expected and its
    description the predicted memory and time.

    A solve the estimate predicts to be long (:func:`mhw.spectral.budget.speaks`) says so first on
    the ``mhw.progress`` logger (the CLI shows it) and shows its bar at once, its clock
    ticking every second even between updates (the slices of a round report together);
    where no bar is shown (stderr is not a terminal) its progress goes to that logger, a
    line every :data:`LOG_EVERY` seconds.
    """
    import sys

    from tqdm import tqdm  # the text bar: works in terminals and notebooks without ipywidgets

    total = None
    if estimate is not None:
        per_pair = SOLVES_PER_PAIR + SOLVES_PER_SLICE / estimate.slice_pairs
        total = int(per_pair * estimate.k * 1.12)  # the slices' solves, with their overlap
        desc = f"{desc} (estimate: {estimate.peak_bytes / 1e9:.1f} GB, {estimate.seconds:.0f} s)"
        if speaks(estimate):
            progress_log.info("computing %s", estimate.summary())
    enabled, long = _progress_enabled(), estimate is not None and speaks(estimate)
    if not enabled and long and estimate is not None:
        return _Ticking(_LoggedProgress(total, estimate), LOG_EVERY)
    options: dict[str, Any] = dict(desc=desc, total=total, unit=" solves", delay=0.0 if long else 2.0,
                                   mininterval=0.5, disable=not enabled, leave=False)
    bar: tqdm | None = None
    if enabled and "ipykernel" in sys.modules:
        # a text bar in a notebook is a stderr stream: clearing it leaves a line of spaces, an
        # empty pink box; the widget bar (ipywidgets) hides itself when done
        try:
            from tqdm.notebook import tqdm as widget_bar

            class _WidgetBar(widget_bar):
                def close(self) -> None:  # the total is an estimate: fewer solves is no failure (no red bar)
                    if self.total and self.n < self.total:
                        self.total = self.n
                    super().close()

            bar = _WidgetBar(**options)
        except ImportError:  # no ipywidgets: a text bar that stays, one full line, never a blank box
            options["leave"] = True
    if bar is None:
        bar = tqdm(**options)
    return _Ticking(bar, 1.0) if enabled and long else bar


#: Seconds between the progress lines of a long solve when no bar is shown.
LOG_EVERY = 15.0


class _Ticking:
    """A progress object whose clock moves between updates: ``refresh`` every ``interval`` s."""

    def __init__(self, bar: Any, interval: float) -> None:
        self.bar, self.interval = bar, interval
        self._clock = Periodic(lambda: self.bar.refresh(), interval, name="mhw-progress")

    def update(self, n: int = 1) -> None:
        self.bar.update(n)

    def __enter__(self) -> _Ticking:
        self._clock.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self._clock.__exit__(*exc)
        self.bar.close()


class _LoggedProgress:
    """The progress of a long solve as log lines, where a bar cannot be drawn (a log file, a pipe)."""

    def __init__(self, total: int | None, estimate: SolveEstimate) -> None:
        import time

        self.total, self.estimate, self.n = total, estimate, 0
        self._clock = time.monotonic
        self.start = self.last = self._clock()

    def update(self, n: int = 1) -> None:
        self.n += n
        self.refresh()

    def refresh(self) -> None:
        now = self._clock()
        if now - self.last >= LOG_EVERY:
            self.last = now
            done = (f"; {min(99, 100 * self.n // self.total)} % of the solves expected"
                    if self.total and self.n else "")
            progress_log.info("eigenbasis: %.0f s so far (estimate: %.0f s)%s", now - self.start,
                              self.estimate.seconds, done)

    def close(self) -> None:
        if self._clock() - self.start >= LOG_EVERY:
            progress_log.info("eigenbasis: done in %.0f s", self._clock() - self.start)

    def __enter__(self) -> _LoggedProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _sign_fixes(y: np.ndarray) -> np.ndarray:
    """±1 per column making its largest-magnitude entry positive (reproducible output)."""
    s = np.ones(y.shape[1])
    for start in range(0, y.shape[1], 32):  # in blocks of columns: |y| is not formed whole
        block = y[:, start:start + 32]
        idx = np.argmax(np.abs(block), axis=0)
        s[start:start + block.shape[1]] = np.sign(block[idx, np.arange(block.shape[1])])
    s[s == 0] = 1.0
    return s


def _dense(a: sp.csc_matrix, k: int, *, area: float, progress: Any, dtype: npt.DTypeLike,
           **options: Any) -> tuple[np.ndarray, np.ndarray, dict]:
    return dense_pairs(a, k)


def _arpack(a: sp.csc_matrix, k: int, *, area: float, progress: Any, dtype: npt.DTypeLike,
            **options: Any) -> tuple[np.ndarray, np.ndarray, dict]:
    return arpack_pairs(a, k, progress=progress, **options)


def _slices(a: sp.csc_matrix, k: int, *, area: float, progress: Any, dtype: npt.DTypeLike,
            **options: Any) -> tuple[np.ndarray, np.ndarray, dict]:
    try:
        return sliced_pairs(a, k, area=area, progress=progress, dtype=dtype)
    except SlicingUnproven as exc:  # the fallback: one ARPACK solve, proven by its own inertia count
        log.info("spectrum slicing could not prove its result complete (%s); using one ARPACK solve", exc)
        return arpack_pairs(a, k, progress=progress, **options)


@dataclass(frozen=True)
class Solver:
    """One eigen-solver route: the ``k`` smallest pairs of a connected component's symmetric form.

    ``pairs(a, k, *, area, progress, dtype, **options) -> (values (k,), vectors (n, k), report)``;
    ``chosen(n, k)``: whether ``solver="auto"`` takes it (the table is asked in order, the last
    entry takes the rest); ``sparse``: BLAS on one thread below slicing's parallel size
    (:func:`mhw.spectral.workers.blas_threads`); ``before``: a check made before the estimate and
    the progress bar announce the solve.
    """

    pairs: Callable
    chosen: Callable[[int, int], bool]
    sparse: bool = True
    before: Callable[[int], None] | None = None


def _dense_chosen(n: int, k: int) -> bool:
    return n <= DENSE_MAX_N or k >= n - 1 or (k > DENSE_K_FRACTION * n and n <= DENSE_LIMIT_N)


#: The eigen-solver routes by name (``solver=`` of :func:`mhw.spectrum`, ``--solver`` of the CLI), in
#: the order ``solver="auto"`` asks them. A new route is an entry here (and its test).
SOLVERS: dict[str, Solver] = {
    "dense": Solver(_dense, _dense_chosen, sparse=False, before=lambda n: check_dense_fits(n)),
    "slices": Solver(_slices, lambda n, k: n >= SLICES_MIN_N and k >= SLICES_MIN_K),
    "arpack": Solver(_arpack, lambda n, k: True),
}
#: What ``solver=`` takes: "auto" (:func:`choose_solver`) or a route of :data:`SOLVERS`.
SOLVER_NAMES = ("auto", *SOLVERS)


def choose_solver(n: int, k: int) -> str:
    """The solver ``solver="auto"`` uses for ``k`` pairs of a connected ``n``-vertex operator.

    The first route of :data:`SOLVERS` that takes (n, k): dense LAPACK for small n, for k close
    to n, and for k above :data:`DENSE_K_FRACTION` of n while n ≤ :data:`DENSE_LIMIT_N`; spectrum
    slicing from :data:`SLICES_MIN_N` vertices and :data:`SLICES_MIN_K` pairs on; one ARPACK solve
    otherwise.
    """
    return next(name for name, route in SOLVERS.items() if route.chosen(n, k))


def check_solver(solver: str) -> str:
    """``solver`` if it names a route ("auto" or one of :data:`SOLVERS`), else an InputError."""
    if solver not in SOLVER_NAMES:
        raise InputError(f"unknown solver {solver!r}; use {', '.join(repr(s) for s in SOLVER_NAMES)}")
    return solver


def _connected_pairs(a: sp.csc_matrix, k: int, solver: str, *, area: float, null: np.ndarray,
                     estimate: SolveEstimate | None = None, dtype: npt.DTypeLike = np.float64,
                     **options: Any) -> tuple[np.ndarray, np.ndarray, dict]:
    """The k smallest pairs of one connected component's symmetric form ``a``.

    Runs the chosen route of :data:`SOLVERS`, sorts the pairs, and makes the zero eigenvalue and
    its vector, the null vector ``null`` = M^{1/2}·1, exact (:func:`_exact_constants`).
    """
    route = SOLVERS[choose_solver(a.shape[0], k) if check_solver(solver) == "auto" else solver]
    # a sparse solve's products are small below slicing's parallel size: BLAS on one thread
    # there (mhw.spectral.workers.blas_threads); dense LAPACK keeps BLAS's threads
    threads = blas_threads(a.shape[0]) if route.sparse else contextlib.nullcontext()
    if route.before is not None:
        route.before(a.shape[0])  # refused before the estimate and the bar announce the solve
    with _progress("eigenbasis", estimate) as bar, threads:
        w, y, report = route.pairs(a, k, area=area, progress=bar, dtype=dtype, **options)
    order = np.argsort(w, kind="stable")
    w = np.maximum(w[order], 0.0)
    if np.any(order != np.arange(order.size)):
        y = y[:, order]
    # a connected component has exactly one zero eigenvalue (the constants): snap its
    # round-off (~1e-16) so that ψ̂(0) = 0 holds exactly, as in Section 4.2.2
    if w[0] <= 1e-10 * one_norm(a):
        w[0] = 0.0
        _exact_constants(y, null)
    return w, y, report


def _exact_constants(y: np.ndarray, null: np.ndarray) -> None:
    """Make column 0 of ``y`` the exact null vector and the others exactly orthogonal to it.

    In the symmetric form the constants are M^{1/2}·1: a solver finds them to
    round-off of its own (about 1e-12 from a semi-orthogonal Lanczos). Exact,
    they give φ_0 = 1/√area everywhere, the heat kernel's limit 1/area
    (Eq. 16), and every other φ_i a mass-weighted mean of 0, so that ψ̂_t(0) = 0
    holds for the wavelets (Section 4.2.2). In place, in blocks of columns.
    """
    u = null / np.linalg.norm(null)
    y[:, 0] = u if u @ y[:, 0] >= 0 else -u
    if y.shape[1] < 2:
        return
    u = u.astype(y.dtype)
    rest = y[:, 1:]
    # one rank-1 update in place (BLAS ger on the Fortran-ordered columns): no temporary of the
    # basis's size, and a fraction of the time of blocks of np.outer
    ger = la.get_blas_funcs("ger", (rest,))
    fixed = ger(-1.0, u, u @ rest, a=rest if rest.flags.f_contiguous else np.asfortranarray(rest),
                overwrite_a=True)
    if not np.shares_memory(fixed, rest):
        rest[...] = fixed


def _components_pairs(a: sp.csc_matrix, mass: np.ndarray, k: int, labels: np.ndarray, solver: str,
                      **options: Any) -> tuple[np.ndarray, np.ndarray, dict]:
    """The k smallest pairs of a block-diagonal ``a``, one connected component at a time.

    Each component is solved on its own (its k smallest pairs, or all of a small
    one) and the k smallest of the union are kept, so that a thousand tiny pieces
    cost a thousand tiny dense solves and every zero eigenvalue is found.
    """
    n, n_comp = a.shape[0], int(labels.max()) + 1
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(n_comp + 1))
    values, columns, rows, solvers = [], [], [], set()
    options.pop("estimate", None)
    with _progress("eigenbasis (components)") as bar:
        for c in range(n_comp):
            idx = order[bounds[c]: bounds[c + 1]]
            if idx.size == 1:
                wc, yc, rc = np.zeros(1), np.ones((1, 1)), {"solver": "dense"}
            else:
                wc, yc, rc = _connected_pairs(a[idx][:, idx].tocsc(), min(k, idx.size), solver,
                                              area=float(mass[idx].sum()), null=np.sqrt(mass[idx]),
                                              **options)
            solvers.add(rc["solver"])
            values.append(wc)
            columns.append(yc)
            rows.append(idx)
            bar.update(1)
    w_all = np.concatenate(values)
    pick = np.argsort(w_all, kind="stable")[:k]
    owner = np.concatenate([np.full(len(v), i) for i, v in enumerate(values)])
    local = np.concatenate([np.arange(len(v)) for v in values])
    y = np.zeros((n, k))
    for j, p in enumerate(pick):
        y[rows[owner[p]], j] = columns[owner[p]][:, local[p]]
    return w_all[pick], y, {"solver": "+".join(sorted(solvers)), "components": n_comp}


def solve_eigenproblem(
    stiffness: sp.csr_matrix | sp.csc_matrix,
    mass: np.ndarray,
    k: int,
    *,
    solver: str = "auto",
    estimate: SolveEstimate | None = None,
    dtype: npt.DTypeLike = np.float64,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """The ``k`` smallest pairs of ``S φ = λ diag(mass) φ``.

    Returns ``(values (k,), vectors (n, k) M-orthonormal, report)``; ``report``
    names the solver used. ``solver`` is "auto" (:func:`choose_solver`) or a route of
    :data:`SOLVERS`: "dense" (:func:`mhw.spectral.eigen.dense_pairs`), "slices"
    (:func:`mhw.spectral.slices.sliced_pairs`) or "arpack"
    (:func:`mhw.spectral.eigen.arpack_pairs`, to machine precision).
    Several connected components are solved one by one. ``estimate`` (a
    :class:`mhw.spectral.budget.SolveEstimate`) is shown on the progress bar. ``dtype`` is the
    vectors' storage (spectrum slicing stitches them straight into it).
    """
    n = mass.shape[0]
    if not 1 <= k <= n:
        raise InputError(f"k must be in 1..{n}, got {k}")
    check_solver(solver)
    a = symmetric_form(stiffness, mass)
    n_comp, labels = connected_components(a, directed=False)
    options: dict[str, Any] = {"tol": 0.0, "maxiter": None, "estimate": estimate}
    if n_comp == 1:
        w, y, report = _connected_pairs(a, k, solver, area=float(mass.sum()), null=np.sqrt(mass),
                                        dtype=dtype, **options)
    else:
        w, y, report = _components_pairs(a, mass, k, labels, solver, **options)
    if not (np.isfinite(w).all() and np.isfinite(y).all()):
        raise SolverError(f"the eigen-solver returned NaN; check the mesh with {remedy('diagnose')}")
    # φ = M^{-1/2} y with the signs fixed, in place: y is a fresh array of the solver's
    signs = _sign_fixes(y)
    vectors = np.asfortranarray(y if y.dtype == np.dtype(dtype) else y.astype(dtype))
    vectors *= (1.0 / np.sqrt(mass))[:, None]
    vectors *= signs[None, :]
    return w, vectors, report


def eigenvalue_count(operator: LaplaceBeltrami, lam: float) -> int:
    """How many eigenvalues of ``S φ = λ M φ`` lie below ``lam`` (no eigen-solve).

    Sylvester's law of inertia: the count equals the number of negative
    pivots of an LDLᵀ factorization of A − lam·I (A the symmetric form, which
    is congruent to S − lam·M), read off a sparse LU with symmetric ordering
    and diagonal pivots (:func:`mhw.spectral.inertia.inertia_below`).
    """
    if lam <= 0:
        return 0
    a = operator.symmetric()
    count = inertia_below(a, lam)
    if count is None:  # lam is (numerically) an eigenvalue: nudge it
        count = inertia_below(a, lam * (1 + 1e-9))
    if count is None:
        raise SolverError(f"could not count the eigenvalues below {lam}: the factorization "
                          "needed off-diagonal pivots")
    return count
