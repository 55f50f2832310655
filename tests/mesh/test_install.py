"""A newcomer's install: mhw's wheel in a fresh venv, used from a folder outside the checkout.

The wheel is built from a copy of the checkout (pip wheel, as ``pip install .`` builds it) and
installed without dependencies into a new venv; the dependencies come from this venv's
site-packages through a .pth file (a full ``pip install .`` downloads them: about 40 s), so that
only mhw itself comes from the wheel. MHW_DATA_DIR is unset and the meshes come from a local
server, as they would from the collection.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from test_data import SHARED, readme_hashes, serve

REPO = Path(__file__).resolve().parents[2]


def _quick_start() -> str:
    text = (REPO / "README.md").read_text()
    return re.search(r"```python\n(.*?)```", text[text.index("## Quick start"):], re.S).group(1)


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The python of a fresh venv holding mhw from its wheel (and this venv's packages for the rest)."""
    root = tmp_path_factory.mktemp("install")
    source = root / "checkout"
    shutil.copytree(REPO / "mhw", source / "mhw", symlinks=True, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(REPO / "data", source / "data")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, source / name)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-deps", "-w", str(root / "dist"), str(source)], check=True, timeout=300)
    (wheel,) = (root / "dist").glob("mhw-*.whl")
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    subprocess.run([*pip, "--python", str(python), "install", "--no-deps", "--no-index", str(wheel)], check=True,
                   timeout=300)
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    # appended to sys.path after the venv's own folder; the .pth files there (our editable mhw) are not run
    Path(purelib, "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return python


def _run(python: Path, code: str, cwd: Path, **env: str) -> subprocess.CompletedProcess:
    clean = {k: v for k, v in os.environ.items() if not k.startswith(("MHW_DATA", "XDG_CACHE"))}
    clean.update(PYVISTA_OFF_SCREEN="true", MHW_PROGRESS="0", **env)
    return subprocess.run([str(python), "-c", code], cwd=cwd, env=clean, capture_output=True, text=True,
                          timeout=300)


@pytest.mark.wheel
def test_the_wheel_ships_the_type_hints(installed):
    """PEP 561: users' type checkers read mhw's hints only when the installed package has py.typed."""
    site = Path(installed).parents[1] / "lib"
    assert [p.name for p in site.glob("python*/site-packages/mhw/py.typed")] == ["py.typed"]


@pytest.mark.wheel
def test_the_quick_start_runs_as_written_from_a_wheel_outside_the_checkout(installed, tmp_path, session_cache):
    home = tmp_path / "elsewhere"
    home.mkdir()
    user_cache = tmp_path / "user-cache"
    where = "import mhw, pathlib; print('mhw from', pathlib.Path(mhw.__file__).parent)\n"
    with serve(SHARED) as (url, asked):
        r = _run(installed, where + _quick_start(), home, MHW_DATA_URL=url, XDG_CACHE_HOME=str(user_cache),
                 MHW_CACHE_DIR=str(session_cache.directory))
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr, r.stderr
    site = Path(installed).parents[1] / "lib"
    assert f"mhw from {site}" in r.stdout and str(REPO) not in r.stdout, r.stdout
    assert asked == ["/rocker-arm.obj"]
    kept = user_cache / "mhw" / "meshes" / "rocker-arm.obj"
    assert hashlib.sha256(kept.read_bytes()).hexdigest() == readme_hashes()["rocker-arm"]


@pytest.mark.wheel
def test_the_wheel_ships_the_samples_and_says_clearly_when_offline(installed, tmp_path):
    code = ("import mhw, pathlib\n"
            "sizes = [mhw.data.load(n).n_vertices for n in ('box', 'sphere', 'torus', 'circle')]\n"
            "print(mhw.data.data_dir(), sizes)\n"
            "print(sorted(p.name for p in (pathlib.Path(mhw.data.__file__).parent / 'samples').iterdir()))\n"
            "mhw.data.load('spot')\n")
    with serve(tmp_path) as (url, _):
        pass  # stopped: a network that does not answer
    r = _run(installed, code, tmp_path, MHW_DATA_URL=url, XDG_CACHE_HOME=str(tmp_path / "user-cache"))
    lines = r.stdout.splitlines()
    # no folder of meshes outside a checkout; 6·21² − 12·21 + 8, 10·4⁴ + 2, 96·48 and 400 vertices
    assert lines[0] == "None [2402, 2562, 4608, 400]", r.stdout + r.stderr
    assert lines[1] == "['box.obj', 'circle400.vtp', 'sphere.obj', 'torus.obj']"
    assert r.returncode == 1
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith(f"mhw.errors.MeshIOError: could not download the mesh 'spot' from {url}spot.obj"), last
    assert "Connect to the internet and try again, or set MHW_DATA_DIR to a folder holding spot.obj" in last
    demo = subprocess.run([str(Path(installed).with_name("mhw")), "demo"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300, env={k: v for k, v in os.environ.items() if k != "MHW_DATA_DIR"})
    assert demo.returncode == 0 and "box: 8 MHW keypoints" in demo.stdout, demo.stdout + demo.stderr


# -- README's two commands: CI runs them as written; the first needs no root ---------------------


def _two_commands() -> list[str]:
    text = (REPO / "README.md").read_text()
    section = text[text.index("## Two commands"):text.index("## Quick start")]
    return [block.strip() for block in re.findall(r"```bash\n(.*?)```", section, re.S)]


def test_ci_runs_the_readme_commands_and_the_first_needs_no_system_package():
    set_up, run_tests = _two_commands()
    ci = [line.strip() for line in (REPO / ".ci" / "run").read_text().splitlines()]
    assert set_up in ci and run_tests in ci and ".venv/bin/ruff check mhw tests benchmarks tools" in ci
    assert ci.index(set_up) < ci.index(".venv/bin/ruff check mhw tests benchmarks tools") < ci.index(run_tests)
    assert ci.index(set_up) < ci.index(".venv/bin/mypy mhw") < ci.index(run_tests)  # the type checker
    assert "`.venv/bin/mypy mhw`" in " ".join((REPO / "README.md").read_text().split())
    assert not re.search(r"\b(sudo|apt-get|apt|system-packages)\b", set_up), set_up
    assert "pip install" in set_up and set_up.endswith("mhw demo")
    assert run_tests.startswith("bash tools/system-packages.sh && ") and run_tests.endswith("-m pytest -n 2")


_STUBS = {  # what the script calls, each logging its command line
    "id": 'echo "$FAKE_UID"',
    "dpkg": '[ "$2" = "$FAKE_MISSING" ] && exit 1; exit 0',
    "apt-get": 'echo "apt-get $* DEBIAN_FRONTEND=${DEBIAN_FRONTEND:-}" >> "$LOG"',
    "sudo": 'echo "sudo $*" >> "$LOG"; exec "$@"',
}


@pytest.mark.parametrize("uid, sudo, missing", [("0", False, "chromium"), ("1000", True, "xdotool"),
                                                ("1000", False, "xvfb"), ("1000", False, "")])
def test_system_packages_installs_only_what_is_missing_as_root_or_with_sudo(tmp_path, uid, sudo, missing):
    stubs = tmp_path / "bin"
    stubs.mkdir()
    for name, body in _STUBS.items():
        if name != "sudo" or sudo:
            (stubs / name).write_text(f"#!/bin/bash\n{body}\n")
            (stubs / name).chmod(0o755)
    for tool in ("bash", "env"):
        (stubs / tool).symlink_to(shutil.which(tool))
    log = tmp_path / "log"
    log.touch()
    env = {"PATH": str(stubs), "FAKE_UID": uid, "FAKE_MISSING": missing, "LOG": str(log)}
    r = subprocess.run([str(stubs / "bash"), str(REPO / "tools" / "system-packages.sh")], env=env,
                       capture_output=True, text=True, timeout=60)
    calls = log.read_text().splitlines()
    if not missing:
        assert (r.returncode, calls) == (0, []), r.stderr
    elif uid == "0" or sudo:
        assert r.returncode == 0, r.stderr
        install = f"apt-get install -y -q {missing} DEBIAN_FRONTEND=noninteractive"
        root = [] if uid == "0" else ["sudo apt-get update -q"]
        assert calls[:len(root)] == root and "apt-get update -q DEBIAN_FRONTEND=" in calls
        assert calls[-1] == install and (uid == "0") == (not any(c.startswith("sudo") for c in calls))
        if sudo:  # sudo resets the environment: the variable goes on its command line
            assert f"sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -q {missing}" in calls
    else:
        assert r.returncode == 1 and calls == []
        assert f"installing {missing} needs root, and there is no sudo here" in r.stderr, r.stderr
