"""The spectral cache: eigenbases on disk, keyed by content, written atomically.

One file per operator, ``<key>.npz``, where the key is a SHA-256 of the mesh
arrays, every operator parameter, the vector dtype and the file-format
version (never a file name or a time). A file holds plain arrays (no pickles)
and a checksum over them; a file that is truncated, damaged, of another format
version or inconsistent with the operator is reported with a
:class:`~mhw.CacheWarning` and recomputed, never returned.

A request for ``k`` pairs is served from any cached file with at least ``k``
pairs (its prefix; the file keeps all of its pairs). A larger ``k`` is computed
and replaces the file.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mhw._files import atomic_path
from mhw.errors import CacheError, CacheWarning, InputTypeError, warn

__all__ = ["SpectralCache", "CacheEntry", "CacheInfo", "StoredBasis", "default_cache_dir", "resolve_cache",
           "FORMAT_VERSION"]

log = logging.getLogger("mhw")

#: Bumped whenever the file layout or the meaning of a field changes.
FORMAT_VERSION = 1
_FIELDS = ("format_version", "key", "values", "vectors", "mass", "scalars", "meta", "checksum")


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
        h.update(memoryview(np.ascontiguousarray(a.T if a.ndim == 2 else a)).cast("B"))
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
    """What :meth:`SpectralCache.info` reports: the folder, its files and their bytes."""

    directory: Path
    files: int
    bytes: int
    entries: tuple[CacheEntry, ...]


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
    """

    def __init__(self, directory: str | os.PathLike | None = None) -> None:
        self.directory = Path(directory).expanduser() if directory is not None else default_cache_dir()

    def __repr__(self) -> str:
        return f"SpectralCache({str(self.directory)!r})"

    # -- keys ------------------------------------------------------------------
    @staticmethod
    def key_for(operator_key: str, dtype) -> str:
        """The file key of the eigenbasis of the operator ``operator_key`` stored as ``dtype``."""
        h = hashlib.sha256()
        h.update(f"mhw-eigenbasis-v{FORMAT_VERSION}|{operator_key}|{np.dtype(dtype).str}".encode())
        return h.hexdigest()

    # -- reading ---------------------------------------------------------------
    def _read(self, path: Path, key: str, mass: np.ndarray, dtype, warn: bool = True) -> dict | None:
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

    def has(self, operator_key: str, k: int, dtype=np.float64) -> bool:
        """Whether a file with at least ``k`` pairs of this operator is cached (from its header only)."""
        path = self.directory / f"{self.key_for(operator_key, dtype)}.npz"
        try:
            with np.load(path, allow_pickle=False) as z:
                return _npz_member_header(z, "vectors")[0][1] >= k
        except Exception:  # missing or unreadable: not usable as it is
            return False

    def load(self, operator_key: str, mass: np.ndarray, k: int, dtype=np.float64) -> StoredBasis | None:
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
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            with atomic_path(path) as tmp:
                with open(tmp, "wb") as fh:
                    np.savez(fh, format_version=np.array(FORMAT_VERSION), key=np.array(key),
                             meta=np.array(text), checksum=np.array(_checksum(*arrays.values())),
                             **arrays)
        except OSError as exc:
            warn(
                f"could not write to the spectral cache {self.directory} ({exc}); the "
                "eigenbasis was computed but not cached. Set MHW_CACHE_DIR to a writable "
                "folder, or pass cache=False",
                CacheWarning,
            )
            return None
        log.info("spectral cache stored: %s (k=%d)", path.name, k)
        return path

    # -- housekeeping ----------------------------------------------------------
    def entries(self) -> list[CacheEntry]:
        """The cached eigenbases (files that cannot be read are skipped)."""
        out = []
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
        return CacheInfo(self.directory, len(entries), int(sum(e.bytes for e in entries)), entries)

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


def _check_arrays(data: dict, key: str, mass: np.ndarray, dtype) -> None:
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


def _mapped_member(path: Path, z, name: str) -> np.ndarray:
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


def _npz_member_header(z, name: str) -> tuple[tuple[int, ...], str]:
    """Shape and dtype of one npz member, read from its header only."""
    from numpy.lib import format as npformat

    with z.zip.open(f"{name}.npy") as fh:
        major, _ = npformat.read_magic(fh)
        reader = npformat.read_array_header_1_0 if major == 1 else npformat.read_array_header_2_0
        shape, _, dtype = reader(fh)
    return shape, str(dtype)


def resolve_cache(cache) -> SpectralCache | None:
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
