"""The spectral cache: hits, prefixes, damaged files, unwritable folders, racing processes."""

import multiprocessing as mp
import os
import subprocess
import sys
import time
import zipfile

import numpy as np
import pytest
from launcher import mhw_command

import mhw
from mhw.spectral import cache as mcache


@pytest.fixture
def mesh():
    return mhw.shapes.icosphere(3)


def _files(folder):
    return sorted(p for p in os.listdir(folder) if p.endswith(".npz") and not p.startswith("."))


def test_hit_returns_identical_arrays(mesh, tmp_path):
    a = mhw.spectrum(mesh, 30, cache=tmp_path)
    assert len(_files(tmp_path)) == 1 and "cache" not in a.meta
    b = mhw.spectrum(mesh, 30, cache=tmp_path)
    assert "cache" in b.meta
    assert np.array_equal(a.values, b.values) and np.array_equal(a.vectors, b.vectors)
    assert np.array_equal(a.mass, b.mass) and a.area_unit == b.area_unit
    assert b.meta["solver"] == a.meta["solver"]


def test_default_folder_comes_from_the_environment(mesh, private_cache):
    mhw.spectrum(mesh, 5)
    assert len(_files(private_cache)) == 1
    assert mhw.spectral.SpectralCache().directory == private_cache


def test_smaller_k_is_served_from_the_prefix_and_the_file_keeps_all_pairs(mesh, tmp_path):
    big = mhw.spectrum(mesh, 40, cache=tmp_path)
    small = mhw.spectrum(mesh, 10, cache=tmp_path)
    assert "cache" in small.meta and small.k == 10
    assert np.array_equal(small.vectors, big.vectors[:, :10])
    again = mhw.spectrum(mesh, 40, cache=tmp_path)
    assert "cache" in again.meta and again.k == 40


def test_larger_k_recomputes_and_replaces(mesh, tmp_path):
    mhw.spectrum(mesh, 10, cache=tmp_path)
    big = mhw.spectrum(mesh, 25, cache=tmp_path)
    assert "cache" not in big.meta
    (entry,) = mhw.spectral.SpectralCache(tmp_path).entries()
    assert entry.k == 25 and entry.n == mesh.n_vertices


def test_cache_false_writes_nothing(mesh, private_cache):
    mhw.spectrum(mesh, 5, cache=False)
    assert _files(private_cache) == []


def test_key_covers_parameters_and_dtype_not_file_names(mesh, tmp_path):
    mhw.spectrum(mesh, 5, cache=tmp_path)
    mhw.spectrum(mesh, 5, cache=tmp_path, units="physical")
    mhw.spectrum(mesh, 5, cache=tmp_path, mass_type="barycentric")
    mhw.spectrum(mesh, 5, cache=tmp_path, dtype=np.float32)
    assert len(_files(tmp_path)) == 4
    # the same arrays read from two differently named files share one entry
    p1 = mhw.save_mesh(tmp_path / "one.off", mesh)
    p2 = mhw.save_mesh(tmp_path / "two.off", mesh)
    a = mhw.spectrum(mhw.load_mesh(p1), 5, cache=tmp_path / "c2")
    b = mhw.spectrum(mhw.load_mesh(p2), 5, cache=tmp_path / "c2")
    assert "cache" not in a.meta and "cache" in b.meta


def _damage_truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _damage_flip_bit(path):
    # flip one bit inside the stored eigenvectors (not in the zip headers)
    with zipfile.ZipFile(path) as z:
        info = z.getinfo("vectors.npy")
    data = bytearray(path.read_bytes())
    pos = info.header_offset + 30 + len(info.filename) + 200 + info.file_size // 2
    data[pos] ^= 0x10
    path.write_bytes(bytes(data))


def _rewrite(path, **changes):
    with np.load(path, allow_pickle=False) as z:
        fields = {k: z[k] for k in z.files}
    fields.update(changes)
    with open(path, "wb") as fh:
        np.savez(fh, **fields)


def _damage_version(path):
    _rewrite(path, format_version=np.array(mcache.FORMAT_VERSION + 1))


def _damage_shape(path):
    with np.load(path) as z:
        v = z["vectors"]
    _rewrite(path, vectors=v[:-1])


def _damage_key(path):
    _rewrite(path, key=np.array("0" * 64))


def _damage_pickle(path):
    with open(path, "wb") as fh:
        np.savez(fh, values=np.array([object()], dtype=object))


def _damage_garbage(path):
    path.write_bytes(os.urandom(4096))


@pytest.mark.parametrize(
    "damage",
    [_damage_truncate, _damage_flip_bit, _damage_version, _damage_shape, _damage_key,
     _damage_pickle, _damage_garbage],
)
def test_damaged_file_is_reported_and_recomputed_never_returned(mesh, tmp_path, damage):
    good = mhw.spectrum(mesh, 12, cache=tmp_path)
    (name,) = _files(tmp_path)
    damage(tmp_path / name)
    with pytest.warns(mhw.errors.CacheWarning, match="unusable"):
        again = mhw.spectrum(mesh, 12, cache=tmp_path)
    assert "cache" not in again.meta
    assert np.array_equal(again.values, good.values)
    assert np.allclose(again.vectors, good.vectors)
    healed = mhw.spectrum(mesh, 12, cache=tmp_path)  # the recomputed file replaced it
    assert "cache" in healed.meta


def test_unwritable_folder_warns_and_computes(mesh, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.warns(mhw.errors.CacheWarning, match="not cached"):
        basis = mhw.spectrum(mesh, 5, cache=blocker / "cache")
    assert basis.k == 5


def test_full_disk_leaves_no_partial_file(mesh, tmp_path, monkeypatch):
    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(mcache.np, "savez", full)
    with pytest.warns(mhw.errors.CacheWarning, match="No space"):
        basis = mhw.spectrum(mesh, 5, cache=tmp_path)
    assert basis.k == 5 and os.listdir(tmp_path) == []


def test_leftover_temporary_file_from_a_killed_writer_is_ignored(mesh, tmp_path):
    store = mhw.spectral.SpectralCache(tmp_path)
    op = mhw.laplace_beltrami(mesh)
    tmp_path.mkdir(exist_ok=True)
    key = store.key_for(op.key, np.float64)
    (tmp_path / f".{key}.abc.tmp.npz").write_bytes(b"PK\x03\x04 half written")
    basis = mhw.spectrum(mesh, 5, cache=store)
    assert "cache" not in basis.meta
    assert "cache" in mhw.spectrum(mesh, 5, cache=store).meta
    assert store.clear() == 2 and os.listdir(tmp_path) == []


def _fill(folder, queue):
    os.environ["MHW_PROGRESS"] = "0"
    mesh = mhw.shapes.icosphere(4)
    b = mhw.spectrum(mesh, 30, cache=folder)
    gram = b.vectors.T @ (b.mass[:, None] * b.vectors)
    queue.put((b.values, np.abs(gram - np.eye(30)).max(),
               b.residuals().max()))


def test_two_processes_racing_on_one_key_both_get_a_correct_basis(tmp_path):
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    procs = [ctx.Process(target=_fill, args=(str(tmp_path), queue)) for _ in range(2)]
    for p in procs:
        p.start()
    results = [queue.get(timeout=120) for _ in procs]
    for p in procs:
        p.join(timeout=60)
        assert p.exitcode == 0
    ref = mhw.spectrum(mhw.shapes.icosphere(4), 30, cache=False)
    for values, orth, residual in results:
        # the sphere's eigenspaces are degenerate, so compare values, orthonormality
        # and residuals rather than individual vectors
        assert np.allclose(values, ref.values) and orth < 1e-10 and residual < 1e-10
    hit = mhw.spectrum(mhw.shapes.icosphere(4), 30, cache=tmp_path)
    assert "cache" in hit.meta and np.allclose(hit.values, ref.values)


def test_info_and_clear(mesh, tmp_path):
    store = mhw.spectral.SpectralCache(tmp_path)
    assert store.info().files == 0
    mhw.spectrum(mesh, 7, cache=store)
    info = store.info()
    assert info.files == 1 and info.bytes > 7 * mesh.n_vertices * 8
    assert info.entries[0].k == 7 and info.entries[0].n == mesh.n_vertices
    assert info.directory == tmp_path
    assert store.clear() == 1 and store.info().files == 0


def test_resolve_cache_rejects_nonsense():
    with pytest.raises(mhw.errors.InputTypeError):  # an MhwError, and a TypeError
        mcache.resolve_cache(3.5)


def test_read_only_folder_warns_and_computes(mesh, tmp_path, monkeypatch):
    # as root chmod cannot make a folder read-only, so refuse the temporary file instead
    import mhw._files as files

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(files.tempfile, "mkstemp", refuse)
    with pytest.warns(mhw.errors.CacheWarning, match="Permission denied"):
        basis = mhw.spectrum(mesh, 6, cache=tmp_path)
    assert basis.k == 6 and _files(tmp_path) == []


KILLED_WRITER = """
import os, sys, time
import numpy as np
import mhw
from mhw.spectral import cache

real = np.savez
def slow_savez(fh, **arrays):
    fh.write(b"PK\\x03\\x04" + b"x" * 1000)  # the start of a zip, then the process dies
    fh.flush()
    print("writing", flush=True)
    time.sleep(60)
cache.np.savez = slow_savez
mhw.spectrum(mhw.shapes.icosphere(3), 12, cache=sys.argv[1])
"""


def test_process_killed_while_writing_leaves_no_file_that_is_read(mesh, tmp_path):
    import signal
    import subprocess

    child = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(tmp_path)],
                             stdout=subprocess.PIPE, env={**os.environ, "MHW_PROGRESS": "0"})
    assert child.stdout.readline().strip() == b"writing"
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=30)
    child.stdout.close()
    assert _files(tmp_path) == [] and len(list(tmp_path.glob(".*tmp*"))) == 1  # only the temp file
    basis = mhw.spectrum(mesh, 12, cache=tmp_path)  # no warning: nothing half-written is read
    assert "cache" not in basis.meta
    assert "cache" in mhw.spectrum(mesh, 12, cache=tmp_path).meta


def test_a_cached_basis_is_memory_mapped_not_read_in(tmp_path):
    op = mhw.laplace_beltrami(mhw.shapes.icosphere(3))
    first = mhw.spectrum(op, 40, cache=tmp_path)
    again = mhw.spectrum(op, 30, cache=tmp_path)
    assert isinstance(again.vectors.base, np.memmap) or isinstance(again.vectors, np.memmap)
    assert not again.vectors.flags.writeable  # the user's cache file cannot be changed through it
    assert np.array_equal(np.asarray(again.vectors), first.vectors[:, :30])
    store = mhw.spectral.SpectralCache(tmp_path)
    assert store.has(op.key, 40) and not store.has(op.key, 41)


# -- the size cap ------------------------------------------------------------------------------

def _store(cache, key: str, n: int = 1000, k: int = 10):
    """A synthetic basis of n × k float64 under the operator key ``key``; returns its path."""
    rng = np.random.default_rng(abs(hash(key)) % 2**32)
    return cache.save(key, np.sort(rng.random(k)), rng.standard_normal((n, k)), np.ones(n), {"solver": "test"})


def test_least_recently_used_files_are_evicted_first(tmp_path, monkeypatch):
    monkeypatch.delenv("MHW_CACHE_MAX", raising=False)
    free = mhw.spectral.SpectralCache(tmp_path, max_bytes="none")
    paths = {key: _store(free, key) for key in "abc"}
    now = time.time()
    for age, key in zip((300, 200, 100), "abc", strict=True):  # a is the oldest write, c the newest
        os.utime(paths[key], (now - age, now - age))
    assert free.load("a", np.ones(1000), 10) is not None  # a is used now: the most recent
    size = paths["a"].stat().st_size
    capped = mhw.spectral.SpectralCache(tmp_path, max_bytes=2.5 * size)  # room for two files
    d = _store(capped, "d")
    assert sorted(_files(tmp_path)) == sorted([paths["a"].name, d.name])  # b then c went, the LRU
    assert capped.info().bytes <= capped.max_bytes


def test_eviction_order_is_by_use_not_by_write(tmp_path):
    free = mhw.spectral.SpectralCache(tmp_path, max_bytes="none")
    paths = {key: _store(free, key) for key in "abc"}
    now = time.time()
    for age, key in zip((300, 200, 100), "abc", strict=True):
        os.utime(paths[key], (now - age, now - age))
    free.load("b", np.ones(1000), 10)
    free.load("a", np.ones(1000), 10)
    capped = mhw.spectral.SpectralCache(tmp_path, max_bytes=1.5 * paths["a"].stat().st_size)
    gone = capped.evict()
    assert [p.name for p in gone] == [paths["c"].name, paths["b"].name]  # c unused, then b used before a


def test_a_file_being_read_stays_valid_after_it_is_evicted(tmp_path):
    mesh = mhw.shapes.icosphere(3)
    ref = mhw.spectrum(mesh, 20, cache=tmp_path)
    hit = mhw.spectrum(mesh, 20, cache=tmp_path)  # a memory map of the file
    assert "cache" in hit.meta
    assert len(mhw.spectral.SpectralCache(tmp_path, max_bytes=0).evict()) == 1 and _files(tmp_path) == []
    assert np.array_equal(np.asarray(hit.vectors), ref.vectors)  # POSIX: the pages stay readable


def test_temporary_files_of_writes_in_progress_are_never_evicted(tmp_path):
    tmp = tmp_path / ".abc.x1y2z3.tmp.npz"
    tmp.write_bytes(b"\0" * 200_000)  # a write in progress, bigger than the cap
    capped = mhw.spectral.SpectralCache(tmp_path, max_bytes=150_000)
    path = _store(capped, "a")
    assert tmp.exists() and path.exists()  # the new file fits alone; the temporary one is not counted


def test_a_basis_larger_than_the_cap_is_not_stored_and_says_so(tmp_path):
    capped = mhw.spectral.SpectralCache(tmp_path, max_bytes="10KB")
    with pytest.warns(mhw.errors.CacheWarning, match="larger than the spectral cache's cap.*MHW_CACHE_MAX"):
        assert _store(capped, "a") is None
    assert _files(tmp_path) == []


def test_a_cap_of_zero_keeps_nothing_silently(tmp_path, monkeypatch, recwarn):
    monkeypatch.setenv("MHW_CACHE_MAX", "0")
    b = mhw.spectrum(mhw.shapes.icosphere(2), 5, cache=tmp_path)
    assert b.k == 5 and _files(tmp_path) == []
    assert not [w for w in recwarn if issubclass(w.category, mhw.errors.CacheWarning)]


@pytest.mark.parametrize("text, expected", [
    ("500MB", 500e6), ("500M", 500e6), ("2G", 2e9), ("2 GB", 2e9), ("1.5GiB", 1.5 * 2**30),
    ("64KiB", 65536), ("123456", 123456), ("1e9", 1e9), ("0", 0), ("none", float("inf")),
    ("unlimited", float("inf")), ("2gb", 2e9),
])
def test_mhw_cache_max_is_parsed(monkeypatch, tmp_path, text, expected):
    monkeypatch.setenv("MHW_CACHE_MAX", text)
    assert mhw.spectral.SpectralCache(tmp_path).max_bytes == expected
    assert mhw.spectral.SpectralCache(tmp_path).info().cap == expected


@pytest.mark.parametrize("text", ["abc", "-1", "5XB", "1.2.3G", "GB", "10 parsecs"])
def test_a_bad_mhw_cache_max_is_named_with_examples(monkeypatch, tmp_path, text):
    monkeypatch.setenv("MHW_CACHE_MAX", text)
    with pytest.raises(mhw.errors.CacheError, match=r"MHW_CACHE_MAX must be a size such as 500MB.*got"):
        mhw.spectral.SpectralCache(tmp_path)


def test_a_bad_mhw_cache_max_on_the_command_line_is_one_line(tmp_path):
    env = {**os.environ, "MHW_CACHE_MAX": "lots", "MHW_CACHE_DIR": str(tmp_path)}
    r = subprocess.run([*mhw_command(), "cache", "info"], capture_output=True, text=True, env=env)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "MHW_CACHE_MAX" in r.stderr
    assert "Traceback" not in r.stderr


def test_the_default_cap_suits_the_disk(monkeypatch, tmp_path):
    import shutil
    from collections import namedtuple

    monkeypatch.delenv("MHW_CACHE_MAX", raising=False)
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**13, 0, 10**12))  # 1 TB free
    assert mhw.spectral.SpectralCache(tmp_path).max_bytes == mcache.DEFAULT_CAP
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**10, 0, 2 * 10**9))  # 2 GB free
    assert mhw.spectral.SpectralCache(tmp_path).max_bytes == 5 * 10**8  # a quarter of it
    assert mhw.spectral.SpectralCache(tmp_path / "not" / "yet").max_bytes == 5 * 10**8  # asked of its parent


def test_cache_info_on_the_command_line_shows_the_cap_and_the_use(tmp_path):
    mhw.spectrum(mhw.shapes.icosphere(2), 5, cache=tmp_path)
    env = {**os.environ, "MHW_CACHE_MAX": "500MB", "MHW_CACHE_DIR": str(tmp_path)}
    r = subprocess.run([*mhw_command(), "cache", "info"], capture_output=True, text=True, env=env)
    assert r.returncode == 0 and "cap 500.0 MB (MHW_CACHE_MAX)" in r.stdout and "1 eigenbases" in r.stdout


def _fill_capped(folder: str, seed: int, queue) -> None:
    os.environ["MHW_PROGRESS"] = "0"
    os.environ["MHW_CACHE_MAX"] = "70KB"  # room for two of these bases (30 KB each), not more
    out = []
    for i in range(6):
        level_mesh = mhw.shapes.icosphere(2)
        mesh = level_mesh.with_vertices(level_mesh.vertices * (1 + 0.01 * ((i + seed) % 4)))
        for _ in range(2):  # a miss, then (if not evicted by the other process) a hit
            b = mhw.spectrum(mesh, 20, cache=folder)
            out.append((i + seed) % 4), out.append(b.values)
    queue.put(out)


def test_two_processes_evicting_one_capped_folder_both_get_correct_bases(tmp_path):
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    procs = [ctx.Process(target=_fill_capped, args=(str(tmp_path), seed, queue)) for seed in (0, 1)]
    for p in procs:
        p.start()
    results = [queue.get(timeout=240) for _ in procs]
    for p in procs:
        p.join(timeout=60)
        assert p.exitcode == 0
    base = mhw.shapes.icosphere(2)
    refs = {j: mhw.spectrum(base.with_vertices(base.vertices * (1 + 0.01 * j)), 20, cache=False).values
            for j in range(4)}
    for out in results:
        for j, values in zip(out[::2], out[1::2], strict=True):
            assert np.allclose(values, refs[j], rtol=1e-9, atol=1e-12)
    assert sum(p.stat().st_size for p in tmp_path.glob("*.npz")) <= 70_000
    assert not list(tmp_path.glob(".*.tmp.npz"))  # no temporary file left behind
