"""A slide: the whole robot moved along one arm's rail joint, the arm's other joints held.

An arm reaches another working plane by sliding its carriage along the rail with its
shoulder, elbow and wrist fixed (at a transfer pose, :mod:`app.planning.rail`) while
every other group holds its pose (``arm.parked_q``). What this module gives for one:

- :func:`slide_motion`: the timing, an exact trapezoid (or triangle) of the rail joint
  from rest to rest within its URDF velocity limit and the trajectories' acceleration
  limit, sampled so that no two neighbouring samples are more than ``MAX_CUP_STEP_M``
  apart along the rail (a rail step moves every point of the arm by exactly that much:
  the density of the swept checks, docs/safety.md).
- :func:`slide_model`: the in-plane collision model of the arm valid along the whole
  slide: the model at the start plane with each moving element's rail interval
  stretched over the slide (the joints about y keep the shadows in x-z fixed), among
  obstacle sections over the slab the slide sweeps. A clearance of it is a lower bound
  of the 3-D clearance at every rail position of the slide.
- :func:`carriage_gaps`: where along this arm's rail its carriage comes within a
  clearance of another arm's carriage on the same rail, from the URDF's collision
  shapes by coal (no dimension typed in). Carriages never pass each other: a slide
  that would cross such an interval is refused as much as one that ends inside it.
- :func:`refusal`: the one line a refused slide says (the arm, the rail positions,
  what it would meet and where).

The 3-D check of a slide is the coal :class:`~app.motion.certify.Certifier` on its
samples, like every other motion.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from app.errors import RailError, RobotError
from app.motion.arm import arm_of
from app.motion.certify import GJK_TOL_M, Certificate
from app.motion.collision import MAX_CUP_STEP_M, CollisionModel, carry_slab, collision_model
from app.motion.distance import primitive_shape, signed_distance
from app.motion.kinematics import Arm
from app.motion.robot import RobotModel
from app.scene.payload import Payload
from app.scene.shapes import Footprint

SEARCH_STEPS = 200
"""Bisection and golden-section steps of the carriage intervals: far below a nanometre
over any rail of a few metres."""


def plane_of_rail(arm: Arm, rail_m: float) -> float:
    """World y of the arm's working plane at rail joint value ``rail_m`` (the inverse
    of :func:`app.motion.kinematics.rail_for_plane`)."""
    return arm.plane_y_offset_m + arm.rail_sign * float(rail_m)


def swept_slab(
    arm: Arm, rail_from_m: float, rail_to_m: float, payload: Payload | None = None
) -> tuple[float, float]:
    """(ymin, ymax) of world y the arm (and the part it holds) sweeps along the slide."""
    a = carry_slab(arm, plane_of_rail(arm, rail_from_m), payload)
    b = carry_slab(arm, plane_of_rail(arm, rail_to_m), payload)
    return min(a[0], b[0]), max(a[1], b[1])


def slide_model(
    arm: Arm,
    rail_from_m: float,
    rail_to_m: float,
    footprints: Sequence[Footprint] = (),
    obstacle_names: Sequence[str] = (),
    payload: Payload | None = None,
) -> CollisionModel:
    """The in-plane model of the arm valid along the whole slide (see the module doc).

    ``footprints``: the obstacles' sections over :func:`swept_slab`. The model is the
    one at the start plane with every moving element's y interval stretched by the
    slide: the pair distances (shadow distance combined with the gap of the y
    intervals) are then lower bounds for every rail position in between, against the
    obstacles and against the static robot (the rail beam, the other arm and its
    carriage) alike."""
    plane = plane_of_rail(arm, rail_from_m)
    model = collision_model(arm, plane, footprints, obstacle_names, payload)
    dy = plane_of_rail(arm, rail_to_m) - plane
    moving = model.frame >= 0
    return dataclasses.replace(
        model,
        y_lo=np.where(moving, model.y_lo + min(dy, 0.0), model.y_lo),
        y_hi=np.where(moving, model.y_hi + max(dy, 0.0), model.y_hi),
    )


# ------------------------------------------------------------------------ the timing


@dataclass(frozen=True)
class RailProfile:
    """A rest-to-rest trapezoid of the rail joint (a triangle when the slide is too
    short to reach the velocity limit)."""

    rail_from_m: float
    rail_to_m: float
    peak_velocity_mps: float
    """The cruise speed (the URDF's velocity limit, or less on a short slide)."""
    acceleration_mps2: float
    """The acceleration and deceleration used (the trajectories' limit)."""
    duration_s: float

    @property
    def ramp_s(self) -> float:
        """How long the speed-up (and the slow-down) takes."""
        return self.peak_velocity_mps / self.acceleration_mps2 if self.peak_velocity_mps else 0.0

    def at(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rail position m, velocity m/s, acceleration m/s^2) at times t_s (n,),
        exactly. A ramp's acceleration holds from its first instant (t = 0 speeds up)
        to before its last; at the end, t = duration, the rail is at rest."""
        t = np.clip(np.asarray(t_s, dtype=float), 0.0, self.duration_s)
        a, v, tr, T = self.acceleration_mps2, self.peak_velocity_mps, self.ramp_s, self.duration_s
        dist = abs(self.rail_to_m - self.rail_from_m)
        up, down, end = t < tr, t >= T - tr, t >= T
        s = np.where(up, 0.5 * a * t * t, v * (t - 0.5 * tr))
        s = np.where(down, dist - 0.5 * a * (T - t) ** 2, s)
        sd = np.where(up, a * t, np.where(down, a * (T - t), v))
        sdd = np.where(up, a, np.where(down, -a, 0.0))
        s, sd, sdd = np.where(end, dist, s), np.where(end, 0.0, sd), np.where(end, 0.0, sdd)
        sign = 1.0 if self.rail_to_m >= self.rail_from_m else -1.0
        return self.rail_from_m + sign * s, sign * sd, sign * sdd


def rail_profile(
    rail_from_m: float, rail_to_m: float, velocity_mps: float, acceleration_mps2: float
) -> RailProfile:
    """The time-optimal rest-to-rest profile of one joint within |v| <= velocity_mps
    and |a| <= acceleration_mps2: full acceleration, cruise at the limit, full braking."""
    if not (velocity_mps > 0 and acceleration_mps2 > 0):
        raise ValueError("velocity and acceleration limits must be positive")
    dist = abs(float(rail_to_m) - float(rail_from_m))
    v = min(float(velocity_mps), math.sqrt(dist * acceleration_mps2))
    a = float(acceleration_mps2)
    duration = 0.0 if dist == 0 else (v / a + dist / v)
    return RailProfile(float(rail_from_m), float(rail_to_m), v, a, duration)


def slide_motion(
    arm: Arm,
    q_from: np.ndarray,
    rail_to_m: float,
    max_acceleration: float,
    dt_s: float = 0.02,
) -> tuple[RailProfile, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(profile, times (n,), positions, velocities, accelerations (n, 4)) of the slide
    from ``q_from`` (4,) to rail ``rail_to_m`` with the other three joints held.

    Samples are ``dt_s`` apart, or closer where the cruise speed would carry the rail
    more than ``MAX_CUP_STEP_M`` in ``dt_s`` (the rail moves every point of the arm by
    its own travel), and at the end."""
    q_from = np.asarray(q_from, dtype=float).reshape(4)
    prof = rail_profile(q_from[0], rail_to_m, arm.velocity[0], max_acceleration)
    if prof.duration_s == 0.0:
        z = np.zeros((1, 4))
        return prof, np.zeros(1), q_from[None].copy(), z, z.copy()
    # rounding may carry a step a hair past the bound: stay a part in 1e9 below it
    dt = min(float(dt_s), MAX_CUP_STEP_M / prof.peak_velocity_mps * (1.0 - 1e-9))
    n = math.floor(prof.duration_s / dt * (1.0 + 1e-12))
    t = np.arange(n + 1) * dt
    if prof.duration_s - t[-1] > 1e-10 * dt or n == 0:
        t = np.append(t, prof.duration_s)
    else:  # the end falls on the grid up to rounding: a step longer by < 1e-10 of it
        t[-1] = prof.duration_s
    s, sd, sdd = prof.at(t)
    q = np.repeat(q_from[None], len(t), axis=0)
    qd = np.zeros_like(q)
    qdd = np.zeros_like(q)
    q[:, 0], qd[:, 0], qdd[:, 0] = s, sd, sdd
    q[-1, 0] = float(rail_to_m)
    return prof, t, q, qd, qdd


# -------------------------------------------------------------------- the carriages


@dataclass(frozen=True)
class CarriageGap:
    """Where this arm's carriage comes too close to another arm's on the shared rail."""

    carriage: str
    """This arm's carriage (the rail joint's child link)."""
    other: str
    """The other arm's carriage."""
    other_rail_joint: str
    other_rail_m: float
    """Where the other carriage is (its arm's held pose)."""
    clearance_m: float
    """The clearance the carriages keep."""
    lo_m: float
    """This arm's rail values strictly between lo_m and hi_m bring the carriages closer
    than ``clearance_m`` (the hull of the per-shape-pair intervals: never smaller)."""
    hi_m: float

    def meets(self, rail_a_m: float, rail_b_m: float) -> bool:
        """Whether a slide over the rail interval [a, b] (either order) enters it."""
        lo, hi = min(rail_a_m, rail_b_m), max(rail_a_m, rail_b_m)
        return hi > self.lo_m and lo < self.hi_m


def _other_arms(arm: Arm) -> list[Arm]:
    """The other planning groups of the robot that are arms on a rail (held where
    ``arm.parked_q`` says)."""
    out = []
    for name in arm.model.groups:
        if name == arm.group:
            continue
        try:
            other = arm_of(arm.model, name)
        except RobotError:
            continue  # a group that is not an arm on the rail has no carriage
        if other.joint_names[0] in arm.parked_q:
            out.append(other)
    return out


def carriage_gaps(arm: Arm, clearance_m: float) -> tuple[CarriageGap, ...]:
    """For every other arm's carriage: the interval of this arm's rail values at which
    the two carriages' collision shapes would come closer than ``clearance_m`` (0:
    touch), with the other carriage where ``arm.parked_q`` holds it."""
    out = []
    for other in _other_arms(arm):
        a, b = arm.link_names[0], other.link_names[0]
        shift = _shift_interval(arm.model, a, b, float(clearance_m))
        if shift is None:
            continue
        # Carriage b's world y shift relative to a's: t = s_b r_b - s_a r_a (both rails
        # run along world y, arm_of checked); a's rail values for t in (lo, hi):
        r_b = float(arm.parked_q[other.joint_names[0]])
        ends = sorted(float((other.rail_sign * r_b - t) / arm.rail_sign) for t in shift)
        out.append(CarriageGap(a, b, other.joint_names[0], r_b, float(clearance_m), *ends))
    return tuple(out)


@functools.lru_cache(maxsize=32)
def _shift_interval(
    model: RobotModel, link_a: str, link_b: str, clearance_m: float
) -> tuple[float, float] | None:
    """The open interval of world-y shifts t of link b (from both rails at 0) at which
    some collision shape of b comes closer than ``clearance_m`` to one of a (or
    touches, at 0), or None. For one pair of convex shapes the shifts within a distance
    of each other are an interval (the line meets a dilated convex set): each pair's
    is found by golden-section search for its closest shift, then bisection outwards."""
    poses = model.link_poses()
    lo_all, hi_all = math.inf, -math.inf
    ey = np.array([0.0, 1.0, 0.0])
    for pa in model.collision.get(link_a, ()):
        for pb in model.collision.get(link_b, ()):
            ga, gb = primitive_shape(pa), primitive_shape(pb)
            Ta = poses[link_a] @ pa.T_link_shape
            Tb0 = poses[link_b] @ pb.T_link_shape

            def d(t: float, ga=ga, gb=gb, Ta=Ta, Tb0=Tb0) -> float:
                Tb = Tb0.copy()
                Tb[:3, 3] += t * ey
                return signed_distance(ga, Ta, gb, Tb)

            ya, yb = _y_extent(pa.kind, pa.size, Ta), _y_extent(pb.kind, pb.size, Tb0)
            # beyond these shifts the y gap alone keeps them the clearance apart
            lo, hi = ya[0] - yb[1] - clearance_m - 1e-6, ya[1] - yb[0] + clearance_m + 1e-6
            best = _closest_shift(d, lo, hi)
            if not _too_close(d(best), clearance_m):
                continue
            lo_all = min(lo_all, _edge(d, lo, best, clearance_m))
            hi_all = max(hi_all, _edge(d, hi, best, clearance_m))
    return None if lo_all > hi_all else (lo_all, hi_all)


def _too_close(d: float, clearance_m: float) -> bool:
    """The certificate's rule (``Certificate.ok``) for one distance."""
    return d <= 0.0 or (clearance_m > 0 and d < clearance_m - GJK_TOL_M)


def _closest_shift(d: Callable[[float], float], lo: float, hi: float) -> float:
    """A shift in [lo, hi] where max(d, 0) is smallest (it is convex in the shift)."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    for _ in range(SEARCH_STEPS):
        if b - a < 1e-12:
            break
        m1, m2 = b - g * (b - a), a + g * (b - a)
        if max(d(m1), 0.0) <= max(d(m2), 0.0):
            b = m2
        else:
            a = m1
    return 0.5 * (a + b)


def _edge(d: Callable[[float], float], outside: float, inside: float, clearance_m: float) -> float:
    """The boundary between a shift ``outside`` (far enough) and one ``inside`` (too
    close), by bisection; the returned shift is on the outside (the interval is open)."""
    a, b = outside, inside
    for _ in range(SEARCH_STEPS):
        if abs(b - a) < 1e-12:
            break
        m = 0.5 * (a + b)
        if _too_close(d(m), clearance_m):
            b = m
        else:
            a = m
    return a


def _y_extent(kind: str, size: tuple[float, ...], T: np.ndarray) -> tuple[float, float]:
    """World y range of a primitive at pose T."""
    if kind == "sphere":
        r = size[0]
        return T[1, 3] - r, T[1, 3] + r
    if kind == "cylinder":
        r, length = size
        axis = T[:3, 2]
        half = abs(axis[1]) * length / 2 + r * math.sqrt(max(0.0, 1.0 - axis[1] ** 2))
        return T[1, 3] - half, T[1, 3] + half
    half = float(np.abs(T[1, :3]) @ (np.asarray(size) / 2))
    return T[1, 3] - half, T[1, 3] + half


def carriage_clash(
    arm: Arm, rail_from_m: float, rail_to_m: float, clearance_m: float
) -> CarriageGap | None:
    """The first other carriage a slide over [rail_from_m, rail_to_m] would come closer
    than ``clearance_m`` to (it would pass or touch it), or None."""
    for gap in carriage_gaps(arm, clearance_m):
        if gap.meets(rail_from_m, rail_to_m):
            return gap
    return None


# --------------------------------------------------------------------- the refusals


def move_words(arm: Arm, rail_from_m: float, rail_to_m: float) -> str:
    """'rail move of weld_arm from 0.80 to 0.00 m' (how every refusal starts)."""
    return f"rail move of {arm.group} from {rail_from_m:.2f} to {rail_to_m:.2f} m"


def limit_refusal(arm: Arm, rail_from_m: float, rail_to_m: float) -> RailError | None:
    """A refusal when the target is outside the rail joint's limits, else None."""
    lo, hi = float(arm.lower[0]), float(arm.upper[0])
    if lo <= rail_to_m <= hi:
        return None
    return RailError(
        arm.group,
        f"{move_words(arm, rail_from_m, rail_to_m)}: {arm.joint_names[0]} must stay within "
        f"[{lo:.2f}, {hi:.2f}] m",
        rail_to_m,
    )


def carriage_refusal(arm: Arm, rail_from_m: float, rail_to_m: float, gap: CarriageGap) -> RailError:
    """'... carry_carriage would come within 5 mm of weld_carriage at rail 0.40 m; the
    carriages keep 5 mm apart: carry_rail outside (0.395, 0.605) m while weld_rail is
    0.50 m' (or 'would pass weld_carriage'). Where: the first rail value of the slide
    at the interval."""
    lo, hi = min(rail_from_m, rail_to_m), max(rail_from_m, rail_to_m)
    where = min(max(gap.lo_m if rail_to_m >= rail_from_m else gap.hi_m, lo), hi)
    passes = lo <= gap.lo_m and hi >= gap.hi_m
    keep = f"{gap.clearance_m * 1000:g} mm"
    how = f"pass {gap.other}" if passes else f"come within {keep} of {gap.other}"
    what = f"{gap.carriage} would {how} at rail {where:.2f} m"
    return RailError(
        arm.group,
        f"{move_words(arm, rail_from_m, rail_to_m)}: {what}; the carriages keep {keep} apart: "
        f"{arm.joint_names[0]} outside ({gap.lo_m:.3f}, {gap.hi_m:.3f}) m while "
        f"{gap.other_rail_joint} is {gap.other_rail_m:.2f} m",
        where,
    )


def refusal(arm: Arm, profile: RailProfile, cert: Certificate, margin_m: float) -> RailError:
    """The line a slide refused by its 3-D check says: the closest pair, how close, at
    which rail position, e.g. ``rail move of weld_arm from 0.80 to 0.00 m:
    weld_forearm would be 3 mm inside 'back side' at rail 0.31 m``."""
    a, b = cert.pair
    d = cert.min_clearance_m
    rail = float(profile.at(np.array([cert.at_time_s]))[0][0])
    if d < 0:
        how = f"would be {-d * 1000:.{0 if d <= -0.01 else 1}f} mm inside {b}"
    elif d == 0:
        how = f"would touch {b}"
    else:
        how = f"would come within {d * 1000:.1f} mm of {b} (the margin is {margin_m * 1000:g} mm)"
    bad = ~(cert.clearance_m >= margin_m - GJK_TOL_M) | (cert.clearance_m <= 0)
    first = ""
    if bad.any():
        r0 = float(profile.at(np.array([cert.time_s[int(np.argmax(bad))]]))[0][0])
        if abs(r0 - rail) >= 0.005:
            first = f" (closer than the margin from rail {r0:.2f} m)"
    move = move_words(arm, profile.rail_from_m, profile.rail_to_m)
    return RailError(arm.group, f"{move}: {a} {how} at rail {rail:.2f} m{first}", rail)
