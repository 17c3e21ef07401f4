"""The plans the golden test pins: every shipped scene under every cost method and both
connectivities, plus ``--set`` variants that reach the other code paths (a finer grid,
weights, C, combine, epsilon, arm constraints, smoothing, the margin).

Shared by ``make_golden.py`` (which writes ``plans.npz``) and ``tests/test_golden.py``.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

SCENES = ("product_box", "low_start", "deep_box", "tight_gap")
METHODS = ("paper", "uniform", "empirical")
VARIANTS: tuple[tuple[str, ...], ...] = (
    ("grid=[40,40]",),
    ("grid=[30,27]", "search.connectivity=8"),
    ("obstacles[0].weight=0.5", "obstacles[3].weight=9"),
    ("cost.C=20",),
    ("cost.combine=sum",),
    ("search.heuristic_weight=2.5",),
    ("search.arm_constraints=false",),
    ("trajectory.smoothing=false",),
    ("search.arm_margin=0.012",),
    ("trajectory.max_acceleration=0.7",),
    ("start=[0.12, 0.14]",),
    ("goal=[0.9, 0.7]",),
)


def cases() -> Iterator[tuple[str, str, tuple[str, ...]]]:
    """(case id, scene name, overrides)."""
    for scene in SCENES:
        for method in METHODS:
            for conn in (4, 8):
                over = (f"cost.method={method}", f"search.connectivity={conn}")
                yield f"{scene}/{method}/{conn}", scene, over
    for k, over in enumerate(VARIANTS):
        for scene in ("product_box", "low_start"):
            yield f"{scene}/variant{k}", scene, over


def record(scene_name: str, overrides: tuple[str, ...]) -> dict[str, Any]:
    """Plan one case and return every array and number that defines its result."""
    from app.errors import NarrowspaceError
    from app.planning.planner import Planner
    from app.scene import builtin_scenes, load_scene

    try:
        scene = load_scene(builtin_scenes()[scene_name], overrides)
        p = Planner().plan(scene)
    except NarrowspaceError as e:
        return {"error": np.array(f"{type(e).__name__}: {e}")}
    out: dict[str, Any] = {
        "cost_field": p.cost_field,
        "blocked": p.blocked,
        "path": p.path_cells,
        "path_cost": np.float64(p.path_cost),
        "expansions": np.int64(p.expansions),
        "expanded": p.search.expanded,
        "C": np.float64(np.nan if p.C_used is None else p.C_used),
        # Obstacle cells are not checked for the arm (the search blocks them anyway).
        "feasible": (
            np.zeros((0, 0), bool) if p.feasible is None else p.feasible & ~p.geometry.occupied
        ),
        "trajectory_error": np.array(p.trajectory_error or ""),
    }
    t = p.trajectory
    if t is not None:
        out |= {
            "t_times": t.times_s,
            "t_positions": t.positions,
            "t_velocities": t.velocities,
            "t_accelerations": t.accelerations,
            "t_cup": t.cup_xyz_m,
            "t_waypoints": t.waypoints_xz_m,
            "t_min_clearance": np.float64(t.min_clearance_m),
            "t_branch": np.array(t.branch),
            "t_smoothed": np.bool_(t.smoothed),
        }
    return out
