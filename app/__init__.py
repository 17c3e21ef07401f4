"""narrowspace: obstacle-weighted A* for a dual-arm robot working in a narrow box.

Public API::

    from app import load_scene, plan, astar
    p = plan(load_scene())          # the built-in product-box scene
    p.path_cells, p.expansions, p.trajectory
"""

from app.errors import ExportError, IkError, NarrowspaceError, NoPathError, RobotError, SceneError
from app.plan import Plan, Planner, plan
from app.scene import Scene, load_scene, parse_scene
from app.search import SearchResult, astar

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
