"""Swept checks: a joint path densified so no point of the arm moves more than the
stated step between samples, and the straight cup segments the shortcuts try."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from app.jit import kernel
from app.motion.collision.kernels import _closest, _one, _place
from app.motion.collision.model import (
    MAX_CUP_STEP_M,
    MAX_JOINT_STEP_RAD,
    CollisionModel,
    _robot_elements_cached,
)
from app.motion.kinematics import (
    BRANCHES,
    IK_OK,
    Arm,
    _ik_branch_point,
    ik_params,
)


@dataclass(frozen=True)
class SweptClearance:
    """Minimum whole-robot clearance along a densified joint path."""

    min_clearance_m: float
    """Smallest signed clearance over all checks (metres)."""
    at_param: float
    """Where: waypoint index plus fraction towards the next waypoint."""
    q_at: np.ndarray
    """(4,) configuration of that check."""
    pair: int
    """The closest pair there (index into the model's pairs; -1 if none)."""
    n_checks: int
    """How many configurations were checked."""


@functools.lru_cache(maxsize=16)
def _lever_arms(arm: Arm, attached_far_m: float = 0.0) -> np.ndarray:
    """(3,) for the shoulder, elbow and wrist axes: an upper bound, over every
    configuration, of the distance from that axis of any point of the carry arm's
    collision geometry (tool and cup included) and of the part it holds (no point of it
    farther than ``attached_far_m`` from the wrist axis), so that joint steps dq move no
    point of either more than sum(lever * |dq|).

    A point of frame f >= k is at most the links between frames k and f plus its own
    distance from frame f's origin (its element's farthest core vertex plus its
    radius) away from joint k's axis, which passes through frame k's origin."""
    moving, _ = _robot_elements_cached(arm, 0.0)  # cores are in frame coordinates
    link = (0.0, float(np.hypot(*arm.origin_xz_m[1])), float(np.hypot(*arm.origin_xz_m[2])))
    c = float(np.linalg.norm(arm.cup_offset_xz_m))
    lever = np.array([arm.upper_arm_m + arm.forearm_m + c, arm.forearm_m + c, c])
    for e in moving:
        far = float(np.hypot(*e.core.T).max()) + e.radius
        for k in range(1, e.frame + 1):
            lever[k - 1] = max(lever[k - 1], sum(link[k : e.frame]) + far)
    for k in range(1, 4):  # the held part moves with the wrist frame (3)
        lever[k - 1] = max(lever[k - 1], sum(link[k:3]) + attached_far_m)
    lever.setflags(write=False)
    return lever


def densify(
    arm: Arm, q_path: np.ndarray, attached_far_m: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Linear joint-space densification of a path.

    q_path: (k, 4). Returns (q_dense (n, 4), param (n,)) where param is waypoint index
    plus fraction. Between checks no revolute joint moves more than 1 degree and no
    point of the carry arm's collision geometry (the cup included), nor of a held part
    reaching ``attached_far_m`` from the wrist axis, moves more than 5 mm (joint motion
    times each joint's lever arm, :func:`_lever_arms`), so a clearance c at both ends of
    a step holds as c - 2.5 mm all along it.
    """
    qp = np.ascontiguousarray(q_path, dtype=float)
    if qp.ndim != 2 or qp.shape[1] != 4 or len(qp) == 0:
        raise ValueError(f"q_path must have shape (k, 4) with k >= 1, got {qp.shape}")
    if len(qp) == 1:
        return qp.copy(), np.zeros(1)
    return _densify_kernel(qp, _lever_arms(arm, float(attached_far_m)))


@kernel
def _densify_kernel(qp, lever):
    """(q_dense (n, 4), param (n,)) for q_path (k, 4), k >= 2 (see :func:`densify`):
    sample s of segment i is qp[i] + (s / n_i) (qp[i+1] - qp[i])."""
    k = qp.shape[0]
    counts = np.empty(k - 1, dtype=np.int64)
    total = 1
    for i in range(k - 1):
        d0 = abs(qp[i + 1, 0] - qp[i, 0])
        d1 = abs(qp[i + 1, 1] - qp[i, 1])
        d2 = abs(qp[i + 1, 2] - qp[i, 2])
        d3 = abs(qp[i + 1, 3] - qp[i, 3])
        n_joint = math.ceil(max(d1, d2, d3) / MAX_JOINT_STEP_RAD)
        n_cup = math.ceil((d1 * lever[0] + d2 * lever[1] + d3 * lever[2] + d0) / MAX_CUP_STEP_M)
        counts[i] = max(n_joint, n_cup, 1)
        total += counts[i]
    dense = np.empty((total, 4))
    param = np.empty(total)
    m = 0
    for i in range(k - 1):
        n = counts[i]
        for s in range(n):
            t = s / n
            for d in range(4):
                dense[m, d] = qp[i, d] + t * (qp[i + 1, d] - qp[i, d])
            param[m] = i + t
            m += 1
    for d in range(4):
        dense[m, d] = qp[k - 1, d]
    param[m] = k - 1.0
    return dense, param


@kernel
def _sweep(
    q,
    floor,
    stop_below,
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
    """(min clearance, first index of it, its pair) over configurations q (n, 4).

    Rigid elements move most at a vertex, and each pair's distance is 1-Lipschitz in
    its elements' motion: after an exact evaluation at q[i], a later q[j] has
    clearance >= min over pairs of (d_p(q[i]) - displacement of a - displacement of b)
    (skipped pairs carry their lower bound). A configuration whose bound exceeds
    max(best so far, ``floor``) is skipped: it can neither be a new minimum nor fall
    below ``floor``. A coarse pass (every 8th) finds a good best first. floor = -inf
    gives the exact minimum; ``stop_below`` returns as soon as the best is below it.
    """
    n = q.shape[0]
    P = pairs.shape[0]
    E = frame.shape[0]
    wv = np.empty(verts.shape)
    wc = np.empty(centre.shape)
    ref_v = np.empty(verts.shape)
    ref_c = np.empty(centre.shape)
    dist = np.empty(P)
    ref_d = np.empty(P)
    disp = np.zeros(E)
    best = np.inf
    at = 0
    best_pair = -1
    for i in range(0, n, 8):
        _place(q[i], chain, frame, start, count, verts, centre, wv, wc)
        c, p = _closest(wv, wc, start, count, radius, y_lo, y_hi, reach, pairs, -np.inf, dist)
        if c < best:
            best, at, best_pair = c, i, p
    if best < stop_below:
        return best, at, best_pair
    have_ref = False
    for j in range(n):
        _place(q[j], chain, frame, start, count, verts, centre, wv, wc)
        if have_ref:
            for e in range(E):
                m = 0.0
                if frame[e] >= 0:
                    for k in range(start[e], start[e] + count[e]):
                        dx, dz = wv[k, 0] - ref_v[k, 0], wv[k, 1] - ref_v[k, 1]
                        m = max(m, math.sqrt(dx * dx + dz * dz))
                    dx, dz = wc[e, 0] - ref_c[e, 0], wc[e, 1] - ref_c[e, 1]
                    m = max(m, math.sqrt(dx * dx + dz * dz))
                disp[e] = m
            lb = np.inf
            for p in range(P):
                lb = min(lb, ref_d[p] - disp[pairs[p, 0]] - disp[pairs[p, 1]])
            # A margin for rounding in the bound.
            if lb - 1e-12 * (1.0 + abs(lb)) > max(best, floor):
                continue
        c, p = _closest(wv, wc, start, count, radius, y_lo, y_hi, reach, pairs, -np.inf, dist)
        # element by element: numba compiles a slice assignment into seconds of LLVM
        for k in range(verts.shape[0]):
            ref_v[k, 0], ref_v[k, 1] = wv[k, 0], wv[k, 1]
        for k in range(E):
            ref_c[k, 0], ref_c[k, 1] = wc[k, 0], wc[k, 1]
        for k in range(P):
            ref_d[k] = dist[k]
        have_ref = True
        if c < best or (c == best and j < at):
            best, at, best_pair = c, j, p
            if best < stop_below:
                return best, at, best_pair
    return best, at, best_pair


def swept_clearance(
    model: CollisionModel, q_path: np.ndarray, *, stop_below: float = -np.inf
) -> SweptClearance:
    """Minimum whole-robot clearance along a joint path, densified (see ``densify``).

    ``stop_below``: the check may stop at the first configuration found below it (the
    result is then that configuration's clearance, an upper bound of the minimum).
    """
    qd, param = densify(model.arm, q_path, model.attached_far_m)
    qd = np.ascontiguousarray(qd)
    if np.isnan(qd[:, 1:]).any():
        raise ValueError("q_path contains NaN configurations")
    c, i, p = _sweep(qd, -np.inf, float(stop_below), *model.kernel_args)
    return SweptClearance(
        min_clearance_m=float(c), at_param=float(param[i]), q_at=qd[i].copy(), pair=int(p),
        n_checks=len(qd),
    )  # fmt: skip


# ------------------------------------------------------------------ straight cup segments


@kernel
def segment_sweep(
    ax,
    az,
    bx,
    bz,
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
    start_clear,
):
    """Swept clearance of the straight cup segment a -> b on IK branch ``br``.

    Samples the segment itself at <= MAX_CUP_STEP_M of cup travel, refined until no
    revolute joint moves more than MAX_JOINT_STEP_RAD between samples. Without a
    threshold (thr = -inf) returns the minimum over the samples. With one, returns a
    value below ``thr`` as soon as a sample is below it (-inf if a sample has no IK),
    else a value >= thr. A rejected shortcut usually costs a few samples, visited
    coarse to fine (ends, middle, quarters, ...); an accepted one skips every sample
    that provably stays above the threshold (see ``_sweep``). ``start_clear``: the
    caller found the sample at a itself at least ``thr`` (string pulling tries many
    segments from one vertex), so the coarse pass does not look at it again.
    """
    q = np.empty(4)
    length = math.sqrt((bx - ax) ** 2 + (bz - az) ** 2)
    n = max(1, math.ceil(length / MAX_CUP_STEP_M))
    if thr > -np.inf:
        stride = 1
        while stride * 2 <= n:
            stride *= 2
        first = True
        while stride >= 8 or first:
            for k in range(0, n + 1, stride):
                if (not first and k % (2 * stride) == 0) or (k == 0 and start_clear):
                    continue
                t = k / n
                x, z = ax + t * (bx - ax), az + t * (bz - az)
                if _ik_branch_point(x, z, br, ikp, lower, upper, q) != IK_OK:
                    return -np.inf
                c, _ = _one(
                    q,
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
                    thr,
                )
                if c < thr:
                    return c
            first = False
            stride //= 2
    # IK of every sample, refined until every revolute joint moves <= 1 degree.
    m = 1
    while True:
        nm = n * m
        qs = np.empty((nm + 1, 4))
        step = 0.0
        for k in range(nm + 1):
            t = k / nm
            x, z = ax + t * (bx - ax), az + t * (bz - az)
            if _ik_branch_point(x, z, br, ikp, lower, upper, qs[k]) != IK_OK:
                return -np.inf
            if k > 0:
                for d in range(1, 4):
                    step = max(step, abs(qs[k, d] - qs[k - 1, d]))
        if step <= MAX_JOINT_STEP_RAD:
            break
        m *= math.ceil(step / MAX_JOINT_STEP_RAD)
    # Every sample, skipping those provably above the threshold (or the best).
    best, _, _ = _sweep(
        qs, thr, thr, chain, frame, start, count, verts, radius, y_lo, y_hi, centre, reach, pairs
    )
    return best


@kernel
def sample_clear(
    x, z, thr, br, ikp, lower, upper, chain, frame, start, count, verts, radius, y_lo, y_hi,
    centre, reach, pairs,
):  # fmt: skip
    """True when the cup at (x, z) on branch ``br`` has IK and no sample of
    :func:`segment_sweep` there would be below ``thr`` (its first sample of a segment
    starting at (x, z), the same computation)."""
    q = np.empty(4)
    if _ik_branch_point(x, z, br, ikp, lower, upper, q) != IK_OK:
        return False
    c, _ = _one(q, chain, frame, start, count, verts, radius, y_lo, y_hi, centre, reach, pairs, thr)
    return not c < thr


def segment_clearance(
    model: CollisionModel, a_xz: np.ndarray, b_xz: np.ndarray, branch: str,
    threshold_m: float = -np.inf,
) -> float:  # fmt: skip
    """Whole-robot swept clearance (metres) of the cup moving straight from a to b (2,).

    The cup stays level on elbow ``branch``; checked at <= 5 mm of cup travel and <= 1
    degree of joint motion. -inf if some point has no IK. With ``threshold_m`` the check
    stops at the first sample below it and returns that sample's clearance.
    """
    arm = model.arm
    geometry = (*model.kernel_args, False)  # False: its first sample is checked too
    return float(
        segment_sweep(
            float(a_xz[0]), float(a_xz[1]), float(b_xz[0]), float(b_xz[1]), float(threshold_m),
            BRANCHES.index(branch), ik_params(arm, model.plane_y_m), arm.lower, arm.upper,
            *geometry,
        )
    )  # fmt: skip
