"""The first picture (issue 37): the default view, the default centre, the colour bar's colours and the balls.

The shapes the view is tested on are made here, not tuned on: a sphere with a face (a nose, two
eye sockets, a brow) on one side, whose outward normal there is known by construction, turned
by scipy's uniformly random rotations. Visibility is VTK's depth buffer (vtkSelectVisiblePoints),
not mhw's own z-buffer.
"""

import numpy as np
import pytest
import pyvista as pv
from scipy.spatial.transform import Rotation

import mhw
from mhw import plot
from mhw.ui import camera
from mhw.ui.balls import ball_layout

pv.OFF_SCREEN = True

SHARED = ["alligator", "beetle", "cheburashka", "cow", "fandisk", "homer", "nefertiti", "rocker-arm",
          "spot", "stanford-bunny", "suzanne", "teapot", "woody"]


def _face_sphere(subdivisions=4):
    """A unit sphere with a face on its +z side: (mesh, the face's outward normal)."""
    s = mhw.shapes.icosphere(subdivisions)
    n = s.vertices / np.linalg.norm(s.vertices, axis=1)[:, None]

    def bump(towards, height, width):
        c = np.asarray(towards, dtype=float) / np.linalg.norm(towards)
        return height * np.exp(-np.sum((n - c) ** 2, axis=1) / (2 * width ** 2))

    r = (1 + bump([0, 0, 1], 0.25, 0.12) - bump([0.3, 0.25, 1], 0.08, 0.07)
         - bump([-0.3, 0.25, 1], 0.08, 0.07) + bump([0, -0.35, 1], 0.05, 0.12))
    return mhw.Mesh(n * r[:, None], s.faces), np.array([0.0, 0.0, 1.0])


def _rotations(count=20, seed=37):
    return Rotation.random(count, random_state=seed).as_matrix()


@pytest.mark.parametrize("up", [None, "x", "z"])
def test_the_default_view_faces_the_salient_side_at_random_rotations(up):
    mesh, face = _face_sphere()
    angles = []
    for rot in _rotations():
        turned = mhw.Mesh(mesh.vertices @ rot.T, mesh.faces)
        direction, _ = camera.default_view(turned, up)
        angles.append(np.degrees(np.arccos(np.clip(direction @ (rot @ face), -1, 1))))
    assert sum(a < 70 for a in angles) >= 19, np.round(angles, 1)


def _visible(p, point) -> bool:
    """Whether the renderer's depth buffer shows ``point`` (VTK's vtkSelectVisiblePoints)."""
    from vtkmodules.vtkRenderingCore import vtkSelectVisiblePoints

    p.screenshot(None, return_img=True)  # a rendered frame: its depth buffer
    select = vtkSelectVisiblePoints()
    select.SetInputData(pv.PolyData(np.asarray(point, dtype=float).reshape(1, 3)))
    select.SetRenderer(p.renderer)
    select.SetTolerance(0.005)  # of the depth buffer's range
    select.Update()
    return select.GetOutput().GetNumberOfPoints() == 1


def _centre_of_default_figure(mesh):
    p = plot.new_plotter(window_size=(300, 300))
    plot.scalar_field(mesh, plotter=p)
    cam = p.camera
    toward = np.asarray(cam.position) - np.asarray(cam.focal_point)
    centre = camera.default_centre(mesh, toward, np.asarray(cam.up))
    return p, centre


def _assert_default_centre_visible(mesh: mhw.Mesh, label: str) -> None:
    p, centre = _centre_of_default_figure(mesh)
    try:
        assert _visible(p, mesh.vertices[centre]), f"{label}: vertex {centre} is hidden"
    finally:
        p.close()


@pytest.mark.parametrize("name", SHARED)
def test_the_default_centre_is_visible_in_the_default_view(load, name):
    _assert_default_centre_visible(load(f"{name}.obj"), name)


def test_the_default_centre_is_visible_on_generated_shapes():
    mesh, _ = _face_sphere(3)
    shapes = [mhw.Mesh(mesh.vertices @ rot.T, mesh.faces) for rot in _rotations(5)]
    shapes += [mhw.shapes.torus(), mhw.shapes.box(n=9), mhw.shapes.icosphere(3)]
    for i, m in enumerate(shapes):
        _assert_default_centre_visible(m, f"shape {i}")


def test_a_hidden_vertex_is_seen_hidden():
    """The visibility test itself: the far side of a sphere is hidden, the near side is not."""
    s = mhw.shapes.icosphere(3)
    p = plot.new_plotter(window_size=(300, 300))
    plot.scalar_field(s, plotter=p)
    toward = np.asarray(p.camera.position) - np.asarray(p.camera.focal_point)
    toward /= np.linalg.norm(toward)
    near, far = int(np.argmax(s.vertices @ toward)), int(np.argmin(s.vertices @ toward))
    assert _visible(p, s.vertices[near]) and not _visible(p, s.vertices[far])
    p.close()


def _unlit(p):
    for actor in p.renderer.actors.values():
        if hasattr(actor, "prop") and hasattr(actor.prop, "lighting"):
            actor.prop.lighting = False


def _bar_colours(cmap: str) -> np.ndarray:
    """1024 colours along the matplotlib colormap (the bar's colours), 0–255."""
    import matplotlib

    return np.asarray(matplotlib.colormaps[cmap](np.linspace(0, 1, 1024))[:, :3] * 255)


def _colours_off_the_bar(img: np.ndarray, bar: np.ndarray) -> int:
    """Pixels inside the shape (coloured, and so are their neighbours two pixels around: not an
    edge blended with the background) whose colour is more than 12 units from every bar colour."""
    from scipy.ndimage import binary_erosion
    from scipy.spatial import cKDTree

    rgb = img.astype(float)
    coloured = np.ptp(rgb, axis=2) >= 8  # not the background, text or the bar's frame
    inside = binary_erosion(coloured, iterations=2)
    dist = cKDTree(bar).query(rgb[inside])[0]
    return int((dist > 12).sum())


@pytest.mark.parametrize("cmap, clim", [("RdBu_r", (-0.3, 0.3)), ("viridis", (-0.2, 0.4))])
def test_every_colour_of_a_clipped_field_is_on_its_colour_bar(tmp_path, cmap, clim):
    s = mhw.shapes.icosphere(4)
    values = s.vertices[:, 2] ** 3 + 0.9 * s.vertices[:, 0]  # beyond the range at both ends
    p = plot.scalar_field(s, values, clim=clim, cmap=cmap)
    _unlit(p)
    img = np.asarray(p.screenshot(None, return_img=True))[..., :3]
    p.close()
    bar = _bar_colours(cmap)
    shape = np.ptp(img.reshape(-1, 3).astype(float), axis=1) >= 8
    assert shape.sum() > 20000
    assert _colours_off_the_bar(img, bar) <= 0.002 * shape.sum()
    ends = _nearest(bar[[0, -1]], img.reshape(-1, 3)[shape])
    assert (ends < 12).sum() > 2000  # the clipped parts are drawn, in the end colours


def _nearest(points, queries):
    """The distance from each query colour to the nearest of ``points``."""
    from scipy.spatial import cKDTree

    return cKDTree(points).query(queries.astype(float))[0]


def test_the_viewers_clipped_field_keeps_to_its_colour_bar(session_cache):
    from mhw.ui.viewer import Viewer

    v = Viewer(mhw.shapes.icosphere(4), k=60, off_screen=True, cache=session_cache, window_size=(400, 300),
               t=40.0)
    try:
        v.refine()
        _unlit(v.plotter)
        v._ball.SetVisibility(False)
        img = np.asarray(v.plotter.screenshot(None, return_img=True))[..., :3]
        lo, hi = v._surface.mapper.scalar_range
        assert v.values.min() < lo or v.values.max() > hi  # symmetric_range clips the stronger sign
        assert _colours_off_the_bar(img, _bar_colours(v._cmap)) <= 0.002 * img.shape[0] * img.shape[1]
    finally:
        v.plotter.close()


@pytest.mark.parametrize("name", SHARED)
def test_feature_balls_neither_overlap_nor_cover_the_shape(load, session_cache, name):
    mesh = load(f"{name}.obj")
    if name == "stanford-bunny":  # a raw scan: unused vertices (mhw features --clean)
        mesh, _ = mhw.clean_mesh(mesh)
    feats = mhw.detect_features(mhw.spectrum(mesh, 60, cache=session_cache), mesh)
    keep, radii = ball_layout(mesh, feats)
    pos = feats.position[keep]
    gap = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    overlap = radii[:, None] + radii[None] - gap
    smaller = np.minimum(radii[:, None], radii[None])
    np.fill_diagonal(overlap, -np.inf)
    assert (overlap <= smaller / 3).all(), name
    p = plot.features(mesh, feats, plotter=plot.new_plotter(window_size=(400, 400)), color="#00ff00")
    _unlit(p)
    p.renderer.actors["field"].prop.color = (1.0, 0.0, 0.0)
    img = np.asarray(p.screenshot(None, return_img=True))[..., :3].astype(int)
    p.close()
    balls = (img[..., 1] > 200) & (img[..., 0] < 60) & (img[..., 2] < 60)
    shape = (img[..., 0] > 200) & (img[..., 1] < 60) & (img[..., 2] < 60)
    assert balls.sum() <= 0.15 * (balls.sum() + shape.sum()), f"{name}: {balls.sum()} / {shape.sum()}"
    assert len(feats) == 0 or balls.sum() > 0


def test_the_viewers_keypoints_are_mhw_features_on_the_same_mesh(tmp_path, capsys):
    import conftest

    from mhw.ui import cli
    from mhw.ui.viewer import Viewer

    path = conftest.mesh_path("spot.obj")
    out = tmp_path / "f.csv"
    assert cli.main(["features", str(path), "-o", str(out), "--cache-dir", str(tmp_path / "c")]) == 0
    rows = np.loadtxt(out, delimiter=",", skiprows=1, ndmin=2)
    v = Viewer(mhw.load_mesh(path), off_screen=True, cache=mhw.spectral.SpectralCache(tmp_path / "c"),
               window_size=(300, 200), mode="keypoints")
    try:
        f = v.features
        assert {(int(a), float(b)) for a, b in rows[:, :2]} == \
            {(int(a), float(f"{b:.10g}")) for a, b in zip(f.vertex, f.t, strict=True)}
        lo, hi = v.t_range
        assert lo <= f.scales.min() and f.scales.max() <= hi * (1 + 1e-12)  # the slider covers them
        assert f.scales.min() >= 10 and f.scales.max() <= 640
    finally:
        v.plotter.close()


def test_the_viewer_starts_at_a_visible_vertex_of_the_face():
    """The viewer's own first picture: its centre is seen (the centre ball hidden for the test) and
    lies on the face of a turned face sphere, within 45° of the face's normal."""
    from mhw.ui.viewer import Viewer

    mesh, face = _face_sphere(3)
    for rot in _rotations(3, seed=5):
        turned = mhw.Mesh(mesh.vertices @ rot.T, mesh.faces)
        v = Viewer(turned, k=30, off_screen=True, cache=False, window_size=(400, 300))
        try:
            v._ball.SetVisibility(False)
            assert _visible(v.plotter, turned.vertices[v.center]), v.center
            normal = turned.vertices[v.center] / np.linalg.norm(turned.vertices[v.center])
            assert normal @ (rot @ face) > np.cos(np.radians(45)), v.center
        finally:
            v.plotter.close()
