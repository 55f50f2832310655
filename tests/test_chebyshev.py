"""Eigen-free kernels (Chebyshev) and the hybrid, against a complete dense basis."""

import numpy as np
import pytest

import mhw
from mhw import chebyshev


@pytest.fixture(scope="module")
def woody():
    import conftest

    mesh = mhw.load_mesh(conftest.mesh_path("woody.obj"))  # 694 vertices, a boundary
    op = mhw.laplace_beltrami(mesh)
    return mesh, op, mhw.eigenbasis(op, mesh.n_vertices, cache=False)


def _mnorm(op, x):
    m = op.mass if x.ndim == 1 else op.mass[:, None]
    return np.sqrt(np.sum(m * x * x, axis=0))


def test_gershgorin_bounds_the_spectrum(woody):
    mesh, op, full = woody
    assert full.values[-1] <= chebyshev.lambda_max_bound(op) <= 4 * full.values[-1]


@pytest.mark.parametrize("kernel", [mhw.heat([0.05, 0.5, 5.0]), mhw.mexican_hat([0.05, 0.5, 5.0]),
                                    mhw.biharmonic(1.0)])
def test_eigen_free_matches_the_dense_reference_within_its_bound(woody, kernel):
    mesh, op, full = woody
    f = np.column_stack([mesh.vertices, np.random.default_rng(0).normal(size=mesh.n_vertices)])
    ref = mhw.convolve(full, f, kernel)
    res = mhw.apply_kernel(op, f, kernel, method="chebyshev", accuracy=1e-8)
    err = _mnorm(op, (res.values - ref).reshape(-1, f.shape[0], f.shape[1]).transpose(1, 0, 2)
                 .reshape(f.shape[0], -1)).reshape(-1, f.shape[1]).max(axis=1)
    bound = np.atleast_1d(res.bound).reshape(-1, f.shape[1]).max(axis=1)
    assert (err <= bound * (1 + 1e-9) + 1e-300).all()
    peak = np.atleast_1d(kernel.sup(0.0))
    assert (bound <= 1e-8 * peak * _mnorm(op, f).max() * (1 + 1e-9)).all()  # the tolerance is met


def test_hybrid_is_exact_where_the_basis_suffices_and_bounded_elsewhere(woody):
    mesh, op, full = woody
    part = full.truncate(80)
    kernel = mhw.mexican_hat([0.1, 1.0, 200.0])
    f = mesh.vertices
    ref = mhw.convolve(full, f, kernel)
    res = mhw.apply_kernel(part, f, kernel, accuracy=1e-9)
    assert res.degree[2] == 0  # t = 200: the 80 pairs already meet the tolerance
    for i in range(3):
        err = _mnorm(op, res.values[i] - ref[i]).max()
        assert err <= res.bound[i].max() * (1 + 1e-9) + 1e-12
    plain = mhw.convolve(part, f, kernel, method="spectral", warn_tol=None)
    assert _mnorm(op, plain[0] - ref[0]).max() > 100 * _mnorm(op, res.values[0] - ref[0]).max()


def test_the_names_of_mhw_0_1_still_work_and_warn(woody):
    mesh, op, full = woody
    f = mesh.vertices
    with pytest.warns(DeprecationWarning, match="apply_kernel"):
        old = chebyshev.apply_kernel(op, mhw.heat(0.5), f, tol=1e-6)
    new = mhw.apply_kernel(op, f, mhw.heat(0.5), method="chebyshev", accuracy=1e-6)
    np.testing.assert_array_equal(old.values, new.values)
    assert old.error_bound == new.bound.max()
    with pytest.warns(DeprecationWarning, match="apply_kernel"):
        chebyshev.hybrid_convolve(full.truncate(40), op, mhw.heat(0.5), f, tol=1e-6)
