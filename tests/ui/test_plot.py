"""mhw.plot off-screen: every function returns a plotter whose screenshot shows the data."""

import numpy as np
import pytest
import pyvista as pv

import mhw
from mhw import plot

pv.OFF_SCREEN = True


def _image(p, tmp_path, name="x.png"):
    path = plot.screenshot(p, tmp_path / name)
    from PIL import Image

    img = np.asarray(Image.open(path).convert("RGB"), dtype=float)
    p.close()
    return img


def test_scalar_field_diverging_shows_red_and_blue(tmp_path):
    s = mhw.shapes.icosphere(3)
    img = _image(plot.scalar_field(s, s.vertices[:, 2]), tmp_path)
    red = (img[..., 0] > 150) & (img[..., 2] < 100)
    blue = (img[..., 2] > 150) & (img[..., 0] < 100)
    assert red.sum() > 500 and blue.sum() > 500
    with pytest.raises(ValueError, match=r"values must have shape \(\d+,\), got \(3,\)"):
        plot.scalar_field(s, np.ones(3))


def test_kernel_features_and_row(tmp_path):
    box = mhw.shapes.box(n=11)
    basis = mhw.spectrum(box, 100, cache=False)
    row = mhw.kernel_rows(basis, mhw.mexican_hat(5.0), 0).values
    img = _image(plot.kernel_at(box, row, 0), tmp_path, "k.png")
    assert (img.sum(axis=2) < 60).sum() > 20  # the black centre ball is visible
    feats = mhw.detect_features(basis, box)
    img = _image(plot.features(box, feats), tmp_path, "f.png")
    green = (img[..., 1] > 150) & (img[..., 0] < 120) & (img[..., 2] < 120)
    assert green.sum() > 50
    p = plot.mesh_row([box, box], ["a", "b"], [row, -row])
    assert _image(p, tmp_path, "r.png").shape[1] == 640


def test_matplotlib_figures():
    import matplotlib

    matplotlib.use("Agg")
    ax = plot.curve_functions(np.arange(5), np.ones((2, 5)), ["a", "b"])
    assert len(ax.lines) == 2
    ax = plot.truncation_curves([10, 100], [[1e-2, 0.0]], ["t=1"])
    assert len(ax.lines) == 1
    ax = plot.spectrum(np.arange(4.0), np.ones(4))
    assert len(ax.lines) == 1


# -- colour bars a person can read ----------------------------------------------------------

def _number(label: str, exponent: int) -> float:
    """What a person reads off a label: "≥ −1.5" with ×10⁻⁹ in the title is -1.5e-9."""
    return float(label.lstrip("≥≤ ").replace("\u2212", "-")) * 10.0 ** exponent


def _exponent(title: str) -> int:
    """The power of ten a person reads in the bar's title ("×10⁻⁹" is -9; none is 0)."""
    if "\u00d710" not in title:
        return 0
    superscript = "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079"
    return int(title.split("\u00d710")[1].split()[0].translate(str.maketrans(superscript, "-0123456789")))


FIELDS = {  # name: (field of z on the unit sphere, clipped end)
    "tiny": (lambda z: 1e-9 * z, None),
    "huge": (lambda z: 1e9 * (z + 2.0), None),
    "negative": (lambda z: -1.85e-4 * (z + 1.1), None),
    "flat": (lambda z: 3.41e-4 + 1e-9 * z, None),  # a heat kernel at a large t: nearly constant
    "clipped": (lambda z: np.where(z > 0.9, 40.0, 1.0) * z, "above"),  # a peak 40x the rest
}


@pytest.mark.parametrize("name", list(FIELDS))
def test_colour_bar_labels_are_distinct_true_and_inside_the_figure(tmp_path, name):
    s = mhw.shapes.icosphere(3)
    field, clipped = FIELDS[name]
    v = field(s.vertices[:, 2])
    p = plot.new_plotter(window_size=(420, 320))
    plot.scalar_field(s, v, plotter=p, bar_title="value")
    bar = p.scalar_bars["value"]
    lut = bar.GetLookupTable()
    labels = [lut.GetAnnotation(i) for i in range(lut.GetNumberOfAnnotatedValues())]
    positions = [lut.GetAnnotatedValue(i).ToDouble() for i in range(lut.GetNumberOfAnnotatedValues())]
    lo, hi = lut.GetRange()
    assert len(labels) >= 3 and len(set(labels)) == len(labels), labels
    exponent = _exponent(bar.GetTitle())
    for text, at in zip(labels, positions, strict=True):  # each label says the value where it stands
        assert abs(_number(text, exponent) - at) <= 0.03 * (hi - lo), (text, at, bar.GetTitle())
        assert len(text) <= 10, text
    assert positions[0] == lo and positions[-1] == hi
    assert ("nearly constant" in bar.GetTitle()) == (name == "flat"), bar.GetTitle()
    assert labels[-1].startswith("≥") == (clipped == "above") and not labels[0].startswith("≤"), labels
    if clipped:
        assert v.max() > hi  # the range really is clipped, and the bar says so
    # the bar's pixels (the picture with it against the one without) stay clear of every edge
    with_bar = np.asarray(p.screenshot(None, return_img=True), dtype=int)
    bar.SetVisibility(False)
    p.render()
    without = np.asarray(p.screenshot(None, return_img=True), dtype=int)
    p.close()
    ys, xs = np.nonzero(np.abs(with_bar - without).max(axis=2) > 40)
    assert len(xs) > 200, "no colour bar drawn"
    h, w = with_bar.shape[:2]
    assert xs.min() >= 3 and xs.max() <= w - 4 and ys.min() >= 3 and ys.max() <= h - 4, \
        (name, xs.min(), xs.max(), ys.min(), ys.max(), w, h)


def test_colour_bar_labels_for_ranges():
    ticks, labels, e = plot.colour_bar_labels(-1e-9, 1e-9)
    assert e == -9 and labels == ["\u22121.0", "\u22120.5", "0.0", "0.5", "1.0"]
    np.testing.assert_allclose(ticks, [-1e-9, -5e-10, 0, 5e-10, 1e-9])
    _, labels, e = plot.colour_bar_labels(3.41e-4 - 1e-9, 3.41e-4 + 1e-9, above=True)
    assert e == -4 and len(set(labels)) == len(labels) and labels[-1].startswith("≥ 3.41")
    _, labels, e = plot.colour_bar_labels(2.0, 7.0, below=True, n=3)
    assert e == 0 and labels[0] == "≤ 2" and labels[-1] == "7" and len(labels) == 3
    assert plot.power_of_ten(-9) == "\u00d710\u207b\u2079" and plot.power_of_ten(0) == ""
    with pytest.raises(mhw.errors.InputError):
        plot.colour_bar_labels(1.0, 1.0)


def test_symmetric_range_never_paints_a_field_in_one_colour():
    """A broad positive bump with a faint negative ripple (Fig. 2's planar point at t = 320)."""
    x = np.linspace(0, 1, 1001)
    v = np.exp(-x) - 0.001  # the weaker sign is 0.1 % of the peak
    lo, hi = plot.symmetric_range(v)
    assert lo == -hi and np.mean(v > hi) <= 0.05 + 1e-9  # at most 5 % of the vertices clipped
    hat = np.where(x < 0.01, 1.0, -0.2 * np.exp(-x))  # a Mexican hat: its narrow peak is clipped
    assert plot.symmetric_range(hat)[1] == pytest.approx(1.5 * 0.2 * np.exp(-0.01))


def test_a_row_of_many_panels_is_a_grid_with_titles_on_top(tmp_path):
    s = mhw.shapes.icosphere(3)
    z = s.vertices[:, 2]
    fields = [1e-9 * z, 1e9 * (z + 2), -(z + 1.1), np.where(z > 0.9, 40.0, 1.0) * z, z, z ** 2]
    p = plot.mesh_row([s] * 6, [f"t = {t}" for t in (10, 20, 40, 80, 160, 320)], fields)
    assert p.shape == (2, 3) and tuple(p.window_size) == (960, 800)
    img = np.asarray(p.screenshot(None, return_img=True), dtype=int)
    for bar in p.scalar_bars.values():
        bar.SetVisibility(False)
    p.render()
    without = np.asarray(p.screenshot(None, return_img=True), dtype=int)
    diff = np.abs(img - without).max(axis=2) > 40
    titles = []
    for i in range(6):
        p.subplot(i // 3, i % 3)
        x0, y0, x1, y1 = p.renderer.GetViewport()
        cols = slice(int(x0 * 960) + 2, int(x1 * 960) - 2)
        rows = slice(int((1 - y1) * 800) + 2, int((1 - y0) * 800) - 2)
        inside = diff[rows, cols].sum()
        assert inside > 200, f"panel {i} has no colour bar"
        # no bar pixel near the panel's edge (the bar, its labels, its title stay in the panel)
        band = diff[int((1 - y1) * 800):int((1 - y0) * 800), int(x0 * 960):int(x1 * 960)]
        assert band[:, :3].sum() + band[:, -3:].sum() + band[-3:, :].sum() == 0, f"panel {i}"
        titles += [a for name, a in p.renderer.actors.items() if name.endswith("-title")]
    p.close()
    assert len(titles) == 6
    assert len({t.GetTextProperty().GetFontSize() for t in titles}) == 1  # one size for the titles


# -- a camera that shows the shape -------------------------------------------------------------

SHARED = ["alligator", "beetle", "cheburashka", "cow", "fandisk", "homer", "nefertiti", "rocker-arm",
          "spot", "stanford-bunny", "suzanne", "teapot", "woody"]


def _silhouette(p) -> float:
    img = np.asarray(p.screenshot(None, return_img=True), dtype=int)
    return float((np.abs(img - 255).max(axis=2) > 10).mean())


@pytest.mark.parametrize("name", SHARED)
def test_the_default_camera_shows_the_shape(load, name):
    """The default view covers a fair part of the frame and never looks end-on along the longest axis.

    The longest axis comes from numpy's SVD of the vertices (not from mhw): looking along it
    shows the shape at its thinnest (nefertiti from her base). Flat meshes are seen face on.
    """
    mesh = load(f"{name}.obj")
    p = plot.new_plotter(window_size=(240, 240))
    plot.scalar_field(mesh, plotter=p)
    view = np.asarray(p.camera.direction)
    cover = _silhouette(p)
    p.close()
    v = mesh.vertices - mesh.vertices.mean(axis=0)
    _, sing, axes = np.linalg.svd(v, full_matrices=False)
    longest, thinnest = axes[0], axes[2]
    assert abs(view @ longest) < np.cos(np.radians(50)), f"{name}: looks along its longest axis"
    assert cover >= 0.05, f"{name}: the shape covers {cover:.0%} of the frame"
    if sing[2] < 1e-6 * sing[0]:  # flat: face on
        assert abs(view @ thinnest) > np.cos(np.radians(35))


def test_explicit_axes_win_and_signed_names_work(load):
    spot = load("spot.obj")
    p = plot.new_plotter(window_size=(200, 200))
    plot.scalar_field(spot, plotter=p, up="z", front="-y")
    assert np.asarray(p.camera.up) @ [0, 0, 1] > 0.9 and np.asarray(p.camera.direction) @ [0, 1, 0] > 0.8
    plot.orient(p, spot, front="-y")  # alone: up becomes z (y cannot be up when y faces us)
    assert np.asarray(p.camera.up) @ [0, 0, 1] > 0.9 and np.asarray(p.camera.direction) @ [0, 1, 0] > 0.8
    plot.orient(p, spot, up="y", front="\u2212x")  # a typographic minus
    assert np.asarray(p.camera.direction) @ [1, 0, 0] > 0.8
    for bad in ("+-y", "--y", "w", (0, 0, 0), "y y"):
        with pytest.raises(mhw.errors.InputError):
            plot.orient(p, spot, up="y", front=bad)
    with pytest.raises(mhw.errors.InputError, match="along up"):
        plot.orient(p, spot, up="y", front="-y")
    p.close()


def test_the_camera_faces_a_centre_vertex(load):
    spot = load("spot.obj")
    p = plot.new_plotter(window_size=(200, 200))
    for side in (+1, -1):  # spot's two flanks have mirror silhouettes: the centre decides
        centre = int(np.argmax(side * spot.vertices[:, 0]))
        plot.orient(p, spot, centre=centre)
        camera = np.asarray(p.camera.position)
        assert side * camera[0] > side * spot.vertices[centre, 0], side
    p.close()


def test_features_have_a_title():
    box = mhw.shapes.box(n=9)
    basis = mhw.spectrum(box, 60, cache=False)
    feats = mhw.detect_features(basis, box)
    p = plot.features(box, feats)
    texts = ["".join(a.GetText(i) or "" for i in range(8))  # a corner annotation: 8 places
             for name, a in p.renderer.actors.items() if name.endswith("-title")]
    p.close()
    assert texts and texts[0].startswith(f"{len(feats)} features"), texts


def test_a_flat_mesh_is_seen_face_on_whichever_plane_it_lies_in():
    r = mhw.shapes.rectangle(2.0, 1.0, 11, 6)
    for plane in ([0, 1, 2], [0, 2, 1], [2, 1, 0]):  # flat across z, across y, across x
        m = mhw.Mesh(r.vertices[:, plane], r.faces)
        normal = np.eye(3)[plane.index(2)]
        p = plot.new_plotter(window_size=(200, 200))
        plot.orient(p, m)
        assert abs(np.asarray(p.camera.direction) @ normal) > np.cos(np.radians(35)), plane
        p.close()


def test_show_without_a_display_says_what_to_do_in_mhws_words(tmp_path):
    """A figure's .show() on a machine with no display and outside Jupyter: mhw's warning naming
    mhw.plot.screenshot, not VTK's "cannot start event loop"."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    code = ("import mhw; m = mhw.shapes.icosphere(2); "
            "mhw.plot.scalar_field(m, m.vertices[:, 0]).show()")
    run = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "no display here" in run.stderr and "mhw.plot.screenshot(plotter, 'figure.png')" in run.stderr
    assert "event loop" not in run.stderr and "⟦" not in run.stderr


def test_a_display_no_x_server_answers_at_is_no_display(tmp_path):
    """DISPLAY set to a display nobody serves (a closed ssh -X session, a stopped Xvfb): the figure goes
    off-screen with mhw's warning naming the display, not VTK's "bad X server connection"."""
    import os
    import subprocess
    import sys

    import person

    display = person.unserved_display()
    env = {**{k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}, "DISPLAY": display}
    code = ("import mhw; from mhw.ui.display import display_problem; print(display_problem()); "
            "m = mhw.shapes.icosphere(2); mhw.plot.scalar_field(m, m.vertices[:, 0]).show()")
    run = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == f"no X server answers at DISPLAY={display}"
    assert f"no display here (no X server answers at DISPLAY={display}" in run.stderr, run.stderr
    assert "bad X server connection" not in run.stderr and "event loop" not in run.stderr, run.stderr


@pytest.mark.person
def test_a_display_an_x_server_answers_at_is_a_display():
    import os
    import subprocess
    import sys

    import person

    with person.virtual_display() as display:
        run = subprocess.run([sys.executable, "-c", "from mhw.ui.display import display_problem; "
                              "print(display_problem())"], env={**os.environ, "DISPLAY": display},
                             capture_output=True, text=True, timeout=60)
    assert run.stdout.strip() == "None", run.stderr
