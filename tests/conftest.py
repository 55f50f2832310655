"""Shared fixtures: the real meshes of ../shared/meshes and a private spectral cache."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import pytest

import mhw


def pytest_configure(config):
    """A run started in the background of a non-interactive shell (``cmd &``) inherits SIGINT ignored,
    one under ``nohup`` SIGHUP, and so would every process it starts: Python then installs no
    KeyboardInterrupt, mhw rightly leaves an ignored signal ignored, and the tests of Ctrl-C and of a
    hang-up (tests/test_stop.py, tests/batch) would see a command that is not stopped. Give this
    process, and so its children, the default handling back (tests/test_stop.py's nohup test ignores
    SIGHUP in its own command)."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    for sig in (signal.SIGHUP, signal.SIGTERM):
        if signal.getsignal(sig) is signal.SIG_IGN:
            signal.signal(sig, signal.SIG_DFL)
    _one_blas_thread_per_xdist_worker()


def _one_blas_thread_per_xdist_worker() -> None:
    """Under pytest-xdist (README's ``-n 2``), each worker's BLAS runs one thread: two workers with a
    thread per core each would put four threads on the two cores, and dense LAPACK then slows down
    several-fold. The processes the tests start inherit it. mhw's own parallelism (the slicing
    workers, the eigen-free recurrence's threads) is left as it is, and so are serial runs."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")  # numpy's BLAS, already loaded
    for name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # and that of the processes tests start
        os.environ[name] = "1"

REPO = Path(__file__).resolve().parents[1]


def data_dir() -> Path:
    """The shared meshes: :func:`mhw.data.data_dir` (MHW_DATA_DIR, or ../shared/meshes)."""
    folder = mhw.data.data_dir()
    if folder is None:
        raise FileNotFoundError("the shared meshes were not found; set MHW_DATA_DIR to their folder")
    return folder


def bumpy_sphere(level: int, amplitude: float) -> mhw.Mesh:
    """An icosphere with smooth bumps of relative height ``amplitude``: closed, curved, not symmetric."""
    s = mhw.shapes.icosphere(level)
    v = s.vertices * (1 + amplitude * np.sin(3 * s.vertices[:, [0]]) * np.cos(2 * s.vertices[:, [1]]))
    return mhw.Mesh(v, s.faces)


def mesh_path(name: str) -> Path:
    path = data_dir() / name
    if not path.is_file():
        raise FileNotFoundError(
            f"test mesh {path} not found; set MHW_DATA_DIR to the folder of the shared meshes"
        )
    return path


def copy_meshes(folder: Path, names) -> Path:
    """A new folder of byte copies of the named shared meshes (the batch's inputs)."""
    import shutil

    folder.mkdir()
    for name in names:
        shutil.copy(mesh_path(name), folder / name)
    return folder


@pytest.fixture(autouse=True)
def private_cache(tmp_path_factory, monkeypatch):
    """Every test uses its own spectral cache folder, never the user's."""
    folder = tmp_path_factory.mktemp("cache")
    monkeypatch.setenv("MHW_CACHE_DIR", str(folder))
    monkeypatch.setenv("MHW_PROGRESS", "0")
    return folder


@pytest.fixture(scope="session")
def load():
    """Load a shared mesh by file name (cached per session)."""
    store: dict[str, mhw.Mesh] = {}

    def _load(name: str) -> mhw.Mesh:
        if name not in store:
            store[name] = mhw.load_mesh(mesh_path(name))
        return store[name]

    return _load


@pytest.fixture(scope="session")
def session_cache(tmp_path_factory):
    """A spectral cache shared by the tests of one session (for bases several tests use)."""
    return mhw.spectral.SpectralCache(tmp_path_factory.mktemp("session-cache"))
