"""README's examples run as written, without a warning (a user copies them first)."""

import itertools
import os
import re
import shlex
import subprocess
import warnings
from pathlib import Path

import pytest
import pyvista as pv

import mhw

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_block(heading: str) -> str:
    text = README.read_text()
    section = text[text.index(f"## {heading}"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_quick_start_runs_without_a_warning(monkeypatch, session_cache):
    code = _python_block("Quick start")
    monkeypatch.setattr(pv, "OFF_SCREEN", True)
    monkeypatch.setenv("MHW_CACHE_DIR", str(session_cache.directory))
    with warnings.catch_warnings():
        warnings.simplefilter("error", mhw.MhwWarning)
        namespace = {}
        exec(compile(code, "README Quick start", "exec"), namespace)
    assert namespace["W"].shape == (3, namespace["mesh"].n_vertices, 3)
    assert len(namespace["features"]) > 0


def test_the_results_open_elsewhere_as_written(tmp_path, monkeypatch):
    """README's "Open the results elsewhere" line, on a small mesh, read back by VTK's own reader."""
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    code = _python_block("Open the results elsewhere")
    mesh = mhw.data.load("sphere")
    namespace = {"mhw": mhw, "mesh": mesh, "spectrum": mhw.spectrum(mesh, 30, cache=False)}
    monkeypatch.chdir(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", mhw.MhwWarning)
        exec(compile(code, "README Open the results elsewhere", "exec"), namespace)
    (written,) = tmp_path.iterdir()
    reader = vtkXMLPolyDataReader()
    reader.SetFileName(str(written))
    reader.Update()
    names = {reader.GetOutput().GetPointData().GetArrayName(i)
             for i in range(reader.GetOutput().GetPointData().GetNumberOfArrays())}
    assert {f"cwt_t{t}_{a}" for t in (10, 40) for a in "xyz"} <= names


# -- README's shell examples, as a user copies them --------------------------------------------


def _shell_examples() -> list[tuple[str, list[str]]]:
    """(where, commands) of README's ```bash blocks and inline `mhw ...` spans that take a mesh.

    A command is kept when it names a shipped mesh (``data/...``) or a shared one
    (../shared/meshes); the others use the reader's own files (FILE, ~/shapes/, a cluster).
    """
    from conftest import data_dir

    shared = {p.name for p in data_dir().iterdir()}
    text = README.read_text()

    def takes_a_mesh(command: str) -> bool:
        return command.startswith("mhw ") and any(
            w.startswith("data/") or w in shared for w in shlex.split(command, comments=True))

    examples = []
    for n, block in enumerate(re.findall(r"```bash\n(.*?)```", text, re.S)):
        commands = [line.strip() for line in block.splitlines() if takes_a_mesh(line.strip())]
        if commands:
            examples.append((f"bash block {n + 1}", commands))
    for span in re.findall(r"(?<!`)`(mhw [^`]+)`(?!`)", text):
        command = " ".join(span.split())
        if takes_a_mesh(command):
            examples.append((f"inline `{command}`", [command]))
    return examples


def _runnable(command: str) -> list[str]:
    """The command's words, the mesh names turned into paths (shipped: the repository's data/)."""
    from conftest import data_dir

    words = shlex.split(command, comments=True)
    from launcher import mhw_command

    out = mhw_command()  # the console script's entry point in a process of its own
    for w in words[1:]:
        if w.startswith("data/"):
            w = str(README.parent / w)
        elif (data_dir() / w).is_file():
            w = str(data_dir() / w)
        out.append(w)
    return out


def test_readme_has_shell_examples_on_meshes():
    found = _shell_examples()
    commands = [c for _, cs in found for c in cs]
    assert len(commands) >= 8, commands  # the command-line section's block, and the inline bunny
    for sub in ("info", "eigen", "cwt", "dwt", "features", "filter", "view"):
        assert any(c.startswith(f"mhw {sub} ") for c in commands), sub


@pytest.mark.parametrize("where, commands", _shell_examples(), ids=lambda x: x if isinstance(x, str) else "")
def test_readme_shell_examples_run_as_written(where, commands, tmp_path):
    """Each block runs top to bottom in a fresh folder with a fresh cache, as a user would run it."""
    env = dict(os.environ, MHW_CACHE_DIR=str(tmp_path / "cache"), MHW_PROGRESS="0")
    work = tmp_path / "work"
    work.mkdir()
    for command in commands:
        r = subprocess.run(_runnable(command), cwd=work, env=env, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, f"{where}: `{command}` exited {r.returncode}: {r.stderr}"
        assert "Traceback" not in r.stderr and "mhw: error" not in r.stderr, (command, r.stderr)
        words = shlex.split(command, comments=True)
        for flag, name in itertools.pairwise(words):  # every output it names is there
            if flag in ("-o", "--out", "--output", "--screenshot"):
                assert (work / name).stat().st_size > 0, (command, name)
