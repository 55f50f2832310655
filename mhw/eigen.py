"""The eigen-system {λ_k, φ_k} of the Laplace–Beltrami operator (paper Eq. 3–4).

We solve ``S φ = λ M φ`` for the ``k`` smallest pairs. With ``M = diag(m)`` this
is the standard symmetric problem ``A y = λ y`` for ``A = M^{-1/2} S M^{-1/2}``
and ``φ = M^{-1/2} y``, which we solve by shift-invert Lanczos (ARPACK) around a
small negative shift, with one sparse LU factorization of ``A - σI`` reused for
every solve. From 2,000 vertices and 5 pairs on, the pairs come from spectrum slicing
(:mod:`mhw.slicing`: several shifts, in parallel worker processes on large meshes, proven
complete by inertia counts) instead;
small problems, and ``k`` close to ``n``, go to dense LAPACK.

The eigenvectors are orthonormal in the **mass inner product**:
``vectors.T @ diag(mass) @ vectors = I`` — *not* in the Euclidean one.
"""

from __future__ import annotations

import contextlib
import logging
import os
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from mhw._periodic import Periodic
from mhw.budget import SOLVES_PER_PAIR, SOLVES_PER_SLICE, check_fits, estimate_eigenbasis, progress_log, speaks
from mhw.cache import resolve_cache
from mhw.errors import InputError, InputTypeError, MhwWarning, SolverError, remedy, warn
from mhw.mesh import Mesh
from mhw.operator import LaplaceBeltrami, laplace_beltrami, length_unit, one_norm, symmetric_form
from mhw.slicing import SlicingUnproven, blas_threads, inertia_below, sliced_pairs
from mhw.solvers import arpack_pairs, check_dense_fits, dense_pairs

__all__ = ["Eigenbasis", "eigenbasis", "eigenvalue_count", "solve_eigenproblem"]

log = logging.getLogger("mhw")

#: Below this many vertices ``solver="auto"`` is dense whatever k is.
DENSE_MAX_N = 1000
#: ``solver="auto"`` is dense for k above this fraction of n, while n ≤ DENSE_LIMIT_N.
DENSE_K_FRACTION = 0.3
#: The largest n for which ``solver="auto"`` goes dense because k is a large fraction of n
#: (a 12,000² matrix is 1.2 GB); beyond it only k ≥ n − 1 goes dense, up to the memory limit
#: of :func:`mhw.solvers.dense_pairs`.
DENSE_LIMIT_N = 12000
#: Spectrum slicing (mhw.slicing) from this many vertices and pairs on: there one ARPACK
#: solve spends most of its time orthogonalizing a 2k-vector Krylov space, and a slice's
#: semi-orthogonal Lanczos half as much. Since a slice's convergence checks and its BLAS
#: calls cost what they save (mhw.slicing._lanczos_vector), slicing is the faster route from
#: 5 pairs on: 0.81× ARPACK's CPU time on spot (2,930 vertices) at k = 5, 0.43–0.79× on
#: cheburashka and rocker-arm at k = 5–40 (``python benchmarks/bench_sizes.py --routes
#: --meshes spot cheburashka rocker-arm --k 5 10 20 40``; it was 50 pairs before).
SLICES_MIN_N = 2000
SLICES_MIN_K = 5


@dataclass(frozen=True, eq=False)
class Eigenbasis:
    """The first ``k`` Laplace–Beltrami eigenpairs of a mesh (Eq. 3).

    Attributes
    ----------
    values : ndarray, shape (k,)
        Eigenvalues λ_0 <= λ_1 <= ..., in normalized units when the operator
        was normalized (see ``length_unit``).
    vectors : ndarray, shape (n, k)
        Eigenfunctions φ_k as columns, M-orthonormal:
        ``vectors.T @ (mass[:, None] * vectors) = I``.
    mass : ndarray, shape (n,)
        The lumped mass defining the inner product ⟨f, g⟩ = Σ m_i f_i g_i.
    area_unit : float
        Mean vertex area divided out by the normalization (1.0 if none).
    dim : int
        Intrinsic dimension of the mesh (2 surface, 1 curve).
    key : str
        The operator's content hash (what the spectral cache is keyed on).
    meta : dict
        Operator parameters and solver facts (method, mass, solver, ...).
    operator : LaplaceBeltrami or None
        The operator the pairs belong to (set by :func:`eigenbasis`). With it,
        kernels are applied to what the basis leaves out too (:func:`mhw.apply_kernel`).
    """

    values: np.ndarray
    vectors: np.ndarray
    mass: np.ndarray
    area_unit: float = 1.0
    dim: int = 2
    key: str = ""
    meta: dict = field(default_factory=dict)
    operator: LaplaceBeltrami | None = field(default=None, repr=False, compare=False)

    @property
    def k(self) -> int:
        return int(self.values.shape[0])

    @property
    def n(self) -> int:
        return int(self.vectors.shape[0])

    @property
    def length_unit(self) -> float:
        """See :func:`mhw.operator.length_unit`."""
        return length_unit(self.area_unit, self.dim)

    @property
    def physical_values(self) -> np.ndarray:
        """Eigenvalues in the mesh's own units (1/length²)."""
        return self.values / self.length_unit**2

    def _check_signal(self, f: np.ndarray, name: str = "f") -> np.ndarray:
        f = np.asarray(f)
        if f.ndim not in (1, 2) or f.shape[0] != self.n:
            raise InputError(
                f"{name} must have shape ({self.n},) or ({self.n}, c) to match the basis' "
                f"{self.n} vertices, got {f.shape}"
            )
        return f

    def forward(self, f: np.ndarray) -> np.ndarray:
        """The manifold harmonic transform f̂(k) = ⟨f, φ_k⟩ (Eq. 4).

        ``f`` has shape (n,) or (n, c); the result has shape (k,) or (k, c).
        The inner product is the mass one: f̂ = Φᵀ M f.
        """
        f = self._check_signal(f)
        mf = f * (self.mass if f.ndim == 1 else self.mass[:, None])
        return self.vectors.T @ mf

    def inverse(self, f_hat: np.ndarray) -> np.ndarray:
        """Synthesis f = Σ_k f̂(k) φ_k (Eq. 4), exact inverse of :meth:`forward` on the span.

        ``f_hat`` has shape (k,) or (k, c); the result (n,) or (n, c).
        """
        f_hat = np.asarray(f_hat)
        if f_hat.shape[0] != self.k:
            raise InputError(f"f_hat must have {self.k} rows (one per eigenpair), got {f_hat.shape}")
        return self.vectors @ f_hat

    def project(self, f: np.ndarray) -> np.ndarray:
        """The M-orthogonal projection of ``f`` onto the span of the basis."""
        return self.inverse(self.forward(f))

    def truncate(self, k: int) -> Eigenbasis:
        """A basis of the first ``k`` pairs (a new object; this one is unchanged)."""
        if not 1 <= k <= self.k:
            raise InputError(f"k must be in 1..{self.k}, got {k}")
        meta = dict(self.meta)
        if "vector_errors" in meta:  # the same pairs: their error angles and residuals carry over
            angles, residuals = meta["vector_errors"]
            meta["vector_errors"] = (angles[:k], residuals[:k])
        return Eigenbasis(
            self.values[:k], self.vectors[:, :k], self.mass, self.area_unit, self.dim,
            self.key, meta, self.operator,
        )

    def residuals(self, operator: LaplaceBeltrami) -> np.ndarray:
        """Backward errors of the pairs, shape (k,).

        For the symmetric form ``A = M^{-1/2} S M^{-1/2}`` and ``y = M^{1/2} φ``
        (unit length), the residual of pair i is ``‖A y_i − λ_i y_i‖₂ / ‖A‖₁``,
        with the 1-norm ``‖A‖₁`` (an upper bound of ``‖A‖₂``) as the scale.
        """
        sq = np.sqrt(self.mass)[:, None]
        out = np.empty(self.k)
        # in blocks of columns: a few n × 32 temporaries, never copies of the whole basis
        for start in range(0, self.k, 32):
            cols = slice(start, min(start + 32, self.k))
            phi = np.asarray(self.vectors[:, cols], dtype=np.float64)
            r = (operator.stiffness @ phi) / sq - phi * sq * self.values[None, cols]
            out[cols] = np.linalg.norm(r, axis=0)
        return out / one_norm(operator.symmetric())

    def __repr__(self) -> str:
        return f"Eigenbasis(n={self.n}, k={self.k}, λ_max={self.values[-1]:.6g}, meta={self.meta})"


def mass_norm(mass: np.ndarray, f: np.ndarray) -> np.ndarray:
    """‖f‖_M = sqrt(Σ m_i f_i²) per channel: () for f of shape (n,), (c,) for (n, c)."""
    f = np.asarray(f, dtype=np.float64)
    m = mass if f.ndim == 1 else mass[:, None]
    return np.sqrt(np.sum(m * f * f, axis=0))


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


def _progress(desc: str, estimate=None):
    """A tqdm bar of solves; with an estimate, its total is the solves expected and its
    description the predicted memory and time.

    A solve the estimate predicts to be long (:func:`mhw.budget.speaks`) says so first on
    the ``mhw.progress`` logger (the CLI shows it) and shows its bar at once, its clock
    ticking every second even between updates (the slices of a round report together);
    where no bar is shown (stderr is not a terminal) its progress goes to that logger, a
    line every :data:`LOG_EVERY` seconds.
    """
    from tqdm import tqdm  # the text bar: works in terminals and notebooks without ipywidgets

    total = None
    if estimate is not None:
        per_pair = SOLVES_PER_PAIR + SOLVES_PER_SLICE / estimate.slice_pairs
        total = int(per_pair * estimate.k * 1.12)  # the slices' solves, with their overlap
        desc = f"{desc} (estimate: {estimate.peak_bytes / 1e9:.1f} GB, {estimate.seconds:.0f} s)"
        if speaks(estimate):
            progress_log.info("computing %s", estimate.summary())
    enabled, long = _progress_enabled(), estimate is not None and speaks(estimate)
    if not enabled and long:
        return _Ticking(_LoggedProgress(total, estimate), LOG_EVERY)
    bar = tqdm(desc=desc, total=total, unit=" solves", delay=0.0 if long else 2.0, mininterval=0.5,
               disable=not enabled, leave=False)
    return _Ticking(bar, 1.0) if enabled and long else bar


#: Seconds between the progress lines of a long solve when no bar is shown.
LOG_EVERY = 15.0


class _Ticking:
    """A progress object whose clock moves between updates: ``refresh`` every ``interval`` s."""

    def __init__(self, bar, interval: float) -> None:
        self.bar, self.interval = bar, interval
        self._clock = Periodic(lambda: self.bar.refresh(), interval, name="mhw-progress")

    def update(self, n: int = 1) -> None:
        self.bar.update(n)

    def __enter__(self):
        self._clock.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self._clock.__exit__(*exc)
        self.bar.close()


class _LoggedProgress:
    """The progress of a long solve as log lines, where a bar cannot be drawn (a log file, a pipe)."""

    def __init__(self, total: int | None, estimate) -> None:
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

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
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


def choose_solver(n: int, k: int) -> str:
    """The solver ``solver="auto"`` uses for ``k`` pairs of a connected ``n``-vertex operator.

    Dense LAPACK for small n, for k close to n, and for k above
    :data:`DENSE_K_FRACTION` of n while n ≤ :data:`DENSE_LIMIT_N`; spectrum slicing
    from :data:`SLICES_MIN_N` vertices and :data:`SLICES_MIN_K` pairs on; one
    ARPACK solve otherwise.
    """
    if n <= DENSE_MAX_N or k >= n - 1 or (k > DENSE_K_FRACTION * n and n <= DENSE_LIMIT_N):
        return "dense"
    return "slices" if n >= SLICES_MIN_N and k >= SLICES_MIN_K else "arpack"


def _connected_pairs(a: sp.csc_matrix, k: int, solver: str, *, area: float, null: np.ndarray,
                     estimate=None, dtype=np.float64, **options) -> tuple[np.ndarray, np.ndarray, dict]:
    """The k smallest pairs of one connected component's symmetric form ``a``.

    Runs the chosen solver (slicing that cannot prove its result falls back to
    ARPACK), sorts the pairs, and makes the zero eigenvalue and its vector, the
    null vector ``null`` = M^{1/2}·1, exact (:func:`_exact_constants`).
    """
    if solver == "auto":
        solver = choose_solver(a.shape[0], k)
    if solver not in ("dense", "arpack", "slices"):
        raise InputError(f"unknown solver {solver!r}; use 'auto', 'dense', 'slices' or 'arpack'")
    # a sparse solve's products are small below slicing's parallel size: BLAS on one thread
    # there (mhw.slicing.blas_threads); dense LAPACK keeps BLAS's threads
    threads = contextlib.nullcontext() if solver == "dense" else blas_threads(a.shape[0])
    if solver == "dense":
        check_dense_fits(a.shape[0])  # refused before the estimate and the bar announce the solve
    with _progress("eigenbasis", estimate) as bar, threads:
        if solver == "slices":
            try:
                w, y, report = sliced_pairs(a, k, area=area, progress=bar, dtype=dtype)
            except SlicingUnproven as exc:
                log.info("spectrum slicing could not prove its result complete (%s); using one "
                         "ARPACK solve", exc)
                solver = "arpack"
        if solver == "arpack":
            w, y, report = arpack_pairs(a, k, progress=bar, **options)
        elif solver == "dense":
            w, y, report = dense_pairs(a, k)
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
    # one rank-1 update in place (BLAS ger on the Fortran-ordered columns): 0.26 s against
    # 2.7 s for blocks of np.outer at 800K vertices × 300 pairs
    ger = la.get_blas_funcs("ger", (rest,))
    fixed = ger(-1.0, u, u @ rest, a=rest if rest.flags.f_contiguous else np.asfortranarray(rest),
                overwrite_a=True)
    if not np.shares_memory(fixed, rest):
        rest[...] = fixed


def _components_pairs(a: sp.csc_matrix, mass: np.ndarray, k: int, labels: np.ndarray, solver: str,
                      **options) -> tuple[np.ndarray, np.ndarray, dict]:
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
    stiffness: sp.spmatrix,
    mass: np.ndarray,
    k: int,
    *,
    solver: str = "auto",
    tol: float = 0.0,
    maxiter: int | None = None,
    estimate=None,
    dtype=np.float64,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """The ``k`` smallest pairs of ``S φ = λ diag(mass) φ``.

    Returns ``(values (k,), vectors (n, k) M-orthonormal, report)``; ``report``
    names the solver used. ``solver`` is "auto" (:func:`choose_solver`),
    "dense" (:func:`mhw.solvers.dense_pairs`), "slices"
    (:func:`mhw.slicing.sliced_pairs`) or "arpack"
    (:func:`mhw.solvers.arpack_pairs`); ``tol`` and ``maxiter`` go to ARPACK.
    Several connected components are solved one by one. ``estimate`` (a
    :class:`mhw.budget.SolveEstimate`) is shown on the progress bar. ``dtype`` is the
    vectors' storage (spectrum slicing stitches them straight into it).
    """
    n = mass.shape[0]
    if not 1 <= k <= n:
        raise InputError(f"k must be in 1..{n}, got {k}")
    a = symmetric_form(stiffness, mass)
    n_comp, labels = connected_components(a, directed=False)
    options = {"tol": tol, "maxiter": maxiter, "estimate": estimate}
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
    and diagonal pivots (:func:`mhw.slicing.inertia_below`).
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


def _as_operator(mesh_or_operator, method: str, mass_type: str, normalize: bool) -> LaplaceBeltrami:
    if isinstance(mesh_or_operator, Mesh):
        return laplace_beltrami(mesh_or_operator, method=method, mass_type=mass_type, normalize=normalize)
    if isinstance(mesh_or_operator, LaplaceBeltrami):
        return mesh_or_operator
    raise InputTypeError(
        f"eigenbasis expects an mhw.Mesh or mhw.LaplaceBeltrami, got {type(mesh_or_operator).__name__}"
    )


def _pair_count(k, n: int) -> int:
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise InputError(f"k must be a positive integer, got {k!r}")
    if k > n:
        warn(f"{remedy('k', k)} is more than the {n} vertices; computing all {n} pairs", MhwWarning)
    return int(min(k, n))


def eigenbasis(
    mesh_or_operator: Mesh | LaplaceBeltrami,
    k: int,
    *,
    method: str = "cotan",
    mass_type: str = "voronoi",
    normalize: bool = True,
    cache=True,
    dtype=np.float64,
    solver: str = "auto",
    mass: str | None = None,
) -> Eigenbasis:
    """The ``k`` smallest Laplace–Beltrami eigenpairs of a mesh (Eq. 3).

    The one place where operator, cache and solver meet: the operator is built
    (or taken), the cache is asked for its pairs, and only on a miss
    :func:`solve_eigenproblem` runs and the cache stores what it found.

    Parameters
    ----------
    mesh_or_operator : Mesh or LaplaceBeltrami
        A mesh (the operator is built with ``method``, ``mass_type`` and
        ``normalize``, see :func:`mhw.laplace_beltrami`) or a ready operator.
    k : int
        Number of pairs. Above ``n`` it is lowered to ``n`` with a warning.
    cache : bool, path or SpectralCache
        ``True`` uses the default spectral cache (``MHW_CACHE_DIR`` or the
        user cache folder), a path or a :class:`mhw.SpectralCache` uses that
        folder, ``False`` computes without the cache.
    dtype : float64 or float32
        Storage type of the eigenvectors (computed in float64 either way).
    solver : {"auto", "arpack", "slices", "dense"}
        "auto" uses dense LAPACK for small ``n`` or ``k`` close to ``n``,
        spectrum slicing (:mod:`mhw.slicing`, proven complete by inertia
        counts) from :data:`SLICES_MIN_N` vertices and :data:`SLICES_MIN_K` pairs on, and
        one ARPACK solve otherwise
        (:func:`choose_solver`). Slicing runs its slices in worker processes on
        meshes of 20,000 vertices or more; ``MHW_WORKERS=1`` keeps it in this process.
    mass : str, optional
        The old name of ``mass_type`` (deprecated).

    Returns
    -------
    Eigenbasis
        ``values`` (k,) ascending, ``vectors`` (n, k) M-orthonormal.

    Boundaries get the free (Neumann) condition; each connected component
    contributes one zero eigenvalue.

    Examples
    --------
    >>> import numpy as np, mhw
    >>> basis = mhw.eigenbasis(mhw.shapes.icosphere(2), 9, cache=False)
    >>> basis.values.shape, basis.vectors.shape
    ((9,), (162, 9))
    >>> bool(np.allclose(basis.vectors.T @ (basis.mass[:, None] * basis.vectors), np.eye(9)))
    True
    """
    if mass is not None:
        warn("eigenbasis(mass=...) is renamed mass_type=...; the old name goes in the next release",
             DeprecationWarning)
        mass_type = mass
    dtype = np.dtype(dtype)
    if dtype not in (np.dtype(np.float64), np.dtype(np.float32)):
        raise InputError(f"dtype must be float64 or float32, got {dtype}")
    if isinstance(mesh_or_operator, Mesh) and isinstance(k, (int, np.integer)) and k >= 1:
        # refused from n alone, in well under a second, before even the operator is built
        check_fits(estimate_eigenbasis(mesh_or_operator.n_vertices, k, dtype=dtype))
    op = _as_operator(mesh_or_operator, method, mass_type, normalize)
    k = _pair_count(k, op.n)
    store = resolve_cache(cache)
    stored = store.load(op.key, op.mass, k, dtype) if store is not None else None
    if stored is not None:
        values, vectors, meta = stored.values, stored.vectors, stored.meta
    else:
        estimate = estimate_eigenbasis(op.n, k, dtype=dtype, nnz=op.stiffness.nnz)
        check_fits(estimate)  # before any large allocation: the MemoryBudgetError has the ways out
        log.info("eigenbasis: %s", estimate)
        values, vectors, report = solve_eigenproblem(op.stiffness, op.mass, k, solver=solver,
                                                     estimate=estimate, dtype=dtype)
        meta = {"method": op.method, "mass": op.mass_type, "normalize": op.normalize, **report}
        vectors = np.asfortranarray(vectors.astype(dtype, copy=False))
        if store is not None:
            store.save(op.key, values, vectors, op.mass, meta, area_unit=op.area_unit, dim=op.dim)
    return Eigenbasis(values=values, vectors=vectors, mass=op.mass, area_unit=op.area_unit,
                      dim=op.dim, key=op.key, meta=meta, operator=op)
