"""Notebooks in JupyterLab with the trame backend, read the way a person reads the page.

The static execution of tests/test_notebooks.py never sees what the trame backend and a
progress bar print into a live notebook: trame-vtklocal's "Using wasm_dir" line, a
wslink traceback under a figure, the empty pink box a cleared text progress bar leaves.
Here JupyterLab runs on 127.0.0.1 and headless Chromium (Selenium) runs every cell.

The suite runs a reduced notebook: the figure cells of notebook 02 as they are (Fig. 2, two
2 × 3 grids) and of notebook 06 (a row of shapes, a row of feature plots), and a progress
bar that is drawn and then cleared. To run whole notebooks the same way (minutes each)::

    .venv/bin/python tests/ui/test_jupyterlab.py notebooks/02_wavelets_on_surfaces.ipynb
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from pathlib import Path

import nbformat
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/ (person.py) when run by hand
import person

pytestmark = [pytest.mark.person, pytest.mark.notebook]  # JupyterLab in Chromium

REPO = Path(__file__).resolve().parents[2]
NOTEBOOKS = REPO / "notebooks"

#: What a person must not meet on the page (checked in every output's text).
NOISE = ("Traceback", "KeyError", "wasm_dir", "Error displaying widget")

PROGRESS_CELL = """\
import time
from mhw.spectral import eigen
with eigen._progress("eigenbasis") as bar:  # what a solve longer than 2 s shows, then clears
    for _ in range(8):
        time.sleep(0.5)
        bar.update()
"""


def _cells(name: str, indices) -> list[str]:
    nb = json.loads((NOTEBOOKS / name).read_text())
    return ["".join(nb["cells"][i]["source"]) for i in indices]


def reduced_notebook(folder: Path) -> tuple[Path, int]:
    """A notebook of 02's and 06's figure cells; returns its path and the number of 3D figures."""
    nb02 = _cells("02_wavelets_on_surfaces.ipynb", [1, 3])  # the imports, Fig. 2
    assert "Fig. 2" in _cells("02_wavelets_on_surfaces.ipynb", [2])[0]
    nb06 = _cells("06_deformable_shapes.ipynb", [1])
    figures06 = (  # the 3D figures of notebook 06 (its poses and bases take minutes), on homer itself
        'mesh = mhw.data.load("homer")\n'
        'plot.mesh_row([mesh] * 3, ["rest", "pose 1", "pose 2"]).show(**SHOW)\n'
        "basis = mhw.spectrum(mesh, 150)\n"
        "f = mhw.detect_features(basis, mesh)\n"
        "p3 = plot.new_plotter(shape=(1, 3), window_size=(1500, 500))\n"
        "for j in range(3):\n"
        "    p3.subplot(0, j)\n"
        "    plot.features(mesh, f, plotter=p3)\n"
        "p3.link_views()\n"
        "p3.show(**SHOW)\n")
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.cells = [nbformat.v4.new_code_cell(c) for c in [*nb02, PROGRESS_CELL, *nb06, figures06]]
    path = folder / "figures.ipynb"
    nbformat.write(nb, path)
    return path, 4


def _drawn(img) -> float:
    """The fraction of a figure's pixels that are not its white background.

    trame's "Loading..." spinner covers about 1 %; a drawn figure's shapes far more.
    """
    return float((img.min(axis=2) < 200).mean())


def run_in_lab(notebook: Path, shots: Path, *, figures: int | None = None, settle: float = 25.0,
               timeout: float = 900.0) -> dict:
    """Run every cell of ``notebook`` in JupyterLab and read the page; returns what was seen.

    ``settle`` seconds after the last cell, the figures are scrolled into view one by one, as
    a person reading on does, and the page is read (trame releases a figure's arrays 20 s after
    it sent them: a figure whose browser side asks later gets a KeyError traceback).
    """
    from selenium.webdriver.common.by import By

    import mhw

    env = {**os.environ, "MHW_CACHE_DIR": str(notebook.parent / "cache"), "PYVISTA_JUPYTER_BACKEND": "trame",
           "MHW_DATA_DIR": str(mhw.data.data_dir())}
    for key in ("DISPLAY", "MHW_PROGRESS", "VTK_WASM_DIR_OVERRIDE"):  # a person's fresh kernel
        env.pop(key, None)
    seen: dict = {"progress_bars": 0}
    with person.jupyter_lab(notebook.parent, env) as (url, token):
        driver = person.chromium()
        try:
            driver.set_window_size(1400, 850)  # a laptop's window: the later figures start out of view
            driver.set_page_load_timeout(120)
            driver.get(f"{url}/lab/tree/{notebook.name}?token={token}&reset")

            def kernel():
                return driver.execute_script(
                    "try { return window.jupyterapp.shell.currentWidget.sessionContext.session"
                    ".kernel.status } catch (e) { return 'none' }")

            def executed():  # cells that have run: their prompt holds a number
                return driver.execute_script(
                    "return Array.from(document.querySelectorAll('.jp-InputArea-prompt'))"
                    ".filter(e => /\\[\\d+\\]/.test(e.textContent)).length")

            def wait(condition, what, seconds):
                end = time.monotonic() + seconds
                while not condition():
                    if time.monotonic() > end:
                        driver.save_screenshot(str(shots / "timeout.png"))
                        raise AssertionError(f"waited {seconds:.0f} s for {what} (kernel: {kernel()})")
                    seen["progress_bars"] = max(seen["progress_bars"], driver.execute_script(
                        "return document.querySelectorAll('.jp-OutputArea-output progress, "
                        ".jp-OutputArea-output .widget-hprogress').length"))
                    time.sleep(0.25)

            wait(lambda: kernel() == "idle", "the kernel to start", 120)
            n_cells = len(json.loads(notebook.read_text())["cells"])
            n_code = sum(c["cell_type"] == "code" for c in json.loads(notebook.read_text())["cells"])
            driver.execute_script("window.jupyterapp.commands.execute('notebook:run-all-cells')")
            def failed():  # a cell that raised stops run-all: the page shows its error
                return driver.execute_script(
                    "return Array.from(document.querySelectorAll('.jp-OutputArea-output'))"
                    ".some(e => /Error|Traceback/.test(e.textContent))")

            wait(lambda: (executed() >= n_code or failed()) and kernel() == "idle", f"all {n_cells} cells",
                 timeout)
            frames = driver.find_elements(By.TAG_NAME, "iframe")
            if figures is not None:
                wait(lambda: len(driver.find_elements(By.TAG_NAME, "iframe")) >= figures, f"{figures} figures",
                     180)
                frames = driver.find_elements(By.TAG_NAME, "iframe")
            seen["figures"] = len(frames)
            seen["blank"] = []
            time.sleep(settle)  # a person reads on after the run: the figures further down load late
            for i, frame in enumerate(frames):  # each figure scrolled into view, as a reader does
                driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", frame)
                start = time.monotonic()
                while True:
                    data = frame.screenshot_as_png
                    drawn = _drawn(person.png_array(data))
                    if drawn >= 0.05 or time.monotonic() > start + 120:
                        break
                    time.sleep(1)
                seen.setdefault("load_seconds", []).append(round(time.monotonic() - start, 1))
                (shots / f"figure-{i}.png").write_bytes(data)
                if drawn < 0.05:
                    seen["blank"].append(i)
            if frames:  # a figure rendered by the kernel still turns under a drag
                from selenium.webdriver.common.action_chains import ActionChains

                driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", frames[0])
                time.sleep(1)
                before = person.png_array(frames[0].screenshot_as_png)
                ActionChains(driver).move_to_element(frames[0]).click_and_hold().move_by_offset(120, 40) \
                    .release().perform()
                time.sleep(4)
                after = frames[0].screenshot_as_png
                (shots / "figure-0-dragged.png").write_bytes(after)
                seen["drag_changed"] = person.changed(before, person.png_array(after))
            time.sleep(3)
            # textContent, not innerText: JupyterLab skips rendering the cells out of view, and
            # an output's innerText there is empty although a person scrolling up would read it
            seen.update(driver.execute_script("""
                const outs = Array.from(document.querySelectorAll('.jp-OutputArea-output'));
                const err = outs.filter(
                    e => e.getAttribute('data-mime-type') === 'application/vnd.jupyter.stderr');
                return {stderr: err.map(e => e.textContent), text: outs.map(e => e.textContent).join('\\n')};
            """))
            seen["kernel"] = kernel()
            (shots / "outputs.txt").write_text(seen["text"])
        finally:
            driver.save_screenshot(str(shots / "last.png"))
            driver.quit()
    return seen


def check(seen: dict, shots: Path) -> None:
    assert seen["kernel"] == "idle", f"the kernel is {seen['kernel']}"
    assert not seen["stderr"], f"stderr boxes on the page: {seen['stderr']!r} (see {shots})"
    for word in NOISE:
        assert word not in seen["text"], f"{word!r} on the page; see {shots}/outputs.txt"
    assert not seen["blank"], f"figures {seen['blank']} stayed blank; see {shots}"


def test_notebook_figures_in_jupyterlab_are_clean(request, tmp_path):
    shots = person.shots_dir(request.node.name)
    notebook, figures = reduced_notebook(tmp_path)
    seen = run_in_lab(notebook, shots, figures=figures)
    check(seen, shots)
    assert seen["figures"] == figures, seen["figures"]
    assert seen["drag_changed"] > 2000, "a drag did not turn Fig. 2"
    print("figures drawn after", seen["load_seconds"], "s")
    assert seen["progress_bars"] >= 1, "the progress bar was never drawn: the test saw nothing to clear"


if __name__ == "__main__":  # whole notebooks, by hand
    import tempfile

    for arg in sys.argv[1:]:
        source = Path(arg).resolve()
        with tempfile.TemporaryDirectory() as tmp:
            copy = Path(tmp) / source.name
            shutil.copy(source, copy)
            shots = person.shots_dir(f"lab-{source.parent.name}-{source.stem}")
            start = time.monotonic()
            seen = run_in_lab(copy, shots, timeout=1800)
            print(f"{source.name}: {time.monotonic() - start:.0f} s, {seen['figures']} figures, "
                  f"blank {seen['blank']}, {len(seen['stderr'])} stderr boxes, "
                  f"progress bars seen {seen['progress_bars']}, kernel {seen['kernel']}, "
                  f"figures drawn after {seen.get('load_seconds')} s, a drag changed "
                  f"{seen.get('drag_changed')} pixels")
            for word in NOISE:
                if word in seen["text"]:
                    print(f"  {word!r} on the page")
            check(seen, shots)
            print("  clean")
