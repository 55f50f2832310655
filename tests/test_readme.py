"""README's examples run as written, without a warning (a user copies them first)."""

import re
import warnings
from pathlib import Path

import pyvista as pv

import mhw

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_block(heading: str) -> str:
    text = README.read_text()
    section = text[text.index(f"## {heading}"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_quick_start_runs_without_a_warning(monkeypatch, session_cache):
    code = _python_block("Quick start")
    monkeypatch.setattr(pv, "OFF_SCREEN", True)
    monkeypatch.setenv("MHW_CACHE_DIR", str(session_cache.directory))
    with warnings.catch_warnings():
        warnings.simplefilter("error", mhw.MhwWarning)
        namespace = {}
        exec(compile(code, "README Quick start", "exec"), namespace)
    assert namespace["W"].shape == (3, namespace["mesh"].n_vertices, 3)
    assert len(namespace["features"]) > 0
