"""mhw.data: the shipped samples, and the real meshes read from MHW_DATA_DIR or downloaded once.

The downloads come from a local HTTP server on 127.0.0.1 serving the shared meshes (or a changed
copy of one); the expected hashes and sizes are those of ../shared/meshes/README.md.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import http.server
import re
import shutil
import threading
from pathlib import Path

import numpy as np
import pytest
from conftest import data_dir

import mhw
from mhw.errors import MeshIOError
from mhw.mesh import data

SHARED = data_dir()  # before a test points MHW_DATA_DIR elsewhere


@contextlib.contextmanager
def serve(folder: Path):
    """An HTTP server on 127.0.0.1 serving ``folder``; yields (base URL, list of the paths asked for)."""
    asked: list[str] = []

    class Handler(http.server.SimpleHTTPRequestHandler):
        def log_message(self, format, *args):
            asked.append(self.path)

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Handler, directory=str(folder)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/", asked
    finally:
        server.shutdown()
        server.server_close()
        thread.join()


def readme_hashes() -> dict[str, str]:
    """name -> SHA-256 as the shared meshes' README lists them."""
    text = (SHARED / "README.md").read_text()
    return {m.group(2): m.group(1) for m in re.finditer(r"^([0-9a-f]{64})\s+(\S+)\.obj$", text, re.M)}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def elsewhere(tmp_path, monkeypatch):
    """No shared meshes at hand (MHW_DATA_DIR an empty folder) and a fresh user cache folder."""
    empty = tmp_path / "no-meshes"
    empty.mkdir()
    monkeypatch.setenv("MHW_DATA_DIR", str(empty))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "user-cache"))
    assert data.download_dir() == tmp_path / "user-cache" / "mhw" / "meshes"
    return tmp_path


def test_the_downloadable_meshes_are_the_shared_ones_with_their_readme_hashes():
    assert readme_hashes() == data.MESHES
    assert len(data.MESHES) == 13


def test_a_mesh_is_downloaded_once_checked_and_read_offline_afterwards(elsewhere, monkeypatch):
    with serve(SHARED) as (url, asked):
        monkeypatch.setenv("MHW_DATA_URL", url)
        woody = mhw.data.load("woody")
        again = mhw.data.load("woody.obj")
    assert asked == ["/woody.obj"]
    assert (woody.n_vertices, woody.n_faces) == (694, 1267)  # the README's table
    kept = data.download_dir() / "woody.obj"
    assert kept.read_bytes() == (SHARED / "woody.obj").read_bytes()
    assert sha256(kept) == readme_hashes()["woody"]
    # the server is gone: the kept file is read without the network
    offline = mhw.data.load("woody")
    np.testing.assert_array_equal(offline.vertices, again.vertices)
    np.testing.assert_array_equal(offline.faces, woody.faces)


def test_a_changed_file_on_the_server_is_refused_and_not_kept(elsewhere, monkeypatch):
    changed = elsewhere / "mirror"
    changed.mkdir()
    text = (SHARED / "woody.obj").read_text()
    (changed / "woody.obj").write_text(text.replace("v ", "v 1", 1))  # one coordinate altered
    with serve(changed) as (url, _):
        monkeypatch.setenv("MHW_DATA_URL", url)
        with pytest.raises(MeshIOError) as caught:
            mhw.data.load("woody")
    message = str(caught.value)
    assert f"{url}woody.obj" in message and "not the expected woody.obj" in message
    assert readme_hashes()["woody"] in message and sha256(changed / "woody.obj") in message
    assert f"Check MHW_DATA_URL ({url}), or set MHW_DATA_DIR to a folder holding woody.obj" in message
    folder = data.download_dir()
    assert not folder.exists() or list(folder.iterdir()) == []  # neither the file nor a temporary one


def _failure(monkeypatch, url: str) -> str:
    monkeypatch.setenv("MHW_DATA_URL", url)
    with pytest.raises(MeshIOError) as caught:
        mhw.data.load("spot")
    return str(caught.value)


@pytest.mark.parametrize("trouble", ["server down", "file missing"])
def test_a_failed_download_says_from_where_and_what_to_do(elsewhere, monkeypatch, trouble):
    served = elsewhere / "served"
    served.mkdir()
    with serve(served) as (url, _):
        if trouble == "file missing":
            message = _failure(monkeypatch, url)
    if trouble == "server down":  # the server has stopped: its port refuses connections
        message = _failure(monkeypatch, url)
    assert message.startswith(f"could not download the mesh 'spot' from {url}spot.obj")
    assert "set MHW_DATA_DIR to a folder holding spot.obj" in message
    if trouble == "file missing":
        assert "404" in message and f"Check MHW_DATA_URL ({url})" in message and "Connect" not in message
    else:
        assert "ConnectionError" in message and "Connect to the internet and try again" in message
    folder = data.download_dir()
    assert not folder.exists() or list(folder.iterdir()) == []


def test_mhw_data_dir_comes_before_the_download(tmp_path, monkeypatch):
    mine = tmp_path / "mine"
    mine.mkdir()
    shutil.copy((SHARED / "suzanne.obj"), mine / "woody.obj")  # a file of that name, not the collection's
    monkeypatch.setenv("MHW_DATA_DIR", str(mine))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "user-cache"))
    with serve(SHARED) as (url, asked):
        monkeypatch.setenv("MHW_DATA_URL", url)
        woody = mhw.data.load("woody")
    assert woody.n_vertices == 507  # suzanne's, by the README's table
    assert asked == [] and not data.download_dir().exists()


def test_an_unknown_name_lists_the_names_there_are(monkeypatch):
    with pytest.raises(mhw.InputError) as caught:
        mhw.data.load("rocker_arm")
    message = str(caught.value)
    assert "'rocker_arm'" in message
    for name in ["box", "sphere", "torus", "circle", *readme_hashes()]:
        assert re.search(rf"\b{re.escape(name)}\b", message), name
    assert "mhw.load_mesh(path)" in message


def test_the_shipped_samples_are_the_generated_shapes():
    """data/ holds what write_samples generates (a stale file would differ from a wheel-less run)."""
    for name, (file, make) in data.SAMPLES.items():
        path = Path(data.__file__).parent / "samples" / file
        assert path.is_file(), path
        shipped, made = mhw.load_mesh(path), make()
        np.testing.assert_array_equal(shipped.faces, made.faces, err_msg=name)
        np.testing.assert_allclose(shipped.vertices, made.vertices, rtol=0, atol=1e-9, err_msg=name)
    in_data = {p.name for p in (Path(__file__).parents[2] / "data").iterdir()}
    assert in_data >= {file for file, _ in data.SAMPLES.values()}  # the checkout's link points at data/
