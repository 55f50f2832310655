"""Where mhw's figures can be drawn: a desktop display (:func:`display_problem`), a Jupyter kernel
(:func:`in_jupyter`), VTK's EGL window where there is no display (:func:`headless_rendering`), and
a quiet set-up of pyvista's Jupyter backend (no download of VTK's WebAssembly build, no line of its
set-up in the notebook). :mod:`mhw.ui.plot` and the viewer read them.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator
from typing import Any

__all__ = ["display_problem", "in_jupyter", "headless_rendering", "quiet_wasm_setup", "x_display_opens"]


@contextlib.contextmanager
def headless_rendering() -> Iterator[None]:
    """On a Linux machine without a display (:func:`display_problem`), create the render window for
    EGL directly.

    VTK's default window first tries X and prints "bad X server connection" on every
    render before it falls back to EGL; asking for EGL at once is the same picture
    without the noise. The variable is set only while mhw creates a plotter, so that
    neither the user's choice nor a child process with a display is affected.
    """
    key = "VTK_DEFAULT_OPENGL_WINDOW"
    if key in os.environ or display_problem() is None:
        yield
        return
    os.environ[key] = "vtkEGLRenderWindow"
    try:
        yield
    finally:
        os.environ.pop(key, None)


#: The empty folder mhw points trame-vtklocal at (see :func:`_no_wasm_download`).
_NO_WASM_DIR = os.path.join(tempfile.gettempdir(), "mhw-no-vtk-wasm")


def _no_wasm_download() -> None:
    """Keep pyvista's Jupyter backend from downloading VTK's WebAssembly build at run time.

    trame-pyvista (the ``notebook`` extra) requires trame-vtklocal and enables it in every
    Jupyter session; it then fetches a VTK WebAssembly bundle from the web, for a "wasm"
    rendering mode that mhw does not use. Offline the fetch fails with a traceback in the
    notebook. trame-vtklocal copies from ``VTK_WASM_DIR_OVERRIDE`` instead when that folder
    exists, so mhw points it at an empty folder of its own, unless the variable is set.
    """
    if "VTK_WASM_DIR_OVERRIDE" in os.environ:
        return
    folder = _NO_WASM_DIR
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError:
        return
    os.environ["VTK_WASM_DIR_OVERRIDE"] = folder


def quiet_wasm_setup() -> None:
    """Keep trame-vtklocal's "Using wasm_dir: <mhw's empty folder>" line out of the notebook.

    trame-vtklocal prints that line (twice: wasm32 and wasm64) when the first figure of a
    kernel starts the trame server. The folder is mhw's own empty one, so the line tells
    the user nothing; its set-up runs with standard output captured. Only in a Jupyter
    kernel (where trame-pyvista enables the module), and only if trame-vtklocal is installed;
    :func:`new_plotter` calls it, so that ``import mhw`` does not import trame (slow to import).
    """
    if "ipykernel" not in sys.modules or os.environ.get("VTK_WASM_DIR_OVERRIDE") != _NO_WASM_DIR:
        return
    try:
        from trame_vtklocal import module
    except Exception:  # not installed (or broken): nothing prints the line
        return
    register = module.register_wasm
    if getattr(register, "_mhw_quiet", False):
        return

    def quiet_register(*args: Any, **kwargs: Any) -> Any:
        import io

        with contextlib.redirect_stdout(io.StringIO()):
            return register(*args, **kwargs)

    vars(quiet_register)["_mhw_quiet"] = True  # the mark that getattr above reads
    module.register_wasm = quiet_register


_no_wasm_download()


def in_jupyter() -> bool:
    """True inside a Jupyter (IPython) kernel."""
    shell = sys.modules.get("IPython")
    if shell is None:
        return False
    ip = shell.get_ipython()
    return ip is not None and hasattr(ip, "kernel")


def display_problem() -> str | None:
    """Why no desktop window can open here, or None where one can: on Linux a Wayland display, or an
    X display that accepts a connection (``XOpenDisplay`` of libX11, where libX11 loads; a DISPLAY
    naming a server that is not there would otherwise give VTK's "bad X server connection" and a
    window that never opens)."""
    if not sys.platform.startswith("linux") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    display = os.environ.get("DISPLAY")
    if not display:
        return "DISPLAY is not set"
    if not x_display_opens(display):
        return f"no X server answers at DISPLAY={display}"
    return None


def x_display_opens(display: str) -> bool:
    """Whether libX11 opens ``display`` (True where libX11 cannot be loaded: VTK then decides)."""
    import ctypes
    import ctypes.util

    try:
        x11 = ctypes.CDLL(ctypes.util.find_library("X11") or "libX11.so.6")
    except OSError:
        return True
    x11.XOpenDisplay.argtypes, x11.XOpenDisplay.restype = [ctypes.c_char_p], ctypes.c_void_p
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = x11.XOpenDisplay(display.encode())
    if not handle:
        return False
    x11.XCloseDisplay(handle)
    return True
