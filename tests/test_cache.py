"""The spectral cache: hits, prefixes, damaged files, unwritable folders, racing processes."""

import multiprocessing as mp
import os
import zipfile

import numpy as np
import pytest

import mhw
from mhw import cache as mcache


@pytest.fixture
def mesh():
    return mhw.shapes.icosphere(3)


def _files(folder):
    return sorted(p for p in os.listdir(folder) if p.endswith(".npz") and not p.startswith("."))


def test_hit_returns_identical_arrays(mesh, tmp_path):
    a = mhw.eigenbasis(mesh, 30, cache=tmp_path)
    assert len(_files(tmp_path)) == 1 and "cache" not in a.meta
    b = mhw.eigenbasis(mesh, 30, cache=tmp_path)
    assert "cache" in b.meta
    assert np.array_equal(a.values, b.values) and np.array_equal(a.vectors, b.vectors)
    assert np.array_equal(a.mass, b.mass) and a.area_unit == b.area_unit
    assert b.meta["solver"] == a.meta["solver"]


def test_default_folder_comes_from_the_environment(mesh, private_cache):
    mhw.eigenbasis(mesh, 5)
    assert len(_files(private_cache)) == 1
    assert mhw.SpectralCache().directory == private_cache


def test_smaller_k_is_served_from_the_prefix_and_the_file_keeps_all_pairs(mesh, tmp_path):
    big = mhw.eigenbasis(mesh, 40, cache=tmp_path)
    small = mhw.eigenbasis(mesh, 10, cache=tmp_path)
    assert "cache" in small.meta and small.k == 10
    assert np.array_equal(small.vectors, big.vectors[:, :10])
    again = mhw.eigenbasis(mesh, 40, cache=tmp_path)
    assert "cache" in again.meta and again.k == 40


def test_larger_k_recomputes_and_replaces(mesh, tmp_path):
    mhw.eigenbasis(mesh, 10, cache=tmp_path)
    big = mhw.eigenbasis(mesh, 25, cache=tmp_path)
    assert "cache" not in big.meta
    (entry,) = mhw.SpectralCache(tmp_path).entries()
    assert entry.k == 25 and entry.n == mesh.n_vertices


def test_cache_false_writes_nothing(mesh, private_cache):
    mhw.eigenbasis(mesh, 5, cache=False)
    assert _files(private_cache) == []


def test_key_covers_parameters_and_dtype_not_file_names(mesh, tmp_path):
    mhw.eigenbasis(mesh, 5, cache=tmp_path)
    mhw.eigenbasis(mesh, 5, cache=tmp_path, normalize=False)
    mhw.eigenbasis(mesh, 5, cache=tmp_path, mass_type="barycentric")
    mhw.eigenbasis(mesh, 5, cache=tmp_path, dtype=np.float32)
    assert len(_files(tmp_path)) == 4
    # the same arrays read from two differently named files share one entry
    p1 = mhw.save_mesh(tmp_path / "one.off", mesh)
    p2 = mhw.save_mesh(tmp_path / "two.off", mesh)
    a = mhw.eigenbasis(mhw.load_mesh(p1), 5, cache=tmp_path / "c2")
    b = mhw.eigenbasis(mhw.load_mesh(p2), 5, cache=tmp_path / "c2")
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
    good = mhw.eigenbasis(mesh, 12, cache=tmp_path)
    (name,) = _files(tmp_path)
    damage(tmp_path / name)
    with pytest.warns(mhw.CacheWarning, match="unusable"):
        again = mhw.eigenbasis(mesh, 12, cache=tmp_path)
    assert "cache" not in again.meta
    assert np.array_equal(again.values, good.values)
    assert np.allclose(again.vectors, good.vectors)
    healed = mhw.eigenbasis(mesh, 12, cache=tmp_path)  # the recomputed file replaced it
    assert "cache" in healed.meta


def test_unwritable_folder_warns_and_computes(mesh, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.warns(mhw.CacheWarning, match="not cached"):
        basis = mhw.eigenbasis(mesh, 5, cache=blocker / "cache")
    assert basis.k == 5


def test_full_disk_leaves_no_partial_file(mesh, tmp_path, monkeypatch):
    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(mcache.np, "savez", full)
    with pytest.warns(mhw.CacheWarning, match="No space"):
        basis = mhw.eigenbasis(mesh, 5, cache=tmp_path)
    assert basis.k == 5 and os.listdir(tmp_path) == []


def test_leftover_temporary_file_from_a_killed_writer_is_ignored(mesh, tmp_path):
    store = mhw.SpectralCache(tmp_path)
    op = mhw.laplace_beltrami(mesh)
    tmp_path.mkdir(exist_ok=True)
    key = store.key_for(op.key, np.float64)
    (tmp_path / f".{key}.abc.tmp.npz").write_bytes(b"PK\x03\x04 half written")
    basis = mhw.eigenbasis(mesh, 5, cache=store)
    assert "cache" not in basis.meta
    assert "cache" in mhw.eigenbasis(mesh, 5, cache=store).meta
    assert store.clear() == 2 and os.listdir(tmp_path) == []


def _fill(folder, queue):
    os.environ["MHW_PROGRESS"] = "0"
    mesh = mhw.shapes.icosphere(4)
    b = mhw.eigenbasis(mesh, 30, cache=folder)
    gram = b.vectors.T @ (b.mass[:, None] * b.vectors)
    queue.put((b.values, np.abs(gram - np.eye(30)).max(),
               b.residuals(mhw.laplace_beltrami(mesh)).max()))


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
    ref = mhw.eigenbasis(mhw.shapes.icosphere(4), 30, cache=False)
    for values, orth, residual in results:
        # the sphere's eigenspaces are degenerate, so compare values, orthonormality
        # and residuals rather than individual vectors
        assert np.allclose(values, ref.values) and orth < 1e-10 and residual < 1e-10
    hit = mhw.eigenbasis(mhw.shapes.icosphere(4), 30, cache=tmp_path)
    assert "cache" in hit.meta and np.allclose(hit.values, ref.values)


def test_info_and_clear(mesh, tmp_path):
    store = mhw.SpectralCache(tmp_path)
    assert store.info().files == 0
    mhw.eigenbasis(mesh, 7, cache=store)
    info = store.info()
    assert info.files == 1 and info.bytes > 7 * mesh.n_vertices * 8
    assert info.entries[0].k == 7 and info.entries[0].n == mesh.n_vertices
    assert info.directory == tmp_path
    assert store.clear() == 1 and store.info().files == 0


def test_resolve_cache_rejects_nonsense():
    with pytest.raises(mhw.InputTypeError):  # an MhwError, and a TypeError
        mcache.resolve_cache(3.5)


def test_read_only_folder_warns_and_computes(mesh, tmp_path, monkeypatch):
    # as root chmod cannot make a folder read-only, so refuse the temporary file instead
    import mhw._files as files

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(files.tempfile, "mkstemp", refuse)
    with pytest.warns(mhw.CacheWarning, match="Permission denied"):
        basis = mhw.eigenbasis(mesh, 6, cache=tmp_path)
    assert basis.k == 6 and _files(tmp_path) == []


KILLED_WRITER = """
import os, sys, time
import numpy as np
import mhw
from mhw import cache

real = np.savez
def slow_savez(fh, **arrays):
    fh.write(b"PK\\x03\\x04" + b"x" * 1000)  # the start of a zip, then the process dies
    fh.flush()
    print("writing", flush=True)
    time.sleep(60)
cache.np.savez = slow_savez
mhw.eigenbasis(mhw.shapes.icosphere(3), 12, cache=sys.argv[1])
"""


def test_process_killed_while_writing_leaves_no_file_that_is_read(mesh, tmp_path):
    import signal
    import subprocess
    import sys

    child = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(tmp_path)],
                             stdout=subprocess.PIPE, env={**os.environ, "MHW_PROGRESS": "0"})
    assert child.stdout.readline().strip() == b"writing"
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=30)
    child.stdout.close()
    assert _files(tmp_path) == [] and len(list(tmp_path.glob(".*tmp*"))) == 1  # only the temp file
    basis = mhw.eigenbasis(mesh, 12, cache=tmp_path)  # no warning: nothing half-written is read
    assert "cache" not in basis.meta
    assert "cache" in mhw.eigenbasis(mesh, 12, cache=tmp_path).meta


def test_a_cached_basis_is_memory_mapped_not_read_in(tmp_path):
    op = mhw.laplace_beltrami(mhw.shapes.icosphere(3))
    first = mhw.eigenbasis(op, 40, cache=tmp_path)
    again = mhw.eigenbasis(op, 30, cache=tmp_path)
    assert isinstance(again.vectors.base, np.memmap) or isinstance(again.vectors, np.memmap)
    assert not again.vectors.flags.writeable  # the user's cache file cannot be changed through it
    assert np.array_equal(np.asarray(again.vectors), first.vectors[:, :30])
    assert mhw.SpectralCache(tmp_path).has(op.key, 40) and not mhw.SpectralCache(tmp_path).has(op.key, 41)
