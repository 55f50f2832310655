"""Stopped is stopped (mhw._stop): SIGINT, SIGTERM and SIGHUP end the real ``mhw`` executable and every
worker of its eigen-solve, leave no temporary file and a valid cache; a SIGKILL of the main process
takes its workers along, and the next command in the folder sweeps what it left; a second signal
ends everything at once; a Python caller's KeyboardInterrupt leaves no worker behind.

The solve is nefertiti's 50K vertices at K = 600: its slices run in two forked workers
(mhw.spectral.workers.PARALLEL_MIN_N), and it is signalled once both workers run a slice. The one
solve that must run to its end (under nohup) asks for K = 120, more than two slices hold
(mhw.spectral.slices.KS pairs each, overlapping): its workers still have a round to run after the
hang-up.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import psutil
import pytest

import mhw
from mhw import _stop
from mhw.spectral.cache import SpectralCache

MESH = "nefertiti.obj"
K = "600"
#: Pairs of the solve that runs to its end: more than one round of the two workers' slices.
K_TO_THE_END = "120"
#: The bound of the issue: no process of mhw outlives the command's end by more than this.
OUTLIVE = 2.0
#: A command that has not ended this long after its signal hangs.
HANG = 60.0


def _mesh() -> Path:
    from conftest import mesh_path

    return mesh_path(MESH)


def _leftovers(folder: Path) -> list[str]:
    """Temporary or partial files below ``folder`` (every temporary of mhw has .tmp in its name)."""
    return sorted(str(p) for p in folder.rglob("*") if ".tmp" in p.name or ".partial" in p.name)


def _workers_running(proc: subprocess.Popen, count: int = 2) -> list[psutil.Process]:
    """Wait until ``proc`` has ``count`` worker processes and they compute; the whole tree then."""
    main = psutil.Process(proc.pid)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        children = [c for c in main.children() if c.is_running()]
        busy = [c for c in children if c.cpu_times().user > 0.3]
        if len(busy) >= count:
            return [main] + main.children(recursive=True)
        time.sleep(0.05)
    raise AssertionError(f"the command ended or never started {count} workers: {proc.poll()}")


def _start(args, cwd: Path) -> tuple[subprocess.Popen, list[psutil.Process]]:
    env = {**os.environ, "MHW_PROGRESS": "0"}
    env.pop("MHW_WORKERS", None)
    proc = subprocess.Popen([sys.executable, "-m", "mhw", *map(str, args)], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    return proc, _workers_running(proc)


def _ended(proc: subprocess.Popen, tree: list[psutil.Process]) -> tuple[int, str, str]:
    """The command's status, stdout and stderr, once it has ended; every process it started is gone by then
    or within OUTLIVE seconds."""
    try:  # the main process, not its pipes: an orphaned worker would hold them open
        proc.wait(timeout=HANG)
    except subprocess.TimeoutExpired:
        alive = [p for p in tree if p.is_running()]
        for p in alive:
            p.kill()
        raise AssertionError(f"hung: {len(alive)} processes alive {HANG} s after the signal") from None
    _, alive = psutil.wait_procs(tree[1:], timeout=OUTLIVE)
    alive = [p for p in alive if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
    for p in alive:
        p.kill()
    assert not alive, f"{len(alive)} processes outlived the command: {[p.pid for p in alive]}"
    stdout, stderr = proc.communicate()
    return proc.returncode, stdout, stderr


def _seeded_cache(folder: Path) -> Path:
    """A cache folder that already holds one valid basis (spot's 20 pairs), for the check that a stopped
    command leaves the cache readable."""
    from conftest import mesh_path

    spot = mhw.load_mesh(mesh_path("spot.obj"))
    mhw.spectrum(spot, 20, cache=folder)
    return folder


def _cache_is_valid(folder: Path) -> None:
    from conftest import mesh_path

    assert not _leftovers(folder), _leftovers(folder)
    spot = mhw.load_mesh(mesh_path("spot.obj"))
    again = mhw.spectrum(spot, 20, cache=folder)
    assert str(folder) in str(again.meta.get("cache")), again.meta  # read back, not recomputed
    assert len(list(SpectralCache(folder).entries())) == 1


@pytest.mark.parametrize(("sig", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_a_signal_to_the_group_ends_every_worker_and_leaves_no_file(tmp_path, sig, status):
    cache = _seeded_cache(tmp_path / "cache")
    proc, tree = _start(["eigen", _mesh(), "-k", K, "-o", "t.npz", "--cache-dir", cache], tmp_path)
    assert len(tree) >= 3
    os.killpg(proc.pid, sig)  # a terminal's Ctrl-C or hang-up, a scheduler's or timeout's TERM
    code, _, stderr = _ended(proc, tree)
    assert code == status, stderr
    lines = [line for line in stderr.strip().splitlines() if not line.startswith("mhw: computing")]
    assert len(lines) == 1 and lines[0].startswith("mhw: interrupted"), stderr  # one line says so
    assert (signal.Signals(sig).name in lines[0]) == (sig != signal.SIGINT), lines
    assert not (tmp_path / "t.npz").exists() and not _leftovers(tmp_path), _leftovers(tmp_path)
    _cache_is_valid(cache)


def test_sigterm_to_the_main_process_alone_ends_its_workers(tmp_path):
    cache = _seeded_cache(tmp_path / "cache")
    proc, tree = _start(["eigen", _mesh(), "-k", K, "-o", "t.npz", "--cache-dir", cache], tmp_path)
    os.kill(proc.pid, signal.SIGTERM)  # `kill PID`: the workers get no signal of their own
    code, _, stderr = _ended(proc, tree)
    assert code == 143, stderr
    assert stderr.strip().splitlines()[-1] == "mhw: interrupted by SIGTERM", stderr
    assert "Traceback" not in stderr, stderr
    assert not (tmp_path / "t.npz").exists() and not _leftovers(tmp_path), _leftovers(tmp_path)
    _cache_is_valid(cache)


def test_sigkill_to_the_main_process_takes_its_workers_and_the_next_command_sweeps(tmp_path):
    cache = _seeded_cache(tmp_path / "cache")
    proc, tree = _start(["eigen", _mesh(), "-k", K, "-o", "t.npz", "--cache-dir", cache], tmp_path)
    os.kill(proc.pid, signal.SIGKILL)  # nothing of it can run
    code, _, _ = _ended(proc, tree)
    assert code == -signal.SIGKILL
    left = _leftovers(tmp_path)
    assert left and all(f".mhw-{proc.pid}-" in name for name in left), left  # named by their owner
    # a temporary of a live process in the same folder is not touched
    mine = tmp_path / f".x.mhw-{os.getpid()}-abcdefgh.tmp.npz"
    mine.write_bytes(b"")
    info = subprocess.run([sys.executable, "-m", "mhw", "info", mhw.data.data_dir() / "spot.obj"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=HANG)
    assert info.returncode == 0, info.stderr
    assert _leftovers(tmp_path) == [str(mine)]
    mine.unlink()
    _cache_is_valid(cache)


def test_sigkill_leftovers_are_swept_by_a_command_writing_in_their_folder(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    proc, tree = _start(["eigen", _mesh(), "-k", K, "-o", out / "t.npz", "--no-cache"], tmp_path)
    os.kill(proc.pid, signal.SIGKILL)
    _ended(proc, tree)
    assert _leftovers(out)
    # another command, started elsewhere, that writes into that folder
    run = subprocess.run([sys.executable, "-m", "mhw", "eigen", mhw.data.data_dir() / "spot.obj", "-k", "10",
                          "-o", out / "spot.npz", "--no-cache"], cwd=Path("/"), capture_output=True, text=True,
                         timeout=HANG)
    assert run.returncode == 0, run.stderr
    assert not _leftovers(out) and sorted(p.name for p in out.iterdir()) == ["spot.npz"]


def test_two_ctrl_c_in_a_row_end_everything(tmp_path):
    cache = _seeded_cache(tmp_path / "cache")
    proc, tree = _start(["eigen", _mesh(), "-k", K, "-o", "t.npz", "--cache-dir", cache], tmp_path)
    os.killpg(proc.pid, signal.SIGINT)
    time.sleep(0.2)
    with contextlib.suppress(ProcessLookupError):  # the first had already ended it
        os.killpg(proc.pid, signal.SIGINT)
    code, _, stderr = _ended(proc, tree)
    assert code == 130, stderr
    assert "Traceback" not in stderr and stderr.strip().splitlines()[-1].startswith("mhw: interrupted"), stderr
    assert not (tmp_path / "t.npz").exists() and not _leftovers(tmp_path), _leftovers(tmp_path)
    _cache_is_valid(cache)


SECOND_SIGNAL = """
import multiprocessing as mp, os, signal, sys, time
from mhw import _stop
from mhw._files import atomic_path

def child():
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a child that would survive a polite stop
    time.sleep(600)

with _stop.handled():
    try:
        time.sleep(600)
    except KeyboardInterrupt:
        # a cleanup that takes long: it has started a process and holds a temporary file
        procs = [mp.get_context("fork").Process(target=child) for _ in range(2)]
        for p in procs:
            p.start()
        _stop.track_processes(procs, lambda: [p.pid for p in procs])
        with atomic_path(sys.argv[1]) as tmp:
            print(" ".join(str(p.pid) for p in procs), tmp, flush=True)
            time.sleep(600)
print("not reached", flush=True)
"""


def test_a_second_signal_during_the_cleanup_ends_it_at_once(tmp_path):
    script = tmp_path / "slow_cleanup.py"
    script.write_text(SECOND_SIGNAL)
    proc = subprocess.Popen([sys.executable, str(script), str(tmp_path / "out.bin")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    time.sleep(1.0)  # in its sleep, inside handled()
    os.kill(proc.pid, signal.SIGTERM)
    line = proc.stdout.readline().split()
    children, tmp = [psutil.Process(int(pid)) for pid in line[:2]], Path(line[2])
    assert tmp.exists() and all(c.is_running() for c in children)
    os.kill(proc.pid, signal.SIGINT)  # the second: at once, whatever the first's cleanup does
    proc.wait(timeout=HANG)
    assert proc.returncode == 130
    _, alive = psutil.wait_procs(children, timeout=OUTLIVE)
    assert not alive and not tmp.exists()
    assert "not reached" not in proc.stdout.read()


PYTHON_CALLER = """
import sys, psutil, mhw
mesh = mhw.load_mesh(sys.argv[1])
print("loaded", flush=True)
try:
    mhw.spectrum(mesh, {k}, cache=False)
except KeyboardInterrupt:
    left = [c for c in psutil.Process().children(recursive=True)
            if c.is_running() and c.status() != psutil.STATUS_ZOMBIE]
    print("caught", len(left), flush=True)
    sys.exit(0)
print("finished", flush=True)
"""


def test_a_python_callers_keyboard_interrupt_leaves_no_worker(tmp_path):
    script = tmp_path / "caller.py"
    script.write_text(PYTHON_CALLER.format(k=K))
    env = {**os.environ, "MHW_PROGRESS": "0"}
    env.pop("MHW_WORKERS", None)
    proc = subprocess.Popen([sys.executable, str(script), str(_mesh())], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    tree = _workers_running(proc)
    os.kill(proc.pid, signal.SIGINT)  # a notebook's "interrupt kernel": the kernel's process alone
    code, out, err = _ended(proc, tree)
    assert code == 0, err
    assert out.split()[-2:] == ["caught", "0"], out


def test_a_worker_dies_with_its_parent_where_it_watches_the_pid():
    # the fallback of platforms without PR_SET_PDEATHSIG: a thread that watches the parent's pid
    script = textwrap.dedent("""
        import os, sys, time
        from mhw import _stop
        parent = os.getpid()  # given to the worker, as the pool's initializer is given it
        pid = os.fork()
        if pid == 0:  # the worker
            _stop.watch_parent(parent, interval=0.05)
            time.sleep(600)
            os._exit(0)
        print(pid, flush=True)
        os._exit(0)  # the parent dies at once, as SIGKILL would end it
    """)
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=HANG)
    worker = int(run.stdout.split()[0])
    deadline = time.time() + OUTLIVE
    while time.time() < deadline and psutil.pid_exists(worker):
        with_status = psutil.Process(worker).status() if psutil.pid_exists(worker) else None
        if with_status == psutil.STATUS_ZOMBIE:
            break
        time.sleep(0.02)
    assert not psutil.pid_exists(worker) or psutil.Process(worker).status() == psutil.STATUS_ZOMBIE


def test_exit_statuses_and_lines_are_the_shells():
    assert [_stop.exit_status(_stop.Stopped(s)) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)] == \
        [130, 143, 129]
    assert _stop.exit_status(KeyboardInterrupt()) == 130
    assert _stop.describe(KeyboardInterrupt()) == "interrupted"
    assert _stop.describe(_stop.Stopped(signal.SIGHUP)) == "interrupted by SIGHUP"


def test_sweep_removes_only_the_temporaries_of_dead_owners(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    names = [f".a.mhw-{dead}-abcd1234.tmp.npz", f".b.mhw-{dead}-abcd1234.tmp.ply.old",
             f".c.mhw-{os.getpid()}-abcd1234.tmp.npz", ".d.abcd1234.tmp.npz", "e.mhw-1-x.tmp.npz", "f.npz",
             f".g.zarr.partial-{os.getpid()}"]
    for name in names:
        (tmp_path / name).write_bytes(b"")
    store = tmp_path / f".h.zarr.partial-{dead}"  # a Zarr store half written by a dead process
    (store / "x").mkdir(parents=True)
    removed = _stop.sweep(tmp_path)
    assert sorted(p.name for p in removed) == sorted(names[:2] + [store.name])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names[2:])
    assert np.all([not (tmp_path / n).exists() for n in names[:2]])


def test_under_nohup_a_hang_up_does_not_stop_the_command(tmp_path):
    # nohup ignores SIGHUP so that the command outlives its terminal: mhw leaves it ignored, workers too
    env = {**os.environ, "MHW_PROGRESS": "0"}
    env.pop("MHW_WORKERS", None)
    proc = subprocess.Popen(["nohup", sys.executable, "-m", "mhw", "eigen", str(_mesh()), "-k", K_TO_THE_END, "-o",
                             "t.npz", "--no-cache"], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    tree = _workers_running(proc)
    os.killpg(proc.pid, signal.SIGHUP)
    code, _, stderr = _ended(proc, tree)
    assert code == 0, stderr
    with np.load(tmp_path / "t.npz") as data:
        assert data["values"].shape == (int(K_TO_THE_END),)
    assert not _leftovers(tmp_path)


AFTER_THE_BLOCK = """
import os, signal, sys, time
from mhw import _stop
with _stop.handled(then_quiet=sys.argv[1] == "quiet"):
    pass
os.kill(os.getpid(), signal.SIGINT)  # a Ctrl-C the instant the command's work has ended
time.sleep(5)
"""


@pytest.mark.parametrize("then_quiet, status", [(True, 130), (False, -signal.SIGINT)])
def test_a_signal_right_after_a_programs_block_ends_it_quietly(then_quiet, status):
    """The program's handlers go from the block's straight to the quiet exit (128 + the signal), with no
    instant of Python's default between them: before, a second Ctrl-C in that instant ended the
    command by a KeyboardInterrupt (-2, a traceback) instead of 130. A library caller's block gives
    the previous handler back (Python's default: -2)."""
    r = subprocess.run([sys.executable, "-c", AFTER_THE_BLOCK, "quiet" if then_quiet else "restore"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == status, r.stderr
    assert ("Traceback" in r.stderr) == (not then_quiet), r.stderr
