"""Cache keys of the Planner: scenes with the fields that cannot change a result blanked."""

from __future__ import annotations

from dataclasses import replace

from app.planning.cost import COST_METHODS
from app.scene import CostSpec, Endpoint, Scene, SearchSpec, TrajectorySpec
from app.scene.moving import MovingArm

# Cache keys are scenes with the fields that cannot change a cached result blanked
# out: every other field, including any added later, is part of the key. A hand-made
# key tuple once missed the arm margin and served a stale cost-to-go.
_NO_POINT = Endpoint()


def _geometry_key(scene: Scene) -> Scene:
    """What the rasterized obstacles and their distance fields depend on."""
    return replace(
        scene,
        name="",
        source="",
        obstacles=tuple(replace(o, name="", weight=1.0) for o in scene.obstacles),
        # where the cup touches a part, the cells it stands in are not blocked by it
        start=_NO_POINT if scene.cup_touches is None else scene.start,
        goal=_NO_POINT if scene.cup_touches is None else scene.goal,
        task=(),
        cost=CostSpec(),
        search=SearchSpec(),
        trajectory=TrajectorySpec(),
        # the slab is the moving group's: its tool angle (a turn about y), the other
        # arm's pose and the elbow branch a step keeps cannot change it
        moving=MovingArm(scene.moving.group),
    )


def _model_key(scene: Scene) -> Scene:
    """... and the collision models of the moving arm (its tool angle, which IK and the
    sweeps hold, and where the other arm is, besides the geometry)."""
    return replace(_geometry_key(scene), moving=replace(scene.moving, branch=None))


def _feasibility_key(scene: Scene) -> Scene:
    """... and the arm feasibility map (the margin, besides the models)."""
    return replace(_model_key(scene), search=SearchSpec(arm_margin_m=scene.search.arm_margin_m))


def _field_key(scene: Scene) -> Scene:
    """... and the cost field with its search mask (the start and goal only through the
    empirical method's G = 0 there)."""
    ends = COST_METHODS[scene.cost.method].uses_endpoints
    return replace(
        scene,
        name="",
        source="",
        obstacles=tuple(replace(o, name="") for o in scene.obstacles),
        start=scene.start if ends else _NO_POINT,
        goal=scene.goal if ends else _NO_POINT,
        search=replace(scene.search, connectivity=4, heuristic_weight=1.0),
        trajectory=TrajectorySpec(),
    )


def _motion_key(scene: Scene) -> Scene:
    """... and a timed motion along a given path (the exact endpoints, the trajectory
    spec and the margin, besides the geometry; not the cost: a weight change that keeps
    the path keeps its motion)."""
    return replace(
        _geometry_key(scene),
        start=scene.start,
        goal=scene.goal,
        search=SearchSpec(arm_margin_m=scene.search.arm_margin_m),
        trajectory=scene.trajectory,
        moving=scene.moving,
    )


def _cost_to_go_key(scene: Scene) -> Scene:
    """... and a goal-rooted cost-to-go (the goal and the connectivity as well)."""
    return replace(
        _field_key(scene),
        goal=scene.goal,
        search=replace(scene.search, heuristic_weight=1.0),
    )
