"""The shape of the API and of the package: argument order, imports, function size, names.

These walk the package itself, so that a rule written in README holds for
every public function, including the ones added later.
"""

from __future__ import annotations

import ast
import builtins
import dataclasses
import inspect
from pathlib import Path

import pytest

import mhw

PACKAGE = Path(mhw.__file__).resolve().parent

#: The argument order of the functional core: the basis, the mesh, the signal, then the
#: kernel or the scales. Each name is given its rank in that order.
RANK = {
    "basis": 0,
    "mesh": 1, "mesh_or_operator": 1, "mesh_or_path": 1, "operator": 1,
    "f": 2, "signal": 2, "values": 2,
    "kernel": 3, "scales": 3, "t": 3,
}
MODULES = [mhw, mhw.pipeline, mhw.processing, mhw.plot, mhw.signatures, mhw.features, mhw.transforms,
           mhw.apply, mhw.curvature, mhw.viewer, mhw.repair, mhw.io, mhw.operator, mhw.eigen, mhw.budget,
           mhw.factor, mhw.chunked, mhw.kernels, mhw.poses, mhw.correspondence]


def _public_callables():
    seen = {}
    for module in MODULES:
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name, None)
            if inspect.isfunction(obj) and obj.__module__.startswith("mhw"):
                seen[f"{obj.__module__}.{obj.__qualname__}"] = obj
            elif inspect.isclass(obj) and obj.__module__.startswith("mhw") and "__init__" in vars(obj) \
                    and not dataclasses.is_dataclass(obj):  # records: their fields, not a call
                seen[f"{obj.__module__}.{obj.__qualname__}"] = obj.__init__
    return sorted(seen.items())


PUBLIC = _public_callables()


def test_the_walk_sees_the_public_api():
    names = {name.rsplit(".", 1)[-1] for name, _ in PUBLIC}
    assert {"cwt", "dwt", "convolve", "apply_kernel", "mean_curvature", "detect_features",
            "filter_mesh", "decompose", "keypoints", "filter_shape", "Viewer"} <= names
    assert len(PUBLIC) > 60


@pytest.mark.parametrize("name, fn", PUBLIC, ids=[n for n, _ in PUBLIC])
def test_positional_arguments_come_in_one_order(name, fn):
    params = [p for p in inspect.signature(fn).parameters.values()
              if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.name != "self"]
    ranks = [RANK[p.name] for p in params if p.name in RANK]
    assert ranks == sorted(ranks), (
        f"{name}{inspect.signature(fn)}: positional arguments out of the order "
        "(basis, mesh, signal, kernel or scales)")
    if "basis" in [p.name for p in params]:
        assert params[0].name == "basis", f"{name}: the basis comes first"


def test_no_public_name_shadows_a_builtin_except_the_deprecated_filter():
    shadowing = {n for n in mhw.__all__ if hasattr(builtins, n)}
    assert shadowing == {"filter"}
    with pytest.warns(DeprecationWarning):
        mhw.filter(mhw.shapes.icosphere(1), gains=[1.0], scales=[10.0], k=10, cache=False)


def _imports(path: Path) -> set[str]:
    """The mhw modules a module imports, at any depth of its code."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("mhw"):
            parts = node.module.split(".")
            if len(parts) > 1:
                out.add(parts[1])
            else:
                out.update(a.name for a in node.names if (PACKAGE / f"{a.name}.py").exists())
        elif isinstance(node, ast.Import):
            out.update(a.name.split(".")[1] for a in node.names if a.name.startswith("mhw."))
    return out - {path.stem}


def test_no_import_cycle_in_the_package():
    graph = {p.stem: _imports(p) for p in PACKAGE.glob("*.py") if p.stem not in ("__init__", "__main__")}
    state: dict[str, int] = {}

    def visit(node, path):
        state[node] = 1
        for dep in sorted(graph.get(node, ())):
            if dep == "__init__":
                continue
            assert state.get(dep) != 1, "import cycle: " + " -> ".join(path + [dep])
            if dep not in state:
                visit(dep, path + [dep])
        state[node] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    # and the walk did find the imports it should
    assert "cache" in graph["eigen"] and "eigen" not in graph["cache"]


def _functions(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node


def test_no_function_over_80_lines_without_a_reason_in_its_docstring():
    long = []
    for path in sorted(PACKAGE.glob("*.py")):
        for node in _functions(path):
            doc = ast.get_docstring(node) or ""
            first = node.body[1] if doc and len(node.body) > 1 else node.body[0]
            lines = node.end_lineno - first.lineno + 1  # the code, without the docstring
            if lines > 80 and "long because" not in doc:
                long.append(f"{path.name}:{node.lineno} {node.name} ({lines} lines)")
    assert not long, long


def test_a_wrong_argument_type_is_an_input_error_everywhere():
    sphere = mhw.shapes.icosphere(1)
    basis = mhw.eigenbasis(sphere, 10, cache=False)
    for call in (lambda: mhw.laplace_beltrami("sphere.obj"), lambda: mhw.eigenbasis([1, 2, 3], 5),
                 lambda: mhw.cwt("basis", sphere.vertices, [1.0]),
                 lambda: mhw.convolve(basis, sphere.vertices, "heat"),
                 lambda: mhw.keypoints(3.5), lambda: mhw.eigenbasis(sphere, 5, cache=2.5)):
        with pytest.raises(mhw.InputError) as err:
            call()
        assert isinstance(err.value, TypeError)  # InputTypeError: both an mhw error and a TypeError
