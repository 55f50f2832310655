"""mhw.budget: an eigen-solve that would not fit is refused at once, with the ways out."""

import time

import numpy as np
import pytest

import mhw
from mhw import budget


def test_the_estimate_grows_with_n_k_and_the_storage():
    small = budget.estimate_eigenbasis(100_000, 300, workers=2)
    assert budget.estimate_eigenbasis(400_000, 300, workers=2).peak_bytes > 3 * small.peak_bytes
    assert budget.estimate_eigenbasis(100_000, 600, workers=2).peak_bytes > small.peak_bytes
    f32 = budget.estimate_eigenbasis(100_000, 300, workers=2, dtype=np.float32)
    assert small.peak_bytes - f32.peak_bytes >= 100_000 * 300 * 4  # the returned vectors, at least
    assert budget.estimate_eigenbasis(100_000, 300, workers=1).peak_bytes < small.peak_bytes
    # the returned vectors alone are a floor of any honest estimate
    assert small.peak_bytes > 100_000 * 300 * 8


def test_a_basis_that_does_not_fit_is_refused_before_any_work(monkeypatch):
    monkeypatch.setenv("MHW_MEMORY_LIMIT", "2G")

    def not_called(*args, **kwargs):
        raise AssertionError("the operator was built although the solve was refused")

    monkeypatch.setattr(mhw.eigen, "laplace_beltrami", not_called)
    big = mhw.Mesh(np.zeros((3_000_000, 3)), np.array([[0, 1, 2]]))  # only n matters before the operator
    t = time.perf_counter()
    with pytest.raises(budget.MemoryBudgetError) as err:
        mhw.eigenbasis(big, 300, cache=False)
    assert time.perf_counter() - t < 1.0
    text = str(err.value)
    for way in ("GB", "eigen-free", "float32", "mhw batch", "MHW_MEMORY_LIMIT"):
        assert way in text
    assert isinstance(err.value, mhw.MhwError) and isinstance(err.value, MemoryError)


def test_an_operator_is_refused_on_a_cache_miss_only(monkeypatch, tmp_path):
    op = mhw.laplace_beltrami(mhw.shapes.icosphere(3))
    basis = mhw.eigenbasis(op, 20, cache=tmp_path)  # cached while there is memory
    monkeypatch.setenv("MHW_MEMORY_LIMIT", "1K")
    again = mhw.eigenbasis(op, 20, cache=tmp_path)  # a hit needs no solve: not refused
    assert np.array_equal(again.values, basis.values)
    with pytest.raises(budget.MemoryBudgetError):
        mhw.eigenbasis(op, 30, cache=tmp_path)


def test_a_bad_limit_is_named(monkeypatch):
    monkeypatch.setenv("MHW_MEMORY_LIMIT", "lots")
    with pytest.raises(mhw.MhwError, match="MHW_MEMORY_LIMIT"):
        budget.available_memory()


def test_pipelines_go_eigen_free_when_the_basis_would_not_fit(monkeypatch, tmp_path):
    mesh = mhw.shapes.icosphere(3)
    monkeypatch.setenv("MHW_MEMORY_LIMIT", "1K")
    source = mhw.pipeline.basis_for(mesh, cache=tmp_path)
    assert isinstance(source, mhw.LaplaceBeltrami)
    res = mhw.keypoints(mesh, [2.0, 4.0, 8.0], cache=tmp_path)
    assert isinstance(res.basis, mhw.LaplaceBeltrami)
