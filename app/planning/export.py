"""Trajectory files: the JSON document (ROS 2 JointTrajectory core plus context), CSV,
reading a file back with validation, and the one all-or-nothing write mechanism.
"""

from __future__ import annotations

import ast
import contextlib
import csv
import json
import math
import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from app.errors import ExportError
from app.motion.robot import default_urdf_path

if TYPE_CHECKING:
    from app.motion.certify import Certificate
    from app.motion.kinematics import Arm
    from app.motion.trajectory import Trajectory
    from app.planning.planner import Plan
    from app.planning.result import TaskPlan
    from app.scene.payload import Payload

FORMAT = "narrowspace.trajectory/2"
"""Version 2 added other_joints, certificate and srdf, and names the built-in robot
files relative to the package (robot/...) instead of by absolute path."""


def _time_msg(t: float) -> dict[str, int]:
    sec = math.floor(t)
    nsec = round((t - sec) * 1e9)
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return {"sec": int(sec), "nanosec": int(nsec)}


def _points(traj: Trajectory, t0_s: float = 0.0, first: int = 0) -> list[dict[str, Any]]:
    """JointTrajectoryPoint dicts of samples ``first``.. of a trajectory, times + t0_s."""
    return [
        {
            "positions": [float(v) for v in traj.positions[i]],
            "velocities": [float(v) for v in traj.velocities[i]],
            "accelerations": [float(v) for v in traj.accelerations[i]],
            "time_from_start": _time_msg(t0_s + float(traj.times_s[i])),
        }
        for i in range(first, len(traj.times_s))
    ]


def payload_to_export(payload: Payload, tool_link: str) -> dict[str, Any]:
    """The ``payload`` block: what an outside checker attaches to carry_cup to replay
    the motion with the part (the box's top-face centre, or the mesh's origin, at
    ``offset`` in the cup frame; a box extends along the cup frame's +z)."""
    out: dict[str, Any] = {"name": payload.name, "link": tool_link}
    if payload.box_m is not None:
        out["box"] = [float(v) for v in payload.box_m]
    else:
        assert payload.mesh is not None
        m = payload.mesh
        out["mesh"] = m.source
        out["scale"] = m.scale
        out["pose"] = {"xyz": list(m.xyz_m), "rpy": list(m.rpy_rad)}
    out["offset"] = [float(v) for v in payload.offset_m]
    return out


def _part_lies(plan: Plan, n_scene: int) -> dict[str, Any] | None:
    """Where the part lies during a step (an obstacle then), or None: a box as its world
    corners [[xmin, ymin, zmin], [xmax, ymax, zmax]], and whether the cup may touch it."""
    from app.scene.shapes import RectShape

    extra = plan.scene.obstacles[n_scene:]
    if not extra:
        return None
    o = extra[0]
    out: dict[str, Any] = {"name": o.name, "cup_may_touch": plan.scene.cup_touches == o.name}
    if isinstance(o.shape, RectShape) and o.shape.depth_m is not None:
        (x0, z0, x1, z1), (y0, y1) = o.shape.rect_m, o.shape.depth_m
        out["box_world"] = [[x0, y0, z0], [x1, y1, z1]]
    return out


def task_document(task: TaskPlan, arm: Arm) -> dict[str, Any]:
    """The trajectory document of a planned task: ``points`` is the whole motion (each
    step's first sample, the previous step's last, dropped: times strictly increase),
    ``segments`` every step on its own with what the cup holds and does at its end."""
    segments = []
    points: list[dict[str, Any]] = []
    t0 = 0.0
    worst = None
    for k, st in enumerate(task.steps):
        doc = plan_document(st.plan, arm)
        segments.append(
            {
                "points": doc["points"],
                "payload_held": st.held,
                "then": st.then,
                "plan": doc["plan"],
                "certificate": doc["certificate"],
                "part_lies": _part_lies(st.plan, len(task.scene.obstacles)),
            }
        )
        t = st.plan.trajectory
        assert t is not None and st.plan.certificate is not None
        points += _points(t, t0, 1 if k else 0)
        t0 += float(t.times_s[-1])
        if worst is None or st.plan.certificate.min_clearance_m < worst.min_clearance_m:
            worst = st.plan.certificate
    first = task.steps[0].plan
    assert first.trajectory is not None and worst is not None
    out = plan_document(first, arm)
    eep = [
        [float(v) for v in row]
        for k, st in enumerate(task.steps)
        for row in st.plan.trajectory.cup_xyz_m[1 if k else 0 :]  # type: ignore[union-attr]
    ]
    out.update(
        points=points,
        end_effector_path=eep,
        plan={"steps": len(task.steps), "duration_s": t0, "scene": task.scene.name},
        certificate=certificate_to_dict(worst),
        segments=segments,
    )
    if task.scene.payload is not None:
        out["payload"] = payload_to_export(task.scene.payload, arm.link_names[4])
    return out


def trajectory_to_dict(
    traj: Trajectory,
    *,
    plan_info: dict[str, Any],
    scene_name: str,
    arm: Arm,
    certificate: Certificate,
) -> dict[str, Any]:
    """JSON-ready document: ROS 2 trajectory_msgs/JointTrajectory core plus what a
    downstream checker needs to replay it: the robot files, the other joints' values,
    and the 3-D certificate the motion passed."""
    if not certificate.ok:
        raise ExportError(f"the motion is not certified: {certificate.reason}")
    points = [
        {
            "positions": [float(v) for v in traj.positions[i]],
            "velocities": [float(v) for v in traj.velocities[i]],
            "accelerations": [float(v) for v in traj.accelerations[i]],
            "time_from_start": _time_msg(float(traj.times_s[i])),
        }
        for i in range(len(traj.times_s))
    ]
    full = arm.full_cfg(traj.positions[0])
    others = {
        n: float(v)
        for n, v in zip(arm.urdf_joint_order, full, strict=True)
        if n not in traj.joint_names
    }
    srdf = arm.model.srdf_path
    return {
        "format": FORMAT,
        "joint_names": list(traj.joint_names),
        "points": points,
        "other_joints": others,
        "end_effector_path": [[float(v) for v in row] for row in traj.cup_xyz_m],
        "plan": dict(plan_info),
        "certificate": certificate_to_dict(certificate),
        "scene": scene_name,
        "urdf": robot_reference(arm.urdf_path),
        "srdf": None if srdf is None else robot_reference(srdf),
    }


def plan_document(plan: Plan, arm: Arm) -> dict[str, Any]:
    """The trajectory document of a certified plan (what ``plan --json`` and the app's
    Export write). Raises ExportError when there is no trajectory or no certificate."""
    if plan.trajectory is None:
        raise ExportError(f"no trajectory to export: {plan.trajectory_error}")
    if plan.certificate is None:
        raise ExportError(
            "the motion has not been checked in 3-D yet; nothing uncertified is exported"
        )
    doc = trajectory_to_dict(
        plan.trajectory,
        plan_info=plan.info(),
        scene_name=plan.scene.name,
        arm=arm,
        certificate=plan.certificate,
    )
    payload = plan.scene.payload
    if payload is not None:
        doc["payload"] = payload_to_export(payload, arm.link_names[4])
    # a plain move is the single-segment task
    doc["segments"] = [
        {
            "points": doc["points"],
            "payload_held": payload is not None and payload.held,
            "then": None,
            "plan": doc["plan"],
            "certificate": doc["certificate"],
        }
    ]
    return doc


def certificate_to_dict(cert: Certificate) -> dict[str, Any]:
    """The ``certificate`` block: who checked what, how densely, and the result."""
    from app.motion.certify import CHECKER
    from app.motion.collision import MAX_CUP_STEP_M, MAX_JOINT_STEP_RAD

    return {
        "checker": CHECKER,
        "ok": bool(cert.ok),
        "min_clearance_m": float(cert.min_clearance_m),
        "closest": _closest_of(cert.pair),
        "at_time_s": float(cert.at_time_s),
        "margin_m": float(cert.margin_m),
        "samples": int(cert.samples),
        "max_cup_step_m": MAX_CUP_STEP_M,
        "max_joint_step_rad": MAX_JOINT_STEP_RAD,
        **({"allowed_near": _near_of(cert)} if len(cert.near_clearance_m) else {}),
    }


def _near_of(cert: Certificate) -> dict[str, Any]:
    """The ``allowed_near`` block of a weld motion's certificate: the gun against the
    seam's two parts, held above 0 rather than to the margin (at the samples and, as a
    bound, between them), apart from ``min_clearance_m``."""
    return {
        "min_distance_m": float(cert.near_min_m),
        "bound_m": float(cert.near_bound_m),
        "closest": _closest_of(cert.near_pair),
        "at_time_s": float(cert.near_at_time_s),
    }


def _closest_of(pair: tuple[str, str]) -> dict[str, str]:
    """{"link", "other", "other_kind"} of a certificate's closest pair, whose obstacle
    names are quoted (a link and an obstacle may share a name)."""
    a, b = pair
    if len(b) >= 2 and b[0] == b[-1] and b[0] in "'\"":
        return {"link": a, "other": ast.literal_eval(b), "other_kind": "obstacle"}
    return {"link": a, "other": b, "other_kind": "link"}


ROBOT_PREFIX = "robot/"
"""Robot files shipped with the package are named ``robot/<file>`` in exports: a name
that resolves on any machine with narrowspace installed (see resolve_robot_file)."""


def robot_reference(path: str | os.PathLike[str]) -> str:
    """``robot/<file>`` for a file of the installed package's robot data, else the
    absolute path (a robot of the user's own, which only their machine has)."""
    p = Path(path).resolve()
    builtin = Path(default_urdf_path()).resolve().parent
    return f"{ROBOT_PREFIX}{p.name}" if p.parent == builtin else str(p)


def resolve_robot_file(ref: str) -> Path:
    """The file an export's ``urdf`` / ``srdf`` names: ``robot/<file>`` inside the
    installed narrowspace package (``importlib.resources.files("app.robot")``), any
    other value as the path it is."""
    if ref.startswith(ROBOT_PREFIX) and "/" not in ref[len(ROBOT_PREFIX) :]:
        return Path(default_urdf_path()).parent / ref[len(ROBOT_PREFIX) :]
    return Path(ref)


Writer = Callable[[TextIO], None]
"""Writes one file's whole text into an open text file."""


def _umask() -> int:
    """The process's umask, read without changing it where the system says it (setting
    it to read it back would race with other threads creating files)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_files(jobs: Sequence[tuple[str | os.PathLike[str], Writer]]) -> None:
    """Write every file or none (the one write mechanism of the package).

    Each target is written to a temporary file beside it and fsynced; only when all of
    them are complete are they renamed into place (``os.replace``, atomic per file). On
    any failure, Ctrl-C included, every temporary file is removed and no target changes.
    Raises ExportError naming the target that could not be written.
    """
    staged: list[tuple[str, Path]] = []
    try:
        for path, write in jobs:
            target = Path(path)
            try:
                fd, tmp = tempfile.mkstemp(
                    prefix=f".{target.name}.", suffix=".tmp", dir=target.parent
                )
            except OSError as exc:
                raise ExportError(f"{target}: cannot write ({exc.strerror or exc})") from exc
            staged.append((tmp, target))
            try:
                # mkstemp makes the file private (0600); an export is an ordinary file,
                # readable as the user's umask says, like one written with open().
                os.fchmod(fd, 0o666 & ~_umask())
                with os.fdopen(fd, "w", newline="", encoding="utf-8") as fh:
                    write(fh)
                    fh.flush()
                    os.fsync(fh.fileno())
            except OSError as exc:
                raise ExportError(f"{target}: cannot write ({exc.strerror or exc})") from exc
        for tmp, target in staged:
            try:
                os.replace(tmp, target)
            except OSError as exc:
                raise ExportError(f"{target}: cannot write ({exc.strerror or exc})") from exc
    except BaseException:
        for tmp, _ in staged:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        raise


def json_writer(doc: dict[str, Any]) -> Writer:
    """A :data:`Writer` of a trajectory document as JSON; raises ExportError at once
    (before any file is touched) when the document is not JSON-serialisable."""
    try:
        text = json.dumps(doc, indent=1, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ExportError(f"document is not JSON-serialisable ({exc})") from exc
    return lambda fh: fh.write(text)  # type: ignore[return-value]


def doc_csv_writer(doc: dict[str, Any]) -> Writer:
    """The CSV :data:`Writer` of a document's whole motion (a task's every step)."""
    names = list(doc["joint_names"])
    header = (
        ["time_s"] + [f"{n}_{k}" for k in ("pos", "vel", "acc") for n in names]
        + ["cup_x_m", "cup_y_m", "cup_z_m"]
    )  # fmt: skip

    def write(fh: TextIO) -> None:
        w = csv.writer(fh)
        w.writerow(header)
        for pt, cup in zip(doc["points"], doc["end_effector_path"], strict=True):
            t = pt["time_from_start"]
            w.writerow(
                [repr(t["sec"] + t["nanosec"] * 1e-9)]
                + [
                    repr(float(v))
                    for k in ("positions", "velocities", "accelerations")
                    for v in pt[k]
                ]
                + [repr(float(v)) for v in cup]
            )

    return write


def csv_writer(traj: Trajectory) -> Writer:
    """A :data:`Writer` of one CSV row per sample: time, positions, velocities,
    accelerations, cup xyz."""
    names = list(traj.joint_names)
    header = (
        ["time_s"]
        + [f"{n}_pos" for n in names]
        + [f"{n}_vel" for n in names]
        + [f"{n}_acc" for n in names]
        + ["cup_x_m", "cup_y_m", "cup_z_m"]
    )

    def write(fh: TextIO) -> None:
        w = csv.writer(fh)
        w.writerow(header)
        for i in range(len(traj.times_s)):
            w.writerow(
                [repr(float(traj.times_s[i]))]
                + [repr(float(v)) for v in traj.positions[i]]
                + [repr(float(v)) for v in traj.velocities[i]]
                + [repr(float(v)) for v in traj.accelerations[i]]
                + [repr(float(v)) for v in traj.cup_xyz_m[i]]
            )

    return write


def write_json(path: str | os.PathLike[str], doc: dict[str, Any]) -> None:
    """Write a trajectory document atomically. Raises ExportError if not writable."""
    try:
        writer = json_writer(doc)
    except ExportError as exc:
        raise ExportError(f"{path}: {exc}") from None
    write_files([(path, writer)])


def write_csv(path: str | os.PathLike[str], traj: Trajectory) -> None:
    """Write the samples as CSV (see :func:`csv_writer`) atomically."""
    write_files([(path, csv_writer(traj))])


def _num_list(v: Any, n: int, field: str) -> None:
    if not isinstance(v, list) or len(v) != n:
        raise ExportError(f"{field}: must be a list of {n} numbers")
    for x in v:
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
            raise ExportError(f"{field}: must be a list of {n} finite numbers")


def load_trajectory(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a trajectory JSON document back and validate it (ExportError names the field)."""
    try:
        with open(path, encoding="utf-8") as fh:
            doc = json.load(fh)
    except OSError as exc:
        raise ExportError(f"{path}: cannot read ({exc.strerror or exc})") from exc
    except json.JSONDecodeError as exc:
        raise ExportError(f"{path}: not valid JSON ({exc})") from exc
    if not isinstance(doc, dict):
        raise ExportError("document: must be a JSON object")
    if doc.get("format") != FORMAT:
        raise ExportError(f"format: expected {FORMAT!r}, got {doc.get('format')!r}")
    names = doc.get("joint_names")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise ExportError("joint_names: must be a non-empty list of strings")
    pts = doc.get("points")
    if not isinstance(pts, list) or not pts:
        raise ExportError("points: must be a non-empty list")
    prev = -1.0
    for i, pt in enumerate(pts):
        if not isinstance(pt, dict):
            raise ExportError(f"points[{i}]: must be an object")
        for key in ("positions", "velocities", "accelerations"):
            _num_list(pt.get(key), len(names), f"points[{i}].{key}")
        tfs = pt.get("time_from_start")
        if not isinstance(tfs, dict):
            raise ExportError(f"points[{i}].time_from_start: must be {{sec, nanosec}}")
        sec, nsec = tfs.get("sec"), tfs.get("nanosec")
        if not isinstance(sec, int) or isinstance(sec, bool) or sec < 0:
            raise ExportError(f"points[{i}].time_from_start.sec: must be an integer >= 0")
        if not isinstance(nsec, int) or isinstance(nsec, bool) or not 0 <= nsec < 10**9:
            raise ExportError(
                f"points[{i}].time_from_start.nanosec: must be an integer in [0, 1e9)"
            )
        t = sec + nsec * 1e-9
        if t < prev:
            raise ExportError(f"points[{i}].time_from_start: times must not decrease")
        prev = t
    eep = doc.get("end_effector_path")
    if not isinstance(eep, list) or len(eep) != len(pts):
        raise ExportError("end_effector_path: must have one [x, y, z] per point")
    for i, p in enumerate(eep):
        _num_list(p, 3, f"end_effector_path[{i}]")
    if not isinstance(doc.get("plan"), dict):
        raise ExportError("plan: must be an object")
    others = doc.get("other_joints")
    if not isinstance(others, dict) or not all(isinstance(k, str) for k in others):
        raise ExportError("other_joints: must be an object of joint name -> value")
    for name, v in others.items():
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ExportError(f"other_joints.{name}: must be a finite number")
    if not isinstance(doc.get("certificate"), dict) or doc["certificate"].get("ok") is not True:
        raise ExportError("certificate: must be an object with ok: true")
    for key in ("scene", "urdf"):
        if not isinstance(doc.get(key), str):
            raise ExportError(f"{key}: must be a string")
    if doc.get("srdf") is not None and not isinstance(doc["srdf"], str):
        raise ExportError("srdf: must be a string or null")
    return doc
