"""mhw batch as a user meets it: parameters refused before a cluster starts, a store of a few files
per mesh (not one per vertex) that reads back as the single-mesh API gives it, and Ctrl-C (SIGINT to
the process group, as a terminal sends it) answered with one line, exit 130 and a store the rerun
completes."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

import mhw
from mhw.batch import inputs as batch_inputs
from mhw.batch import interrupts as batch_interrupts
from mhw.batch import params as batch_params
from mhw.batch import runner as batch_runner
from mhw.batch import store as batch_store

pytest.importorskip("distributed")
pytest.importorskip("zarr")
pd = pytest.importorskip("pandas")

MHW = Path(__file__).resolve().parents[2] / ".venv" / "bin" / "mhw"
FIVE = ["cow.obj", "spot.obj", "woody.obj", "alligator.obj", "suzanne.obj"]
ENV = {"MHW_PROGRESS": "0", "MHW_WORKERS": "1"}


def _mhw() -> list[str]:
    """The installed ``mhw`` executable, as a user runs it (or the module where it is not installed)."""
    import sys

    return [str(MHW)] if MHW.exists() else [sys.executable, "-m", "mhw"]


def _run(args, **kw):
    return subprocess.run(_mhw() + list(map(str, args)), capture_output=True, text=True,
                          env={**os.environ, **ENV}, timeout=600, **kw)


@pytest.fixture
def five(tmp_path):
    from conftest import copy_meshes

    return copy_meshes(tmp_path / "meshes", FIVE)


def _files(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.is_file()]


# -- every parameter checked before a cluster starts ------------------------------------


@pytest.mark.parametrize("task, params, words", [
    ("nope", {}, "unknown task 'nope'"),
    ("cwt", {"scales": [-1, 2]}, "scales must be finite and positive"),
    ("cwt", {"scales": [2, float("nan")]}, "scales must be finite and positive"),
    ("cwt", {"scales": []}, "scales is empty"),
    ("cwt", {"scales": ["a", "b"]}, "scales must be numbers"),
    ("cwt", {}, "the cwt task needs scales"),
    ("cwt", {"scales": [5], "order": 0}, "order (the wavelet order p) must be a finite number > 0"),
    ("cwt", {"scales": [5], "order": None}, "order (the wavelet order p) must be a finite number > 0, got None"),
    ("eigen", {"k": 0}, "k must be a positive whole number, got 0"),
    ("eigen", {"k": 2.5}, "k must be a positive whole number, got 2.5"),
    ("eigen", {"k": True}, "k must be a positive whole number"),
    ("eigen", {"laplacian": "magic"}, "unknown laplacian 'magic'"),
    ("eigen", {"dtype": "float16"}, "dtype must be 'float32' or 'float64'"),
    ("eigen", {"colour": "red"}, "unknown batch parameters: colour"),
    ("features", {"top": -1}, "top must be a positive whole number, got -1"),
    ("features", {"accuracy": 0}, "accuracy must be a number in (0, 1)"),
    ("signatures", {"scales": [5], "accuracy": "high"}, "accuracy must be a number in (0, 1)"),
    ("features", {"threshold": "abc"}, "threshold must be 'mean' or a finite number"),
    ("filter", {}, "the filter task needs exactly one filter"),
    ("filter", {"smooth": 1.0, "enhance": 1.0}, "(got smooth, enhance)"),
    ("filter", {"smooth": -1.0}, "smooth must be a finite amount > 0, got -1.0"),
    ("filter", {"enhance": float("inf")}, "enhance must be a finite amount > 0"),
    ("filter", {"gains": [1.0, float("nan")]}, "gains must be finite numbers"),
    ("filter", {"exaggerate": (1.5, 2.0)}, "the exaggerated band must be a whole number ≥ 0, got 1.5"),
    ("filter", {"exaggerate": (None, 2.0)}, "the exaggerated band must be a whole number ≥ 0, got None"),
    ("eigen", {"dtype": None}, "dtype must be 'float32' or 'float64', got None"),
    ("eigen", {"workers": 0}, "workers must be a positive whole number, got 0"),
    ("eigen", {"retries": -1}, "retries must be a whole number ≥ 0, got -1"),
    ("eigen", {"memory_limit": "lots"}, "the memory limit 'lots' is not a size"),
    ("eigen", {"memory_limit": "1MB", "workers": 1}, "a memory limit of 1MB per worker is less than the 200 MB"),
])
def test_every_parameter_is_refused_before_a_cluster_starts(task, params, words, five, tmp_path, monkeypatch):
    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started for a batch whose parameters are wrong")

    monkeypatch.setattr(batch_runner, "_local_cluster", no_cluster)
    monkeypatch.setattr(batch_runner, "_client", no_cluster)
    out = tmp_path / "out"
    with pytest.raises(mhw.InputError) as caught:
        mhw.batch.run(task, five, out, progress=False, **params)
    assert words in str(caught.value)
    assert "workers 1" not in str(caught.value)  # never the advice to use one worker for a limit too small
    assert not out.exists()  # nothing written


def test_the_output_folder_is_checked_before_anything(five, tmp_path, monkeypatch):
    monkeypatch.setattr(batch_runner, "_client", lambda *a, **k: pytest.fail("a cluster was started"))
    cow = five / "cow.obj"
    before = cow.read_bytes()
    with pytest.raises(mhw.InputError, match=r"the output folder .*cow\.obj is a file"):
        mhw.batch.run("eigen", five, cow, k=10, progress=False)
    with pytest.raises(mhw.InputError, match=r"would lie inside the file .*cow\.obj"):
        mhw.batch.run("eigen", five, cow / "results", k=10, progress=False)
    link = tmp_path / "link.obj"
    link.symlink_to(cow)
    with pytest.raises(mhw.InputError, match=r"link\.obj is a file"):
        mhw.batch.run("eigen", five, link, k=10, progress=False)
    assert cow.read_bytes() == before and sorted(p.name for p in five.iterdir()) == sorted(FIVE)


def test_the_command_line_refuses_a_memory_limit_too_small_for_one_worker(five, tmp_path):
    out = tmp_path / "out"
    start = time.perf_counter()
    run = _run(["batch", "eigen", five, "-o", out, "-k", "10", "--memory-limit", "1MB", "--workers", "1"])
    took = time.perf_counter() - start
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mhw: error:"), run.stderr
    assert "1MB" in lines[0] and "--workers 1" not in lines[0] and "Traceback" not in run.stderr
    assert not out.exists(), f"{took:.1f} s"
    assert "none to share" not in lines[0] and "no --memory-limit" in lines[0], lines[0]


def test_more_local_workers_than_cores_are_refused_before_a_cluster_starts(five, tmp_path, monkeypatch):
    monkeypatch.setattr(batch_runner, "_client", lambda *a, **k: pytest.fail("a cluster was started"))
    cores = batch_params.available_cores()
    with pytest.raises(mhw.InputError, match=rf"more than this machine's {cores} cores.*workers={cores}"):
        mhw.batch.run("eigen", five, tmp_path / "out", k=10, workers=cores + 1, progress=False)
    run = _run(["batch", "eigen", five, "-o", tmp_path / "out", "-k", "10", "--workers", str(cores + 97)])
    lines = run.stderr.strip().splitlines()
    assert run.returncode == 2 and len(lines) == 1 and f"--workers {cores}" in lines[0], run.stderr
    assert not (tmp_path / "out").exists()


def test_a_scheduler_that_cannot_be_reached_is_named_and_leaves_no_folder(five, tmp_path):
    out = tmp_path / "out"
    run = _run(["batch", "eigen", five, "-o", out, "-k", "10", "--scheduler", "not an address"])
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mhw: error:"), run.stderr
    assert "not an address" in lines[0] and "--scheduler tcp://HOST:8786" in lines[0], lines[0]
    assert "Traceback" not in run.stderr and "scheduler=" not in lines[0]
    assert not out.exists()


# -- chunks of megabytes -------------------------------------------------------------


def test_chunks_are_megabytes_and_whole_scales():
    from mhw.wavelets.chunked import CHUNK_BYTES, chunk_shape

    for shape in [(3000, 3), (10**6, 3), (4 * 10**6, 3), (7, 3000, 3), (300, 10**5, 3), (40, 10**6, 3),
                  (5, 2000), (12,), (0, 3)]:
        chunks = chunk_shape(shape, 8)
        assert len(chunks) == len(shape) and all(c >= 1 for c in chunks)
        assert math.prod(chunks) * 8 <= CHUNK_BYTES  # a chunk is a file of megabytes at most
        count = math.prod(math.ceil(s / c) for s, c in zip(shape, chunks, strict=True) if s)
        total = 8 * math.prod(shape)
        # as few chunks as megabytes allow: at most twice the bytes over the chunk size, plus one
        assert count <= 2 * total / CHUNK_BYTES + 1, (shape, chunks)
        if 8 * math.prod(shape[1:]) <= CHUNK_BYTES:  # a row (a scale) fits: chunks hold whole ones
            assert chunks[1:] == shape[1:], (shape, chunks)
    assert chunk_shape((3000, 3), 8) == (3000, 3)  # a residual of a small mesh: one chunk
    assert len(range(0, 10**6, chunk_shape((10**6, 3), 8)[0])) <= 4  # of a million vertices: a few


@pytest.mark.cluster
@pytest.mark.parametrize("task", ["cwt", "dwt"])
def test_a_batch_of_five_meshes_writes_a_few_files_each_and_reads_back_as_the_single_mesh_api(
        task, five, tmp_path):
    from mhw.wavelets.chunked import CHUNK_BYTES

    out = tmp_path / task
    scales = [10.0, 20.0, 40.0]
    run = _run(["batch", task, five, "-o", out, "--scales", "10,20,40", "-k", "30", "--clean", "--no-cache",
                "--workers", "2", "--no-progress"])
    assert run.returncode == 0, run.stderr
    assert "Traceback" not in run.stderr and "leaked semaphore" not in run.stderr, run.stderr
    store = out / "results.zarr"
    groups = [p for p in store.iterdir() if p.is_dir()]
    assert len(groups) == len(FIVE)
    files = _files(out)
    # per mesh: its group's zarr.json, and per array its zarr.json and one chunk (arrays of
    # kilobytes); the folder: the store's zarr.json, the manifest and the lock file
    for group in groups:
        arrays = [p for p in group.iterdir() if p.is_dir()]
        assert len(_files(group)) <= 1 + 2 * len(arrays) <= 11, sorted(map(str, _files(group)))
    assert len(files) <= 3 + len(FIVE) * 11 < 50 * len(FIVE)
    assert all(p.stat().st_size <= CHUNK_BYTES for p in files)
    # read back: what the single-mesh API gives on each mesh, cleaned and mapped back to its vertices
    results = batch_store.open_results(out)
    for name in FIVE:
        path = five / name
        source = mhw.load_mesh(path)
        mesh, index_map = mhw.clean_mesh(source)
        group = results[batch_inputs._file_digest(path)]
        if task == "cwt":
            basis = mhw.apps.pipeline.spectrum_for(mesh, t_min=10.0, k=30, cache=False)
            ref = mhw.cwt(basis, mesh.vertices, scales)
            pairs = [("coefficients", ref.coefficients, 1), ("residual", ref.residual, 0)]
        else:
            ref = mhw.decompose(mesh, scales, k=30, cache=False).dwt
            pairs = [("details", ref.details, 1), ("residual", ref.residual, 0)]
        for key, want, axis in pairs:
            want = mhw.mesh.to_input_vertices(np.asarray(want), index_map, source.n_vertices, axis=axis)
            got = group[key].compute()
            assert got.shape == want.shape and np.array_equal(np.isnan(got), np.isnan(want))
            ok = ~np.isnan(want)
            np.testing.assert_allclose(got[ok], want[ok], rtol=0, atol=1e-9 * np.abs(want[ok]).max())
        np.testing.assert_allclose(group["scales"].compute(), scales)


# -- Ctrl-C ------------------------------------------------------------------------


def _complete(out: Path) -> int:
    root = out / "results.zarr"
    return sum(batch_store._complete(p) for p in root.iterdir() if p.is_dir()) if root.is_dir() else 0


def _ctrl_c(args, out: Path, ready) -> subprocess.CompletedProcess:
    """Start ``mhw batch`` in a session of its own, wait until ``ready(out)``, then SIGINT its group."""
    proc = subprocess.Popen(_mhw() + list(map(str, args)), env={**os.environ, **ENV}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.time() + 300
    while not ready(out) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert proc.poll() is None, "the batch ended before it could be interrupted"
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal does: the client and its workers
    stdout, stderr = proc.communicate(timeout=120)
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)


def _clean_interrupt(run: subprocess.CompletedProcess) -> None:
    # what is left once the progress bar (its updates end in carriage returns) and the line
    # naming the dashboard are set aside
    lines = [line.rsplit("\r", 1)[-1] for line in run.stderr.split("\n")]
    lines = [line for line in lines if line.strip() and not line.startswith("mhw batch")]
    assert run.returncode == 130, run.stderr
    assert "Traceback" not in run.stderr and "leaked semaphore" not in run.stderr, run.stderr
    assert len(lines) <= 2 and lines[-1].startswith("mhw: interrupted"), run.stderr


@pytest.mark.cluster
def test_ctrl_c_prints_one_line_and_the_rerun_completes_the_store(tmp_path):
    from conftest import copy_meshes

    # the largest go first: once one is complete, three of seconds each and the small ones remain
    names = FIVE + ["rocker-arm.obj", "cheburashka.obj", "fandisk.obj", "homer.obj"]
    folder = copy_meshes(tmp_path / "many", names)
    out = tmp_path / "out"
    args = ["batch", "features", folder, "-o", out, "-k", "300", "--no-cache", "--workers", "2"]
    # while the cluster starts (the store is there, the workers are being spawned) ...
    early = _ctrl_c(args + ["--no-progress"], out, lambda o: (o / "results.zarr" / "zarr.json").exists())
    _clean_interrupt(early)
    assert len(early.stderr.strip().splitlines()) == 1, early.stderr
    # ... and while the workers compute, with a progress bar on stderr
    late = _ctrl_c(args, out, lambda o: _complete(o) >= 1)
    _clean_interrupt(late)
    done = _complete(out)
    assert 1 <= done < len(names) and batch_store.validate(out) == []
    # the rerun does the rest, and a batch that ends normally leaks nothing either
    rerun = _run(args + ["--no-progress"])
    assert rerun.returncode == 0, rerun.stderr
    assert "Traceback" not in rerun.stderr and "leaked semaphore" not in rerun.stderr, rerun.stderr
    assert f"{len(names) - done} computed, {done} already complete, 0 failed" in rerun.stdout
    assert _complete(out) == len(names) and batch_store.validate(out) == []
    assert not any((out / ".partial").iterdir())


# -- remedies in the words of the surface the batch was started from ---------------------


@pytest.mark.cluster
def test_failure_reasons_name_flags_on_the_command_line_and_arguments_in_python(tmp_path):
    s = mhw.shapes.icosphere(2)
    v = np.vstack([s.vertices, [[5.0, 5.0, 5.0]]])
    f = np.vstack([s.faces, [[0, 1, 1]]])  # a face with a repeated vertex: the cotan operator is undefined
    folder = tmp_path / "bad"
    folder.mkdir()
    (folder / "degenerate.obj").write_text("".join(f"v {a} {b} {c}\n" for a, b, c in v)
                                           + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f))
    run = _run(["batch", "eigen", folder, "-o", tmp_path / "cli", "-k", "10", "--no-cache", "--workers", "1",
                "--no-progress"])
    assert run.returncode == 1, run.stderr
    error = pd.read_parquet(tmp_path / "cli" / "manifest.parquet").error[0]
    for text in (run.stdout, error):
        assert "--clean" in text and "--laplacian robust" in text, text
        assert "clean_mesh" not in text and "laplacian='robust'" not in text, text
    report = mhw.batch.run("eigen", folder, tmp_path / "py", k=10, cache=False, workers=1, progress=False)
    error = pd.read_parquet(tmp_path / "py" / "manifest.parquet").error[0]
    for text in (report.failed[0][1], error):
        assert "mhw.clean_mesh(mesh)" in text and "laplacian='robust'" in text and "--clean" not in text, text


@pytest.mark.cluster
def test_a_worker_killed_mid_task_leaks_no_semaphore(tmp_path):
    # a worker's tqdm lock was a named semaphore (Dask spawns its workers): a worker killed
    # before it could unregister it left "resource_tracker: There appear to be 1 leaked
    # semaphore objects to clean up at shutdown" at the end of the batch
    import psutil
    from conftest import copy_meshes

    names = ["rocker-arm.obj", "cheburashka.obj", "fandisk.obj", "homer.obj", "cow.obj", "spot.obj"]
    folder = copy_meshes(tmp_path / "many", names)
    out = tmp_path / "out"
    proc = subprocess.Popen(_mhw() + ["batch", "features", str(folder), "-o", str(out), "-k", "300", "--no-cache",
                                      "--workers", "2", "--no-progress"],
                            env={**os.environ, **ENV}, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.time() + 300
    while _complete(out) < 1 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    workers = [c for c in psutil.Process(proc.pid).children(recursive=True)
               if "spawn_main" in " ".join(c.cmdline())]
    assert workers and proc.poll() is None, "no worker to kill"
    workers[0].kill()
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    assert "leaked semaphore" not in stderr and "Traceback" not in stderr, stderr
    assert _complete(out) == len(names) and batch_store.validate(out) == []


def test_a_ctrl_c_inside_a_write_waits_for_its_end_and_a_second_one_does_not():
    # the main thread's SIGINT, as a terminal's Ctrl-C delivers it
    order = []

    def one_ctrl_c():
        with batch_interrupts._interrupt_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.2)
            order.append("the block ran to its end")

    def two_ctrl_c():
        with batch_interrupts._interrupt_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.1)
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.2)
            order.append("not reached: the second Ctrl-C interrupts at once")

    with pytest.raises(KeyboardInterrupt):
        one_ctrl_c()
    with pytest.raises(KeyboardInterrupt):
        two_ctrl_c()
    assert order == ["the block ran to its end"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # given back


def test_the_closing_heartbeat_filter_drops_dasks_own_message_and_nothing_else():
    """The workers of the batch's own cluster drop the traceback of a heartbeat that meets the closing
    scheduler (a race of Dask's shutdown that once printed a traceback after a batch that succeeded);
    the text is Dask's own, read from its source."""
    import inspect
    import logging

    from distributed.worker import Worker

    from mhw.batch import worker as batch_worker

    assert f'"{batch_worker.HEARTBEAT_FAILED}.' in inspect.getsource(Worker.heartbeat)
    drop = batch_worker._ClosingHeartbeat()

    def record(message: str) -> logging.LogRecord:
        return logging.LogRecord("distributed.worker", logging.ERROR, __file__, 1, message, None, None)

    assert not drop.filter(record(batch_worker.HEARTBEAT_FAILED + "."))
    for other in ("Compute Failed", "Worker stream died during communication", "heartbeat is late"):
        assert drop.filter(record(other))


@pytest.mark.cluster
def test_the_workers_of_the_batchs_own_cluster_drop_only_the_closing_heartbeat():
    cluster = batch_runner._local_cluster(1, None, 0)
    try:
        from distributed import Client

        def worker_filters() -> list[str]:  # run on the worker (cloudpickle sends it by value)
            import logging

            return [type(f).__name__ for f in logging.getLogger("distributed.worker").filters]

        with Client(cluster) as client:
            filters = client.run(worker_filters)
        assert list(filters.values()) == [["_ClosingHeartbeat"]]
    finally:
        cluster.close()
