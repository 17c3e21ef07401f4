"""Rail moves between planes: the transfer pose, the slide, and the move as a whole.

An arm changes plane in two motions (the caller then plans in the new plane from where
the slide ends, the same tool position):

1. the **approach**, in the current plane, to a *transfer pose*: a tool position held
   at the arm's tool angle from which the slide is clear;
2. the **slide**, the whole robot moved along the arm's rail joint with its other
   joints held (:mod:`app.motion.slide`), certified in 3-D.

Entry points, lowest first:

- :func:`transfer_poses` ``(arm, scene, rail_from_m, rail_to_m)``: the candidate
  transfer poses, best first. A cell of the current plane's grid qualifies when the
  arm, held there on one elbow branch, keeps ``search.arm_margin`` from every obstacle
  section the slide passes (the obstacles' sections over the slab it sweeps) and from
  the static robot all along the slide: the feasibility map of
  :func:`app.motion.slide.slide_model`. Best is nearest the tool position of the
  arm's SRDF ``park`` pose (folded), then elbow up, then cell order: deterministic.
- :func:`slide` ``(arm, scene, q_from, rail_to_m)``: the timed slide from ``q_from``;
  refused (:class:`~app.errors.RailError`, one line naming the arm, the rail position
  and what it would meet) outside the rail joint's limits, when the carriages would
  pass or come within the margin, or when the coal certificate fails.
- :func:`check_rail_move` ``(arm, rail_from_m, rail_to_m, margin_m)``: those
  refusals alone (limits, carriages), for a rail position too (from == to).
- :func:`plan_rail_move` ``(planner, scene, arm, q_start, rail_to_m)``: the approach
  (planned like any goal: the paper's cost, A*, TOPP-RA, the certificate; by default
  ``planner.plan``, which plans for ``planner.robot``) and the slide, trying the
  transfer candidates in order until one gives both.

``scene`` is the scene the arm is in before the move (its grid, obstacles, margin,
acceleration limit and held part; its ``plane.rail`` is replaced by the arm's rail
position). Every function takes the arm as a :class:`~app.motion.kinematics.Arm`
(``arm_of(model, group)``, ``dataclasses.replace(arm, parked_q=...)`` for where the other
arm is), so either arm is served.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from app.errors import IkError, NarrowspaceError, RailError, SceneError
from app.planning.result import Plan
from app.scene import Endpoint, Scene
from app.scene.payload import held_part
from app.scene.shapes import rasterize

if TYPE_CHECKING:
    from app.motion.certify import Certificate
    from app.motion.collision import FeasibilityMap
    from app.motion.kinematics import Arm
    from app.motion.slide import RailProfile
    from app.motion.trajectory import Trajectory
    from app.planning.planner import Planner

TRANSFER_TRIES = 4
"""How many transfer cells :func:`plan_rail_move` tries before it refuses."""
JOINT_TOL = 1e-6
"""The approach must start at the arm's configuration to this (m, rad)."""


@dataclass(frozen=True)
class TransferPose:
    """A pose in the current plane from which a slide is clear (in the plane model)."""

    cell: tuple[int, int]
    """The grid cell whose centre the tool is at."""
    xz_m: tuple[float, float]
    """The tool position (x, z), metres: the cell's centre."""
    branch: str
    """The elbow branch ("up" / "down")."""
    q: np.ndarray
    """(4,) the arm's joints there, at the start rail position."""
    clearance_bound_m: float
    """The in-plane model's lower bound of the whole robot's clearance all along the
    slide from here (at least the margin); the slide's 3-D check is what certifies it."""


@dataclass(frozen=True)
class Slide:
    """The whole robot moved along one arm's rail joint, timed and certified."""

    group: str
    """The arm that slides (its SRDF group)."""
    profile: RailProfile
    """The rail joint's trapezoid (rail_from_m, rail_to_m, speed, duration)."""
    trajectory: Trajectory
    """The arm's samples (the rail moving, the other joints held); its ``sweep`` holds
    the certificate's minimum (pair -1: the in-plane model does not follow the rail)."""
    certificate: Certificate
    """The coal check of the samples (ok)."""


@dataclass(frozen=True)
class RailMove:
    """An arm's move to another plane: the approach in its plane, then the slide."""

    transfer: TransferPose
    approach: Plan
    """The in-plane plan from the arm's pose to the transfer pose (certified)."""
    slide: Slide


def _footprints(arm: Arm, scene: Scene, rail_from_m: float, rail_to_m: float) -> list:
    from app.motion.slide import swept_slab

    slab = swept_slab(arm, rail_from_m, rail_to_m, held_part(scene.payload))
    return [o.shape.footprint(slab) for o in scene.obstacles]


def transfer_poses(
    arm: Arm, scene: Scene, rail_from_m: float, rail_to_m: float
) -> tuple[TransferPose, ...]:
    """Every transfer pose of the plane at ``rail_from_m`` for a slide to ``rail_to_m``,
    best first (see the module doc); empty when no cell qualifies."""
    from app.motion.kinematics import BRANCHES

    fm, occupied = _slide_map(arm, scene, rail_from_m, rail_to_m)
    fold = _fold_xz(arm, rail_from_m)
    centres = scene.grid.centres()
    d = np.linalg.norm(centres - fold, axis=-1)
    out = []
    for b, name in enumerate(BRANCHES):
        ok = np.argwhere(fm.feasible_branch[b] & ~occupied)
        for i, j in ok:
            out.append((float(d[i, j]), b, int(i), int(j), name))
    out.sort()
    return tuple(
        TransferPose(
            (i, j),
            (float(centres[i, j, 0]), float(centres[i, j, 1])),
            name,
            fm.q[b, i, j].copy(),
            float(fm.clearance_bound_m[b, i, j]),
        )
        for _, b, i, j, name in out
    )


def _slide_map(
    arm: Arm, scene: Scene, rail_from_m: float, rail_to_m: float
) -> tuple[FeasibilityMap, np.ndarray]:
    """(feasibility map of the slide model on the scene's grid, obstacle cells)."""
    from app.motion.collision import feasibility_map
    from app.motion.slide import slide_model

    fps = _footprints(arm, scene, rail_from_m, rail_to_m)
    names = [o.name for o in scene.obstacles]
    model = slide_model(arm, rail_from_m, rail_to_m, fps, names, held_part(scene.payload))
    grid = scene.grid
    occupied: np.ndarray = np.zeros(grid.shape, dtype=bool)
    if fps:
        occupied = np.asarray(rasterize(grid, tuple(fps)).any(axis=0), dtype=bool)
    fm = feasibility_map(model, grid.centres(), scene.search.arm_margin_m, occupied)
    return fm, occupied


def _fold_xz(arm: Arm, rail_m: float) -> np.ndarray:
    """(2,) the tool position of the arm's SRDF park pose (folded)."""
    from app.motion.arm import PARK_STATE
    from app.motion.kinematics import cup_xyz

    park = arm.model.group_state(arm.group, PARK_STATE)
    q = np.array([rail_m, *(park.get(n, 0.0) for n in arm.joint_names[1:])])
    return cup_xyz(arm, q)[[0, 2]]


def no_transfer(arm: Arm, scene: Scene, rail_from_m: float, rail_to_m: float) -> RailError:
    """The refusal when no cell qualifies: what keeps the cell nearest the fold."""
    from app.motion.slide import move_words

    fm, occupied = _slide_map(arm, scene, rail_from_m, rail_to_m)
    d = np.linalg.norm(scene.grid.centres() - _fold_xz(arm, rail_from_m), axis=-1)
    free = np.where(occupied, np.inf, d)
    at = np.unravel_index(int(np.argmin(free if np.isfinite(free).any() else d)), d.shape)
    cell = (int(at[0]), int(at[1]))
    if occupied[cell]:
        fps = _footprints(arm, scene, rail_from_m, rail_to_m)
        masks = rasterize(scene.grid, tuple(fps))
        names = [scene.obstacles[r].name for r in np.flatnonzero(masks[:, cell[0], cell[1]])]
        why = "every cell is inside " + ", ".join(repr(n) for n in names)
    else:
        why = f"nearest its fold, cell {cell}: {fm.explain(cell)}"
    return RailError(
        arm.group,
        f"{move_words(arm, rail_from_m, rail_to_m)}: no cell of the plane holds "
        f"{arm.group} {scene.search.arm_margin_m * 1000:g} mm clear of everything the slide "
        f"passes ({why})",
        rail_from_m,
    )


def slide(
    arm: Arm, scene: Scene, q_from: np.ndarray, rail_to_m: float, dt_s: float = 0.02
) -> Slide:
    """The slide from ``q_from`` (4,) to rail ``rail_to_m``, timed (the rail joint's
    URDF velocity limit, ``trajectory.max_acceleration``) and certified in 3-D against
    every obstacle of the scene, the two carriages and the rest of the robot (see the
    module doc). Raises RailError naming the arm, the rail position and what."""
    from app.motion.certify import Certifier
    from app.motion.collision import SweptClearance
    from app.motion.kinematics import cup_xyz
    from app.motion.slide import plane_of_rail, refusal, slide_motion
    from app.motion.trajectory import Trajectory

    q_from = np.asarray(q_from, dtype=float).reshape(4)
    r0, r1 = float(q_from[0]), float(rail_to_m)
    margin = scene.search.arm_margin_m
    check_rail_move(arm, r0, r1, margin)
    prof, t, q, qd, qdd = slide_motion(arm, q_from, r1, scene.trajectory.max_acceleration, dt_s)
    held = held_part(scene.payload)
    names = [o.name for o in scene.obstacles]
    cert = Certifier(
        arm, plane_of_rail(arm, r0), [o.shape for o in scene.obstacles], names, held
    ).certify(q, t, margin)
    if not cert.ok:
        raise refusal(arm, prof, cert, margin)
    # The in-plane model does not follow the rail: the slide's figure is the 3-D one.
    t_worst = cert.time_s[int(np.argmin(cert.clearance_m))]
    at = q_from.copy()
    at[0] = float(prof.at(np.array([t_worst]))[0][0])
    param = float(np.interp(t_worst, t, np.arange(len(t))))
    cup = cup_xyz(arm, q)
    traj = Trajectory(
        joint_names=arm.joint_names,
        times_s=t,
        positions=q,
        velocities=qd,
        accelerations=qdd,
        cup_xyz_m=cup,
        branch=_branch_of(arm, q_from),
        sweep=SweptClearance(cert.min_clearance_m, param, at, -1, cert.samples),
        duration_s=float(t[-1]),
        smoothed=False,
        waypoints_xz_m=cup[:1, [0, 2]].copy(),
    )
    return Slide(arm.group, prof, traj, cert)


def check_rail_move(arm: Arm, r0: float, r1: float, margin_m: float) -> None:
    """The refusals that need no plan (RailError): the target outside the rail joint's
    limits, the carriages passing or coming within ``margin_m`` anywhere over [r0, r1].
    A rail position alone is checked with r0 == r1."""
    from app.motion.slide import carriage_clash, carriage_refusal, limit_refusal

    err = limit_refusal(arm, r0, r1)
    if err is not None:
        raise err
    gap = carriage_clash(arm, r0, r1, margin_m)
    if gap is not None:
        raise carriage_refusal(arm, r0, r1, gap)


def _branch_of(arm: Arm, q: np.ndarray) -> str:
    """The elbow branch whose IK at q's tool position is nearest q (the slide holds it)."""
    from app.motion.kinematics import BRANCHES, cup_xyz, ik
    from app.motion.slide import plane_of_rail

    p = cup_xyz(arm, q)[[0, 2]]
    sol = ik(arm, p, plane_of_rail(arm, float(q[0])))
    gaps = [np.abs(sol.q[b] - q) for b in range(len(BRANCHES))]
    err = [float(g.max()) if np.all(np.isfinite(g)) else np.inf for g in gaps]
    return BRANCHES[int(np.argmin(err))]


def plan_rail_move(
    planner: Planner,
    scene: Scene,
    arm: Arm,
    q_start: np.ndarray,
    rail_to_m: float,
    plan_approach: Callable[[Scene], Plan] | None = None,
) -> RailMove:
    """The arm's move from ``q_start`` (4,) to rail ``rail_to_m``: the approach to the
    first transfer pose it can reach and slide from (of the TRANSFER_TRIES cells best
    placed; the approach's elbow branch there must be one the pose qualifies on), then
    the slide. ``plan_approach`` plans an in-plane scene for ``arm`` (default
    ``planner.plan``: then ``arm`` must be ``planner.robot``'s group). Raises
    RailError (one line: the arm, where, why)."""
    from app.motion.kinematics import cup_xyz
    from app.motion.slide import move_words, plane_of_rail

    q_start = np.asarray(q_start, dtype=float).reshape(4)
    r0, r1 = float(q_start[0]), float(rail_to_m)
    if plan_approach is None:
        if planner.robot.group != arm.group:
            raise ValueError(f"the planner plans {planner.robot.group}, not {arm.group}")
        plan_approach = planner.plan
    check_rail_move(arm, r0, r1, scene.search.arm_margin_m)
    here = replace_plane(scene, plane_of_rail(arm, r0))
    candidates = transfer_poses(arm, here, r0, r1)
    if not candidates:
        raise no_transfer(arm, here, r0, r1)
    cup = cup_xyz(arm, q_start)
    start = Endpoint(xz_m=(float(cup[0]), float(cup[2])))
    last = ""
    by_pose = {(c.cell, c.branch): c for c in candidates}
    cells = list(dict.fromkeys(c.cell for c in candidates))[:TRANSFER_TRIES]
    for cell in cells:
        xz = next(c.xz_m for c in candidates if c.cell == cell)
        sc = dataclasses.replace(here, start=start, goal=Endpoint(xz_m=xz), task=())
        try:
            approach = plan_approach(sc)
            traj = approach.trajectory
            if traj is None:
                raise IkError(f"no arm trajectory: {approach.trajectory_error}")
            if float(np.abs(traj.positions[0] - q_start).max()) > JOINT_TOL:
                raise IkError(f"the approach would start on elbow {traj.branch}, not here")
            cand = by_pose.get((cell, traj.branch))
            if cand is None:  # the planner's branch there is not one the slide is clear on
                raise IkError(f"the approach reaches cell {cell} on elbow {traj.branch}")
            return RailMove(cand, approach, slide(arm, here, traj.positions[-1], r1))
        except (RailError, IkError) as e:
            last = str(e).removeprefix(move_words(arm, r0, r1) + ": ")
        except SceneError as e:
            last = f"{e.key}: {e.reason}"
        except NarrowspaceError as e:
            last = str(e)
    raise RailError(
        arm.group,
        f"{move_words(arm, r0, r1)}: no transfer pose of the {len(cells)} nearest the fold "
        f"could be reached and slid from; the last: {last}",
        r0,
    )


def replace_plane(scene: Scene, plane_y_m: float) -> Scene:
    """The scene with its working plane at ``plane_y_m``."""
    return dataclasses.replace(scene, plane_y_m=float(plane_y_m))
