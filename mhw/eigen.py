"""The eigen-system {λ_k, φ_k} of the Laplace–Beltrami operator (paper Eq. 3–4).

We solve ``S φ = λ M φ`` for the ``k`` smallest pairs. With ``M = diag(m)`` this
is the standard symmetric problem ``A y = λ y`` for ``A = M^{-1/2} S M^{-1/2}``
and ``φ = M^{-1/2} y``, which we solve by shift-invert Lanczos (ARPACK) around a
small negative shift, with one sparse LU factorization of ``A - σI`` reused for
every solve. Many pairs on a large mesh go to spectrum slicing (:mod:`mhw.slicing`:
several shifts, in parallel worker processes, proven complete by inertia counts);
small problems, and ``k`` close to ``n``, go to dense LAPACK.

The eigenvectors are orthonormal in the **mass inner product**:
``vectors.T @ diag(mass) @ vectors = I`` — *not* in the Euclidean one.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as sla
from scipy.sparse.csgraph import connected_components

from mhw.errors import InputError, InputTypeError, MhwWarning, SolverError, warn
from mhw.mesh import Mesh
from mhw.operator import LaplaceBeltrami, laplace_beltrami, one_norm, symmetric_form
from mhw.slicing import (
    complete_by_inertia,
    inertia_below,
    rayleigh_ritz,
    solve_by_slices,
    start_vector,
)

__all__ = ["Eigenbasis", "eigenbasis", "eigenvalue_count", "solve_eigenproblem"]

log = logging.getLogger("mhw")

#: Below this many vertices the dense solver is used whatever k is.
DENSE_MAX_N = 1000
#: Dense solver for k above this fraction of n (when n allows a dense matrix).
DENSE_K_FRACTION = 0.3
#: The largest n for which a dense matrix is formed (about 1.2 GB in float64).
DENSE_LIMIT_N = 12000
#: Spectrum slicing (mhw.slicing) from this many vertices and pairs on: there one ARPACK
#: solve spends most of its time orthogonalizing a 2k-vector Krylov space, and a slice's
#: semi-orthogonal Lanczos half as much. Measured: benchmarks/eigen_routes.py --thresholds.
SLICES_MIN_N = 2000
SLICES_MIN_K = 50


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
        """``area_unit ** (1/dim)``: λ_phys = λ / length_unit², t_phys = t · length_unit²."""
        return float(self.area_unit ** (1.0 / self.dim))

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
        phi = np.asarray(self.vectors, dtype=np.float64)
        sq = np.sqrt(self.mass)[:, None]
        r = (operator.stiffness @ phi) / sq - phi * sq * self.values[None, :]
        return np.linalg.norm(r, axis=0) / one_norm(operator.symmetric())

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


def _progress(desc: str):
    from tqdm import tqdm  # the text bar: works in terminals and notebooks without ipywidgets

    return tqdm(desc=desc, unit=" solves", delay=2.0, mininterval=0.5,
                disable=not _progress_enabled(), leave=False)


def _sign_fixes(y: np.ndarray) -> np.ndarray:
    """±1 per column making its largest-magnitude entry positive (reproducible output)."""
    idx = np.argmax(np.abs(y), axis=0)
    s = np.sign(y[idx, np.arange(y.shape[1])])
    s[s == 0] = 1.0
    return s


def _solve_symmetric(a: sp.csc_matrix, k: int, solver: str, tol: float,
                     maxiter: int | None, progress, area: float | None = None,
                     null: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """The k smallest pairs of the symmetric PSD ``a`` (one connected component).

    ``null`` is its null vector M^{1/2}·1 when known: the zero eigenvalue's
    vector is then made exact (:func:`_exact_constants`).
    """
    n = a.shape[0]
    if solver == "auto":
        dense = n <= DENSE_MAX_N or k >= n - 1 or (k > DENSE_K_FRACTION * n and n <= DENSE_LIMIT_N)
        sliced = area is not None and n >= SLICES_MIN_N and k >= SLICES_MIN_K
        solver = "dense" if dense else ("slices" if sliced else "arpack")
    diag_scale = float(np.mean(a.diagonal()))
    shift = 1e-8 * diag_scale if diag_scale > 0 else 1e-8  # below 0: A + shift·I is definite
    got = None
    if solver == "slices":
        with progress() as bar:
            got = solve_by_slices(a, k, float(area if area is not None else n), progress=bar)
        if got is None:
            log.info("spectrum slicing could not prove its result complete; using one ARPACK solve")
            solver = "arpack"
    if solver == "arpack" and k >= n - 1:
        raise SolverError(f"ARPACK needs k < n - 1 (k={k}, n={n}); use solver='dense'")
    info: dict = {"solver": solver}
    if got is not None:
        w, y, info = got  # orthonormal: mhw.slicing has made sure
    elif solver == "dense":
        if n > DENSE_LIMIT_N * 2:
            raise SolverError(
                f"a dense eigen-solve on n={n} vertices would need {8 * n * n / 1e9:.1f} GB; "
                f"ask for fewer pairs (k < {int(DENSE_K_FRACTION * n)}) to use the sparse solver"
            )
        w, y = la.eigh(a.toarray(), subset_by_index=[0, k - 1], check_finite=False)
    elif solver == "arpack":
        try:
            lu = sla.splu(
                (a + shift * sp.identity(n, format="csc")).tocsc(),
                permc_spec="MMD_AT_PLUS_A",
                options={"SymmetricMode": True},
            )
        except RuntimeError as exc:
            raise SolverError(
                f"the shifted operator could not be factorized ({exc}); the mesh is probably "
                "degenerate: try mhw.clean_mesh(mesh) or method='robust'"
            ) from None
        w = y = None
        solves = [0]  # counted here: a disabled progress bar does not count
        with progress() as bar:

            def solve(x):
                bar.update(1)
                solves[0] += 1
                return lu.solve(np.asarray(x, dtype=np.float64))

            op = sla.LinearOperator((n, n), matvec=solve, dtype=np.float64)
            attempts = [
                dict(ncv=None, maxiter=maxiter or max(1000, 10 * k)),
                dict(ncv=min(n - 1, max(4 * k + 1, 40)), maxiter=(maxiter or 1000) * 5),
            ]
            last_error: Exception | None = None
            for i, opts in enumerate(attempts):
                try:
                    w, y = sla.eigsh(a, k, sigma=-shift, which="LM", OPinv=op, tol=tol,
                                     v0=start_vector(n), **opts)
                    break
                except sla.ArpackNoConvergence as exc:
                    last_error = exc
                    log.warning("ARPACK did not converge (attempt %d); retrying with ncv=%s",
                                i + 1, attempts[-1]["ncv"])
                except sla.ArpackError as exc:
                    last_error = exc
                    break
            if w is None:
                raise SolverError(
                    f"the eigen-solver did not converge for k={k} on n={n} ({last_error}); "
                    "ask for fewer pairs, or check the mesh with mhw.diagnose(mesh) and follow its "
                    "remedy (mhw.clean_mesh, method='robust')"
                )
            orth = np.abs(y.T @ y - np.eye(k)).max()
            if orth > 1e-12:
                w, y = rayleigh_ritz(a, y)
            order = np.argsort(w, kind="stable")
            # Lanczos can miss a copy of a repeated eigenvalue without a trace in the residuals:
            # one inertia count proves the k pairs are the k smallest, or finds the missed ones
            proven = complete_by_inertia(a, w[order], y[:, order], bar)
            info["solves"] = solves[0]
        if proven is None:
            raise SolverError(
                f"the {k} eigenpairs do not match Sylvester's count of the eigenvalues below "
                f"{w.max():.6g} on n={n}; check the mesh with mhw.diagnose(mesh)"
            )
        w, y, missed = proven
        info["shift"] = -shift
        if missed:
            info["recovered"] = missed
    else:
        raise InputError(f"unknown solver {solver!r}; use 'auto', 'dense', 'slices' or 'arpack'")
    order = np.argsort(w, kind="stable")
    w = np.maximum(w[order], 0.0)
    if np.any(order != np.arange(order.size)):
        y = y[:, order]
    # a connected component has exactly one zero eigenvalue (the constants): snap its
    # round-off (~1e-16) so that ψ̂(0) = 0 holds exactly, as in Section 4.2.2
    if w[0] <= 1e-10 * one_norm(a):
        w[0] = 0.0
        if null is not None:
            _exact_constants(y, null)
    return w, y, info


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
    for start in range(1, y.shape[1], 64):
        block = y[:, start:start + 64]
        block -= np.outer(u, u @ block)


def solve_eigenproblem(
    stiffness: sp.spmatrix,
    mass: np.ndarray,
    k: int,
    *,
    solver: str = "auto",
    tol: float = 0.0,
    maxiter: int | None = None,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """The ``k`` smallest pairs of ``S φ = λ diag(mass) φ``.

    Returns ``(values (k,), vectors (n, k) M-orthonormal, info)``; ``info``
    names the solver used. ``solver`` is "auto", "dense", "slices" or "arpack".

    A mesh of several connected components is block diagonal: each component
    is solved on its own (its k smallest pairs, or all of a small one) and the
    k smallest of the union are kept, so that a thousand tiny pieces cost a
    thousand tiny dense solves and every zero eigenvalue is found.
    """
    n = mass.shape[0]
    if not 1 <= k <= n:
        raise InputError(f"k must be in 1..{n}, got {k}")
    d = 1.0 / np.sqrt(mass)
    a = symmetric_form(stiffness, mass)
    n_comp, labels = connected_components(a, directed=False)
    if n_comp == 1:
        w, y, info = _solve_symmetric(a, k, solver, tol, maxiter, lambda: _progress("eigenbasis"),
                                      area=float(mass.sum()), null=np.sqrt(mass))
    else:
        values, columns, rows, solvers = [], [], [], set()
        order = np.argsort(labels, kind="stable")
        bounds = np.searchsorted(labels[order], np.arange(n_comp + 1))
        with _progress("eigenbasis (components)") as bar:
            for c in range(n_comp):
                idx = order[bounds[c]: bounds[c + 1]]
                kc = min(k, idx.size)
                sub = a[idx][:, idx].tocsc()
                if idx.size == 1:
                    wc, yc, ic = np.zeros(1), np.ones((1, 1)), {"solver": "dense"}
                else:
                    wc, yc, ic = _solve_symmetric(sub, kc, solver, tol, maxiter,
                                                  lambda: _progress("eigenbasis"),
                                                  area=float(mass[idx].sum()), null=np.sqrt(mass[idx]))
                solvers.add(ic["solver"])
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
        w = w_all[pick]
        info = {"solver": "+".join(sorted(solvers)), "components": int(n_comp)}
    if not (np.isfinite(w).all() and np.isfinite(y).all()):
        raise SolverError("the eigen-solver returned NaN; check the mesh with mhw.diagnose(mesh)")
    # φ = M^{-1/2} y with the signs fixed, in place: y is a fresh array of the solver's
    signs = _sign_fixes(y)
    vectors = np.asfortranarray(y)
    vectors *= d[:, None]
    vectors *= signs[None, :]
    return w, vectors, info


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


def eigenbasis(
    mesh_or_operator: Mesh | LaplaceBeltrami,
    k: int,
    *,
    method: str = "cotan",
    mass: str = "voronoi",
    normalize: bool = True,
    cache=True,
    dtype=np.float64,
    solver: str = "auto",
) -> Eigenbasis:
    """The ``k`` smallest Laplace–Beltrami eigenpairs of a mesh (Eq. 3).

    Parameters
    ----------
    mesh_or_operator : Mesh or LaplaceBeltrami
        A mesh (the operator is built with ``method``, ``mass`` and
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
        counts) for large ``n`` and ``k``, and one ARPACK solve otherwise.
        Slicing runs its slices in worker processes on meshes of 20,000
        vertices or more; ``MHW_WORKERS=1`` keeps it in this process.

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
    from mhw.cache import SpectralCache, resolve_cache

    if isinstance(mesh_or_operator, Mesh):
        op = laplace_beltrami(mesh_or_operator, method=method, mass=mass, normalize=normalize)
    elif isinstance(mesh_or_operator, LaplaceBeltrami):
        op = mesh_or_operator
    else:
        raise InputTypeError(
            f"eigenbasis expects an mhw.Mesh or mhw.LaplaceBeltrami, got "
            f"{type(mesh_or_operator).__name__}"
        )
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise InputError(f"k must be a positive integer, got {k!r}")
    k = int(k)
    if k > op.n:
        warn(
            f"k={k} is more than the {op.n} vertices; computing all {op.n} pairs",
            MhwWarning,
        )
        k = op.n
    dtype = np.dtype(dtype)
    if dtype not in (np.dtype(np.float64), np.dtype(np.float32)):
        raise InputError(f"dtype must be float64 or float32, got {dtype}")

    store: SpectralCache | None = resolve_cache(cache)
    meta = {"method": op.method, "mass": op.mass_type, "normalize": op.normalize}
    if store is not None:
        hit = store.load(op, k, dtype)
        if hit is not None:
            return replace(hit, operator=op)
    values, vectors, info = solve_eigenproblem(op.stiffness, op.mass, k, solver=solver)
    meta.update(info)
    basis = Eigenbasis(
        values=values,
        vectors=np.asfortranarray(vectors.astype(dtype, copy=False)),
        mass=op.mass,
        area_unit=op.area_unit,
        dim=op.dim,
        key=op.key,
        meta=meta,
        operator=op,
    )
    if store is not None:
        store.save(op, basis)
    return basis
