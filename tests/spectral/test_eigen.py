"""The eigenbasis against analytic spectra, dense LAPACK and the paper's Eq. 4."""

import contextlib
import warnings

import numpy as np
import pytest
import scipy.linalg as la
import scipy.sparse.linalg as sla

import mhw
from mhw.spectral import eigen


def _gram_error(basis):
    g = basis.vectors.T @ (basis.mass[:, None] * basis.vectors)
    return np.abs(g - np.eye(basis.k)).max()


def _sphere_errors(subdivisions, lmax=4):
    basis = mhw.spectrum(mhw.shapes.icosphere(subdivisions), (lmax + 1) ** 2, cache=False)
    lam = basis.physical_values
    errs, spreads = [], []
    for ell in range(1, lmax + 1):
        block = lam[ell**2 : (ell + 1) ** 2]  # 2l+1 values
        errs.append(np.abs(block - ell * (ell + 1)).max() / (ell * (ell + 1)))
        spreads.append(block.max() - block.min())
    return lam, np.array(errs), np.array(spreads)


def test_unit_sphere_spectrum_l_l_plus_1_with_multiplicity_and_convergence():
    results = {s: _sphere_errors(s) for s in (3, 4, 5)}
    for lam, _errs, spreads in results.values():
        assert abs(lam[0]) < 1e-10
        # multiplicity 2l+1: the blocks are separated by gaps far wider than they are
        for ell in range(1, 4):
            gap = lam[(ell + 1) ** 2] - lam[(ell + 1) ** 2 - 1]
            assert spreads[ell - 1] < 0.05 * gap
    assert results[5][1].max() < 5e-3
    # the error shrinks under refinement (second-order: about 4x per subdivision)
    assert (results[4][1] < results[3][1] / 2.5).all()
    assert (results[5][1] < results[4][1] / 2.5).all()


def test_closed_400_point_circle():
    n, radius = 400, 1.0
    basis = mhw.spectrum(mhw.shapes.circle(n, radius), 21, cache=False)
    lam = basis.physical_values
    length = 2 * np.pi * radius
    k = np.repeat(np.arange(1, 11), 2)
    assert abs(lam[0]) < 1e-10
    # relative error (πk/n)²/3 at most: 2.1e-3 for k = 10
    assert np.allclose(lam[1:], (2 * np.pi * k / length) ** 2, rtol=2.5e-3)
    # exact discrete spectrum of the periodic second difference with chord h
    h = 2 * radius * np.sin(np.pi / n)
    assert np.allclose(lam[1:], 4 / h**2 * np.sin(np.pi * k / n) ** 2, rtol=1e-10)


def test_open_polyline_has_neumann_cosines():
    n = 201
    x = np.linspace(0, 2.0, n)
    segment = mhw.Mesh(np.column_stack([x, 0 * x]), np.column_stack([np.arange(n - 1),
                                                                     np.arange(1, n)]))
    lam = mhw.spectrum(segment, 6, cache=False).physical_values
    assert np.allclose(lam[1:], (np.pi * np.arange(1, 6) / 2.0) ** 2, rtol=2e-3)


@pytest.mark.parametrize("a, b", [(2.0, 1.0), (1.0, 1.0)])
def test_flat_rectangle_neumann_spectrum(a, b):
    ij = [(i, j) for i in range(8) for j in range(8)]
    exact = np.sort([np.pi**2 * (i**2 / a**2 + j**2 / b**2) for i, j in ij])[:12]
    errs = []
    for scale in (1, 2):
        nx, ny = int(20 * a * scale) + 1, int(20 * b * scale) + 1
        lam = mhw.spectrum(mhw.shapes.rectangle(a, b, nx, ny), 12, cache=False).physical_values
        assert abs(lam[0]) < 1e-10
        errs.append(np.abs(lam[1:] - exact[1:]) / exact[1:])
    assert errs[1].max() < 5e-3
    assert errs[1].max() < errs[0].max() / 2.5


@pytest.mark.parametrize("solver", ["arpack", "dense"])
def test_agrees_with_dense_generalized_lapack_on_a_real_mesh(load, solver):
    m = load("woody.obj")  # 694 vertices, one boundary loop
    op = mhw.laplace_beltrami(m)
    basis = mhw.spectrum(op, 40, cache=False, solver=solver)
    w, v = la.eigh(op.stiffness.toarray(), np.diag(op.mass), subset_by_index=[0, 39])
    assert np.allclose(basis.values, w, rtol=1e-9, atol=1e-12)
    # eigenvectors agree up to sign (the spectrum here is simple)
    assert np.allclose(np.abs(basis.vectors.T @ (op.mass[:, None] * v)).diagonal(), 1, atol=1e-8)
    assert _gram_error(basis) < 1e-10
    assert basis.residuals().max() < 1e-10


def test_arpack_path_matches_scipy_eigsh_on_a_large_mesh(load):
    m = load("cheburashka.obj")  # 6669 vertices
    op = mhw.laplace_beltrami(m)
    # the one-solve route (auto takes it below eigen.SLICES_MIN_K pairs)
    basis = mhw.spectrum(op, 40, cache=False, solver="arpack")
    assert basis.meta["solver"] == "arpack"
    assert mhw.spectral.eigen.choose_solver(op.n, mhw.spectral.eigen.SLICES_MIN_K - 1) == "arpack"
    assert mhw.spectrum(op, mhw.spectral.eigen.SLICES_MIN_K - 1, cache=False).meta["solver"] == "arpack"
    import scipy.sparse as sp

    w = sla.eigsh(op.stiffness.tocsc(), 40, sp.diags(op.mass).tocsc(), sigma=-1e-6,
                  return_eigenvectors=False)
    assert np.allclose(basis.values, np.sort(w), rtol=1e-8, atol=1e-12)
    assert _gram_error(basis) < 1e-10 and basis.residuals().max() < 1e-10


def test_a_copy_the_arpack_solve_misses_is_recovered(monkeypatch):
    # single-vector Lanczos can return the next value in place of one copy of a repeated
    # eigenvalue, with perfect residuals: the inertia count exposes it and a deflated solve
    # finds it (the sphere's clusters of 2l+1 have exact repeats)
    op = mhw.laplace_beltrami(mhw.shapes.icosphere(3))
    w_ref = la.eigh(op.symmetric().toarray(), eigvals_only=True)
    eigsh = sla.eigsh

    def lossy(a, k, **kwargs):
        w, v = eigsh(a, k, **kwargs)
        if k == 60:  # the main solve, not the deflated one: lose a copy of the l = 5 cluster
            w2, v2 = eigsh(a, k + 1, **kwargs)
            drop = int(np.argsort(w2)[30])
            w, v = np.delete(w2, drop), np.delete(v2, drop, axis=1)
        return w, v

    monkeypatch.setattr(eigen.sla, "eigsh", lossy)
    basis = mhw.spectrum(op, 60, cache=False, solver="arpack")
    assert basis.meta["recovered"] == 1
    assert np.allclose(basis.values, w_ref[:60], rtol=1e-9, atol=1e-12)
    assert _gram_error(basis) < 1e-10 and basis.residuals().max() < 1e-10


def test_k_at_or_above_n_uses_the_dense_fallback():
    m = mhw.shapes.icosphere(0)  # 12 vertices
    with pytest.warns(mhw.MhwWarning, match="all 12 pairs"):
        basis = mhw.spectrum(m, 50, cache=False)
    assert basis.k == 12 and basis.meta["solver"] == "dense"
    op = mhw.laplace_beltrami(m)
    w = la.eigh(op.stiffness.toarray(), np.diag(op.mass), eigvals_only=True)
    assert np.allclose(basis.values, w, atol=1e-12)
    assert _gram_error(basis) < 1e-12
    f = np.random.default_rng(2).normal(size=12)
    assert np.allclose(basis.inverse(basis.forward(f)), f)  # complete basis


def test_one_zero_eigenvalue_per_component():
    a = mhw.shapes.icosphere(3)
    b = mhw.shapes.torus(n_major=40, n_minor=20)
    c = mhw.shapes.rectangle(1, 1, 15, 15)
    v = np.vstack([a.vertices, b.vertices + 10, c.vertices - 10])
    f = np.vstack([a.faces, b.faces + a.n_vertices, c.faces + a.n_vertices + b.n_vertices])
    basis = mhw.spectrum(mhw.Mesh(v, f), 6, cache=False)
    assert np.sum(basis.values < 1e-9) == 3 and basis.values[3] > 1e-4
    assert _gram_error(basis) < 1e-10


SHARED = ["alligator.obj", "beetle.obj", "cheburashka.obj", "cow.obj", "fandisk.obj",
          "homer.obj", "nefertiti.obj", "rocker-arm.obj", "spot.obj", "stanford-bunny.obj",
          "suzanne.obj", "teapot.obj", "woody.obj"]


@pytest.mark.parametrize("name", SHARED)
def test_every_shared_mesh_gets_a_basis_directly_or_by_the_named_remedy(load, name):
    mesh = load(name)
    try:
        with pytest.warns(mhw.errors.MeshWarning) if mhw.diagnose(mesh).nonmanifold_edges.size \
                else _no_warning():
            op = mhw.laplace_beltrami(mesh)
    except mhw.errors.OperatorError as exc:
        assert "clean_mesh" in str(exc)  # noqa: PT017  either outcome is allowed: this one names its remedy
        mesh, _ = mhw.clean_mesh(mesh)
        op = mhw.laplace_beltrami(mesh)
    basis = mhw.spectrum(op, 100, cache=False)
    n_comp = mhw.diagnose(mesh).n_components
    assert np.sum(basis.values < 1e-8) == n_comp
    assert _gram_error(basis) < 1e-10
    assert basis.residuals().max() < 1e-9


@contextlib.contextmanager
def _no_warning():
    """Fails the test if a MeshWarning is issued inside."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", mhw.errors.MeshWarning)
        yield


def test_forward_inverse_and_parseval():
    basis = mhw.spectrum(mhw.shapes.torus(n_major=30, n_minor=15), 40, cache=False)
    rng = np.random.default_rng(3)
    fh, gh = rng.normal(size=(40, 2)), rng.normal(size=40)
    f, g = basis.inverse(fh), basis.inverse(gh)
    assert np.allclose(basis.forward(f), fh)
    # Parseval (Theorem 2, Eq. 8): <f, g>_M = sum f̂ ĝ
    assert np.allclose(f.T @ (basis.mass * g), fh.T @ gh)
    # forward of the constant: only the first coefficient (the area) is non-zero
    one = basis.forward(np.ones(basis.n))
    assert one[0] ** 2 == pytest.approx(basis.mass.sum()) and np.abs(one[1:]).max() < 1e-10
    with pytest.raises(ValueError, match="shape"):
        basis.forward(np.ones(3))


def test_truncate_and_float32():
    m = mhw.shapes.icosphere(2)
    full = mhw.spectrum(m, 20, cache=False)
    small = full.truncate(5)
    assert small.k == 5 and full.k == 20 and np.array_equal(small.vectors, full.vectors[:, :5])
    f32 = mhw.spectrum(m, 20, cache=False, dtype=np.float32)
    assert f32.vectors.dtype == np.float32
    assert np.allclose(f32.values, full.values)


@pytest.mark.parametrize("k", [-1, -3, 2.5, "10", True])
def test_bad_k(k):
    with pytest.raises(ValueError, match="k must"):
        mhw.spectrum(mhw.shapes.icosphere(1), k, cache=False)


def test_k_0_is_the_eigen_free_spectrum():
    s = mhw.spectrum(mhw.shapes.icosphere(1), 0)
    assert s.k == 0 and s.values.shape == (0,) and s.vectors.shape == (s.n, 0) and s.describe() == "eigen-free"


def test_solver_failure_is_a_clear_error(monkeypatch):
    def never_converges(*args, **kwargs):
        raise sla.ArpackNoConvergence("no convergence", np.zeros(0), np.zeros((0, 0)))

    monkeypatch.setattr(eigen.sla, "eigsh", never_converges)
    with pytest.raises(mhw.errors.SolverError, match="did not converge"):
        mhw.spectrum(mhw.shapes.icosphere(4), 10, cache=False, solver="arpack")


def test_bad_input_type_is_an_input_type_error_everywhere():
    for call in (lambda: mhw.spectrum(np.zeros((3, 3)), 3),
                 lambda: mhw.laplace_beltrami(np.zeros((3, 3)))):
        with pytest.raises(mhw.errors.InputTypeError, match="Mesh") as info:
            call()
        assert isinstance(info.value, TypeError) and isinstance(info.value, mhw.InputError)
    with pytest.raises(mhw.InputError, match="no sample"):
        mhw.data.sample("nonsense")


def test_eigenvalue_count_by_inertia_matches_the_spectrum(load):
    op = mhw.laplace_beltrami(load("spot.obj"))
    basis = mhw.spectrum(op, 80, cache=False)
    for lam in (1e-6, 0.05, 0.2, float(basis.values[60]) * 1.0001, float(basis.values[-1]) * 0.999):
        assert mhw.spectral.eigenvalue_count(op, lam) == int(np.sum(basis.values < lam))
    assert mhw.spectral.eigenvalue_count(op, 0.0) == 0


@pytest.mark.parametrize("name, k", [("cheburashka.obj", 200), ("sphere", 100)])
def test_spectrum_slicing_matches_one_solve(load, name, k):
    # the sphere's eigenvalues come in clusters of 2l+1: slice edges cut through them
    mesh = mhw.shapes.icosphere(5) if name == "sphere" else load(name)
    op = mhw.laplace_beltrami(mesh)
    sliced = mhw.spectrum(op, k, cache=False, solver="slices")
    one = mhw.spectrum(op, k, cache=False, solver="arpack")
    assert sliced.meta["solver"] == "slices" and sliced.meta["slices"] >= 2
    assert np.allclose(sliced.values, one.values, rtol=1e-8, atol=1e-12)
    if name == "sphere":
        # independent of either solver: the multiplicities 2l+1 (l = 0..9 make exactly 100) and
        # Sylvester's count between the l = 9 and l = 10 clusters (λ ∝ l(l+1))
        lam = sliced.values
        for ell in range(1, 9):
            block = lam[ell**2 : (ell + 1) ** 2]
            assert lam[(ell + 1) ** 2] - block.max() > 20 * (block.max() - block.min())
        assert mhw.spectral.eigenvalue_count(op, lam[-1] * (90 + 110) / (2 * 90)) == 100
    assert _gram_error(sliced) < 1e-10 and sliced.residuals().max() < 1e-10
    # same eigenspaces: the projector onto the first k is basis-independent
    cut = k - 1 if name != "sphere" else 81  # end of a whole cluster (l = 8) for the sphere
    x = np.random.default_rng(0).normal(size=(op.n, 5))
    p1 = sliced.vectors[:, :cut] @ (sliced.vectors[:, :cut].T @ (op.mass[:, None] * x))
    p2 = one.vectors[:, :cut] @ (one.vectors[:, :cut].T @ (op.mass[:, None] * x))
    assert np.abs(p1 - p2).max() < 1e-7 * np.abs(p1).max()


@pytest.mark.parametrize("solver", ["slices", "arpack", "dense"])
def test_the_constants_are_exact(load, solver):
    # φ_0 = 1/√area (the null space of S) and every other φ_i has mass-weighted mean 0, to
    # round-off, whatever the solver: the heat kernel's limit and ψ̂(0) = 0 rest on it
    mesh = load("cow.obj")
    basis = mhw.spectrum(mesh, 120, cache=False, solver=solver)
    area = basis.mass.sum()
    assert basis.values[0] == 0.0
    assert np.abs(np.abs(basis.vectors[:, 0]) * np.sqrt(area) - 1).max() < 1e-14
    means = basis.mass @ basis.vectors[:, 1:] / np.sqrt(area)
    assert np.abs(means).max() < 1e-14
