"""mhw.spectral.budget: an eigen-solve that would not fit is refused at once, with the ways out."""

import re
import time

import numpy as np
import pytest

import mhw
from mhw.spectral import budget


def test_the_estimate_grows_with_n_k_and_the_storage():
    small = budget.estimate_eigenbasis(100_000, 300, workers=2)
    assert budget.estimate_eigenbasis(400_000, 300, workers=2).peak_bytes > 3 * small.peak_bytes
    assert budget.estimate_eigenbasis(100_000, 600, workers=2).peak_bytes > small.peak_bytes
    f32 = budget.estimate_eigenbasis(100_000, 300, workers=2, dtype=np.float32)
    assert small.peak_bytes - f32.peak_bytes >= 100_000 * 300 * 4  # the returned vectors, at least
    assert budget.estimate_eigenbasis(100_000, 300, workers=1).peak_bytes < small.peak_bytes
    # the returned vectors alone are a floor of any honest estimate
    assert small.peak_bytes > 100_000 * 300 * 8


def test_a_basis_that_does_not_fit_is_refused_before_any_work(monkeypatch):
    monkeypatch.setenv("MHW_MEMORY_LIMIT", "2G")

    def not_called(*args, **kwargs):
        raise AssertionError("the operator was built although the solve was refused")

    monkeypatch.setattr(mhw.spectral.harmonics, "laplace_beltrami", not_called)
    big = mhw.Mesh(np.zeros((3_000_000, 3)), np.array([[0, 1, 2]]))  # only n matters before the operator
    t = time.perf_counter()
    with pytest.raises(budget.MemoryBudgetError) as err:
        mhw.spectrum(big, 300, cache=False)
    assert time.perf_counter() - t < 1.0
    text = str(err.value)
    for way in ("GB", "eigen-free", "float32", "mhw batch", "MHW_MEMORY_LIMIT"):
        assert way in text
    assert isinstance(err.value, mhw.MhwError) and isinstance(err.value, MemoryError)


def test_an_operator_is_refused_on_a_cache_miss_only(monkeypatch, tmp_path):
    op = mhw.laplace_beltrami(mhw.shapes.icosphere(3))
    basis = mhw.spectrum(op, 20, cache=tmp_path)  # cached while there is memory
    monkeypatch.setenv("MHW_MEMORY_LIMIT", "1K")
    again = mhw.spectrum(op, 20, cache=tmp_path)  # a hit needs no solve: not refused
    assert np.array_equal(again.values, basis.values)
    with pytest.raises(budget.MemoryBudgetError):
        mhw.spectrum(op, 30, cache=tmp_path)


def test_a_bad_limit_is_named(monkeypatch):
    monkeypatch.setenv("MHW_MEMORY_LIMIT", "lots")
    with pytest.raises(mhw.MhwError, match="MHW_MEMORY_LIMIT"):
        budget.available_memory()


def test_pipelines_go_eigen_free_when_the_basis_would_not_fit(monkeypatch, tmp_path):
    mesh = mhw.shapes.icosphere(3)
    monkeypatch.setenv("MHW_MEMORY_LIMIT", "1K")
    source = mhw.apps.pipeline.spectrum_for(mesh, cache=tmp_path)
    assert source.k == 0
    res = mhw.keypoints(mesh, [2.0, 4.0, 8.0], cache=tmp_path)
    assert res.spectrum.k == 0


def _refusal(monkeypatch) -> budget.MemoryBudgetError:
    """2,000 pairs of 300,000 vertices with 4 GB: about 6.5 GB; 500 pairs would fit."""
    monkeypatch.setenv("MHW_MEMORY_LIMIT", "4G")
    with pytest.raises(budget.MemoryBudgetError) as err:
        mhw.spectrum(mhw.Mesh(np.zeros((300_000, 3)), np.array([[0, 1, 2]])), 2000, cache=False)
    return err.value


def test_the_refusal_names_flags_on_the_command_line_and_arguments_in_python(monkeypatch):
    from mhw.errors import render

    exc = _refusal(monkeypatch)
    cli, python = render(exc, "cli"), str(exc)
    for flag in ("--method chebyshev", "--float32", "fewer pairs (-k 500 fits)"):
        assert flag in cli, cli
    assert "dtype=" not in cli and "mhw." not in cli.replace("mhw cwt", "").replace("mhw batch", "")
    assert "dtype='float32'" in python and "mhw.spectrum(mesh, 0)" in python and "k=500" in python


def test_a_long_solve_says_so_and_logs_its_progress_where_no_bar_is_drawn(monkeypatch, capsys):
    from mhw.spectral import eigen

    monkeypatch.setenv("MHW_PROGRESS", "0")  # as in a log file or a pipe
    monkeypatch.setattr(budget, "SPEAK_SECONDS", 0.0)  # every solve is "long"
    monkeypatch.setattr(eigen, "LOG_EVERY", 0.0)
    mesh = mhw.shapes.icosphere(3)
    with budget.progress_lines():
        mhw.spectrum(mesh, 20, cache=False)
    err = capsys.readouterr().err
    assert f"mhw: computing 20 eigenpairs of {mesh.n_vertices:,} vertices: about " in err
    assert re.search(r"vertices: about \d+ s, [\d.]+ [MG]B\n", err), err
    assert "mhw: eigenbasis:" in err and "so far (estimate:" in err and "done in" in err
    mhw.spectrum(mesh, 21, cache=False)  # outside it the lines are not shown
    assert capsys.readouterr().err == ""


def test_a_short_solve_is_quiet(monkeypatch, capsys):
    monkeypatch.setenv("MHW_PROGRESS", "0")
    est = budget.estimate_eigenbasis(642, 20)
    assert not budget.speaks(est) and budget.speaks(budget.estimate_eigenbasis(500_000, 2000))
    with budget.progress_lines():
        mhw.spectrum(mhw.shapes.icosphere(3), 20, cache=False)
    assert capsys.readouterr().err == ""


def test_the_bar_of_a_long_solve_shows_at_once_and_its_clock_moves_between_updates(monkeypatch):
    from mhw.spectral import eigen

    monkeypatch.setenv("MHW_PROGRESS", "1")
    est = budget.estimate_eigenbasis(500_000, 2000)
    with eigen._progress("eigenbasis", est) as bar:
        refreshed = []
        monkeypatch.setattr(bar.bar, "refresh", lambda *a, **k: refreshed.append(1))
        time.sleep(2.5)  # no update at all: the slices of a round report together
    assert len(refreshed) >= 1 and bar.bar.delay == 0


def test_the_cli_shows_the_estimate_of_a_long_solve(monkeypatch, capsys, tmp_path):
    from conftest import mesh_path

    from mhw.ui.cli import main

    monkeypatch.setenv("MHW_PROGRESS", "0")
    monkeypatch.setattr(budget, "SPEAK_SECONDS", 0.0)
    assert main(["eigen", str(mesh_path("cow.obj")), "-k", "30", "--no-cache"]) == 0
    err = capsys.readouterr().err
    assert "mhw: computing 30 eigenpairs of 2,903 vertices: about" in err, err


def test_pipelines_go_eigen_free_when_the_scales_need_more_pairs_than_they_compute(monkeypatch, tmp_path,
                                                                                   caplog):
    import logging

    mesh = mhw.shapes.icosphere(4)
    monkeypatch.setattr(mhw.apps.pipeline, "MAX_K", 60)
    with caplog.at_level(logging.INFO, logger="mhw.progress"):
        source = mhw.apps.pipeline.spectrum_for(mesh, t_min=1.0, cache=tmp_path)
    assert source.k == 0 and source.describe() == "eigen-free"
    assert any("eigen-free route" in r.getMessage() and "more than the 60" in r.getMessage()
               for r in caplog.records)
    # asked for: K pairs are computed, whatever the scales
    assert mhw.apps.pipeline.spectrum_for(mesh, t_min=1.0, k=60, cache=tmp_path).k == 60
    # a scale the cap serves keeps the eigenbasis
    assert mhw.apps.pipeline.spectrum_for(mesh, t_min=200.0, cache=tmp_path).k > 0


def test_the_cli_says_which_route_it_took(monkeypatch, capsys, tmp_path):
    from conftest import mesh_path

    from mhw.ui.cli import main

    monkeypatch.setattr(mhw.apps.pipeline, "MAX_K", 20)
    assert main(["dwt", str(mesh_path("cow.obj")), "--scales", "5,20", "--no-cache",
                 "-o", str(tmp_path / "d.npz")]) == 0
    out = capsys.readouterr()
    assert "(eigen-free)" in out.out and "eigen-free route (no eigenbasis)" in out.err
    assert int(np.load(tmp_path / "d.npz")["k"]) == 0
