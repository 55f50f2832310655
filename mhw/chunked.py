"""Transforms of many scales written into a Zarr store, a group of scales at a time.

A CWT of T scales of an (n, 3) signal is a (T, n, 3) array: 2.4 GB for 100 scales of a
million vertices. With ``store=`` (:func:`mhw.cwt`, :func:`mhw.dwt`) the scales are
computed in groups whose arrays fit :data:`GROUP_BYTES` and each group is written to the
store before the next is computed, so memory holds one group. The store is written in a
hidden folder beside the target and renamed onto it when complete: a reader never sees a
half-written store, and an existing one is not replaced unless ``overwrite=True``.

Zarr is in the ``batch`` extra (``pip install "mhw[batch]"``).
"""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path

import numpy as np

from mhw.errors import InputError, OutputExistsError

__all__ = ["GROUP_BYTES", "scale_groups", "ScaleStore"]

#: The most bytes of results one group of scales holds in memory.
GROUP_BYTES = 256 * 2**20


def scale_groups(n_scales: int, per_scale_bytes: float, budget: float = GROUP_BYTES) -> list[slice]:
    """Consecutive groups of scales whose results fit ``budget`` bytes (at least one scale each)."""
    size = int(max(1, budget // max(per_scale_bytes, 1)))
    return [slice(i, min(i + size, n_scales)) for i in range(0, n_scales, size)]


class ScaleStore:
    """A Zarr group being written: arrays of shape (T, n[, c]) filled a group of scales at a time.

    Use as a context manager; on success the hidden folder is renamed onto ``path`` and
    :meth:`open` returns the finished group (read-only). On an error nothing is left.
    """

    def __init__(self, path, *, overwrite: bool = False) -> None:
        try:
            import zarr
        except ImportError:
            raise InputError('store= needs zarr: pip install "mhw[batch]"') from None
        self._zarr = zarr
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise OutputExistsError(f"{self.path} exists; pass overwrite=True to replace it")
        self.tmp = self.path.parent / f".{self.path.name}.partial-{os.getpid()}"
        self.group = None

    def __enter__(self) -> ScaleStore:
        shutil.rmtree(self.tmp, ignore_errors=True)
        self.group = self._zarr.open_group(str(self.tmp), mode="w")
        return self

    def array(self, name: str, shape: tuple, chunk_rows: int = 2**18):
        """An empty float64 array of ``shape`` (T, n, ...), chunked one scale × chunk_rows rows."""
        chunks = (1, min(shape[1], chunk_rows)) + tuple(shape[2:])
        return self.group.create_array(name, shape=shape, chunks=chunks, dtype="float64")

    def put(self, name: str, value, attrs: dict | None = None) -> None:
        """A small array stored whole (scales, bounds, a residual)."""
        arr = np.asarray(value)
        self.group.create_array(name, shape=arr.shape, dtype=arr.dtype)[...] = arr
        if attrs:
            self.group[name].attrs.update(attrs)

    def __exit__(self, kind, *_exc) -> None:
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

    def open(self):
        return self._zarr.open_group(str(self.path), mode="r")
