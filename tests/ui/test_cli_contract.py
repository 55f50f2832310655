"""The command line as a user meets it: ``mhw`` in a process of its own (``tests/launcher.py``; the
installed console script where the pipe to it is the claim), its output contract and its argument
checks (issue 24, items 1, 2, 3, 6 and 7).

The contract: a command exits 0 with every output complete and readable, or exits 2 with one
line ``mhw: error: ...`` naming a flag or a path, and then leaves no file behind; the input's
bytes never change; an existing file changes only with ``--force`` on a run that succeeded.

A "read-only folder" is a folder the user cannot create a file in. As root (CI containers)
directory permissions are not enforced, so there it is a sysfs folder (``/sys/kernel``), which
refuses new files even to root; otherwise a folder of mode 0555.
"""

from __future__ import annotations

import csv
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from launcher import CONSOLE_SCRIPT, mhw_command

import mhw
from mhw.apps.tasks import PARAMS, TASKS, example_argv
from mhw.ui.cli.tasks import EXTRA_OUTPUTS

MHW = CONSOLE_SCRIPT  # the installed console script of this venv
TIMEOUT = 300


def run(*argv, cwd=None, cache=None) -> subprocess.CompletedProcess:
    env = dict(os.environ, MHW_PROGRESS="0")
    if cache is not None:
        env["MHW_CACHE_DIR"] = str(cache)
    return subprocess.run([*mhw_command(), *map(str, argv)], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=TIMEOUT)


def one_error_line(r: subprocess.CompletedProcess) -> str:
    """The run failed as the contract says: status 2, one line ``mhw: error: ...``, no traceback."""
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout, r.stderr
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("mhw: error: "), r.stderr
    return lines[0]


def read_only_folder(base: Path) -> Path:
    """A folder in which this user cannot create a file (see the module's docstring)."""
    folder = base / "read-only"
    folder.mkdir(exist_ok=True)
    folder.chmod(0o555)
    for candidate in (folder, Path("/sys/kernel")):
        try:
            fd, name = tempfile.mkstemp(dir=candidate)
        except OSError:
            return candidate
        os.close(fd)
        os.unlink(name)
    raise AssertionError("no folder refuses new files here (not even /sys/kernel); cannot test one")


def snapshot(*folders: Path) -> dict[str, bytes | str]:
    """Every entry of the folders: a file's bytes, a symlink's target (only the names in /sys)."""
    out = {}
    for folder in folders:
        if not folder.is_dir():
            continue
        for p in folder.iterdir():
            if folder.is_relative_to("/sys"):  # sysfs files change by themselves: names only
                out[str(p)] = "sysfs"
            elif p.is_symlink():
                out[str(p)] = "-> " + os.readlink(p)
            elif p.is_file():
                out[str(p)] = p.read_bytes()
            elif p.is_dir():
                out[str(p)] = "dir"
    return out


def is_complete(path: Path, kind: str) -> bool:
    """The output reads back as what it claims to be (a field file by VTK's XML readers or plyfile)."""
    if kind in ("npz", "csv") and path.suffix in (".vtp", ".vtu", ".ply"):
        if path.suffix == ".ply":
            from plyfile import PlyData

            return len(PlyData.read(str(path))["vertex"].properties) > 3
        from vtkmodules import vtkIOXML

        xml = vtkIOXML.vtkXMLPolyDataReader if path.suffix == ".vtp" else vtkIOXML.vtkXMLUnstructuredGridReader
        reader = xml()
        reader.SetFileName(str(path))
        reader.Update()
        return reader.GetOutput().GetFieldData().GetNumberOfArrays() > 0
    if path.suffix == ".npz":  # by its suffix: an output of CSV rows may be written as .npz too
        with np.load(path, allow_pickle=False) as z:
            return len(z.files) > 0 and all(z[f].size >= 0 for f in z.files)
    if kind == "csv":
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
        return len(rows) >= 1 and len(rows[0]) > 1
    if kind == "image":
        from PIL import Image

        with Image.open(path) as img:
            img.load()
            return img.size[0] > 10
    if kind == "mesh":
        return mhw.load_mesh(path).n_vertices > 0
    raise AssertionError(kind)


@pytest.fixture(scope="module")
def small_mesh(tmp_path_factory) -> Path:
    """A 162-vertex sphere as an OBJ: every command runs on it in about a second."""
    folder = tmp_path_factory.mktemp("mesh")
    return mhw.save_mesh(folder / "sphere.obj", mhw.shapes.icosphere(2))


@pytest.fixture(scope="module")
def shared_cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("cli-cache")


# -- the property: generated commands, values and output paths ---------------------------------

VALID = {  # values every command takes (on the 162-vertex sphere)
    "--scales": ["10,40", "20", "5,10,20"],
    "-k": ["12", "30"],
    "--order": ["1", "2"],
    "--threshold": ["mean", "0.01"],
    "--top": ["3"],
    "--smooth": ["1", "0.5"],
    "--enhance": ["1"],
    "--exaggerate": ["0:2"],
    "--gains": [],  # their number depends on --scales: among the hostile values only
}
HOSTILE = {  # what a user might also type after each flag: negative, zero, NaN, empty, words, wrong counts
    "--scales": ["-10,40", "0,10", "nan", "", "abc", "10,,40", "inf"],
    "-k": ["0", "-3", "x", "1.5"],
    "--order": ["0", "-1", "nan"],
    "--threshold": ["abc", "nan", "-1"],
    "--top": ["0", "-1", "two"],
    "--smooth": ["-1", "0", "nan", "big"],
    "--enhance": ["-2", "inf"],
    "--exaggerate": ["1:3", "9:2", "-1:2", "a:b", "1:nan"],
    "--gains": ["2,1,1,1", "a,b", "", "1,1", "1,nan,1,1"],
}
FILTERS = ["--smooth", "--enhance", "--exaggerate", "--gains"]
#: The flags of each task that take a value (from the tasks' declaration, mhw.apps.tasks.TASKS).
COMMAND_FLAGS = {name: [PARAMS[p].option for p in task.params if PARAMS[p].option in VALID]
                 for name, task in TASKS.items()}
#: Each task's outputs: flag, kind of file, the suffixes it writes, the default first (the declaration's,
#: and the command line's screenshot).
OUTPUT_FLAGS = {name: [(o.flags[0], o.kind, tuple(o.writers))
                       for o in task.outputs + EXTRA_OUTPUTS.get(name, ())] for name, task in TASKS.items()}


def task_extra(command: str) -> list[str]:
    """The flags a small run of the task needs (its declared example; eigen with few pairs)."""
    extra = example_argv(TASKS[command]) if command in TASKS else []
    return extra + {"eigen": ["-k", "5"], "view": ["-k", "20"]}.get(command, [])
GOOD_PATHS = ["fresh", "existing", "absent"]
BAD_PATHS = ["input", "symlink", "hardlink", "missing-folder", "read-only-folder"]


@st.composite
def invocations(draw):
    """A command, its flags and values, its output paths: all valid in about half the draws."""
    command = draw(st.sampled_from(sorted(COMMAND_FLAGS)))
    hostile = draw(st.booleans())
    flags = draw(st.lists(st.sampled_from(COMMAND_FLAGS[command]), unique=True, max_size=3))
    if command == "eigen" and "-k" not in flags:
        flags.append("-k")  # eigen's default K (100) is slow for a property test
    if command == "filter" and not hostile:  # exactly one filter
        flags = [f for f in flags if f not in FILTERS] + [draw(st.sampled_from(FILTERS[:3]))]
    args = []
    for flag in flags:
        choices = VALID[flag] + (HOSTILE[flag] if hostile else [])
        value = draw(st.sampled_from(choices))
        if value.startswith("-") and draw(st.booleans()):
            args += [f"{flag}={value}"]  # --scales=-10,40, and below --scales -10,40 as README writes
        else:
            args += [flag, value]
    outputs = []
    for flag, kind, suffixes in OUTPUT_FLAGS[command]:
        suffix = draw(st.sampled_from(suffixes))
        where = draw(st.sampled_from(GOOD_PATHS + (BAD_PATHS if hostile else [])))
        if flag == "--screenshot" and where != "absent" and draw(st.booleans()):
            where = "absent"  # a screenshot costs seconds: fewer of them
        outputs.append((flag, kind, suffix, where))
    force = draw(st.booleans())
    return command, args, outputs, force


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                 HealthCheck.too_slow])
@given(invocations())
def test_every_run_completes_all_outputs_or_fails_in_one_line_leaving_nothing(small_mesh, shared_cache,
                                                                               invocation):
    command, args, outputs, force = invocation
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        mesh = work / "in.obj"
        shutil.copyfile(small_mesh, mesh)
        before_input = mesh.read_bytes()
        ro = read_only_folder(work)
        argv, wanted = [command, mesh], []
        for i, (flag, kind, suffix, where) in enumerate(outputs):
            if where == "absent":
                continue
            name = f"out{i}{suffix}"
            if where == "input":
                path = mesh
            elif where == "symlink":
                path = work / name
                path.symlink_to(mesh.name)
            elif where == "hardlink":
                path = work / name
                os.link(mesh, path)
            elif where == "existing":
                path = work / name
                path.write_bytes(b"keep me\n")
            elif where == "missing-folder":
                path = work / "no-such-folder" / name
            elif where == "read-only-folder":
                path = ro / name
            else:
                path = work / name
            argv += [flag, path]
            wanted.append((flag, kind, path, where))
        if command == "filter" and not wanted:
            argv += ["-o", work / "filtered.obj"]
            wanted.append(("-o", "mesh", work / "filtered.obj", "fresh"))
        argv += args + (["--force"] if force else [])
        folders = (work, ro)
        before = snapshot(*folders)
        r = run(*argv, cwd=work, cache=shared_cache)
        after = snapshot(*folders)
        event(f"{command} exit {r.returncode}")

        assert "Traceback" not in r.stderr, r.stderr
        assert mesh.read_bytes() == before_input, "the input file changed"
        assert r.returncode in (0, 2), (argv, r.returncode, r.stderr)
        if r.returncode == 0:
            written = set()
            for _flag, kind, path, where in wanted:
                assert where in ("fresh", "existing"), (argv, where, "should have been refused")
                assert where != "existing" or force, (argv, "replaced an existing file without --force")
                assert is_complete(path, kind), (argv, path)
                written.add(str(path))
            for o in TASKS[command].outputs:  # the default output name, in the cwd
                if o.default and not any(f in o.flags for f, *_ in wanted):
                    written.add(str(work / o.default))
            assert set(after) - set(before) <= written, (argv, set(after) - set(before))
            for name, content in before.items():
                assert name in written or after.get(name) == content, (argv, name, "changed")
        else:
            line = one_error_line(r)
            flags_named = re.search(r"(^|\s)-{1,2}[a-z]", line.removeprefix("mhw: error: "))
            paths_named = any(str(p) in line for *_, p, _ in wanted) or str(mesh) in line
            assert flags_named or paths_named, line
            assert after == before, (argv, line, "files changed or were left behind")
            assert not [p for p in work.rglob("*") if ".tmp" in p.name], "a temporary file was left"
            assert ".tmp" not in line, line


# -- item 1: the input is never written over -----------------------------------------------------

@pytest.mark.parametrize("command", sorted(COMMAND_FLAGS))
@pytest.mark.parametrize("how", ["itself", "symlink", "hardlink", "other spelling"])
def test_the_input_is_never_an_output_even_with_force(command, how, small_mesh, shared_cache, tmp_path):
    mesh = tmp_path / "in.obj"
    shutil.copyfile(small_mesh, mesh)
    before = mesh.read_bytes()
    target = {"itself": mesh, "other spelling": tmp_path / "." / ".." / tmp_path.name / "in.obj"}.get(how)
    if how == "symlink":
        target = tmp_path / "link.obj"
        target.symlink_to(mesh)
    elif how == "hardlink":
        target = tmp_path / "hard.obj"
        os.link(mesh, target)
    flag = OUTPUT_FLAGS[command][0][0]
    extra = task_extra(command)
    for force in ([], ["--force"]):
        r = run(command, mesh, flag, target, *extra, *force, cwd=tmp_path, cache=shared_cache)
        line = one_error_line(r)
        assert "is the input file" in line and str(target) in line, line
        assert mesh.read_bytes() == before
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
            ["in.obj"] + ([target.name] if how in ("symlink", "hardlink") else []))


# -- item 2: an existing output is kept unless --force -------------------------------------------

@pytest.mark.parametrize("command, flag, name, kind", [
    *((command, flag, f"old{suffixes[0]}", kind) for command, outputs in OUTPUT_FLAGS.items()
      for flag, kind, suffixes in outputs),
    ("view", "--screenshot", "old.png", "image"),
])
def test_an_existing_output_is_replaced_only_with_force(command, flag, name, kind, small_mesh, shared_cache,
                                                        tmp_path):
    old = tmp_path / name
    old.write_bytes(b"keep\n")
    extra = task_extra(command)
    r = run(command, small_mesh, flag, old, *extra, cwd=tmp_path, cache=shared_cache)
    line = one_error_line(r)
    assert f"{old} exists" in line and "--force" in line, line
    assert old.read_bytes() == b"keep\n"
    assert [p.name for p in tmp_path.iterdir()] == [name]
    r = run(command, small_mesh, flag, old, *extra, "--force", cwd=tmp_path, cache=shared_cache)
    assert r.returncode == 0, r.stderr
    assert is_complete(old, kind)
    assert [p.name for p in tmp_path.iterdir()] == [name]


def test_filter_has_no_overwrite_flag_any_more(small_mesh, tmp_path):
    from mhw.ui.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command").choices["filter"]
    options = {o for action in sub._actions for o in action.option_strings}
    assert "--overwrite" not in options and "--force" in options  # --force is the one way to replace
    r = run("filter", small_mesh, "--smooth", "1", "-o", tmp_path / "x.obj", "--overwrite", cwd=tmp_path)
    line = one_error_line(r)
    assert "unrecognized arguments: --overwrite" in line and "(see mhw filter --help)" in line, line
    assert not (tmp_path / "x.obj").exists()


# -- item 3: all outputs or none, and the user's names in every message --------------------------

def test_a_bad_second_output_is_refused_before_any_work(small_mesh, shared_cache, tmp_path):
    r = run("features", small_mesh, "--out", "f.csv", "--screenshot", "s.txt", cwd=tmp_path, cache=shared_cache)
    line = one_error_line(r)
    assert "--screenshot s.txt" in line and ".png" in line, line
    assert r.stdout == "", "it worked before refusing"
    assert list(tmp_path.iterdir()) == []


def test_a_missing_folder_is_named_before_any_work(small_mesh, shared_cache, tmp_path):
    r = run("dwt", small_mesh, "-o", "/nonexistent/d.npz", cwd=tmp_path, cache=shared_cache)
    line = one_error_line(r)
    assert "/nonexistent/d.npz" in line and "does not exist" in line and ".tmp" not in line, line
    assert r.stdout == ""


def test_an_unwritable_folder_is_named_before_any_work(small_mesh, shared_cache, tmp_path):
    folder = read_only_folder(tmp_path)
    r = run("cwt", small_mesh, "--scales", "10", "-o", folder / "c.npz", cwd=tmp_path, cache=shared_cache)
    line = one_error_line(r)
    assert str(folder / "c.npz") in line and "cannot create a file" in line and ".tmp" not in line, line
    assert r.stdout == ""


def test_two_outputs_on_one_file_are_refused(small_mesh, shared_cache, tmp_path):
    r = run("features", small_mesh, "--out", "x.png", "--screenshot", "./x.png", cwd=tmp_path, cache=shared_cache)
    assert "also the output of -o/--out" in one_error_line(r)
    assert list(tmp_path.iterdir()) == []


def test_a_folder_as_an_output_is_refused(small_mesh, shared_cache, tmp_path):
    (tmp_path / "d.npz").mkdir()
    r = run("dwt", small_mesh, "-o", "d.npz", "--force", cwd=tmp_path, cache=shared_cache)
    assert "is a folder" in one_error_line(r)


def test_a_writer_failing_late_leaves_no_output_and_names_the_users_path(small_mesh, tmp_path, capsys,
                                                                         monkeypatch):
    """The screenshot fails after the CSV was written: neither is left, the message names s.png."""
    from mhw import plot
    from mhw.ui.cli import main

    def broken(plotter, path, **kw):
        Path(path).write_bytes(b"half")
        raise OSError(f"disk full while writing {path}")

    monkeypatch.setattr(plot, "screenshot", broken)
    monkeypatch.chdir(tmp_path)
    shutil.copyfile(small_mesh, tmp_path / "in.obj")
    assert main(["features", "in.obj", "--out", "f.csv", "--screenshot", "s.png", "--no-cache"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mhw: error: disk full while writing s.png"), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.obj"]


def test_outputs_commit_puts_back_what_it_replaced_when_a_rename_fails(tmp_path, monkeypatch):
    from mhw._files import Outputs

    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    outs = Outputs([], force=True)
    outs.add(a, "--first")
    outs.add(b, "--second")
    outs.temporary(a).write_text("new a")
    outs.temporary(b).write_text("new b")
    real = os.replace

    def fail_on_b(src, dst):
        if Path(dst) == b:
            raise OSError("no space left")
        real(src, dst)

    monkeypatch.setattr(os, "replace", fail_on_b)
    with pytest.raises(OSError, match="no space left"):
        outs.commit()
    monkeypatch.setattr(os, "replace", real)
    assert a.read_text() == "old a"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


# -- items 6 and 7: each value checked in its flag's words, before any work ----------------------

@pytest.mark.parametrize("argv, flag, words", [
    (["filter", "{mesh}", "--smooth", "nan", "-o", "o.obj"], "--smooth", "finite"),
    (["filter", "{mesh}", "--smooth=-1", "-o", "o.obj"], "--smooth", "> 0"),
    (["filter", "{mesh}", "--smooth", "-1", "-o", "o.obj"], "--smooth", "> 0"),
    (["filter", "{mesh}", "--gains", "a,b", "-o", "o.obj"], "--gains", "'a' is not a finite number"),
    (["filter", "{mesh}", "--gains", "1,1", "-o", "o.obj"], "--gains", "4 bands"),
    (["filter", "{mesh}", "--exaggerate", "7:2", "-o", "o.obj"], "--exaggerate", "0 (finest) to 3"),
    (["filter", "{mesh}", "--exaggerate", "x", "-o", "o.obj"], "--exaggerate", "BAND:FACTOR"),
    (["filter", "{mesh}", "--smooth", "1", "--enhance", "1", "-o", "o.obj"], "--enhance", "not allowed"),
    (["filter", "{mesh}", "-o", "o.obj"], "--smooth", "needs exactly one filter"),
    (["cwt", "{mesh}", "--scales=-10,40"], "--scales", "-10 is not positive"),
    (["cwt", "{mesh}", "--scales", "-10,40"], "--scales", "-10 is not positive"),
    (["dwt", "{mesh}", "--scales", "-10,40"], "--scales", "-10 is not positive"),
    (["dwt", "{mesh}", "--scales", ""], "--scales", "comma-separated finite positive"),
    (["features", "{mesh}", "--scales", "10,,40"], "--scales", "an empty value"),
    (["features", "{mesh}", "--threshold", "abc"], "--threshold", "'mean'"),
    (["features", "{mesh}", "--top", "-1"], "--top", "positive integer"),
    (["features", "{mesh}", "--top", "0"], "--top", "positive integer"),
    (["eigen", "{mesh}", "-k", "-5"], "-k", "positive integer"),
    (["eigen", "{mesh}", "-k", "0"], "-k", "positive integer"),
    (["cwt", "{mesh}", "--scales", "10", "--order", "-1"], "--order", "> 0"),
    (["view", "{mesh}", "-t", "0", "--screenshot", "v.png"], "-t", "> 0"),
    (["view", "{mesh}", "--up", "w", "--screenshot", "v.png"], "--up", "x, y or z"),
    (["view", "{mesh}", "--up", "y", "--front", "-y", "--screenshot", "v.png"], "--front", "along --up"),
    (["demo", "--subdivisions", "1"], "--subdivisions", ">= 2"),
    (["demo", "--subdivisions", "99"], "--subdivisions", "<= 7"),  # was an icosphere of 10*4^99 vertices
    (["dwt", "{mesh}", "--laplacian", "polyline"], "--laplacian", "--laplacian polyline needs a mesh of edges"),
    (["batch", "features", "{mesh}", "-o", "b", "--workers", "0"], "--workers", "positive integer"),
    (["batch", "features", "{mesh}", "-o", "b", "--retries", "-1"], "--retries", ">= 0"),
    (["batch", "features", "{mesh}", "-o", "b", "--memory-limit", "lots"], "--memory-limit", "4GB"),
    (["batch", "features", "{mesh}", "-o", "b", "--memory-limit", "4"], "--memory-limit", "unit"),
    (["batch", "features", "{mesh}", "-o", "b", "--memory-limit", "0GB"], "--memory-limit", "> 0"),
    (["batch", "cwt", "{mesh}", "-o", "b", "--scales=-1,2"], "--scales", "-1 is not positive"),
    (["batch", "filter", "{mesh}", "-o", "b"], "--smooth", "needs exactly one filter"),
    (["batch", "features", "{mesh}", "-o", "{mesh}"], "-o/--out", "is a file, not a folder"),
    (["batch", "filter", "{mesh}", "-o", "b", "--gains", "1,1"], "--gains", "4 bands"),
    (["batch", "filter", "{mesh}", "-o", "b", "--exaggerate", "4:2"], "--exaggerate", "0 (finest) to 3"),
    (["batch", "cwt", "{mesh}", "-o", "b"], "--scales", "needs --scales"),
    (["cwt", "{mesh}"], "--scales", "needs --scales"),
])
def test_a_bad_value_is_refused_in_its_flags_words_before_any_work(argv, flag, words, small_mesh, tmp_path):
    argv = [a.replace("{mesh}", str(small_mesh)) for a in argv]
    r = run(*argv, cwd=tmp_path, cache=tmp_path / "never-made")
    line = one_error_line(r)
    assert flag in line and words in line, line
    for python in ("could not convert", "zero-size array", "expected one argument", "Errno", "need t > 0"):
        assert python not in line, line
    assert r.stdout == "", "work started before the value was checked"
    assert list(tmp_path.iterdir()) == [], "something was written (a batch folder: a cluster was started)"


def test_one_scales_message_for_every_command(small_mesh, tmp_path):
    lines = set()
    for command in ("cwt", "dwt", "features", "filter"):
        extra = ["--smooth", "1", "-o", "o.obj"] if command == "filter" else []
        r = run(command, small_mesh, "--scales", "-10,40", *extra, cwd=tmp_path, cache=tmp_path / "c")
        lines.add(one_error_line(r).split(" (see ")[0])
    assert len(lines) == 1, lines


def test_negative_values_after_a_flag_work_as_readme_writes_them(small_mesh, shared_cache, tmp_path):
    """`--front -y` (README's own example) and `--smooth -1` reach their checks, not argparse's."""
    r = run("view", small_mesh, "--up", "z", "--front", "-y", "-k", "20", "--screenshot", "v.png",
            cwd=tmp_path, cache=shared_cache)
    assert r.returncode == 0, r.stderr
    assert is_complete(tmp_path / "v.png", "image")
    r = run("cwt", small_mesh, "--scales", "-.5,1", cwd=tmp_path, cache=shared_cache)
    assert "--scales" in one_error_line(r)


# -- found by trying the command line as a new user (issue 24, second pass) --------------------

def test_a_folder_or_a_file_with_nan_as_input_gets_a_remedy_for_the_file(tmp_path):
    (tmp_path / "meshes").mkdir()
    r = run("dwt", "meshes", cwd=tmp_path, cache=tmp_path / "c")
    line = one_error_line(r)
    assert "meshes is a folder, not a mesh file" in line and "unsupported mesh format" not in line, line
    for text in ("v NaN 0 1\nv 0 1 0\nv 1 0 0\nf 1 2 3\n", "v 1e999 0 1\nv 0 1 0\nv 1 0 0\nf 1 2 3\n"):
        (tmp_path / "bad.obj").write_text(text)
        line = one_error_line(run("info", "bad.obj", cwd=tmp_path, cache=tmp_path / "c"))
        assert "bad.obj" in line and "NaN or infinite" in line and "in the file" in line, line
        assert "building a Mesh" not in line and "libigl" not in line, line  # no Python, no reader
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.obj", "meshes"]


def test_view_up_z_or_minus_z_alone_takes_a_front_that_is_not_along_it(small_mesh, shared_cache, tmp_path):
    """The default --front (+z) must follow --up: `--up -z` alone used to fail on a default."""
    for up in ("z", "-z"):
        r = run("view", small_mesh, "--up", up, "-k", "20", "--screenshot", f"v{up}.png",
                cwd=tmp_path, cache=shared_cache)
        assert r.returncode == 0, r.stderr
        assert is_complete(tmp_path / f"v{up}.png", "image")
    r = run("view", small_mesh, "--up", "x", "--front", "x", "--screenshot", "v.png", cwd=tmp_path,
            cache=shared_cache)
    assert "--front x is along --up x" in one_error_line(r)


def test_an_unknown_flag_points_at_the_commands_own_help(small_mesh, tmp_path):
    line = one_error_line(run("features", small_mesh, "--bogus", "3", cwd=tmp_path, cache=tmp_path / "c"))
    assert "--bogus 3" in line and "(see mhw features --help)" in line, line
    assert list(tmp_path.iterdir()) == []


def test_features_takes_dash_o_as_every_other_writer(small_mesh, shared_cache, tmp_path):
    r = run("features", small_mesh, "-o", "f.csv", cwd=tmp_path, cache=shared_cache)
    assert r.returncode == 0, r.stderr
    assert is_complete(tmp_path / "f.csv", "csv")


def test_a_folder_as_output_suggests_a_file_name_of_the_commands_kind(small_mesh, tmp_path):
    (tmp_path / "sub").mkdir()
    line = one_error_line(run("dwt", small_mesh, "-o", "sub/", cwd=tmp_path, cache=tmp_path / "c"))
    assert "e.g. sub/dwt.npz" in line, line
    line = one_error_line(run("features", small_mesh, "-o", "sub", cwd=tmp_path, cache=tmp_path / "c"))
    assert "e.g. sub/features.csv" in line, line


def test_a_too_small_memory_limit_names_the_flag_to_leave_out(small_mesh, tmp_path):
    line = one_error_line(run("batch", "features", small_mesh, "-o", "b", "--memory-limit", "1MB",
                              cwd=tmp_path, cache=tmp_path / "c"))
    assert "no --memory-limit" in line and "or none" not in line, line
    assert list(tmp_path.iterdir()) == []


def test_a_file_libigl_refuses_prints_only_the_one_error_line(tmp_path):
    """libigl printf's some reader errors to stdout ("readOFF() first line should be OFF"): not shown."""
    (tmp_path / "junk.off").write_text("garbage\n")
    r = run("info", "junk.off", cwd=tmp_path, cache=tmp_path / "c")
    assert "junk.off" in one_error_line(r)
    assert r.stdout == "", r.stdout


def test_a_closed_pipe_ends_the_command_quietly(small_mesh, tmp_path):
    """`mhw info FILE | head -1`: the reader has what it wanted; no 'error: [Errno 32] Broken pipe'."""
    env = dict(os.environ, MHW_PROGRESS="0", MHW_CACHE_DIR=str(tmp_path / "c"))
    p = subprocess.Popen([str(MHW), "info", str(small_mesh)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         env=env, cwd=tmp_path)
    p.stdout.close()  # like `| true`: nobody reads
    err = p.stderr.read().decode()
    p.wait(timeout=TIMEOUT)
    assert "error" not in err and "Traceback" not in err and "Exception ignored" not in err, err


def test_cache_messages_speak_in_flags(small_mesh, tmp_path):
    env = dict(os.environ, MHW_PROGRESS="0")
    env.pop("MHW_CACHE_MAX", None)
    (tmp_path / "a-file").write_text("x\n")
    r = subprocess.run([*mhw_command(), "eigen", str(small_mesh), "-k", "10", "--cache-dir", "a-file"],
                       capture_output=True, text=True, cwd=tmp_path, env=env, timeout=TIMEOUT)
    assert r.returncode == 0, r.stderr
    assert "--cache-dir" in r.stderr and "--no-cache" in r.stderr, r.stderr
    for python in ("cache=False", "Errno"):
        assert python not in r.stderr, r.stderr
    cache = tmp_path / "cache"
    r = subprocess.run([*mhw_command(), "eigen", str(small_mesh), "-k", "10", "--cache-dir", cache],
                       capture_output=True, text=True, cwd=tmp_path, env=env, timeout=TIMEOUT)
    assert r.returncode == 0, r.stderr
    stored = sum(p.stat().st_size for p in cache.iterdir())
    assert stored > 1000  # more than the cap set below
    r = subprocess.run([*mhw_command(), "cache", "info", "--cache-dir", cache], capture_output=True, text=True,
                       cwd=tmp_path, env=dict(env, MHW_CACHE_MAX="1KB"), timeout=TIMEOUT)
    assert r.returncode == 0, r.stderr
    assert "over the cap" in r.stdout and "mhw cache clear" in r.stdout, r.stdout


def test_filter_clean_says_what_the_filtered_file_holds(shared_cache, tmp_path):
    """--clean on filter: the file's numbering, a removed vertex unmoved (no NaN, as its note said)."""
    sphere = mhw.shapes.icosphere(2)
    lines = ["v 5 5 5"] + [f"v {x!r} {y!r} {z!r}" for x, y, z in sphere.vertices.tolist()]
    lines += [f"f {a + 2} {b + 2} {c + 2}" for a, b, c in sphere.faces.tolist()]  # vertex 1 of the file: unused
    (tmp_path / "in.obj").write_text("\n".join(lines) + "\n")
    r = run("filter", "in.obj", "--clean", "--smooth", "1", "-o", "out.obj", cwd=tmp_path, cache=shared_cache)
    assert r.returncode == 0, r.stderr
    assert "left where it was" in r.stdout and "NaN" not in r.stdout, r.stdout
    out = mhw.load_mesh(tmp_path / "out.obj")
    assert out.n_vertices == sphere.n_vertices + 1
    np.testing.assert_array_equal(out.vertices[0], [5.0, 5.0, 5.0])
    assert np.isfinite(out.vertices).all()
