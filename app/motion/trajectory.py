"""Cell path -> smoothed, timed carry-arm joint trajectory.

Pipeline (each step a pure function of a :class:`~app.motion.collision.CollisionModel`, which
says where the arm may go):

1. ``choose_branch``: IK of every waypoint on both elbow branches; keep one branch for
   the whole path (no elbow flip), the feasible one with more swept clearance.
2. ``smooth_path``: shortcutting (string pulling) of the cup polyline; a shortcut is
   kept only if the arm's swept clearance along it is at least the raw path's.
3. ``build_trajectory``: densify the cup polyline (<= 5 mm steps), IK on the chosen
   branch, then :func:`app.motion.topp.time_parameterize` (a joint-space spline timed by
   TOPP-RA) under the URDF velocity limits and an acceleration limit, starting and
   ending at rest. The sampled motion is checked again; if the smoothed trajectory has
   less clearance than the raw one, the raw one is used.

Joint-space interpolation between level-cup configurations keeps the cup level
exactly: "level" is the linear constraint shoulder + elbow + wrist = const, and
linear interpolation and cubic splines preserve linear constraints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.errors import IkError
from app.jit import kernel
from app.motion.collision import (
    MAX_CUP_STEP_M,
    CollisionModel,
    SweptClearance,
    sample_clear,
    segment_sweep,
    swept_clearance,
)
from app.motion.kinematics import BRANCHES, IK_REASONS, Arm, cup_xyz, ik, ik_params
from app.motion.topp import time_parameterize
from app.scene import TrajectorySpec


@dataclass(frozen=True)
class Trajectory:
    """A timed carry-arm joint trajectory (n samples)."""

    joint_names: tuple[str, ...]
    """(4,) carry joints."""
    times_s: np.ndarray
    """(n,) sample times from 0, every dt_s and the end (n = 1 for a zero-length path)."""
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
    sweep: SweptClearance
    """The in-plane model's minimum whole-robot clearance along the executed motion
    (the samples, linear in joint space between them, densified) and where."""
    duration_s: float
    """times_s[-1]."""
    smoothed: bool
    """True if the shortcut path was used, False if the raw cell path was."""
    waypoints_xz_m: np.ndarray
    """(w, 2) cup polyline actually followed (after smoothing, if any)."""

    @property
    def min_clearance_m(self) -> float:
        """Minimum whole-robot clearance along the densely sampled motion, metres."""
        return self.sweep.min_clearance_m


def _dedupe(path_xz: np.ndarray) -> np.ndarray:
    keep = np.ones(len(path_xz), dtype=bool)
    keep[1:] = np.any(np.abs(np.diff(path_xz, axis=0)) > 1e-12, axis=1)
    return path_xz[keep]


def densify_polyline(path_xz_m: np.ndarray, max_step_m: float = MAX_CUP_STEP_M) -> np.ndarray:
    """(k, 2) polyline -> (n, 2) points with at most ``max_step_m`` between neighbours,
    keeping every original vertex."""
    p = np.ascontiguousarray(path_xz_m, dtype=float)
    if len(p) < 2:
        return p.copy()
    return _densify_polyline_kernel(p, float(max_step_m))


@kernel
def _densify_polyline_kernel(p, max_step_m):
    """Point k (1..n_i) of segment i is p[i] + (k / n_i) (p[i+1] - p[i])."""
    counts = np.empty(p.shape[0] - 1, dtype=np.int64)
    total = 1
    for i in range(p.shape[0] - 1):
        dx, dz = p[i + 1, 0] - p[i, 0], p[i + 1, 1] - p[i, 1]
        counts[i] = max(1, math.ceil(math.sqrt(dx * dx + dz * dz) / max_step_m))
        total += counts[i]
    out = np.empty((total, 2))
    out[0, 0], out[0, 1] = p[0, 0], p[0, 1]
    m = 1
    for i in range(p.shape[0] - 1):
        n = counts[i]
        for k in range(1, n + 1):
            t = k / n
            out[m, 0] = p[i, 0] + t * (p[i + 1, 0] - p[i, 0])
            out[m, 1] = p[i, 1] + t * (p[i + 1, 1] - p[i, 1])
            m += 1
    return out


def _ik_branch(arm: Arm, xz: np.ndarray, plane_y_m: float, b: int) -> np.ndarray | None:
    sol = ik(arm, xz, plane_y_m)
    return sol.q[b] if bool(np.all(sol.valid[b])) else None


def choose_branch(model: CollisionModel, path_xz_m: np.ndarray) -> tuple[str, float]:
    """Branch ("up"/"down") for the whole path and its swept clearance (metres).

    Among branches on which every waypoint is IK-valid, pick the one whose densified
    raw path has the larger minimum clearance. Raises IkError if neither is valid.
    """
    p = densify_polyline(_dedupe(np.asarray(path_xz_m, dtype=float)))
    sol = ik(model.arm, p, model.plane_y_m)
    best: tuple[str, float] | None = None
    for b, name in enumerate(BRANCHES):
        if not np.all(sol.valid[b]):
            continue
        # A branch can only win with more clearance: stop its check below the best.
        stop = -math.inf if best is None else best[1]
        c = swept_clearance(model, sol.q[b], stop_below=stop).min_clearance_m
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


def smooth_path(
    model: CollisionModel, path_xz_m: np.ndarray, branch: str, min_clearance_m: float
) -> np.ndarray:
    """Greedy shortcutting (string pulling) of a cup polyline (k, 2) -> (w, 2), w <= k.

    From each kept vertex, jump to the farthest later vertex whose straight cup segment
    is IK-valid on ``branch`` and keeps the whole-arm swept clearance >= min_clearance_m
    (``app.motion.collision.segment_clearance``: <= 5 mm cup travel, <= 1 degree joint steps;
    one compiled loop that drops a candidate at its first sample below the threshold).
    """
    p = _dedupe(np.asarray(path_xz_m, dtype=float))
    if len(p) <= 2:
        return p.copy()
    return p[_shortcut_indices(model, p, branch, min_clearance_m)]


@kernel
def _shortcut_kernel(
    p,
    thr,
    br,
    ikp,
    lower,
    upper,
    chain,
    frame,
    start,
    count,
    verts,
    radius,
    y_lo,
    y_hi,
    centre,
    reach,
    pairs,
):
    """Kept vertex indices of greedy string pulling (see :func:`_shortcut_indices`)."""
    keep = np.empty(p.shape[0], dtype=np.int64)
    keep[0] = 0
    w = 1
    i = 0
    last = p.shape[0] - 1
    while i < last:
        j_ok = i + 1
        # Every candidate's first sample is vertex i itself (t = 0 gives its exact
        # coordinates): decided once here instead of once per candidate, which at
        # 1000 x 1000 is about half of the samples of the rejected shortcuts.
        start_clear = thr > -np.inf and sample_clear(
            p[i, 0], p[i, 1], thr, br, ikp, lower, upper,
            chain, frame, start, count, verts, radius, y_lo, y_hi, centre, reach, pairs,
        )  # fmt: skip
        tries = start_clear or thr == -np.inf  # else every candidate fails at that sample
        # Feasibility is not monotone in j: try every later vertex, farthest first.
        for j in range(last, i + 1 if tries else last + 1, -1):
            c = segment_sweep(
                p[i, 0], p[i, 1], p[j, 0], p[j, 1], thr, br, ikp, lower, upper,
                chain, frame, start, count, verts, radius, y_lo, y_hi, centre, reach, pairs,
                start_clear,
            )  # fmt: skip
            if c >= thr:
                j_ok = j
                break
        keep[w] = j_ok
        w += 1
        i = j_ok
    return keep[:w]


def _shortcut_indices(
    model: CollisionModel, path_xz_m: np.ndarray, branch: str, min_clearance_m: float
) -> np.ndarray:
    """Greedy string pulling: (w,) indices into the cup polyline (k, 2), first and last
    kept. From each kept vertex, jump to the farthest later vertex whose straight cup
    segment keeps the swept clearance (``app.motion.collision.segment_clearance``) >=
    min_clearance_m."""
    p = np.ascontiguousarray(np.asarray(path_xz_m, dtype=float).reshape(-1, 2))
    if len(p) <= 2:
        return np.arange(len(p))
    arm = model.arm
    return _shortcut_kernel(
        p, float(min_clearance_m), BRANCHES.index(branch), ik_params(arm, model.plane_y_m),
        arm.lower, arm.upper, *model.kernel_args,
    )  # fmt: skip


def _timed(
    model: CollisionModel, poly_xz: np.ndarray, br: int, alim: np.ndarray, dt_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, SweptClearance] | None:
    arm = model.arm
    q_dense = _ik_branch(arm, densify_polyline(poly_xz), model.plane_y_m, br)
    if q_dense is None:
        return None
    t, q, qd, qdd = time_parameterize(q_dense, arm.velocity, alim, dt_s)
    # Rest at both ends exactly (the spline sampling gives ~1e-16 there).
    qd[0] = qd[-1] = 0.0
    return t, q, qd, qdd, swept_clearance(model, q)


def _at_rest(model: CollisionModel, p: np.ndarray, branch: str) -> Trajectory:
    """The one-sample trajectory of a path that is a single cup position (1, 2)."""
    arm = model.arm
    q0 = _ik_branch(arm, p, model.plane_y_m, BRANCHES.index(branch))
    if q0 is None:
        raise IkError(f"cup position ({p[0, 0]:.3f}, {p[0, 1]:.3f}) m has no IK on {branch}")
    z = np.zeros((1, 4))
    return Trajectory(
        joint_names=arm.joint_names,
        times_s=np.zeros(1),
        positions=q0.copy(),
        velocities=z,
        accelerations=z.copy(),
        cup_xyz_m=cup_xyz(arm, q0),
        branch=branch,
        sweep=swept_clearance(model, q0),
        duration_s=0.0,
        smoothed=False,
        waypoints_xz_m=p.copy(),
    )


SMOOTHING_TRIES = 3
"""How many shortcut polylines are timed before the raw cell path is used instead."""


def build_trajectory(
    model: CollisionModel,
    path_xz_m: np.ndarray,
    *,
    smoothing: bool = True,
    branch: str | None = None,
    max_acceleration: float | tuple[float, ...] | np.ndarray = TrajectorySpec.max_acceleration,
    dt_s: float = 0.02,
) -> Trajectory:
    """Timed joint trajectory that moves the cup along a planned path.

    path_xz_m: (k, 2) cup positions in the model's plane (metres), k >= 1.
    branch: None = choose (see ``choose_branch``). max_acceleration: acceleration limit
    of every joint (m/s^2 rail, rad/s^2), a float or (4,) per joint. dt_s: sample
    period of the output (the last step may be shorter).
    Raises IkError if the path has no IK solution on one branch.
    """
    arm = model.arm
    p = np.asarray(path_xz_m, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) == 0:
        raise ValueError(f"path_xz_m must have shape (k, 2) with k >= 1, got {p.shape}")
    alim = np.broadcast_to(np.asarray(max_acceleration, dtype=float), (4,)).copy()
    if np.any(alim <= 0) or not np.all(np.isfinite(alim)):
        raise ValueError("max_acceleration must be positive and finite")
    p = _dedupe(p)
    if branch is None:
        branch, c_raw = choose_branch(model, p)
    else:
        if branch not in BRANCHES:
            raise ValueError(f"branch must be one of {BRANCHES}, got {branch!r}")
        q_raw = _ik_branch(arm, densify_polyline(p), model.plane_y_m, BRANCHES.index(branch))
        if q_raw is None:
            raise IkError(f"path has no IK solution on elbow branch {branch}")
        c_raw = swept_clearance(model, q_raw).min_clearance_m
    br = BRANCHES.index(branch)

    if len(p) == 1:
        return _at_rest(model, p, branch)

    chosen = None
    poly, smoothed = p, False
    if smoothing and len(p) > 2:
        # Shortcuts must keep the swept clearance of the raw grid path (c_raw). The timed
        # motion is checked again: the spline rounds the polyline's corners and can
        # come closer than its straight segments did. Then the shortcuts are taken
        # again with that shortfall (doubled each time) as extra room.
        threshold = c_raw
        for _ in range(SMOOTHING_TRIES):
            short = smooth_path(model, p, branch, threshold)
            if len(short) >= len(p):
                break
            cand = _timed(model, short, br, alim, dt_s)
            if cand is None:
                break
            if cand[4].min_clearance_m >= c_raw:
                chosen, poly, smoothed = cand, short, True
                break
            threshold += 2.0 * (c_raw - cand[4].min_clearance_m) + 1e-4
    if chosen is None:
        chosen = _timed(model, p, br, alim, dt_s)
        if chosen is None:
            raise IkError(f"path has no IK solution on elbow branch {branch}")
    t, q, qd, qdd, sweep = chosen
    return Trajectory(
        joint_names=arm.joint_names,
        times_s=t,
        positions=q,
        velocities=qd,
        accelerations=qdd,
        cup_xyz_m=cup_xyz(arm, q),
        branch=branch,
        sweep=sweep,
        duration_s=float(t[-1]),
        smoothed=smoothed,
        waypoints_xz_m=poly,
    )
