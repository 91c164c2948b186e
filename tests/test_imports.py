"""The import graph of the project, imports inside functions and those for type checkers only
included: no cycle anywhere, packages layered as the design says and covplan's layers one way."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# which project packages each package may import (DESIGN.md, layout)
ALLOWED = {
    "covplan": set(),
    "trajopt": {"covplan"},
    "localize": set(),
    "hwio": set(),
    "radmap": {"covplan", "trajopt"},
    "radscan": {"covplan", "trajopt", "localize", "hwio", "radmap"},
    "benchmarks": {"covplan", "trajopt", "localize", "hwio", "radmap", "radscan"},
}
PACKAGES = [p for p in ALLOWED if (ROOT / p / "__init__.py").exists()]
# covplan's layers, lowest first: a module imports only from its own layer's lower neighbours
# in this list (same-layer imports are allowed only where listed in the same tuple).
COVPLAN_LAYERS: list[tuple[str, ...]] = [
    ("covplan.errors", "covplan.types"),
    ("covplan.budget",),
    ("covplan.seeds",),
    ("covplan.maps",),
    ("covplan.grid",),
    ("covplan.graph",),
    ("covplan.problem",),
    ("covplan.result", "covplan.multigraph"),
    ("covplan.model", "covplan.walks"),
    ("covplan.bounds",),
    ("covplan.solvers",),
    ("covplan.replan", "covplan.catalog", "covplan.generators", "covplan.plotting",
     "covplan.peers"),
    ("covplan.kernels",),
    ("covplan",),
]


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}


def _imports(name: str, path: Path, known: set[str], typing: bool = True) -> set[str]:
    """Project modules that ``name`` imports anywhere in its code; with ``typing=False`` without
    those imported only for type checkers (under ``if TYPE_CHECKING:``)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(), str(path))
    skip = set() if typing else {id(n) for block in ast.walk(tree) if _type_checking(block)
                                 for stmt in block.body for n in ast.walk(stmt)}  # type: ignore[attr-defined]
    found = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{anchor}.{base}" if base else anchor
            found |= {f"{base}.{a.name}" if f"{base}.{a.name}" in known else base
                      for a in node.names}
    return {m for m in found if m in known and m != name}


def _type_checking(node: ast.AST) -> bool:
    test = getattr(node, "test", None) if isinstance(node, ast.If) else None
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _graph(typing: bool = True) -> dict[str, set[str]]:
    modules = _modules()
    known = set(modules)
    return {name: _imports(name, path, known, typing) for name, path in modules.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str]:
    """One import cycle of ``graph`` as a list of modules, or []."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    stack: list[str] = []

    def visit(u: str) -> list[str]:
        state[u] = 1
        stack.append(u)
        for v in sorted(graph[u]):
            if state.get(v) == 1:
                return stack[stack.index(v):] + [v]
            if v not in state and (found := visit(v)):
                return found
        stack.pop()
        state[u] = 2
        return []

    for u in sorted(graph):
        if u not in state and (found := visit(u)):
            return found
    return []


def test_the_walker_sees_lazy_imports() -> None:
    graph = _graph()
    assert "covplan.plotting" in graph["covplan"]  # imported inside covplan.plot
    assert "covplan.model" in graph["covplan.bounds"]
    assert "radscan.assess" in graph["radscan.cli"]  # under TYPE_CHECKING
    assert "radscan.assess" not in _graph(typing=False)["radscan.cli"]


def test_no_import_cycle() -> None:
    # imports for type checkers count too: a cycle through annotations is still a circle of
    # modules that know each other's insides
    assert _cycle(_graph()) == []


def test_a_cycle_is_found() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]


@pytest.mark.parametrize("package", PACKAGES)
def test_packages_import_only_what_the_design_allows(package: str) -> None:
    bad = sorted((u, v) for u, vs in _graph().items() for v in vs
                 if u.split(".")[0] == package and v.split(".")[0] not in {package,
                                                                             *ALLOWED[package]})
    assert bad == []


def _layer(module: str) -> int:
    for k, layer in enumerate(COVPLAN_LAYERS):
        # a package's layer holds its submodules; the top package ("covplan") only itself, so a
        # new module must be given its layer here
        if any(module == m or (module.startswith(m + ".") and m != "covplan") for m in layer):
            return k
    raise AssertionError(f"{module} has no layer in COVPLAN_LAYERS")


def test_covplan_is_layered_one_way() -> None:
    graph = _graph()
    upward = sorted((u, v) for u, vs in graph.items() if u.startswith("covplan")
                    for v in vs if v.startswith("covplan") and _layer(v) > _layer(u))
    assert upward == []
    same = sorted((u, v) for u, vs in graph.items() if u.startswith("covplan") for v in vs
                  if v.startswith("covplan") and _layer(v) == _layer(u)
                  and _layer(u) != COVPLAN_LAYERS.index(("covplan.solvers",))
                  and u != "covplan" and not v.startswith(u + "."))
    assert same == []
