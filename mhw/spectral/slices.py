"""Spectrum slicing: the k smallest eigenpairs from several small shift-invert solves, stitched and proven.

S φ = λ M φ is solved as the standard problem for A = M^{-1/2} S M^{-1/2}, each connected component
on its own (:mod:`mhw.spectral.eigen`, which sends a component here from ``SLICES_MIN_N`` vertices
and ``SLICES_MIN_K`` pairs on). ARPACK's cost grows with the square of its Krylov space (about 2k
vectors), so one solve for large k spends most of its time orthogonalizing. Slicing asks each of
several shifts σ_j for only ``ks`` eigenpairs (band by band, as Vallet & Lévy 2008 do) and stitches
the slices by intervals:

- each slice is a semi-orthogonal shift-invert Lanczos run (:func:`mhw.spectral.lanczos.solve_slice`)
  that returns the ks eigenvalues nearest σ_j, so it holds *every* eigenvalue in the open interval
  (σ_j − r_j, σ_j + r_j), r_j being its farthest value;
- the slices' intervals cover [0, λ_k] from the bottom up, each contributing the values
  of its interval above what is already covered (:class:`_Stitched`); an uncovered gap gets a new
  slice; a round's slices run at once on a runner (:mod:`mhw.spectral.workers`);
- completeness is proven at the end by Sylvester's inertia (:mod:`mhw.spectral.inertia`): the
  number of eigenvalues below a c above λ_k must equal the number of values found below c, and
  the counts at every slice's shift locate an interval that lacks a copy of a repeated eigenvalue.

If anything does not check out, :class:`SlicingUnproven` sends the caller to one ARPACK solve.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from mhw.errors import SolverError
from mhw.spectral.inertia import fill_missing, gap_after, inertia_below, proof_point
from mhw.spectral.lanczos import orthonormal_first_k, solve_slice
from mhw.spectral.workers import ForkedSlices, SliceRunner, runner_factory, slice_workers

log = logging.getLogger("mhw")

__all__ = ["sliced_pairs", "slice_pairs", "SlicingUnproven"]

#: Pairs per slice; the fraction of a slice's width that overlaps the part already covered;
#: the smallest last slice. Fewer, larger slices take fewer solves per pair and fewer
#: factorizations, each of which costs a round's wait for the slowest
#: (``python benchmarks/eigen_routes.py --sweep``; ``benchmarks/bench_large.py --slice-pairs``).
KS = 60
#: From this many vertices on, slices of KS_LARGE pairs for a float32 basis. A slice's Lanczos
#: vectors (float64) and its factor are most of a worker's memory; float32 is asked for to save
#: memory, and its smaller slices keep the eigen-solve of the largest mesh of
#: ``python benchmarks/bench_large.py --sizes 2 --skip-eigsh --slice-pairs 30 45 60`` within 4 GB at
#: K = 300, where slices of KS would not; float64 keeps KS at every size (figures in benchmarks/README.md).
LARGE_N, KS_LARGE = 400_000, 45
OVERLAP = 0.12
MIN_KS = 12
#: Columns beyond k that :class:`_Stitched` keeps (copies of λ_k's cluster, for the proof).
EXTRA_COLUMNS = 8


class SlicingUnproven(SolverError):
    """Spectrum slicing could not prove its pairs complete (the caller solves in one piece)."""


def slice_pairs(n: int, dtype: npt.DTypeLike = np.float64) -> int:
    """Pairs per slice for an n-vertex operator: :data:`KS`; for float32 vectors
    :data:`KS_LARGE` from :data:`LARGE_N` vertices on."""
    return KS_LARGE if n >= LARGE_N and np.dtype(dtype) == np.float32 else KS


def sliced_pairs(a: sp.csc_matrix, k: int, *, area: float | None = None, ks: int | None = None,
                 workers: int | None = None, progress: Any = None,
                 dtype: npt.DTypeLike = np.float64) -> tuple[np.ndarray, np.ndarray, dict]:
    """The k smallest eigenpairs of the symmetric PSD ``a`` (connected) by spectrum slicing.

    The slices are placed in rounds of ``workers`` slices that run at once
    (:func:`mhw.spectral.workers.slice_workers`; :func:`_cover`). The first slice sits near the
    middle of the ks smallest values as Weyl's law N(λ) ≈ area·λ/4π places them
    (``area`` being the total mass, n by default), low enough to reach below 0;
    every next shift is placed from the eigenvalue density the latest slice
    measured. The stitched pairs are proven complete by one inertia count
    (:func:`mhw.spectral.inertia.proof_point`); a pair found missing is found by a deflated slice
    (:func:`mhw.spectral.inertia.fill_missing`).

    The vectors are stitched straight into one (n, k + a few) array of ``dtype`` as the
    slices come in (:class:`_Stitched`): nothing but the slots the workers send their
    vectors through and that array holds them.

    Returns ``(values, vectors, report)``; raises :class:`SlicingUnproven` when the
    result cannot be proven complete.
    """
    n = a.shape[0]
    ks = int(min(slice_pairs(n, dtype) if ks is None else ks, max(2, n // 4)))
    area = float(n if area is None else area)
    factory = runner_factory() if workers is None else None
    pool = factory(a, ks) if factory is not None else None
    if pool is not None:
        workers = pool.workers
    else:
        workers = slice_workers(n) if workers is None else max(1, int(workers))
        pool = ForkedSlices(a, workers, ks, dtype) if workers > 1 else None
    try:
        results, kept = _cover(a, k, ks, area, workers, pool, progress, dtype)
        values, vectors = kept.values(), kept.vectors()
        cut, count = proof_point(results, values, k, kept.covered)
        if cut is None:
            raise SlicingUnproven("no gap above the k-th value to place the proving count in")
        # the count at the cut (one factorization) runs in a worker while the parent checks
        # the vectors' orthogonality, on the bet that the count will agree
        pending = pool.count(cut) if count is None and pool is not None else None
        first = orthonormal_first_k(a, values, vectors, k)
        if count is None and pending is not None and pool is not None:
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
        filled = fill_missing(a, values[:below_cut], np.asarray(vectors[:, :below_cut], dtype=np.float64),
                              [(-np.inf, 0)] + marks + [(cut, count)], progress)
        if filled is None:
            raise SlicingUnproven("the pairs found do not match the inertia counts")
        first = orthonormal_first_k(a, filled[0], np.asarray(filled[1], dtype=dtype), k)
    return first[0], first[1], {"solver": "slices", "slices": len(results), "workers": workers}


def _cover(a: sp.csc_matrix, k: int, ks: int, area: float, workers: int, pool: SliceRunner | None,
           progress: Any, dtype: npt.DTypeLike = np.float64) -> tuple[dict, Any]:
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
    plan: list[tuple[float, int]] = []
    lower = max(covered, 0.0)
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


def _run_round(a: sp.csc_matrix, plan: list, pool: SliceRunner | None, progress: Any) -> dict:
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

    def __init__(self, n: int, k: int, dtype: npt.DTypeLike) -> None:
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
        values with a gap above the k-th (:func:`mhw.spectral.inertia.gap_after`)."""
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
            if self.total > k and gap_after(self.values(), k):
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
