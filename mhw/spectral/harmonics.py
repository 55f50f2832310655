"""The spectrum of a mesh: its Laplace–Beltrami operator with its first K eigenpairs (Eqs. 3–4).

A :class:`Spectrum` is the one thing every kernel, transform and application of mhw is applied
with. It holds the operator ``(S, M)`` and the first K pairs {λ_k, φ_k} of ``S φ = λ M φ``;
K = 0 is the eigen-free case, where kernels are applied by sparse products alone. The pairs are
computed (or read from the spectral cache) by :func:`spectrum`, or, for a ``Spectrum(operator, k)``
made directly (the pipelines' way), when they are first used.

**A spectrum is what its maker asked for.** Its ``k``, ``values`` and ``vectors`` (read-only arrays)
and everything derived from them stay as made; no call changes them. :meth:`Spectrum.grow` and
:meth:`Spectrum.truncate` return new spectra. Where the kernels' dispatcher
(:mod:`mhw.wavelets.routes`) finds more pairs the cheaper way to an accuracy
(:meth:`Spectrum.growth_pays`), it asks for :meth:`Spectrum.extended`: every pair below a λ that the
call's own arguments fix, counted by Sylvester's inertia, computed once into the spectrum's private
memo (and the spectral cache) and served as that prefix ever after. So the pairs a call uses depend
on its arguments alone, and a call gives the same answer whatever ran before it.

The eigenvectors are orthonormal in the **mass inner product**: ``Φᵀ M Φ = I``; with
``units="normalized"`` (the default) eigenvalues and scales are in normalized units
(:mod:`mhw.spectral.operator`). How far the pairs can be trusted, and what they leave out, are
methods of the spectrum computed once by :mod:`mhw.spectral.accuracy`. The constants' pairs are
counted from the operator (:attr:`Spectrum.zero_count`: one per connected component), never by a
threshold on λ.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from mhw.errors import InputError, InputTypeError, MhwWarning, remedy, warn
from mhw.mesh.convert import as_mesh
from mhw.mesh.mesh import Mesh
from mhw.spectral import accuracy
from mhw.spectral.budget import SolveEstimate, check_fits, estimate_eigenbasis
from mhw.spectral.cache import resolve_cache
from mhw.spectral.eigen import DENSE_K_FRACTION, eigenvalue_count, solve_eigenproblem
from mhw.spectral.operator import LaplaceBeltrami, laplace_beltrami, length_unit

if TYPE_CHECKING:
    from mhw.spectral.cache import SpectralCache

__all__ = ["Spectrum", "spectrum", "check_spectrum", "mass_norm", "constant_part", "GROW_CALLS", "MAX_GROW_K"]

log = logging.getLogger("mhw")

#: Growing the pairs pays when it costs less than adding the rest eigen-free this many times.
GROW_CALLS = 10
#: ``method="auto"`` uses at most this many pairs of a spectrum's memo (:meth:`Spectrum.extended`);
#: ``grow(k)`` goes further when asked.
MAX_GROW_K = 2000


def mass_norm(mass: np.ndarray, f: np.ndarray) -> np.ndarray:
    """‖f‖_M = sqrt(Σ m_i f_i²) per channel: () for f of shape (n,), (c,) for (n, c)."""
    f = np.asarray(f, dtype=np.float64)
    m = mass if f.ndim == 1 else mass[:, None]
    return np.sqrt(np.sum(m * f * f, axis=0))


class Spectrum:
    """A Laplace–Beltrami operator with its first ``k`` eigenpairs (Eq. 3); ``k = 0``: eigen-free.

    Made by :func:`spectrum`. The pairs are computed, or read from the spectral cache, when
    first used (:attr:`values`, :attr:`vectors`, :meth:`forward`, ...), and stay as made: no call
    changes ``k``, ``values`` or ``vectors`` (:meth:`grow` and :meth:`truncate` return new spectra).

    Attributes
    ----------
    operator : LaplaceBeltrami
        ``(S, M)``; kernels are applied to what the pairs leave out with it.
    k, n : int
        Pairs and vertices.
    values : ndarray, (k,)
        λ_0 ≤ λ_1 ≤ …, in normalized units when the operator was normalized.
    vectors : ndarray, (n, k)
        φ_k as columns, M-orthonormal: ``vectors.T @ (mass[:, None] * vectors) = I``.
    mass : ndarray, (n,)
        The lumped mass of the inner product ⟨f, g⟩ = Σ m_i f_i g_i.
    meta : dict
        The operator's parameters and the solver's report.
    extends : bool
        Whether ``method="auto"`` may use more pairs than K, from the spectrum's memo
        (:meth:`extended`), where that is the cheaper way to the accuracy (:meth:`growth_pays`);
        False keeps every route at these K pairs (a study at a fixed K).
    estimate : SolveEstimate or None
        The memory and time of the eigen-solve (:func:`mhw.spectral.budget.estimate_eigenbasis`),
        made once, when the spectrum was made.
    """

    def __init__(self, operator: LaplaceBeltrami, k: int = 0, *, values: npt.ArrayLike | None = None,
                 vectors: npt.ArrayLike | None = None,
                 meta: dict | None = None, cache: bool | str | os.PathLike | SpectralCache | None = None,
                 dtype: npt.DTypeLike = np.float64, solver: str = "auto",
                 estimate: SolveEstimate | None = None, extend: bool = True) -> None:
        if not isinstance(operator, LaplaceBeltrami):
            raise InputTypeError(f"a Spectrum is made of an mhw.spectral.LaplaceBeltrami operator, got "
                                 f"{type(operator).__name__}; use {remedy('spectrum')}")
        self.operator = operator
        self.extends = bool(extend)
        self.dtype = np.dtype(dtype)
        self.solver = solver
        self._store = None if cache is None else resolve_cache(cache)
        self.estimate = estimate
        self._derived: dict = {}
        self._memo = _Memo()
        self._values: np.ndarray | None = None
        self._vectors: np.ndarray | None = None
        self._cut = 0.0  # a proven lower bound of λ_K known when made (extended: the λ counted below)
        self._meta = {"laplacian": operator.laplacian, "mass": operator.mass_type,
                      "units": operator.units, **(meta or {})}
        if values is not None:
            values = np.asarray(values, dtype=np.float64)
            vectors = np.asarray(vectors)
            if vectors.shape != (operator.n, values.shape[0]):
                raise InputError(f"vectors must have shape ({operator.n}, {values.shape[0]}), got {vectors.shape}")
            self._k, self._values, self._vectors = int(values.shape[0]), _frozen(values), _frozen(vectors)
        else:
            self._k, self._values, self._vectors = _pair_count(k, operator.n), None, None
            if self._k == 0:
                self._values = _frozen(np.zeros(0))
                self._vectors = _frozen(np.zeros((operator.n, 0), dtype=self.dtype))

    # -- what it is ----------------------------------------------------------------
    @property
    def k(self) -> int:
        return self._k

    @property
    def n(self) -> int:
        return self.operator.n

    @property
    def mass(self) -> np.ndarray:
        return self.operator.mass

    @property
    def key(self) -> str:
        """The operator's content hash (what the spectral cache is keyed on)."""
        return self.operator.key

    @property
    def area_unit(self) -> float:
        return self.operator.area_unit

    @property
    def dim(self) -> int:
        return self.operator.dim

    @property
    def length_unit(self) -> float:
        """See :func:`mhw.spectral.operator.length_unit`."""
        return length_unit(self.area_unit, self.dim)

    @property
    def values(self) -> np.ndarray:
        return self._pairs()[0]

    @property
    def vectors(self) -> np.ndarray:
        return self._pairs()[1]

    @property
    def meta(self) -> dict:
        self._pairs()
        return self._meta

    @property
    def physical_values(self) -> np.ndarray:
        """Eigenvalues in the mesh's own units (1/length²)."""
        return self.values / self.length_unit**2

    @property
    def complete(self) -> bool:
        """Whether the pairs are all n of them (nothing is left out)."""
        return self.k >= self.n

    @property
    def zero_count(self) -> int:
        """How many of the pairs are the constants (zero eigenvalues): one per connected
        component, as many as the pairs hold."""
        return min(self.k, self.operator.components[0])

    @property
    def lambda_tail(self) -> float:
        """A lower bound of every eigenvalue the pairs leave out: λ_{K−1} (0 when K = 0), or, for a
        spectrum of every pair below a λ (:meth:`extended`), that λ."""
        return max(float(self.values[-1]), self._cut) if self.k else 0.0

    @property
    def extended_k(self) -> int:
        """The most pairs the routes have used for this spectrum and those grown or truncated from it
        (they share its memo, :meth:`extended`); its own ``k`` where they used no more. Says what the
        calls cost; never changes ``k``, ``values`` or ``vectors``."""
        return max(self.k, *(s.k for s in self._memo.spectra.values()))

    def describe(self) -> str:
        """``"K=300"``, or ``"eigen-free"`` for K = 0 (for messages)."""
        return f"K={self.k}" if self.k else "eigen-free"

    def __repr__(self) -> str:
        if self._values is None:
            return f"Spectrum(n={self.n}, k={self.k}, not computed yet)"
        top = f", λ_max={self._values[-1]:.6g}" if self.k else ""
        return f"Spectrum(n={self.n}, k={self.k}{top}, meta={self._meta})"

    # -- the pairs, lazily ---------------------------------------------------------
    def _pairs(self) -> tuple[np.ndarray, np.ndarray]:
        if self._values is None or self._vectors is None:
            values, vectors, meta = self._compute(self._k, self.estimate)
            self._meta.update(meta)
            self._values, self._vectors = _frozen(values), _frozen(vectors)
        return self._values, self._vectors

    def _compute(self, k: int, estimate: SolveEstimate | None = None) -> tuple[np.ndarray, np.ndarray, dict]:
        """The first k pairs and their report: from the memo or the cache, else solved (and stored)."""
        op = self.operator
        memo = self._memo
        if memo.values is not None and memo.vectors is not None and memo.values.shape[0] >= k:
            return memo.values[:k], memo.vectors[:, :k], dict(memo.meta)
        stored = self._store.load(op.key, op.mass, k, self.dtype) if self._store is not None else None
        if stored is not None:
            return stored.values, stored.vectors, dict(stored.meta)
        if estimate is None or estimate.k != k:
            estimate = estimate_eigenbasis(op.n, k, dtype=self.dtype, nnz=op.stiffness.nnz)
        check_fits(estimate)  # before any large allocation: the MemoryBudgetError has the ways out
        log.info("eigenbasis: %s", estimate)
        values, vectors, report = solve_eigenproblem(op.stiffness, op.mass, k, solver=self.solver,
                                                     estimate=estimate, dtype=self.dtype)
        meta = {**self._meta, **report}
        meta.pop("cache", None)
        vectors = np.asfortranarray(vectors.astype(self.dtype, copy=False))
        if self._store is not None:  # meta["cache"] says where pairs were read from, not written to
            self._store.save(op.key, values, vectors, op.mass, meta, area_unit=op.area_unit, dim=op.dim)
        return values, vectors, meta

    def compute(self) -> Spectrum:
        """Compute (or read) the pairs now rather than at their first use; returns the spectrum."""
        self._pairs()
        return self

    def _sibling(self, values: np.ndarray, vectors: np.ndarray, meta: dict, *, extend: bool) -> Spectrum:
        """A spectrum of the same operator, cache, dtype, solver and memo, with these pairs."""
        out = Spectrum(self.operator, values=values, vectors=vectors, meta=meta, cache=self._store,
                       dtype=self.dtype, solver=self.solver, extend=extend)
        out._memo = self._memo
        return out

    def grow(self, k: int) -> Spectrum:
        """A spectrum of the first ``k`` pairs, more than this one holds: read from the memo or the
        cache, else solved (a new object; this one is unchanged). For fewer, see :meth:`truncate`."""
        k = _pair_count(k, self.n)
        if k <= self.k:
            raise InputError(f"grow(k) gives more pairs than the {self.k} held; for {k} use truncate({k})")
        values, vectors, meta = self._compute(k)
        self._memo.keep(values, vectors, meta)
        return self._sibling(values, vectors, meta, extend=self.extends)

    def extended(self, lam: float) -> Spectrum | None:
        """The spectrum of every pair with λ < ``lam``, for the routes: None where that is no more than
        K pairs or beyond :attr:`growth_limit`.

        The count is exact (Sylvester's inertia, :func:`mhw.spectral.eigen.eigenvalue_count`), so the
        pairs are those of an eigenspace that ``lam`` alone fixes, whichever larger solve they are a
        prefix of; ``lam`` is then a proven lower bound of what they leave out (:attr:`lambda_tail`).
        Computed once per ``lam`` into the spectrum's memo (and the spectral cache), keyed by ``lam``
        itself: two λ with one count give the same pairs but their own proven bound, so what one call
        made never changes another's answer. This spectrum is unchanged, and the one returned does
        not extend further (``extends`` False)."""
        memo = self._memo
        k = memo.counts.get(lam)
        if k is None:
            k = memo.counts[lam] = int(eigenvalue_count(self.operator, lam))
        if not self.k < k <= self.growth_limit:
            return None
        if lam not in memo.spectra:
            values, vectors, meta = self._compute(k)
            memo.keep(values, vectors, meta)
            more = self._sibling(values, vectors, meta, extend=False)
            more._cut = float(lam)
            memo.spectra[lam] = more
        return memo.spectra[lam]

    def truncate(self, k: int) -> Spectrum:
        """A spectrum of the first ``k`` pairs (a new object, sharing the operator; this one is unchanged)."""
        if not 0 <= k <= self.k:
            raise InputError(f"k must be in 0..{self.k}, got {k}")
        out = self._sibling(self.values[:k], self.vectors[:, :k], self.meta, extend=self.extends)
        if "vector_errors" in self._derived:  # the same pairs: their error angles carry over
            angles, residuals = self._derived["vector_errors"]
            out._derived["vector_errors"] = (angles[:k], residuals[:k])
            out._derived["value_errors"] = self._derived["value_errors"][:k]
            theta, inverse_gap, rounding, away = self._derived["mixing"]
            out._derived["mixing"] = (theta[:k, :k], inverse_gap[:k, :k], rounding[:k], away[:k])
            res, rounding, inside = self._derived["residual_parts"]
            out._derived["residual_parts"] = (res[:k], rounding[:k], inside[:k, :k])
        return out

    # -- the manifold harmonic transform (Eq. 4) -----------------------------------
    def _check_signal(self, f: np.ndarray, name: str = "f") -> np.ndarray:
        f = np.asarray(f)
        if f.ndim not in (1, 2) or f.shape[0] != self.n:
            raise InputError(
                f"{name} must have shape ({self.n},) or ({self.n}, c) to match the spectrum's "
                f"{self.n} vertices, got {f.shape}"
            )
        return f

    def forward(self, f: np.ndarray) -> np.ndarray:
        """The manifold harmonic transform f̂(k) = ⟨f, φ_k⟩ = Φᵀ M f (Eq. 4): (k,) or (k, c)."""
        f = self._check_signal(f)
        mf = f * (self.mass if f.ndim == 1 else self.mass[:, None])
        return self.vectors.T @ mf

    def inverse(self, f_hat: np.ndarray) -> np.ndarray:
        """Synthesis f = Σ_k f̂(k) φ_k (Eq. 4), the exact inverse of :meth:`forward` on the span: (n[, c])."""
        f_hat = np.asarray(f_hat)
        if f_hat.shape[0] != self.k:
            raise InputError(f"f_hat must have {self.k} rows (one per eigenpair), got {f_hat.shape}")
        return self.vectors @ f_hat

    def project(self, f: np.ndarray) -> np.ndarray:
        """The M-orthogonal projection of ``f`` onto the span of the pairs."""
        return self.inverse(self.forward(f))

    # -- how far the pairs can be trusted (:mod:`mhw.spectral.accuracy`, each computed once) --
    def _once(self, name: str, compute: Callable[[Spectrum], Any]) -> Any:
        if name not in self._derived:
            self._derived[name] = compute(self)
        return self._derived[name]

    def residuals(self) -> np.ndarray:
        """Backward errors of the pairs, (k,): ‖A y_i − λ_i y_i‖₂ / ‖A‖₁ for the symmetric form
        A = M^{-1/2} S M^{-1/2} and y = M^{1/2} φ (unit length); ‖A‖₁ bounds ‖A‖₂."""
        return self._residual_parts()[0] / self.operator.lambda_max

    def _residual_parts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:func:`mhw.spectral.accuracy.residual_parts`, computed once."""
        return self._once("residual_parts", accuracy.residual_parts)

    def solver_floor(self) -> float:
        """How M-orthonormal the pairs are: ‖ΦᵀMΦ − I‖_max · √K (computed once)."""
        return float(self._once("floor", accuracy.solver_floor))

    def _pair_errors(self, name: str) -> Any:
        if name not in self._derived:
            self._derived.update(accuracy.pair_errors(self, self._residual_parts()))
        return self._derived[name]

    def vector_errors(self) -> tuple[np.ndarray, np.ndarray]:
        """``(angles, residuals)``, (k,) each: a bound of each eigenvector's error angle and the
        absolute residuals ‖A y_i − λ_i y_i‖ (A the symmetric form, y = M^{1/2} φ): Davis–Kahan or
        the split of each residual inside and outside the span, the smaller
        (:func:`mhw.spectral.accuracy.pair_errors`)."""
        return self._pair_errors("vector_errors")

    def mixing(self) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        """``(theta (k, k), inverse_gap (k, k), rounding (k,), away (k,))``: how far each computed y_i may
        turn towards y_j inside the span of the pairs (``theta[j, i]`` = |y_jᵀ r_i| / |λ_i − λ_j| as
        computed, 1 inside a cluster), to which its residual's round-off δ (‖δ‖ ≤ ``rounding[i]``, from
        the magnitudes |A| |y_i| the sums were made of) adds δ_j ``inverse_gap[j, i]``; and its error
        angle outside the span (see :meth:`vector_errors`). A turn between y_i and y_j changes a
        kernel's diagonal by |g(λ_i) − g(λ_j)| times it, not |g(λ_i)|: what makes the diagonal's
        floor (:func:`mhw.kernel_diagonal`) tight where the pairs limit it."""
        return self._pair_errors("mixing")

    def value_errors(self) -> np.ndarray:
        """A bound of each eigenvalue's error, (k,): min(ρ_i, |y_iᵀ r_i| + ρ_i² / gap_i) (Weyl; Kato–Temple
        about the Rayleigh quotient, with the gap of :meth:`vector_errors`), ρ_i the residual with its
        round-off added (:meth:`mixing`)."""
        return self._pair_errors("value_errors")

    # -- what the pairs leave out ----------------------------------------------------
    def tail_weights(self) -> list[tuple[float, np.ndarray]]:
        """``[(σ, w), …]``: w(x) ≥ Σ_{k≥K} φ_k(x)² / (λ_k − σ) at every vertex, for shifts σ just
        below λ_K, by selected inversion (:func:`mhw.spectral.accuracy.tail_weights`); empty when
        nothing is left out, K = 0, the mesh is too large or the inversion fails. Computed once."""
        return self._once("tail_weights", accuracy.tail_weights)

    def lambda_next(self) -> float:
        """A proven lower bound of λ_K, the first eigenvalue the pairs leave out, by Sylvester's
        inertia (:func:`mhw.spectral.accuracy.lambda_next`; computed once)."""
        return float(self._once("lambda_next", accuracy.lambda_next))

    # -- the cheaper way to an accuracy --------------------------------------------
    def pairs_below(self, lam: float) -> int:
        """About how many pairs have λ < ``lam``: Weyl's law from the pairs held (N(λ) grows
        like λ on a surface, like √λ on a curve), with a 10 % margin; no factorization."""
        if self.k < 2 or self.lambda_tail <= 0:
            return int(min(self.n, math.ceil(1.25 * self.n * lam / (4 * math.pi)) + 1))
        power = 1.0 if self.dim == 2 else 0.5
        return int(min(self.n, math.ceil(1.1 * self.k * (lam / self.lambda_tail) ** power) + 1))

    @property
    def growth_limit(self) -> int:
        """The most pairs the spectrum grows to by itself: :data:`MAX_GROW_K`, and at most
        :data:`mhw.spectral.eigen.DENSE_K_FRACTION` of the n (beyond, the solve is a dense one of
        the whole operator: the pairs are then not the way)."""
        return int(min(MAX_GROW_K, DENSE_K_FRACTION * self.n))

    def lambda_reach(self) -> float:
        """The λ the pairs would reach grown to :attr:`growth_limit` (:meth:`pairs_below` inverted)."""
        k = self.growth_limit
        if self.k < 2 or self.lambda_tail <= 0:
            return max(k - 1, 0) * 4 * math.pi / (1.25 * self.n)
        power = 1.0 if self.dim == 2 else 0.5
        return self.lambda_tail * (k / (1.1 * self.k)) ** (1 / power)

    def growth_pays(self, k: int, tail_seconds: float) -> bool:
        """Whether growing to ``k`` pairs costs less than :data:`GROW_CALLS` times ``tail_seconds``
        (what adding the rest eigen-free costs one call), fits in memory and stays within
        :attr:`growth_limit`. A function of the arguments alone, by the estimate of the solve
        (whether the cache or the memo happens to hold the pairs does not enter: the same call
        takes the same route whatever ran before)."""
        if not (self.extends and self.k < k <= self.growth_limit):
            return False
        est = estimate_eigenbasis(self.n, k, dtype=self.dtype, nnz=self.operator.stiffness.nnz)
        pays = est.fits and est.seconds < GROW_CALLS * tail_seconds
        log.info("spectrum: %d pairs would take %s; the eigen-free rest %.3g s a call: %s", k,
                 est.summary(), tail_seconds, "more pairs" if pays else "keep K")
        return pays


class _Memo:
    """The pairs beyond K that the routes computed for a spectrum: the library's own, never the
    caller's ``values`` or ``vectors``. ``values``/``vectors``/``meta``: the most pairs computed so
    far; ``spectra``: the spectra of :meth:`Spectrum.extended`, by the λ they hold every pair below;
    ``counts``: the inertia counts by λ."""

    def __init__(self) -> None:
        self.values: np.ndarray | None = None
        self.vectors: np.ndarray | None = None
        self.meta: dict = {}
        self.spectra: dict[float, Spectrum] = {}
        self.counts: dict[float, int] = {}

    def keep(self, values: np.ndarray, vectors: np.ndarray, meta: dict) -> None:
        if self.values is None or values.shape[0] > self.values.shape[0]:
            self.values, self.vectors, self.meta = _frozen(values), _frozen(vectors), dict(meta)


def _frozen(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a`` (``a`` itself keeps its flags): what a spectrum hands out cannot be
    changed under the code that holds it."""
    view = np.asanyarray(a).view()
    view.setflags(write=False)
    return view


def check_spectrum(spectrum: object, *, pairs: bool = False) -> Spectrum:
    """``spectrum`` itself, or the InputTypeError (an mhw.Spectrum is expected) or, with ``pairs``,
    the InputError (eigenpairs are needed) that names the fix."""
    if not isinstance(spectrum, Spectrum):
        raise InputTypeError(f"expected an mhw.Spectrum ({remedy('spectrum')}), got {type(spectrum).__name__}")
    if pairs and spectrum.k == 0:
        raise InputError("this needs eigenpairs; the spectrum is eigen-free (K = 0): make it with k > 0")
    return spectrum


def constant_part(spectrum: Spectrum, f: np.ndarray) -> np.ndarray:
    """R_f, the projection of f on the constants (the null space of L, Eq. 20): its
    mass-weighted mean on each connected component, (n,) or (n, c)."""
    count, labels = spectrum.operator.components
    mass = spectrum.mass
    f = np.asarray(f, dtype=np.float64)
    area = np.bincount(labels, weights=mass, minlength=count)
    if f.ndim == 1:
        mean = np.bincount(labels, weights=mass * f, minlength=count) / area
    else:
        mean = np.stack([np.bincount(labels, weights=mass * f[:, j], minlength=count)
                         for j in range(f.shape[1])], axis=1) / area[:, None]
    return mean[labels]


def _pair_count(k: object, n: int) -> int:
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
        raise InputError(f"k must be a whole number ≥ 0 (0: eigen-free), got {k!r}")
    if k > n:
        warn(f"{remedy('k', k)} is more than the {n} vertices; computing all {n} pairs", MhwWarning)
    return int(min(k, n))


def spectrum(
    mesh_or_operator: Mesh | LaplaceBeltrami,
    k: int,
    *,
    laplacian: str = "cotan",
    mass_type: str = "voronoi",
    units: str = "normalized",
    cache: bool | str | os.PathLike | SpectralCache | None = True,
    dtype: npt.DTypeLike = np.float64,
    solver: str = "auto",
    extend: bool = True,
) -> Spectrum:
    """The spectrum of a mesh: its Laplace–Beltrami operator and its ``k`` smallest eigenpairs (Eq. 3).

    The one place where operator, cache and solver meet. The pairs are computed here: read from
    the spectral cache when it holds at least ``k`` of them, else solved by
    :func:`mhw.spectral.eigen.solve_eigenproblem` and stored. (A :class:`Spectrum` made directly
    of an operator, as the pipelines make theirs, computes them at their first use instead.) The
    memory and time of that solve are estimated once, here, and a solve that would not fit is refused here, before
    anything large is built (:class:`mhw.spectral.budget.MemoryBudgetError`, with the ways out).

    Parameters
    ----------
    mesh_or_operator : Mesh or LaplaceBeltrami
        A mesh (the operator is built with ``laplacian``, ``mass_type`` and ``units``, see
        :func:`mhw.laplace_beltrami`), or any mesh :func:`mhw.mesh.as_mesh` takes (pyvista,
        trimesh, meshio, a (vertices, faces) pair), or a ready operator.
    k : int
        Number of pairs; 0 for the eigen-free spectrum (sparse products only). Above ``n`` it
        is lowered to ``n`` with a warning.
    cache : bool, path or SpectralCache
        ``True``: the default spectral cache (``MHW_CACHE_DIR`` or the user cache folder); a
        path or a :class:`mhw.spectral.SpectralCache`: that folder; ``False``: none.
    dtype : float64 or float32
        Storage of the eigenvectors (computed in float64 either way).
    solver : {"auto", "arpack", "slices", "dense"}
        See :func:`mhw.spectral.eigen.choose_solver`: dense LAPACK for small n or k close to
        n, spectrum slicing (:mod:`mhw.spectral.slices`, proven complete by inertia counts)
        from 2,000 vertices and 5 pairs on, one ARPACK solve otherwise. Slicing runs its
        slices in worker processes from 20,000 vertices on; ``MHW_WORKERS=1`` keeps it here.
    extend : bool
        Whether ``method="auto"`` may use more pairs than ``k``, computed inside the spectrum and
        never shown as its own, where that is the cheaper way to an accuracy (see
        :attr:`Spectrum.extends`).

    Returns
    -------
    Spectrum
        ``values`` (k,) ascending, ``vectors`` (n, k) M-orthonormal. Boundaries get the free
        (Neumann) condition; each connected component contributes one zero eigenvalue.

    Examples
    --------
    >>> import numpy as np, mhw
    >>> s = mhw.spectrum(mhw.shapes.icosphere(2), 9, cache=False)
    >>> s.values.shape, s.vectors.shape
    ((9,), (162, 9))
    >>> bool(np.allclose(s.vectors.T @ (s.mass[:, None] * s.vectors), np.eye(9)))
    True
    >>> mhw.spectrum(mhw.shapes.icosphere(2), 0).describe()
    'eigen-free'
    """
    dtype = np.dtype(dtype)
    if dtype not in (np.dtype(np.float64), np.dtype(np.float32)):
        raise InputError(f"dtype must be float64 or float32, got {dtype}")
    if not isinstance(mesh_or_operator, LaplaceBeltrami):  # pyvista, trimesh, meshio, (V, F): as a Mesh
        mesh_or_operator = as_mesh(mesh_or_operator, caller="mhw.spectrum")
    if isinstance(mesh_or_operator, Mesh):
        n, nnz = mesh_or_operator.n_vertices, None
    else:
        n, nnz = mesh_or_operator.n, mesh_or_operator.stiffness.nnz
    k = _pair_count(k, n)
    estimate = estimate_eigenbasis(n, k, dtype=dtype, nnz=nnz) if k else None
    if estimate is not None and isinstance(mesh_or_operator, Mesh):
        check_fits(estimate)  # refused from n alone, in well under a second, before the operator is built
    op = mesh_or_operator if isinstance(mesh_or_operator, LaplaceBeltrami) else \
        laplace_beltrami(mesh_or_operator, laplacian=laplacian, mass_type=mass_type, units=units)
    return Spectrum(op, k, cache=resolve_cache(cache), dtype=dtype, solver=solver, estimate=estimate,
                    extend=extend).compute()
