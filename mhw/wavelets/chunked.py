"""Transforms of many scales written into a Zarr store, a group of scales at a time.

A CWT of T scales of an (n, 3) signal is a (T, n, 3) array: 2.4 GB for 100 scales of a
million vertices. With ``store=`` (:func:`mhw.cwt`, :func:`mhw.dwt`) the scales are
computed in groups whose arrays fit :data:`GROUP_BYTES` and each group is written to the
store before the next is computed, so memory holds one group. The store is written in a
hidden folder beside the target and renamed onto it when complete: a reader never sees a
half-written store, and an existing one is not replaced unless ``overwrite=True``.

Every array mhw writes into Zarr (these stores and the batch's ``results.zarr``) is
chunked by :func:`chunk_shape`: chunks of megabytes (:data:`CHUNK_BYTES`), each a file on
a file system, so that a store holds a few files per array, not one per vertex.

Zarr is in the ``batch`` extra (``pip install "mhw[batch]"``).
"""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from mhw import _stop
from mhw.errors import InputError, OutputExistsError

if TYPE_CHECKING:
    import zarr

__all__ = ["CHUNK_BYTES", "GROUP_BYTES", "chunk_shape", "scale_groups", "ScaleStore"]

#: The most bytes of results one group of scales holds in memory.
GROUP_BYTES = 256 * 2**20
#: The bytes a Zarr chunk holds at most (before compression): a file of megabytes.
CHUNK_BYTES = 8 * 2**20


def chunk_shape(shape: tuple[int, ...], itemsize: int = 8, target: int = CHUNK_BYTES) -> tuple[int, ...]:
    """The chunks of an array of ``shape``: blocks of whole rows of at most ``target`` bytes.

    The array is cut along its first axis only as far as needed, in C order: a whole
    (n, 3) array is one chunk when it fits (a million vertices, 24 MB: three chunks of
    349,525 rows); a (T, n, 3) array of scales is cut into chunks of whole scales (as many
    as fit), and a single scale into rows only when one scale is larger than ``target``.
    A chunk's size is thus bounded by ``target``, and the count by the bytes, not the rows.
    """
    shape = tuple(int(s) for s in shape)
    budget = max(1, int(target) // max(1, int(itemsize)))  # elements per chunk
    chunks = []
    for i, size in enumerate(shape):
        inner = int(np.prod(shape[i + 1:], dtype=np.int64))
        if size * inner <= budget:  # the rest fits whole
            chunks += list(shape[i:])
            break
        if inner <= budget:  # a block of whole sub-arrays along this axis
            chunks += [budget // inner] + list(shape[i + 1:])
            break
        chunks.append(1)  # one sub-array is too large by itself: cut it further
    return tuple(max(1, c) for c in chunks)


def scale_groups(n_scales: int, per_scale_bytes: float, budget: float = GROUP_BYTES) -> list[slice]:
    """Consecutive groups of scales whose results fit ``budget`` bytes (at least one scale each)."""
    size = int(max(1, budget // max(per_scale_bytes, 1)))
    return [slice(i, min(i + size, n_scales)) for i in range(0, n_scales, size)]


class ScaleStore:
    """A Zarr group being written: arrays of shape (T, n[, c]) filled a group of scales at a time.

    Use as a context manager; on success the hidden folder is renamed onto ``path`` and
    :meth:`read` returns an array of the finished group (read-only). On an error nothing is left.
    """

    def __init__(self, path: str | os.PathLike, *, overwrite: bool = False) -> None:
        try:
            import zarr
        except ImportError:
            raise InputError('store= needs zarr: pip install "mhw[batch]"') from None
        self._zarr = zarr
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise OutputExistsError(f"{self.path} exists; pass overwrite=True to replace it")
        self.tmp = self.path.parent / f".{self.path.name}.partial-{os.getpid()}"
        self._group: zarr.Group | None = None

    def __enter__(self) -> ScaleStore:
        _stop.sweep(self.path.parent)  # the stores a process killed outright left half written here
        shutil.rmtree(self.tmp, ignore_errors=True)
        self._group = self._zarr.open_group(str(self.tmp), mode="w")
        return self

    @property
    def group(self) -> zarr.Group:
        """The hidden group being written (inside the ``with`` block only)."""
        if self._group is None:
            raise RuntimeError("ScaleStore writes inside a with block: `with ScaleStore(path) as store:`")
        return self._group

    def array(self, name: str, shape: tuple) -> zarr.Array:
        """An empty float64 array of ``shape`` (T, n, ...), in chunks of whole scales (:func:`chunk_shape`)."""
        return self.group.create_array(name, shape=shape, chunks=chunk_shape(shape, 8), dtype="float64")

    def put(self, name: str, value: npt.ArrayLike, attrs: dict | None = None) -> None:
        """A whole array (scales, bounds, a residual), in chunks of :func:`chunk_shape`."""
        arr = np.asarray(value)
        self.group.create_array(name, shape=arr.shape, dtype=arr.dtype,
                                chunks=chunk_shape(arr.shape, arr.itemsize))[...] = arr
        if attrs:
            self.group[name].attrs.update(attrs)

    def __exit__(self, kind: type[BaseException] | None, *_exc: object) -> None:
        if kind is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            return
        self.group.attrs["complete"] = True
        old = self.path.parent / f".{self.path.name}.old-{os.getpid()}"
        if self.path.exists():
            os.replace(self.path, old)
        os.replace(self.tmp, self.path)
        with contextlib.suppress(OSError):
            shutil.rmtree(old)

    def read(self, name: str) -> zarr.Array:
        """The array ``name`` of the finished store, read-only (after the ``with`` block)."""
        return self._zarr.open_array(str(self.path), path=name, mode="r")
