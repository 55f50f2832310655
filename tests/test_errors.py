"""One vocabulary of remedies: each spelled once per surface, no hand-written Python in a message."""

import ast
import os
import pickle
import re
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import mesh_path

import mhw
from mhw import errors
from mhw.errors import REMEDIES, remedy, render

PACKAGE = Path(mhw.__file__).resolve().parent
#: What a remedy spelled in Python looks like: a call of mhw, a keyword argument with a value.
PYTHON_LOOKING = re.compile(r"mhw\.[a-z_.]+\(|\b\w+=['\"]|solver=|mhw\.(wavelets\.)?required_k|\bk=\.\.\."
                            r"|\bdtype=")


def _message_strings(path: Path):
    """Every string constant of a module but its docstrings, with its line."""
    tree = ast.parse(path.read_text())
    docs = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body
                and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)):
            docs.add(id(body[0].value))
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            yield node.lineno, node.value


def test_no_message_in_mhw_spells_a_remedy_in_python_by_hand():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "errors.py":  # the table itself
            continue
        found += [f"{path.name}:{line}: {text!r}" for line, text in _message_strings(path)
                  if PYTHON_LOOKING.search(text)]
    assert found == [], "use mhw.errors.remedy(...) for these:\n" + "\n".join(found)


def test_the_check_finds_what_it_is_meant_to_find():
    for text in ("use mhw.clean_mesh(mesh)", "or laplacian='robust'", "use solver='auto'", "pass k=...",
                 "mhw.wavelets.required_k gives K", "dtype='float32'"):
        assert PYTHON_LOOKING.search(text), text
    for text in ("use --clean", "--laplacian robust", "-k N", "K=300 eigenpairs", "t=10"):
        assert not PYTHON_LOOKING.search(text), text


def test_every_remedy_has_a_spelling_per_surface_and_the_cli_one_has_no_python():
    for name, r in REMEDIES.items():
        python, cli = render(remedy(name), "python"), render(remedy(name), "cli")
        assert python == r.python_bare or python == r.python
        if r.cli is not None:
            assert not PYTHON_LOOKING.search(cli), (name, cli)
            assert "mhw." not in cli.replace("mhw cwt", "").replace("mhw batch", "").replace("mhw info", ""), cli


@pytest.mark.parametrize("name, python, cli", [
    ("clean", "mhw.clean_mesh(mesh)", "--clean"),
    ("robust", "laplacian='robust'", "--laplacian robust"),
    ("float32", "dtype='float32'", "--float32"),
])
def test_the_named_pairs(name, python, cli):
    assert render(remedy(name)) == python and render(remedy(name), "cli") == cli


def test_values_are_spelled_per_surface():
    text = f"ask for {remedy('fewer_pairs', 500)} or pass {remedy('k', 40)}; else {remedy('k')}"
    assert render(text) == "ask for fewer pairs (k=500 fits) or pass k=40; else k=..."
    assert render(text, "cli") == "ask for fewer pairs (-k 500 fits) or pass -k 40; else -k N"


def test_an_exception_renders_python_by_default_and_flags_for_the_cli_also_after_pickling():
    exc = mhw.errors.OperatorError(f"degenerate faces; use {remedy('clean')} or {remedy('robust')}")
    assert str(exc) == "degenerate faces; use mhw.clean_mesh(mesh) or laplacian='robust'"
    assert render(exc, "cli") == "degenerate faces; use --clean or --laplacian robust"
    back = pickle.loads(pickle.dumps(exc))  # what a batch worker sends back
    assert render(back, "cli") == "degenerate faces; use --clean or --laplacian robust"
    with errors.surface("cli"):
        assert str(exc) == "degenerate faces; use --clean or --laplacian robust"
        assert f"{exc}" == str(exc)
    assert render(ValueError("plain"), "cli") == "plain"
    with pytest.raises(ValueError, match="surface"):
        render(exc, "shell")
    with pytest.raises(KeyError, match="REMEDIES"):
        remedy("no_such_remedy")


def test_a_warning_renders_for_its_surface():
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        errors.warn(f"try {remedy('clean')}", mhw.errors.MeshWarning)
        errors.warn(f"try {remedy('clean')}", DeprecationWarning)  # not mhw's: rendered at once
    assert str(seen[0].message) == "try mhw.clean_mesh(mesh)"
    assert render(seen[0].message, "cli") == "try --clean"
    assert str(seen[1].message) == "try mhw.clean_mesh(mesh)"


def test_a_diagnosis_speaks_the_language_of_its_surface():
    m = mhw.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]], [[0, 1, 2], [0, 0, 1]])
    d = mhw.diagnose(m)
    assert any("clean_mesh" in p for p in d.problems)  # the API's strings are Python
    assert "mhw.clean_mesh(mesh)" in str(d)
    with errors.surface("cli"):
        text = str(d)
    assert "--clean" in text and not PYTHON_LOOKING.search(text)


# -- the command line, as a user meets it --------------------------------------------------------

def _mhw(*args, env=None, cwd=None):
    full = {**os.environ, "MHW_PROGRESS": "0", **(env or {})}
    from launcher import mhw_command

    return subprocess.run([*mhw_command(), *map(str, args)], capture_output=True, text=True,
                          env=full, cwd=cwd, timeout=300)


def _assert_speaks_flags(r, *flags):
    text = r.stdout + r.stderr
    assert "Traceback" not in text
    assert not PYTHON_LOOKING.search(text), text
    for python in ("mhw.clean_mesh", "mhw.wavelets.required_k", "mhw.analyze"):
        assert python not in text, text
    for flag in flags:
        assert flag in text, (flag, text)


@pytest.fixture(scope="module")
def degenerate(tmp_path_factory):
    """cow.obj with two degenerate faces (a repeated vertex each)."""
    cow = mhw.load_mesh(mesh_path("cow.obj"))
    path = tmp_path_factory.mktemp("bad") / "degenerate.obj"
    mhw.save_mesh(path, mhw.Mesh(cow.vertices, np.vstack([cow.faces, [[0, 0, 1], [2, 2, 3]]])))
    return path


@pytest.fixture(scope="module")
def unreferenced(tmp_path_factory):
    """cow.obj with three vertices no face uses."""
    cow = mhw.load_mesh(mesh_path("cow.obj"))
    path = tmp_path_factory.mktemp("bad") / "unreferenced.obj"
    mhw.save_mesh(path, mhw.Mesh(np.vstack([cow.vertices, np.eye(3) * 9]), cow.faces))
    return path


def test_the_cli_names_flags_for_unreferenced_vertices(unreferenced, tmp_path):
    for command in (["info"], ["dwt", "-o", tmp_path / "d.npz", "--no-cache"]):
        r = _mhw(command[0], unreferenced, *command[1:])
        assert r.returncode == (0 if command[0] == "info" else 2), r.stderr
        _assert_speaks_flags(r, "--clean")


@pytest.mark.parametrize("command", [["info"], ["eigen", "-k", "10"], ["cwt", "--scales", "10"],
                                     ["dwt"], ["features"], ["filter", "--smooth", "1"]])
def test_the_cli_names_flags_on_a_degenerate_mesh(degenerate, tmp_path, command):
    out = {"cwt": ["-o", tmp_path / "c.npz"], "dwt": ["-o", tmp_path / "d.npz"],
           "filter": ["-o", tmp_path / "f.obj"]}.get(command[0], [])
    cache = [] if command[0] == "info" else ["--no-cache"]
    r = _mhw("-v", command[0], degenerate, *command[1:], *out, *cache)  # -v: the log says no Python either
    if command[0] == "info":
        assert r.returncode == 0
    else:
        assert r.returncode == 2, r.stderr
    _assert_speaks_flags(r, "--clean", "--laplacian robust")


def test_the_budget_refusal_on_the_cli_lists_eigen_free_float32_and_k():
    r = _mhw("eigen", mesh_path("cow.obj"), "-k", "2000", "--no-cache", env={"MHW_MEMORY_LIMIT": "50MB"})
    assert r.returncode == 2
    _assert_speaks_flags(r, "--method chebyshev", "--float32", "-k ")


def test_too_many_pairs_for_a_dense_solve_names_k_not_a_solver_argument(tmp_path):
    # k above n is lowered to n, which only the dense solver serves: nefertiti's 50K would be 20 GB
    r = _mhw("eigen", mesh_path("nefertiti.obj"), "-k", "100000", "--no-cache",
             env={"MHW_MEMORY_LIMIT": "1T"})
    assert r.returncode == 2, r.stderr
    _assert_speaks_flags(r, "-k")
    assert "solver" not in r.stderr


def test_the_pipelines_cap_warning_names_k_on_the_cli(monkeypatch, capsys, tmp_path):
    from mhw.ui.cli import main

    monkeypatch.setattr(mhw.apps.pipeline, "MAX_K", 20)
    status = main(["dwt", str(mesh_path("cow.obj")), "--scales", "5,20", "--method", "spectral", "--no-cache",
                           "-o", str(tmp_path / "d.npz")])
    err = capsys.readouterr().err
    assert status == 0 and "K=20" in err and "-k N" in err, err
    assert not PYTHON_LOOKING.search(err), err


def test_the_python_api_keeps_python_spellings(degenerate):
    with pytest.raises(mhw.errors.OperatorError) as info:
        mhw.spectrum(mhw.load_mesh(degenerate), 5, cache=False)
    assert "mhw.clean_mesh(mesh)" in str(info.value) and "laplacian='robust'" in str(info.value)


def test_every_python_spelling_names_a_real_function_and_argument():
    import inspect

    takes = {name: inspect.signature(f).parameters for name, f in
             (("spectrum", mhw.spectrum), ("laplace_beltrami", mhw.laplace_beltrami),
              ("apply_kernel", mhw.apply_kernel), ("batch", mhw.batch.run))}
    choices = {"laplacian": set(mhw.spectral.LAPLACIANS), "method": set(mhw.wavelets.apply.METHODS),
               "solver": {"auto", "dense", "slices", "arpack"}, "dtype": {"float32", "float64"}}
    for name, r in REMEDIES.items():
        for spelling in filter(None, (r.python, r.python_bare)):
            for function in re.findall(r"mhw\.([a-z_.]+[a-z_])", spelling):
                obj = mhw
                for part in function.split("."):
                    assert hasattr(obj, part), (name, function)
                    obj = getattr(obj, part)
            for arg, value in re.findall(r"(\w+)='([^']*)'", spelling):
                assert any(arg in params for params in takes.values()), (name, arg)
                assert arg not in choices or value in choices[arg], (name, arg, value)
            for arg in re.findall(r"\b([a-z_]+)=(?:\.\.\.|\{value\}|False|True|\d)", spelling):  # not MHW_ vars
                assert any(arg in params for params in takes.values()), (name, arg)
