"""Shape signatures: ψ_t(x, x) and the HKS, invariances and stability under bending."""

import numpy as np

import mhw

SCALES = [5.0, 20.0, 80.0]


def test_invariant_to_rigid_motion_scale_and_renumbering(load):
    mesh = load("spot.obj")  # no symmetry: no eigenspace is split by the truncation
    basis = mhw.eigenbasis(mesh, 120, cache=False)
    sig = mhw.mhw_signature(basis, SCALES, units="normalized")
    hks = mhw.heat_kernel_signature(basis, SCALES, normalize=True)
    physical = mhw.heat_kernel_signature(basis, SCALES)
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    perm = rng.permutation(mesh.n_vertices)
    moved = mhw.Mesh((mesh.vertices @ q.T * 0.2 + 7.0)[perm], np.argsort(perm)[mesh.faces])
    b2 = mhw.eigenbasis(moved, 120, cache=False)
    assert np.allclose(mhw.mhw_signature(b2, SCALES, units="normalized")[:, np.argsort(perm)], sig,
                       rtol=1e-6)
    # physical values of a shape scaled by 0.2: 1/area grows by 1/0.2²
    assert np.allclose(mhw.heat_kernel_signature(b2, SCALES)[:, np.argsort(perm)], physical / 0.04,
                       rtol=1e-6)
    assert np.allclose(mhw.heat_kernel_signature(b2, SCALES, normalize=True)[:, np.argsort(perm)],
                       hks, rtol=1e-6)
    assert sig.shape == (3, mesh.n_vertices)


def test_matches_the_kernel_diagonal_and_normalization():
    mesh = mhw.shapes.icosphere(3)
    basis = mhw.eigenbasis(mesh, 50, cache=False)
    d = mhw.kernel_diagonal(basis, mhw.mexican_hat(20.0))
    assert np.allclose(mhw.mhw_signature(basis, 20.0, units="normalized")[0], d)
    norm = mhw.heat_kernel_signature(basis, SCALES, normalize=True)
    assert np.allclose(norm @ basis.mass, 1.0)  # unit integral per scale
    # on the sphere the signature is constant (homogeneous space)
    hks = mhw.heat_kernel_signature(basis, [10.0])
    assert np.ptp(hks) < 5e-3 * hks.mean()


def test_stable_under_near_isometric_bending():
    flat = mhw.shapes.rectangle(2.0, 1.0, 61, 31)
    x, y = flat.vertices[:, 0], flat.vertices[:, 1]
    radius = 1.0  # roll the strip onto a cylinder: an isometry of the continuous surface
    bent = flat.with_vertices(np.column_stack([radius * np.sin(x / radius), y,
                                               radius * (1 - np.cos(x / radius))]))
    s_flat = mhw.heat_kernel_signature(mhw.eigenbasis(flat, 150, cache=False), SCALES)
    s_bent = mhw.heat_kernel_signature(mhw.eigenbasis(bent, 150, cache=False), SCALES)
    rel = np.abs(s_bent - s_flat).max() / np.abs(s_flat).max()
    assert rel < 0.02
    # whereas a non-isometric stretch changes it a lot
    stretched = flat.with_vertices(flat.vertices * [1.0, 2.0, 1.0])
    s_str = mhw.heat_kernel_signature(mhw.eigenbasis(stretched, 150, cache=False), SCALES)
    assert np.abs(s_str - s_flat).max() / np.abs(s_flat).max() > 10 * rel


def test_physical_units_match_the_signature_written_out_from_libigl_matrices():
    """Physical values: the HKS from the un-normalized cotangent problem S φ = λ M φ (dense)."""
    import igl
    import scipy.linalg as la

    mesh = mhw.shapes.icosphere(2, radius=3.0)
    s = -igl.cotmatrix(mesh.vertices, mesh.faces).toarray()
    m = igl.massmatrix(mesh.vertices, mesh.faces, igl.MASSMATRIX_TYPE_VORONOI).diagonal()
    lam, phi = la.eigh(s, np.diag(m))  # M-orthonormal in the mesh's own areas
    basis = mhw.eigenbasis(mesh, mesh.n_vertices, cache=False)
    t = 2.0  # normalized; the physical time is t · area_unit
    ref = (np.exp(-lam * t * basis.area_unit) * phi**2).sum(axis=1)
    np.testing.assert_allclose(mhw.heat_kernel_signature(basis, [t])[0], ref, rtol=1e-8)
    psi = (lam * np.exp(-lam * t * basis.area_unit) * phi**2).sum(axis=1)
    np.testing.assert_allclose(mhw.mhw_signature(basis, [t])[0], psi, rtol=1e-8, atol=1e-12 * psi.max())
    normalized = mhw.heat_kernel_signature(basis, [t], units="normalized")[0]
    np.testing.assert_allclose(normalized, ref * basis.area_unit, rtol=1e-8)
