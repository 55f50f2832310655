"""The mhw command line."""

import subprocess
import sys

import numpy as np

import mhw
from mhw.cli import main


def test_info(load, capsys):
    from conftest import mesh_path

    assert main(["info", str(mesh_path("woody.obj"))]) == 0
    out = capsys.readouterr().out
    assert "694 vertices" in out and "boundary loops" in out


def test_eigen_fills_the_cache_and_cache_info_clear(tmp_path, capsys):
    path = mhw.save_mesh(tmp_path / "s.off", mhw.shapes.icosphere(2))
    cache = str(tmp_path / "cache")
    out_npz = tmp_path / "basis.npz"
    assert main(["eigen", str(path), "-k", "12", "--cache-dir", cache, "-o", str(out_npz)]) == 0
    assert "12 eigenpairs" in capsys.readouterr().out
    with np.load(out_npz) as z:
        assert z["vectors"].shape == (162, 12)
    assert main(["cache", "info", "--cache-dir", cache]) == 0
    assert "1 eigenbases" in capsys.readouterr().out
    assert main(["cache", "clear", "--cache-dir", cache]) == 0
    assert "removed 1" in capsys.readouterr().out


def test_errors_exit_nonzero_with_a_message(tmp_path, capsys):
    assert main(["info", str(tmp_path / "missing.obj")]) == 2
    assert "no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 3 3\nf 1 2 3\n")
    assert main(["eigen", str(bad), "-k", "3", "--no-cache"]) == 2
    assert "degenerate" in capsys.readouterr().err


def test_demo_prints_the_sphere_spectrum(capsys):
    assert main(["demo", "--subdivisions", "3", "--no-cache"]) == 0
    out = capsys.readouterr().out
    assert "l(l+1)" in out and "M-orthonormality" in out


def test_python_dash_m_and_help():
    r = subprocess.run([sys.executable, "-m", "mhw", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "eigen" in r.stdout


def test_features_csv_and_screenshot_on_a_real_mesh(tmp_path, capsys):
    from conftest import mesh_path
    from PIL import Image

    csv, png = tmp_path / "f.csv", tmp_path / "s.png"
    assert main(["features", str(mesh_path("fandisk.obj")), "--out", str(csv),
                 "--screenshot", str(png), "--cache-dir", str(tmp_path / "c")]) == 0
    rows = csv.read_text().splitlines()
    n = int(capsys.readouterr().out.split()[0])
    assert len(rows) == n + 1 and n > 5
    img = np.asarray(Image.open(png).convert("RGB"), dtype=float)
    green = (img[..., 1] > 120) & (img[..., 0] < 100) & (img[..., 2] < 100)
    assert green.sum() > 100  # the keypoint balls are drawn


def test_filter_writes_a_new_mesh_and_protects_the_input(tmp_path, capsys):
    src = mhw.save_mesh(tmp_path / "in.obj", mhw.shapes.torus(2, 0.8, 60, 24))
    before = src.read_bytes()
    out = tmp_path / "out.obj"
    assert main(["filter", str(src), "--smooth", "1", "--scales", "5,20", "-o", str(out)]) == 0
    assert mhw.load_mesh(out).n_vertices == 60 * 24
    assert main(["filter", str(src), "--smooth", "1", "-o", str(src)]) == 2
    assert "input file" in capsys.readouterr().err
    assert main(["filter", str(src), "--enhance", "1", "-o", str(out)]) == 2  # exists
    assert main(["filter", str(src), "--exaggerate", "1:3", "-o", str(out), "--overwrite"]) == 0
    assert src.read_bytes() == before


def test_cwt_dwt_npz(tmp_path):
    src = mhw.save_mesh(tmp_path / "s.off", mhw.shapes.icosphere(3))
    assert main(["cwt", str(src), "--scales", "10,20", "-o", str(tmp_path / "c.npz")]) == 0
    with np.load(tmp_path / "c.npz") as z:
        assert z["coefficients"].shape == (2, 642, 3)
    assert main(["dwt", str(src), "--scales", "10,40", "-o", str(tmp_path / "d.npz")]) == 0
    with np.load(tmp_path / "d.npz") as z:
        assert np.allclose(z["details"].sum(axis=0) + z["residual"], mhw.load_mesh(src).vertices)
    assert main(["cwt", str(src), "-o", str(tmp_path / "x.npz")]) == 2  # needs --scales


def test_view_screenshot(tmp_path):
    src = mhw.save_mesh(tmp_path / "s.ply", mhw.shapes.icosphere(3))
    png = tmp_path / "v.png"
    assert main(["view", str(src), "--screenshot", str(png), "-k", "50", "--mode", "curvature"]) == 0
    assert png.stat().st_size > 1000
