"""Sizes in bytes as people write them ("500MB", "2G", "1.5GiB"): the one reader of mhw."""

from __future__ import annotations

import re

from mhw.errors import InputError

__all__ = ["parse_size", "UNLIMITED"]

_UNITS = {"": 1, "K": 1e3, "M": 1e6, "G": 1e9, "T": 1e12, "P": 1e15,
          "KI": 2**10, "MI": 2**20, "GI": 2**30, "TI": 2**40, "PI": 2**50}
#: The words a size may be to mean "no limit".
UNLIMITED = ("none", "unlimited", "inf", "off")


def parse_size(text: str | float | int, name: str, *, unit: bool = False, error: type[Exception] = InputError,
               hint: str = "") -> float:
    """Bytes from ``"500MB"``, ``"2G"``, ``"1.5GiB"``, ``"123456"`` (decimal K, M, G, T, P; binary
    with ``i``); ``inf`` for one of :data:`UNLIMITED`. The one reader of a size in mhw: the
    memory limit (``MHW_MEMORY_LIMIT``), the cache's cap (``MHW_CACHE_MAX``), the batch's
    ``memory_limit`` and the command line's ``--memory-limit``.

    ``unit``: a bare number is refused (where bytes would surely be a slip: "4" for 4 GB).
    Anything else raises ``error`` naming ``name`` and giving examples (and ``hint``).
    """
    t = str(text).strip()
    if t.lower() in UNLIMITED:
        return float("inf")
    m = re.fullmatch(r"([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgGtTpP][iI]?)?([bB]?)", t)
    if m is None or (unit and not (m.group(2) or m.group(3))):
        raise error(f"{name} must be a size such as 500MB, 2GB or 1.5GiB{hint}, got {text!r}")
    return float(m.group(1)) * _UNITS[(m.group(2) or "").upper()]
