"""The layers of docs/design.md, read from the source: which package imports which, no import cycle
between modules, and no import inside a function that stands in for a module-level one a cycle forbids.

Imports are read with ``ast`` (nothing is executed); imports under ``if TYPE_CHECKING:`` are annotations
only and not counted. A module's imports are the project modules it names (``import a.b``, ``from a
import b`` where ``a.b`` is a module, ``from a.b import name``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("scenarios", "logs", "dersim", "statics", "studies")

ALLOWED = {
    "scenarios": {"scenarios"},
    "logs": {"logs", "scenarios"},
    "dersim": {"dersim", "scenarios", "logs"},
    "statics": {"statics", "scenarios", "logs"},
    "studies": {"studies", "dersim", "statics", "scenarios", "logs"},
}
"""Which packages each package may import: the engines sit on scenarios and logs and not on each other;
studies sits on both engines. ``dersim.cli`` (the command line) sits on top of everything."""

ENTRY_POINTS = {"dersim.cli", "dersim.__main__", "statics.cli", "statics.__main__"}


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    """The project module a dotted name refers to (the longest prefix that is one), or None."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        candidate = ".".join(parts[:k])
        if candidate in MODULES:
            return candidate
    return None


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _targets(node: ast.Import | ast.ImportFrom, module: str) -> set[str]:
    if isinstance(node, ast.Import):
        return {m for alias in node.names if (m := _resolve(alias.name))}
    base = node.module or ""
    if node.level:
        package = module.split(".")
        if MODULES[module].name != "__init__.py":
            package = package[:-1]
        package = package[: len(package) - node.level + 1]
        base = ".".join(package + ([base] if base else []))
    found = set()
    for alias in node.names:
        target = _resolve(f"{base}.{alias.name}") or _resolve(base)
        if target:
            found.add(target)
    return found


def _imports(module: str) -> tuple[set[str], set[str]]:
    """(module-level imports, imports inside functions) of one module, project modules only."""
    tree = ast.parse(MODULES[module].read_text(), filename=str(MODULES[module]))
    top: set[str] = set()
    local: set[str] = set()

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for grandchild in child.orelse:
                    visit(grandchild, in_function)
                continue
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                (local if in_function else top).update(_targets(child, module) - {module})
            visit(child, in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)))

    visit(tree, False)
    return top, local


GRAPH = {m: _imports(m) for m in MODULES}


def _reaches(graph: dict[str, set[str]], start: str, goal: str) -> bool:
    seen, stack = set(), [start]
    while stack:
        m = stack.pop()
        if m == goal:
            return True
        if m not in seen:
            seen.add(m)
            stack.extend(graph.get(m, ()))
    return False


def test_the_reader_sees_the_project() -> None:
    assert len(MODULES) > 100
    assert "dersim.model" in GRAPH["dersim.system"][0]
    assert "statics.continuation" in GRAPH["studies.atlas_follow"][0]


@pytest.mark.parametrize("package", PACKAGES)
def test_a_package_imports_only_the_layers_below_it(package: str) -> None:
    wrong = sorted(f"{m} -> {t}" for m, (top, local) in GRAPH.items()
                   if m.split(".")[0] == package and m not in ENTRY_POINTS
                   for t in top | local if t.split(".")[0] not in ALLOWED[package])
    assert not wrong, "imports across the layers: " + ", ".join(wrong)


def test_no_import_cycle_between_modules() -> None:
    top = {m: imports[0] for m, imports in GRAPH.items()}
    cycles = sorted(f"{a} <-> {b}" for a in top for b in top[a] if a < b and _reaches(top, b, a))
    assert not cycles, "module-level import cycles through: " + ", ".join(cycles)


def test_no_function_level_import_dodges_a_cycle() -> None:
    """An import inside a function is kept only where the same import at the top would make no cycle
    (it defers an optional or costly dependency), never to break one."""
    top = {m: imports[0] for m, imports in GRAPH.items()}
    dodges = sorted(f"{m} -> {t}" for m, (_, local) in GRAPH.items() for t in local
                    if _reaches(top, t, m))
    assert not dodges, "function-level imports that a cycle forbids at module level: " + ", ".join(dodges)


def test_the_cycle_finder_finds_a_cycle() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _reaches(graph, "b", "a") and _reaches(graph, "c", "b")
    assert not _reaches(graph, "a", "d")
