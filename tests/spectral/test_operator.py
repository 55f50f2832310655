"""laplace_beltrami: sign convention, units, methods and errors."""

import numpy as np
import pytest
import scipy.sparse as sp

import mhw


def _is_psd(s, mass):
    w = np.linalg.eigvalsh(s.toarray())
    return w.min() > -1e-10 * w.max()


def test_stiffness_symmetric_psd_with_constants_in_its_kernel():
    m = mhw.shapes.icosphere(2)
    op = mhw.laplace_beltrami(m)
    s = op.stiffness
    assert sp.issparse(s) and abs(s - s.T).max() == 0
    assert np.abs(s @ np.ones(op.n)).max() < 1e-12
    assert (s.diagonal() > 0).all() and _is_psd(s, op.mass)


def test_normalization_mean_vertex_area_and_area_unit():
    m = mhw.shapes.icosphere(3, radius=2.0)
    raw = mhw.laplace_beltrami(m, units="physical")
    op = mhw.laplace_beltrami(m)
    assert op.mass.mean() == pytest.approx(1.0)
    assert op.area_unit == pytest.approx(raw.mass.sum() / m.n_vertices)
    # total area of the radius-2 sphere (Voronoi areas sum to the mesh area)
    assert raw.mass.sum() == pytest.approx(4 * np.pi * 4, rel=1e-2)
    assert op.length_unit**2 == pytest.approx(op.area_unit)


def test_sphere_coordinates_are_eigenfunctions_with_2_over_r2():
    # -Δx = 2 x / R² on a sphere of radius R (Δx = -2H n, H = 1/R)
    r = 3.0
    m = mhw.shapes.icosphere(4, radius=r)
    op = mhw.laplace_beltrami(m, units="physical")
    lap = op.apply(m.vertices)
    assert np.allclose(lap, 2 * m.vertices / r**2, rtol=0, atol=2e-2 * 2 / r)


def test_linear_functions_are_harmonic_inside_a_flat_grid():
    m = mhw.shapes.rectangle(2.0, 1.0, 21, 11)
    op = mhw.laplace_beltrami(m)
    f = 3 * m.vertices[:, 0] - 2 * m.vertices[:, 1] + 1
    inner = (m.vertices[:, 0] > 1e-9) & (m.vertices[:, 0] < 2 - 1e-9) & \
            (m.vertices[:, 1] > 1e-9) & (m.vertices[:, 1] < 1 - 1e-9)
    assert np.abs((op.stiffness @ f)[inner]).max() < 1e-12


def test_polyline_operator_is_the_second_difference():
    n, r = 50, 2.0
    c = mhw.shapes.circle(n, radius=r)
    op = mhw.laplace_beltrami(c, units="physical")
    assert op.laplacian == "polyline" and op.dim == 1
    h = 2 * r * np.sin(np.pi / n)  # chord length
    f = np.random.default_rng(0).normal(size=n)
    expected = (2 * f - np.roll(f, 1) - np.roll(f, -1)) / h**2
    assert np.allclose(op.apply(f), expected, rtol=1e-12)


def test_polyline_normalization_scales_lambda_by_length_unit_squared():
    c = mhw.shapes.circle(40, radius=5.0)
    raw = mhw.laplace_beltrami(c, units="physical")
    op = mhw.laplace_beltrami(c)
    f = np.cos(2 * np.arange(40) * 2 * np.pi / 40)
    lam_raw = f @ (raw.stiffness @ f) / (f @ (raw.mass * f))
    lam = f @ (op.stiffness @ f) / (f @ (op.mass * f))
    assert lam == pytest.approx(lam_raw * op.length_unit**2, rel=1e-12)


def test_barycentric_mass_is_a_third_of_the_face_areas():
    m = mhw.shapes.torus(n_major=16, n_minor=8)
    op = mhw.laplace_beltrami(m, mass_type="barycentric", units="physical")
    v, f = m.vertices, m.faces
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    expected = np.bincount(f.ravel(), np.repeat(area / 3, 3), minlength=m.n_vertices)
    assert np.allclose(op.mass, expected, rtol=1e-12)


def test_intrinsic_delaunay_has_nonnegative_weights(load):
    m = load("fandisk.obj")
    cot = mhw.laplace_beltrami(m)
    idt = mhw.laplace_beltrami(m, laplacian="intrinsic_delaunay")
    off = lambda s: s - sp.diags(s.diagonal())  # noqa: E731
    assert off(cot.stiffness).data.max() > 0  # the plain cotan has negative weights here
    assert off(idt.stiffness).data.max() <= 1e-12
    assert idt.mass.sum() == pytest.approx(cot.mass.sum())


def test_robust_on_nonmanifold_mesh_and_point_cloud(load):
    beetle = load("beetle.obj")
    with pytest.warns(mhw.errors.MeshWarning, match="robust"):
        mhw.laplace_beltrami(beetle)
    op = mhw.laplace_beltrami(beetle, laplacian="robust")
    assert op.laplacian == "robust" and abs(op.stiffness - op.stiffness.T).max() < 1e-12
    pts = mhw.Mesh(mhw.shapes.icosphere(4).vertices)
    cloud = mhw.laplace_beltrami(pts, laplacian="robust")
    basis = mhw.spectrum(cloud, 4, cache=False)
    # unit sphere: λ_1..3 = 2 (point-cloud Laplacians are accurate to a few percent)
    assert np.allclose(basis.physical_values[1:4], 2.0, rtol=0.05)


@pytest.mark.parametrize(
    "mesh, kwargs, words",
    [
        (mhw.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [3, 3, 3]], [[0, 1, 2]]), {}, "clean_mesh"),
        (mhw.Mesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]]), {}, "degenerate"),
        (mhw.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 1]]), {}, "degenerate"),
        (mhw.Mesh(np.eye(3)), {}, "robust"),
        (mhw.shapes.icosphere(0), {"laplacian": "polyline"}, "edges"),
    ],
)
def test_operator_errors_name_the_remedy(mesh, kwargs, words):
    with pytest.raises(mhw.errors.OperatorError, match=words):
        mhw.laplace_beltrami(mesh, **kwargs)


@pytest.mark.parametrize("kwargs, words", [({"laplacian": "magic"}, "unknown laplacian .*cotan"),
                                           ({"mass_type": "full"}, "unknown mass_type .*voronoi")])
def test_an_unknown_option_is_an_input_error_naming_the_choices(kwargs, words):
    with pytest.raises(mhw.InputError, match=words):
        mhw.laplace_beltrami(mhw.shapes.icosphere(0), **kwargs)


def test_robust_handles_a_degenerate_face():
    v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0.5, 0.5, 0]]
    m = mhw.Mesh(v, [[0, 1, 4], [1, 3, 4], [3, 2, 4], [2, 0, 4], [0, 4, 3]])  # last: zero area
    op = mhw.laplace_beltrami(m, laplacian="robust")
    assert np.isfinite(op.stiffness.data).all() and (op.mass > 0).all()


def test_operator_key_changes_with_every_parameter():
    m = mhw.shapes.icosphere(1)
    keys = {
        mhw.laplace_beltrami(m).key,
        mhw.laplace_beltrami(m, units="physical").key,
        mhw.laplace_beltrami(m, mass_type="barycentric").key,
        mhw.laplace_beltrami(m, laplacian="intrinsic_delaunay").key,
        mhw.laplace_beltrami(m, laplacian="robust").key,
        mhw.laplace_beltrami(m, laplacian="robust", mollify_factor=1e-3).key,
        mhw.laplace_beltrami(mhw.shapes.icosphere(1, radius=2)).key,
    }
    assert len(keys) == 7
    assert mhw.laplace_beltrami(m).key == mhw.laplace_beltrami(mhw.shapes.icosphere(1)).key
