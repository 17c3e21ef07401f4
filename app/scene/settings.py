"""The scene's plain sections: ``search`` and ``trajectory`` (checked keys, no arrays).

Apart from the rest of the model so that the scene list (``narrowspace scenes``) can
read a file's ``search`` block without importing numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from app.scene import checks
from app.scene.fields import key

CONNECTIVITIES = (4, 8)


@dataclass(frozen=True)
class SearchSpec:
    connectivity: Literal[4, 8] = field(
        default=4,
        metadata=key(
            "connectivity", checks.one_of(CONNECTIVITIES, "4 or 8"), export="connectivity"
        ),
    )
    heuristic_weight: float = field(
        default=1.0,
        metadata=key("heuristic_weight", checks.at_least(1.0), export="heuristic_weight"),
    )
    """epsilon >= 1; the path cost is at most epsilon times the optimum."""
    arm_constraints: bool = field(
        default=True, metadata=key("arm_constraints", checks.boolean, export="arm_constraints")
    )
    """True: search only cells where the whole arm fits; False: the paper's setting."""
    arm_margin_m: float = field(
        default=0.005, metadata=key("arm_margin", checks.at_least(0.0), export="arm_margin_m")
    )
    """Whole-arm clearance a cell needs to count as feasible, metres. Checking only cell
    centres at 0 m lets the swept motion between two neighbours graze a wall; 5 mm keeps
    it clear at every resolution of the built-in scenes."""


@dataclass(frozen=True)
class TrajectorySpec:
    smoothing: bool = field(default=True, metadata=key("smoothing", checks.boolean))
    """Shortcut the grid staircase where the whole-arm clearance allows it."""
    max_acceleration: float = field(default=2.0, metadata=key("max_acceleration", checks.positive))
    """Acceleration limit of every carry joint, rad/s^2 (m/s^2 for the rail)."""
