"""A weld step's seam: its motion (:func:`app.motion.weld.weld_path`: approach, weld,
retreat) checked in 3-D, the gun allowed near the two parts the seam joins.

While the gun approaches, welds and retreats, its link (the weld arm's tool link, as the
SRDF group names it) may come closer than the margin to the seam's ``between`` parts,
never touching them, as MoveIt's allowed-collision entries do for a torch; every other
pair keeps the margin. The certificate reports the closest of those allowed-near pairs
apart (``Certificate.near_min_m``). A seam whose motion fails is refused with one line
naming the seam, the sample where the check is worst, the pair and how deep.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from app.errors import SeamError
from app.motion.certify import GJK_TOL_M, Allowed, Certificate, Certifier
from app.motion.kinematics import BRANCHES, Arm
from app.motion.weld import APPROACH_M, WeldPath, weld_path
from app.scene import Scene
from app.scene.shapes import Shape
from app.scene.weld import Seam


@dataclass(frozen=True)
class SeamPlan:
    """One seam's certified motion."""

    path: WeldPath
    """Approach, weld and retreat, timed."""
    certificate: Certificate
    """Its 3-D check: ``min_clearance_m`` over the pairs held to the margin,
    ``near_min_m`` over the gun and the seam's two parts."""


def gun_link(arm: Arm) -> str:
    """The weld arm's tool link (its SRDF group's), the link allowed near the seam."""
    return arm.model.group(arm.group).tool_link


def seam_certifier(
    arm: Arm, seam: Seam, shapes: Sequence[Shape], obstacle_names: Sequence[str]
) -> Certifier:
    """The 3-D checker of ``seam``'s motion: the robot (the other arm where ``arm``'s
    ``parked_q`` holds it) among the obstacles, the gun allowed near ``seam.between``.
    Raises SeamError when a ``between`` name is no obstacle."""
    names = list(obstacle_names)
    for name in seam.between:
        if name not in names:
            raise SeamError(
                f"seam {seam.name!r}: between names {name!r}, which is no obstacle here "
                f"(obstacles: {', '.join(repr(n) for n in names)})"
            )
    gun = gun_link(arm)
    allowed = [Allowed(gun, name) for name in dict.fromkeys(seam.between)]
    return Certifier(arm, float(seam.from_xyz_m[1]), shapes, names, None, allowed)


def plan_seam(
    arm: Arm,
    seam: Seam,
    shapes: Sequence[Shape],
    obstacle_names: Sequence[str],
    margin_m: float,
    max_acceleration: float | np.ndarray,
    branch: str | None = None,
    approach_m: float = APPROACH_M,
    certifier: Certifier | None = None,
) -> SeamPlan:
    """The certified motion of ``seam`` by the weld arm ``arm`` (see
    :func:`app.motion.weld.weld_path` for the arguments), among ``shapes`` (named
    ``obstacle_names``; the placed part is one of them) with ``margin_m``.
    ``certifier``: :func:`seam_certifier`'s, when the caller keeps one. ``branch``:
    the elbow branch to hold (None: the first of "up", "down" whose motion passes).

    Raises SeamError naming the seam, the sample and why (reach, a joint limit, a joint
    jump, a joint velocity, a collision: with what and how deep)."""
    cert_model = certifier or seam_certifier(arm, seam, shapes, obstacle_names)
    # Each elbow branch the gun can follow is checked ("up" first); if none passes, the
    # one that got farthest says why: past the kinematics, then the shallowest contact.
    refused: list[tuple[tuple[int, float], str]] = []
    for b in BRANCHES if branch is None else (branch,):
        try:
            path = weld_path(arm, seam, max_acceleration, b, approach_m)
        except SeamError as e:
            refused.append(((0, -math.inf), str(e)))
            continue
        cert = cert_model.certify(path.positions, path.times_s, margin_m)
        if not cert.ok:
            refused.append(((1, min(cert.min_clearance_m, cert.near_bound_m)), refusal(path, cert)))
            continue
        why = _ends_within_margin(path, cert, margin_m, approach_m)
        if why is not None:
            refused.append(((2, 0.0), why))
            continue
        return SeamPlan(path, cert)
    raise SeamError(max(refused, key=lambda r: r[0])[1])


def _ends_within_margin(
    path: WeldPath, cert: Certificate, margin_m: float, approach_m: float
) -> str | None:
    """Why the approach's start or the retreat's end is within the margin of the seam's
    parts (the planner's moves to and from there keep the margin), or None."""
    if not len(cert.near_clearance_m):
        return None
    for k, s in ((0, 0), (len(path.times_s) - 1, -1)):
        d = float(cert.near_clearance_m[s])
        if d < margin_m - GJK_TOL_M:
            other = cert.pair_names[int(cert.near_sample_pair[s])][1]
            return (
                f"{path.describe(k)}: elbow {path.branch}: the gun is {d * 1000:.2f} mm from {other} "
                f"here, within the margin ({margin_m * 1000:g} mm) the moves before and "
                f"after keep; a longer approach ({approach_m:g} m now) or a larger standoff"
            )
    return None


def refusal(path: WeldPath, cert: Certificate) -> str:
    """One line: the seam, the sample where the failed check is worst, the pair, how
    deep (or how close, against the margin)."""
    margin_ok = cert.min_clearance_m > 0.0 and (
        cert.margin_m <= 0.0 or cert.min_clearance_m >= cert.margin_m - GJK_TOL_M
    )
    if margin_ok:
        d, (a, b), t = cert.near_min_m, cert.near_pair, cert.near_at_time_s
        how = (
            f"cuts {-d * 1000:.1f} mm into" if d < 0 else
            "touches" if d == 0 else
            f"may touch (between two samples {d * 1000:.2f} mm away from)"
        )  # fmt: skip
        why = f"{a} {how} {b} (it may come near the seam's parts, never touch them)"
    else:
        d, (a, b), t = cert.min_clearance_m, cert.pair, cert.at_time_s
        if d < 0:
            why = f"{a} and {b} overlap by {-d * 1000:.1f} mm"
        elif d == 0:
            why = f"{a} and {b} touch"
        else:
            why = f"{a} and {b} come within {d * 1000:.2f} mm (the margin is {cert.margin_m * 1000:g} mm)"
    k = int(round(float(np.interp(t, path.times_s, np.arange(len(path.times_s))))))
    return f"{path.describe(k)}: elbow {path.branch}: {why} (3-D check, t = {t:.2f} s)"


def plan_step_seam(scene: Scene, arm: Arm, seam: Seam, branch: str | None = None) -> SeamPlan:
    """:func:`plan_seam` in a step's scene: among its obstacles (in a job the placed part
    is one of them, named after the payload), with its margin and acceleration limit.
    ``arm``: the weld arm, the other arm where the step before left it (``parked_q``)."""
    return plan_seam(
        arm,
        seam,
        [o.shape for o in scene.obstacles],
        [o.name for o in scene.obstacles],
        scene.search.arm_margin_m,
        scene.trajectory.max_acceleration,
        branch,
    )
