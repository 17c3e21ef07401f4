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

import numpy as np

from app.errors import IkError, NarrowspaceError, NoPathError, SceneError
from app.planning.planner import Planner
from app.planning.result import Plan, StepPlan, TaskPlan
from app.scene import Endpoint, Obstacle, Scene
from app.scene.payload import Payload, placed_shape
from app.scene.task import CARRY, TaskStep, initially_held

JOINT_TOL = 1e-6
"""Two steps join when the first one's last configuration is the next one's first to
this (rad, m): otherwise the arm would jump between them."""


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
    goal = Endpoint(xz_m=_carry_goal_xz(step, k, scene)) if scene.task else scene.goal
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


def _carry_goal_xz(step: TaskStep, k: int, scene: Scene) -> tuple[float, float]:
    """The goal of a step this planner plans: the carry arm to a point of its plane. A
    step of another arm, to a named state, welding a seam or after a rail move is refused
    (SceneError naming the step) until the job planner plans it."""
    at_plane = step.rail_m is None or step.rail_m == scene.plane_y_m
    if step.arm == CARRY and step.goal_xz_m is not None and at_plane:
        return step.goal_xz_m
    what = (
        f"weld: {step.weld_seam}" if step.weld_seam is not None
        else f"goal: {step.goal_state}" if step.goal_state is not None
        else f"rail: {step.rail_m:g}" if step.rail_m is not None and step.arm == CARRY
        else f"arm: {step.arm}"
    )  # fmt: skip
    raise SceneError(
        f"task[{k}]",
        f"{what} is not planned yet; a step plans the {CARRY} arm to goal: [x, z] at plane.rail",
    )


def part_lying_at(
    planner: Planner, scene: Scene, payload: Payload, xz: tuple[float, float]
) -> Obstacle:
    """The part as the obstacle it is when the level cup at ``xz`` has just left it (or
    is about to pick it): its top face on the cup face."""
    from app.motion.kinematics import fk, ik_one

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
    T = fk(arm, q[None])[arm.link_names[4]][0]  # the tool (cup) frame
    return Obstacle(payload.name, placed_shape(payload, T))


def plan_task(planner: Planner, scene: Scene, certify: bool = True) -> TaskPlan:
    """Plan every step of the scene's task (a plain move is one step). Raises the first
    step's error that cannot be planned, prefixed ``task[k] (then pick): ``."""
    t0 = time.perf_counter()
    steps = plain_steps(scene)
    for k, s in enumerate(steps):
        _carry_goal_xz(s, k, scene)
    payload = scene.payload
    held = initially_held(steps, payload.held if payload is not None else False)
    lying: Obstacle | None = None
    first_pick = next((k for k, s in enumerate(steps) if s.then == "pick"), None)
    if payload is not None and first_pick is not None and not held:
        lying = part_lying_at(
            planner, scene, payload, _carry_goal_xz(steps[first_pick], first_pick, scene)
        )
    start = scene.start
    out: list[StepPlan] = []
    just_placed = False
    for k, step in enumerate(steps):
        touches = step.then == "pick" or just_placed
        sc = step_scene(scene, k, start, held, lying, touches)
        try:
            p = planner.plan(sc, certify=certify)
            _check_joins(p, step, out[-1].plan if out else None)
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
            lying = part_lying_at(planner, scene, payload, _carry_goal_xz(step, k, scene))
    return TaskPlan(scene, tuple(out), time.perf_counter() - t0)


def _check_joins(p: Plan, step: TaskStep, prev: Plan | None) -> None:
    """A pick or place happens exactly at its goal, and a step starts where the last
    one ended, in the same configuration."""
    if p.trajectory is None:
        raise NoPathError(f"no arm trajectory: {p.trajectory_error}")
    if step.then is not None and p.endpoint_offsets_m[1] > 0:
        raise NoPathError(
            f"the cup cannot {step.then} exactly at {list(step.goal_xz_m or ())} (the point itself "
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
        if e.key == "goal":
            return SceneError(f"task[{k}].goal", e.reason)
        if e.key == "start" and k > 0:  # the step starts where the one before ended
            return SceneError(f"task[{k - 1}].goal", f"{what} starts here, but {e.reason}")
        return SceneError(f"{what} {e.key}" if e.key else what, e.reason)
    return type(e)(f"{what}: {e}")


# ----------------------------------------------------------------- the task as one plan


def step_bounds_s(task: TaskPlan) -> np.ndarray:
    """(k + 1,) the time each step starts along the whole task, then its end."""
    d = [float(st.plan.trajectory.times_s[-1]) for st in task.steps]  # type: ignore[union-attr]
    return np.concatenate([[0.0], np.cumsum(d)])


def step_at(task: TaskPlan, t_s: float) -> int:
    """The index (into ``task.steps``) of the step playing at time t_s of the task."""
    b = step_bounds_s(task)
    return int(np.clip(np.searchsorted(b, t_s, side="right") - 1, 0, len(task.steps) - 1))


def whole_plan(task: TaskPlan) -> Plan:
    """The task as one Plan to show and play: the first held step's cost field and
    maps (the carry; the first step without a part), every step's cells, its motion
    and its certificate one after the other, times running on."""
    from app.motion.certify import Certificate
    from app.motion.trajectory import Trajectory
    from app.planning.search import SearchResult

    plans = [st.plan for st in task.steps]
    base = next((st.plan for st in task.steps if st.held), plans[0])
    trajs = [p.trajectory for p in plans]
    certs = [p.certificate for p in plans]
    assert all(t is not None for t in trajs)
    b = step_bounds_s(task)
    tt = [t for t in trajs if t is not None]
    worst_sweep = min((t.sweep for t in tt), key=lambda s: s.min_clearance_m)
    traj = Trajectory(
        tt[0].joint_names,
        np.concatenate([t.times_s[1 if k else 0 :] + b[k] for k, t in enumerate(tt)]),
        np.concatenate([t.positions[1 if k else 0 :] for k, t in enumerate(tt)]),
        np.concatenate([t.velocities[1 if k else 0 :] for k, t in enumerate(tt)]),
        np.concatenate([t.accelerations[1 if k else 0 :] for k, t in enumerate(tt)]),
        np.concatenate([t.cup_xyz_m[1 if k else 0 :] for k, t in enumerate(tt)]),
        tt[0].branch,
        worst_sweep,
        float(b[-1]),
        any(t.smoothed for t in tt),
        np.concatenate([t.waypoints_xz_m for t in tt]),
    )
    cert = None
    if all(c is not None for c in certs):
        cs = [c for c in certs if c is not None]
        names: list[tuple[str, str]] = []
        index: dict[tuple[str, str], int] = {}
        remap = []
        for c in cs:
            m = []
            for n in c.pair_names:
                if n not in index:
                    index[n] = len(names)
                    names.append(n)
                m.append(index[n])
            remap.append(np.array(m + [-1], dtype=np.int64))
        k_min = int(np.argmin([c.min_clearance_m for c in cs]))
        w = cs[k_min]
        cert = Certificate(
            ok=all(c.ok for c in cs),
            min_clearance_m=w.min_clearance_m,
            pair=w.pair,
            at_time_s=w.at_time_s + float(b[k_min]),
            margin_m=w.margin_m,
            samples=sum(c.samples for c in cs),
            time_s=np.concatenate([c.time_s + b[k] for k, c in enumerate(cs)]),
            clearance_m=np.concatenate([c.clearance_m for c in cs]),
            points_m=np.concatenate([c.points_m for c in cs]),
            sample_pair=np.concatenate([r[c.sample_pair] for r, c in zip(remap, cs, strict=True)]),
            pair_names=tuple(names),
            queries=sum(c.queries for c in cs),
        )
    search = SearchResult(
        np.concatenate([p.search.path[1 if k else 0 :] for k, p in enumerate(plans)]),
        float(sum(p.search.cost for p in plans)),
        sum(p.search.expansions for p in plans),
        float(sum(p.search.duration_s for p in plans)),
        np.logical_or.reduce([p.search.expanded for p in plans]),
    )
    return dataclasses.replace(
        base,
        start_cell=plans[0].start_cell,
        goal_cell=plans[-1].goal_cell,
        search=search,
        path_length_m=float(sum(p.path_length_m for p in plans)),
        min_clearance_cells=min(p.min_clearance_cells for p in plans),
        trajectory=traj,
        certificate=cert,
        plan_time_s=task.plan_time_s,
        endpoint_offsets_m=(plans[0].endpoint_offsets_m[0], plans[-1].endpoint_offsets_m[1]),
        repaired_cells=tuple(c for p in plans for c in p.repaired_cells),
        task=task,
    )
