"""Spectrum slicing (mhw.spectral.slices, .lanczos, .workers, .inertia) against dense LAPACK, sequential and
in worker processes."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as la

import mhw
from mhw.spectral import inertia, lanczos, slices
from mhw.spectral import workers as runners
from mhw.spectral.operator import one_norm


@pytest.fixture(scope="module")
def sphere():
    """The symmetric form of an icosphere's operator and its dense spectrum (LAPACK)."""
    op = mhw.laplace_beltrami(mhw.shapes.icosphere(4))  # 2,562 vertices
    a = op.symmetric().tocsc()
    w, y = la.eigh(a.toarray())
    return a, float(op.mass.sum()), w, y


def _check(a, got, w_ref, y_ref, k):
    values, vectors, info = got
    assert values.shape == (k,) and vectors.shape == (a.shape[0], k)
    assert np.allclose(values, w_ref[:k], rtol=1e-9, atol=1e-11)
    assert np.abs(vectors.T @ vectors - np.eye(k)).max() < 1e-10
    assert (np.linalg.norm(a @ vectors - vectors * values, axis=0) / one_norm(a)).max() < 1e-10
    # the sphere's eigenvalues come in clusters (2l+1): compare the eigenspace of whole clusters
    cut = 100  # l = 0..9 make 100 functions
    p_got = vectors[:, :cut] @ vectors[:, :cut].T
    p_ref = y_ref[:, :cut] @ y_ref[:, :cut].T
    assert np.abs(p_got - p_ref).max() < 1e-8
    return info


def _everywhere(monkeypatch, name, value):
    """Replace ``name`` in every module of the slicing that binds it (each imports it by name)."""
    modules = [m for m in (lanczos, inertia, runners, slices) if hasattr(m, name)]
    assert modules, name
    for module in modules:
        monkeypatch.setattr(module, name, value)


@pytest.mark.parametrize("workers", [1, 2])
def test_slices_match_dense_lapack(sphere, workers):
    a, area, w_ref, y_ref = sphere
    got = slices.sliced_pairs(a, 120, area=area, ks=30, workers=workers)
    info = _check(a, got, w_ref, y_ref, 120)
    assert info["workers"] == workers and info["slices"] >= 4


@pytest.mark.parametrize("area_error", [1 / 3, 3.0])
def test_misplaced_shifts_are_repaired(sphere, area_error):
    # a wrong area misplaces every slice from Weyl's law: gaps are found and filled
    a, area, w_ref, y_ref = sphere
    got = slices.sliced_pairs(a, 120, area=area * area_error, ks=30, workers=2)
    _check(a, got, w_ref, y_ref, 120)


def test_a_missed_eigenvalue_is_found_again(sphere, monkeypatch):
    # slices that silently lose a pair inside their interval: only Sylvester's counts can tell,
    # and a deflated slice where they disagree recovers it
    a, area, w_ref, y_ref = sphere
    solve = lanczos.solve_slice

    def lossy(a_, sigma, ks, progress=None, deflate=None, out=None):
        w, v, below = solve(a_, sigma, ks, progress, deflate)
        if sigma > 0 and deflate is None:
            drop = len(w) // 2
            w, v = np.delete(w, drop), np.delete(v, drop, axis=1)
        if out is not None:  # a worker's slot, as the real one fills it
            target = out(v.shape[1])
            target[...] = v
            v = target
        return w, v, below

    _everywhere(monkeypatch, "solve_slice", lossy)
    for workers in (1, 2):
        got = slices.sliced_pairs(a, 120, area=area, ks=30, workers=workers)
        _check(a, got, w_ref, y_ref, 120)


def test_counts_that_cannot_be_reconciled_are_refused(sphere, monkeypatch):
    a, area, *_ = sphere
    factorize = lanczos.factorize

    def miscounting(a_, sigma):
        f = factorize(a_, sigma)
        f.below = f.below + 10**6
        return f

    _everywhere(monkeypatch, "factorize", miscounting)
    with pytest.raises(slices.SlicingUnproven):
        slices.sliced_pairs(a, 120, area=area, ks=30, workers=1)


def test_a_failing_slice_in_a_worker_is_refused(sphere, monkeypatch):
    a, area, *_ = sphere

    def broken(a_, sigma, ks, progress=None, deflate=None, out=None):
        raise RuntimeError("factorization failed")

    _everywhere(monkeypatch, "solve_slice", broken)
    with pytest.raises(slices.SlicingUnproven, match="factorization failed"):
        slices.sliced_pairs(a, 120, area=area, ks=30, workers=2)


def test_worker_count(monkeypatch):
    monkeypatch.delenv("MHW_WORKERS", raising=False)
    assert runners.slice_workers(1000) == 1  # small problems: not worth a process
    assert 1 <= runners.slice_workers(10**6) <= 2
    monkeypatch.setenv("MHW_WORKERS", "1")
    assert runners.slice_workers(10**6) == 1
    monkeypatch.setenv("MHW_WORKERS", "two")
    with pytest.raises(mhw.InputError, match="MHW_WORKERS"):
        runners.slice_workers(10**6)


def test_eigenbasis_with_parallel_slices_matches_arpack(load, monkeypatch):
    op = mhw.laplace_beltrami(load("cheburashka.obj"))
    monkeypatch.setenv("MHW_WORKERS", "2")
    sliced = mhw.spectrum(op, 200, cache=False, solver="slices")
    one = mhw.spectrum(op, 200, cache=False, solver="arpack")
    assert sliced.meta["solver"] == "slices" and sliced.meta["workers"] == 2
    assert np.allclose(sliced.values, one.values, rtol=1e-9, atol=1e-12)
    assert sliced.residuals().max() < 1e-10


@pytest.mark.parametrize("k", [49, 64, 100])
def test_slices_smaller_than_a_cluster(k):
    # icosphere(3): clusters of up to 2l+1 = 21 numerically equal values, slices of 20 pairs;
    # k = 49, 64, 100 end whole clusters (l = 6, 7, 9) or not
    op = mhw.laplace_beltrami(mhw.shapes.icosphere(3))
    a = op.symmetric().tocsc()
    w_ref = la.eigh(a.toarray(), eigvals_only=True)
    for workers in (1, 2):
        values, vectors, _ = slices.sliced_pairs(a, k, area=float(op.mass.sum()), ks=20, workers=workers)
        assert np.allclose(values, w_ref[:k], rtol=1e-9, atol=1e-11)
        assert np.abs(vectors.T @ vectors - np.eye(k)).max() < 1e-10


@pytest.mark.parametrize("k, dropped", [(60, [40]), (99, [90, 91]), (99, [98]), (100, [99]), (64, [5, 30])])
def test_pairs_one_solve_missed_are_found_by_inertia(sphere, k, dropped):
    # k genuine pairs with some of the k smallest missing (the next ones in their place): the
    # count exposes them and a deflated solve restores the dense LAPACK result
    a, _area, w_ref, y_ref = sphere
    keep = [i for i in range(k + len(dropped)) if i not in dropped]
    values, vectors, missed = inertia.complete_by_inertia(a, w_ref[keep], y_ref[:, keep])
    assert missed == len(dropped)
    assert np.allclose(values, w_ref[:k], rtol=1e-9, atol=1e-11)
    assert np.abs(vectors.T @ vectors - np.eye(k)).max() < 1e-10
    assert (np.linalg.norm(a @ vectors - vectors * values, axis=0) / one_norm(a)).max() < 1e-10


def test_complete_pairs_pass_the_inertia_check_untouched(sphere):
    a, _area, w_ref, y_ref = sphere
    values, _vectors, missed = inertia.complete_by_inertia(a, w_ref[:81], y_ref[:, :81])
    assert missed == 0 and np.array_equal(values, w_ref[:81])


def test_more_pairs_than_eigenvalues_fail_the_inertia_check(sphere):
    # a pair returned twice: more values below the cut than the matrix has
    a, _area, w_ref, y_ref = sphere
    idx = list(range(40)) + [39]
    assert inertia.complete_by_inertia(a, w_ref[idx], y_ref[:, idx]) is None


def test_semi_orthogonal_lanczos_matches_dense_lapack(sphere):
    # the 40 eigenvalues nearest σ, from the shift-invert operator, against the dense spectrum
    a, _area, w_ref, _y = sphere
    sigma = 0.5 * (w_ref[60] + w_ref[64])
    solve, _below = lanczos.factor_at(a, sigma)
    theta, y = lanczos.lanczos(solve, lanczos.start_vector(a.shape[0]), 40, 200)
    values = np.sort(sigma + 1.0 / theta)
    # every value is an eigenvalue, and every distinct eigenvalue of the nearest 30 is among them
    # (a single-vector Krylov space may hold only some copies of a repeated eigenvalue: the
    # sphere has exact multiplicities; the inertia counts of sliced_pairs find the others)
    assert np.abs(values[:, None] - w_ref[None, :]).min(axis=1).max() < 1e-10
    nearest = w_ref[np.argsort(np.abs(w_ref - sigma))[:30]]
    assert np.abs(nearest[:, None] - values[None, :]).min(axis=1).max() < 1e-10
    y = lanczos.orthonormalize(y)
    # to working precision: yᵀy itself is computed with errors up to about n·ε (5.7e-13 here);
    # seen between 2.5e-14 and 1.1e-13 from run to run (BLAS's threads sum in varying order)
    assert np.abs(y.T @ y - np.eye(40)).max() < 1e-12


def test_lanczos_gives_up_after_its_steps():
    a = mhw.laplace_beltrami(mhw.shapes.icosphere(3)).symmetric().tocsc()
    solve, _below = lanczos.factor_at(a, 0.05)
    assert lanczos.lanczos(solve, lanczos.start_vector(a.shape[0]), 30, 32) is None


def test_a_slice_whose_lanczos_does_not_converge_is_solved_by_arpack(sphere, monkeypatch):
    a, area, w_ref, y_ref = sphere
    _everywhere(monkeypatch, "lanczos", lambda *args, **kwargs: None)
    got = slices.sliced_pairs(a, 120, area=area, ks=30, workers=1)
    _check(a, got, w_ref, y_ref, 120)


def test_worker_slices_come_back_through_their_slot_or_pickled(sphere):
    # a slice that fits its slot of the shared buffer comes back through it, a larger one
    # pickled; both must be the pairs nearest their shift, with the count below it
    a, _area, w_ref, _y = sphere
    plan = [(float(np.mean(w_ref[35:37])), 8), (float(np.mean(w_ref[80:82])), 20)]  # between clusters
    pool = runners.ForkedSlices(a, 2, 10)  # slots of 10 columns: the second slice does not fit
    try:
        out = slices._run_round(a, plan, pool, None)
    finally:
        pool.close()
    for sigma, size in plan:
        w, v, below = out[sigma]
        assert w.size == size
        # genuine eigenvalues near σ; a Krylov space can miss copies of a value of the
        # icosphere's exact multiplicities (the slicing's counts find them, see above), so
        # the values are among the nearest distinct ones, not necessarily the nearest `size`
        near = w_ref[np.argsort(np.abs(w_ref - sigma))[:size + 8]]
        assert all(np.abs(near - x).min() <= 1e-10 * abs(x) for x in w)
        assert (np.linalg.norm(a @ v - v * w, axis=0) / one_norm(a)).max() < 1e-12
        assert below == int(np.sum(w_ref < sigma))


def test_a_released_slot_gives_its_pages_back_and_keeps_the_others(sphere):
    # the parent gives a slot back once it has copied what the slot held: its whole pages read
    # zeros again (their memory is the system's), and the other slot is untouched
    import mmap

    a, _area, _w, _y = sphere
    n, ks = a.shape[0], 30  # slots of 2,562 × 30 float64: 150 pages each
    pool = runners.ForkedSlices(a, 2, ks)
    try:
        for slot in (0, 1):
            runners._slot(pool.buffer, n, slot, ks, ks)[...] = 1.0 + slot
        pool.release(0)
        raw = np.frombuffer(pool.buffer, dtype=np.float64)
        size = n * ks
        page = mmap.PAGESIZE // 8
        last = size // page * page  # the end of slot 0's last whole page
        assert np.all(raw[:last] == 0.0) and last >= 100 * page
        assert np.all(raw[last:size] == 1.0)  # the part of a page slot 0 shares with slot 1
        assert np.all(raw[size:2 * size] == 2.0)
    finally:
        pool.close()


def test_convergence_is_checked_on_a_fraction_of_the_steps(sphere, monkeypatch):
    # the cost model checks T_m only where the check may succeed: far fewer checks than steps,
    # and the result is still the dense spectrum's (each check is the full test)
    a, _area, w_ref, _y = sphere
    sigma = 0.5 * (w_ref[60] + w_ref[64])
    solve, _below = lanczos.factor_at(a, sigma)
    steps, checks = [0], [0]

    def counted(x):
        steps[0] += 1
        return solve(x)

    tridiagonal = la.eigh_tridiagonal

    def counted_check(*args, **kwargs):
        checks[0] += 1
        return tridiagonal(*args, **kwargs)

    monkeypatch.setattr(la, "eigh_tridiagonal", counted_check)
    theta, _ = lanczos.lanczos(counted, lanczos.start_vector(a.shape[0]), 40, 200)
    values = np.sort(sigma + 1.0 / theta)
    assert np.abs(values[:, None] - w_ref[None, :]).min(axis=1).max() < 1e-10
    assert steps[0] > 40 and 1 <= checks[0] <= (steps[0] - 40) // 3 + 2


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_gram_of_the_stitched_vectors_matches_a_plain_product(dtype):
    rng = np.random.default_rng(3)
    y = np.asfortranarray(rng.standard_normal((1000, 37)).astype(dtype))
    ref = y.astype(np.float64).T @ y.astype(np.float64)
    got = lanczos._gram(y, rows=300)  # several blocks of rows for float32
    assert got.dtype == np.float64
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-10)
