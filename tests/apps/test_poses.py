"""Deformed poses with known correspondence (mhw.apps.poses): reproducible, near-isometric, exact transfer."""

import igl
import numpy as np
import pytest

import mhw
from mhw.apps import poses


@pytest.fixture(scope="module")
def spot(load):
    return load("spot.obj")


def test_an_arap_pose_is_reproducible_near_isometric_and_really_moved(spot):
    a = poses.arap_pose(spot, 3)
    assert np.array_equal(a.faces, spot.faces)
    assert np.array_equal(a.vertices, poses.arap_pose(spot, 3).vertices)  # same seed, same pose
    assert not np.allclose(a.vertices, poses.arap_pose(spot, 4).vertices)
    diag = np.linalg.norm(np.ptp(spot.vertices, axis=0))
    moved = np.linalg.norm(a.vertices - spot.vertices, axis=1)
    assert moved.max() > 0.1 * diag  # the handles went somewhere
    assert (moved < 1e-9 * diag).sum() > 10  # the first handle region stayed
    # near-isometric: edge lengths change by a few percent, against the 15% of the handles' move
    assert poses.edge_distortion(spot, a) < 0.08
    area = lambda m: igl.doublearea(m.vertices, m.faces).sum()  # noqa: E731
    assert area(a) == pytest.approx(area(spot), rel=0.03)


def test_retriangulation_is_another_mesh_of_the_same_surface(spot):
    other = poses.retriangulate(spot)
    assert other.n_faces == pytest.approx(spot.n_faces, rel=0.01)
    assert not np.array_equal(np.sort(other.faces, axis=1)[:50], np.sort(spot.faces, axis=1)[:50])
    d_on, _, _ = igl.point_mesh_squared_distance(other.vertices, spot.vertices, spot.faces)
    assert np.sqrt(d_on).max() < 1e-9  # its vertices lie on the surface
    d_back, _, _ = igl.point_mesh_squared_distance(spot.vertices, other.vertices, other.faces)
    h = poses.mean_edge_length(spot)  # and it covers it, to a chord's error at the sharp creases
    assert np.sqrt(d_back).max() < h and np.sqrt(d_back).mean() < 0.1 * h
    shared = {tuple(v) for v in np.round(spot.vertices, 9)} & {tuple(v) for v in np.round(other.vertices, 9)}
    assert len(shared) < 0.1 * spot.n_vertices


def test_transfer_is_exact_for_an_affine_pose(spot):
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(3, 3)) + 2 * np.eye(3), rng.normal(size=3)
    posed = spot.with_vertices(spot.vertices @ a.T + b)
    other = poses.retriangulate(spot)
    np.testing.assert_allclose(poses.transfer(spot, posed, other.vertices), other.vertices @ a.T + b,
                               atol=1e-9)


def test_shape_pairs_carry_the_truth(spot):
    pairs = poses.shape_pairs(spot, poses=2, seed=5, name="spot")
    assert [p.kind for p in pairs] == list(poses.KINDS) * 2
    same, other, noise, scale = pairs[:4]
    assert np.array_equal(same.truth, np.arange(spot.n_vertices))
    assert np.array_equal(same.target.vertices, poses.arap_pose(spot, 5).vertices)
    # another triangulation: the truth is the nearest vertex at rest, both ways
    rest = poses.retriangulate(spot)
    for i in (0, 100, 2000):
        assert other.truth[i] == np.argmin(np.linalg.norm(rest.vertices - spot.vertices[i], axis=1))
    j = 77
    assert other.inverse[j] == np.argmin(np.linalg.norm(spot.vertices - rest.vertices[j], axis=1))
    assert np.array_equal(other.target.faces, rest.faces)
    offset = np.linalg.norm(noise.target.vertices - same.target.vertices, axis=1)
    assert 0 < np.median(offset) < poses.mean_edge_length(spot)
    area = lambda m: igl.doublearea(m.vertices, m.faces).sum()  # noqa: E731
    assert area(scale.target) == pytest.approx(4 * area(same.target), rel=1e-9)
    again = poses.shape_pairs(spot, poses=2, seed=5, name="spot")
    assert all(np.array_equal(p.target.vertices, q.target.vertices) for p, q in zip(pairs, again, strict=True))


def test_poses_refuse_what_they_cannot_pose(load):
    with pytest.raises(mhw.errors.MeshError, match="component"):
        poses.arap_pose(load("suzanne.obj"))
    sphere = mhw.shapes.icosphere(2)
    with pytest.raises(mhw.InputError, match="kinds"):
        poses.shape_pairs(sphere, kinds=("bent",))
    with pytest.raises(mhw.InputError, match="handle"):
        poses.arap_pose(sphere, handles=1)
    with pytest.raises(mhw.InputError, match="connectivity"):
        poses.edge_distortion(sphere, mhw.shapes.icosphere(1))
