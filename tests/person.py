"""Helpers for tests that act like a person: a virtual display, a mouse and keyboard, a browser.

They fail with the reason when a tool is missing (``.ci/run`` installs Xvfb, xdotool,
ImageMagick, Chromium and chromedriver); they never skip. Screenshots go to
``person-shots/<test name>/`` in the repository (ignored by git) so that a person can look.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def require(*tools: str) -> None:
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        raise AssertionError(
            f"this test acts like a person and needs {', '.join(missing)}; install them "
            "(apt-get install xvfb xdotool imagemagick chromium chromium-driver), as .ci/run does")


def shots_dir(name: str) -> Path:
    folder = REPO / "person-shots" / re.sub(r"[^A-Za-z0-9_.-]+", "_", name)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


@contextlib.contextmanager
def virtual_display(size: str = "1280x1024x24"):
    """An Xvfb display of its own (a free number chosen by Xvfb); yields the DISPLAY string once an X
    client opens it (Xvfb's own output in the failure otherwise)."""
    from mhw.ui.display import x_display_opens

    require("Xvfb", "xdotool", "import")
    read, write = os.pipe()
    with tempfile.TemporaryFile() as log:
        proc = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", size, "-nolisten", "tcp"],
                                pass_fds=(write,), stdout=log, stderr=log)
        os.close(write)
        try:
            with os.fdopen(read) as fh:
                number = fh.readline().strip()
            end = time.monotonic() + 30
            while number and proc.poll() is None and not x_display_opens(f":{number}") \
                    and time.monotonic() < end:
                time.sleep(0.1)
            if not number or proc.poll() is not None or not x_display_opens(f":{number}"):
                log.seek(0)
                raise AssertionError(f"Xvfb did not start (display {number or 'none'}, exit {proc.poll()}): "
                                     f"{log.read().decode(errors='replace')[-2000:]}")
            yield f":{number}"
        finally:
            proc.terminate()
            proc.wait(10)


def unserved_display() -> str:
    """A DISPLAY no X server answers at here (no socket of that number)."""
    number = next(n for n in range(987, 1100) if not Path(f"/tmp/.X11-unix/X{n}").exists())
    return f":{number}"


class Desktop:
    """xdotool and ImageMagick on one display: what a person's mouse, keyboard and eyes do."""

    def __init__(self, display: str, shots: Path) -> None:
        self.display, self.shots = display, shots
        self.env = {**os.environ, "DISPLAY": display}

    def xdotool(self, *args, pause: float = 1.0) -> str:
        out = subprocess.run(["xdotool", *map(str, args)], env=self.env, capture_output=True,
                             text=True, timeout=30)
        time.sleep(pause)
        return out.stdout

    def wait_for_window(self, proc: subprocess.Popen, timeout: float = 180) -> dict:
        """The first visible window's geometry, once it has been drawn."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if proc.poll() is not None:
                raise AssertionError(f"the program exited with status {proc.returncode} before "
                                     "its window opened")
            ids = self.xdotool("search", "--onlyvisible", "--name", ".", pause=0).split()
            if ids:
                time.sleep(2)  # the first frame
                geo = self.xdotool("getwindowgeometry", "--shell", ids[0], pause=0)
                return {k: int(v) for k, v in (line.split("=") for line in geo.split()) if k != "SCREEN"}
            time.sleep(0.5)
        raise AssertionError("no window appeared")

    def click(self, x, y) -> None:
        self.xdotool("mousemove", x, y, "click", "1")

    def drag(self, x0, y0, x1, y1, steps: int = 5) -> None:
        args = ["mousemove", x0, y0, "mousedown", "1"]
        for s in range(1, steps + 1):
            args += ["mousemove", int(x0 + (x1 - x0) * s / steps), int(y0 + (y1 - y0) * s / steps)]
        self.xdotool(*args, "mouseup", "1")

    def key(self, x, y, key: str) -> None:
        self.xdotool("mousemove", x, y, "key", key)

    def screenshot(self, name: str) -> np.ndarray:
        path = self.shots / f"{name}.png"
        subprocess.run(["import", "-window", "root", str(path)], env=self.env, check=True, timeout=30)
        from PIL import Image

        return np.asarray(Image.open(path).convert("RGB"), dtype=np.int16)


def changed(a: np.ndarray, b: np.ndarray, threshold: int = 30) -> int:
    """How many pixels differ clearly between two screenshots."""
    assert a.shape == b.shape, f"screenshots of different sizes: {a.shape} and {b.shape}"
    return int((np.abs(a - b).max(axis=2) > threshold).sum())


def colourful(img: np.ndarray) -> int:
    """How many pixels are clearly coloured (not white, grey or black)."""
    return int(((img.max(axis=2) - img.min(axis=2)) > 60).sum())


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def jupyter_lab(folder: Path, env: dict):
    """JupyterLab on the loopback, serving ``folder``; yields its base URL with the token."""
    import secrets
    import sys
    import urllib.request

    port, token = free_port(), secrets.token_hex(16)
    with open(folder / "jupyter-server.log", "w") as log:
        proc = subprocess.Popen(
            [sys.executable, "-m", "jupyter", "lab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
             f"--IdentityProvider.token={token}", "--LabApp.expose_app_in_browser=True", "--allow-root",
             "--ServerApp.open_browser=False"],
            cwd=folder, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            url = f"http://127.0.0.1:{port}"
            end = time.monotonic() + 120
            while True:
                if proc.poll() is not None:
                    raise AssertionError(f"jupyter lab exited ({proc.returncode}); "
                                         f"see {folder}/jupyter-server.log")
                try:
                    urllib.request.urlopen(f"{url}/api/status?token={token}", timeout=5).read()
                    break
                except OSError:
                    if time.monotonic() > end:
                        raise AssertionError("jupyter lab did not answer within 2 minutes") from None
                    time.sleep(0.5)
            yield url, token
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


def chromium():
    """Headless Chromium through Selenium, rendering WebGL without a GPU (SwiftShader)."""
    require("chromium", "chromedriver")
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    opts = Options()
    for flag in ("--headless=new", "--no-sandbox", "--window-size=1400,1400", "--use-gl=angle",
                 "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--no-first-run", "--disable-dev-shm-usage"):
        opts.add_argument(flag)
    opts.binary_location = shutil.which("chromium")
    return webdriver.Chrome(options=opts, service=Service(executable_path=shutil.which("chromedriver")))


def png_array(data: bytes) -> np.ndarray:
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), dtype=np.int16)
