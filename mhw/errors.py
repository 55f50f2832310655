"""The exception and warning hierarchy of mhw.

Every error that mhw raises on purpose derives from :class:`MhwError`, and every
message names the problem and what to do about it.
"""

from __future__ import annotations

__all__ = [
    "MhwError",
    "InputError",
    "InputTypeError",
    "OutputExistsError",
    "MeshError",
    "MeshIOError",
    "OperatorError",
    "SolverError",
    "CacheError",
    "MhwWarning",
    "CacheWarning",
    "MeshWarning",
    "warn",
]


class MhwError(Exception):
    """Root of all errors raised by mhw."""


class InputError(MhwError, ValueError):
    """An argument's value is not what the function takes (shape, range, NaN); the message says which.

    A ``ValueError``: almost every bad argument is a bad value (an array of the wrong shape,
    a negative scale). A wrong *type* is :class:`InputTypeError`, an ``InputError`` that is
    also a ``TypeError``, as Python's own conventions have it; ``except mhw.InputError``
    catches both.
    """


class InputTypeError(InputError, TypeError):
    """An argument is of the wrong type (a list where an mhw.Mesh is taken, ...)."""


class OutputExistsError(MhwError, FileExistsError):
    """The file to write exists and overwriting was not asked for."""


class MeshError(MhwError, ValueError):
    """The arrays given cannot be a mesh (shape, dtype, NaN, bad indices, ...)."""


class MeshIOError(MhwError, OSError):
    """A mesh file could not be read or written."""


class OperatorError(MhwError, ValueError):
    """The Laplace–Beltrami operator cannot be built on this mesh as asked."""


class SolverError(MhwError, RuntimeError):
    """The eigen-solver failed; the message says which remedy to try."""


class CacheError(MhwError, OSError):
    """The spectral cache cannot be used as asked."""


class MhwWarning(UserWarning):
    """Root of all warnings issued by mhw."""


class MeshWarning(MhwWarning):
    """The mesh is usable but troublesome (non-manifold, several components, ...)."""


class CacheWarning(MhwWarning):
    """A cache file was damaged or the cache folder is unusable; work goes on."""


def warn(message: str, category: type[Warning] = MhwWarning) -> None:
    """Issue a warning attributed to the caller's first line outside mhw.

    Python shows the source line a warning is attributed to; for a call that goes
    through several mhw functions a fixed ``stacklevel`` points into mhw's own
    code. This walks up to the user's line instead.
    """
    import os
    import sys
    import warnings

    package = os.path.dirname(os.path.abspath(__file__))
    frame, level = sys._getframe(1), 2  # stacklevel 1 would be this function itself
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(package + os.sep):
        frame, level = frame.f_back, level + 1
    warnings.warn(message, category, stacklevel=level)
