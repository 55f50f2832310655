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
