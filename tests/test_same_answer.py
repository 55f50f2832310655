"""Same question, same answer: every public function that takes a spectrum, walked.

Each is called twice on one fresh spectrum, and once more on a spectrum that every other public
function has already run on. The three results must agree to round-off (the same shapes, the same
feature sets, values to 1e-9 of their size), and neither the spectrum (its ``k``, ``values``,
``vectors``) nor any input array may change. The functions are found by introspection of ``mhw``,
``mhw.apps`` and ``mhw.wavelets``, so a new public function is walked without a test of its own;
its required arguments are made from their names (:data:`ARGUMENTS`), and a name the walk does not
know fails the walk, asking for a recipe.
"""

from __future__ import annotations

import dataclasses
import inspect
import warnings

import numpy as np
import pytest

import mhw
import mhw.apps
import mhw.wavelets

K = 60
SCALES = [6.0, 40.0]  # the finer one needs more than K = 60 pairs on spot: the routes extend
#: Keyword arguments a function needs although they have a default (one that names the mistake).
NEEDED = {"exaggerate_band": lambda mesh: {"band": 1},
          "space_frequency_filter": lambda mesh: {"gamma": np.linspace(0.5, 2.0, mesh.n_vertices)}}


def _arguments(spectrum, mesh):
    """How to make each required argument, by its name."""
    return {
        "transform": lambda: mhw.cwt(spectrum, mesh.vertices, SCALES),
        "mesh": lambda: mesh,
        "f": lambda: mesh.vertices.copy(),
        "signal": lambda: mesh.vertices[:, 2].copy(),
        "kernel": lambda: mhw.mexican_hat(SCALES[0]),
        "scales": lambda: np.array(SCALES),
        "t": lambda: 4.0,
        "centers": lambda: np.array([0, 100, 2000]),
        "index": lambda: 5,
        "fractions": lambda: np.array([0.25, 0.5, 1.0]),
    }


def _walked():
    seen = {}
    for module in (mhw, mhw.apps, mhw.wavelets):
        for name in module.__all__:
            fn = getattr(module, name)
            if inspect.isfunction(fn) and "spectrum" in inspect.signature(fn).parameters:
                seen[f"{fn.__module__}.{fn.__qualname__}"] = fn
    return sorted(seen.items())


WALKED = _walked()


def _call(fn, spectrum, mesh):
    recipes = _arguments(spectrum, mesh)
    args, kwargs = [], {}
    for p in inspect.signature(fn).parameters.values():
        if p.name == "spectrum":
            value = spectrum
        elif p.default is not p.empty or p.kind in (p.VAR_KEYWORD, p.VAR_POSITIONAL):
            continue  # the defaults are what is walked
        elif p.name in recipes:
            value = recipes[p.name]()
        else:
            raise AssertionError(f"{fn.__name__}: the walk has no recipe for the argument {p.name!r}; add one "
                                 "to tests/test_same_answer.py")
        if p.kind is p.KEYWORD_ONLY:
            kwargs[p.name] = value
        else:
            args.append(value)
    kwargs.update(NEEDED[fn.__name__](mesh) if fn.__name__ in NEEDED else {})
    if fn is mhw.view:
        kwargs["show"] = False
    arrays = [a for a in [*args, *kwargs.values()] if isinstance(a, np.ndarray)]
    inputs = [a.copy() for a in arrays]
    mesh_before = (mesh.vertices.copy(), mesh.faces.copy())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = fn(*args, **kwargs)
    changed = [i for i, (a, b) in enumerate(zip(arrays, inputs, strict=True)) if not np.array_equal(a, b)]
    assert not changed, f"{fn.__name__} changed its array arguments {changed}"
    assert np.array_equal(mesh.vertices, mesh_before[0]) and np.array_equal(mesh.faces, mesh_before[1]), \
        f"{fn.__name__} changed the mesh"
    return _summary(out)


def _summary(obj):
    """What a result says, as nested tuples of arrays and plain values (objects by their state)."""
    if isinstance(obj, np.ndarray | np.generic | int | float | bool | str | type(None)):
        return np.asarray(obj) if isinstance(obj, np.ndarray | np.generic) else obj
    if isinstance(obj, dict):
        return tuple((k, _summary(v)) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0])))
    if isinstance(obj, list | tuple):
        return tuple(_summary(v) for v in obj)
    if isinstance(obj, mhw.Mesh):
        return ("Mesh", obj.vertices, obj.faces)
    if dataclasses.is_dataclass(obj):
        return (type(obj).__name__,) + tuple((f.name, _summary(getattr(obj, f.name)))
                                             for f in dataclasses.fields(obj))
    if isinstance(obj, mhw.Spectrum):
        return ("Spectrum", obj.k)
    # an object (the viewer): its public state of numbers, text, arrays, meshes and results
    plain = (np.ndarray, np.generic, int, float, bool, str, type(None), tuple, list, dict, mhw.Mesh, mhw.Spectrum)
    state = {k: v for k, v in vars(obj).items() if not k.startswith("_")
             and (isinstance(v, plain) or dataclasses.is_dataclass(v))}
    return (type(obj).__name__, _summary(state))


def _differences(a, b, where="") -> list[str]:
    if isinstance(a, tuple) and isinstance(b, tuple):
        if len(a) != len(b):
            return [f"{where}: {len(a)} items against {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True)) for d in _differences(x, y, f"{where}[{i}]")]
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        if a.shape != b.shape:
            return [f"{where}: shape {a.shape} against {b.shape}"]
        if a.dtype.kind in "biuUSO" or b.dtype.kind in "biuUSO":
            return [] if np.array_equal(a, b) else [f"{where}: {a.dtype} values differ"]
        size = float(np.nanmax(np.abs(a))) if a.size and np.isfinite(a).any() else 0.0
        ok = np.allclose(a, b, rtol=1e-9, atol=1e-9 * size, equal_nan=True)
        return [] if ok else [f"{where}: largest difference {np.nanmax(np.abs(a - b)):.3g} of {size:.3g}"]
    if isinstance(a, float) and isinstance(b, float):
        return [] if np.isclose(a, b, rtol=1e-9, equal_nan=True) else [f"{where}: {a!r} against {b!r}"]
    return [] if a == b else [f"{where}: {a!r} against {b!r}"]


def _frozen_state(spectrum):
    return spectrum.k, spectrum.values.copy(), np.array(spectrum.vectors, copy=True)


def _unchanged(spectrum, state) -> bool:
    k, values, vectors = state
    return (spectrum.k == k and np.array_equal(spectrum.values, values)
            and np.array_equal(spectrum.vectors, vectors))


@pytest.fixture(scope="module")
def spot(load):
    return load("spot.obj")


def test_the_walk_sees_every_function_that_takes_a_spectrum():
    names = {name.rsplit(".", 1)[-1] for name, _ in WALKED}
    assert {"detect_features", "cwt", "dwt", "kernel_diagonal", "kernel_rows", "signature_scales",
            "heat_kernel_signature", "wave_kernel_signature", "cwt_scales", "default_feature_scales",
            "mean_curvature", "filter_mesh", "view"} <= names
    assert len(WALKED) >= 25


def test_every_function_gives_the_same_answer_whatever_ran_before(spot):
    """0 of N differ: twice on a fresh spectrum, and again once every other function has run."""
    used = mhw.spectrum(spot, K, cache=False)
    used_state = _frozen_state(used)
    for _, fn in WALKED:  # every public function runs on `used` first
        _call(fn, used, spot)
    assert _unchanged(used, used_state), "a function changed the spectrum it was given"
    differ = []
    for name, fn in WALKED:
        fresh = mhw.spectrum(spot, K, cache=False)
        state = _frozen_state(fresh)
        first, second = _call(fn, fresh, spot), _call(fn, fresh, spot)
        after = _call(fn, used, spot)
        assert _unchanged(fresh, state), f"{name} changed the spectrum it was given"
        problems = _differences(first, second, "twice") + _differences(first, after, "after the others")
        if problems:
            differ.append(f"{name}: {problems[:3]}")
    assert _unchanged(used, used_state)
    assert not differ, f"{len(differ)} of {len(WALKED)} differ:\n" + "\n".join(differ)


def test_detect_features_three_times_on_spot(spot):
    """The issue's own case: spot, K = 60, detect_features three times."""
    s = mhw.spectrum(spot, K)
    values = s.values
    runs = []
    for _ in range(3):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            runs.append(mhw.detect_features(s, spot))
        assert s.k == K and s.values.shape == (K,) and values.shape == (K,)
    for other in runs[1:]:
        assert np.array_equal(other.vertex, runs[0].vertex)
        assert np.array_equal(other.t, runs[0].t) and np.array_equal(other.scales, runs[0].scales)


def test_a_spectrum_hands_out_read_only_pairs_and_grows_into_a_new_one(spot):
    s = mhw.spectrum(spot, 20)
    with pytest.raises(ValueError, match="read-only"):
        s.values[0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        s.vectors[0, 0] = 1.0
    bigger = s.grow(30)
    assert (s.k, bigger.k) == (20, 30) and s.values.shape == (20,)
    assert np.allclose(bigger.values[:20], s.values, rtol=1e-8, atol=1e-10)
    with pytest.raises(mhw.InputError):
        s.grow(10)


def test_the_routes_extend_from_the_arguments_alone(load):
    """The pairs beyond K that a call uses are every pair below a λ its arguments fix (an inertia
    count), whatever larger set the memo holds: their count is that of the dense spectrum."""
    from scipy.linalg import eigh

    mesh = load("spot.obj")
    s = mhw.spectrum(mesh, K, cache=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mhw.kernel_diagonal(s, mhw.heat(6.0))  # the memo now holds more pairs than the next call needs
        a = mhw.apply_kernel(s, mesh.vertices, mhw.mexican_hat(20.0))
        b = mhw.apply_kernel(mhw.spectrum(mesh, K, cache=False), mesh.vertices, mhw.mexican_hat(20.0))
    assert a.method == b.method
    assert np.allclose(a.values, b.values, rtol=1e-9, atol=1e-9 * np.abs(a.values).max())
    assert np.allclose(a.bound, b.bound, rtol=1e-6)
    extended = sorted(s._memo.spectra.values(), key=lambda x: x.k)
    assert len(extended) == 2, "both calls need more than K pairs: each must have extended"
    assert s.k == K and s.extended_k == extended[-1].k > K  # what the calls used, said; K as made
    op = s.operator
    # LAPACK's first top + 1 values of the pencil are enough: each count below is also checked against
    # the value after it (dense[more.k]), so no value beyond them can lie below a λ counted
    top = max(more.k for more in extended)
    dense = eigh(op.stiffness.toarray(), np.diag(op.mass), eigvals_only=True, subset_by_index=[0, top])
    for more in extended:  # every pair below the λ counted, and none above: against LAPACK's dense solve
        assert more.k == int(np.sum(dense < more.lambda_tail))
        assert more.values[-1] < more.lambda_tail <= dense[more.k]
        assert np.allclose(more.values, dense[:more.k], rtol=1e-8, atol=1e-10)


def test_no_function_changes_a_result_it_is_given(spot):
    """The functions that take a transform's result (inverses, band magnitudes, curvature and
    features of a CWT already computed) leave it as it was, and answer the same twice."""
    s = mhw.spectrum(spot, K)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cwt = mhw.cwt(s, spot.vertices, mhw.wavelets.cwt_scales(s))
        dwt = mhw.dwt(s, spot.vertices, [10.0, 40.0, 160.0])
    calls = {
        "icwt": lambda: mhw.icwt(cwt), "idwt": lambda: mhw.idwt(dwt, gains=[0.0, 0.5, 1.0]),
        "band_magnitudes": lambda: mhw.apps.band_magnitudes(dwt),
        "curvature_of": lambda: mhw.apps.curvature_of(s, spot, cwt),
        "features_of": lambda: mhw.apps.features_of(cwt, spot),
    }
    before = _summary(cwt), _summary(dwt)
    for name, call in calls.items():
        first, second = _summary(call()), _summary(call())
        assert not _differences(first, second, name)
        assert not _differences(before, (_summary(cwt), _summary(dwt)), name), f"{name} changed its argument"


def test_two_thresholds_with_one_count_keep_their_own_bound(spot):
    """Two λ below which the same pairs lie give the same pairs, each with its own proven λ_K bound:
    the one a call asked for, whichever call came first."""
    s = mhw.spectrum(spot, K, cache=False)
    lam = float(s.values[-1]) * 1.6
    first = s.extended(lam)
    again = s.extended(lam * 1.0001)
    assert first is not None and again is not None and first.k == again.k
    assert (first.lambda_tail, again.lambda_tail) == (lam, lam * 1.0001)
    assert np.array_equal(first.values, again.values)
    fresh = mhw.spectrum(spot, K, cache=False).extended(lam * 1.0001)
    assert fresh.lambda_tail == again.lambda_tail and fresh.k == again.k
