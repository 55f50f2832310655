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
    with pytest.raises(ValueError):
        plot.scalar_field(s, np.ones(3))


def test_kernel_features_and_row(tmp_path):
    box = mhw.shapes.box(n=11)
    basis = mhw.spectrum(box, 100, cache=False)
    row = mhw.kernel_rows(basis, mhw.mexican_hat(5.0), 0)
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
