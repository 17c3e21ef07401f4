"""Whole-robot collision checking in the working plane: the fast in-plane model.

Every collision primitive of the URDF and every convex piece of an obstacle footprint
is an *element*: a convex core in the x-z plane (a point, a segment or a polygon)
dilated by a radius, standing for a solid whose projection onto x-z it is, over an
interval of y along the rail. For two elements

    s = sd(core_a, core_b) - r_a - r_b        (signed distance of the projections)
    g = gap between their y intervals (0 when they overlap)
    d = s if g == 0 else sqrt(max(s, 0)**2 + g**2)

is a lower bound of the 3-D distance of the solids (a point pair's squared distance is
its x-z part plus its y part), so ``d > 0`` proves them apart. It is the exact 3-D
distance for the pairs that matter: two primitives symmetric about the same plane
y = const (every part of the carry arm about its working plane, so the tool against
the forearm is exact), and a primitive against an obstacle prism whose y range covers
the primitive's. The URDF's primitives map as: sphere -> disc; cylinder along a link
in the plane -> its axis rectangle, or, capped by spheres of its radius, the capsule
(segment dilated by the radius); cylinder along y -> disc; box with an edge along y ->
its rectangle. Any other orientation is replaced by the convex hull of its bounding
box's shadow (larger: a lower bound still, not exact).

Checked pairs (:class:`CollisionModel`): every moving carry-arm element against every
obstacle element, against the robot's static parts (rail beam, legs, the parked weld
arm and its carriage on the shared rail) and against the other carry-arm links, all
minus the link pairs the SRDF disables. Negative values are depths of overlap.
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
    "segment_clearance",
    "segment_sweep",
    "swept_clearance",
]
