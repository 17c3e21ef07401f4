"""Whole-robot collision checking in the working plane: the fast in-plane model.

Every collision primitive of the URDF and every convex piece of an obstacle footprint
is an element, a convex core in the x-z plane dilated by a radius over an interval of y
along the rail; :mod:`.model` says why a pair's distance is a lower bound of the 3-D
distance and exact for the pairs that matter.

Rooms: :mod:`.kernels` (the compiled geometry), :mod:`.model` (the elements, how they
are built, queries), :mod:`.feasibility` (the per-cell map) and :mod:`.sweep` (swept
checks along a joint path and straight cup segments).
"""

from app.motion.collision.feasibility import (
    FeasibilityMap,
    distance_words,
    feasibility_map,
    obstacle_elements,
    update_feasibility_map,
)
from app.motion.collision.kernels import _closest, _poly_sd
from app.motion.collision.model import (
    MAX_CUP_STEP_M,
    MAX_JOINT_STEP_RAD,
    PAIR_OBSTACLE,
    PAIR_ROBOT,
    PAIR_SELF,
    TOUCH_TOL_M,
    Closest,
    CollisionModel,
    carry_slab,
    clear_enough,
    clearance,
    closest,
    collision_model,
    elements_world,
    in_collision,
)
from app.motion.collision.sweep import (
    SweptClearance,
    densify,
    sample_clear,
    segment_clearance,
    segment_sweep,
    swept_clearance,
)

__all__ = [
    "MAX_CUP_STEP_M",
    "MAX_JOINT_STEP_RAD",
    "PAIR_OBSTACLE",
    "PAIR_ROBOT",
    "PAIR_SELF",
    "TOUCH_TOL_M",
    "Closest",
    "CollisionModel",
    "FeasibilityMap",
    "SweptClearance",
    "_closest",
    "_poly_sd",
    "carry_slab",
    "clear_enough",
    "clearance",
    "closest",
    "collision_model",
    "densify",
    "distance_words",
    "elements_world",
    "feasibility_map",
    "obstacle_elements",
    "update_feasibility_map",
    "in_collision",
    "sample_clear",
    "segment_clearance",
    "segment_sweep",
    "swept_clearance",
]
