"""A task: start -> step goals, each step planned on its own (cost field, feasibility map,
A*, trajectory, certificate) with what the cup holds and where the part lies then.

Before the first pick the part lies at that pick's goal (its top face under the cup
face) and is an obstacle; between a pick and the next place it is held (one more element
of the arm); after a place it is an obstacle named after it where it was put. The cup
alone may touch the part it picks (in the step that ends at the pick) or has just
placed (in the step that starts there), as MoveIt's touch links; everything else keeps
the margin from it, and the held part keeps the margin from everything, the place pose
included: it is released the margin above its support. A step that cannot be planned
raises the planner's error prefixed with the step, and nothing is returned.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from app.errors import IkError, NarrowspaceError, NoPathError, SceneError
from app.planning.planner import Planner
from app.planning.result import Plan
from app.scene import Endpoint, Obstacle, Scene
from app.scene.payload import Payload, placed_shape
from app.scene.task import TaskStep, initially_held

JOINT_TOL = 1e-6
"""Two steps join when the first one's last configuration is the next one's first to
this (rad, m): otherwise the arm would jump between them."""


@dataclass(frozen=True)
class StepPlan:
    """One planned step of a task."""

    index: int
    """Its place in ``scene.task`` (0 for a plain move)."""
    then: str | None
    """"pick", "place" or None: what happens at its goal."""
    held: bool
    """The part is in the cup during this step's motion."""
    plan: Plan
    """The step's plan (its scene: the step's start, goal, payload and obstacles)."""


@dataclass(frozen=True)
class TaskPlan:
    """Every step of a task, planned and certified, joined end to start."""

    scene: Scene
    steps: tuple[StepPlan, ...]
    plan_time_s: float


def plain_steps(scene: Scene) -> tuple[TaskStep, ...]:
    """The task of a scene: its steps, or its start -> goal move as one step."""
    if scene.task:
        return scene.task
    goal = (
        scene.goal.xz_m
        if scene.goal.xz_m is not None
        else scene.grid.centres_of(np.array([scene.goal.cell_in(scene.grid)]))[0]
    )
    return (TaskStep((float(goal[0]), float(goal[1])), None),)


def step_scene(
    scene: Scene,
    k: int,
    start: Endpoint,
    held: bool,
    lying: Obstacle | None,
    touches: bool,
) -> Scene:
    """The scene step k is planned in: its endpoints, the cup's load, the part where it
    lies (an obstacle) and whether the cup may touch it."""
    step = plain_steps(scene)[k]
    goal = Endpoint(xz_m=step.goal_xz_m) if scene.task else scene.goal
    payload = None if scene.payload is None else dataclasses.replace(scene.payload, held=held)
    obstacles = scene.obstacles + ((lying,) if lying is not None else ())
    return dataclasses.replace(
        scene,
        start=start,
        goal=goal,
        payload=payload,
        task=(),
        obstacles=obstacles,
        cup_touches=lying.name if lying is not None and touches else None,
    )


def part_lying_at(
    planner: Planner, scene: Scene, payload: Payload, xz: tuple[float, float]
) -> Obstacle:
    """The part as the obstacle it is when the level cup at ``xz`` has just left it (or
    is about to pick it): its top face on the cup face."""
    from app.motion.kinematics import CUP_LINK, fk, ik_one

    arm = planner.robot
    q = None
    for branch in ("up", "down"):
        try:
            q = ik_one(arm, xz, scene.plane_y_m, branch)
            break
        except IkError:
            continue
    if q is None:
        raise SceneError(
            "task", f"the cup cannot reach ({xz[0]:g}, {xz[1]:g}) to hold the {payload.name}"
        )
    T = fk(arm, q[None])[CUP_LINK][0]
    return Obstacle(payload.name, placed_shape(payload, T))


def plan_task(planner: Planner, scene: Scene, certify: bool = True) -> TaskPlan:
    """Plan every step of the scene's task (a plain move is one step). Raises the first
    step's error that cannot be planned, prefixed ``task[k] (then pick): ``."""
    t0 = time.perf_counter()
    steps = plain_steps(scene)
    payload = scene.payload
    held = initially_held(steps, payload.held if payload is not None else False)
    lying: Obstacle | None = None
    first_pick = next((k for k, s in enumerate(steps) if s.then == "pick"), None)
    if payload is not None and first_pick is not None and not held:
        lying = part_lying_at(planner, scene, payload, steps[first_pick].goal_xz_m)
    start = scene.start
    out: list[StepPlan] = []
    just_placed = False
    for k, step in enumerate(steps):
        touches = step.then == "pick" or just_placed
        sc = step_scene(scene, k, start, held, lying, touches)
        try:
            p = planner.plan(sc, certify=certify)
            _check_joins(p, step, out[-1].plan if out else None, bool(scene.task))
        except NarrowspaceError as e:
            raise _at_step(e, k, step, bool(scene.task)) from None
        out.append(StepPlan(k, step.then, held, p))
        assert p.trajectory is not None
        end = p.trajectory.cup_xyz_m[-1]
        start = Endpoint(xz_m=(float(end[0]), float(end[2])))
        just_placed = False
        if step.then == "pick":
            held, lying = True, None
        elif step.then == "place" and payload is not None:
            held, just_placed = False, True
            lying = part_lying_at(planner, scene, payload, step.goal_xz_m)
    return TaskPlan(scene, tuple(out), time.perf_counter() - t0)


def _check_joins(p: Plan, step: TaskStep, prev: Plan | None, is_task: bool) -> None:
    """A pick or place happens exactly at its goal, and a step starts where the last
    one ended, in the same configuration."""
    if p.trajectory is None:
        raise NoPathError(f"no arm trajectory: {p.trajectory_error}")
    if step.then is not None and p.endpoint_offsets_m[1] > 0:
        raise NoPathError(
            f"the cup cannot {step.then} exactly at {list(step.goal_xz_m)} (the point itself "
            "is not clear, only its cell's centre)"
        )
    if prev is not None and prev.trajectory is not None:
        a, b = prev.trajectory.positions[-1], p.trajectory.positions[0]
        if p.endpoint_offsets_m[0] > 0 or float(np.abs(a - b).max()) > JOINT_TOL:
            raise NoPathError(
                f"the arm would have to jump between steps (elbow {prev.trajectory.branch} "
                f"-> {p.trajectory.branch}); move this step's goal"
            )


def _at_step(e: NarrowspaceError, k: int, step: TaskStep, is_task: bool) -> NarrowspaceError:
    """The error of step k, saying which step (a plain move's error stays as it was)."""
    if not is_task:
        return e
    what = f"task[{k}]" + (f" (then {step.then})" if step.then else "")
    if isinstance(e, SceneError):
        key = f"task[{k}].goal" if e.key == "goal" else (f"{what} {e.key}" if e.key else what)
        return SceneError(key, e.reason)
    return type(e)(f"{what}: {e}")
