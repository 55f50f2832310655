"""The kinds of value a task's parameters take, each read from command-line text and checked in Python.

A :class:`Kind` is one vocabulary for both surfaces: ``parse(text)`` reads a flag's value and
raises ``ValueError("takes ...")`` in the flag's words (the command line prefixes the flag);
``check(value, name)`` checks a Python argument and returns it in the plain form the batch
stores as JSON, or raises :class:`mhw.InputError` naming the argument. :mod:`mhw.apps.tasks`
gives every parameter of every task one of these kinds.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import NoReturn, TypeGuard

import numpy as np

from mhw.errors import InputError

__all__ = ["Kind", "SCALES", "GAINS", "POSITIVE", "AMOUNT", "WHOLE", "THRESHOLD", "EXAGGERATE",
           "ACCURACY_KIND", "FLAG", "DTYPE", "CACHE", "choice", "real", "scales_text"]


@dataclass(frozen=True)
class Kind:
    """How a parameter's value is read from a flag (``parse``) and checked in Python (``check``)."""

    parse: Callable[[str], object]
    check: Callable[[object, str], object]
    metavar: str | None = None
    choices: tuple[str, ...] | None = None


def real(x: object) -> TypeGuard[int | float | np.integer | np.floating]:
    """A finite real number (not a bool, not a string)."""
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
        return False
    return bool(np.isfinite(x))


def _shown(x: object) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def scales_text(values: Iterable[float]) -> str:
    """Scales as a flag writes them: ``10,40,160``."""
    return ",".join(f"{t:g}" for t in values)


# -- command-line text ------------------------------------------------------------------


def _number(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise ValueError(f"{text!r} is not a number") from None
    if not np.isfinite(x):
        raise ValueError(f"takes a finite number, got {text!r}")
    return x


def _numbers(text: str, what: str, example: str) -> tuple[float, ...]:
    items = [x.strip() for x in text.split(",")]
    if not text.strip() or any(not x for x in items):
        empty = " (an empty value)" if text.strip() else ""
        raise ValueError(f"takes {what}, e.g. {example}; got {text!r}{empty}")
    values = []
    for x in items:
        try:
            values.append(_number(x))
        except ValueError:
            raise ValueError(f"takes {what}, e.g. {example}; got {text!r} ({x!r} is not a finite number)") \
                from None
    return tuple(values)


_SCALES_WHAT = "comma-separated finite positive scales t (normalized units)"


def _parse_scales(text: str) -> tuple[float, ...]:
    values = _numbers(text, _SCALES_WHAT, "10,40,160")
    bad = [x for x in values if not x > 0]
    if bad:
        raise ValueError(f"takes {_SCALES_WHAT}, e.g. 10,40,160; got {text!r} ({bad[0]:g} is not positive)")
    return values


def _parse_gains(text: str) -> tuple[float, ...]:
    return _numbers(text, "comma-separated finite numbers, one gain per band", "2,1,1,1")


def _parse_positive(text: str) -> float:
    x = _number(text)
    if not x > 0:
        raise ValueError(f"takes a finite number > 0, got {text!r}")
    return x


def _parse_whole(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"takes a positive integer (1, 2, ...), got {text!r}")
    return n


def _parse_threshold(text: str) -> str | float:
    if text.strip().lower() == "mean":
        return "mean"
    try:
        return _number(text)
    except ValueError:
        raise ValueError(f"takes 'mean' (the paper's) or a finite number, got {text!r}") from None


def _parse_exaggerate(text: str) -> tuple[int, float]:
    band, _, factor = text.partition(":")
    try:
        b = int(band)
        f = _number(factor) if factor else 2.0
    except ValueError:
        b, f = -1, 0.0  # refused below
    if b < 0:
        raise ValueError(f"takes BAND:FACTOR (band 0 is the finest, FACTOR a finite number), e.g. 1:3; "
                         f"got {text!r}")
    return b, f


def _parse_accuracy(text: str) -> float:
    x = _number(text)
    if not 0 < x < 1:
        raise ValueError(f"takes a relative accuracy between 0 and 1, e.g. 1e-3; got {text!r}")
    return x


# -- Python values -----------------------------------------------------------------------


def _sequence(value: object, name: str) -> tuple[float, ...]:
    try:
        values = np.asarray(value, dtype=float)
    except (ValueError, TypeError):
        raise InputError(f"{name} must be numbers (for example 5,10,20), got {value!r}") from None
    if values.ndim > 1:
        raise InputError(f"{name} must be one number per scale (a sequence), got an array of shape {values.shape}")
    out = tuple(float(x) for x in np.atleast_1d(values))
    if not out:
        raise InputError(f"{name} is empty; give one number or more (for example 5,10,20)")
    return out


def _numbers_check(good: Callable[[float], bool], words: str) -> Callable[[object, str], tuple[float, ...] | None]:
    """The check of a sequence of numbers each ``good``, named in ``words`` when one is not."""

    def check(value: object, name: str) -> tuple[float, ...] | None:
        if value is None:
            return None
        out = _sequence(value, name)
        if not all(good(x) for x in out):
            raise InputError(f"{name} must be {words}, got {','.join(map(_shown, out))}")
        return out

    return check


_check_scales = _numbers_check(lambda t: bool(np.isfinite(t) and t > 0), "finite and positive")
_check_gains = _numbers_check(lambda g: bool(np.isfinite(g)), "finite numbers")


def _check_positive(value: object, name: str) -> float:
    if not (real(value) and value > 0):
        raise InputError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def _check_amount(value: object, name: str) -> float | None:
    if value is None:
        return None
    if not (real(value) and value > 0):
        raise InputError(f"{name} must be a finite amount > 0, got {value!r}")
    return float(value)


def whole(value: object, name: str, least: int = 1) -> int | None:
    """``value`` as an int when it is None or a whole number ≥ ``least`` (an InputError naming ``name``)."""
    return None if value is None else _whole(value, name, least)


def _whole(value: object, name: str, least: int) -> int:
    """``value`` as an int when it is a whole number ≥ ``least`` (an InputError naming ``name``)."""
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < least:
        what = "a positive whole number" if least == 1 else f"a whole number ≥ {least}"
        raise InputError(f"{name} must be {what}, got {value!r}")
    return int(value)


def _check_threshold(value: object, name: str) -> str | float | None:
    if value is None:
        return None
    if value == "mean":
        return "mean"
    if not real(value):
        raise InputError(f"{name} must be 'mean' or a finite number, got {value!r}")
    return float(value)


def _check_exaggerate(value: object, name: str) -> tuple[int, float] | None:
    if value is None:
        return None
    try:
        band, factor = tuple(value) if isinstance(value, Iterable) else (value,)
    except (ValueError, TypeError):
        raise InputError(f"{name} must be (band, factor), for example (2, 3.0), got {value!r}") from None
    if isinstance(band, (float, np.floating)) and float(band).is_integer():
        band = int(band)
    number = _whole(band, "the exaggerated band", 0)
    if not real(factor):
        raise InputError(f"the exaggeration factor must be a finite number, got {factor!r}")
    return number, float(factor)


def _check_accuracy(value: object, name: str) -> float:
    if not (real(value) and 0 < value < 1):
        raise InputError(f"{name} must be a number in (0, 1), such as 1e-3; got {value!r}")
    return float(value)


def _check_flag(value: object, name: str) -> bool:
    if not isinstance(value, bool):
        raise InputError(f"{name} must be True or False, got {value!r}")
    return value


def _check_dtype(value: object, name: str) -> str:
    return _one_of(("float32", "float64"), value, f"{name} must be 'float32' or 'float64', got {value!r}")


def _check_cache(value: object, name: str) -> bool | str | None:
    if isinstance(value, bool) or value is None:
        return value
    try:
        return str(value.directory) if hasattr(value, "directory") else str(value)
    except TypeError:
        raise InputError(f"{name} must be True, False or a folder, got {value!r}") from None


def _no_text(text: str) -> NoReturn:  # pragma: no cover - a kind given by a switch, never by a value
    raise ValueError("takes no value")


def _one_of(options: tuple[str, ...], value: object, refusal: str) -> str:
    """The option ``value`` equals, or an InputError saying ``refusal``."""
    for option in options:
        if value == option:
            return option
    raise InputError(refusal)


def choice(options: tuple[str, ...]) -> Kind:
    """One of ``options`` (argparse lists them on the command line)."""

    def check(value: object, name: str) -> str:
        return _one_of(options, value, f"unknown {name} {value!r}; choose one of {', '.join(options)}")

    def parse(text: str) -> str:
        if text not in options:
            raise ValueError(f"takes one of {', '.join(options)}, got {text!r}")
        return text

    return Kind(parse, check, choices=tuple(options))


SCALES = Kind(_parse_scales, _check_scales, "T1,T2,...")
GAINS = Kind(_parse_gains, _check_gains, "G1,G2,...")
POSITIVE = Kind(_parse_positive, _check_positive)
AMOUNT = Kind(_parse_positive, _check_amount, "A")
WHOLE = Kind(_parse_whole, whole)
THRESHOLD = Kind(_parse_threshold, _check_threshold)
EXAGGERATE = Kind(_parse_exaggerate, _check_exaggerate, "BAND:FACTOR")
ACCURACY_KIND = Kind(_parse_accuracy, _check_accuracy, "EPS")
FLAG = Kind(_no_text, _check_flag)
DTYPE = Kind(_no_text, _check_dtype)
CACHE = Kind(_no_text, _check_cache)
