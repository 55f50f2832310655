"""The spectral cache: eigenbases on disk, keyed by content, written atomically.

One file per operator, ``<key>.npz``, where the key is a SHA-256 of the mesh
arrays, every operator parameter, the vector dtype and the file-format
version (never a file name or a time). A file holds plain arrays (read with
``allow_pickle=False``) and a checksum over them; a file that is truncated, damaged, of another
format version or inconsistent with the operator is reported with a
:class:`~mhw.errors.CacheWarning` and recomputed, never returned. Files are written to a temporary
file and renamed, so concurrent processes never see half a file; an unwritable folder gives a
warning and the work goes on uncached.

A request for ``k`` pairs is served from any cached file with at least ``k``
pairs (its prefix; the file keeps all of its pairs, a smaller request never truncates it).
A larger ``k`` is computed and replaces the file. A hit is memory-mapped, not read in.

The folder is ``MHW_CACHE_DIR`` or the user cache folder (platformdirs); ``cache=False`` turns
the cache off. The folder has a size cap (:func:`cache_cap`): ``MHW_CACHE_MAX`` (``"500MB"``,
``"2G"``, ``"1.5GiB"``, ``"0"`` for a cache that keeps nothing, ``"none"`` for no cap), by default
the smaller of :data:`DEFAULT_CAP` (4 GB) and a quarter of the disk space free. After a write the
files used least recently (a hit touches its file) are deleted until the folder fits. Deleting is
safe while another process reads the file: on POSIX an open or memory-mapped file stays
valid after its name is removed; the temporary files of writes in progress are never
deleted. A basis larger than the cap alone is not stored, with a :class:`~mhw.errors.CacheWarning`.
``mhw cache info`` shows the folder, the cap and the use; ``mhw cache clear`` empties it.

``python benchmarks/bench_eigen_cache.py`` times a hit (the operator plus the checked load)
against computing and storing. This module stores and returns plain arrays under their key
and imports nothing of the eigen layer.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from mhw._files import atomic_path
from mhw._sizes import parse_size
from mhw.errors import CacheError, CacheWarning, InputTypeError, remedy, warn

__all__ = ["SpectralCache", "CacheEntry", "CacheInfo", "StoredBasis", "default_cache_dir", "resolve_cache",
           "FORMAT_VERSION", "DEFAULT_CAP", "cache_cap"]

log = logging.getLogger("mhw")

#: Bumped whenever the file layout or the meaning of a field changes (it is part of the file key,
#: so the files of another version are not found: they are recomputed, and evicted in time).
#: 2: the meta names the discretisation ``laplacian`` (1 called it ``method``).
FORMAT_VERSION = 2
_FIELDS = ("format_version", "key", "values", "vectors", "mass", "scalars", "meta", "checksum")
#: The default cap of the cache folder, unless a quarter of the free disk space is less.
DEFAULT_CAP = 4_000_000_000


def cache_cap(directory: str | os.PathLike | None = None) -> float:
    """The cap in bytes of the cache folder: ``MHW_CACHE_MAX``, else the smaller of
    :data:`DEFAULT_CAP` and a quarter of the disk space free where the folder is."""
    env = os.environ.get("MHW_CACHE_MAX")
    if env is not None and env.strip():
        return parse_size(env, "MHW_CACHE_MAX", error=CacheError, hint=" ('0': keep nothing, 'none': no cap)")
    import shutil

    where = Path(directory) if directory is not None else default_cache_dir()
    while not where.exists() and where != where.parent:
        where = where.parent
    try:
        return float(min(DEFAULT_CAP, shutil.disk_usage(where).free // 4))
    except OSError:
        return float(DEFAULT_CAP)


def _size(nbytes: float) -> str:
    return "no cap" if nbytes == float("inf") else f"{nbytes / 1e9:.2f} GB"


def default_cache_dir() -> Path:
    """``MHW_CACHE_DIR`` if set, else the user cache folder from platformdirs."""
    env = os.environ.get("MHW_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    import platformdirs

    return Path(platformdirs.user_cache_dir("mhw", appauthor=False)) / "eigenbases"


def _checksum(values: np.ndarray, vectors: np.ndarray, mass: np.ndarray, scalars: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in (values, vectors, mass, scalars):
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(np.ascontiguousarray(a.T if a.ndim == 2 else a).data.cast("B"))
    return h.hexdigest()


@dataclass(frozen=True)
class CacheEntry:
    """One cached eigenbasis, as listed by :meth:`SpectralCache.entries`."""

    path: Path
    key: str
    n: int
    k: int
    dtype: str
    bytes: int


@dataclass(frozen=True)
class CacheInfo:
    """What :meth:`SpectralCache.info` reports: the folder, its files and their bytes, and the
    cap (bytes; ``inf``: none) with where it comes from."""

    directory: Path
    files: int
    bytes: int
    entries: tuple[CacheEntry, ...]
    cap: float = float("inf")
    cap_source: str = ""


@dataclass(frozen=True, eq=False)
class StoredBasis:
    """The plain arrays of one cached eigenbasis, as :meth:`SpectralCache.load` returns them.

    ``values`` (k,), ``vectors`` (n, k) and ``meta`` (the solver's report, plus
    ``cache``: the file's path); ``key`` is the file key (:meth:`SpectralCache.key_for`).
    """

    key: str
    values: np.ndarray
    vectors: np.ndarray
    meta: dict


class SpectralCache:
    """A folder of cached eigenbases.

    Parameters
    ----------
    directory : path, optional
        Defaults to :func:`default_cache_dir` (``MHW_CACHE_DIR`` or the user
        cache folder).
    max_bytes : float or str, optional
        The folder's cap (``"2GB"``, bytes, ``0``: keep nothing, ``"none"``); default
        :func:`cache_cap` (``MHW_CACHE_MAX`` or a default that suits the disk).
    """

    def __init__(self, directory: str | os.PathLike | None = None, *,
                 max_bytes: float | str | None = None) -> None:
        self.directory = Path(directory).expanduser() if directory is not None else default_cache_dir()
        if max_bytes is None:
            self.max_bytes = cache_cap(self.directory)
            env = os.environ.get("MHW_CACHE_MAX", "").strip()
            self.cap_source = "MHW_CACHE_MAX" if env else "default: the smaller of 4 GB and 1/4 of the free disk"
        else:
            self.max_bytes = (parse_size(max_bytes, "max_bytes", error=CacheError) if isinstance(max_bytes, str)
                              else float(max_bytes))
            if not self.max_bytes >= 0:
                raise CacheError(f"max_bytes must be 0 or more bytes, got {max_bytes!r}")
            self.cap_source = "max_bytes"

    def __repr__(self) -> str:
        return f"SpectralCache({str(self.directory)!r})"

    # -- keys ------------------------------------------------------------------
    @staticmethod
    def key_for(operator_key: str, dtype: npt.DTypeLike) -> str:
        """The file key of the eigenbasis of the operator ``operator_key`` stored as ``dtype``."""
        h = hashlib.sha256()
        h.update(f"mhw-eigenbasis-v{FORMAT_VERSION}|{operator_key}|{np.dtype(dtype).str}".encode())
        return h.hexdigest()

    # -- reading ---------------------------------------------------------------
    def _read(self, path: Path, key: str, mass: np.ndarray, dtype: npt.DTypeLike,
              warn: bool = True) -> dict | None:
        """The checked arrays of ``path``, or None (with a warning) if unusable."""
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = [f for f in _FIELDS if f not in z.files]
                if missing:
                    raise ValueError(f"fields missing: {', '.join(missing)}")
                data = {f: z[f] for f in _FIELDS if f != "vectors"}
                data["vectors"] = _mapped_member(path, z, "vectors")
        except FileNotFoundError:
            return None
        except Exception as exc:  # truncated zip, bad header, flipped bits, ...
            if warn:
                self._warn(path, f"cannot be read ({type(exc).__name__}: {exc})")
            return None
        try:
            _check_arrays(data, key, mass, dtype)
        except ValueError as exc:
            if warn:
                self._warn(path, str(exc))
            return None
        return data

    def _warn(self, path: Path, why: str) -> None:
        warn(
            f"spectral cache file {path} is unusable: {why}; recomputing the eigenbasis",
            CacheWarning,
        )

    def pairs(self, operator_key: str, dtype: npt.DTypeLike = np.float64) -> int:
        """How many pairs of this operator are cached (from the file's header only; 0 for none)."""
        path = self.directory / f"{self.key_for(operator_key, dtype)}.npz"
        try:
            with np.load(path, allow_pickle=False) as z:
                return int(_npz_member_header(z, "vectors")[0][1])
        except Exception:  # missing or unreadable: not usable as it is
            return 0

    def has(self, operator_key: str, k: int, dtype: npt.DTypeLike = np.float64) -> bool:
        """Whether a file with at least ``k`` pairs of this operator is cached (from its header only)."""
        return self.pairs(operator_key, dtype) >= k

    def load(self, operator_key: str, mass: np.ndarray, k: int,
             dtype: npt.DTypeLike = np.float64) -> StoredBasis | None:
        """The first ``k`` cached pairs of the operator ``operator_key`` (mass ``mass``), or None.

        None when nothing is cached, the cached basis has fewer than ``k``
        pairs, or the file is unusable (then with a :class:`CacheWarning`).
        """
        key = self.key_for(operator_key, dtype)
        path = self.directory / f"{key}.npz"
        if not path.exists():
            log.info("spectral cache miss: %s", path.name)
            return None
        data = self._read(path, key, mass, dtype)
        if data is None:
            return None
        cached_k = data["values"].shape[0]
        if cached_k < k:
            log.info("spectral cache has k=%d < %d for %s; recomputing", cached_k, k, path.name)
            return None
        log.info("spectral cache hit: %s (k=%d of %d)", path.name, k, cached_k)
        _touch(path)
        meta = json.loads(str(data["meta"]))
        meta["cache"] = str(path)
        vectors = data["vectors"][:, :k]  # a view of the memory map: the basis is not read in twice
        if not vectors.flags.f_contiguous:
            vectors = np.asfortranarray(vectors)
        return StoredBasis(key, data["values"][:k].copy(), vectors, meta)

    # -- writing ---------------------------------------------------------------
    def save(self, operator_key: str, values: np.ndarray, vectors: np.ndarray, mass: np.ndarray,
             meta: dict, *, area_unit: float = 1.0, dim: int = 2) -> Path | None:
        """Store the pairs of the operator ``operator_key`` atomically; returns the path or None.

        The file key includes the vectors' dtype. A basis with fewer pairs than
        the cached one does not replace it. An unwritable folder (or a full disk)
        gives a :class:`CacheWarning` and returns None; the computation goes on
        uncached.
        """
        key = self.key_for(operator_key, vectors.dtype)
        path = self.directory / f"{key}.npz"
        k = int(values.shape[0])
        if path.exists():
            current = self._read(path, key, mass, vectors.dtype, warn=False)
            if current is not None and current["values"].shape[0] >= k:
                return path  # a valid file with at least as many pairs stays
        arrays = {
            "values": np.ascontiguousarray(values, dtype=np.float64),
            "vectors": np.asfortranarray(vectors),
            "mass": np.ascontiguousarray(mass, dtype=np.float64),
            # the operator's area_unit and dim, a record for readers of the file
            "scalars": np.array([area_unit, dim], dtype=np.float64),
        }
        text = json.dumps({a: b for a, b in meta.items() if a != "cache"})
        size = sum(a.nbytes for a in arrays.values()) + len(text) + 4096  # the file, nearly
        if size > self.max_bytes:
            if self.max_bytes > 0:
                warn(f"the eigenbasis ({size / 1e9:.2f} GB) is larger than the spectral cache's cap "
                     f"({_size(self.max_bytes)}, {self.cap_source}); it was not cached. Set MHW_CACHE_MAX "
                     f"to more (e.g. {int(2 * size / 1e9) + 1}GB) to keep it", CacheWarning)
            else:
                log.info("spectral cache: cap 0 (MHW_CACHE_MAX), nothing stored")
            return None
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            with atomic_path(path) as tmp:
                with open(tmp, "wb") as fh:
                    np.savez(fh, format_version=np.array(FORMAT_VERSION), key=np.array(key),
                             meta=np.array(text), checksum=np.array(_checksum(*arrays.values())),
                             **arrays)  # type: ignore[arg-type]  # numpy's stub: a key could be allow_pickle
        except OSError as exc:
            warn(
                f"could not write to the spectral cache {self.directory} ({exc.strerror or exc}); the "
                f"eigenbasis was computed but not cached. Set {remedy('cache_dir')} to a writable "
                f"folder, or pass {remedy('no_cache')}",
                CacheWarning,
            )
            return None
        log.info("spectral cache stored: %s (k=%d)", path.name, k)
        self.evict(keep=path)
        return path

    def _files(self) -> list[tuple[float, int, Path]]:
        """(last use, bytes, path) of the cached files; temporary files of writes are not listed."""
        out = []
        for p in self.directory.glob("*.npz"):
            if p.name.startswith("."):
                continue
            try:
                st = p.stat()
            except OSError:  # deleted by another process meanwhile
                continue
            out.append((max(st.st_mtime_ns, st.st_atime_ns) / 1e9, st.st_size, p))
        return out

    def evict(self, keep: Path | None = None) -> list[Path]:
        """Delete the files used least recently until the folder fits the cap; returns them.

        ``keep`` (the file just written) is deleted last of all, and only if it alone
        exceeds the cap. Files another process reads stay readable by it (POSIX).
        """
        if self.max_bytes == float("inf") or not self.directory.is_dir():
            return []
        files = sorted(self._files(), key=lambda f: (f[2] == keep, f[0]))
        total = sum(f[1] for f in files)
        removed = []
        for _, nbytes, p in files:
            if total <= self.max_bytes:
                break
            try:
                p.unlink()
                removed.append(p)
            except FileNotFoundError:  # another process evicted it first
                pass
            except OSError as exc:
                log.info("spectral cache: could not evict %s (%s)", p.name, exc)
                continue
            total -= nbytes
        if removed:
            log.info("spectral cache: evicted %d least recently used files to stay within %s",
                     len(removed), _size(self.max_bytes))
        return removed

    # -- housekeeping ----------------------------------------------------------
    def entries(self) -> list[CacheEntry]:
        """The cached eigenbases (files that cannot be read are skipped)."""
        out: list[CacheEntry] = []
        if not self.directory.is_dir():
            return out
        for p in sorted(self.directory.glob("*.npz")):
            if p.name.startswith("."):  # a temporary file of a write in progress
                continue
            try:
                with np.load(p, allow_pickle=False) as z:
                    vec_shape, vec_dtype = _npz_member_header(z, "vectors")
                out.append(CacheEntry(p, p.stem, vec_shape[0], vec_shape[1], vec_dtype,
                                      p.stat().st_size))
            except Exception:
                continue
        return out

    def info(self) -> CacheInfo:
        """The folder, the number of files and bytes used, and the entries."""
        entries = tuple(self.entries())
        return CacheInfo(self.directory, len(entries), int(sum(e.bytes for e in entries)), entries,
                         cap=self.max_bytes, cap_source=self.cap_source)

    def clear(self) -> int:
        """Delete every cached eigenbasis (and leftover temporary files); returns the count."""
        if not self.directory.is_dir():
            return 0
        removed = 0
        for p in set(self.directory.glob("*.npz")) | set(self.directory.glob(".*.tmp.npz")):
            try:
                p.unlink()
                removed += 1
            except FileNotFoundError:
                continue
            except OSError as exc:
                raise CacheError(f"could not delete {p} ({exc}); check the folder's permissions") from None
        return removed


def _touch(path: Path) -> None:
    """Mark a file as used now (its times), for the least-recently-used eviction; relatime
    mounts do not update the access time of every read."""
    now = time.time_ns()  # given explicitly: the kernel's own "now" is one clock tick coarse, and
    # two uses within a tick would tie and be evicted in the folder's order, not by use; another
    # user's file in a shared folder cannot be touched: its order stays
    with contextlib.suppress(OSError):
        os.utime(path, ns=(now, now))


def _check_arrays(data: dict, key: str, mass: np.ndarray, dtype: npt.DTypeLike) -> None:
    """ValueError naming what is wrong with a cache file's arrays for this key and mass."""
    version = int(data["format_version"])
    if version != FORMAT_VERSION:
        raise ValueError(f"format version {version}, expected {FORMAT_VERSION}")
    if str(data["key"]) != key:
        raise ValueError("it holds another key")
    values, vectors, stored_mass, scalars = data["values"], data["vectors"], data["mass"], data["scalars"]
    n = mass.shape[0]
    if values.ndim != 1 or vectors.shape != (n, values.shape[0]) or stored_mass.shape != (n,):
        raise ValueError(
            f"shapes values {values.shape}, vectors {vectors.shape}, mass {stored_mass.shape} "
            f"do not fit n={n}"
        )
    if vectors.dtype != np.dtype(dtype) or values.dtype != np.float64:
        raise ValueError(f"dtype {vectors.dtype}, expected {np.dtype(dtype)}")
    if scalars.shape != (2,):
        raise ValueError("scalars have the wrong shape")
    if _checksum(values, vectors, stored_mass, scalars) != str(data["checksum"]):
        raise ValueError("checksum mismatch (the file is damaged)")
    if not np.array_equal(stored_mass, mass):
        raise ValueError("its mass does not match the operator")


def _mapped_member(path: Path, z: Any, name: str) -> np.ndarray:
    """One member of an uncompressed npz as a read-only memory map (not read into memory).

    ``np.savez`` stores its members uncompressed, so a member's array is a contiguous run of
    the file after its zip and .npy headers; a compressed member is read the usual way.
    """
    import zipfile

    from numpy.lib import format as npformat

    info = z.zip.getinfo(f"{name}.npy")
    if info.compress_type != zipfile.ZIP_STORED:
        return z[name]
    with open(path, "rb") as fh:
        fh.seek(info.header_offset)
        local = fh.read(30)  # the local file header: its name and extra field lengths at 26 and 28
        start = info.header_offset + 30 + int.from_bytes(local[26:28], "little") + \
            int.from_bytes(local[28:30], "little")
        fh.seek(start)
        major, _ = npformat.read_magic(fh)
        reader = npformat.read_array_header_1_0 if major == 1 else npformat.read_array_header_2_0
        shape, fortran, dtype = reader(fh)
        offset = fh.tell()
    if dtype.hasobject:
        raise ValueError(f"{name} holds Python objects")
    return np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=shape, order="F" if fortran else "C")


def _npz_member_header(z: Any, name: str) -> tuple[tuple[int, ...], str]:
    """Shape and dtype of one npz member, read from its header only."""
    from numpy.lib import format as npformat

    with z.zip.open(f"{name}.npy") as fh:
        major, _ = npformat.read_magic(fh)
        reader = npformat.read_array_header_1_0 if major == 1 else npformat.read_array_header_2_0
        shape, _, dtype = reader(fh)
    return shape, str(dtype)


def resolve_cache(cache: bool | str | os.PathLike | SpectralCache | None) -> SpectralCache | None:
    """Turn the ``cache=`` argument of the public functions into a SpectralCache or None."""
    if cache is False or cache is None:
        return None
    if cache is True:
        return SpectralCache()
    if isinstance(cache, SpectralCache):
        return cache
    if isinstance(cache, (str, os.PathLike)):
        return SpectralCache(cache)
    raise InputTypeError(f"cache must be True, False, a folder path or a SpectralCache, got {cache!r}")
