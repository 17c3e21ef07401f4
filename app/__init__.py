"""narrowspace: obstacle-weighted A* for a dual-arm robot working in a narrow box.

Public API::

    from app import load_scene, plan, astar
    p = plan(load_scene())          # the built-in product-box scene
    p.path_cells, p.expansions, p.trajectory

The names are imported on first use (PEP 562): ``narrowspace scenes`` and the other
commands that do not plan never load numpy's numerical stack or numba.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from app.errors import (
        ExportError,
        IkError,
        NarrowspaceError,
        NoPathError,
        RobotError,
        SceneError,
    )
    from app.planning.planner import Plan, Planner, plan
    from app.planning.search import SearchResult, astar
    from app.scene import Scene, load_scene, parse_scene

_WHERE = {
    "ExportError": "app.errors",
    "IkError": "app.errors",
    "NarrowspaceError": "app.errors",
    "NoPathError": "app.errors",
    "RobotError": "app.errors",
    "SceneError": "app.errors",
    "Plan": "app.planning.planner",
    "Planner": "app.planning.planner",
    "plan": "app.planning.planner",
    "SearchResult": "app.planning.search",
    "astar": "app.planning.search",
    "Scene": "app.scene",
    "load_scene": "app.scene",
    "parse_scene": "app.scene",
}

__all__ = [
    "ExportError",
    "IkError",
    "NarrowspaceError",
    "NoPathError",
    "Plan",
    "Planner",
    "RobotError",
    "Scene",
    "SceneError",
    "SearchResult",
    "astar",
    "load_scene",
    "parse_scene",
    "plan",
]

__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module 'app' has no attribute {name!r}")
    value = getattr(importlib.import_module(where), name)
    globals()[name] = value  # the next lookup is a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_WHERE])
