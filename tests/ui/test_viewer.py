"""The viewer's callbacks, driven off-screen; each state renders a sensible picture."""

import contextlib
import os
import re
import subprocess
import sys
import time

import numpy as np
import person
import pytest
import pyvista as pv
from conftest import mesh_path

import mhw
from mhw.ui.viewer import MODES, Viewer

pv.OFF_SCREEN = True


@pytest.fixture(scope="module")
def viewer(session_cache, load):
    mesh = load("spot.obj")
    v = Viewer(mesh, k=150, off_screen=True, cache=session_cache, window_size=(400, 300))
    v.add_widgets()
    yield v
    v.plotter.close()


def _colourful(path):
    from PIL import Image

    img = np.asarray(Image.open(path).convert("RGB"), dtype=float)
    spread = img.max(axis=2) - img.min(axis=2)
    return (spread > 60).sum()


def test_every_state_renders(viewer, tmp_path):
    for kernel in ("heat", "mexican_hat", "biharmonic"):
        for mode in MODES:
            viewer.set_kernel(kernel)
            viewer.set_mode(mode)
            path = viewer.screenshot(tmp_path / f"{kernel}-{mode}.png")
            assert _colourful(path) > 200, f"{kernel}/{mode} shows nothing"
            assert viewer.values.shape == (viewer.mesh.n_vertices,)


def test_callbacks_change_the_field(viewer):
    viewer.set_mode("kernel")
    viewer.set_kernel("mexican_hat")
    viewer.pick(0)
    a = viewer.values.copy()
    viewer.pick(viewer.mesh.vertices[500] + 1e-3)  # a point: the nearest vertex
    assert viewer.center == 500 and not np.allclose(a, viewer.values)
    assert np.argmax(viewer.values) == 500  # the MHW peaks at its centre
    viewer.set_log_t(2.0)
    assert viewer.t == pytest.approx(100.0)
    viewer.cycle_mode()
    assert viewer.mode == "cwt"
    viewer.cycle_kernel()
    assert viewer.kernel == "biharmonic"
    lo, hi = viewer.t_range
    assert 0 < lo < hi
    with pytest.raises(ValueError, match="mode must be one of"):
        viewer.set_mode("nonsense")
    viewer.mode = "kernel"


# -- the real window, driven like a person (Xvfb, xdotool) --------------------------------------

STATE = re.compile(r"viewer: kernel=(\w+) mode=(\w+) center=(\d+) t=([0-9.e+-]+)")


def _states(log_path):
    return [(k, m, int(c), float(t)) for k, m, c, t in STATE.findall(log_path.read_text())]


def _wait_for(log_path, check, what: str, seconds: float = 20):
    """The last state once ``check`` holds for it (a refinement may hold the window a moment)."""
    end = time.monotonic() + seconds
    while not (_states(log_path) and check(_states(log_path)[-1])):
        if time.monotonic() > end:
            raise AssertionError(f"{what}: the last state is {_states(log_path)[-1:]}")
        time.sleep(0.2)
    return _states(log_path)[-1]


def during_last(log_path) -> str:
    """The t of the last state line, as logged."""
    return re.findall(r"viewer: kernel=\w+ mode=\w+ center=\d+ t=([0-9.e+-]+)", log_path.read_text())[-1]


@pytest.mark.person
def test_a_person_clicks_drags_and_types_in_the_desktop_viewer(request, tmp_path):
    """``mhw view`` in a real window: clicks, drags, the slider and the keys k, m, p."""
    shots = person.shots_dir(request.node.name)
    log_path = tmp_path / "viewer.log"
    with person.virtual_display() as display:
        desk = person.Desktop(display, shots)
        with open(log_path, "w") as log:
            proc = subprocess.Popen(
                [sys.executable, "-m", "mhw", "-v", "view", str(mesh_path("spot.obj")), "-k", "120",
                 "--cache-dir", str(tmp_path / "cache")],
                env={**desk.env, "MHW_PROGRESS": "0"}, stdout=log, stderr=subprocess.STDOUT)
        try:
            win = desk.wait_for_window(proc)
            w, h, x0, y0 = win["WIDTH"], win["HEIGHT"], win["X"], win["Y"]
            cx, cy = x0 + w * 0.45, y0 + h * 0.5  # over the cow
            before = desk.screenshot("0-start")
            first = _states(log_path)[-1]
            assert first[:2] == ("mexican_hat", "kernel") and first[3] == pytest.approx(20.0), first

            desk.click(cx, cy)  # a click moves the centre to the surface point under the mouse
            clicked = _states(log_path)[-1]
            assert clicked[2] != first[2], "a click on the surface did not move the centre"
            after_click = desk.screenshot("1-click")
            assert person.changed(before, after_click) > 200

            desk.drag(cx - 80, cy - 40, cx + 80, cy + 40)  # rotates; the centre stays
            assert _states(log_path)[-1] == clicked
            after_drag = desk.screenshot("2-drag")
            assert person.changed(after_click, after_drag) > 2000, "a drag did not rotate the view"

            desk.key(cx, cy, "k")
            _wait_for(log_path, lambda s: s[0] == "biharmonic", "k did not change the kernel")
            desk.key(cx, cy, "m")
            _wait_for(log_path, lambda s: s[1] == "cwt", "m did not show the CWT")
            desk.key(cx, cy, "m")
            _wait_for(log_path, lambda s: s[1] == "curvature", "m did not show the curvature")
            shown = desk.screenshot("3-keys")
            assert person.changed(after_drag, shown) > 200

            desk.key(cx, cy, "m")
            _wait_for(log_path, lambda s: s[1] == "keypoints", "m did not show the keypoints")
            desk.key(cx, cy, "m")  # back to the kernel
            _wait_for(log_path, lambda s: s[1] == "kernel", "m did not come back to the kernel")
            desk.key(cx, cy + 40, "p")  # p under the mouse (on the body) moves the centre too
            moved = _wait_for(log_path, lambda s: s[2] not in (0, clicked[2]), "p did not move the centre")
            assert moved[1] == "kernel"

            t_before = moved[3]
            sy = y0 + h * 0.9  # the slider, from 10% to 60% of the width, 10% above the bottom
            img = desk.screenshot("4-slider")
            row = img[int(sy), int(x0 + w * 0.1):int(x0 + w * 0.6)]
            grey = (np.ptp(row, axis=1) < 8) & (row[:, 0] > 60) & (row[:, 0] < 150)
            # the knob is the dark grey block on the light grey tube, found by eye as a person would
            knob = int(x0 + w * 0.1 + np.flatnonzero(grey).mean()) if grey.any() else None
            assert knob is not None, "the t slider is not visible"
            desk.drag(knob, sy, knob + w * 0.2, sy)
            t_after = _states(log_path)[-1][3]
            assert t_after > t_before * 1.5, (t_before, t_after)
            slid = desk.screenshot("5-slid")
            assert person.changed(img, slid) > 200

            # a slow drag back: the picture follows the hand (a redraw per move), then is refined
            seen = len(_states(log_path))
            moves = []
            for x in np.linspace(knob + w * 0.2, knob - w * 0.05, 21)[1:]:  # a hand's pace: 20 moves in 2 s
                moves += ["mousemove", int(x), int(sy), "sleep", "0.1"]
            desk.xdotool("mousemove", int(knob + w * 0.2), int(sy), "mousedown", "1", *moves, "mouseup", "1")
            during = {s[3] for s in _states(log_path)[seen:]}
            assert _states(log_path)[-1][3] < 15  # a fine scale, which 120 pairs do not resolve
            assert len(during) >= 8, f"a 20-step drag of the slider drew {len(during)} values of t"
            time.sleep(3)
            after = log_path.read_text().split(f"t={during_last(log_path)}")[-1]
            assert "viewer: refined in" in after, "the fast view was not refined when the hand stopped"
            assert "status: refined" in after

            desk.key(cx, cy, "u")  # turns which axis is up
            assert "viewer: up=" in log_path.read_text()
            assert person.changed(desk.screenshot("6-up"), desk.screenshot("6-up-again")) == 0
            desk.key(cx, cy, "f")
            assert person.changed(slid, desk.screenshot("7-front")) > 2000
            assert proc.poll() is None, f"the viewer died (status {proc.returncode})"
            desk.key(cx, cy, "q")
            assert proc.wait(30) == 0
        finally:
            person.stop(proc)
    log = log_path.read_text()
    assert "Traceback" not in log and "ERROR" not in log, log
    assert "required_k" not in log and "AccuracyWarning" not in log, "a warning in the terminal at a drag"
    first = f"viewer: kernel=mexican_hat mode=kernel center={first[2]} t=20"  # the default centre
    assert sum(first in line for line in log.splitlines()) == 1, "the state line is logged twice at start-up"


# -- Jupyter in a real browser (JupyterLab on 127.0.0.1, headless Chromium, Selenium) ---------

NOTEBOOK_CELLS = [
    "import mhw\nmesh = mhw.load_mesh(MESH)\nv = mhw.view(mesh, k=60, front='+x')\nv",  # v: no repr under it
    "mhw.plot.scalar_field(mesh, mesh.vertices[:, 1], title='height', front='+x').show()",
]


@pytest.mark.person
def test_a_person_uses_the_viewer_and_a_figure_in_jupyterlab(request, tmp_path):
    """Run a notebook in JupyterLab, drag on the 3D widgets, click, press keys and buttons."""
    import nbformat
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    shots = person.shots_dir(request.node.name)
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.cells = [nbformat.v4.new_code_cell(f"MESH = {str(mesh_path('spot.obj'))!r}")]
    nb.cells += [nbformat.v4.new_code_cell(c) for c in NOTEBOOK_CELLS]
    nbformat.write(nb, tmp_path / "view.ipynb")
    env = {**os.environ, "MHW_CACHE_DIR": str(tmp_path / "cache"), "MHW_PROGRESS": "0"}
    env.pop("DISPLAY", None)  # a Jupyter server has no desktop

    with person.jupyter_lab(tmp_path, env) as (url, token):
        driver = person.chromium()
        try:
            driver.set_page_load_timeout(120)
            driver.get(f"{url}/lab/tree/view.ipynb?token={token}&reset")

            def kernel():
                return driver.execute_script(
                    "try { return window.jupyterapp.shell.currentWidget.sessionContext.session"
                    ".kernel.status } catch (e) { return 'none' }")

            def wait(condition, what, seconds=240):
                end = time.monotonic() + seconds
                while not condition():
                    if time.monotonic() > end:
                        driver.save_screenshot(str(shots / "timeout.png"))
                        raise AssertionError(f"waited {seconds} s for {what} (kernel: {kernel()})")
                    time.sleep(0.5)

            def status_line():
                return driver.execute_script(
                    "return Array.from(document.querySelectorAll('.widget-html code'))"
                    ".map(e => e.textContent).join('|')")

            def into_view(frame):
                driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", frame)
                time.sleep(0.5)

            def canvas(frame, name):
                into_view(frame)
                driver.save_screenshot(str(shots / f"{name}-page.png"))
                data = frame.screenshot_as_png
                (shots / f"{name}.png").write_bytes(data)
                return person.png_array(data)

            wait(lambda: kernel() == "idle", "the kernel to start")
            driver.execute_script("window.jupyterapp.commands.execute('notebook:run-all-cells')")
            wait(lambda: len(driver.find_elements(By.TAG_NAME, "iframe")) >= 2 and kernel() == "idle",
                 "both 3D widgets")
            viewer_frame, figure_frame = driver.find_elements(By.TAG_NAME, "iframe")[:2]
            wait(lambda: person.colourful(canvas(viewer_frame, "0-viewer")) > 2000, "the viewer to draw", 60)
            wait(lambda: person.colourful(canvas(figure_frame, "0-figure")) > 2000, "the figure to draw", 60)
            start = re.match(r"mexican_hat at vertex (\d+),", status_line())
            assert start, status_line()
            start = f"at vertex {start.group(1)},"  # the default centre

            before = canvas(viewer_frame, "1-before-drag")
            ActionChains(driver).move_to_element(viewer_frame).click_and_hold().move_by_offset(120, 40) \
                .release().perform()
            time.sleep(3)
            dragged = canvas(viewer_frame, "2-dragged")
            assert person.changed(before, dragged) > 2000, "a drag did not rotate the view"
            assert status_line().startswith(f"mexican_hat {start}"), "a drag moved the centre"

            ActionChains(driver).move_to_element_with_offset(viewer_frame, -20, 10).click().perform()
            wait(lambda: start not in status_line(), "a click to move the centre", 30)
            for key in "kmp":  # the browser keeps keys from the view; they must do no harm
                ActionChains(driver).move_to_element(viewer_frame).send_keys(key).perform()
                time.sleep(1)
            assert kernel() == "idle"

            shown = canvas(viewer_frame, "3-before-button")
            button = next(b for b in driver.find_elements(By.TAG_NAME, "button") if b.text.strip() == "cwt")
            button.click()
            wait(lambda: status_line().startswith("‖W_v"), "the cwt button", 30)
            time.sleep(3)
            assert person.changed(shown, canvas(viewer_frame, "4-cwt")) > 2000

            fig = canvas(figure_frame, "5-figure")  # scrolled into view
            ActionChains(driver).move_to_element(figure_frame).click_and_hold().move_by_offset(-100, 30) \
                .release().perform()
            time.sleep(3)
            assert person.changed(fig, canvas(figure_frame, "6-figure-dragged")) > 2000
            assert kernel() == "idle", f"the kernel is {kernel()}"
            page = driver.find_element(By.TAG_NAME, "body").text
            (shots / "page.txt").write_text(page)  # what a person reads, for the record
            assert "Kernel Restarting" not in page, f"the kernel restarted; see {shots}/page.txt"
            assert "Traceback" not in page, f"a traceback on the page; see {shots}/page.txt"
            assert "wasm_dir" not in page, "trame-vtklocal's set-up line reached the notebook"
            assert "Viewer(" not in page, "the viewer's repr is printed under its widget"
        finally:
            driver.save_screenshot(str(shots / "last.png"))
            driver.quit()


def test_a_spectrum_given_is_used(viewer):
    given = Viewer(viewer.mesh, spectrum=viewer.spectrum, off_screen=True, window_size=(200, 150))
    try:
        assert given.spectrum is viewer.spectrum
    finally:
        given.plotter.close()


def test_a_large_mesh_is_drawn_decimated_with_the_full_data_under_the_picker(session_cache):
    # a 20,480-face sphere drawn with 2,000 faces: values and picks stay on the full mesh
    from mhw.ui.viewer.scene import display_surface

    mesh = mhw.shapes.icosphere(5)
    poly, shown = display_surface(mesh, 2000)
    assert poly.n_cells <= 2200 and shown.shape == (poly.n_points,)
    # each drawn vertex shows its nearest full vertex
    d = np.linalg.norm(mesh.vertices[shown] - np.asarray(poly.points), axis=1)
    assert d.max() < 0.05
    v = Viewer(mesh, k=40, off_screen=True, cache=session_cache, window_size=(300, 200), display_faces=2000,
               mode="curvature", t=0.5)
    try:
        assert v.values.shape == (mesh.n_vertices,)  # computed on the full mesh
        assert np.array_equal(np.asarray(v._poly.point_data["values"]), v.values[shown])
        target = 9876
        v.pick(mesh.vertices[target] * 1.0001)  # a point on the surface near a full-mesh vertex
        assert v.center == target
    finally:
        v.plotter.close()


def test_the_viewer_runs_eigen_free_when_the_basis_would_not_fit(monkeypatch, tmp_path):
    monkeypatch.setenv("MHW_MEMORY_LIMIT", "1K")
    mesh = mhw.shapes.icosphere(3)
    v = Viewer(mesh, off_screen=True, cache=tmp_path, window_size=(300, 200), t=1.0)
    try:
        assert v.spectrum.k == 0 and "eigen-free" in repr(v)
        for mode in MODES:
            v.set_mode(mode)
            assert np.isfinite(v.values).all()
        lo, hi = v.t_range
        assert 0 < lo < hi
    finally:
        v.plotter.close()


# -- a viewer that keeps up (issue 28) -----------------------------------------------------------


def test_the_fast_fields_are_the_spectral_route_of_the_library(viewer):
    """What a slider move shows at once is apply_kernel's method="spectral" result, from tables made once."""
    from mhw.ui.viewer.fields import SpectralFields

    s, mesh = viewer.spectrum, viewer.mesh
    fast = SpectralFields(s, mesh)
    with _no_accuracy_warnings():
        for t in (12.0, 150.0):
            np.testing.assert_allclose(fast.field("kernel", "biharmonic", t, 77),
                                       mhw.kernel_rows(s, mhw.biharmonic(t), 77, method="spectral").values,
                                       rtol=1e-9, atol=1e-12 * np.abs(fast.row("biharmonic", t, 77)).max())
            w = mhw.cwt(s, mesh.vertices, [t], method="spectral").coefficients[0]
            np.testing.assert_allclose(fast.field("cwt", "mexican_hat", t, 0), np.linalg.norm(w, axis=1),
                                       rtol=1e-8, atol=1e-12)
            h = mhw.apply_kernel(s, mesh.vertices, mhw.heat(t), method="spectral").values - mesh.vertices
            np.testing.assert_allclose(fast.field("cwt", "heat", t, 0), np.linalg.norm(h, axis=1),
                                       rtol=1e-8, atol=1e-12)
            np.testing.assert_allclose(fast.field("curvature", "heat", t, 0),
                                       mhw.mean_curvature(s, mesh, t, method="spectral").values,
                                       rtol=1e-8, atol=1e-10)


@contextlib.contextmanager
def _no_accuracy_warnings():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mhw.errors.AccuracyWarning)
        yield


def test_a_slider_move_shows_the_fast_view_and_refines_when_the_hand_stops(viewer):
    calls = []
    viewer.set_mode("kernel")
    viewer.set_kernel("mexican_hat")
    viewer.refine_delay, viewer._scheduler = 0.3, calls.append  # the window's timer, recorded
    try:
        lo, _ = viewer.t_range
        viewer.set_t(lo)  # the pairs leave out much of a fine wavelet
        assert viewer.pending and calls[-1] == 0.3
        assert "refining" in viewer.status and "refining" not in viewer.title
        fast = viewer.values.copy()
        viewer.refine()
        assert not viewer.pending and "refining" not in viewer.status
        with _no_accuracy_warnings():
            reference = mhw.kernel_rows(viewer.spectrum, mhw.mexican_hat(lo), viewer.center,
                                        method="hybrid").values
        np.testing.assert_allclose(viewer.values, reference, rtol=1e-10, atol=1e-14)
        assert not np.allclose(fast, reference)  # the refinement changed the picture
        n = len(calls)
        viewer.pick(viewer.center)  # same state: the refined field is kept, nothing scheduled
        assert not viewer.pending and len(calls) == n
    finally:
        viewer.refine_delay, viewer._scheduler = None, None


def test_the_slider_offers_the_scales_where_the_field_changes(session_cache):
    """The paper's 10 … 640, cut at Sun et al.'s 4 ln 10 / λ_2; on the unit sphere λ_2 = 2 (l = 1)."""
    sphere = mhw.shapes.icosphere(3)
    v = Viewer(sphere, k=60, off_screen=True, cache=session_cache, window_size=(300, 200))
    try:
        lo, hi = v.t_range
        mean_area = 4 * np.pi / sphere.n_vertices  # normalized units: λ_norm = λ · mean vertex area
        assert lo == 10.0
        assert hi == pytest.approx(4 * np.log(10) / (2 * mean_area), rel=0.02)
    finally:
        v.plotter.close()


def test_keypoints_mode_the_slider_and_a_click_change_what_is_shown(viewer, tmp_path):
    viewer.set_mode("keypoints")
    lo, _ = viewer.t_range
    viewer.set_t(lo)
    everything = viewer._shown_features
    assert everything == len(viewer.features) > 0 and "every scale" in viewer.title
    coarse = float(np.sort(np.unique(viewer.features.t))[-1])
    viewer.set_t(coarse)
    assert viewer._shown_features == int((viewer.features.t >= coarse * (1 - 1e-9)).sum()) < everything
    a = viewer.screenshot(tmp_path / "coarse.png")
    viewer.set_t(lo)
    b = viewer.screenshot(tmp_path / "all.png")
    from PIL import Image

    assert person.changed(np.asarray(Image.open(a).convert("RGB"), dtype=np.int16),
                          np.asarray(Image.open(b).convert("RGB"), dtype=np.int16)) > 50
    target = int(viewer.features.vertex[0])
    viewer.pick(target)
    assert f"nearest keypoint to vertex {target}: vertex {target}," in viewer.title
    viewer.set_mode("kernel")


def test_the_state_is_logged_once_at_start_up_and_the_vertex_numbers_are_the_files(session_cache, caplog):
    import logging

    mesh = mhw.shapes.icosphere(2)
    numbers = np.arange(mesh.n_vertices) + 7  # as if --clean had removed seven vertices in front
    with caplog.at_level(logging.INFO, logger="mhw.ui.viewer"):
        v = Viewer(mesh, k=30, off_screen=True, cache=session_cache, window_size=(300, 200), center=3,
                   vertex_numbers=numbers)
        v.add_widgets()
    try:
        lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("viewer: kernel=")]
        assert lines == ["viewer: kernel=mexican_hat mode=kernel center=10 t=20"], lines
        assert "at vertex 10," in v.title and "center=10" in repr(v)
    finally:
        v.plotter.close()


def test_u_and_f_turn_the_camera(viewer):
    up0, _ = viewer._camera_axes()
    viewer.cycle_up()
    up1, front1 = viewer._camera_axes()
    assert up1 != up0 and up1[1] != front1[1]
    viewer.cycle_front()
    up2, front2 = viewer._camera_axes()
    assert up2 == up1 and front2 != front1 and front2[1] != up2[1]
    cam = viewer.plotter.camera
    toward = np.asarray(cam.position) - np.asarray(cam.focal_point)
    axis = "xyz".index(front2[1])
    assert np.sign(toward[axis]) == (1 if front2[0] == "+" else -1)  # that side faces the camera


def test_an_accuracy_the_pairs_cannot_give_is_a_status_in_the_viewers_words(recwarn):
    """Not a warning naming mhw.required_k in the terminal: a line on screen, with the flag on the command line."""
    from mhw.errors import surface

    v = Viewer(mhw.shapes.icosphere(2), k=20, accuracy=1e-14, t=10, off_screen=True, cache=False,
               window_size=(200, 150))
    try:
        assert v.status.startswith("fine scales need more pairs: start with k="), v.status
        with surface("cli"):
            v.set_t(11.0)
        assert v.status.startswith("fine scales need more pairs: start with -k "), v.status
        assert not [w for w in recwarn if issubclass(w.category, mhw.errors.AccuracyWarning)]
        v.set_t(400.0)  # the pairs resolve it: no such line
        assert "more pairs" not in v.status
    finally:
        v.plotter.close()


@pytest.mark.parametrize("display", [None, ":unserved"])
def test_mhw_view_without_a_display_says_why_in_one_line_and_what_to_do(display, tmp_path):
    """No DISPLAY, or one no X server answers at: exit 2 and one line naming why and --screenshot,
    before any work (not VTK's "bad X server connection" and a window that never opens, exit 0)."""
    from launcher import mhw_command

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    if display:
        env["DISPLAY"] = display = person.unserved_display()
    r = subprocess.run([*mhw_command(), "view", str(mesh_path("spot.obj")), "-k", "20", "--no-cache"],
                       env=env, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    why = f"no X server answers at DISPLAY={display}" if display else "DISPLAY is not set"
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert r.stderr.startswith("mhw: error: no display to open the viewer's window on") and why in r.stderr
    assert "--screenshot" in r.stderr and "bad X server" not in r.stderr, r.stderr
