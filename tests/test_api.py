"""The shape of the API and of the package: argument order, layers, imports, function size, names.

These walk the package itself, so that a rule written in README holds for
every public function and module, including the ones added later.
"""

from __future__ import annotations

import ast
import builtins
import dataclasses
import importlib
import inspect
import pkgutil
import re
import typing
from pathlib import Path

import numpy as np
import pytest

import mhw

PACKAGE = Path(mhw.__file__).resolve().parent

#: The argument order of the functional core: the spectrum, the mesh, the signal, then the
#: kernel or the scales. Each name is given its rank in that order.
RANK = {
    "spectrum": 0,
    "mesh": 1, "mesh_or_operator": 1, "mesh_or_path": 1, "operator": 1,
    "f": 2, "signal": 2, "values": 2,
    "kernel": 3, "scales": 3, "t": 3,
}
#: The layers, lowest first: a subpackage imports only from the layers before it (and the
#: shared infrastructure at the top level); ui and batch are side by side.
LAYERS = [("mesh",), ("spectral",), ("wavelets",), ("apps",), ("ui", "batch")]
SHARED = {"errors", "_files", "_cores", "_periodic", "_version", "_sizes", "_stop"}
#: The one import beside a layer: the command line runs batches.
BESIDE = {("mhw.ui.cli.batch", "batch")}


def _modules() -> list[str]:
    return sorted(m.name for m in pkgutil.walk_packages([str(PACKAGE)], "mhw."))


MODULES = [importlib.import_module(name) for name in _modules() if name != "mhw.__main__"]


def _public_callables():
    seen = {}
    for module in [mhw, *MODULES]:
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name, None)
            if inspect.isfunction(obj) and obj.__module__.startswith("mhw"):
                seen[f"{obj.__module__}.{obj.__qualname__}"] = obj
            elif inspect.isclass(obj) and getattr(obj, "_is_protocol", False):  # an interface: its methods
                for member in vars(obj).values():
                    if inspect.isfunction(member) and not member.__name__.startswith("_"):
                        seen[f"{obj.__module__}.{member.__qualname__}"] = member
            elif inspect.isclass(obj) and obj.__module__.startswith("mhw") and "__init__" in vars(obj) \
                    and not dataclasses.is_dataclass(obj):  # records: their fields, not a call
                seen[f"{obj.__module__}.{obj.__qualname__}"] = obj.__init__
    return sorted(seen.items())


PUBLIC = _public_callables()


def test_the_walk_sees_the_public_api():
    names = {name.rsplit(".", 1)[-1] for name, _ in PUBLIC}
    assert {"cwt", "dwt", "kernel_rows", "apply_kernel", "kernel_diagonal", "mean_curvature", "detect_features",
            "filter_mesh", "decompose", "keypoints", "filter_shape", "Viewer", "spectrum", "run"} <= names
    assert len(PUBLIC) > 60


def _unannotated(fn) -> list[str]:
    """The parameters of ``fn`` but self, *args and **kwargs without a type hint, and "return"."""
    sig = inspect.signature(fn)
    bare = [p.name for p in sig.parameters.values()
            if p.annotation is inspect.Parameter.empty and p.name != "self"
            and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
    return bare + ["return"] * (sig.return_annotation is inspect.Signature.empty)


@pytest.mark.parametrize("name, fn", PUBLIC, ids=[n for n, _ in PUBLIC])
def test_every_public_function_is_fully_annotated(name, fn):
    """What users' type checkers read (mhw ships py.typed): every parameter but self, *args and
    **kwargs, and the return, have a hint."""
    bare = _unannotated(fn)
    assert not bare, f"{name}{inspect.signature(fn)}: no type hint on {', '.join(bare)}"


@pytest.mark.parametrize("name, fn", PUBLIC, ids=[n for n, _ in PUBLIC])
def test_positional_arguments_come_in_one_order(name, fn):
    params = [p for p in inspect.signature(fn).parameters.values()
              if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.name != "self"]
    ranks = [RANK[p.name] for p in params if p.name in RANK]
    assert ranks == sorted(ranks), (
        f"{name}{inspect.signature(fn)}: positional arguments out of the order "
        "(spectrum, mesh, signal, kernel or scales)")
    if "spectrum" in [p.name for p in params]:
        assert params[0].name == "spectrum", f"{name}: the spectrum comes first"


def test_one_accuracy_knob_and_method_means_the_route():
    """No ``tol``, ``warn_tol`` or ``warn_if_inaccurate`` in a public signature; ``method``, where
    a function takes it, is the route of :func:`mhw.apply_kernel` (never the discretisation). The
    eigen-solvers' own convergence tolerances (slicing, ARPACK) are not accuracy knobs of a result."""
    solvers = ("mhw.spectral.slices.", "mhw.spectral.lanczos.", "mhw.spectral.workers.", "mhw.spectral.inertia.",
               "mhw.spectral.eigen.", "mhw.spectral.factor.")
    for name, fn in PUBLIC:
        if name.startswith(solvers):
            continue
        params = inspect.signature(fn).parameters
        assert not {"tol", "warn_tol", "warn_if_inaccurate"} & set(params), name
        assert not {"basis", "source"} & set(params), f"{name}: a spectrum is called spectrum"
        if "method" in params and params["method"].default is not inspect.Parameter.empty:
            assert params["method"].default in mhw.wavelets.METHODS, name


#: Functions whose ``accuracy=`` chooses something (scales, a K) instead of bounding a value they compute.
CHOOSE_FROM_ACCURACY = {"cwt_scales", "default_feature_scales", "required_k"}
#: The paper's filters of the geometry (Eqs. 24, 26), functions of meshes to a mesh: their DWT and the bound
#: of the filtered coordinates are on :func:`mhw.filter_shape`'s result.
RETURN_A_MESH = {"filter_mesh", "smooth_mesh", "enhance_mesh", "exaggerate_band", "space_frequency_filter",
                 "residual_shapes"}


def _has_bound(cls) -> bool:
    fields = {f.name: f for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) else {}
    if "bound" in fields or isinstance(getattr(cls, "bound", None), property):
        return True
    # a pipeline's result: every computed part it holds carries its own bound
    parts = [f.type for name, f in fields.items() if name not in ("mesh", "spectrum")]
    return bool(parts) and all(_has_bound(t) for t in typing.get_type_hints(cls).values()
                               if t not in (mhw.Mesh, mhw.Spectrum))


def test_one_way_to_get_a_bound():
    """Every public function with ``accuracy=`` returns its proven bound as ``.bound`` on what it returns
    (no ``return_bound=``, no (values, bound) tuples): a KernelResult, a transform's or the features' result,
    or a pipeline's result whose parts carry theirs."""
    checked = []
    for name, fn in PUBLIC:
        params = inspect.signature(fn).parameters
        assert "return_bound" not in params, name
        short = name.rsplit(".", 1)[-1]
        if "accuracy" not in params or short in CHOOSE_FROM_ACCURACY | RETURN_A_MESH or fn.__name__ == "__init__":
            continue
        returned = typing.get_type_hints(fn).get("return")
        assert isinstance(returned, type) and _has_bound(returned), f"{name} returns {returned}, without .bound"
        checked.append(short)
    assert {"apply_kernel", "kernel_diagonal", "kernel_rows", "mean_curvature", "heat_kernel_signature",
            "wave_kernel_signature", "cwt", "dwt", "detect_features", "filter_shape", "analyze"} <= set(checked)


#: What each argument name means, wherever two public functions (of ``mhw`` and its subpackages) take it:
#: one name, one meaning. A name two functions share must be declared here.
MEANINGS = {
    "accuracy": "the relative accuracy of a result (its bound over its size) or, for a chooser, the target",
    "amount": "how strong a preset filter is (0 leaves the shape as it is)",
    "cache": "the spectral cache: True (the default folder), False, a path or a SpectralCache",
    "count": "how many scales (energies) a descriptor's default grid has",
    "divide_by_trace": "each scale of a diagonal divided by its trace (Sun et al.'s scaled HKS)",
    "dtype": "the storage of the eigenvectors, float64 or float32",
    "energies": "the WKS's energies e = log λ",
    "estimate": "the SolveEstimate of an eigen-solve (memory and time)",
    "extend": "whether method='auto' may use more pairs than K, inside the spectrum",
    "f": "a signal on the vertices, (n,) or (n, c)",
    "field_data": "numbers about a whole file (the scales, K, the bound, the version) by name",
    "fields": "per-vertex arrays by name, (n,), (n, c), (T, n) or (T, n, c)",
    "function": "a kernel's g(λ) as a function of the eigenvalues",
    "gains": "the filter's gains per band, (J,) or (J, n)",
    "k": "the number of eigenpairs (0: eigen-free)",
    "kernel": "a Kernel (or, in the viewer, the name of one)",
    "kw": "keyword arguments passed on to the function named in the docstring",
    "laplacian": "the discretisation of the Laplace–Beltrami operator",
    "levels": "how many scales a geometric ladder of scales has",
    "mass": "the lumped mass (n,) of the inner product",
    "mass_type": "the lumped mass of the cotangent operators",
    "mesh": "a triangle mesh or polyline",
    "method": "the route a kernel is applied by (mhw.wavelets.METHODS)",
    "name": "a kernel's name",
    "operator": "a LaplaceBeltrami operator",
    "order": "the order p of the Mexican hat wavelet (Eq. 11)",
    "out": "the output folder of a batch",
    "overwrite": "whether an existing file may be replaced",
    "path": "a file's path",
    "ratio": "the ratio of a geometric ladder of scales",
    "result": "a transform's result",
    "rings": "the neighbourhood of a local extremum, in rings of vertices",
    "scales": "the scales t of a kernel or transform (normalized units), (T,)",
    "sigma": "the width σ of the WKS's log-normal band",
    "signal": "a scalar field on the vertices to detect features of, (n,)",
    "signed": "whether the mean curvature carries the sign of the normal",
    "solver": "the eigen-solver route (mhw.spectral.eigen.SOLVERS, or 'auto')",
    "spectrum": "a Spectrum",
    "store": "a Zarr store for a transform's arrays",
    "strength": "how a feature's strength is made comparable across scales",
    "t": "a scale t (normalized units)",
    "threshold": "the response a feature must exceed",
    "top": "how many of the strongest features to keep",
    "transform": "a CWT already computed",
    "units": "the units of the numbers: 'normalized' (mean vertex area 1) or 'physical'",
    "values": "the array an object holds (a spectrum's eigenvalues, a signature's values)",
    "workers": "how many worker processes",
}
#: Where a name takes one of a few values, its default is one of them.
DOMAINS = {"units": ("normalized", "physical"), "method": mhw.wavelets.METHODS,
           "laplacian": mhw.spectral.operator.LAPLACIANS, "solver": mhw.spectral.eigen.SOLVER_NAMES}


def _user_facing():
    """The public functions of ``mhw`` and its subpackages (not their modules' internals)."""
    out = {}
    for sub in ("", ".mesh", ".spectral", ".wavelets", ".apps", ".ui", ".batch"):
        module = importlib.import_module("mhw" + sub)
        for name in module.__all__:
            obj = getattr(module, name)
            if inspect.isfunction(obj):
                out[obj] = name
            elif inspect.isclass(obj) and "__init__" in vars(obj) and not dataclasses.is_dataclass(obj):
                out[obj.__init__] = name
    return out


def test_one_meaning_per_argument_name():
    users: dict[str, set] = {}
    for fn, name in _user_facing().items():
        for p in inspect.signature(fn).parameters.values():
            if p.name == "self":
                continue
            users.setdefault(p.name, set()).add(name)
            if p.name in DOMAINS and isinstance(p.default, str):
                assert p.default in DOMAINS[p.name], f"{name}: {p.name}={p.default!r}"
    assert "normalize" not in users and "return_bound" not in users
    undeclared = {k: sorted(v) for k, v in users.items() if len(v) > 1 and k not in MEANINGS}
    assert not undeclared, f"names shared by public functions without a declared meaning: {undeclared}"


def test_the_top_level_is_small_and_shadows_no_builtin():
    assert len(mhw.__all__) <= 40, len(mhw.__all__)
    assert all(hasattr(mhw, n) for n in mhw.__all__)
    for module in [mhw, *MODULES]:
        shadowing = {n for n in getattr(module, "__all__", []) if hasattr(builtins, n)}
        assert not shadowing, (module.__name__, shadowing)


def test_every_subpackage_says_what_it_holds_and_what_it_may_import():
    for sub in ("mesh", "spectral", "wavelets", "apps", "ui", "batch"):
        doc = importlib.import_module(f"mhw.{sub}").__doc__ or ""
        assert "Holds" in doc and "May import" in doc, sub


def test_no_shim_for_a_release_that_never_happened():
    """Nothing was released: no deprecated spelling, sentinel or old-order varargs in mhw."""
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text()
        assert not re.search(r",\s*DeprecationWarning\)", text), path  # a warn(..., DeprecationWarning)
        assert "warn_tol" not in text and "_UNSET" not in text, path
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.args.vararg is not None:
                assert node.args.vararg.arg not in ("old", "legacy"), f"{path}:{node.lineno}"


def _hint_only(tree: ast.AST) -> set[int]:
    """The ids of the import statements under ``if TYPE_CHECKING:`` (read by type checkers only)."""
    return {id(node) for block in ast.walk(tree)
            if isinstance(block, ast.If) and isinstance(block.test, ast.Name) and block.test.id == "TYPE_CHECKING"
            for stmt in block.body for node in ast.walk(stmt)}


def _imports(path: Path, *, hints: bool = True) -> set[str]:
    """The mhw modules a module imports, at any depth of its code (in functions too), dotted;
    ``mhw`` itself where it imports the top package or a name of its __init__. Without ``hints``,
    the imports under ``if TYPE_CHECKING:`` are left out: they never run."""
    name = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts).removesuffix(".__init__")
    out = set()
    tree = ast.parse(path.read_text())
    skip = set() if hints else _hint_only(tree)
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "mhw" \
                and not node.level:
            for a in node.names:  # `from mhw.x import y` imports the module mhw.x.y when y is one
                full = f"{node.module}.{a.name}"
                out.add(full if _is_module(full) else node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name == "mhw" or a.name.startswith("mhw."))
    return out - {name}


def _is_module(name: str) -> bool:
    parts = name.split(".")
    path = PACKAGE.parent.joinpath(*parts)
    return path.with_suffix(".py").exists() or (path / "__init__.py").exists()


def _graph(*, hints: bool = True) -> dict[str, set[str]]:
    graph = {}
    for path in PACKAGE.rglob("*.py"):
        if path.stem == "__main__":
            continue
        name = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts).removesuffix(".__init__")
        graph[name] = _imports(path, hints=hints)
    return graph


def test_no_module_of_mhw_imports_the_top_package():
    """``import mhw`` (or ``from mhw import ...`` of a name of its __init__) inside mhw would be a
    cycle through __init__ that the module graph cannot see; subpackages are imported by name."""
    for name, deps in _graph().items():
        if name == "mhw":
            continue
        assert "mhw" not in deps, f"{name} imports the top package mhw"


def test_no_import_cycle_in_the_package():
    """At run time: an import under ``if TYPE_CHECKING:`` (a type hint's) never runs, so it makes
    no cycle; the layers below still count it."""
    graph = _graph(hints=False)
    state: dict[str, int] = {}

    def visit(node, path):
        state[node] = 1
        for dep in sorted(graph.get(node, ())):
            if dep in ("mhw",) or (dep.count(".") == 1 and dep in graph and node.startswith(dep + ".")):
                continue  # the package a module lives in: its __init__ runs first
            assert state.get(dep) != 1, "import cycle: " + " -> ".join(path + [dep])
            if dep not in state:
                visit(dep, path + [dep])
        state[node] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    # and the walk did find the imports it should
    assert "mhw.spectral.cache" in graph["mhw.spectral.harmonics"]
    assert "mhw.spectral.harmonics" not in graph["mhw.spectral.cache"]


def test_each_layer_imports_only_the_layers_below_it():
    rank = {sub: i for i, layer in enumerate(LAYERS) for sub in layer}
    for name, deps in _graph().items():
        parts = name.split(".")
        if len(parts) < 2 or parts[1] not in rank:
            continue
        for dep in deps:
            target = dep.split(".")
            if len(target) < 2 or target[1] in SHARED or target[1] == parts[1] or (name, target[1]) in BESIDE:
                continue
            assert rank[target[1]] < rank[parts[1]], f"{name} imports {dep}: a layer above or beside it"


def _functions(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node


def test_no_function_over_80_lines_without_a_reason_in_its_docstring():
    long = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in _functions(path):
            doc = ast.get_docstring(node) or ""
            first = node.body[1] if doc and len(node.body) > 1 else node.body[0]
            lines = node.end_lineno - first.lineno + 1  # the code, without the docstring
            if lines > 80 and "long because" not in doc:
                long.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {node.name} ({lines} lines)")
    assert not long, long


def test_a_wrong_argument_type_is_an_input_error_everywhere():
    sphere = mhw.shapes.icosphere(1)
    spectrum = mhw.spectrum(sphere, 10, cache=False)
    for call in (lambda: mhw.laplace_beltrami("sphere.obj"), lambda: mhw.spectrum([1, 2, 3], 5),
                 lambda: mhw.cwt("basis", sphere.vertices, [1.0]),
                 lambda: mhw.cwt(mhw.laplace_beltrami(sphere), sphere.vertices, [1.0]),
                 lambda: mhw.apply_kernel(spectrum, sphere.vertices, "heat").values,
                 lambda: mhw.keypoints(3.5), lambda: mhw.spectrum(sphere, 5, cache=2.5),
                 lambda: mhw.spectrum("sphere.obj", 5), lambda: mhw.save_mesh(sphere, "out.obj")):
        with pytest.raises(mhw.InputError) as err:
            call()
        assert isinstance(err.value, TypeError)  # InputTypeError: both an mhw error and a TypeError


def test_a_wrong_value_is_an_input_error_naming_it():
    """What the command line refuses, Python refuses too, in the argument's words."""
    sphere = mhw.shapes.icosphere(2)
    spectrum = mhw.spectrum(sphere, 20, cache=False)
    f = sphere.vertices
    bands = mhw.dwt(spectrum, f, [1.0, 4.0])
    for call, words in (
            (lambda: mhw.cwt(spectrum, sphere, [1.0]), "mesh.vertices"),
            (lambda: mhw.mean_curvature(sphere, spectrum, 1.0).values, "expected an mhw.Spectrum"),
            (lambda: mhw.mean_curvature(spectrum, f, 1.0).values, "expected an mhw.Mesh"),
            (lambda: mhw.idwt(mhw.cwt(spectrum, f, [1.0])), "mhw.icwt"),
            (lambda: mhw.icwt(bands), "mhw.idwt"),
            (lambda: mhw.heat("a"), "scales must be numbers"),
            (lambda: mhw.mexican_hat(1.0, order="a"), "order must be"),
            (lambda: mhw.cwt(spectrum, f, [1.0], accuracy="1e-3"), "accuracy must be a number"),
            (lambda: mhw.cwt(spectrum, f + 1j, [1.0]), "complex"),
            (lambda: mhw.idwt(bands, gains=[np.nan, 1.0]), "NaN"),
            (lambda: mhw.idwt(bands, gains="smooth"), "gains must be numbers"),
            (lambda: mhw.kernel_rows(spectrum, mhw.heat(1.0), [1.5]).values, "whole numbers"),
            (lambda: mhw.kernel_rows(spectrum, mhw.heat(1.0), [-1]).values, "whole numbers in 0"),
            (lambda: mhw.filter_shape(sphere, smooth=-1.0, k=20, cache=False), "≥ 0"),
            (lambda: mhw.filter_shape(sphere, exaggerate="1:3", k=20, cache=False), "(band, factor)"),
            (lambda: mhw.detect_features(spectrum, sphere, top=-1), "top must be"),
            (lambda: mhw.kernel_diagonal(mhw.spectrum(mhw.shapes.icosphere(4), 0), mhw.heat(2000.0)),
             "make the spectrum with pairs")):
        with pytest.raises(mhw.InputError, match=re.escape(words)):
            call()
