"""The registry of tasks (mhw.apps.tasks): each task declared once, and the command line, the batch and
the eigen-solver routes made from it."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as la

import mhw
from mhw.apps.tasks import PARAMS, TASKS, on_file
from mhw.spectral.eigen import SOLVER_NAMES, SOLVERS
from mhw.ui.cli import build_parser, main


def _subcommands() -> dict:
    return next(a for a in build_parser()._actions if a.dest == "command").choices


def test_every_task_is_a_command_with_the_flags_of_its_parameters():
    commands = _subcommands()
    for name, task in TASKS.items():
        assert name in commands, name
        options = {o for action in commands[name]._actions for o in action.option_strings}
        for p in task.params:
            flag = {"float32": "--float32", "cache": "--no-cache"}.get(PARAMS[p].cli, PARAMS[p].option)
            assert flag in options, (name, p)
    batch = commands["batch"]
    assert set(next(a for a in batch._actions if a.dest == "task").choices) == set(TASKS) == set(mhw.batch.TASKS)


def test_the_signatures_command_writes_the_hks_and_mhw_signature_of_the_library(tmp_path):
    mesh = mhw.shapes.icosphere(3)
    path = mhw.save_mesh(tmp_path / "sphere.obj", mesh)
    out = tmp_path / "sig.npz"
    assert main(["signatures", str(path), "--scales", "2,8", "-k", "60", "--no-cache", "-o", str(out)]) == 0
    basis = mhw.spectrum(mhw.load_mesh(path), 60, cache=False)
    with np.load(out) as z:
        assert int(z["k"]) == 60
        np.testing.assert_allclose(z["hks"], mhw.heat_kernel_signature(basis, [2.0, 8.0]).values, rtol=1e-8)
        np.testing.assert_allclose(z["mhw"], mhw.mhw_signature(basis, [2.0, 8.0]).values, rtol=1e-8, atol=1e-14)
        assert z["hks_bound"].shape == z["hks"].shape and (z["hks_bound"] >= 0).all()


def test_an_output_suffix_the_task_cannot_write_is_refused_before_any_work(tmp_path, capsys):
    path = mhw.save_mesh(tmp_path / "sphere.obj", mhw.shapes.icosphere(2))
    assert main(["cwt", str(path), "--scales", "10", "--no-cache", "-o", str(tmp_path / "c.stl")]) == 2
    captured = capsys.readouterr()
    assert "-o/--out" in captured.err and "c.stl" in captured.err and ".npz" in captured.err, captured.err
    assert all(s in captured.err for s in (".vtp", ".vtu", ".ply")), captured.err  # the field files it writes
    assert captured.out == "" and sorted(p.name for p in tmp_path.iterdir()) == ["sphere.obj"]


def test_on_file_gives_nan_rows_file_numbers_and_the_file_vertex_list():
    """Against the renumbering written out by hand: vertex 2 of the file unused, so removed."""
    sphere = mhw.shapes.icosphere(1)
    v = np.insert(sphere.vertices, 2, [9.0, 9.0, 9.0], axis=0)
    faces = np.where(sphere.faces >= 2, sphere.faces + 1, sphere.faces)
    raw = mhw.Mesh(v, faces)
    clean, index_map = mhw.clean_mesh(raw)
    assert list(index_map[:3]) == [0, 1, 3]
    n = clean.n_vertices
    values = np.arange(2 * n * 3, dtype=float).reshape(2, n, 3)
    arrays = {"coefficients": values, "residual": values[0], "scales": np.ones(2)}
    got = on_file(TASKS["cwt"], arrays, raw, index_map)
    assert np.isnan(got["coefficients"][:, 2]).all() and np.isnan(got["residual"][2]).all()
    np.testing.assert_array_equal(got["coefficients"][:, [0, 1, 3]], values[:, :3])
    feats = on_file(TASKS["features"], {"vertex": np.array([0, 2, 5])}, raw, index_map)
    np.testing.assert_array_equal(feats["vertex"], [0, 3, 6])
    moved = clean.vertices + 1.0
    shape = on_file(TASKS["filter"], {"vertices": moved, "faces": clean.faces}, raw, index_map)
    np.testing.assert_array_equal(shape["vertices"][2], [9.0, 9.0, 9.0])  # left where it was
    np.testing.assert_array_equal(shape["vertices"][[0, 1, 3]], moved[:3])
    np.testing.assert_array_equal(shape["faces"], faces)


@pytest.mark.parametrize("solver", list(SOLVERS))
def test_every_eigen_solver_route_is_selectable_from_the_pipelines_and_the_cli(solver, tmp_path):
    mesh = mhw.shapes.icosphere(3)  # 642 vertices
    op = mhw.laplace_beltrami(mesh)
    w = la.eigh(op.stiffness.toarray(), np.diag(op.mass), eigvals_only=True, subset_by_index=[0, 19])
    dec = mhw.decompose(mesh, [10.0], k=20, solver=solver, method="spectral", cache=False)
    dec.spectrum.compute()
    assert dec.spectrum.meta["solver"] in (solver, "arpack")  # slicing falls back to ARPACK when unproven
    np.testing.assert_allclose(dec.spectrum.values, w, rtol=1e-8, atol=1e-12)
    path = mhw.save_mesh(tmp_path / "sphere.obj", mesh)
    out = tmp_path / "e.npz"
    assert main(["eigen", str(path), "-k", "20", "--solver", solver, "--no-cache", "-o", str(out)]) == 0
    with np.load(out) as z:
        assert str(z["solver"]) in (solver, "arpack")
        np.testing.assert_allclose(z["values"], w, rtol=1e-8, atol=1e-12)
    assert ("auto", *SOLVERS) == SOLVER_NAMES


def test_an_unknown_solver_or_method_is_refused_in_its_own_words():
    mesh = mhw.shapes.icosphere(2)
    with pytest.raises(mhw.InputError, match="unknown solver 'magic'"):
        mhw.decompose(mesh, [10.0], solver="magic", cache=False)
    with pytest.raises(mhw.InputError, match="unknown method 'magic'"):
        mhw.keypoints(mesh, method="magic", cache=False)


def test_a_choice_given_as_an_equal_object_is_checked_into_its_plain_text():
    # np.dtype("float32") == "float32": accepted, and kept as the text the batch records as JSON
    import json

    values = TASKS["eigen"].values({"dtype": np.dtype("float32"), "laplacian": np.str_("cotan")})
    assert type(values["dtype"]) is str and values["dtype"] == "float32"
    assert type(values["laplacian"]) is str and values["laplacian"] == "cotan"
    assert json.loads(json.dumps(values["dtype"])) == "float32"
