"""The trajectory document of a job (:mod:`app.planning.job`): one segment per motion,
each with its own arm, ``joint_names``, ``other_joints``, payload state and certificate,
and on a weld the seam as the scene gave it.

The top level stays a ROS 2 JointTrajectory of the whole job (what ``plan --json`` of
any scene writes, read back by :func:`app.planning.export.load_trajectory`): its
``joint_names`` are every joint a segment moves, in the URDF's order, each point the
whole robot at that time (the arm that does not move at its held value).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from app.errors import ExportError
from app.planning.export import (
    FORMAT,
    _time_msg,
    certificate_to_dict,
    payload_to_export,
    robot_reference,
)

if TYPE_CHECKING:
    from app.motion.kinematics import Arm
    from app.planning.result import Segment, TaskPlan
    from app.scene.weld import Seam


def seam_to_export(seam: Seam) -> dict[str, Any]:
    """The ``seam`` block of a welding segment, as the scene gave it."""
    return {
        "name": seam.name,
        "from": [float(v) for v in seam.from_xyz_m],
        "to": [float(v) for v in seam.to_xyz_m],
        "torch_angle_deg": float(seam.torch_angle_deg),
        "speed_mps": float(seam.speed_mps),
        "standoff_m": float(seam.standoff_m),
        "between": list(seam.between),
    }


def _lies(seg: Segment) -> dict[str, Any] | None:
    """Where the part lies during a segment, as the carry task's segments say it."""
    from app.scene.shapes import RectShape

    o = seg.part_lies
    if o is None:
        return None
    out: dict[str, Any] = {"name": o.name, "cup_may_touch": seg.cup_may_touch}
    if isinstance(o.shape, RectShape) and o.shape.depth_m is not None:
        (x0, z0, x1, z1), (y0, y1) = o.shape.rect_m, o.shape.depth_m
        out["box_world"] = [[x0, y0, z0], [x1, y1, z1]]
    return out


def _seg_points(seg: Segment, t0_s: float) -> list[dict[str, Any]]:
    return [
        {
            "positions": [float(v) for v in seg.positions[i]],
            "velocities": [float(v) for v in seg.velocities[i]],
            "accelerations": [float(v) for v in seg.accelerations[i]],
            "time_from_start": _time_msg(t0_s + float(seg.times_s[i])),
        }
        for i in range(len(seg.times_s))
    ]


def job_document(task: TaskPlan, carry: Arm) -> dict[str, Any]:
    """The document of a planned job (``carry``: the robot's carry arm, for its files
    and the part's link). Raises ExportError when a segment is not certified."""
    if not task.segments:
        raise ExportError("the job has no motion to export")
    model = carry.model
    order = list(model.actuated_joint_names)
    moved = {n for seg in task.segments for n in seg.joint_names}
    names = [n for n in order if n in moved]
    fixed = {}
    segments = []
    points: list[dict[str, Any]] = []
    tool_path: list[list[float]] = []
    t0 = 0.0
    worst = None
    for k, seg in enumerate(task.segments):
        if not seg.certificate.ok:
            raise ExportError(f"segment {k} is not certified: {seg.certificate.reason}")
        values = dict(seg.other_joints)
        for n, v in values.items():
            if n not in moved:
                fixed[n] = v
        doc: dict[str, Any] = {
            "step": seg.step,
            "kind": seg.kind,
            "arm": seg.group,
            "tool_link": model.group(seg.group).tool_link,
            "tool_angle_deg": math.degrees(seg.tool_angle_rad),
            "joint_names": list(seg.joint_names),
            "points": _seg_points(seg, 0.0),
            "other_joints": {n: float(v) for n, v in seg.other_joints},
            "payload_held": seg.held,
            "then": seg.then,
            "duration_s": seg.duration_s,
            "certificate": certificate_to_dict(seg.certificate),
            "part_lies": _lies(seg),
        }
        if seg.kind == "weld" and seg.seam is not None:
            doc["seam"] = seam_to_export(seg.seam)
        segments.append(doc)
        idx = [seg.joint_names.index(n) if n in seg.joint_names else -1 for n in names]
        for i in range(1 if k else 0, len(seg.times_s)):
            pos, vel, acc = [], [], []
            for n, j in zip(names, idx, strict=True):
                pos.append(float(seg.positions[i, j]) if j >= 0 else float(values[n]))
                vel.append(float(seg.velocities[i, j]) if j >= 0 else 0.0)
                acc.append(float(seg.accelerations[i, j]) if j >= 0 else 0.0)
            points.append(
                {
                    "positions": pos,
                    "velocities": vel,
                    "accelerations": acc,
                    "time_from_start": _time_msg(t0 + float(seg.times_s[i])),
                }
            )
            tool_path.append([float(v) for v in seg.tool_xyz_m[i]])
        t0 += seg.duration_s
        if worst is None or seg.certificate.min_clearance_m < worst.min_clearance_m:
            worst = seg.certificate
    assert worst is not None
    srdf = model.srdf_path
    out: dict[str, Any] = {
        "format": FORMAT,
        "joint_names": names,
        "points": points,
        "other_joints": fixed,
        "end_effector_path": tool_path,
        "plan": {
            "steps": len(task.scene.task),
            "segments": len(segments),
            "duration_s": t0,
            "scene": task.scene.name,
        },
        "certificate": certificate_to_dict(worst),
        "scene": task.scene.name,
        "urdf": robot_reference(carry.urdf_path),
        "srdf": None if srdf is None else robot_reference(srdf),
        "segments": segments,
    }
    if task.scene.payload is not None:
        out["payload"] = payload_to_export(task.scene.payload, carry.link_names[4])
    return out


def segment_lines(task: TaskPlan) -> list[str]:
    """One line per segment of a job: when, which arm, what, how long, its 3-D
    clearance (what ``plan`` prints and the README shows)."""
    from app.planning.arms import arm_word

    out = []
    t0 = 0.0
    for k, seg in enumerate(task.segments):
        c = seg.certificate
        what = seg.kind + (f" {seg.seam.name!r}" if seg.seam is not None else "")
        if seg.then:
            what += f", then {seg.then}"
        end = seg.tool_xyz_m[-1]
        out.append(
            f"  {k + 1:2d}. {t0:6.2f} s  step {seg.step + 1} {arm_word(seg.group):5s} "
            f"{what:28s} {seg.duration_s:5.2f} s  to ({end[0]:.3f}, {end[1]:.3f}, "
            f"{end[2]:.3f})  3-D {c.min_clearance_m * 1000:6.1f} mm ({c.pair[0]} vs {c.pair[1]})"
        )
        t0 += seg.duration_s
    return out
