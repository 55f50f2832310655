"""Kim et al.'s protocol (mhw.apps.correspondence): matching, geodesic errors, curves, repeatability."""

import numpy as np
import pytest
from scipy.spatial.distance import cdist

import mhw
from mhw.apps import correspondence, poses


def test_match_is_the_nearest_descriptor():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(7, 3000)), rng.normal(size=(7, 500))
    ref = cdist(a.T, b.T).argmin(axis=1)  # scipy's brute force
    np.testing.assert_array_equal(correspondence.match(a, b), ref)
    with pytest.raises(mhw.InputError, match="scales"):
        correspondence.match(a, b[:5])
    with pytest.raises(mhw.InputError, match="NaN"):
        correspondence.match(np.full((7, 3), np.nan), b)


@pytest.mark.parametrize("method, tol", [("exact", 0.01), ("heat", 0.06)])
def test_geodesic_errors_on_the_sphere_are_great_circle_arcs(method, tol):
    sphere = mhw.shapes.icosphere(4, radius=2.0)
    v = sphere.vertices
    rng = np.random.default_rng(1)
    truth = rng.choice(sphere.n_vertices, 40, replace=False)
    matched = rng.choice(sphere.n_vertices, 40, replace=False)
    cos = np.clip((v[truth] * v[matched]).sum(axis=1) / 4.0, -1, 1)
    arc = 2.0 * np.arccos(cos)  # R · angle
    area = 4 * np.pi * 4.0
    err = correspondence.geodesic_errors(sphere, truth, matched, geodesics=method)
    far = arc > 0.5
    np.testing.assert_allclose(err[far], arc[far] / np.sqrt(area), rtol=tol)
    raw = correspondence.geodesic_errors(sphere, truth, np.stack([matched, truth]), geodesics=method,
                                         by_sqrt_area=False)
    assert raw.shape == (2, 40) and (raw[1] == 0).all()  # a correct match costs nothing
    np.testing.assert_allclose(raw[0], err * np.sqrt(correspondence.surface_area(sphere)))
    assert correspondence.surface_area(sphere) == pytest.approx(area, rel=0.01)
    with pytest.raises(mhw.InputError, match="vertices of shape B"):
        correspondence.geodesic_errors(sphere, [0], [sphere.n_vertices])


def test_error_curve_counts_by_hand():
    errors = np.array([0.0, 0.01, 0.05, 0.07, 0.2, 0.3, 0.5, 0.1])
    assert correspondence.fractions_within(errors) == {0.05: 3 / 8, 0.1: 5 / 8, 0.25: 6 / 8}
    curve = correspondence.error_curve(errors)
    assert curve.shape == (51,) and curve[0] == 1 / 8 and np.all(np.diff(curve) >= 0)


def test_keypoint_repeatability_through_the_pair(load):
    spot = load("spot.obj")
    pair = poses.shape_pairs(spot, poses=1, kinds=("other",))[0]
    kp = np.array([10, 500, 1500, 2500])
    h = poses.mean_edge_length(spot)
    # B's vertices nearest to A's keypoints (at rest) are repeated within two edges
    assert correspondence.keypoint_repeatability(pair, kp, pair.truth[kp], 2 * h) == 1.0
    far = pair.truth[np.array([1000, 2000])]
    assert correspondence.keypoint_repeatability(pair, kp, far, 2 * h) == 0.0
    assert correspondence.keypoint_repeatability(pair, kp, [], 2 * h) == 0.0
