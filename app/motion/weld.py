"""A weld seam's path: the gun's nozzle end held back from the seam along the gun axis,
moved at the weld speed.

The weld arm holds its gun at the seam's torch angle (``Arm.with_tool_angle``: the
gun's +z turned that far from straight down towards +x, in the arm's plane). The
nozzle's end (the tool frame, ``weld_tip``) is aimed at the seam: it lies ``standoff``
back from the seam point along the gun's +z. Two kinds of seam:

- along the rail (from and to differ in y only): the nozzle stays at one x, z and the
  rail joint alone moves, at the weld speed;
- in an x-z plane (the same y): the nozzle follows the straight line from -> to, with IK
  at every sample (at most :data:`SAMPLE_STEP_M` apart) on one elbow branch.

Around the weld the gun moves straight along its own axis: in by :data:`APPROACH_M` to
the seam's start (the approach) and back out from its end (the retreat), so the pose
the planner reaches first keeps the full margin. Each of the three phases starts and
ends at rest; the tip's speed follows a trapezoid along its path (a ramp of constant
tip acceleration at each end, constant speed between), and every joint's velocity and
acceleration is checked against the limits the trajectories use. Anything the gun
cannot follow is a :class:`SeamError` naming the seam, the sample and why.

Samples are the exported configurations: linear in joint space between them the nozzle
bulges off its chord by at most (L1 dθ1² + L2 dθ2²) / 8 (the links' lengths and turns),
about 0.3 micrometres over the 1 mm steps of the tests' seams.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.errors import SeamError
from app.motion.kinematics import (
    BRANCHES,
    IK_OK,
    IK_OUT_OF_REACH,
    IK_RAIL_LIMIT,
    IK_REASONS,
    Arm,
    ik,
    rail_for_plane,
)
from app.scene.weld import Seam

SAMPLE_STEP_M = 0.001
"""IK samples along the nozzle's path are at most this far apart (metres)."""
APPROACH_M = 0.03
"""How far the gun moves along its axis into the seam's start and out of its end."""
APPROACH_SPEED_MPS = 0.05
"""Nozzle speed of the approach and the retreat (lower where a joint limit needs it)."""
RAMP_M = 0.001
"""The ramps that start and stop each phase are this long at first (constant nozzle
acceleration: at the default weld speed 0.05 m/s^2 for 0.2 s), and twice as long, at
half the acceleration, each time a joint would exceed its acceleration limit."""
MAX_JOINT_JUMP_RAD = math.radians(3.0)
"""A joint turning more than this between two samples <= 1 mm apart is a jump: with the
gun's angle held, 1 mm of nozzle travel turns a joint by ~0.1-0.2 degrees away from the
arm's stretched-out pose; 3 degrees means the line passes through it (the elbow
branches meet) or the IK wrapped a turn."""
SAME_M = 1e-9
"""Two seam coordinates this close count as equal (the kind of a seam)."""
SeamLine = Seam
"""What :func:`weld_path` takes: the scene's seam (the name of its plain-argument stand-in
before ``app.scene.weld`` had one, which the job planner builds)."""
PHASES = ("approach", "weld", "retreat")
"""The phases of a weld motion, in order (``WeldPath.phase`` indexes this)."""


def seam_kind(seam: Seam) -> str:
    """ "rail" (from and to differ in y only) or "plane" (the same y); SeamError for a
    seam that is neither."""
    d = np.subtract(seam.to_xyz_m, seam.from_xyz_m)
    if abs(d[1]) <= SAME_M:
        return "plane"
    if abs(d[0]) <= SAME_M and abs(d[2]) <= SAME_M:
        return "rail"
    raise SeamError(
        f"seam {seam.name!r}: from {_xyz(seam.from_xyz_m)} to {_xyz(seam.to_xyz_m)} m runs "
        "neither along the rail (same x and z) nor in an x-z plane (same y)"
    )


def gun_axis(seam: Seam) -> np.ndarray:
    """(3,) the gun's +z in the world at the seam's torch angle a: (sin a, 0, -cos a)."""
    a = math.radians(seam.torch_angle_deg)
    return np.array([math.sin(a), 0.0, -math.cos(a)])


@dataclass(frozen=True)
class WeldPath:
    """The timed motion of one seam: approach, weld, retreat (n samples)."""

    seam: Seam
    arm: Arm
    """The weld arm with its gun at the seam's torch angle (the other arm parked where
    its ``parked_q`` says)."""
    times_s: np.ndarray
    """(n,) from 0, strictly increasing."""
    positions: np.ndarray
    """(n, 4) joint positions (rail m, shoulder, elbow, wrist rad)."""
    velocities: np.ndarray
    """(n, 4) joint velocities (m/s, rad/s); zero at each phase's ends."""
    accelerations: np.ndarray
    """(n, 4) joint accelerations (m/s^2, rad/s^2)."""
    tip_xyz_m: np.ndarray
    """(n, 3) where the nozzle's end is asked to be (the IK targets)."""
    spans: tuple[tuple[int, int], ...]
    """(first, last) sample of each phase (PHASES); one phase's last is the next one's
    first. The weld's are the nozzle at the seam's start and at its end."""
    branch: str
    """Elbow branch held throughout ("up" or "down")."""

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.arm.joint_names

    @property
    def weld_span(self) -> tuple[int, int]:
        """(first, last) sample of the weld itself."""
        return self.spans[1]

    @property
    def phase(self) -> np.ndarray:
        """(n,) int8 index into PHASES of each sample (the weld's ends are the weld's)."""
        out = np.empty(len(self.tip_xyz_m), dtype=np.int8)
        for ph in (0, 2, 1):
            out[self.spans[ph][0] : self.spans[ph][1] + 1] = ph
        return out

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])

    @property
    def plane_y_m(self) -> tuple[float, float]:
        """World y of the arm's plane at the start and at the end."""
        return float(self.tip_xyz_m[0, 1]), float(self.tip_xyz_m[-1, 1])

    def describe(self, k: int) -> str:
        """ "seam 'x': weld sample 37 of 101, nozzle at (x, y, z) m" for sample k."""
        ph = int(self.phase[k])
        lo, hi = self.spans[ph]
        return (
            f"seam {self.seam.name!r}: {PHASES[ph]} sample {k - lo + 1} of {hi - lo + 1}, "
            f"nozzle at {_xyz(self.tip_xyz_m[k])} m"
        )


def weld_path(
    arm: Arm,
    seam: Seam,
    max_acceleration: float | np.ndarray,
    branch: str | None = None,
    approach_m: float = APPROACH_M,
) -> WeldPath:
    """The approach, weld and retreat of ``seam`` by ``arm`` (the weld arm; its gun is
    turned to the seam's torch angle here), timed within the arm's velocity limits and
    ``max_acceleration`` (a float or (4,) per joint). ``branch``: the elbow branch to
    hold (None: the first of "up", "down" that follows the whole motion).

    Raises SeamError naming the seam, the sample and why: out of reach, a joint limit, a
    joint jump between samples, a joint velocity the weld speed would exceed."""
    if not approach_m > 0:
        raise ValueError(f"approach_m must be > 0, got {approach_m}")
    gun = arm.with_tool_angle(math.radians(seam.torch_angle_deg))
    alim = np.broadcast_to(np.asarray(max_acceleration, dtype=float), (4,)).copy()
    if seam.length_m <= SAME_M:
        raise SeamError(f"seam {seam.name!r}: from and to are the same point")
    if not seam.speed_mps > 0:
        raise SeamError(f"seam {seam.name!r}: the weld speed must be > 0 m/s")
    kind = seam_kind(seam)  # refuses a seam neither along the rail nor in one plane
    axis = gun_axis(seam)
    tip0 = np.asarray(seam.from_xyz_m, dtype=float) - seam.standoff_m * axis
    tip1 = np.asarray(seam.to_xyz_m, dtype=float) - seam.standoff_m * axis
    tips = [
        _line(approach_start(seam, approach_m), tip0),
        _line(tip0, tip1),
        _line(tip1, retreat_end(seam, approach_m)),
    ]
    tip = np.concatenate([tips[0][:-1], tips[1][:-1], tips[2]])
    n0, n1 = len(tips[0]) - 1, len(tips[0]) + len(tips[1]) - 2
    spans = ((0, n0), (n0, n1), (n1, len(tip) - 1))
    assert kind == "rail" or bool(np.all(tip[:, 1] == tip[0, 1]))
    tries = BRANCHES if branch is None else (branch,)
    refused: list[_Refused] = []
    for b in tries:
        try:
            return _follow(gun, seam, tip, spans, b, alim)
        except _Refused as e:
            refused.append(e)
    # the branch that got farthest along says why
    raise SeamError(str(max(refused, key=lambda e: e.sample)))


class _Refused(SeamError):
    """A SeamError at a sample (which branch got farthest)."""

    def __init__(self, path: WeldPath, k: int, why: str) -> None:
        self.sample = k
        super().__init__(f"{path.describe(k)}: {why}")


def _follow(
    arm: Arm,
    seam: Seam,
    tip: np.ndarray,
    spans: tuple[tuple[int, int], ...],
    b: str,
    alim: np.ndarray,
) -> WeldPath:
    """The timed motion through the nozzle positions ``tip`` on elbow branch b."""
    q = _joints(arm, seam, tip, spans, BRANCHES.index(b))
    draft = WeldPath(seam, arm, np.zeros(len(q)), q, q, q, tip, spans, b)
    _jumps(draft)
    t, qd, qdd = _timing(draft, alim)
    return WeldPath(seam, arm, t, q, qd, qdd, tip, spans, b)


def approach_start(seam: Seam, approach_m: float = APPROACH_M) -> np.ndarray:
    """(3,) where the nozzle's end is when the approach starts: the standoff plus
    ``approach_m`` back from the seam's start along the gun (the pose the planner's move
    before the weld ends at, in the plane y of the seam's start)."""
    back = seam.standoff_m + approach_m
    return np.asarray(seam.from_xyz_m, dtype=float) - back * gun_axis(seam)


def retreat_end(seam: Seam, approach_m: float = APPROACH_M) -> np.ndarray:
    """(3,) where the nozzle's end is when the retreat ends (the same back from the
    seam's end): where the planner's move after the weld starts."""
    back = seam.standoff_m + approach_m
    return np.asarray(seam.to_xyz_m, dtype=float) - back * gun_axis(seam)


def _line(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(m, 3) evenly spaced points from a to b, at most SAMPLE_STEP_M apart (both ends)."""
    n = max(1, math.ceil(float(np.linalg.norm(b - a)) / SAMPLE_STEP_M * (1 - 1e-12)))
    return a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)


def _joints(
    arm: Arm, seam: Seam, tip: np.ndarray, spans: tuple[tuple[int, int], ...], b: int
) -> np.ndarray:
    """(n, 4) joints of the nozzle positions ``tip`` (n, 3) on branch b, each in its own
    plane y (the rail joint). Raises _Refused at the first sample without IK."""
    # The revolute joints depend on x, z alone: one IK call at a plane whose rail value
    # is inside its limits (so each sample's code is its revolute joints'), then each
    # sample's own rail value, checked as the IK kernel checks it.
    mid = 0.5 * (arm.lower[0] + arm.upper[0])
    sol = ik(arm, tip[:, [0, 2]], arm.plane_y_offset_m + arm.rail_sign * mid)
    q, reason = sol.q[b].copy(), sol.reason[b].copy()
    q[:, 0] = [rail_for_plane(arm, float(y)) for y in tip[:, 1]]
    off = (q[:, 0] < arm.lower[0] - 1e-12) | (q[:, 0] > arm.upper[0] + 1e-12)
    reason[off & (reason != IK_OUT_OF_REACH)] = IK_RAIL_LIMIT
    bad = np.flatnonzero(reason != IK_OK)
    if len(bad):
        k = int(bad[0])
        code = int(reason[k])
        why = IK_REASONS[code]
        if code >= IK_RAIL_LIMIT:
            j = code - IK_RAIL_LIMIT
            why = (
                f"{arm.joint_names[j]} would be {q[k, j]:.3f}, outside its limits "
                f"[{arm.lower[j]:.3f}, {arm.upper[j]:.3f}]"
            )
        path = WeldPath(seam, arm, q, q, q, q, tip, spans, BRANCHES[b])
        raise _Refused(path, k, f"elbow {BRANCHES[b]}: {why}")
    return q


def _jumps(path: WeldPath) -> None:
    """Refuse a joint that turns more than MAX_JOINT_JUMP_RAD between two samples."""
    dq = np.abs(np.diff(path.positions[:, 1:], axis=0))
    k, j = np.unravel_index(int(np.argmax(dq)), dq.shape)
    if dq[k, j] > MAX_JOINT_JUMP_RAD:
        name = path.arm.joint_names[j + 1]
        raise _Refused(
            path,
            int(k) + 1,
            f"elbow {path.branch}: {name} jumps by {math.degrees(dq[k, j]):.1f} degrees from "
            f"the sample before (more than {math.degrees(MAX_JOINT_JUMP_RAD):g}: the line "
            "passes through the arm's stretched-out pose)",
        )


def _timing(path: WeldPath, alim: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, qd, qdd) of the whole motion, each phase a trapezoid of nozzle speed along its
    path: the weld at the seam's speed (refused naming the joint where a joint would
    exceed its velocity limit), approach and retreat at APPROACH_SPEED_MPS or slower.
    The ramps' acceleration is halved until every joint is within ``alim``."""
    arm, q = path.arm, path.positions
    vlim = np.asarray(arm.velocity, dtype=float)
    n = len(q)
    t, qd, qdd = np.zeros(n), np.zeros((n, 4)), np.zeros((n, 4))
    for ph, (lo, hi) in enumerate(path.spans):
        seg = slice(lo, hi + 1)
        step = np.linalg.norm(np.diff(path.tip_xyz_m[seg], axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(step)])
        if len(s) > 2:
            dq_ds = np.gradient(q[seg], s, axis=0, edge_order=2)
        else:  # one straight step
            dq_ds = np.diff(q[seg], axis=0).repeat(2, axis=0) / s[-1]
        # The fastest rate any stretch of the path needs per metre of nozzle travel.
        rate = np.abs(np.diff(q[seg], axis=0)) / np.diff(s)[:, None]
        need = np.max(np.maximum(rate.max(axis=0), np.abs(dq_ds).max(axis=0)) / vlim)
        if ph == 1:
            v = path.seam.speed_mps
            if v * need > 1.0 + 1e-9:  # rounding: a weld at a joint's very limit is allowed
                _too_fast(path, lo, rate, dq_ds, v, vlim)
        else:
            v = min(APPROACH_SPEED_MPS, 1.0 / need if need > 0 else math.inf)
        d2q = np.gradient(dq_ds, s, axis=0, edge_order=1) if len(s) > 2 else np.zeros_like(dq_ds)
        a = v * v / (2 * RAMP_M)
        for _ in range(60):
            ts, sd, sdd = _trapezoid(s, v, a)
            acc = d2q * sd[:, None] ** 2 + dq_ds * sdd[:, None]
            if np.all(np.abs(acc) <= alim):
                break
            a /= 2
        else:
            k = lo + int(np.argmax(np.abs(acc).max(axis=1)))
            j = int(np.argmax(np.abs(acc).max(axis=0) / alim))
            raise _Refused(
                path,
                k,
                f"elbow {path.branch}: {arm.joint_names[j]} would exceed its acceleration "
                f"limit {alim[j]:g} at {v:g} m/s",
            )
        if ph == 1 and v * v / a > s[-1] * (1 + 1e-9):
            # the two ramps do not fit: the nozzle would never weld at the speed
            j = int(np.argmax(np.abs(dq_ds).max(axis=0) / alim))
            raise _Refused(
                path,
                lo,
                f"elbow {path.branch}: the seam is {s[-1] * 1000:.1f} mm long, too short to "
                f"reach the weld speed {v:g} m/s and stop within the acceleration limits "
                f"({arm.joint_names[j]}: {alim[j]:g}; the ramps need {v * v / a * 1000:.1f} mm)",
            )
        t[seg] = t[lo] + ts
        qd[seg] = dq_ds * sd[:, None]
        qdd[seg] = acc
        qd[lo] = qd[hi] = 0.0
    return t, qd, qdd


def _too_fast(
    path: WeldPath, lo: int, rate: np.ndarray, dq_ds: np.ndarray, v: float, vlim: np.ndarray
) -> None:
    """Refuse the weld speed, naming the joint and the sample where it is exceeded most."""
    r = np.maximum(rate, np.abs(dq_ds[1:])) * v / vlim
    k, j = np.unravel_index(int(np.argmax(r)), r.shape)
    name = path.arm.joint_names[j]
    unit = "m/s" if j == 0 else "rad/s"
    raise _Refused(
        path,
        lo + int(k),
        f"elbow {path.branch}: at the weld speed {v:g} m/s {name} would move at "
        f"{r[k, j] * vlim[j]:.3g} {unit}, over its limit {vlim[j]:g} {unit}",
    )


def _trapezoid(s: np.ndarray, v: float, a: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, speed, acceleration) at arc lengths s (m,) from 0 to L of a rest-to-rest
    motion: acceleration a up to speed v, then v, then deceleration a (a triangle when
    L < v^2 / a). At a ramp's end the acceleration is the ramp's."""
    L = float(s[-1])
    v = min(v, math.sqrt(a * L))
    sr = v * v / (2 * a)  # each ramp's length
    tr = v / a
    T = 2 * tr + (L - 2 * sr) / v
    t = np.where(
        s <= sr,
        np.sqrt(2 * np.maximum(s, 0.0) / a),
        np.where(s >= L - sr, T - np.sqrt(2 * np.maximum(L - s, 0.0) / a), tr + (s - sr) / v),
    )
    speed = np.where(s <= sr, a * t, np.where(s >= L - sr, a * (T - t), v))
    acc = np.where(s <= sr, a, np.where(s >= L - sr, -a, 0.0))
    return t, speed, acc


def _xyz(p: np.ndarray | tuple[float, ...]) -> str:
    return "(" + ", ".join(f"{float(c):.3f}" for c in p) + ")"
