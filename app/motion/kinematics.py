"""Arm kinematics: FK and closed-form IK of an arm (:class:`Arm`, read from the
robot description by :mod:`app.motion.arm`), vectorized and compiled.

Planar convention used internally: a pose in the working plane is (x, z, theta) with
theta measured counter-clockwise from +x towards +z. A rotation ``Ry(beta)`` about
world +y turns +x towards -z, i.e. it is a planar rotation by ``-beta``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.errors import IkError
from app.jit import kernel

# The arm description is read in app.motion.arm; its names stay importable from here,
# where the planner, the collision model and the UI have always found them.
from app.motion.arm import AXIS_TOL as AXIS_TOL
from app.motion.arm import Arm as Arm
from app.motion.arm import CarryArm as CarryArm
from app.motion.arm import arm_of as arm_of
from app.motion.arm import carry_arm as carry_arm
from app.motion.arm import load_robot as load_robot
from app.motion.arm import planar_pose as planar_pose

BRANCHES: tuple[str, str] = ("up", "down")
"""Elbow branches: "up" = elbow above the shoulder-wrist line, "down" = below it."""

IK_OK = 0
IK_OUT_OF_REACH = 1
IK_RAIL_LIMIT = 2
IK_SHOULDER_LIMIT = 3
IK_ELBOW_LIMIT = 4
IK_WRIST_LIMIT = 5
IK_REASONS: tuple[str, ...] = (
    "ok",
    "out of reach",
    "rail joint limit",
    "shoulder joint limit",
    "elbow joint limit",
    "wrist joint limit",
)
"""Human-readable text for each IK reason code (index = code)."""


@dataclass(frozen=True)
class IkSolution:
    """Closed-form IK of many cup positions, both elbow branches.

    Leading shape ``S`` is the shape of the query points (``xz_m`` was ``S + (2,)``).
    """

    branches: tuple[str, ...]
    """("up", "down"): index 0 / 1 of the first axis below."""
    q: np.ndarray
    """(2, *S, 4) joint values (rail m, shoulder, elbow, wrist rad); NaN where unreachable."""
    valid: np.ndarray
    """(2, *S) bool: reachable and inside every joint limit."""
    reason: np.ndarray
    """(2, *S) int8 reason code, index into IK_REASONS (0 = ok)."""


def _axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(..., 4, 4) homogeneous rotations about a unit ``axis`` (3,) by ``angle`` (...)."""
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    C = 1.0 - c
    T = np.zeros((*np.shape(angle), 4, 4))
    T[..., 0, 0] = c + x * x * C
    T[..., 0, 1] = x * y * C - z * s
    T[..., 0, 2] = x * z * C + y * s
    T[..., 1, 0] = y * x * C + z * s
    T[..., 1, 1] = c + y * y * C
    T[..., 1, 2] = y * z * C - x * s
    T[..., 2, 0] = z * x * C - y * s
    T[..., 2, 1] = z * y * C + x * s
    T[..., 2, 2] = c + z * z * C
    T[..., 3, 3] = 1.0
    return T


def fk(arm: Arm, q: np.ndarray) -> dict[str, np.ndarray]:
    """World (= base) poses of the carry-arm links.

    q: (..., 4) rail m, shoulder, elbow, wrist rad.
    Returns {link name: (..., 4, 4)} for the carriage, upper arm, forearm, wrist and cup.
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-1] != 4:
        raise ValueError(f"q must have shape (..., 4), got {q.shape}")
    lead = q.shape[:-1]
    T = np.broadcast_to(arm.T_base_rail0, (*lead, 4, 4)).copy()
    T[..., :3, 3] += np.einsum("ij,j->i", arm.T_base_rail0[:3, :3], arm.rail_axis) * q[..., :1]
    out = {arm.link_names[0]: T}
    for k in range(3):
        T = T @ arm.T_joint_origins[k] @ _axis_angle(arm.rot_axes[k], q[..., k + 1])
        out[arm.link_names[k + 1]] = T
    out[arm.link_names[4]] = T @ arm.T_joint_origins[3]
    return out


def fk_planar(arm: Arm, q: np.ndarray) -> np.ndarray:
    """Planar poses (x, z, theta) of shoulder, elbow, wrist and cup frames.

    q: (..., 4). Returns (..., 4, 3): rows = upper-arm, forearm, wrist-link, cup frames.
    The cup row's theta is the wrist link's planar angle (the cup frame itself is
    flipped about x to face down, which the plane cannot express).
    """
    q = np.asarray(q, dtype=float)
    th = arm.origin_theta_rad[0] + arm.axis_sign[0] * q[..., 1]
    p = np.broadcast_to(arm.shoulder_xz_m, (*q.shape[:-1], 2)).astype(float)
    poses = [np.concatenate([p, th[..., None]], axis=-1)]
    for k in (1, 2, 3):
        t = arm.origin_xz_m[k]
        c, s = np.cos(th), np.sin(th)
        p = p + np.stack([c * t[0] - s * t[1], s * t[0] + c * t[1]], axis=-1)
        if k < 3:
            th = th + arm.origin_theta_rad[k] + arm.axis_sign[k] * q[..., k + 1]
        poses.append(np.concatenate([p, th[..., None]], axis=-1))
    return np.stack(poses, axis=-2)


def cup_xyz(arm: Arm, q: np.ndarray) -> np.ndarray:
    """(..., 3) world cup-face position for q (..., 4)."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1] != 4:
        raise ValueError(f"q must have shape (..., 4), got {q.shape}")
    flat = np.ascontiguousarray(q.reshape(-1, 4))
    out = _cup_kernel(
        flat, arm.shoulder_xz_m, arm.origin_xz_m, arm.origin_theta_rad, arm.axis_sign,
        arm.plane_y_offset_m, arm.rail_sign,
    )  # fmt: skip
    return out.reshape((*q.shape[:-1], 3))


@kernel
def _cup_kernel(q, shoulder, oxz, oth, sign, y0, rail_sign):
    """``fk_planar``'s cup row, compiled (the same operations in the same order)."""
    out = np.empty((q.shape[0], 3))
    for i in range(q.shape[0]):
        th = oth[0] + sign[0] * q[i, 1]
        px, pz = shoulder[0], shoulder[1]
        for k in range(1, 4):
            c, s = math.cos(th), math.sin(th)
            px, pz = px + (c * oxz[k, 0] - s * oxz[k, 1]), pz + (s * oxz[k, 0] + c * oxz[k, 1])
            if k < 3:
                th = th + oth[k] + sign[k] * q[i, k + 1]
        out[i, 0] = px
        out[i, 1] = y0 + rail_sign * q[i, 0]
        out[i, 2] = pz
    return out


def rail_for_plane(arm: Arm, plane_y_m: float) -> float:
    """Rail joint value that puts the working plane at world y = ``plane_y_m``."""
    return (plane_y_m - arm.plane_y_offset_m) * arm.rail_sign


def ik_params(arm: Arm, plane_y_m: float) -> np.ndarray:
    """(14,) flat parameters of the closed-form IK kernel (see ``_ik_cell``)."""
    a1 = math.atan2(arm.origin_xz_m[1][1], arm.origin_xz_m[1][0])
    a2 = math.atan2(arm.origin_xz_m[2][1], arm.origin_xz_m[2][0])
    return np.array(
        [
            arm.upper_arm_m,
            arm.forearm_m,
            a1,
            a2,
            arm.cup_offset_xz_m[0] + arm.shoulder_xz_m[0],
            arm.cup_offset_xz_m[1] + arm.shoulder_xz_m[1],
            arm.origin_theta_rad[0],
            arm.origin_theta_rad[1],
            arm.origin_theta_rad[2],
            arm.axis_sign[0],
            arm.axis_sign[1],
            arm.axis_sign[2],
            arm.theta_wrist_level_rad,
            rail_for_plane(arm, plane_y_m),
        ]
    )


def ik(arm: Arm, xz_m: np.ndarray, plane_y_m: float) -> IkSolution:
    """Closed-form IK with the cup level, both elbow branches, vectorized.

    xz_m: (*S, 2) world cup-face positions in the plane y = ``plane_y_m``.
    """
    xz = np.asarray(xz_m, dtype=float)
    if xz.shape[-1] != 2:
        raise ValueError(f"xz_m must have shape (..., 2), got {xz.shape}")
    shape = xz.shape[:-1]
    params = ik_params(arm, plane_y_m)
    flat = np.ascontiguousarray(xz.reshape(-1, 2))
    q, reason = _ik_kernel(flat, params, arm.lower, arm.upper)
    return IkSolution(
        branches=BRANCHES,
        q=q.reshape((2, *shape, 4)),
        valid=(reason == IK_OK).reshape((2, *shape)),
        reason=reason.reshape((2, *shape)),
    )


@kernel
def _ik_cell(
    x: float,
    z: float,
    p: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    up: np.ndarray,
    down: np.ndarray,
) -> tuple[int, int]:
    """Two-link closed form for one cup position (x, z), both branches: the joints into
    ``up`` and ``down`` (4,) each, the IK reason codes returned.

    p = (L1, L2, angle of the elbow offset, angle of the wrist offset, shoulder + cup
    offset x, z, origin angles of shoulder/elbow/wrist, axis signs (3), level wrist
    angle, rail joint value). Branch 0 ("up") bends clockwise: elbow above the line.
    The branches share everything but the sign of the elbow angle (sin and atan2 are
    odd, cos even, so each branch's values are what it would get alone).
    """
    g, base, bend = _ik_bend(x, z, p)
    if g != g:
        for k in range(4):
            up[k] = down[k] = np.nan
        return IK_OUT_OF_REACH, IK_OUT_OF_REACH
    return (
        _ik_joints(base + bend, -g, p, lower, upper, up),
        _ik_joints(base - bend, g, p, lower, upper, down),
    )


@kernel
def _ik_branch_point(
    x: float,
    z: float,
    b: int,
    p: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    out: np.ndarray,
) -> int:
    """Branch b of :func:`_ik_cell` alone (the same values) into out (4,)."""
    g, base, bend = _ik_bend(x, z, p)
    if g != g:
        for k in range(4):
            out[k] = np.nan
        return IK_OUT_OF_REACH
    if b == 0:
        return _ik_joints(base + bend, -g, p, lower, upper, out)
    return _ik_joints(base - bend, g, p, lower, upper, out)


@kernel(inline=True)
def _ik_bend(x: float, z: float, p: np.ndarray) -> tuple[float, float, float]:
    """(elbow bend |g|, direction of the wrist from the shoulder, angle between that
    and the upper arm) of the two-link closed form; |g| is NaN out of reach."""
    L1, L2 = p[0], p[1]
    wx = x - p[4]
    wz = z - p[5]
    cos_g = (wx * wx + wz * wz - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)
    if not abs(cos_g) <= 1.0 + 1e-12:
        return np.nan, 0.0, 0.0
    g = math.acos(min(1.0, max(-1.0, cos_g)))
    return g, math.atan2(wz, wx), math.atan2(L2 * math.sin(g), L1 + L2 * math.cos(g))


@kernel(inline=True)
def _ik_joints(
    psi1: float, g: float, p: np.ndarray, lower: np.ndarray, upper: np.ndarray, out: np.ndarray
) -> int:
    """Joint values for upper-arm angle psi1 and elbow bend g into out; the IK code."""
    th_u = psi1 - p[2]
    th_f = psi1 + g - p[3]
    out[0] = p[13]
    out[1] = (th_u - p[6]) / p[9]
    out[2] = (th_f - th_u - p[7]) / p[10]
    out[3] = (p[12] - th_f - p[8]) / p[11]
    code = IK_OK
    for k in range(4):
        if k > 0:
            # Shift by whole turns towards the middle of the joint range.
            mid = 0.5 * (lower[k] + upper[k])
            out[k] -= 2.0 * math.pi * math.floor((out[k] - mid) / (2.0 * math.pi) + 0.5)
        if code == IK_OK and (out[k] < lower[k] - 1e-12 or out[k] > upper[k] + 1e-12):
            code = IK_RAIL_LIMIT + k
    return code


@kernel
def _ik_serial(xz, p, lower, upper, q, reason):
    for i in range(xz.shape[0]):
        reason[0, i], reason[1, i] = _ik_cell(xz[i, 0], xz[i, 1], p, lower, upper, q[0, i], q[1, i])


def _ik_kernel(
    xz: np.ndarray, p: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(2, N, 4) joints and (2, N) int8 reasons for xz (N, 2)."""
    q = np.empty((2, len(xz), 4))
    reason = np.empty((2, len(xz)), dtype=np.int8)
    _ik_serial(xz, p, lower, upper, q, reason)
    return q, reason


def ik_one(
    arm: Arm, xz_m: tuple[float, float] | np.ndarray, plane_y_m: float, branch: str = "up"
) -> np.ndarray:
    """(4,) joint values for one cup position on one branch; raises IkError with why."""
    if branch not in BRANCHES:
        raise ValueError(f"branch must be one of {BRANCHES}, got {branch!r}")
    p = np.asarray(xz_m, dtype=float).reshape(2)
    sol = ik(arm, p, plane_y_m)
    b = BRANCHES.index(branch)
    code = int(sol.reason[b])
    if code != IK_OK:
        detail = ""
        if code >= IK_RAIL_LIMIT:
            k = code - IK_RAIL_LIMIT
            detail = (
                f" ({arm.joint_names[k]} would be {sol.q[b, k]:.3f}, limits "
                f"[{arm.lower[k]:.3f}, {arm.upper[k]:.3f}])"
            )
        raise IkError(
            f"cup position x={p[0]:.3f} m, z={p[1]:.3f} m, plane y={plane_y_m:.3f} m, elbow "
            f"{branch}: {IK_REASONS[code]}{detail}"
        )
    return sol.q[b].copy()
