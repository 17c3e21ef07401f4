"""A job's joint moves: straight in joint space, to or from a named state of the robot
(folding at the park, unfolding to a transfer pose) or turning the tool to another
angle, timed from rest to rest and checked in 3-D. (Slides along the rail are
:mod:`app.planning.rail`'s, welds :mod:`app.planning.seam`'s.)

A straight joint path is timed exactly by a trapezoid in its own parameter: the URDF
velocity limits and the scene's acceleration limit bound the parameter's speed and
acceleration through the joint that moves most per unit of it, which is time-optimal
(what TOPP-RA gives a straight line). Every move is certified in 3-D by the scene's
certifier (coal, both arms and both carriages, every obstacle): one that fails is
refused, never returned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from app.errors import NoPathError

if TYPE_CHECKING:
    from app.motion.certify import Certificate, Certifier
    from app.motion.kinematics import Arm

JOINT_SAMPLES = 41
"""Samples of a joint move (its path is linear: the certificate densifies between them)."""


@dataclass(frozen=True)
class Motion:
    """A timed motion of one arm (n samples), certified."""

    times_s: np.ndarray
    """(n,) from 0, strictly increasing."""
    positions: np.ndarray
    """(n, 4) the arm's joints (m, rad)."""
    velocities: np.ndarray
    """(n, 4) zero at both ends."""
    accelerations: np.ndarray
    """(n, 4)."""
    tool_xyz_m: np.ndarray
    """(n, 3) world position of the tool frame."""
    certificate: Certificate
    """The 3-D check it passed."""

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])


def trapezoid(
    s: np.ndarray, v_max: float, a_max: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, sdot, sddot) at the path parameters s (n,), increasing from 0: rest to rest,
    speed <= v_max, acceleration <= a_max (both > 0)."""
    L = float(s[-1])
    if L <= 0.0:
        z = np.zeros(len(s))
        return z, z, z
    v = min(v_max, math.sqrt(a_max * L))
    t_acc = v / a_max
    d_acc = v * v / (2 * a_max)
    T = 2 * t_acc + (L - 2 * d_acc) / v
    t = np.where(
        s < d_acc,
        np.sqrt(2 * np.clip(s, 0, None) / a_max),
        np.where(
            s > L - d_acc,
            T - np.sqrt(2 * np.clip(L - s, 0, None) / a_max),
            t_acc + (s - d_acc) / v,
        ),
    )
    sd = np.where(s < d_acc, a_max * t, np.where(s > L - d_acc, a_max * (T - t), v))
    sdd = np.where(s < d_acc, a_max, np.where(s > L - d_acc, -a_max, 0.0))
    t[0], t[-1], sd[0], sd[-1] = 0.0, T, 0.0, 0.0
    return t, sd, sdd


def _timed(
    arm: Arm,
    q: np.ndarray,
    s: np.ndarray,
    dq_ds: np.ndarray,
    max_acceleration: float,
    speed_cap: float = math.inf,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(times, positions, velocities, accelerations) of samples q (n, 4) at parameters s
    with tangents dq_ds (n, 4), timed by :func:`trapezoid` under the arm's limits."""
    lead = np.abs(dq_ds).max(axis=0)  # (4,) most any joint moves per unit of s
    with np.errstate(divide="ignore"):
        v_max = min(speed_cap, float(np.min(arm.velocity / lead)))
        a_max = float(np.min(max_acceleration / lead))
    t, sd, sdd = trapezoid(s, v_max, a_max)
    keep = np.concatenate([[True], np.diff(t) > 0])
    return t[keep], q[keep], (dq_ds * sd[:, None])[keep], (dq_ds * sdd[:, None])[keep]


def _certified(
    certifier: Certifier,
    arm: Arm,
    parts: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    margin_m: float,
    what: str,
) -> Motion:
    from app.motion.kinematics import fk

    t, q, v, a = parts
    cert = certifier.certify(q, t, margin_m)
    if not cert.ok:
        raise NoPathError(f"the {what} was refused: {cert.reason}")
    tool = fk(arm, q)[arm.link_names[4]][:, :3, 3]
    return Motion(t, q, v, a, tool, cert)


def joint_move(
    certifier: Certifier,
    q_from: np.ndarray,
    q_to: np.ndarray,
    max_acceleration: float,
    margin_m: float,
    what: str = "joint move",
) -> Motion:
    """The straight joint-space motion q_from -> q_to (4,) of the certifier's arm, rest to
    rest; raises NoPathError naming the pair when its 3-D check fails (``what`` names
    the motion in the message)."""
    arm = certifier.arm
    qa, qb = (np.asarray(x, dtype=float).reshape(4) for x in (q_from, q_to))
    for v, where in ((qa, "from"), (qb, "to")):
        if np.any(v < arm.lower - 1e-9) or np.any(v > arm.upper + 1e-9):
            raise NoPathError(
                f"the {what} {where} {np.round(v, 4).tolist()} leaves the joint limits"
            )
    s = np.linspace(0.0, 1.0, JOINT_SAMPLES)
    q = qa + s[:, None] * (qb - qa)
    dq = np.broadcast_to(qb - qa, q.shape).copy()
    if not np.any(dq):
        s, q, dq = s[:1], q[:1], dq[:1]
    return _certified(certifier, arm, _timed(arm, q, s, dq, max_acceleration), margin_m, what)
