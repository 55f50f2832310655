"""Sparse factorizations of A − σI that also count the eigenvalues below σ (Sylvester's inertia).

Every shift-invert solve of mhw comes here (:mod:`mhw.spectral.lanczos`, :mod:`mhw.spectral.inertia`,
:mod:`mhw.spectral.eigen`, :func:`mhw.spectral.eigenvalue_count`). Two backends, chosen by :func:`factorize`:

- ``"pardiso"``: Intel MKL PARDISO (the ``mkl`` wheel) on the symmetric indefinite
  matrix (``mtype=-2``: METIS nested dissection, or minimum degree on small meshes
  (:data:`NESTED_DISSECTION_MIN_N`), supernodal LDLᵀ). It keeps only one
  triangle, so its factor takes about a quarter of SuperLU's memory. The pivots are 1×1
  (diagonal) first, whose solves are faster than with Bunch–Kaufman's 2×2 pivots (``python
  benchmarks/bench_large.py --blocks`` measures both);
  a factorization that had to perturb a 1×1 pivot is redone with Bunch–Kaufman. Krylov blocks
  do not pay: a block's solves cost less per column, but a slice then needs more Krylov vectors
  and takes longer (``--blocks`` measures that too). Its inertia
  (the counts of negative and positive pivots of D, ``iparm[22]`` and ``iparm[21]``) is
  exact for the matrix it factored; when pivots had to be perturbed (``iparm[13] > 0``)
  the count is withheld (``below = None``). MKL runs sequentially (its threading layer is
  set before first use), so that forked slicing workers never inherit OpenMP threads.
- ``"superlu"``: scipy's SuperLU with symmetric-mode diagonal pivots, whose U's diagonal
  gives the inertia when no row was interchanged (see :func:`_superlu`).

``MHW_FACTOR=superlu`` (or ``pardiso``) forces one; by default PARDISO where MKL loads.

:func:`inverse_diagonal` gives the diagonal of (A − σI)⁻¹ without its columns, by the
Takahashi recurrences on SuperLU's LDLᵀ (the diagonal bounds of :mod:`mhw.wavelets.diagonal`).
"""

from __future__ import annotations

import contextlib
import ctypes
import glob
import logging
import os
import sys
import weakref
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from mhw.errors import InputError

__all__ = ["ShiftedFactor", "factorize", "backend", "inverse_diagonal"]

log = logging.getLogger("mhw")

_MKL: dict[str, ctypes.CDLL | None] = {}


def _mkl() -> ctypes.CDLL | None:
    """MKL's runtime library with ``pardiso`` typed, or None when it cannot be loaded."""
    if "lib" in _MKL:
        return _MKL["lib"]
    lib = None
    names = sorted(glob.glob(os.path.join(sys.prefix, "lib", "libmkl_rt.so*")), key=len)
    for name in names + ["libmkl_rt.so.2", "libmkl_rt.so"]:
        try:
            lib = ctypes.CDLL(name)
            break
        except OSError:
            continue
    if lib is not None:
        try:
            lib.MKL_Set_Threading_Layer(ctypes.c_int(1))  # MKL_THREADING_SEQUENTIAL: fork-safe
            p = ctypes.POINTER
            lib.pardiso.argtypes = [p(ctypes.c_int64), p(ctypes.c_int32), p(ctypes.c_int32), p(ctypes.c_int32),
                                    p(ctypes.c_int32), p(ctypes.c_int32), ctypes.c_void_p, ctypes.c_void_p,
                                    ctypes.c_void_p, ctypes.c_void_p, p(ctypes.c_int32), ctypes.c_void_p,
                                    p(ctypes.c_int32), ctypes.c_void_p, ctypes.c_void_p, p(ctypes.c_int32)]
            lib.pardiso.restype = None
        except AttributeError:  # an MKL without PARDISO
            lib = None
    _MKL["lib"] = lib
    return lib


def _loaded_mkl() -> ctypes.CDLL:
    """MKL's library, where PARDISO runs: it loaded, or :func:`backend` would not have chosen PARDISO."""
    lib = _mkl()
    if lib is None:
        raise RuntimeError("PARDISO runs only where MKL loads (mhw.spectral.factor.backend)")
    return lib


def backend() -> str:
    """The backend :func:`factorize` uses: ``MHW_FACTOR`` if set, else PARDISO where MKL loads."""
    env = os.environ.get("MHW_FACTOR", "").strip().lower()
    if env not in ("", "pardiso", "superlu"):
        raise InputError(f"MHW_FACTOR must be 'pardiso' or 'superlu', got {env!r}")
    if env == "superlu":
        return "superlu"
    if _mkl() is not None:
        return "pardiso"
    if env == "pardiso":
        raise InputError("MHW_FACTOR=pardiso but MKL cannot be loaded; pip install mkl")
    return "superlu"


class ShiftedFactor:
    """A factorization of A − σI: ``solve(x)`` for x (n,) or (n, b), ``below`` (the number of
    eigenvalues of A under σ, or None when the factorization cannot prove it), ``bytes`` (its
    memory), ``backend`` and ``pivots`` (PARDISO's: ``"1x1"``, or ``"bunch-kaufman"`` where a 1×1
    pivot had to be perturbed)."""

    def __init__(self, solve: Callable[[np.ndarray], np.ndarray], below: int | None, nbytes: float, name: str,
                 close: Callable[[], None] | None = None) -> None:
        self._solve, self.below, self.bytes, self.backend = solve, below, nbytes, name
        self._close = close
        self.pivots: str | None = None

    def solve(self, x: np.ndarray) -> np.ndarray:
        return self._solve(np.asarray(x, dtype=np.float64))

    def close(self) -> None:
        if self._close is not None:
            self._close()
            self._close = None


def factorize(a: sp.csr_matrix | sp.csc_matrix, sigma: float, *, using: str | None = None) -> ShiftedFactor:
    """Factorize A − σI (A symmetric); RuntimeError if it is singular to working precision."""
    using = backend() if using is None else using
    if using == "pardiso":
        return _pardiso(a, sigma)
    return _superlu(a, sigma)


def _superlu(a: sp.csr_matrix | sp.csc_matrix, sigma: float) -> ShiftedFactor:
    """SuperLU with symmetric-mode diagonal pivots; the inertia from U's diagonal.

    Why the count is valid: with ``SymmetricMode`` SuperLU applies the column
    ordering Pc to the rows as well, and ``diag_pivot_thresh=0`` makes it take the
    diagonal entry as the pivot whenever that is non-zero. When the row permutation
    it reports equals the column one (``perm_r == perm_c``), no row interchange
    happened, so P (A − σI) Pᵀ = L U with L unit lower triangular; the symmetry and
    the uniqueness of an LDU factorization give U = D Lᵀ with D = diag(U). Then
    A − σI = (PᵀL) D (PᵀL)ᵀ is congruent to D, and Sylvester's law of inertia says
    the number of negative entries of D is the number of eigenvalues below σ. When
    the permutations differ (a zero pivot forced an interchange), U is not D Lᵀ and
    its diagonal says nothing about the inertia: the count is None. Without pivoting
    for size, D can be computed with a large element growth; a count that is then
    wrong cannot go unnoticed, because every count is compared with the eigenvalues
    actually found (:func:`mhw.spectral.inertia.complete_by_inertia`), and a mismatch leads to
    another solve or an error, never to a result.
    """
    n = a.shape[0]
    lu = sla.splu((a - sigma * sp.identity(n, format="csc")).tocsc(), permc_spec="MMD_AT_PLUS_A",
                  diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    below = int(np.sum(lu.U.diagonal() < 0)) if np.array_equal(lu.perm_r, lu.perm_c) else None
    return ShiftedFactor(lu.solve, below, 12.0 * (lu.L.nnz + lu.U.nnz), "superlu")


#: PARDISO's control parameters (0-based iparm) that mhw sets; the rest are MKL's defaults.
_IPARM = {0: 1,    # not all defaults
          1: 2,    # METIS nested dissection (minimum degree below NESTED_DISSECTION_MIN_N)
          7: 0,    # iterative refinement only after perturbed pivots (two steps)
          9: 13,   # perturb pivots below 1e-13 ‖A‖ (and report them in iparm[13])
          10: 0, 12: 0,  # no scaling or matching: they would change the inertia's meaning
          17: -1,  # report the factor's non-zeros
          20: 0,   # 1×1 diagonal pivots (Bunch–Kaufman's 2×2 ones where a 1×1 is perturbed)
          34: 1}   # zero-based indices


#: From this many vertices PARDISO orders by METIS nested dissection, below by minimum degree:
#: on small meshes minimum degree has less fill and a faster analysis, factorization and solve;
#: on large ones nested dissection has less fill (``python benchmarks/bench_sizes.py``; the figures
#: are in benchmarks/README.md).
NESTED_DISSECTION_MIN_N = 40_000


class _Analysis:
    """One PARDISO handle with the symbolic analysis (METIS ordering, supernodes) of A's pattern.

    The analysis (phase 11) is most of a factorization's time on large meshes and depends
    only on the pattern of the upper triangle of A − σI, the same for every σ: each new shift
    is a numerical factorization (phase 22) on the handle. One factor at a time lives on it
    (``busy``); a second one asked for meanwhile gets a handle of its own. Closing a factor
    frees its numerical part (phase 0) and keeps the analysis.
    """

    def __init__(self, a: sp.csr_matrix | sp.csc_matrix) -> None:
        n = a.shape[0]
        upper = sp.triu(a + sp.identity(n, format="csr"), format="csr")  # the diagonal in the pattern
        upper.sort_indices()
        self.diagonal = upper.indptr[:-1].astype(np.int64)  # sorted rows of an upper triangle start with it
        upper.data[self.diagonal] -= 1.0  # A's own values back
        self.n = n
        self.base = np.ascontiguousarray(upper.data, dtype=np.float64)
        self.data = self.base.copy()
        self.ia, self.ja = upper.indptr.astype(np.int32), upper.indices.astype(np.int32)
        self.handle, self.iparm = np.zeros(64, dtype=np.int64), np.zeros(64, dtype=np.int32)
        for i, v in _IPARM.items():
            self.iparm[i] = v
        if n < NESTED_DISSECTION_MIN_N:
            self.iparm[1] = 0  # minimum degree: less fill and a faster analysis on small meshes
        self.busy = False
        self.analysed = False
        self._solve_args: tuple | None = None
        self._release = weakref.finalize(self, _release, self.handle, self.ia, self.ja, self.data, self.iparm, n)

    def call(self, phase: int, b: np.ndarray, nrhs: int) -> np.ndarray:
        x = np.empty_like(b)
        _call(self.handle, phase, self.n, self.data, self.ia, self.ja, nrhs, self.iparm, b, x)
        return x

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Phase 33 on ``b`` (n,) or (n, nrhs) Fortran-ordered: the arguments' pointers are made
        once per handle (on small factors, building them anew would be a visible part of a solve)."""
        if self._solve_args is None:
            self._solve_args = (self.handle.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)), ctypes.byref(_ONE),
                                ctypes.byref(_ONE), ctypes.byref(_MTYPE), ctypes.byref(_PHASE_SOLVE),
                                ctypes.byref(ctypes.c_int32(self.n)), self.data.ctypes.data, self.ia.ctypes.data,
                                self.ja.ctypes.data, None)
            self._iparm_ptr = self.iparm.ctypes.data
        x = np.empty_like(b)
        err = ctypes.c_int32(0)
        nrhs = ctypes.c_int32(1 if b.ndim == 1 else b.shape[1])
        _loaded_mkl().pardiso(*self._solve_args, ctypes.byref(nrhs), self._iparm_ptr, ctypes.byref(_ZERO),
                       b.ctypes.data, x.ctypes.data, ctypes.byref(err))
        if err.value != 0:
            raise RuntimeError(f"PARDISO error {err.value} (phase 33; -4: a zero pivot, -2: out of memory)")
        return x

    def factor(self, sigma: float) -> ShiftedFactor:
        self.data[:] = self.base
        self.data[self.diagonal] -= sigma
        if not self.analysed:
            self.call(11, np.zeros(self.n), 1)
            self.analysed = True
        self.iparm[20] = _IPARM[20]
        self.call(22, np.zeros(self.n), 1)
        if self.iparm[13] > 0 and self.iparm[20] == 0:
            # a 1×1 pivot was perturbed (A − σI has a small leading minor there): Bunch–Kaufman's
            # 2×2 pivots factorize it exactly, on the same analysis
            self.iparm[20] = 1
            self.call(22, np.zeros(self.n), 1)
        perturbed = int(self.iparm[13])
        below = int(self.iparm[22]) if perturbed == 0 else None
        if perturbed:
            log.info("PARDISO perturbed %d pivots at σ=%.6g; no inertia count from it", perturbed, sigma)
        self.busy = True

        def solve(x: np.ndarray) -> np.ndarray:
            return self.solve(np.asfortranarray(x))

        def done() -> None:
            # phase 0 frees the numerical factor (about half of the handle's memory) and keeps
            # the analysis for the next shift
            with contextlib.suppress(RuntimeError):
                self.call(0, np.zeros(1), 1)
            self.busy = False

        factor = ShiftedFactor(solve, below, 1e3 * float(self.iparm[15] + self.iparm[16]), "pardiso")
        factor.pivots = "1x1" if self.iparm[20] == 0 else "bunch-kaufman"
        factor._close = weakref.finalize(factor, done)  # the handle is free again with the object
        return factor


_ONE, _ZERO, _MTYPE, _PHASE_SOLVE = ctypes.c_int32(1), ctypes.c_int32(0), ctypes.c_int32(-2), ctypes.c_int32(33)


def _call(handle: np.ndarray, phase: int, n: int, data: np.ndarray, ia: np.ndarray, ja: np.ndarray, nrhs: int,
          iparm: np.ndarray, b: np.ndarray, x: np.ndarray) -> None:
    lib = _loaded_mkl()
    err = ctypes.c_int32(0)
    one = ctypes.c_int32(1)
    def ref(v: int) -> Any:
        return ctypes.byref(ctypes.c_int32(v))

    lib.pardiso(handle.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)), ctypes.byref(one), ctypes.byref(one),
                ref(-2), ref(phase), ref(n), data.ctypes.data, ia.ctypes.data, ja.ctypes.data, None, ref(nrhs),
                iparm.ctypes.data, ref(0), b.ctypes.data, x.ctypes.data, ctypes.byref(err))
    if err.value != 0:
        raise RuntimeError(f"PARDISO error {err.value} (phase {phase}; -4: a zero pivot, -2: out of memory)")


def _release(handle: np.ndarray, ia: np.ndarray, ja: np.ndarray, data: np.ndarray, iparm: np.ndarray,
             n: int) -> None:
    """Free a handle's memory (phase −1)."""
    with contextlib.suppress(RuntimeError):  # nothing to release
        _call(handle, -1, n, data, ia, ja, 1, iparm, np.zeros(1), np.zeros(1))


#: The analyses of the matrices factorized in this process, by id of the (living) matrix:
#: an entry goes with its matrix (sparse matrices are not hashable, so no WeakKeyDictionary).
_ANALYSES: dict = {}


def _pardiso(a: sp.csr_matrix | sp.csc_matrix, sigma: float) -> ShiftedFactor:
    """MKL PARDISO's LDLᵀ of the upper triangle of A − σI (mtype −2), on A's analysis."""
    if a.shape[0] and np.any(np.diff(a.indptr) == 0):
        raise RuntimeError("A has an empty row (a vertex without neighbours?)")
    entry = _ANALYSES.get(id(a))
    analysis = entry[1] if entry is not None and entry[0]() is a else None
    if analysis is None or analysis.busy:
        fresh = _Analysis(a)
        if analysis is None:  # the first for this matrix: kept while the matrix lives
            _ANALYSES[id(a)] = (weakref.ref(a), fresh)
            weakref.finalize(a, _ANALYSES.pop, id(a), None)
        analysis = fresh
    return analysis.factor(sigma)


# -- the diagonal of the inverse ---------------------------------------------------------------


def _supernodes(ip: np.ndarray, ix: np.ndarray, n: int) -> np.ndarray:
    """The first column of each supernode of a chordal L (column j + 1 continues j's supernode
    when its pattern is j's without j), and n at the end."""
    count = np.diff(ip)
    below = np.full(n, -1)
    has = count > 1
    below[has] = ix[ip[:-1][has] + 1]
    joined = np.zeros(n, dtype=bool)
    joined[1:] = (below[:-1] == np.arange(1, n)) & (count[:-1] == count[1:] + 1)
    return np.append(np.flatnonzero(~joined), n)


def _selected_inverse(ip: np.ndarray, ix: np.ndarray, data: np.ndarray, d: np.ndarray,
                      first: np.ndarray) -> np.ndarray:
    """diag Z for Z = (L D Lᵀ)⁻¹ by supernodes, last to first (Takahashi's recurrences):
    with L̂ = L_RJ L_JJ⁻¹, Z_RJ = −Z_RR L̂ and Z_JJ = (L_JJ D_J L_JJᵀ)⁻¹ − L̂ᵀ Z_RJ, where R
    is the supernode's rows below it, which lie in later supernodes (the pattern is chordal)."""
    n = d.size
    count = first.size - 1
    owner = np.repeat(np.arange(count), np.diff(first))
    blocks: list = [None] * count
    patterns: list = [None] * count
    out = np.empty(n)
    for j in range(count - 1, -1, -1):
        c0, c1 = int(first[j]), int(first[j + 1])
        w = c1 - c0
        pattern = ix[ip[c0]:ip[c0 + 1]]
        r = pattern.size - w
        if w == 1:
            lower = data[ip[c0]:ip[c0 + 1]][:, None]
            inv = np.ones((1, 1))
        else:
            lower = np.zeros((pattern.size, w))
            for i in range(w):
                lower[i:, i] = data[ip[c0 + i]:ip[c0 + i + 1]]
            inv, info = la.lapack.dtrtri(lower[:w], lower=1, unitdiag=1)  # L_JJ⁻¹, in w³/3 flops
            if info != 0:  # < 0 only: a unit diagonal is never singular
                raise RuntimeError(f"LAPACK dtrtri failed on a diagonal block (info {info})")
        zjj = inv.T @ (inv / d[c0:c1, None])
        if r:
            rows = pattern[w:]
            lhat = lower[w:] @ inv
            zrr = np.empty((r, r))
            groups = owner[rows]
            cuts = (np.flatnonzero(groups[1:] != groups[:-1]) + 1).tolist()
            for a0, a1 in zip([0, *cuts], [*cuts, r], strict=True):
                k = groups[a0]
                sub = blocks[k][patterns[k].searchsorted(rows[a0:])][:, rows[a0:a1] - first[k]]
                zrr[a0:, a0:a1] = sub
                zrr[a0:a1, a1:] = sub[a1 - a0:].T
            block = np.empty((w + r, w))
            block[w:] = -zrr @ lhat
            block[:w] = zjj - lhat.T @ block[w:]
            blocks[j] = block
            zjj = block[:w]
        else:
            blocks[j] = zjj
        patterns[j] = pattern
        out[c0:c1] = np.diag(zjj)
    return out


def inverse_diagonal(a: sp.csr_matrix | sp.csc_matrix, sigma: float, *,
                     checks: int = 6) -> tuple[np.ndarray, float]:
    """diag (A − σI)⁻¹ for a symmetric A and any σ that is not an eigenvalue: ``(diagonal (n,),
    relative error)``; the error is measured on ``checks`` columns solved independently (with a
    step of refinement). RuntimeError when the factorization needs row interchanges or its error
    exceeds 1e-4 (σ too close to an eigenvalue).

    The factor is SuperLU's in symmetric mode with a minimum-degree ordering of A + Aᵀ and
    diagonal pivots (see :func:`_superlu`): P(A − σI)Pᵀ = L D Lᵀ. Its inverse is needed only on
    L's pattern, where the Takahashi recurrences give it from the last column back
    (:func:`_selected_inverse`), in about the factorization's flops, far fewer than the n columns'
    solves (``python benchmarks/bench_signatures.py`` measures both).
    """
    n = a.shape[0]
    shifted = (sp.csc_matrix(a) - sigma * sp.identity(n, format="csc")).tocsc()
    try:
        lu = sla.splu(shifted, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                      options={"SymmetricMode": True})
    except RuntimeError as exc:
        raise RuntimeError(f"A − σI is singular at σ = {sigma:.6g}: {exc}") from None
    d = lu.U.diagonal()
    if not np.array_equal(lu.perm_r, lu.perm_c) or not np.all(np.isfinite(d)) or np.any(d == 0):
        raise RuntimeError(f"A − σI at σ = {sigma:.6g} needed row interchanges; no LDLᵀ to invert")
    lower = lu.L.tocsc()
    lower.sort_indices()
    first = _supernodes(lower.indptr, lower.indices, n)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):  # thousands of small blocks: threads only wait
        diag = _selected_inverse(lower.indptr, lower.indices, lower.data, d, first)[lu.perm_c]
    rng = np.random.default_rng(0)
    cols = rng.choice(n, size=min(checks, n), replace=False)
    e = np.zeros((n, cols.size))
    e[cols, np.arange(cols.size)] = 1.0
    y = lu.solve(e)
    y += lu.solve(e - shifted @ y)
    exact = y[cols, np.arange(cols.size)]
    error = float(np.max(np.abs(diag[cols] - exact) / np.maximum(np.abs(exact), 1e-300)))
    if not error <= 1e-4:
        raise RuntimeError(f"diag (A − σI)⁻¹ at σ = {sigma:.6g} is accurate only to {error:.2g}")
    return diag, error
