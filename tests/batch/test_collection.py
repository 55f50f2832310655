"""mhw batch on a LocalCluster of two workers: results equal the single-mesh API, failures stay
local, a killed worker and an interrupted client change nothing in the results."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import mhw
from mhw.batch import inputs as batch_inputs
from mhw.batch import runner as batch_runner
from mhw.batch import store as batch_store

pytestmark = pytest.mark.cluster  # a Dask LocalCluster (or mhw batch, which starts one)

pytest.importorskip("distributed")
pd = pytest.importorskip("pandas")

GOOD = ["spot.obj", "woody.obj", "suzanne.obj", "beetle.obj", "cow.obj"]
ENV = {"MHW_PROGRESS": "0", "MHW_WORKERS": "1"}


@pytest.fixture(scope="module")
def cluster():
    """Two worker processes, configured as mhw batch configures its own (retries, one BLAS thread)."""
    from distributed import Client

    local = batch_runner._local_cluster(2, "3GB", retries=2)
    client = Client(local)
    yield client
    client.close()
    local.close()


@pytest.fixture
def folder(tmp_path, load):
    """The good shared meshes, a byte copy of one, and hostile files."""
    from conftest import copy_meshes, mesh_path

    src = copy_meshes(tmp_path / "meshes", GOOD)
    shutil.copy(mesh_path("spot.obj"), src / "spot-again.obj")  # the same content
    (src / "empty.obj").write_text("")
    (src / "garbage.ply").write_bytes(np.random.default_rng(0).bytes(4000))
    (src / "nan.off").write_text("OFF\n3 1 0\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n")
    return src


def _python(args, **kw):
    env = {**os.environ, **ENV}
    return subprocess.run([sys.executable, "-m", "mhw", *args], capture_output=True, text=True, env=env,
                          timeout=600, **kw)


def test_a_folder_with_hostile_files_through_a_scheduler_address(cluster, folder, tmp_path):
    out = tmp_path / "out"
    address = cluster.scheduler.address
    run = _python(["batch", "features", str(folder), "-o", str(out), "-k", "100", "--no-cache",
                   "--scheduler", address, "--no-progress"])
    assert run.returncode == 1, run.stderr  # some failed: the exit status says so
    assert "6 computed" not in run.stdout and "3 failed" in run.stdout, run.stdout
    manifest = pd.read_parquet(out / "manifest.parquet")
    status = dict(zip(manifest.path.map(lambda p: Path(p).name), manifest.status, strict=True))
    assert {n for n, s in status.items() if s == "done"} == set(GOOD) | {"spot-again.obj"}
    errors = dict(zip(manifest.path.map(lambda p: Path(p).name), manifest.error, strict=True))
    assert "empty" in errors["empty.obj"] and "MeshIOError" in errors["empty.obj"]
    assert "PLY" in errors["garbage.ply"]
    assert "NaN" in errors["nan.off"]
    assert manifest.loc[manifest.path.str.endswith("beetle.obj"), "warnings"].item()  # non-manifold: warned
    assert batch_store.validate(out) == []
    # every good mesh: what the single-mesh API gives, computed independently in this process
    table = pd.read_parquet(out / "features.parquet")
    for name in GOOD:
        ref = mhw.keypoints(folder / name, k=100, cache=False).features
        rows = table[table.path == str(folder / name)]
        assert rows.vertex.tolist() == ref.vertex.tolist()
        np.testing.assert_allclose(rows.response, ref.response, rtol=1e-12, atol=0)
        np.testing.assert_allclose(rows.t, ref.t, rtol=1e-12)
        # and the table matches the per-mesh CSV of the single-mesh API
        csv = tmp_path / f"{name}.csv"
        ref.to_csv(csv)
        from_csv = pd.read_csv(csv)
        np.testing.assert_allclose(rows[["vertex", "t", "response", "strength", "x", "y", "z"]].to_numpy(),
                                   from_csv[["vertex", "t", "response", "strength", "x", "y", "z"]].to_numpy(),
                                   rtol=1e-9)
    # the copy is the same group: computed once
    groups = [p for p in (out / "results.zarr").iterdir() if p.is_dir()]
    assert len(groups) == len(GOOD)


def test_transforms_equal_the_single_mesh_api(cluster, folder, tmp_path):
    paths = [folder / "spot.obj", folder / "woody.obj"]
    scales = [2.0, 8.0, 32.0]
    for task in ("cwt", "dwt", "signatures"):
        out = tmp_path / task
        report = mhw.batch.run(task, paths, out, client=cluster, scales=scales, k=80, cache=False, progress=False)
        assert report.ok and report.computed == 2
        results = batch_store.open_results(out)
        for path in paths:
            group = results[batch_inputs._file_digest(path)]
            basis = mhw.apps.pipeline.spectrum_for(mhw.load_mesh(path), t_min=2.0, k=80, cache=False)
            if task == "cwt":
                ref = mhw.cwt(basis, mhw.load_mesh(path).vertices, scales)
                np.testing.assert_allclose(group["coefficients"].compute(), ref.coefficients, rtol=0,
                                           atol=1e-12 * np.abs(ref.coefficients).max())
                # where a bound is the solver's floor (its residuals, ~1e-10 here) it differs between
                # two solves; the bounds that count (truncation) agree
                np.testing.assert_allclose(group["bound"].compute(), ref.bound, rtol=1e-6,
                                           atol=1e-6 * ref.bound.max())
            elif task == "dwt":
                ref = mhw.decompose(path, scales, k=80, cache=False).dwt
                np.testing.assert_allclose(group["details"].compute(), ref.details, rtol=0,
                                           atol=1e-12 * np.abs(ref.details).max())
            else:
                hks = mhw.heat_kernel_signature(basis, scales).values
                np.testing.assert_allclose(group["hks"].compute(), hks, rtol=1e-10)
            first = next(iter(group))
            lazy, stored = group[first], _stored(out, path, first)
            import dask.array as da

            assert isinstance(lazy, da.Array) and lazy.chunksize == stored.chunks  # lazy, in the store's chunks
            # chunks of whole scales along the first axis only, each at most the store's 8 MB
            assert stored.chunks[1:] == stored.shape[1:] and np.prod(stored.chunks) * stored.dtype.itemsize <= 8e6


def _stored(out, path, name):
    import zarr

    return zarr.open_group(str(out / "results.zarr" / batch_inputs._file_digest(path)), mode="r")[name]


@pytest.mark.parametrize("clean", [False, True])
def test_the_cli_npz_equals_the_batch_store_for_one_mesh(cluster, tmp_path, clean, load):
    """`mhw cwt` and `mhw batch cwt` on one mesh: the same arrays under the same names, and K."""
    from conftest import mesh_path

    from mhw.ui.cli import main

    path = mesh_path("stanford-bunny.obj" if clean else "spot.obj")
    extra = ["--clean"] if clean else []
    npz = tmp_path / "cwt.npz"
    cli = main(["cwt", str(path), "--scales", "4,16", "-k", "60", "--no-cache", "-o", str(npz), *extra])
    assert cli == 0
    report = mhw.batch.run("cwt", [path], tmp_path / "b", client=cluster, scales=[4.0, 16.0], k=60, cache=False,
                           clean=clean, progress=False)
    assert report.ok
    import zarr

    group = zarr.open_group(str(tmp_path / "b" / "results.zarr" / batch_inputs._file_digest(path)), mode="r")
    with np.load(npz) as z:
        arrays = set(z.files) - set(group.attrs)
        assert arrays == set(group.array_keys()) == {"coefficients", "residual", "scales", "bound"}
        assert int(z["k"]) == group.attrs["k"] == 60
        assert z["coefficients"].shape[1] == mhw.load_mesh(path).n_vertices  # the file's vertices
        for name in arrays:
            a, b = z[name], group[name][...]
            scale = np.nanmax(np.abs(a)) or 1.0
            # two solves in two processes (one BLAS thread in the worker): the values equal to round-off;
            # a bound holds the solver's floor (from its residuals), which differs between two solves
            if name == "bound":
                np.testing.assert_allclose(a, b, rtol=1e-4, err_msg=name)
            else:
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * scale, err_msg=name)
            assert np.array_equal(np.isnan(a), np.isnan(b)), name


def test_a_killed_worker_is_replaced_and_its_mesh_retried(cluster, load, tmp_path):
    from conftest import mesh_path

    names = ["rocker-arm.obj", "cheburashka.obj", "fandisk.obj", "homer.obj"]
    paths = [mesh_path(n) for n in names]
    out = tmp_path / "out"
    result: dict = {}
    runner = threading.Thread(target=lambda: result.setdefault(
        "report", mhw.batch.run("features", paths, out, client=cluster, k=300, cache=False, progress=False)))
    runner.start()
    victim = None
    deadline = time.time() + 120
    while victim is None and time.time() < deadline:
        busy = [w for w, keys in cluster.processing().items() if keys]
        if busy:
            victim = cluster.run(os.getpid, workers=[busy[0]])[busy[0]]
        time.sleep(0.2)
    assert victim is not None, "no worker ever ran a task"
    time.sleep(0.5)  # well inside the task: a K = 300 basis of 6,000-10,000 vertices takes seconds
    os.kill(victim, signal.SIGKILL)
    runner.join(timeout=300)
    report = result["report"]
    assert report.ok and report.computed == len(names), report.summary()
    assert batch_store.validate(out) == []
    table = pd.read_parquet(out / "features.parquet")
    ref = mhw.keypoints(paths[0], k=300, cache=False).features
    assert table[table.path == str(paths[0])].vertex.tolist() == ref.vertex.tolist()
    assert victim not in cluster.run(os.getpid).values()  # it really died, and was replaced


def _groups(out: Path) -> int:
    root = out / "results.zarr"
    return sum(batch_store._complete(p) for p in root.iterdir() if p.is_dir()) if root.is_dir() else 0


def _interrupted_run(folder: Path, out: Path, sig, after: int) -> int:
    """Start the CLI, send ``sig`` once ``after`` more groups are complete; the groups then."""
    before = _groups(out)
    proc = subprocess.Popen([sys.executable, "-m", "mhw", "batch", "features", str(folder), "-o", str(out),
                             "-k", "150", "--no-cache", "--workers", "2", "--no-progress"],
                            env={**os.environ, **ENV}, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.time() + 300
    while _groups(out) < before + after and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(sig)
    proc.communicate(timeout=120)
    if sig == signal.SIGINT:
        assert proc.returncode == 130
    return _groups(out)


def test_an_interrupted_client_leaves_a_valid_store_and_the_rerun_does_only_the_rest(tmp_path):
    from conftest import copy_meshes

    names = ["alligator.obj", "cow.obj", "spot.obj", "woody.obj", "homer.obj", "fandisk.obj"]
    folder = copy_meshes(tmp_path / "many", names)
    out = tmp_path / "out"
    after_ctrl_c = _interrupted_run(folder, out, signal.SIGINT, 2)  # Ctrl-C
    assert 2 <= after_ctrl_c < len(names) and batch_store.validate(out) == []
    after_kill = _interrupted_run(folder, out, signal.SIGKILL, 1)  # the client killed outright
    assert after_ctrl_c < after_kill < len(names) and batch_store.validate(out) == []
    run = _python(["batch", "features", str(folder), "-o", str(out), "-k", "150", "--no-cache",
                   "--workers", "2", "--no-progress"])
    assert run.returncode == 0, run.stderr
    counts = re.search(r"(\d+) computed, (\d+) already complete, (\d+) failed", run.stdout)
    assert counts, run.stdout
    assert (int(counts[1]), int(counts[2]), int(counts[3])) == (len(names) - after_kill, after_kill, 0)
    assert _groups(out) == len(names) and batch_store.validate(out) == []
    assert not any((out / ".partial").iterdir())


def test_a_second_batch_on_the_same_folder_is_refused(tmp_path, folder):
    from filelock import FileLock

    out = tmp_path / "out"
    out.mkdir()
    with FileLock(str(out / ".lock")):
        with pytest.raises(mhw.MhwError, match="another mhw batch is writing"):
            mhw.batch.run("features", folder / "spot.obj", out, progress=False)


def test_another_task_into_the_same_store_is_refused(cluster, folder, tmp_path):
    out = tmp_path / "out"
    mhw.batch.run("eigen", folder / "woody.obj", out, client=cluster, k=20, cache=False, progress=False)
    with pytest.raises(mhw.InputError, match="another task or other parameters"):
        mhw.batch.run("eigen", folder / "woody.obj", out, client=cluster, k=30, cache=False, progress=False)


def test_a_mesh_too_large_for_a_worker_is_refused_before_it_runs(cluster, folder, tmp_path, monkeypatch):
    monkeypatch.setattr(batch_runner, "estimate_memory", lambda n, k, scales=5: 10**13)
    report = mhw.batch.run("features", folder / "woody.obj", tmp_path / "out", client=cluster, k=20,
                           cache=False, progress=False)
    assert not report.ok and "needs about 10000.0 GB" in report.failed[0][1]
    # on a cluster of the caller's, the batch cannot change its workers: larger ones, or a smaller K
    assert "a cluster with larger workers (client=" in report.failed[0][1]
    assert "a smaller k" in report.failed[0][1] and "workers=1" not in report.failed[0][1]
    # its own LocalCluster of two workers shares out the memory: one worker would have it all;
    # the command line's spelling of the remedies is that of its flags
    with mhw.errors.surface("cli"):
        report = mhw.batch.run("features", folder / "woody.obj", tmp_path / "two", workers=2, k=20, cache=False,
                               progress=False)
    assert not report.ok and "needs about 10000.0 GB" in report.failed[0][1]
    assert "--workers 1" in report.failed[0][1] and "-k N" in report.failed[0][1]
    manifest = pd.read_parquet(tmp_path / "two" / "manifest.parquet")
    assert "--workers 1" in manifest.error[0] and "workers=1" not in manifest.error[0].replace("--workers 1", "")


def test_the_memory_advice_never_says_fewer_workers_to_one_worker(folder, tmp_path, monkeypatch):
    # one worker of a given limit: "use fewer workers (--workers 1)" would be wrong advice
    monkeypatch.setattr(batch_runner, "estimate_memory", lambda n, k, scales=5: 10**13)
    with mhw.errors.surface("cli"):
        report = mhw.batch.run("eigen", folder / "woody.obj", tmp_path / "one", workers=1, memory_limit="1GB",
                               k=10, cache=False, progress=False)
    why = report.failed[0][1]
    assert "more than a worker's 1.0 GB" in why
    assert "--workers" not in why and "fewer workers" not in why
    assert "--memory-limit" in why and "-k N" in why and "--scheduler" in why


def test_failed_meshes_are_skipped_on_rerun_unless_asked(cluster, folder, tmp_path):
    out = tmp_path / "out"
    paths = [folder / "woody.obj", folder / "empty.obj"]
    first = mhw.batch.run("eigen", paths, out, client=cluster, k=10, cache=False, progress=False)
    assert first.computed == 1 and len(first.failed) == 1
    again = mhw.batch.run("eigen", paths, out, client=cluster, k=10, cache=False, progress=False)
    assert again.computed == 0 and again.skipped == 1 and "empty" in again.failed[0][1]
    record = out / ".failed" / f"{batch_inputs._file_digest(folder / 'empty.obj')}.json"
    stamp = record.stat().st_mtime_ns
    time.sleep(0.05)
    retried = mhw.batch.run("eigen", paths, out, client=cluster, k=10, cache=False, progress=False,
                            retry_failed=True)
    assert retried.computed == 0 and len(retried.failed) == 1
    assert record.stat().st_mtime_ns > stamp  # it was run again, and failed again


def test_inputs_from_a_list_and_a_glob(folder, tmp_path):
    listing = tmp_path / "list.txt"
    listing.write_text(f"# meshes\n{folder / 'spot.obj'}\nwoody.obj\n\n")
    shutil.copy(folder / "woody.obj", tmp_path / "woody.obj")
    got = batch_inputs.collect_inputs([listing, str(folder / "s*.obj")])
    assert [p.name for p in got] == ["spot.obj", "woody.obj", "spot-again.obj", "suzanne.obj"]
    with pytest.raises(mhw.InputError, match="neither a mesh file"):
        batch_inputs.collect_inputs([tmp_path / "nothing-here"])


def test_a_single_large_mesh_spreads_its_spectrum_slices_over_the_workers(cluster, load, tmp_path):
    # one mesh and two workers: its slices run as Dask tasks on both, with the same result
    import igl
    from distributed import get_task_stream

    cow = load("cow.obj")
    v, f = igl.upsample(np.array(cow.vertices), np.array(cow.faces), 2)
    path = mhw.save_mesh(tmp_path / "cow-fine.ply", mhw.Mesh(v, f))
    assert len(v) >= mhw.spectral.workers.PARALLEL_MIN_N
    with get_task_stream(cluster) as stream:
        report = mhw.batch.run("eigen", path, tmp_path / "out", client=cluster, k=50, cache=False, progress=False)
    assert report.ok
    slices = [t for t in stream.data if str(t["key"]).startswith("_slice_task")]
    assert len(slices) >= 2 and len({t["worker"] for t in slices}) == 2
    group = batch_store.open_results(tmp_path / "out")[batch_inputs._file_digest(path)]
    ref = mhw.spectrum(mhw.load_mesh(path), 50, cache=False)
    np.testing.assert_allclose(group["values"].compute(), ref.values, rtol=1e-10, atol=1e-12)


def test_the_filter_task_writes_the_meshes_the_single_mesh_api_gives(cluster, folder, tmp_path):
    out = tmp_path / "out"
    report = mhw.batch.run("filter", [folder / "woody.obj", folder / "spot.obj"], out, client=cluster,
                           smooth=1.0, k=100, cache=False, progress=False)
    assert report.ok
    for name in ("woody.obj", "spot.obj"):
        written = list((out / "filtered").glob(f"{Path(name).stem}-*.obj"))
        assert len(written) == 1
        ref = mhw.filter_shape(folder / name, smooth=1.0, k=100, cache=False).filtered
        got = mhw.load_mesh(written[0])
        np.testing.assert_allclose(got.vertices, ref.vertices, rtol=0, atol=1e-6 * np.abs(ref.vertices).max())
        np.testing.assert_array_equal(got.faces, ref.faces)


def test_workers_that_declare_memory_get_meshes_by_their_estimates(folder, tmp_path, monkeypatch):
    # a worker with two threads and 300 MB of declared memory: a mesh estimated at 200 MB runs,
    # one estimated at 500 MB is refused before it runs (it would never be scheduled)
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, resources={"memory": 3e8},
                      dashboard_address=None) as local, Client(local) as client:
        monkeypatch.setattr(batch_runner, "estimate_memory", lambda n, k, scales=5: 2e8)
        ok = mhw.batch.run("eigen", folder / "woody.obj", tmp_path / "a", client=client, k=10, cache=False,
                           progress=False)
        assert ok.ok and ok.computed == 1
        monkeypatch.setattr(batch_runner, "estimate_memory", lambda n, k, scales=5: 5e8)
        refused = mhw.batch.run("eigen", folder / "cow.obj", tmp_path / "b", client=client, k=10, cache=False,
                                progress=False)
        assert not refused.ok and "more than a worker's 0.3 GB" in refused.failed[0][1]


def test_the_outputs_of_a_filter_batch_inside_its_input_folder_are_not_taken_as_inputs(cluster, folder, tmp_path):
    meshes = tmp_path / "few"
    meshes.mkdir()
    shutil.copy(folder / "woody.obj", meshes / "woody.obj")
    out = meshes / "out"
    for _ in range(2):
        report = mhw.batch.run("filter", meshes, out, client=cluster, smooth=1.0, k=40, cache=False,
                               progress=False)
        assert report.ok and report.total == 1
    assert len(list((out / "filtered").iterdir())) == 1
