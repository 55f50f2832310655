"""The mhw command line."""

import os
import subprocess
import sys

import numpy as np
import pytest

import mhw
from mhw.apps.tasks import TASKS, example_argv
from mhw.ui.cli import main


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
    assert main(["filter", str(src), "--exaggerate", "1:3", "-o", str(out), "--force"]) == 0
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


# -- every command on every raw mesh a person has (../shared/meshes), as they come ------------

PYTHON_REMEDIES = ("mhw.", "clean_mesh(", "method='", 'method="', "laplacian='", 'laplacian="', "k=...")


def _task_argv(task):
    """A task's command from its declaration (mhw.apps.tasks.TASKS): its example values, 40 pairs,
    its first output into the folder ``out``."""
    output = task.outputs[0]
    return lambda path, out: [task.name, path, "-k", "40", *example_argv(task), output.flags[0],
                              str(out / f"{task.name}{output.suffix}")]


COMMANDS = {**{name: _task_argv(task) for name, task in TASKS.items()},
            "view": lambda path, out: ["view", path, "-k", "40", "--screenshot", str(out / "v.png")]}


def _shared_meshes():
    from conftest import data_dir

    return sorted(p.name for p in data_dir().glob("*.obj"))


@pytest.mark.parametrize("name", _shared_meshes())
def test_every_command_on_every_raw_mesh_works_or_names_a_command_line_remedy(name, tmp_path, capsys,
                                                                                session_cache):
    from conftest import mesh_path

    path = str(mesh_path(name))
    cache = ["--cache-dir", str(session_cache.directory)]
    for command, argv in COMMANDS.items():
        for extra in ([], ["--clean"]):
            plain = tmp_path / command
            if extra and command != "cwt" and any(plain.iterdir()):
                continue  # it worked as it is: --clean is tried where it is the remedy, and on cwt below
            out = tmp_path / f"{command}{'-clean' if extra else ''}"
            out.mkdir()
            status = main(argv(path, out) + cache + extra)
            err = capsys.readouterr().err
            assert status in (0, 2), (command, extra, status, err)
            if status == 2:
                assert err.startswith("mhw: error: "), err
                assert not any(r in err for r in PYTHON_REMEDIES), f"a Python remedy on the CLI: {err}"
                assert not extra, f"{command} --clean still fails on {name}: {err}"
                assert "--clean" in err or "--laplacian robust" in err, err
            else:
                assert any(out.iterdir()), f"{command} on {name} wrote nothing"
    with np.load(tmp_path / "cwt-clean" / "cwt.npz") as z:  # mapped back to the file's vertices
        assert z["coefficients"].shape[1] == mhw.load_mesh(path).n_vertices


@pytest.mark.parametrize("value", ["NaN", "nan", "1e999", "-inf"])
def test_every_command_on_an_obj_with_a_nan_or_infinite_vertex_names_the_coordinates(value, tmp_path, capsys):
    """OBJ like OFF and PLY: the non-finite coordinate is named, not the file's completeness."""
    sphere = mhw.shapes.icosphere(1)
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in sphere.vertices.tolist()]
    lines[3] = f"v {value} 0 1"
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in sphere.faces.tolist()]
    path = tmp_path / "bad.obj"
    path.write_text("\n".join(lines) + "\n")
    before = path.read_bytes()
    for command, argv in COMMANDS.items():
        out = tmp_path / command
        out.mkdir()
        status = main(argv(str(path), out) + ["--no-cache"])
        err = capsys.readouterr().err
        assert status == 2, (command, err)
        assert err.startswith("mhw: error: ") and err.count("\n") == 1, err
        assert "NaN or infinite coordinates" in err and "vertex 3" in err, err
        assert "libigl" not in err and "complete" not in err, err
        assert not any(out.iterdir()), f"{command} left {list(out.iterdir())}"
    assert path.read_bytes() == before
    off = mhw.save_mesh(tmp_path / "bad.off", sphere)  # the same vertex in an OFF: the same message
    text = off.read_text().splitlines()
    assert text[0] == "OFF" and len(text[1].split()) == 3  # the header, then one vertex a line
    text[2 + 3] = f"{value} 0 1"
    off.write_text("\n".join(text) + "\n")
    with pytest.raises(mhw.errors.MeshError) as from_off:
        mhw.load_mesh(off)
    with pytest.raises(mhw.errors.MeshError) as from_obj:
        mhw.load_mesh(path)
    assert str(from_obj.value).replace("bad.obj", "bad.off") == str(from_off.value)


def test_clean_maps_results_back_to_the_files_vertices(tmp_path, capsys):
    """Unused vertices in front of a sphere: --clean gives results on the file's numbering."""
    sphere = mhw.shapes.icosphere(2)
    v = np.vstack([[[5.0, 5, 5], [6.0, 6, 6]], sphere.vertices])
    raw = mhw.Mesh(v, sphere.faces + 2)
    path = mhw.save_mesh(tmp_path / "raw.off", raw)
    assert main(["eigen", str(path), "-k", "5", "--no-cache"]) == 2
    assert "--clean" in capsys.readouterr().err
    assert main(["eigen", str(path), "-k", "5", "--no-cache", "--clean", "-o", str(tmp_path / "b.npz")]) == 0
    assert "removed 2 vertices" in capsys.readouterr().out
    with np.load(tmp_path / "b.npz") as z:
        vec = z["vectors"]
    reference = mhw.spectrum(sphere, 5, cache=False).vectors  # the clean sphere by itself
    assert np.isnan(vec[:2]).all()
    np.testing.assert_allclose(np.abs(vec[2:, 0]), np.abs(reference[:, 0]), atol=1e-10)
    out = tmp_path / "smooth.off"
    assert main(["filter", str(path), "-k", "60", "--no-cache", "--clean", "--smooth", "1", "-o", str(out)]) == 0
    filtered = mhw.load_mesh(out)
    assert filtered.n_vertices == raw.n_vertices
    np.testing.assert_array_equal(filtered.vertices[:2], v[:2])  # removed vertices stay put
    np.testing.assert_array_equal(filtered.faces, raw.faces)


def test_robust_never_returns_an_all_zero_spectrum(tmp_path, capsys):
    sphere = mhw.shapes.icosphere(2)
    raw = mhw.Mesh(np.vstack([np.eye(3) * 9, sphere.vertices]), sphere.faces + 3)
    with pytest.raises(mhw.errors.OperatorError, match="used by no face"):
        mhw.laplace_beltrami(raw, laplacian="robust")
    path = mhw.save_mesh(tmp_path / "raw.off", raw)
    assert main(["eigen", str(path), "-k", "4", "--no-cache", "--laplacian", "robust", "--clean"]) == 0
    out = capsys.readouterr().out
    lam = mhw.spectrum(mhw.clean_mesh(raw)[0], 4, laplacian="robust", cache=False).values
    assert np.count_nonzero(lam > 1e-8) == 3  # one component: one zero, then l = 1 (physical ≈ 2)
    assert "4 eigenpairs" in out


# -- what a newcomer met (issue 28) ---------------------------------------------------------------


def test_view_help_describes_k_t_mode_and_the_keys(capsys):
    assert main(["view", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    for words in ("-k K how many eigenpairs", "-t T the scale t > 0 shown first", "what is shown first",
                  "--accuracy", "--up", "--front", "u and f"):
        assert words in out, words
    for command in (*TASKS, "view"):
        assert main([command, "--help"]) == 0
        assert "eigenbasis" not in capsys.readouterr().out, command


@pytest.mark.parametrize("command", ["eigen", "cwt", "features", "view"])
def test_more_pairs_than_vertices_is_refused_in_k_words(command, tmp_path, capsys):
    src = mhw.save_mesh(tmp_path / "s.ply", mhw.shapes.icosphere(2))  # 162 vertices
    extra = {"cwt": ["--scales", "10"], "view": ["--screenshot", str(tmp_path / "v.png")]}.get(command, [])
    assert main([command, str(src), "-k", "99999", *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mhw: error: -k 99999:") and "162 vertices" in err[0], err
    assert not (tmp_path / "v.png").exists()


def test_accuracy_is_the_one_knob_of_the_transforms(tmp_path):
    src = mhw.save_mesh(tmp_path / "s.ply", mhw.shapes.icosphere(3))
    bounds = {}
    for acc in ("1e-1", "1e-6"):
        out = tmp_path / f"cwt{acc}.npz"
        assert main(["cwt", str(src), "-k", "30", "--scales", "2,20", "--accuracy", acc, "-o", str(out)]) == 0
        with np.load(out) as z:
            bounds[acc] = (z["bound"], np.linalg.norm(z["coefficients"], axis=1))
    tight, loose = bounds["1e-6"][0], bounds["1e-1"][0]
    assert np.all(tight <= loose) and np.any(tight < 0.1 * loose)
    assert main(["dwt", str(src), "--accuracy", "0"]) == 2


def test_view_with_clean_logs_the_files_vertex_numbers(tmp_path):
    """Two unused vertices in front of a sphere: the viewer's centre c (of the cleaned mesh) is the
    file's vertex c + 2."""
    sphere = mhw.shapes.icosphere(2)
    raw = mhw.Mesh(np.vstack([[[5.0, 5, 5], [6.0, 6, 6]], sphere.vertices]), sphere.faces + 2)
    path = mhw.save_mesh(tmp_path / "raw.off", raw)
    r = subprocess.run([sys.executable, "-m", "mhw", "-v", "view", str(path), "--clean", "-k", "30",
                        "--screenshot", str(tmp_path / "v.png")], capture_output=True, text=True,
                       env={**os.environ, "MHW_PROGRESS": "0"})
    assert r.returncode == 0, r.stderr
    states = [line for line in r.stderr.splitlines() if "viewer: kernel=" in line]
    from mhw.ui import camera

    direction, up = camera.default_view(sphere)  # the cleaned mesh is the sphere, numbered from 0
    centre = camera.default_centre(sphere, direction, up)
    assert states == [f"INFO mhw.ui.viewer: viewer: kernel=mexican_hat mode=kernel center={centre + 2} t=20"], \
        r.stderr
    assert "required_k" not in r.stderr and "Warning" not in r.stderr


def test_front_minus_y_works_on_every_command_that_renders(tmp_path, capsys):
    src = mhw.save_mesh(tmp_path / "s.ply", mhw.shapes.icosphere(3))
    for command, extra in (("view", ["-k", "30"]), ("features", ["-k", "60"])):
        shots = {}
        for front in ("-y", "+x"):
            png = tmp_path / f"{command}{front}.png"
            assert main([command, str(src), "--front", front, "--up", "z", "--screenshot", str(png), *extra]) == 0
            shots[front] = png.read_bytes()
        assert shots["-y"] != shots["+x"]
    assert main(["demo", "--subdivisions", "2", "--no-cache", "--front", "-y", "--screenshot",
                 str(tmp_path / "demo.png")]) == 0
    assert main(["view", str(src), "--up", "y", "--front", "-y", "--screenshot", str(tmp_path / "x.png")]) == 2
    assert "--front -y is along --up y" in capsys.readouterr().err
