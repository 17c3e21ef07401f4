"""The robot's job as the browser plays it: a timeline of segments, one per motion.

A segment is one arm moving (an in-plane move, a slide along the rail, a weld) while the
other arm holds its pose. Playback poses the whole robot from the segment playing (the
moving arm's joints interpolated, the other arm's ``other_joints``), the plane is drawn
at the moving arm's rail position, the seams' welded part grows while a welding segment
plays, and the Result panel lists each segment's 3-D check. Everything here is pure
(arrays and frozen dataclasses in, the same out): the rooms draw it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from app.planning.result import StepPlan

if TYPE_CHECKING:
    from app.motion.certify import Certificate
    from app.motion.kinematics import Arm
    from app.planning.result import Plan
    from app.planning.result import Segment as JobSegment


@dataclass(frozen=True)
class SeamPass:
    """The seam a welding segment follows, as the gun sees it."""

    name: str
    from_xyz_m: tuple[float, float, float]
    """World start of the seam line, metres."""
    to_xyz_m: tuple[float, float, float]
    torch_angle_rad: float
    """The gun's +z turned from straight down towards +x by this much (planar convention)."""
    standoff_m: float
    """The nozzle end (the tool frame) is held this far back from the seam along +z."""


@dataclass(frozen=True)
class Segment:
    """One motion of the job: one arm moves, every other joint holds."""

    step: int
    """Index of the task step this motion belongs to (0 for a plain move)."""
    group: str
    """The SRDF planning group that moves (``carry_arm``, ``weld_arm``)."""
    kind: str
    """What the motion is: "move" (in its plane), "slide" (along the rail) or "weld"."""
    times_s: np.ndarray
    """(n,) sample times along the whole job, seconds, increasing."""
    joint_names: tuple[str, ...]
    """(k,) the moving arm's joints, the rail first."""
    positions: np.ndarray
    """(n, k) the moving arm's joint values per sample (m, rad)."""
    other_joints: Mapping[str, float]
    """Every other joint held during the segment (name -> m or rad)."""
    tool_xyz_m: np.ndarray
    """(n, 3) world position of the moving arm's tool frame per sample (its y is the
    arm's working plane: the tool lies in it)."""
    certificate: Certificate | None = None
    """The segment's 3-D check (None: not checked yet)."""
    seam: SeamPass | None = None
    """The seam it welds (only for "weld" segments)."""
    plan: Plan | None = None
    """The in-plane plan of a move (its cost field, masks, feasibility, path); None for
    a motion without one (a slide, a weld)."""
    held: bool = False
    """The part is in the carry arm's cup during this motion."""
    then: str | None = None
    """``pick`` / ``place`` at the end of this motion, or None."""

    @property
    def start_s(self) -> float:
        return float(self.times_s[0])

    @property
    def end_s(self) -> float:
        return float(self.times_s[-1])

    @property
    def arm(self) -> str:
        """The moving arm as the scene names it (the group without ``_arm``)."""
        return self.group.removesuffix("_arm")

    def joints_at(self, t_s: float) -> np.ndarray:
        """(k,) the moving arm's joints at time t_s (linear between samples, held
        outside the segment)."""
        return np.array(
            [
                np.interp(t_s, self.times_s, self.positions[:, j])
                for j in range(len(self.joint_names))
            ]
        )

    def plane_y_at(self, t_s: float) -> float:
        """World y of the moving arm's working plane at t_s (it follows the rail)."""
        return float(np.interp(t_s, self.times_s, self.tool_xyz_m[:, 1]))


def segment_at(segments: Sequence[Segment], t_s: float) -> int:
    """Index of the segment playing at time t_s (the last one that started by then;
    the first before the job starts)."""
    starts = np.array([s.start_s for s in segments])
    return int(np.clip(np.searchsorted(starts, t_s, side="right") - 1, 0, len(segments) - 1))


def duration_s(segments: Sequence[Segment]) -> float:
    return segments[-1].end_s if segments else 0.0


def step_bounds(segments: Sequence[Segment]) -> np.ndarray:
    """(steps + 1,) when each step's first motion starts along the whole job, then the
    job's end (steps: the largest step index + 1)."""
    n = max((s.step for s in segments), default=-1) + 1
    out = np.full(n + 1, duration_s(segments))
    for s in reversed(segments):
        out[s.step] = s.start_s
    return out


def robot_cfg_at(segments: Sequence[Segment], t_s: float, names: Sequence[str]) -> np.ndarray:
    """(len(names),) the whole robot at time t_s, in the drawing's joint order: the
    segment playing's moving joints, its held ``other_joints``, any other joint at 0."""
    seg = segments[segment_at(segments, t_s)]
    values = dict(seg.other_joints)
    values.update(zip(seg.joint_names, seg.joints_at(t_s), strict=True))
    return np.array([float(values.get(n, 0.0)) for n in names])


def gun_axis(torch_angle_rad: float) -> np.ndarray:
    """(3,) the gun's +z in the world: straight down turned towards +x by the angle."""
    return np.array([math.sin(torch_angle_rad), 0.0, -math.cos(torch_angle_rad)])


def seam_fraction(p: SeamPass, tool_xyz_m: np.ndarray) -> float:
    """How far along the seam (0 at ``from``, 1 at ``to``) the point the gun aims at
    lies: the tool frame plus the standoff along the gun's axis, projected on the line."""
    a, b = np.asarray(p.from_xyz_m, dtype=float), np.asarray(p.to_xyz_m, dtype=float)
    d = b - a
    length2 = float(d @ d)
    if length2 <= 0:
        return 1.0
    aim = np.asarray(tool_xyz_m, dtype=float) + p.standoff_m * gun_axis(p.torch_angle_rad)
    return float(np.clip((aim - a) @ d / length2, 0.0, 1.0))


def seams_done(segments: Sequence[Segment], t_s: float) -> dict[str, float]:
    """Seam name -> the fraction welded by time t_s (0 before its welding segment, 1
    after it, the gun's progress along it while it plays)."""
    done: dict[str, float] = {}
    for seg in segments:
        p = seg.seam
        if p is None:
            continue
        if t_s >= seg.end_s:
            f = 1.0
        elif t_s < seg.start_s:
            f = 0.0
        else:
            tool = np.array([np.interp(t_s, seg.times_s, seg.tool_xyz_m[:, k]) for k in range(3)])
            f = seam_fraction(p, tool)
        done[p.name] = max(done.get(p.name, 0.0), f)
    return done


def check_cell(c: Certificate | None) -> str:
    """A segment's 3-D check in a few words: ✓ or ✗, the clearance and the closest pair."""
    if c is None:
        return "checking…"
    d = c.min_clearance_m * 1e3
    a, b = c.pair
    return f"{'✓' if c.ok else '✗'} {d:.1f} mm {a} – {b}"


def segment_label(seg: Segment) -> str:
    """What a segment does in a few words ("move", "slide", "weld front edge")."""
    return f"weld {seg.seam.name}" if seg.seam is not None else seg.kind


def checks_markdown(segments: Sequence[Segment]) -> str:
    """The Result panel's table of the job: each segment's step, arm, motion, time and
    3-D check (empty for a plain move: the metrics table says it all)."""
    if len(segments) < 2:
        return ""
    rows = ["| # | step | arm | motion | s | 3-D check |", "|---|---|---|---|---|---|"]
    for k, seg in enumerate(segments):
        rows.append(
            f"| {k + 1} | {seg.step + 1} | {seg.arm} | {segment_label(seg)} | "
            f"{seg.end_s - seg.start_s:.2f} | {check_cell(seg.certificate)} |"
        )
    return "\n".join(rows)


# ------------------------------------------------------------- a plan as its segments


def segments_of(plan: Plan, arm: Arm) -> tuple[Segment, ...]:
    """The timeline of a plan, every motion after the one before: a job's segments, a
    carry task's steps, or a plain move as one segment; () without an arm motion.
    ``arm``: the planner's arm (what moves when the plan does not say: the others then
    hold their park)."""
    task = plan.task
    if task is not None and task.segments:
        return _job_segments(task.segments)
    steps = list(task.steps) if task is not None else [StepPlan(0, None, False, plan)]
    if any(st.plan.trajectory is None for st in steps):
        return ()
    out: list[Segment] = []
    t0 = 0.0
    for st in steps:
        p = st.plan
        traj = p.trajectory
        assert traj is not None
        out.append(
            Segment(
                step=st.index,
                group=arm.group,
                kind="move",
                times_s=np.asarray(traj.times_s, dtype=float) + t0,
                joint_names=tuple(traj.joint_names),
                positions=np.asarray(traj.positions, dtype=float),
                other_joints=dict(arm.parked_q),
                tool_xyz_m=np.asarray(traj.cup_xyz_m, dtype=float),
                certificate=p.certificate,
                plan=p,
                held=st.held,
                then=st.then,
            )
        )
        t0 += float(traj.times_s[-1])
    return tuple(out)


def _job_segments(motions: Sequence[JobSegment]) -> tuple[Segment, ...]:
    """A job's motions (each timed from 0) on one timeline; a weld carries its seam."""
    out: list[Segment] = []
    t0 = 0.0
    for m in motions:
        seam = m.seam
        passed = None
        if m.kind == "weld" and seam is not None:
            passed = SeamPass(
                seam.name,
                tuple(seam.from_xyz_m),
                tuple(seam.to_xyz_m),
                math.radians(seam.torch_angle_deg),
                seam.standoff_m,
            )
        out.append(
            Segment(
                step=m.step,
                group=m.group,
                kind=m.kind,
                times_s=np.asarray(m.times_s, dtype=float) + t0,
                joint_names=tuple(m.joint_names),
                positions=np.asarray(m.positions, dtype=float),
                other_joints=dict(m.other_joints),
                tool_xyz_m=np.asarray(m.tool_xyz_m, dtype=float),
                certificate=m.certificate,
                seam=passed,
                plan=m.plan,
                held=m.held,
                then=m.then,
            )
        )
        t0 += m.duration_s
    return tuple(out)


def field_plan(segments: Sequence[Segment], k: int) -> Plan | None:
    """The in-plane plan whose field the plane shows while segment k plays: its own, or
    else the nearest one of the same step (before it first), None when its step has none."""
    seg = segments[k]
    if seg.plan is not None:
        return seg.plan
    same = [j for j, s in enumerate(segments) if s.step == seg.step and s.plan is not None]
    if not same:
        return None
    return segments[min(same, key=lambda j: (abs(j - k), j > k))].plan
