"""How many cores mhw may use: the process's CPU affinity, and the counts the environment asks for.

One place for the slicing workers (``MHW_WORKERS``), the eigen-free recurrence's threads
(``MHW_THREADS``) and the batch's local cluster; it imports nothing else of mhw.
"""

from __future__ import annotations

import os

from mhw.errors import InputError


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the system has one), at least 1."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def requested_count(env: str) -> int | None:
    """The whole number (at least 1) the environment variable ``env`` asks for, None if unset."""
    value = os.environ.get(env)
    if value is None:
        return None
    try:
        return max(1, int(value))
    except ValueError:
        raise InputError(f"{env} must be a whole number, got {value!r}") from None
