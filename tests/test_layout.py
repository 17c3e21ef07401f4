"""The house drawn from the code's imports (read with ast, every import counted: module
level, inside functions and under TYPE_CHECKING): no circle, no upward import across
the wings, and the browser app's rooms see only their context."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent / "app"

WING_RANK = {"scene": 0, "motion": 1, "planning": 2, "paper": 3, "tools": 3, "ui": 4, "cli": 5}
"""Imports point down this order: scene < motion < planning < paper, tools < ui < cli."""

ROOT_USERS = {"app.ui.serve", "app.cli"}
"""The modules that may import the composition root (app.ui.app)."""

SHAPE_CLASSES = {"RectShape", "PolygonShape", "MeshShape"}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, ast.Module]:
    return {module_name(p): ast.parse(p.read_text(), str(p)) for p in sorted(ROOT.rglob("*.py"))}


def imports_of(name: str, tree: ast.Module, known: set[str]) -> set[str]:
    """The modules of the package ``name`` imports (``from x import y`` counts as x.y
    when that is a module, else as x)."""
    package = name if (ROOT.parent / name.replace(".", "/") / "__init__.py").exists() else None
    base = package or name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "app"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parent = base.rsplit(".", node.level - 1)[0] if node.level > 1 else base
                mod = f"{parent}.{node.module}" if node.module else parent
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "app":
                continue
            for a in node.names:
                out.add(f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod)
    return {m for m in out if m in known and m != name}


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    trees = modules()
    known = set(trees)
    return {name: imports_of(name, tree, known) for name, tree in trees.items()}


def wing(name: str) -> str | None:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in WING_RANK else None


def cycle_in(graph: dict[str, set[str]], within: str) -> list[str] | None:
    """A circle of imports among the modules under ``within``, or None."""
    nodes = {n for n in graph if n.startswith(within)}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph[n] & nodes):
            if state.get(m) == 1:
                return stack[stack.index(m) :] + [m]
            if m not in state and (found := visit(m)) is not None:
                return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(nodes):
        if n not in state and (found := visit(n)) is not None:
            return found
    return None


def test_the_import_graph_is_read(graph):
    """The reader sees the package (a guard against a test that checks nothing)."""
    assert "app.ui.editor" in graph["app.ui.app"]
    assert "app.ui.context" in graph["app.ui.editor"]
    assert "app.scene" in graph["app.planning.planner"]
    assert cycle_in({"a.x": {"a.y"}, "a.y": {"a.x"}}, "a.") == ["a.x", "a.y", "a.x"]


@pytest.mark.parametrize("package", ["app.ui", "app"])
def test_no_import_circle(graph, package):
    """No module reaches itself through imports (inside the UI, and in the whole app)."""
    # app/__init__.py re-exports the public API from below; it is nobody's dependency.
    g = {n: deps - {"app"} for n, deps in graph.items() if n != "app"}
    assert cycle_in(g, package + ".") is None


def test_no_import_points_up_the_wings(graph):
    """scene < motion < planning < paper, tools < ui < cli: never the other way."""
    upward = [
        (n, m)
        for n, deps in graph.items()
        for m in deps
        if wing(n) and wing(m) and WING_RANK[wing(m)] > WING_RANK[wing(n)]  # type: ignore[index]
    ]
    assert upward == []


def test_only_the_roots_users_import_the_app_class(graph):
    """No room (no module of app/ui but the root's own users) imports app.ui.app."""
    users = {n for n, deps in graph.items() if "app.ui.app" in deps}
    assert users <= ROOT_USERS, users - ROOT_USERS


def rooms(trees: dict[str, ast.Module]) -> set[str]:
    """Modules of app/ui that define a Room."""
    return {
        name
        for name, tree in trees.items()
        if name.startswith("app.ui.")
        for node in ast.walk(tree)
        if isinstance(node, ast.ClassDef)
        and any(isinstance(b, ast.Name) and b.id == "Room" for b in node.bases)
    }


def test_no_room_imports_another_room(graph):
    """A room sees its context, never a sibling room (app.ui.app composes them)."""
    found = rooms(modules())
    assert {"app.ui.editor", "app.ui.gizmos", "app.ui.weights", "app.ui.upload"} <= found
    crossing = [(n, m) for n in found for m in graph[n] & found]
    assert crossing == []


def test_the_ui_asks_no_shape_its_kind_outside_the_kinds_table():
    """No isinstance(..., RectShape / PolygonShape / MeshShape) in app/ui: per-kind
    behaviour is app.ui.kinds' table."""
    hits = []
    for name, tree in modules().items():
        if not name.startswith("app.ui"):
            continue
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Name)
                and node.func.id == "isinstance"
                and len(node.args) == 2
                and SHAPE_CLASSES
                & {n.id for n in ast.walk(node.args[1]) if isinstance(n, ast.Name)}
            ):
                hits.append((name, node.lineno))
    assert hits == []


def test_no_ui_variable_is_named_after_the_package():
    """``app = ...`` would shadow the package ``app`` the module imports from."""
    hits = [
        (name, node.lineno)
        for name, tree in modules().items()
        if name.startswith("app.ui")
        for node in ast.walk(tree)
        if isinstance(node, ast.Name) and node.id == "app" and isinstance(node.ctx, ast.Store)
    ]
    assert hits == []


def test_no_ui_file_is_over_550_lines():
    """A room is one concept: none grows past about 550 lines."""
    long = {
        p.name: n
        for p in (ROOT / "ui").glob("*.py")
        if (n := len(p.read_text().splitlines())) > 550
    }
    assert long == {}
