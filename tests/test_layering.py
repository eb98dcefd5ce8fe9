"""The layers: core/ and robots/ stay pure (no web framework, no service code), and the
import graph of core, robots and service has no cycle and no upward import.

The layers, lowest first: ``core._jit`` and ``core.errors``; ``core.model``;
``core.collision``; ``core.search`` and ``core.motion`` (side by side: neither imports the
other); ``core.control``; ``core.pipeline``, ``core.warmup`` and ``core.benchmarks``;
``robots``; ``service``.
A module imports from its own package or from a lower layer only. Every import counts, those
inside functions too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FORBIDDEN = {"fastapi", "pydantic", "starlette", "uvicorn", "service"}
PACKAGES = ("core", "robots", "service")

#: Each unit's layer: a unit may import units of lower layers only (and itself).
LAYERS = {
    "core._jit": 0, "core.errors": 0,
    "core.model": 1,
    "core.collision": 2,
    "core.search": 3, "core.motion": 3,
    "core.control": 4,
    "core.pipeline": 5, "core.warmup": 5, "core.benchmarks": 5,
    "robots": 6,
    "service": 7,
}


@pytest.mark.parametrize("package", ["core", "robots"])
def test_package_imports_no_web_layer(package: str) -> None:
    files = sorted((REPO / package).rglob("*.py"))
    assert files
    for path in files:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            for name in names:
                assert name.split(".")[0] not in FORBIDDEN, f"{path.name} imports {name}"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def import_graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports (``from a import b`` counts as ``a.b`` where
    that is a module, else as ``a``)."""
    files = {_module_name(p): p for pkg in PACKAGES for p in (REPO / pkg).rglob("*.py")}
    graph: dict[str, set[str]] = {name: set() for name in files}
    for name, path in files.items():
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = name.split(".")
                    anchor = anchor[: len(anchor) - node.level + (1 if is_package else 0)]
                    base = ".".join([*anchor, *([base] if base else [])])
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in files else base
                           for a in node.names]
            for target in targets:
                while target and target not in files:  # ``import a.b.c`` of a package
                    target = target.rpartition(".")[0]
                if target and target != name:
                    graph[name].add(target)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (its modules in order, the first again at the end), or
    None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt):], nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def unit(module: str) -> str:
    """The layer unit a module belongs to (``core.search.planner`` -> ``core.search``)."""
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == "core" and len(parts) > 1 else parts[0]


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    bad = []
    for module, targets in graph.items():
        here = unit(module)
        for target in targets:
            there = unit(target)
            if there != here and LAYERS[there] >= LAYERS[here]:
                bad.append(f"{module} imports {target}")
    return sorted(bad)


def test_every_module_has_a_layer() -> None:
    graph = import_graph()
    assert len(graph) > 40
    assert {unit(m) for m in graph} - {"core"} <= set(LAYERS)
    assert "core" in graph and not graph["core"]  # the bare package imports nothing


def test_no_import_cycle() -> None:
    assert find_cycle(import_graph()) is None


def test_no_upward_import() -> None:
    assert upward_imports(import_graph()) == []


def test_the_checks_see_a_cycle_and_an_upward_import() -> None:
    """The two checks on made-up graphs: they can fail."""
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None
    graph = {"core.model.robot": {"core.collision.state"}, "core.collision.state": set(),
             "core.search.planner": {"core.motion.timing"}, "core.motion.timing": set(),
             "service.app": {"core.pipeline"}, "core.pipeline": set()}
    assert upward_imports(graph) == ["core.model.robot imports core.collision.state",
                                     "core.search.planner imports core.motion.timing"]


def test_the_graph_counts_imports_inside_functions() -> None:
    graph = import_graph()
    # service/cli.py imports the app inside its commands only.
    assert "service.app" in graph["service.cli"]
    assert "core.collision.cover" in graph["core.collision.pointsweep"]
