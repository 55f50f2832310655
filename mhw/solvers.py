"""Two eigen-solvers for the symmetric form A = M^{-1/2} S M^{-1/2} of one connected component.

Each is a function of the same shape, ``(a, k) -> (values, vectors, report)``:
the ``k`` smallest eigenvalues of the symmetric positive semi-definite ``a``
(ascending), their orthonormal eigenvectors as columns (n, k), and a small
JSON-able dict saying how they were found. The third of the kind, spectrum
slicing, is :func:`mhw.slicing.sliced_pairs`; :func:`mhw.eigen.solve_eigenproblem`
chooses among them.

- :func:`dense_pairs`: LAPACK on the dense matrix (small n, or k close to n).
- :func:`arpack_pairs`: one shift-invert Lanczos (ARPACK) around a small
  negative shift, with one sparse LU reused for every solve, and Sylvester's
  inertia as the proof that no pair below λ_k was missed
  (:func:`mhw.slicing.complete_by_inertia`).
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from mhw.errors import SolverError, remedy
from mhw.slicing import complete_by_inertia, rayleigh_ritz, start_vector

__all__ = ["check_dense_fits", "dense_pairs", "arpack_pairs", "DENSE_MAX_BYTES"]

log = logging.getLogger("mhw")

#: The largest dense matrix :func:`dense_pairs` forms (n = 24,000 in float64: 4.6 GB).
DENSE_MAX_BYTES = 8 * 24000**2


def check_dense_fits(n: int) -> None:
    """SolverError naming the remedy when a dense solve of n vertices would not fit."""
    if 8 * n * n > DENSE_MAX_BYTES:
        raise SolverError(
            f"a dense eigen-solve on n={n} vertices would need {8 * n * n / 1e9:.1f} GB; "
            f"ask for {remedy('fewer_pairs')}: k well below n is solved sparsely{remedy('solver_auto')}"
        )


def dense_pairs(a: sp.spmatrix, k: int, *, progress=None) -> tuple[np.ndarray, np.ndarray, dict]:
    """The ``k`` smallest pairs of ``a`` by dense LAPACK (``eigh`` on an index subset).

    Exact to round-off and complete by construction; costs O(n³) time and n² floats.
    """
    check_dense_fits(a.shape[0])
    dense = a.toarray() if sp.issparse(a) else np.array(a, dtype=np.float64)
    w, y = la.eigh(dense, subset_by_index=[0, k - 1], check_finite=False, overwrite_a=True)
    return w, y, {"solver": "dense"}


def _shifted_lu(a: sp.spmatrix, shift: float):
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


def arpack_pairs(a: sp.spmatrix, k: int, *, tol: float = 0.0, maxiter: int | None = None,
                 progress=None) -> tuple[np.ndarray, np.ndarray, dict]:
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

    def solve(x):
        nonlocal solves  # counted here: a disabled progress bar does not count
        solves += 1
        if progress is not None:
            progress.update(1)
        return lu.solve(np.asarray(x, dtype=np.float64))

    op = sla.LinearOperator((n, n), matvec=solve, dtype=np.float64)
    attempts = [
        dict(ncv=None, maxiter=maxiter or max(1000, 10 * k)),
        dict(ncv=min(n - 1, max(4 * k + 1, 40)), maxiter=(maxiter or 1000) * 5),
    ]
    w = y = last_error = None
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
    if w is None:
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
