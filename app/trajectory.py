"""Cell path -> smoothed, timed carry-arm joint trajectory; JSON / CSV export.

Pipeline (each step a pure function):

1. ``choose_branch``: IK of every waypoint on both elbow branches; keep one branch for
   the whole path (no elbow flip), the feasible one with more swept clearance.
2. ``smooth_path``: shortcutting (string pulling) of the cup polyline; a shortcut is
   kept only if the arm's swept clearance along it is at least the raw path's.
3. ``build_trajectory``: densify the cup polyline (<= 5 mm steps), IK on the chosen
   branch, cubic spline in joint space, time-optimal parameterisation with toppra
   under the URDF velocity limits and an acceleration limit, starting and ending at
   rest. The sampled result is checked again; if the smoothed trajectory has less
   clearance than the raw one, the raw one is used.

Joint-space interpolation between level-cup configurations keeps the cup level
exactly: "level" is the linear constraint shoulder + elbow + wrist = const, and
linear interpolation and cubic splines preserve linear constraints.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.collision import MAX_CUP_STEP_M, clearance, swept_clearance
from app.errors import ExportError, IkError
from app.kinematics import BRANCHES, IK_REASONS, CarryArm, cup_xyz, ik

FORMAT = "narrowspace.trajectory/1"
DEFAULT_MAX_ACCELERATION = 2.0
"""Default acceleration limit of every joint (m/s^2 rail, rad/s^2 revolute). URDF has
no acceleration limits, so this is configurable (scene key trajectory.max_acceleration)."""


@dataclass(frozen=True)
class Trajectory:
    """A timed carry-arm joint trajectory (n samples)."""

    joint_names: tuple[str, ...]
    """(4,) carry joints."""
    times_s: np.ndarray
    """(n,) sample times from 0, strictly increasing (n = 1 for a zero-length path)."""
    positions: np.ndarray
    """(n, 4) joint positions (m, rad)."""
    velocities: np.ndarray
    """(n, 4) joint velocities (m/s, rad/s); zero at both ends."""
    accelerations: np.ndarray
    """(n, 4) joint accelerations (m/s^2, rad/s^2)."""
    cup_xyz_m: np.ndarray
    """(n, 3) world cup-face position per sample."""
    branch: str
    """Elbow branch used throughout ("up" or "down")."""
    min_clearance_m: float
    """Minimum whole-arm clearance along the densely sampled trajectory."""
    duration_s: float
    """times_s[-1]."""
    smoothed: bool
    """True if the shortcut path was used, False if the raw cell path was."""
    waypoints_xz_m: np.ndarray
    """(w, 2) cup polyline actually followed (after smoothing, if any)."""


def _dedupe(path_xz: np.ndarray) -> np.ndarray:
    keep = np.ones(len(path_xz), dtype=bool)
    keep[1:] = np.any(np.abs(np.diff(path_xz, axis=0)) > 1e-12, axis=1)
    return path_xz[keep]


def densify_polyline(path_xz_m: np.ndarray, max_step_m: float = MAX_CUP_STEP_M) -> np.ndarray:
    """(k, 2) polyline -> (n, 2) points with at most ``max_step_m`` between neighbours,
    keeping every original vertex."""
    p = np.asarray(path_xz_m, dtype=float)
    if len(p) < 2:
        return p.copy()
    out = [p[:1]]
    for a, b in zip(p[:-1], p[1:], strict=True):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / max_step_m))
        t = np.arange(1, n + 1) / n
        out.append(a + t[:, None] * (b - a))
    return np.concatenate(out)


def _ik_branch(arm: CarryArm, xz: np.ndarray, rail_m: float, b: int) -> np.ndarray | None:
    sol = ik(arm, xz, rail_m)
    return sol.q[b] if bool(np.all(sol.valid[b])) else None


def choose_branch(
    arm: CarryArm, path_xz_m: np.ndarray, rail_m: float, rects: np.ndarray
) -> tuple[str, float]:
    """Branch ("up"/"down") for the whole path and its swept clearance (metres).

    Among branches on which every waypoint is IK-valid, pick the one whose densified
    raw path has the larger minimum clearance. Raises IkError if neither is valid.
    """
    p = densify_polyline(_dedupe(np.asarray(path_xz_m, dtype=float)))
    sol = ik(arm, p, rail_m)
    best: tuple[str, float] | None = None
    for b, name in enumerate(BRANCHES):
        if not np.all(sol.valid[b]):
            continue
        c = swept_clearance(arm, sol.q[b], rects).min_clearance_m
        if best is None or c > best[1]:
            best = (name, c)
    if best is None:
        # Name the first waypoint that fails on each branch.
        parts = []
        for b, name in enumerate(BRANCHES):
            i = int(np.argmin(sol.valid[b]))
            parts.append(
                f"elbow {name}: ({p[i, 0]:.3f}, {p[i, 1]:.3f}) m {IK_REASONS[sol.reason[b, i]]}"
            )
        raise IkError("path has no IK solution on one elbow branch: " + "; ".join(parts))
    return best


def _segment_clearance(
    arm: CarryArm, a: np.ndarray, b: np.ndarray, rail_m: float, rects: np.ndarray, br: int
) -> float:
    """Swept clearance of a straight cup segment a -> b (IK on branch ``br``)."""
    q = _ik_branch(arm, densify_polyline(np.stack([a, b])), rail_m, br)
    if q is None:
        return -math.inf
    return swept_clearance(arm, q, rects).min_clearance_m


def _fan_clearance(
    arm: CarryArm, a: np.ndarray, ends: np.ndarray, rail_m: float, rects: np.ndarray, br: int
) -> np.ndarray:
    """(m,) approximate clearance of the straight cup segments a -> ends[j], in one batch.

    Samples every 2.5 mm of cup travel (no joint-space densification): used to rank
    candidates quickly; the chosen one is then checked exactly.
    """
    lengths = np.linalg.norm(ends - a, axis=1)
    counts = np.maximum(1, np.ceil(lengths / (0.5 * MAX_CUP_STEP_M)).astype(int)) + 1
    seg = np.repeat(np.arange(len(ends)), counts)
    t = np.concatenate([np.linspace(0.0, 1.0, c) for c in counts])
    pts = a + t[:, None] * (ends[seg] - a)
    sol = ik(arm, pts, rail_m)
    cl = np.full(len(pts), -np.inf)
    ok = sol.valid[br]
    cl[ok] = clearance(arm, sol.q[br][ok], rects)
    out = np.full(len(ends), np.inf)
    np.minimum.at(out, seg, cl)
    return out


def smooth_path(
    arm: CarryArm,
    path_xz_m: np.ndarray,
    rail_m: float,
    rects: np.ndarray,
    branch: str,
    min_clearance_m: float,
) -> np.ndarray:
    """Greedy shortcutting (string pulling) of a cup polyline (k, 2) -> (w, 2), w <= k.

    From each kept vertex, jump to the farthest later vertex whose straight cup segment
    is IK-valid on ``branch`` and keeps the whole-arm swept clearance >= min_clearance_m
    (checked exactly with ``swept_clearance``; a batched coarse pass ranks candidates).
    """
    p = _dedupe(np.asarray(path_xz_m, dtype=float))
    if len(p) <= 2:
        return p.copy()
    br = BRANCHES.index(branch)
    out = [p[0]]
    i = 0
    while i < len(p) - 1:
        j_ok = i + 1
        cand = np.arange(i + 2, len(p))
        if len(cand):
            approx = _fan_clearance(arm, p[i], p[cand], rail_m, rects, br)
            # Feasibility is not monotone in j: try every plausible candidate, farthest
            # first, until one passes the exact check.
            for j in cand[::-1][approx[::-1] >= min_clearance_m - 1e-3]:
                if _segment_clearance(arm, p[i], p[j], rail_m, rects, br) >= min_clearance_m:
                    j_ok = int(j)
                    break
        out.append(p[j_ok])
        i = j_ok
    return np.array(out)


def _time_parameterize(
    q_dense: np.ndarray, vlim: np.ndarray, alim: np.ndarray, dt_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    import toppra
    import toppra.algorithm as ta
    import toppra.constraint as constraint

    # Path parameter: cumulative joint-space distance (strictly increasing after dedupe).
    seg = np.linalg.norm(np.diff(q_dense, axis=0), axis=1)
    ss = np.concatenate([[0.0], np.cumsum(seg)])
    ss /= ss[-1]
    path = toppra.SplineInterpolator(ss, q_dense)
    pc_vel = constraint.JointVelocityConstraint(np.stack([-vlim, vlim], axis=1))
    pc_acc = constraint.JointAccelerationConstraint(np.stack([-alim, alim], axis=1))
    n_grid = int(min(2000, max(100, 4 * len(q_dense))))
    instance = ta.TOPPRA(
        [pc_vel, pc_acc],
        path,
        gridpoints=np.linspace(0.0, 1.0, n_grid),
        parametrizer="ParametrizeConstAccel",
    )
    jnt = instance.compute_trajectory(0.0, 0.0)
    if jnt is None:
        raise IkError("time parameterisation failed (toppra found no feasible profile)")
    duration = float(jnt.duration)
    # toppra enforces the limits at its grid points only; between them (and where the
    # dense spline turns a polyline corner) they can be exceeded a little. Check on a
    # fine time grid and stretch time uniformly: q(t / k) has velocity / k and
    # acceleration / k^2, so k = max(ratio_v, sqrt(ratio_a)) restores both limits.
    tf = np.linspace(0.0, duration, max(2000, 8 * n_grid))
    ratio_v = float(np.max(np.abs(jnt(tf, 1)) / vlim))
    ratio_a = float(np.max(np.abs(jnt(tf, 2)) / alim))
    k = max(1.0, ratio_v, math.sqrt(ratio_a)) * (1.0 + 1e-9)
    n = max(2, math.ceil(duration * k / dt_s) + 1)
    t = np.linspace(0.0, duration * k, n)
    return t, jnt(t / k), jnt(t / k, 1) / k, jnt(t / k, 2) / (k * k)


def _timed(
    arm: CarryArm,
    poly_xz: np.ndarray,
    rail_m: float,
    rects: np.ndarray,
    br: int,
    alim: np.ndarray,
    dt_s: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float] | None:
    q_dense = _ik_branch(arm, densify_polyline(poly_xz), rail_m, br)
    if q_dense is None:
        return None
    t, q, qd, qdd = _time_parameterize(q_dense, arm.velocity, alim, dt_s)
    # Rest at both ends exactly (toppra returns ~1e-16 there).
    qd[0] = qd[-1] = 0.0
    c = swept_clearance(arm, q, rects).min_clearance_m
    return t, q, qd, qdd, c


def build_trajectory(
    arm: CarryArm,
    path_xz_m: np.ndarray,
    rail_m: float,
    rects: np.ndarray,
    *,
    smoothing: bool = True,
    branch: str | None = None,
    max_acceleration: float | tuple[float, ...] | np.ndarray = DEFAULT_MAX_ACCELERATION,
    dt_s: float = 0.02,
) -> Trajectory:
    """Timed joint trajectory that moves the cup along a planned path.

    path_xz_m: (k, 2) cup positions (cell centres of the path) in metres, k >= 1.
    rects: (r, 4) obstacle rectangles. branch: None = choose (see ``choose_branch``).
    max_acceleration: acceleration limit of every joint (m/s^2 rail, rad/s^2), a float or
    (4,) per joint. dt_s: sample period of the output.
    Raises IkError if the path has no IK solution on one branch.
    """
    p = np.asarray(path_xz_m, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) == 0:
        raise ValueError(f"path_xz_m must have shape (k, 2) with k >= 1, got {p.shape}")
    rects = np.asarray(rects, dtype=float).reshape(-1, 4)
    alim = np.broadcast_to(np.asarray(max_acceleration, dtype=float), (4,)).copy()
    if np.any(alim <= 0) or not np.all(np.isfinite(alim)):
        raise ValueError("max_acceleration must be positive and finite")
    p = _dedupe(p)
    if branch is None:
        branch, c_raw = choose_branch(arm, p, rail_m, rects)
    else:
        if branch not in BRANCHES:
            raise ValueError(f"branch must be one of {BRANCHES}, got {branch!r}")
        q_raw = _ik_branch(arm, densify_polyline(p), rail_m, BRANCHES.index(branch))
        if q_raw is None:
            raise IkError(f"path has no IK solution on elbow branch {branch}")
        c_raw = swept_clearance(arm, q_raw, rects).min_clearance_m
    br = BRANCHES.index(branch)

    if len(p) == 1:
        q0 = _ik_branch(arm, p, rail_m, br)
        if q0 is None:
            raise IkError(f"cup position ({p[0, 0]:.3f}, {p[0, 1]:.3f}) m has no IK on {branch}")
        c = swept_clearance(arm, q0, rects).min_clearance_m
        z = np.zeros((1, 4))
        return Trajectory(
            joint_names=arm.joint_names,
            times_s=np.zeros(1),
            positions=q0.copy(),
            velocities=z,
            accelerations=z.copy(),
            cup_xyz_m=cup_xyz(arm, q0),
            branch=branch,
            min_clearance_m=c,
            duration_s=0.0,
            smoothed=False,
            waypoints_xz_m=p.copy(),
        )

    chosen = None
    poly, smoothed = p, False
    if smoothing and len(p) > 2:
        # Shortcuts must keep the swept clearance of the raw grid path (c_raw); the
        # timed result is checked again, since the spline is not the polyline.
        short = smooth_path(arm, p, rail_m, rects, branch, c_raw)
        if len(short) < len(p):
            cand = _timed(arm, short, rail_m, rects, br, alim, dt_s)
            if cand is not None and cand[4] >= c_raw:
                chosen, poly, smoothed = cand, short, True
    if chosen is None:
        chosen = _timed(arm, p, rail_m, rects, br, alim, dt_s)
        if chosen is None:
            raise IkError(f"path has no IK solution on elbow branch {branch}")
    t, q, qd, qdd, c = chosen
    return Trajectory(
        joint_names=arm.joint_names,
        times_s=t,
        positions=q,
        velocities=qd,
        accelerations=qdd,
        cup_xyz_m=cup_xyz(arm, q),
        branch=branch,
        min_clearance_m=float(c),
        duration_s=float(t[-1]),
        smoothed=smoothed,
        waypoints_xz_m=poly,
    )


# ----------------------------------------------------------------------------- export


def _time_msg(t: float) -> dict[str, int]:
    sec = math.floor(t)
    nsec = round((t - sec) * 1e9)
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return {"sec": int(sec), "nanosec": int(nsec)}


def trajectory_to_dict(
    traj: Trajectory, *, plan_info: dict[str, Any], scene_name: str, urdf_path: str
) -> dict[str, Any]:
    """JSON-ready document: ROS 2 trajectory_msgs/JointTrajectory core plus context."""
    points = [
        {
            "positions": [float(v) for v in traj.positions[i]],
            "velocities": [float(v) for v in traj.velocities[i]],
            "accelerations": [float(v) for v in traj.accelerations[i]],
            "time_from_start": _time_msg(float(traj.times_s[i])),
        }
        for i in range(len(traj.times_s))
    ]
    return {
        "format": FORMAT,
        "joint_names": list(traj.joint_names),
        "points": points,
        "end_effector_path": [[float(v) for v in row] for row in traj.cup_xyz_m],
        "plan": dict(plan_info),
        "scene": scene_name,
        "urdf": urdf_path,
    }


def _atomic_write(path: str | os.PathLike[str], write: Any) -> None:
    """Write via a temp file in the same folder + os.replace; no partial file on failure."""
    target = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise ExportError(f"{target}: cannot write ({exc.strerror or exc})") from exc
    try:
        with os.fdopen(fd, "w", newline="", encoding="utf-8") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise ExportError(f"{target}: cannot write ({exc.strerror or exc})") from exc
        raise


def write_json(path: str | os.PathLike[str], doc: dict[str, Any]) -> None:
    """Write a trajectory document atomically. Raises ExportError if not writable."""
    try:
        text = json.dumps(doc, indent=1, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ExportError(f"{path}: document is not JSON-serialisable ({exc})") from exc
    _atomic_write(path, lambda fh: fh.write(text))


def write_csv(path: str | os.PathLike[str], traj: Trajectory) -> None:
    """One row per sample: time, positions, velocities, accelerations, cup xyz."""
    names = list(traj.joint_names)
    header = (
        ["time_s"]
        + [f"{n}_pos" for n in names]
        + [f"{n}_vel" for n in names]
        + [f"{n}_acc" for n in names]
        + ["cup_x_m", "cup_y_m", "cup_z_m"]
    )

    def write(fh: Any) -> None:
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

    _atomic_write(path, write)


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
    for key in ("scene", "urdf"):
        if not isinstance(doc.get(key), str):
            raise ExportError(f"{key}: must be a string")
    return doc
