"""narrowspace: obstacle-weighted A* for a dual-arm robot working in a narrow box.

Public API::

    from app import load_scene, plan, astar
    p = plan(load_scene())          # the built-in product-box scene
    p.path_cells, p.expansions, p.trajectory
"""

from app._numba_cache import ensure_cache_dir

ensure_cache_dir()  # before any module that compiles with cache=True is imported

from app.errors import (  # noqa: E402
    ExportError,
    IkError,
    NarrowspaceError,
    NoPathError,
    RobotError,
    SceneError,
)
from app.planning.planner import Plan, Planner, plan  # noqa: E402
from app.planning.search import SearchResult, astar  # noqa: E402
from app.scene import Scene, load_scene, parse_scene  # noqa: E402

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
