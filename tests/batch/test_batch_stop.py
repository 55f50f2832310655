"""The batch takes its own advice and its stops (issue 34): the remedy a failed mesh names (--clean)
applied in the same folder, through --force, which the refusal names; SIGTERM and SIGHUP stop it as
Ctrl-C does, its unfinished meshes recorded "interrupted" (not failed) and computed by the next run."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest

import mhw
from mhw.batch import store as batch_store

pytestmark = pytest.mark.cluster  # mhw batch on a Dask LocalCluster

pytest.importorskip("distributed")
pytest.importorskip("zarr")
pd = pytest.importorskip("pandas")

ENV = {"MHW_PROGRESS": "0", "MHW_WORKERS": "1"}


def _run(args, **kw):
    return subprocess.run([sys.executable, "-m", "mhw", *map(str, args)], capture_output=True, text=True,
                          env={**os.environ, **ENV}, timeout=600, **kw)


def _complete(out: Path) -> int:
    root = out / "results.zarr"
    return sum(batch_store._complete(p) for p in root.iterdir() if p.is_dir()) if root.is_dir() else 0


def _degenerate(folder: Path) -> Path:
    """A mesh with a face of a repeated vertex and an unused vertex: it needs --clean."""
    s = mhw.shapes.icosphere(2)
    v = np.vstack([s.vertices, [[5.0, 5.0, 5.0]]])
    f = np.vstack([s.faces, [[0, 1, 1]]])
    path = folder / "degenerate.obj"
    path.write_text("".join(f"v {a} {b} {c}\n" for a, b, c in v)
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f))
    return path


def test_the_remedy_of_a_failed_mesh_applied_in_the_same_folder_completes_the_store(tmp_path):
    from conftest import copy_meshes

    folder = copy_meshes(tmp_path / "shapes", ["woody.obj", "suzanne.obj"])
    _degenerate(folder)
    out = tmp_path / "out"
    args = ["batch", "eigen", folder, "-o", out, "-k", "10", "--no-cache", "--workers", "1", "--no-progress"]
    first = _run(args)
    assert first.returncode == 1 and "--clean" in first.stdout, first.stdout + first.stderr
    # the remedy in the same folder: refused, with the flag that replaces the old results
    refused = _run(args + ["--clean"])
    assert refused.returncode == 2, refused.stderr
    line = refused.stderr.strip()
    assert "other parameters" in line and "--force" in line and "force=True" not in line, line
    assert _complete(out) == 2  # nothing was touched
    forced = _run(args + ["--clean", "--force"])
    assert forced.returncode == 0, forced.stdout + forced.stderr
    assert "3 computed, 0 already complete, 0 failed" in forced.stdout, forced.stdout
    manifest = pd.read_parquet(out / "manifest.parquet")
    assert manifest.status.tolist() == ["done"] * 3 and batch_store.validate(out) == []
    # the store now holds the results of the new parameters: a rerun of them skips every mesh
    again = _run(args + ["--clean"])
    assert again.returncode == 0 and "0 computed, 3 already complete" in again.stdout, again.stdout
    # and the Python spelling of the same refusal names its argument
    with pytest.raises(mhw.InputError, match=r"pass force=True to replace them"):
        mhw.batch.run("eigen", folder, out, k=10, cache=False, workers=1, progress=False)


@pytest.mark.parametrize(("sig", "status"), [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_a_stopped_batch_records_its_unfinished_meshes_as_interrupted_and_the_rerun_computes_them(
        tmp_path, sig, status):
    from conftest import copy_meshes

    names = ["rocker-arm.obj", "cheburashka.obj", "fandisk.obj", "homer.obj", "cow.obj", "spot.obj"]
    folder = copy_meshes(tmp_path / "many", names)
    out = tmp_path / "out"
    args = ["batch", "features", folder, "-o", out, "-k", "300", "--no-cache", "--workers", "2", "--no-progress"]
    proc = subprocess.Popen([sys.executable, "-m", "mhw", *map(str, args)], env={**os.environ, **ENV},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.time() + 300
    while _complete(out) < 1 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert proc.poll() is None, "the batch ended before it could be stopped"
    tree = [psutil.Process(proc.pid)] + psutil.Process(proc.pid).children(recursive=True)
    os.killpg(proc.pid, sig)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == status, stderr
    assert "Traceback" not in stderr, stderr
    assert stderr.strip().splitlines()[-1] == f"mhw: interrupted by {signal.Signals(sig).name}", stderr
    _, alive = psutil.wait_procs(tree[1:], timeout=10)
    alive = [p for p in alive if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
    for p in alive:
        p.kill()
    assert not alive, [p.cmdline()[:3] for p in alive]
    done = _complete(out)
    manifest = pd.read_parquet(out / "manifest.parquet")
    assert sorted(set(manifest.status)) == ["done", "interrupted"], manifest[["path", "status", "error"]]
    assert (manifest.status == "done").sum() == done and batch_store.validate(out) == []
    # a plain rerun (no --retry-failed) computes the interrupted ones
    rerun = _run(args)
    assert rerun.returncode == 0, rerun.stderr
    counts = re.search(r"(\d+) computed, (\d+) already complete, (\d+) failed", rerun.stdout)
    assert counts, rerun.stdout
    assert (int(counts[1]), int(counts[2]), int(counts[3])) == (len(names) - done, done, 0), rerun.stdout
    assert _complete(out) == len(names) and batch_store.validate(out) == []
