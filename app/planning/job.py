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
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from app.errors import IkError, NarrowspaceError, NoPathError, RobotError, SceneError
from app.planning.arms import group_named
from app.planning.planner import Planner
from app.planning.result import Segment, StepPlan, TaskPlan
from app.planning.task import part_lying_at
from app.scene import Endpoint, Obstacle, Scene
from app.scene.moving import MovingArm
from app.scene.task import CARRY, initially_held
from app.scene.weld import Seam

if TYPE_CHECKING:
    from app.motion.kinematics import Arm
    from app.planning.moves import Motion

APPROACH_M = 0.03
"""How far before a weld's start the gun stops (backed off along its axis), and how far
it retreats after the weld: the short lines where it comes near the part."""
MAX_APPROACH_M = 0.15
"""... at most this far, when the cells nearer are blocked or out of the arm's reach."""
APPROACH_STEP_M = 0.005
SAME_M = 1e-6
"""Two tool points or rail positions this close are the same."""


@dataclass(frozen=True)
class JobStep:
    """One task step as the job plans it."""

    index: int
    arm: str
    """The arm word or group as written (``carry``, ``weld``, ``weld_arm``)."""
    goal_xz_m: tuple[float, float] | None
    state: str | None
    """A named state of the arm (``goal: park``)."""
    weld: str | None
    """The seam's name."""
    rail_m: float | None
    then: str | None


def job_steps(scene: Scene) -> tuple[JobStep, ...]:
    """The scene's task steps read as job steps."""
    return tuple(
        JobStep(k, s.arm, s.goal_xz_m, s.goal_state, s.weld_seam, s.rail_m, s.then)
        for k, s in enumerate(scene.task)
    )


def is_job(scene: Scene) -> bool:
    """A task that needs the job planner: another arm, a rail move, a state or a weld."""
    return any(
        st.arm != CARRY or st.state or st.weld or st.rail_m is not None for st in job_steps(scene)
    )


def seam_named(scene: Scene, k: int, name: str) -> Seam:
    """The scene's seam of that name (parsing checked it exists)."""
    try:
        return scene.weld.seam(name)
    except KeyError:
        valid = ", ".join(s.name for s in scene.weld.seams) or "none"
        raise SceneError(f"task[{k}].weld", f"no seam named {name!r}; seams: {valid}") from None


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
        return MovingArm("" if group == self.carry.group else group, angle, tuple(others) or None)

    def scene_for(self, req: MovingArm, rail: float, start: Endpoint, touches: bool) -> Scene:
        arm = self.planner.arm(dataclasses.replace(self.scene, moving=req))
        from app.motion.kinematics import cup_xyz

        q0 = np.array([rail, 0.0, 0.0, 0.0])
        plane_y = float(cup_xyz(arm, q0)[1])
        is_carry = req.group == ""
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
                arm.tool_angle_rad, None, seam,
            )
        )  # fmt: skip
        self.q[arm.group] = m.positions[-1].copy()

    def move(self, st: JobStep, sc: Scene, goal_xz: tuple[float, float], then: str | None) -> None:
        """A* in the plane of ``sc`` from its start to goal_xz."""
        sc = dataclasses.replace(sc, goal=Endpoint(xz_m=goal_xz))
        p = self.planner.plan(sc, certify=self.certify)
        if p.trajectory is None or p.certificate is None:
            raise NoPathError(f"no arm trajectory: {p.trajectory_error}")
        arm = self.planner.arm(sc)
        q_now = self.q[arm.group]
        t = p.trajectory
        if q_now is not None and float(np.abs(t.positions[0] - q_now).max()) > 1e-6:
            raise NoPathError(
                f"the {arm.group} would have to jump to start this move (elbow "
                f"{t.branch}); move the goal"
            )
        if then is not None and p.endpoint_offsets_m[1] > 0:
            raise NoPathError(
                f"the cup cannot {then} exactly at {list(goal_xz)} (the point itself is "
                "not clear, only its cell's centre)"
            )
        from app.planning.moves import Motion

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
        m = joint_move(
            self.planner.certifier(sc), q_now, q_to, sc.trajectory.max_acceleration,
            sc.search.arm_margin_m, what,
        )  # fmt: skip
        self.add(st, "slide" if abs(q_to[0] - q_now[0]) > SAME_M else "joint", sc, m)

    def slide(self, st: JobStep, sc: Scene, rail: float) -> None:
        """The rail alone to ``rail``, the arm's other joints held."""
        q = self.q[self.planner.arm(sc).group]
        assert q is not None
        to = q.copy()
        to[0] = rail
        self.joint(st, sc, to, "slide along the rail")

    def line(
        self,
        st: JobStep,
        sc: Scene,
        to_xz: tuple[float, float],
        kind: str,
        speed: float,
        seam: Seam,
    ) -> None:
        from app.planning.moves import tool_line

        arm = self.planner.arm(sc)
        q_now = self.q[arm.group]
        assert q_now is not None
        m = tool_line(
            self.planner.certifier(sc), q_now, to_xz, sc.trajectory.max_acceleration,
            sc.search.arm_margin_m, speed, f"{kind} of seam {seam.name!r}",
        )  # fmt: skip
        self.add(st, kind, sc, m, seam)

    # -- where an arm is ------------------------------------------------------------------

    def tool_xz(self, arm: Arm) -> tuple[float, float] | None:
        q = self.q[arm.group]
        if q is None:
            return _start_xz(self.scene)
        from app.motion.kinematics import cup_xyz

        p = cup_xyz(arm, q)
        return float(p[0]), float(p[2])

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

    def ik_at(self, arm: Arm, rail: float, xz: tuple[float, float]) -> np.ndarray:
        """The configuration holding the tool at xz in the plane at ``rail``, on the
        branch nearest the arm's present configuration."""
        from app.motion.kinematics import cup_xyz, ik

        plane_y = float(cup_xyz(arm, np.array([rail, 0.0, 0.0, 0.0]))[1])
        sol = ik(arm, np.array([xz]), plane_y)
        q_now = self.q[arm.group]
        best = None
        for b in range(2):
            if not sol.valid[b][0]:
                continue
            q = sol.q[b][0]
            d = 0.0 if q_now is None else float(np.abs(q - q_now).max())
            if best is None or d < best[0]:
                best = (d, q)
        if best is None:
            raise IkError(
                f"the {arm.group} cannot hold its tool at ({xz[0]:g}, {xz[1]:g}) m in the "
                f"plane at rail {rail:g} m"
            )
        return best[1]

    # -- a step -----------------------------------------------------------------------------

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
        transfer = _start_xz(self.scene)
        touches = st.then == "pick" or self.just_placed
        here = self.tool_xz(arm)
        assert here is not None
        if abs(rail - rail_now) > SAME_M or state_q is not None or not self.at_tool_angle(arm):
            if self.at_tool_angle(arm) and _far(here, transfer):
                sc = self.scene_for(req, rail_now, Endpoint(xz_m=here), touches)
                self.move(st, sc, transfer, None)
                touches = False
                here = transfer
            sc = self.scene_for(req, rail_now, Endpoint(xz_m=here), False)
            # Slide with the arm as it is, turn it only where it arrives: folding or
            # unfolding is done outside the box's y range (a state is somewhere clear).
            if state_q is not None:
                self.slide(st, sc, rail)
                self.joint(st, sc, state_q, f"move to {st.state}")
                return
            if not self.at_tool_angle(arm):
                self.joint(st, sc, self.ik_at(arm, rail_now, transfer), "move to the transfer pose")
            self.slide(st, sc, rail)
            here = transfer
        sc = self.scene_for(req, rail, Endpoint(xz_m=here), touches)
        if seam is None:
            assert st.goal_xz_m is not None
            self.move(st, sc, st.goal_xz_m, st.then)
            return
        self.weld(st, sc, arm, seam)

    def weld(self, st: JobStep, sc: Scene, arm: Arm, seam: Seam) -> None:
        d = np.array([math.sin(arm.tool_angle_rad), -math.cos(arm.tool_angle_rad)])
        a = np.array([seam.from_xyz_m[0], seam.from_xyz_m[2]]) - seam.standoff_m * d
        b = np.array([seam.to_xyz_m[0], seam.to_xyz_m[2]]) - seam.standoff_m * d
        back = self.back_off(sc, a, d)
        pre = a - back * d
        speed = seam.speed_mps
        self.move(st, sc, (float(pre[0]), float(pre[1])), None)
        self.line(st, sc, (float(a[0]), float(a[1])), "approach", math.inf, seam)
        if seam.kind == "rail":
            from app.motion.kinematics import rail_for_plane
            from app.planning.moves import joint_move

            q_now = self.q[arm.group]
            assert q_now is not None
            q_to = q_now.copy()
            q_to[0] = rail_for_plane(arm, float(seam.to_xyz_m[1]))
            m = joint_move(
                self.planner.certifier(sc), q_now, q_to, sc.trajectory.max_acceleration,
                sc.search.arm_margin_m, f"weld of seam {seam.name!r}", rail_speed_mps=speed,
            )  # fmt: skip
            self.add(st, "weld", sc, m, seam)
            rail_end = float(q_to[0])
            sc = self.scene_for(sc.moving, rail_end, sc.start, False)
            out = a - back * d
        else:
            self.line(st, sc, (float(b[0]), float(b[1])), "weld", speed, seam)
            out = b - back * d
        self.line(st, sc, (float(out[0]), float(out[1])), "retreat", math.inf, seam)

    def back_off(self, sc: Scene, a: np.ndarray, d: np.ndarray) -> float:
        """How far before the weld's start (along the gun) A* brings the tool: the first
        of APPROACH_M, APPROACH_M + 5 mm, ... whose cell is free and where the arm fits
        (the search's cells are coarser than the seam)."""
        fm = self.planner.feasibility(sc)
        occupied = self.planner.geometry(sc).occupied
        grid = sc.grid
        back = APPROACH_M
        while back <= MAX_APPROACH_M + 1e-12:
            p = a - back * d
            try:
                cell = grid.cell_of((float(p[0]), float(p[1])))
            except ValueError:
                break
            if fm.feasible[cell] and not occupied[cell]:
                return back
            back += APPROACH_STEP_M
        raise NoPathError(
            f"no free cell where the gun can stop before the seam (backed off along it "
            f"{APPROACH_M * 1000:g}-{MAX_APPROACH_M * 1000:g} mm)"
        )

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
    from app.motion.kinematics import arm_of

    return planner.robot if group == planner.robot.group else arm_of(planner.robot.model, group)


def _start_xz(scene: Scene) -> tuple[float, float]:
    xz = scene.start.xz_m
    if xz is not None:
        return xz
    c = scene.grid.centres_of(np.array([scene.start.cell_in(scene.grid)]))[0]
    return float(c[0]), float(c[1])


def _far(a: tuple[float, float], b: tuple[float, float]) -> bool:
    return math.hypot(a[0] - b[0], a[1] - b[1]) > SAME_M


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
            if isinstance(e, SceneError):
                raise SceneError(
                    e.key if e.key.startswith("task[") else f"task[{st.index}]", e.reason
                ) from None
            raise type(e)(f"task[{st.index}] ({st.arm}): {e}") from None
        job.after(st)
    return TaskPlan(scene, tuple(job.steps), time.perf_counter() - t0, tuple(job.segments))
