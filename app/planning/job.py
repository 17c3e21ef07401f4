"""A job: task steps of either arm, each planned in order into certified motions
(:class:`~app.planning.result.Segment`), the arm that does not move holding the pose it
ended its last motion in.

A step names its arm (``arm: carry | weld``, default carry), and one of: a point in the
plane (``goal: [x, z]``, maybe ``then: pick | place``), a named state of that arm
(``goal: park``: its SRDF group state), or a seam to weld (``weld: <name>``). Its plane
is the rail position it gives (``rail:``), the state's, the seam's, or where the arm
is. How each is moved:

- In the plane: the paper's A* (:meth:`Planner.plan`) with the moving arm's tool at its
  angle (the carry arm's cup level; the weld gun at the torch angle), the other arm and
  both carriages obstacles where they are.
- To another plane: A* to the *transfer point* (the scene's ``start``, clear of the box
  in front of it) in the plane it is in, then a joint move to the transfer point in the
  new plane (the slide, certified in 3-D with both carriages against every obstacle it
  passes).
- To a state: A* to the transfer point, then a joint move to the state's joint values.
- A weld: into the seam's plane as above, A* to the pre-weld point (the weld start
  backed off along the gun by APPROACH_M), the approach line, the weld (a line of the
  nozzle at the torch angle, or the rail alone for a seam along the rail) at the weld
  speed, the retreat line.

An arm that starts at a state (the weld arm at its park) reaches the plane with one
joint move. Every motion keeps ``search.arm_margin`` in 3-D (also while welding: a
stricter check than a torch's allowed contact). A step that cannot be planned raises
its error prefixed with the step; nothing is returned.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Hashable
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from app.errors import NarrowspaceError, NoPathError, RobotError, SceneError
from app.planning.arms import arm_words, group_named
from app.planning.job_steps import JobStep, at_step, job_steps, seam_named
from app.planning.job_weld import weld
from app.planning.planner import Planner
from app.planning.result import Plan, Segment, StepPlan, TaskPlan
from app.planning.task import part_lying_at
from app.scene import Endpoint, Obstacle, Scene
from app.scene.moving import MovingArm
from app.scene.task import initially_held
from app.scene.weld import Seam

if TYPE_CHECKING:
    from app.motion.kinematics import Arm
    from app.planning.moves import Motion

_T = TypeVar("_T")
_NO_SCENE = Scene("", (0.0, 0.0), (1.0, 1.0), 0.0, (1, 1), (), Endpoint(), Endpoint())
"""A scene only to ask the planner for an arm by its group (its arms are cached)."""

SAME_M = 1e-6
"""Two tool points or rail positions this close are the same."""


class _Job:
    """The state of a job being planned: each arm's configuration, the part."""

    def __init__(self, planner: Planner, scene: Scene, certify: bool) -> None:
        self.planner = planner
        self.scene = scene
        self.certify = certify
        self.carry = planner.robot
        self.q: dict[str, np.ndarray | None] = {self.carry.group: None}
        for g in self.carry.model.groups:
            if g != self.carry.group:
                self.q[g] = np.array(
                    [
                        self.carry.model.group_state(g, "park")[n]
                        for n in _arm(planner, g).joint_names
                    ]
                )
        payload = scene.payload
        steps = job_steps(scene)
        self.held = initially_held(scene.task, payload.held if payload is not None else False)
        self.lying: Obstacle | None = None
        first_pick = next((s for s in steps if s.then == "pick"), None)
        if payload is not None and first_pick is not None and not self.held:
            assert first_pick.goal_xz_m is not None
            self.lying = part_lying_at(planner, scene, payload, first_pick.goal_xz_m)
        self.just_placed = False
        self.segments: list[Segment] = []
        self.steps: list[StepPlan] = []

    # -- the arm of a step ------------------------------------------------------------

    def request(self, group: str, angle: float) -> MovingArm:
        others: list[tuple[str, float]] = []
        for g, q in self.q.items():
            if g != group and q is not None:
                others += list(zip(_arm(self.planner, g).joint_names, map(float, q), strict=True))
        if self.q.get(self.carry.group) is None and group != self.carry.group:
            raise SceneError("task", "the carry arm must move first (it starts at start:)")
        return MovingArm(
            "" if group == self.carry.group else group, angle, others_q=tuple(others) or None
        )

    def scene_for(self, req: MovingArm, rail: float, start: Endpoint, touches: bool) -> Scene:
        arm = self.planner.arm(dataclasses.replace(self.scene, moving=req))
        from app.motion.kinematics import cup_xyz

        q0 = np.array([rail, 0.0, 0.0, 0.0])
        plane_y = float(cup_xyz(arm, q0)[1])
        is_carry = req.group == ""
        req = dataclasses.replace(req, branch=self.branch_of(arm))
        payload = self.scene.payload
        if payload is not None:
            payload = dataclasses.replace(payload, held=self.held) if is_carry else None
        lying = self.lying
        return dataclasses.replace(
            self.scene,
            plane_y_m=plane_y,
            moving=req,
            start=start,
            payload=payload,
            task=(),
            obstacles=self.scene.obstacles + ((lying,) if lying is not None else ()),
            cup_touches=lying.name if lying is not None and touches and is_carry else None,
        )

    def remember(self, sc: Scene, key: Hashable, make: Callable[[], _T]) -> _T:
        """``make()`` cached in the planner by the scene and ``key``; a refusal is cached
        as well (and raised again), so an unchanged job's replan repeats no check."""

        def attempt() -> object:
            try:
                return make()
            except NarrowspaceError as e:
                return e

        out = self.planner.remember(sc, key, attempt)
        if isinstance(out, NarrowspaceError):
            raise out
        return out  # type: ignore[return-value]

    # -- motions ------------------------------------------------------------------------

    def add(self, st: JobStep, kind: str, sc: Scene, m: Motion, seam: Seam | None = None) -> None:
        arm = self.planner.arm(sc)
        full = arm.full_cfg(m.positions[0])
        others = tuple(
            (n, float(v))
            for n, v in zip(arm.urdf_joint_order, full, strict=True)
            if n not in arm.joint_names
        )
        self.segments.append(
            Segment(
                st.index, kind, arm.group, arm.joint_names, m.times_s, m.positions,
                m.velocities, m.accelerations, m.tool_xyz_m, others,
                self.held and arm.group == self.carry.group, m.certificate,
                arm.tool_angle_rad, None, seam, None, self.lying, sc.cup_touches is not None,
            )
        )  # fmt: skip
        self.q[arm.group] = m.positions[-1].copy()

    def move(self, st: JobStep, sc: Scene, goal_xz: tuple[float, float], then: str | None) -> None:
        """A* in the plane of ``sc`` from its start to goal_xz."""
        sc = dataclasses.replace(sc, goal=Endpoint(xz_m=goal_xz))
        self._add_plan(st, sc, self.planner.plan(sc, certify=self.certify), then)

    def _add_plan(self, st: JobStep, sc: Scene, p: Plan, then: str | None) -> None:
        """An in-plane plan as the next segment: it must start where the arm is and, for
        a pick, a place or a weld's approach, end at its goal point itself."""
        from app.planning.moves import Motion

        if p.trajectory is None or p.certificate is None:
            raise NoPathError(f"no arm trajectory: {p.trajectory_error}")
        arm = self.planner.arm(sc)
        q_now = self.q[arm.group]
        t = p.trajectory
        if q_now is not None and float(np.abs(t.positions[0] - q_now).max()) > 1e-6:
            raise NoPathError(
                f"the {arm_words(arm)} would have to jump to start this move (elbow "
                f"{t.branch}); move the goal"
            )
        if p.endpoint_offsets_m[1] > 0:
            goal = sc.goal.xz_m
            assert goal is not None
            raise NoPathError(
                f"the {arm_words(arm)} cannot {then or 'stop'} exactly at "
                f"({goal[0]:g}, {goal[1]:g}) (the point itself is not clear, only its cell's centre)"
            )
        m = Motion(
            t.times_s, t.positions, t.velocities, t.accelerations, t.cup_xyz_m, p.certificate
        )
        self.add(st, "move", sc, m)
        self.segments[-1] = dataclasses.replace(self.segments[-1], plan=p, then=then)
        self.steps.append(StepPlan(st.index, then, self.held, p))

    def joint(self, st: JobStep, sc: Scene, q_to: np.ndarray, what: str) -> None:
        from app.planning.moves import joint_move

        arm = self.planner.arm(sc)
        q_now = self.q[arm.group]
        assert q_now is not None
        if float(np.abs(q_now - q_to).max()) <= SAME_M:
            return
        m = self.remember(
            sc, ("joint", q_now.tobytes(), np.asarray(q_to, dtype=float).tobytes(), what),
            lambda: joint_move(
                self.planner.certifier(sc), q_now, q_to, sc.trajectory.max_acceleration,
                sc.search.arm_margin_m, what,
            ),
        )  # fmt: skip
        self.add(st, "slide" if abs(q_to[0] - q_now[0]) > SAME_M else "joint", sc, m)

    def tool_xz(self, arm: Arm) -> tuple[float, float] | None:
        q = self.q[arm.group]
        if q is None:
            sc = self.scene
            if sc.start.xz_m is not None:
                return sc.start.xz_m
            c = sc.grid.centres_of(np.array([sc.start.cell_in(sc.grid)]))[0]
            return float(c[0]), float(c[1])
        from app.motion.kinematics import cup_xyz

        p = cup_xyz(arm, q)
        return float(p[0]), float(p[2])

    def branch_of(self, arm: Arm) -> str | None:
        """The elbow branch the arm is on (None before its first motion, or at a state
        with its tool at no planning angle)."""
        from app.motion.kinematics import BRANCHES, cup_xyz, ik

        q = self.q[arm.group]
        if q is None:
            return None
        p = cup_xyz(arm, q)
        sol = ik(arm, p[[0, 2]], float(p[1]))
        for b, name in enumerate(BRANCHES):
            if bool(sol.valid[b]) and float(np.abs(sol.q[b] - q).max()) <= 1e-6:
                return name
        return None

    def rail_of(self, arm: Arm) -> float:
        from app.motion.kinematics import rail_for_plane

        q = self.q[arm.group]
        return float(q[0]) if q is not None else rail_for_plane(arm, self.scene.plane_y_m)

    def at_tool_angle(self, arm: Arm) -> bool:
        """The arm holds its tool at its angle (it is where A* can start), and its tool
        is on the plane's grid."""
        q = self.q[arm.group]
        if q is None:
            return True
        from app.motion.kinematics import fk_planar

        theta = float(fk_planar(arm, q)[3, 2])
        d = (theta - arm.theta_wrist_level_rad + math.pi) % (2 * math.pi) - math.pi
        xz = self.tool_xz(arm)
        assert xz is not None
        (x0, x1), (z0, z1) = self.scene.grid.x_range, self.scene.grid.z_range
        return abs(d) < 1e-6 and x0 <= xz[0] <= x1 and z0 <= xz[1] <= z1

    def step(self, st: JobStep) -> None:
        group = group_named(self.carry.model, st.arm)
        seam = seam_named(self.scene, st.index, st.weld) if st.weld else None
        if seam is not None and group == self.carry.group:
            raise SceneError(f"task[{st.index}].weld", "the carry arm has no gun; use arm: weld")
        if group == self.carry.group:
            angle = 0.0
        elif seam is not None:
            angle = math.radians(seam.torch_angle_deg)
        else:
            angle = math.radians(self.scene.weld.torch_angle_deg)
        req = self.request(group, angle)
        arm = self.planner.arm(dataclasses.replace(self.scene, moving=req))
        state_q = None
        if st.state is not None:
            try:
                values = self.carry.model.group_state(group, st.state)
            except RobotError as e:
                raise SceneError(f"task[{st.index}].goal", str(e)) from None
            state_q = np.array([values.get(n, 0.0) for n in arm.joint_names])
        rail_now = self.rail_of(arm)
        if st.rail_m is not None:
            rail = float(st.rail_m)
        elif state_q is not None:
            rail = float(state_q[0])
        elif seam is not None:
            from app.motion.kinematics import rail_for_plane

            rail = rail_for_plane(arm, float(seam.from_xyz_m[1]))
        else:
            rail = rail_now
        touches = st.then == "pick" or self.just_placed
        here = self.tool_xz(arm)
        sc = self.scene_for(req, rail_now, Endpoint(xz_m=here), touches)
        if not self.at_tool_angle(arm):
            # At a state (folded, its tool at no planning angle): unfold where it is to
            # the first transfer pose of this plane it can reach, then slide from there.
            self.unfold(st, sc, arm, rail)
            here = self.tool_xz(arm)
            sc = self.scene_for(req, rail_now, Endpoint(xz_m=here), False)
        if abs(rail - rail_now) > SAME_M:
            self.rail_move(st, sc, arm, rail)
            touches = False
            here = self.tool_xz(arm)
        sc = self.scene_for(req, rail, Endpoint(xz_m=here), touches)
        if state_q is not None:
            # slid to the state's rail at a transfer pose: fold there (clear of the box)
            self.joint(st, sc, state_q, f"move to {st.state}")
        elif seam is not None:
            self.weld(st, sc, arm, seam)
        else:
            assert st.goal_xz_m is not None
            self.move(st, sc, st.goal_xz_m, st.then)

    def unfold(self, st: JobStep, sc: Scene, arm: Arm, rail_to: float) -> None:
        """From a state to a transfer pose of the plane it is in (the rail engineer's,
        nearest the fold first), by a certified joint move; the first that passes."""
        from app.planning.rail import TRANSFER_TRIES, transfer_poses

        rail_now = self.rail_of(arm)
        to = rail_to if abs(rail_to - rail_now) > SAME_M else rail_now
        cands = self.remember(
            sc, ("transfer", rail_now, to), lambda: transfer_poses(arm, sc, rail_now, to)
        )
        last = "no cell of the plane holds the arm clear"
        for cand in cands[:TRANSFER_TRIES]:
            try:
                self.joint(st, sc, cand.q, "move to the transfer pose")
                return
            except NoPathError as e:
                last = str(e)
        raise NoPathError(f"the {arm.group} cannot leave its state: {last}")

    def rail_move(self, st: JobStep, sc: Scene, arm: Arm, rail_to: float) -> None:
        """The rail engineer's move to ``rail_to``: A* to a transfer pose (skipped when
        the arm is at one), then the slide."""
        from app.planning.moves import Motion
        from app.planning.rail import plan_rail_move

        q = self.q[arm.group]
        if q is None:
            q = self._start_q(sc)
        q0 = q
        move = self.remember(
            sc, ("rail", q0.tobytes(), float(rail_to)),
            lambda: plan_rail_move(
                self.planner, sc, arm, q0, rail_to,
                plan_approach=lambda s: self.planner.plan(s, certify=self.certify),
            ),
        )  # fmt: skip
        p = move.approach
        t = p.trajectory
        assert t is not None and p.certificate is not None
        if len(t.times_s) > 1:
            self._add_plan(st, sc, p, None)
        ts = move.slide.trajectory
        m = Motion(
            ts.times_s, ts.positions, ts.velocities, ts.accelerations,
            self._tool(arm, ts.positions), move.slide.certificate,
        )  # fmt: skip
        self.add(st, "slide", sc, m)

    def _start_q(self, sc: Scene) -> np.ndarray:
        """Where the carry arm is before its first motion: planned from ``start`` (a
        zero-length plan gives its configuration)."""
        p = self.planner.plan(dataclasses.replace(sc, goal=sc.start), certify=False)
        assert p.trajectory is not None
        return np.asarray(p.trajectory.positions[0])

    def _tool(self, arm: Arm, q: np.ndarray) -> np.ndarray:
        from app.motion.kinematics import fk

        return np.asarray(fk(arm, q)[arm.link_names[4]][..., :3, 3])

    def weld(self, st: JobStep, sc: Scene, arm: Arm, seam: Seam) -> None:
        """A seam's step in its plane (:func:`app.planning.job_weld.weld`)."""
        weld(self, st, sc, arm, seam)

    def after(self, st: JobStep) -> None:
        payload = self.scene.payload
        self.just_placed = False
        if st.then == "pick":
            self.held, self.lying = True, None
        elif st.then == "place" and payload is not None:
            assert st.goal_xz_m is not None
            self.held, self.just_placed = False, True
            self.lying = part_lying_at(self.planner, self.scene, payload, st.goal_xz_m)


def _arm(planner: Planner, group: str) -> Arm:
    """The group's arm as the robot description has it (its joint names)."""
    return planner.arm(dataclasses.replace(_NO_SCENE, moving=MovingArm(group)))


def plan_job(
    planner: Planner,
    scene: Scene,
    certify: bool = True,
    steps: tuple[JobStep, ...] | None = None,
) -> TaskPlan:
    """Plan every step of a job in order (see the module doc); ``steps``: these instead
    of the scene's. Raises the first step's error, prefixed ``task[k]``."""
    t0 = time.perf_counter()
    job = _Job(planner, scene, certify)
    for st in job_steps(scene) if steps is None else steps:
        try:
            job.step(st)
        except NarrowspaceError as e:
            raise at_step(e, st) from None
        job.after(st)
    return TaskPlan(scene, tuple(job.steps), time.perf_counter() - t0, tuple(job.segments))
