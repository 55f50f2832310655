"""The viewer's callbacks, driven off-screen; each state renders a sensible picture."""

import numpy as np
import pytest
import pyvista as pv

from mhw.viewer import MODES, Viewer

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
