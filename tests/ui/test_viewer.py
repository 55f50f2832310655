"""The viewer's callbacks, driven off-screen; each state renders a sensible picture."""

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
    with pytest.raises(ValueError):
        viewer.set_mode("nonsense")
    viewer.mode = "kernel"


# -- the real window, driven like a person (Xvfb, xdotool) --------------------------------------

STATE = re.compile(r"viewer: kernel=(\w+) mode=(\w+) center=(\d+) t=([0-9.e+-]+)")


def _states(log_path):
    return [(k, m, int(c), float(t)) for k, m, c, t in STATE.findall(log_path.read_text())]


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
            assert first == ("mexican_hat", "kernel", 0, pytest.approx(20.0)), first

            desk.click(cx, cy)  # a click moves the centre to the surface point under the mouse
            clicked = _states(log_path)[-1]
            assert clicked[2] != 0, "a click on the surface did not move the centre"
            after_click = desk.screenshot("1-click")
            assert person.changed(before, after_click) > 200

            desk.drag(cx - 80, cy - 40, cx + 80, cy + 40)  # rotates; the centre stays
            assert _states(log_path)[-1] == clicked
            after_drag = desk.screenshot("2-drag")
            assert person.changed(after_click, after_drag) > 2000, "a drag did not rotate the view"

            desk.key(cx, cy, "k")
            assert _states(log_path)[-1][0] == "biharmonic"
            desk.key(cx, cy, "m")
            assert _states(log_path)[-1][1] == "cwt"
            desk.key(cx, cy, "m")
            assert _states(log_path)[-1][1] == "curvature"
            shown = desk.screenshot("3-keys")
            assert person.changed(after_drag, shown) > 200

            desk.key(cx, cy, "m")
            desk.key(cx, cy, "m")  # back to the kernel
            desk.key(cx + 30, cy - 50, "p")  # p under the mouse moves the centre too
            moved = _states(log_path)[-1]
            assert moved[1] == "kernel" and moved[2] not in (0, clicked[2])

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
            assert proc.poll() is None, f"the viewer died (status {proc.returncode})"
            desk.key(cx, cy, "q")
            assert proc.wait(30) == 0
        finally:
            person.stop(proc)
    log = log_path.read_text()
    assert "Traceback" not in log and "ERROR" not in log, log


# -- Jupyter in a real browser (JupyterLab on 127.0.0.1, headless Chromium, Selenium) ---------

NOTEBOOK_CELLS = [
    "import mhw\nmesh = mhw.load_mesh(MESH)\nv = mhw.view(mesh, k=60, front='+x')",
    "mhw.plot.scalar_field(mesh, mesh.vertices[:, 1], title='height', front='+x').show()",
]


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
            assert status_line().startswith("mexican_hat at vertex 0"), status_line()

            before = canvas(viewer_frame, "1-before-drag")
            ActionChains(driver).move_to_element(viewer_frame).click_and_hold().move_by_offset(120, 40) \
                .release().perform()
            time.sleep(3)
            dragged = canvas(viewer_frame, "2-dragged")
            assert person.changed(before, dragged) > 2000, "a drag did not rotate the view"
            assert status_line().startswith("mexican_hat at vertex 0"), "a drag moved the centre"

            ActionChains(driver).move_to_element_with_offset(viewer_frame, -20, 10).click().perform()
            wait(lambda: "at vertex 0," not in status_line(), "a click to move the centre", 30)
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
    from mhw.ui.viewer import display_surface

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
