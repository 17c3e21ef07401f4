"""Whole-robot collision checking in the working plane: the fast in-plane model.

Every collision primitive of the URDF and every convex piece of an obstacle footprint
is an *element*: a convex core in the x-z plane (a point, a segment or a polygon)
dilated by a radius, standing for a solid whose projection onto x-z it is, over an
interval of y along the rail. For two elements

    s = sd(core_a, core_b) - r_a - r_b        (signed distance of the projections)
    g = gap between their y intervals (0 when they overlap)
    d = s if g == 0 else sqrt(max(s, 0)**2 + g**2)

is a lower bound of the 3-D distance of the solids (a point pair's squared distance is
its x-z part plus its y part), so ``d > 0`` proves them apart. It is the exact 3-D
distance for the pairs that matter: two primitives symmetric about the same plane
y = const (every part of the carry arm about its working plane, so the tool against
the forearm is exact), and a primitive against an obstacle prism whose y range covers
the primitive's. The URDF's primitives map as: sphere -> disc; cylinder along a link
in the plane -> its axis rectangle, or, capped by spheres of its radius, the capsule
(segment dilated by the radius); cylinder along y -> disc; box with an edge along y ->
its rectangle. Any other orientation is replaced by the convex hull of its bounding
box's shadow (larger: a lower bound still, not exact).

Checked pairs (:class:`CollisionModel`): every moving carry-arm element against every
obstacle element, against the robot's static parts (rail beam, legs, the parked weld
arm and its carriage on the shared rail) and against the other carry-arm links, all
minus the link pairs the SRDF disables. Negative values are depths of overlap.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba
import numpy as np

from app.errors import RobotError
from app.motion.kinematics import (
    BRANCHES,
    IK_OK,
    IK_REASONS,
    CarryArm,
    _ik_branch_point,
    _ik_cell,
    fk,
    ik_params,
    planar_pose,
    rail_for_plane,
)
from app.motion.robot import CollisionPrimitive
from app.scene.shapes import Footprint

_DEG = math.pi / 180.0
MAX_CUP_STEP_M = 0.005
"""Densification of swept checks: at most this much cup travel between two checks."""
MAX_JOINT_STEP_RAD = 1.0 * _DEG
"""... and at most this much motion of any revolute joint."""
TOUCH_TOL_M = 1e-9
"""Clearances within this of zero are contact (rounding makes exact contact +-1e-16)."""
_AXIS_TOL = 1e-9
"""How close to y (or to the x-z plane) an axis must be to count as exactly there."""

PAIR_OBSTACLE, PAIR_ROBOT, PAIR_SELF = 0, 1, 2
"""Pair kinds: an arm element against an obstacle, against a static part of the robot
(rail beam, base, parked weld arm), against another carry-arm link."""


@dataclass(frozen=True, eq=False)
class CollisionModel:
    """The carry arm and everything it can hit, at one working-plane position.

    Arrays of E elements (moving carry-arm elements first, then static ones) and P
    pairs. Moving elements' cores are in their carry frame's planar coordinates
    (x, z); static ones in the world's.
    """

    arm: CarryArm
    plane_y_m: float
    owner: tuple[str, ...]
    """(E,) link name, or obstacle name, of each element."""
    part: tuple[str, ...]
    """(E,) the URDF collision elements it stands for, joined by "+" (a cylinder and
    its two end spheres make one capsule), or ``piece k`` of an obstacle."""
    frame: np.ndarray
    """(E,) int64: 0 carriage, 1 upper arm, 2 forearm, 3 wrist (the cup moves with it),
    -1 static."""
    start: np.ndarray
    """(E,) int64 first row of the element's core in ``verts``."""
    count: np.ndarray
    """(E,) int64 core vertices: 1 point, 2 segment, >= 3 convex polygon (CCW)."""
    verts: np.ndarray
    """(V, 2) core vertices."""
    radius: np.ndarray
    """(E,) dilation of the core in the plane, metres."""
    y_lo: np.ndarray
    """(E,) world y interval of the solid the element stands for."""
    y_hi: np.ndarray
    centre: np.ndarray
    """(E, 2) centre of a circle around the dilated core (same frame as the core)."""
    reach: np.ndarray
    """(E,) that circle's radius."""
    exact: np.ndarray
    """(E,) bool: the element is exactly its primitive's projection (see module doc)."""
    pairs: np.ndarray
    """(P, 2) int64 element indices (a moving, b any) whose distance is checked."""
    pair_kind: np.ndarray
    """(P,) int64 PAIR_OBSTACLE / PAIR_ROBOT / PAIR_SELF."""
    chain: np.ndarray
    """(16,) planar chain parameters of the arm (see ``_frames``)."""

    @property
    def kernel_args(self) -> tuple:
        """The arrays every compiled kernel here takes, in order."""
        return (
            self.chain, self.frame, self.start, self.count, self.verts, self.radius,
            self.y_lo, self.y_hi, self.centre, self.reach, self.pairs,
        )  # fmt: skip

    def describe(self, pair: int) -> str:
        """ "carry_cup vs 'bottom'" for a pair index."""
        a, b = (int(v) for v in self.pairs[pair])
        other = self.owner[b]
        return (
            f"{self.owner[a]} vs {other!r}"
            if self.pair_kind[pair] == PAIR_OBSTACLE
            else (f"{self.owner[a]} vs {other}")
        )


@dataclass(frozen=True)
class Closest:
    """The closest pair of one configuration."""

    distance_m: float
    """Signed clearance (negative = overlap depth), metres."""
    pair: int
    """Index into CollisionModel.pairs (-1 when there is no pair)."""


# ------------------------------------------------------------------ building the model


@dataclass(frozen=True)
class _Element:
    owner: str
    part: str
    frame: int
    core: np.ndarray
    radius: float
    y_lo: float
    y_hi: float
    exact: bool


def collision_model(
    arm: CarryArm,
    plane_y_m: float,
    footprints: Sequence[Footprint] = (),
    obstacle_names: Sequence[str] = (),
) -> CollisionModel:
    """The model of the carry arm at the plane y = ``plane_y_m`` among obstacles.

    Raises RobotError when two parts of one carry-arm frame that the SRDF does not
    exempt overlap (they would overlap at every configuration).
    """
    moving, static = _robot_elements(arm, plane_y_m)
    for r, fp in enumerate(footprints):
        name = obstacle_names[r] if r < len(obstacle_names) else f"obstacle {r + 1}"
        for k, piece in enumerate(fp.pieces):
            static.append(_Element(name, f"piece {k + 1}", -1, piece, 0.0, *fp.y_range_m, True))
    n_obstacle = sum(len(fp.pieces) for fp in footprints)
    elements = moving + static
    first_obstacle = len(elements) - n_obstacle
    pairs, kinds = [], []
    model = arm.model
    for a, ea in enumerate(moving):
        for b in range(a + 1, len(elements)):
            eb = elements[b]
            if b >= first_obstacle:
                pairs.append((a, b))
                kinds.append(PAIR_OBSTACLE)
            elif ea.owner != eb.owner and model.collision_checked(ea.owner, eb.owner):
                if eb.frame == ea.frame:
                    _check_rigid_pair(arm, ea, eb)
                    continue
                pairs.append((a, b))
                kinds.append(PAIR_ROBOT if eb.frame < 0 else PAIR_SELF)
    return _pack(arm, plane_y_m, elements, pairs, kinds)


def _pack(
    arm: CarryArm,
    plane_y_m: float,
    elements: list[_Element],
    pairs: list[tuple[int, int]],
    kinds: list[int],
) -> CollisionModel:
    counts = np.array([len(e.core) for e in elements], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    verts = np.concatenate([e.core for e in elements]).astype(float).reshape(-1, 2)
    centre = np.array([(e.core.min(axis=0) + e.core.max(axis=0)) / 2 for e in elements])
    reach = np.array(
        [
            np.linalg.norm(e.core - c, axis=1).max() + e.radius
            for e, c in zip(elements, centre, strict=True)
        ]
    )
    return CollisionModel(
        arm=arm,
        plane_y_m=float(plane_y_m),
        owner=tuple(e.owner for e in elements),
        part=tuple(e.part for e in elements),
        frame=np.array([e.frame for e in elements], dtype=np.int64),
        start=starts,
        count=counts,
        verts=np.ascontiguousarray(verts),
        radius=np.array([e.radius for e in elements], dtype=float),
        y_lo=np.array([e.y_lo for e in elements], dtype=float),
        y_hi=np.array([e.y_hi for e in elements], dtype=float),
        centre=np.ascontiguousarray(centre, dtype=float).reshape(-1, 2),
        reach=reach.astype(float),
        exact=np.array([e.exact for e in elements], dtype=bool),
        pairs=np.array(pairs, dtype=np.int64).reshape(-1, 2),
        pair_kind=np.array(kinds, dtype=np.int64),
        chain=_chain_params(arm),
    )


def _robot_elements(arm: CarryArm, plane_y_m: float) -> tuple[list[_Element], list[_Element]]:
    """(moving carry-arm elements, static robot elements) at the plane y."""
    model = arm.model
    q0 = np.array([rail_for_plane(arm, plane_y_m), 0.0, 0.0, 0.0])
    poses = fk(arm, q0)
    # Carry links and the transform from each into the planar frame it moves with.
    frames = {name: (k, np.eye(4)) for k, name in enumerate(arm.link_names[:4])}
    frames[arm.link_names[4]] = (3, np.asarray(arm.T_joint_origins[3], dtype=float))
    moving: list[_Element] = []
    for name, (k, T_frame_link) in frames.items():
        y_frame = float(poses[arm.link_names[k]][1, 3])
        prims = [(p, T_frame_link @ p.T_link_shape) for p in model.collision.get(name, ())]
        moving += _elements_of(name, k, prims, y_frame)
    if not moving:
        raise RobotError(f"{model.urdf_path}: the carry arm links have no collision geometry")
    static: list[_Element] = []
    world = model.link_poses(arm.full_cfg(q0))
    for name, prims_ in model.collision.items():
        if name in frames or not prims_:
            continue
        prims = [(p, world[name] @ p.T_link_shape) for p in prims_]
        static += _elements_of(name, -1, prims, 0.0)
    return moving, static


def _elements_of(
    link: str, frame: int, prims: list[tuple[CollisionPrimitive, np.ndarray]], y_frame: float
) -> list[_Element]:
    """Elements of one link's primitives, with poses T in the element's frame (whose
    y is ``y_frame`` in the world); cylinders capped by spheres become capsules."""
    out: list[_Element] = []
    spheres = {i: T for i, (p, T) in enumerate(prims) if p.kind == "sphere"}
    used: set[int] = set()
    for p, T in prims:
        if p.kind == "cylinder" and abs(T[1, 2]) <= _AXIS_TOL:  # axis in the x-z plane
            r, length = p.size
            ends = [(T @ np.array([0.0, 0.0, s * length / 2, 1.0]))[[0, 2]] for s in (-1, 1)]
            caps = [_cap_sphere(prims, spheres, used, e, r, T[1, 3]) for e in ends]
            if caps[0] is not None and caps[1] is not None and caps[0] != caps[1]:
                used.update((caps[0], caps[1]))
                name = "+".join([p.name, prims[caps[0]][0].name, prims[caps[1]][0].name])
                out.append(_element(link, name, frame, np.array(ends), r, T[1, 3], r, y_frame))
                continue
            d = (ends[1] - ends[0]) / length
            n = np.array([-d[1], d[0]]) * r
            core = np.array([ends[0] - n, ends[1] - n, ends[1] + n, ends[0] + n])
            out.append(_element(link, p.name, frame, _ccw(core), 0.0, T[1, 3], r, y_frame))
        elif p.kind == "cylinder" and abs(abs(T[1, 2]) - 1.0) <= _AXIS_TOL:  # along y
            r, length = p.size
            core = T[[0, 2], 3][None]
            out.append(_element(link, p.name, frame, core, r, T[1, 3], length / 2, y_frame))
        elif p.kind == "box" and (ky := _axis_along_y(T)) is not None:
            c = T[[0, 2], 3]
            u, w = (T[[0, 2], m] * p.size[m] / 2 for m in range(3) if m != ky)
            core = np.array([c - u - w, c + u - w, c + u + w, c - u + w])
            half = p.size[ky] / 2
            out.append(_element(link, p.name, frame, _ccw(core), 0.0, T[1, 3], half, y_frame))
        elif p.kind != "sphere":
            out.append(_hull_element(link, p, T, frame, y_frame))
    for j, T in spheres.items():
        if j not in used:
            r = prims[j][0].size[0]
            core = T[[0, 2], 3][None]
            out.append(_element(link, prims[j][0].name, frame, core, r, T[1, 3], r, y_frame))
    return out


def _cap_sphere(
    prims: list[tuple[CollisionPrimitive, np.ndarray]],
    spheres: dict[int, np.ndarray],
    used: set[int],
    end: np.ndarray,
    r: float,
    y: float,
) -> int | None:
    """An unused sphere of radius r centred on a cylinder's end (same y), or None."""
    for j, T in spheres.items():
        if j in used or abs(prims[j][0].size[0] - r) > 1e-9 or abs(T[1, 3] - y) > 1e-9:
            continue
        if float(np.linalg.norm(T[[0, 2], 3] - end)) <= 1e-9:
            return j
    return None


def _axis_along_y(T: np.ndarray) -> int | None:
    """The local axis of a pose that lies along world y, if one does."""
    for k in range(3):
        if abs(abs(T[1, k]) - 1.0) <= _AXIS_TOL:
            return k
    return None


def _element(
    link: str, part: str, frame: int, core: np.ndarray, radius: float, y_centre: float,
    y_half: float, y_frame: float, exact: bool = True,
) -> _Element:  # fmt: skip
    yc = y_frame + float(y_centre)
    return _Element(
        link,
        part,
        frame,
        np.asarray(core, dtype=float),
        float(radius),
        yc - y_half,
        yc + y_half,
        exact,
    )


def _hull_element(
    link: str, p: CollisionPrimitive, T: np.ndarray, frame: int, y_frame: float
) -> _Element:
    """A primitive in any orientation: the shadow of its bounding box (conservative)."""
    half = {
        "box": np.asarray(p.size) / 2,
        "cylinder": np.array([p.size[0], p.size[0], p.size[1] / 2]),
    }.get(p.kind, np.full(3, p.size[0]))
    corners = np.array([[sx, sy, sz, 1.0] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    world = (T @ (corners * np.append(half, 1.0)).T).T[:, :3]
    import shapely

    hull = shapely.MultiPoint(world[:, [0, 2]]).convex_hull
    core = (
        np.asarray(hull.exterior.coords)[:-1] if hull.geom_type == "Polygon" else world[:2, [0, 2]]
    )
    y_lo, y_hi = float(world[:, 1].min()), float(world[:, 1].max())
    return _Element(link, p.name, frame, _ccw(core), 0.0, y_frame + y_lo, y_frame + y_hi, False)


def _ccw(core: np.ndarray) -> np.ndarray:
    if len(core) < 3:
        return core
    x, z = core[:, 0], core[:, 1]
    area2 = float(np.dot(x, np.roll(z, -1)) - np.dot(np.roll(x, -1), z))
    return core if area2 >= 0 else core[::-1].copy()


def _check_rigid_pair(arm: CarryArm, a: _Element, b: _Element) -> None:
    """Two links moving as one (the wrist and the cup): their distance never changes,
    so an overlap the SRDF does not exempt is a broken robot description."""
    d = _sd_elements(a.core, a.radius, a.y_lo, a.y_hi, b.core, b.radius, b.y_lo, b.y_hi)
    if d <= 0.0:
        raise RobotError(
            f"{arm.urdf_path}: {a.owner} and {b.owner} overlap ({d * 1000:.1f} mm) in every "
            "configuration; disable the pair in the SRDF or fix the geometry"
        )


def _sd_elements(
    ca: np.ndarray, ra: float, la: float, ha: float, cb: np.ndarray, rb: float, lb: float, hb: float
) -> float:
    """The pair distance of two elements (as the kernels compute it) outside them."""
    w = np.concatenate([ca, cb]).astype(float)
    s = _poly_sd(w, 0, len(ca), len(ca), len(cb)) - ra - rb
    gap = max(0.0, la - hb, lb - ha)
    return s if gap == 0.0 else math.sqrt(max(s, 0.0) ** 2 + gap * gap)


def _chain_params(arm: CarryArm) -> np.ndarray:
    """(16,) flat planar-chain parameters for the compiled kernels."""
    cx, cz, cth = planar_pose(arm.T_base_rail0)
    return np.array(
        [
            cx, cz, cth, arm.shoulder_xz_m[0], arm.shoulder_xz_m[1], arm.origin_theta_rad[0],
            arm.origin_xz_m[1][0], arm.origin_xz_m[1][1], arm.origin_theta_rad[1],
            arm.origin_xz_m[2][0], arm.origin_xz_m[2][1], arm.origin_theta_rad[2],
            arm.axis_sign[0], arm.axis_sign[1], arm.axis_sign[2], 0.0,
        ]
    )  # fmt: skip


# ----------------------------------------------------------------- compiled geometry


@numba.njit(cache=True, inline="always")
def _frames(q, chain):
    """Planar frames (x, z, cos, sin) of carriage, upper arm, forearm and wrist for q,
    as 16 scalars (no scratch array: a heap allocation per call would dominate)."""
    c0, s0 = math.cos(chain[2]), math.sin(chain[2])
    x1, z1 = chain[3], chain[4]
    t1 = chain[5] + chain[12] * q[1]
    c1, s1 = math.cos(t1), math.sin(t1)
    x2 = x1 + c1 * chain[6] - s1 * chain[7]
    z2 = z1 + s1 * chain[6] + c1 * chain[7]
    t2 = t1 + chain[8] + chain[13] * q[2]
    c2, s2 = math.cos(t2), math.sin(t2)
    x3 = x2 + c2 * chain[9] - s2 * chain[10]
    z3 = z2 + s2 * chain[9] + c2 * chain[10]
    t3 = t2 + chain[11] + chain[14] * q[3]
    c3, s3 = math.cos(t3), math.sin(t3)
    return (
        chain[0], chain[1], c0, s0, x1, z1, c1, s1, x2, z2, c2, s2, x3, z3, c3, s3
    )  # fmt: skip


@numba.njit(cache=True)
def _place(q, chain, frame, start, count, verts, centre, out_v, out_c):
    """World vertices (out_v) and circle centres (out_c) of every element for q: the
    moving ones through their frame, the static ones copied."""
    fr = _frames(q, chain)
    for e in range(frame.shape[0]):
        f = frame[e]
        if f < 0:
            fx, fz, c, s = 0.0, 0.0, 1.0, 0.0
        else:
            fx, fz, c, s = fr[4 * f], fr[4 * f + 1], fr[4 * f + 2], fr[4 * f + 3]
        for k in range(start[e], start[e] + count[e]):
            x, z = verts[k, 0], verts[k, 1]
            out_v[k, 0] = fx + c * x - s * z
            out_v[k, 1] = fz + s * x + c * z
        x, z = centre[e, 0], centre[e, 1]
        out_c[e, 0] = fx + c * x - s * z
        out_c[e, 1] = fz + s * x + c * z


@numba.njit(cache=True, inline="always")
def _point_seg(px, pz, ax, az, bx, bz):
    dx, dz = bx - ax, bz - az
    dd = dx * dx + dz * dz
    t = 0.0 if dd == 0.0 else min(1.0, max(0.0, ((px - ax) * dx + (pz - az) * dz) / dd))
    ex, ez = ax + t * dx - px, az + t * dz - pz
    return math.sqrt(ex * ex + ez * ez)


@numba.njit(cache=True)
def _overlap(w, sa, na, sb, nb, nx, nz):
    """How far cores a and b must move apart along the axis (nx, nz) to separate their
    projections on it (< 0: they are apart by that much)."""
    lo_a = hi_a = w[sa, 0] * nx + w[sa, 1] * nz
    for k in range(sa + 1, sa + na):
        v = w[k, 0] * nx + w[k, 1] * nz
        lo_a = min(lo_a, v)
        hi_a = max(hi_a, v)
    lo_b = hi_b = w[sb, 0] * nx + w[sb, 1] * nz
    for k in range(sb + 1, sb + nb):
        v = w[k, 0] * nx + w[k, 1] * nz
        lo_b = min(lo_b, v)
        hi_b = max(hi_b, v)
    return min(hi_a - lo_b, hi_b - lo_a)


@numba.njit(cache=True)
def _min_overlap(w, s, n, so, no, best):
    """min(best, overlap on every axis that core (s, n) contributes): its edge normals,
    and a segment's direction too (so two collinear segments can come apart)."""
    if n < 2:
        return best
    ne = 1 if n == 2 else n
    for k in range(ne):
        a = s + k
        b = s + (k + 1) % n
        ex, ez = w[b, 0] - w[a, 0], w[b, 1] - w[a, 1]
        L = math.sqrt(ex * ex + ez * ez)
        if L == 0.0:
            continue
        best = min(best, _overlap(w, s, n, so, no, ez / L, -ex / L))
        if n == 2:
            best = min(best, _overlap(w, s, n, so, no, ex / L, ez / L))
        if best < 0.0:
            return best
    return best


@numba.njit(cache=True)
def _poly_sd(w, sa, na, sb, nb):
    """Signed distance of two convex cores given by their world vertices w[sa:sa+na]
    and w[sb:sb+nb] (CCW; 1 vertex = point, 2 = segment): the Euclidean distance when
    apart (separating axis found), minus the smallest overlap over the axes otherwise."""
    pen = _min_overlap(w, sa, na, sb, nb, np.inf)
    if pen >= 0.0:
        pen = _min_overlap(w, sb, nb, sa, na, pen)
    if 0.0 <= pen < np.inf:
        return -pen
    # Apart (a separating axis), or no axis at all (points, zero-length segments): the
    # closest points of two convex polygons lie on a vertex of one and an edge of the
    # other.
    best = np.inf
    for s1, n1, s2, n2 in ((sa, na, sb, nb), (sb, nb, sa, na)):
        ne = 0 if n2 < 2 else (1 if n2 == 2 else n2)
        for i in range(s1, s1 + n1):
            px, pz = w[i, 0], w[i, 1]
            if n2 == 1:
                dx, dz = px - w[s2, 0], pz - w[s2, 1]
                best = min(best, math.sqrt(dx * dx + dz * dz))
            for k in range(ne):
                a = s2 + k
                b = s2 + (k + 1) % n2
                best = min(best, _point_seg(px, pz, w[a, 0], w[a, 1], w[b, 0], w[b, 1]))
    return best


@numba.njit(cache=True, inline="always")
def _pair_lb(a, b, wc, reach, y_lo, y_hi):
    dx, dz = wc[a, 0] - wc[b, 0], wc[a, 1] - wc[b, 1]
    s = math.sqrt(dx * dx + dz * dz) - reach[a] - reach[b]
    gap = max(0.0, y_lo[a] - y_hi[b], y_lo[b] - y_hi[a])
    return s if gap == 0.0 else math.sqrt(max(s, 0.0) ** 2 + gap * gap)


@numba.njit(cache=True, inline="always")
def _pair_d(a, b, wv, start, count, radius, y_lo, y_hi):
    s = _poly_sd(wv, start[a], count[a], start[b], count[b]) - radius[a] - radius[b]
    gap = max(0.0, y_lo[a] - y_hi[b], y_lo[b] - y_hi[a])
    return s if gap == 0.0 else math.sqrt(max(s, 0.0) ** 2 + gap * gap)


@numba.njit(cache=True)
def _closest(wv, wc, start, count, radius, y_lo, y_hi, reach, pairs, stop_below, dist):
    """(min distance, its pair) over the pairs for placed elements; pairs whose circle
    bound cannot beat the best are skipped. Fills ``dist`` (P,) with each pair's exact
    distance or, if skipped, its lower bound. Returns as soon as the best is below
    ``stop_below``."""
    best = np.inf
    at = -1
    for p in range(pairs.shape[0]):
        a, b = pairs[p, 0], pairs[p, 1]
        lb = _pair_lb(a, b, wc, reach, y_lo, y_hi)
        if lb >= best:
            dist[p] = lb
            continue
        d = _pair_d(a, b, wv, start, count, radius, y_lo, y_hi)
        dist[p] = d
        if d < best:
            best, at = d, p
            if best < stop_below:
                return best, at
    return best, at


@numba.njit(cache=True)
def _one(
    q, chain, frame, start, count, verts, radius, y_lo, y_hi, centre, reach, pairs, stop_below
):
    """(clearance, closest pair) of one configuration (NaN, -1 for a NaN one)."""
    wv = np.empty(verts.shape)
    wc = np.empty(centre.shape)
    dist = np.empty(pairs.shape[0])
    return _one_in(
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
        stop_below,
        wv,
        wc,
        dist,
    )


@numba.njit(cache=True, inline="always")
def _one_in(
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
    stop_below,
    wv,
    wc,
    dist,
):
    if not (q[1] == q[1] and q[2] == q[2] and q[3] == q[3]):
        return np.nan, -1
    _place(q, chain, frame, start, count, verts, centre, wv, wc)
    return _closest(wv, wc, start, count, radius, y_lo, y_hi, reach, pairs, stop_below, dist)


@numba.njit(cache=True)
def _many_chunk(
    q,
    lo,
    hi,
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
    out,
    at,
):
    # One set of scratch arrays per chunk: an allocation per configuration would cost
    # more than the geometry of a far-from-everything configuration.
    wv = np.empty(verts.shape)
    wc = np.empty(centre.shape)
    dist = np.empty(pairs.shape[0])
    for i in range(lo, hi):
        out[i], at[i] = _one_in(
            q[i],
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
            stop_below,
            wv,
            wc,
            dist,
        )


@numba.njit(cache=True)
def _many_serial(
    q, stop_below, chain, frame, start, count, verts, radius, y_lo, y_hi, centre, reach, pairs
):
    out = np.empty(q.shape[0])
    at = np.empty(q.shape[0], dtype=np.int64)
    _many_chunk(
        q,
        0,
        q.shape[0],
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
        out,
        at,
    )
    return out, at


def _many(
    model: CollisionModel, q: np.ndarray, stop_below: float = -np.inf
) -> tuple[np.ndarray, np.ndarray]:
    flat = np.ascontiguousarray(np.asarray(q, dtype=float).reshape(-1, 4))
    return _many_serial(flat, float(stop_below), *model.kernel_args)


# ------------------------------------------------------------------------- queries


def clearance(model: CollisionModel, q: np.ndarray) -> np.ndarray:
    """Whole-arm signed clearance in metres (negative = overlap depth) of q (..., 4):
    the minimum over every checked pair (+inf with no pair, NaN for a NaN q)."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1] != 4:
        raise ValueError(f"q must have shape (..., 4), got {q.shape}")
    c, _ = _many(model, q)
    return c.reshape(q.shape[:-1])


def closest(model: CollisionModel, q: np.ndarray) -> Closest:
    """The closest pair of one configuration q (4,)."""
    c, at = _many(model, np.asarray(q, dtype=float).reshape(1, 4))
    return Closest(float(c[0]), int(at[0]))


def in_collision(model: CollisionModel, q: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
    """(...,) bool: clearance <= margin_m (touching, within 1e-9 m, counts as collision)."""
    return ~(clearance(model, q) > max(margin_m, TOUCH_TOL_M))


def clear_enough(clearance_m: np.ndarray | float, margin_m: float) -> np.ndarray:
    """The one rule of what is clear: clearance >= margin when a margin is asked for,
    else strictly more than touching."""
    c = np.asarray(clearance_m, dtype=float)
    with np.errstate(invalid="ignore"):
        return (c >= margin_m) if margin_m > 0.0 else (c > TOUCH_TOL_M)


def elements_world(model: CollisionModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World core vertices (V, 2) and circle centres (E, 2) of every element for q (4,)."""
    wv = np.empty_like(model.verts)
    wc = np.empty_like(model.centre)
    _place(np.asarray(q, dtype=float), model.chain, model.frame, model.start, model.count,
           model.verts, model.centre, wv, wc)  # fmt: skip
    return wv, wc


# --------------------------------------------------------------------- feasibility map


@dataclass(frozen=True)
class FeasibilityMap:
    """Per-cell IK validity and whole-robot clearance for both elbow branches."""

    branches: tuple[str, ...]
    """("up", "down"): index of the first axis of the per-branch arrays."""
    q: np.ndarray
    """(2, nx, nz, 4) joint solution per branch (NaN where out of reach)."""
    ik_valid: np.ndarray
    """(2, nx, nz) bool: reachable with the cup level and inside all joint limits."""
    ik_reason: np.ndarray
    """(2, nx, nz) int8 IK reason code (see app.motion.kinematics.IK_REASONS)."""
    clearance_bound_m: np.ndarray
    """(2, nx, nz) what decided each cell, in metres: at least the margin, a proven
    lower bound of the whole-robot clearance (the cell is clear); below it, a proven
    upper bound (it is not); NaN where IK is invalid or the cell was skipped. The exact
    clearance of a cell is one :func:`closest` away."""
    feasible_branch: np.ndarray
    """(2, nx, nz) bool: IK valid and clear enough (see :func:`clear_enough`)."""
    feasible: np.ndarray
    """(nx, nz) bool: some branch is feasible."""
    margin_m: float
    """Clearance the map required."""
    model: CollisionModel
    """What was checked (the closest pairs index its pairs)."""

    def explain(self, cell: tuple[int, int]) -> str:
        """Why a cell is (in)feasible, both branches in one line (the one explanation
        the CLI's errors and the browser's notifications show)."""
        i, j = cell
        parts = []
        for b, name in enumerate(self.branches):
            code = int(self.ik_reason[b, i, j])
            if code != IK_OK:
                parts.append(f"elbow {name}: {IK_REASONS[code]}")
                continue
            # Exact here: the map holds a bound above the margin and nothing on skipped cells.
            c = closest(self.model, self.q[b, i, j])
            words = distance_words(self.model, c.pair, c.distance_m, self.margin_m)
            parts.append(f"elbow {name}: {words}")
        return "; ".join(parts)


def distance_words(model: CollisionModel, pair: int, d: float, margin_m: float) -> str:
    """'carry_cup is 2.9 mm from 'bottom' (needs >= 5 mm)', 'carry_forearm overlaps
    'ceiling' by 25.0 mm', ...: which link, what it meets, how far, true for any sign."""
    if pair < 0:
        return "nothing to hit"
    a, b = (int(v) for v in model.pairs[pair])
    other = repr(model.owner[b]) if model.pair_kind[pair] == PAIR_OBSTACLE else model.owner[b]
    if d <= TOUCH_TOL_M:
        how = f"overlaps {other} by {-d * 1000:.1f} mm" if d < -TOUCH_TOL_M else f"touches {other}"
    else:
        how = f"is {d * 1000:.1f} mm from {other}"
    need = f" (needs >= {margin_m * 1000:g} mm)" if margin_m > 0 and d < margin_m else ""
    return f"{model.owner[a]} {how}{need}"


def feasibility_map(
    model: CollisionModel,
    cell_centres_xz: np.ndarray,
    margin_m: float = 0.0,
    skip: np.ndarray | None = None,
) -> FeasibilityMap:
    """IK validity and whole-robot clearance of every cell centre, both branches.

    cell_centres_xz: (nx, nz, 2) cup positions in metres. ``skip`` (nx, nz) bool marks
    cells nobody needs checked (the planner passes its obstacle cells, which it blocks
    anyway): their IK is solved, their clearance is NaN and they are not feasible.

    The map decides each cell, it does not measure it: ``clearance_bound_m`` holds a
    proven lower bound at least the margin (clear) or a proven upper bound below it
    (not clear), from one evaluation of the pairs that can decide or, along a column,
    from the previous evaluation and how far the joints moved since (see
    :func:`_map_columns`). Feasibility is exactly that of the exact clearance; the
    exact value of a cell is one :func:`closest` away (:meth:`FeasibilityMap.explain`).
    """
    cc = np.asarray(cell_centres_xz, dtype=float)
    if cc.ndim != 3 or cc.shape[-1] != 2:
        raise ValueError(f"cell_centres_xz must have shape (nx, nz, 2), got {cc.shape}")
    nx, nz = cc.shape[:2]
    sk = np.zeros((nx, nz), dtype=np.bool_) if skip is None else np.asarray(skip, dtype=np.bool_)
    if sk.shape != (nx, nz):
        raise ValueError(f"skip must have shape {(nx, nz)}, got {sk.shape}")
    arm = model.arm
    cap = float(margin_m) if margin_m > 0.0 else math.nextafter(TOUCH_TOL_M, math.inf)
    q = np.empty((2, nx, nz, 4))
    reason = np.empty((2, nx, nz), dtype=np.int8)
    cl = np.empty((2, nx, nz))
    args = (
        np.ascontiguousarray(cc), sk, cap, MAP_SLACK_M, ik_params(arm, model.plane_y_m),
        arm.lower, arm.upper, _pair_levers(model), *model.kernel_args, q, reason, cl,
    )  # fmt: skip
    _in_column_chunks(nx, nz, lambda lo, hi: _map_columns(lo, hi, *args))
    valid = reason == IK_OK
    feas_b = valid & clear_enough(cl, margin_m)
    return FeasibilityMap(
        branches=BRANCHES,
        q=q,
        ik_valid=valid,
        ik_reason=reason,
        clearance_bound_m=cl,
        feasible_branch=feas_b,
        feasible=np.asarray(feas_b.any(axis=0)),
        margin_m=float(margin_m),
        model=model,
    )


_THREAD_MIN_CELLS = 4_096
"""Maps with fewer cells run in the calling thread (threads cost more than they give)."""


def _in_column_chunks(nx: int, nz: int, run: Callable[[int, int], object]) -> None:
    """run(lo, hi) over column ranges covering 0..nx, on a few threads for big maps (the
    kernel releases the GIL). More chunks than threads even out the work: obstacle
    columns are cheap and columns near the walls are dear."""
    workers = min(os.cpu_count() or 1, 8)
    if nx * nz < _THREAD_MIN_CELLS or workers < 2 or nx < 2:
        run(0, nx)
        return
    chunks = min(nx, 4 * workers)
    bounds = [nx * c // chunks for c in range(chunks + 1)]
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for f in [pool.submit(run, lo, hi) for lo, hi in zip(bounds, bounds[1:], strict=False)]:
            f.result()


def _pair_levers(model: CollisionModel) -> np.ndarray:
    """(P, 3): moving joint k by dq changes pair p's distance by at most
    lever[p, k] * |dq| (shoulder, elbow, wrist).

    Joint k's axis passes through the origin of carry frame k (see ``_frames``); a point
    of frame f >= k is at most the links between them plus its own distance from
    frame f's origin away from it, and a rotation moves it at most that times |dq|.
    Distance is 1-Lipschitz in the motion of either element, and a motion both
    elements share (joints up to the lower element's frame) does not change it.
    """
    ch = model.chain
    link = (0.0, math.hypot(ch[6], ch[7]), math.hypot(ch[9], ch[10]))
    out = np.zeros((len(model.pairs), 3))
    for p, (a, o) in enumerate(model.pairs):
        fa, fo = int(model.frame[a]), int(model.frame[o])
        e, f, lo = (a, fa, fo) if fa >= fo else (o, fo, fa)
        s, n = model.start[e], model.count[e]
        far = float(np.hypot(*model.verts[s : s + n].T).max())
        for k in range(max(lo, 0) + 1, f + 1):  # the joints that move e against the other
            out[p, k - 1] = sum(link[k:f]) + far
    return out


MAP_SLACK_M = 0.02
"""Where the feasibility map evaluates a clear cell it evaluates every pair closer than
the margin plus this, so that the next cells along the column, whose joints moved less
than this allows to matter, need no evaluation at all."""


@numba.njit(cache=True, nogil=True)
def _map_columns(
    i0, i1, cc, skip, cap, slack, ikp, lower, upper, lever, chain, frame, start, count,
    verts, radius, y_lo, y_hi, centre, reach, pairs, q_out, reason_out, cl_out,
):  # fmt: skip
    """Columns i0..i1-1 of :func:`feasibility_map` into q_out, reason_out and cl_out,
    cells visited in a serpentine so that consecutive cells are neighbours.

    A pair's distance at q is within sum_k lever[p, k] |q_k - r_k| of its distance at r
    (:func:`_pair_levers`), either way. So, per elbow branch, with D that sum for the
    largest levers:

    * after a cell r found clear, every pair at least cap + S away (S >= 0), a cell
      with D <= S is clear too, with lower bound cap + S - D, unevaluated;
    * after a cell r found not clear by a pair at distance d < cap (the witness), a
      cell with d + D(witness) < cap is not clear, with upper bound d + D, unevaluated;
    * an evaluation tries the witness first and stops at the first pair closer than
      cap; it skips a pair whose lower bound (from its last exact distance or circle
      bound, less its levers' motion since; or its circle bound here) is at least
      cap + slack, and evaluates the others exactly.
    """
    P = pairs.shape[0]
    ref_d = np.full((2, P), -np.inf)  # no bound yet
    ref_q = np.zeros((2, P, 3))
    wv = np.empty(verts.shape)
    wc = np.empty(centre.shape)
    far = np.zeros(3)
    for p in range(P):
        for k in range(3):
            far[k] = max(far[k], lever[p, k])
    hi = cap + slack
    nz = cc.shape[1]
    # per branch: 1 clear at r with slack s; 0 not clear by pair w at distance dw
    state = np.full(2, -1)
    s = np.zeros(2)
    w = np.zeros(2, dtype=np.int64)
    dw = np.zeros(2)
    r = np.zeros((2, 3))
    for i in range(i0, i1):
        for jj in range(nz):
            j = jj if (i - i0) % 2 == 0 else nz - 1 - jj
            c0, c1 = _ik_cell(
                cc[i, j, 0], cc[i, j, 1], ikp, lower, upper, q_out[0, i, j], q_out[1, i, j]
            )
            reason_out[0, i, j], reason_out[1, i, j] = c0, c1
            cl_out[0, i, j] = cl_out[1, i, j] = np.nan
            if skip[i, j]:
                continue
            for b in range(2):
                if (c0 if b == 0 else c1) != IK_OK:
                    continue
                qc = q_out[b, i, j]
                d1, d2, d3 = abs(qc[1] - r[b, 0]), abs(qc[2] - r[b, 1]), abs(qc[3] - r[b, 2])
                if state[b] == 1:
                    v = s[b] - (far[0] * d1 + far[1] * d2 + far[2] * d3)
                    v -= 1e-12 * (1.0 + abs(v))  # rounding in the bound
                    if v >= 0.0:
                        cl_out[b, i, j] = cap + v
                        continue
                elif state[b] == 0:
                    x = w[b]
                    v = dw[b] + lever[x, 0] * d1 + lever[x, 1] * d2 + lever[x, 2] * d3
                    v += 1e-12 * (1.0 + abs(v))
                    if v < cap:
                        cl_out[b, i, j] = v
                        continue
                _place(qc, chain, frame, start, count, verts, centre, wv, wc)
                hit, low = -1, np.inf
                if state[b] == 0:
                    x = w[b]
                    d = _pair_d(pairs[x, 0], pairs[x, 1], wv, start, count, radius, y_lo, y_hi)
                    ref_d[b, x] = d
                    ref_q[b, x, 0], ref_q[b, x, 1], ref_q[b, x, 2] = qc[1], qc[2], qc[3]
                    if d < cap:
                        hit, low = x, d
                if hit < 0:
                    for p in range(P):
                        bound = ref_d[b, p] - (
                            lever[p, 0] * abs(qc[1] - ref_q[b, p, 0])
                            + lever[p, 1] * abs(qc[2] - ref_q[b, p, 1])
                            + lever[p, 2] * abs(qc[3] - ref_q[b, p, 2])
                        )
                        bound -= 1e-12 * (1.0 + abs(bound))
                        if bound < hi:
                            lb = _pair_lb(pairs[p, 0], pairs[p, 1], wc, reach, y_lo, y_hi)
                            if lb > bound:
                                bound = lb
                            if bound < hi:
                                bound = _pair_d(
                                    pairs[p, 0], pairs[p, 1], wv, start, count, radius, y_lo,
                                    y_hi,
                                )  # fmt: skip
                            ref_d[b, p] = bound
                            ref_q[b, p, 0], ref_q[b, p, 1], ref_q[b, p, 2] = qc[1], qc[2], qc[3]
                        low = min(low, bound)
                        if bound < cap:
                            hit = p
                            break
                r[b, 0], r[b, 1], r[b, 2] = qc[1], qc[2], qc[3]
                cl_out[b, i, j] = low
                if hit >= 0:
                    state[b], w[b], dw[b] = 0, hit, low
                else:
                    state[b], s[b] = 1, low - cap


# ------------------------------------------------------------------------- sweeps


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
def _lever_arms(arm: CarryArm) -> np.ndarray:
    """(3,) for the shoulder, elbow and wrist axes: an upper bound, over every
    configuration, of the distance from that axis of any point of the carry arm's
    collision geometry (tool and cup included), so that joint steps dq move no point of
    it more than sum(lever * |dq|).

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
    lever.setflags(write=False)
    return lever


def densify(arm: CarryArm, q_path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear joint-space densification of a path.

    q_path: (k, 4). Returns (q_dense (n, 4), param (n,)) where param is waypoint index
    plus fraction. Between checks no revolute joint moves more than 1 degree and no
    point of the carry arm's collision geometry (the cup included) moves more than 5 mm
    (joint motion times each joint's lever arm, :func:`_lever_arms`), so a clearance c
    at both ends of a step holds as c - 2.5 mm all along it.
    """
    qp = np.ascontiguousarray(q_path, dtype=float)
    if qp.ndim != 2 or qp.shape[1] != 4 or len(qp) == 0:
        raise ValueError(f"q_path must have shape (k, 4) with k >= 1, got {qp.shape}")
    if len(qp) == 1:
        return qp.copy(), np.zeros(1)
    return _densify_kernel(qp, _lever_arms(arm))


@numba.njit(cache=True)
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


@numba.njit(cache=True)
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
    qd, param = densify(model.arm, q_path)
    qd = np.ascontiguousarray(qd)
    if np.isnan(qd[:, 1:]).any():
        raise ValueError("q_path contains NaN configurations")
    c, i, p = _sweep(qd, -np.inf, float(stop_below), *model.kernel_args)
    return SweptClearance(
        min_clearance_m=float(c), at_param=float(param[i]), q_at=qd[i].copy(), pair=int(p),
        n_checks=len(qd),
    )  # fmt: skip


# ------------------------------------------------------------------ straight cup segments


@numba.njit(cache=True)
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
):
    """Swept clearance of the straight cup segment a -> b on IK branch ``br``.

    Samples the segment itself at <= MAX_CUP_STEP_M of cup travel, refined until no
    revolute joint moves more than MAX_JOINT_STEP_RAD between samples. Without a
    threshold (thr = -inf) returns the minimum over the samples. With one, returns a
    value below ``thr`` as soon as a sample is below it (-inf if a sample has no IK),
    else a value >= thr. A rejected shortcut usually costs a few samples, visited
    coarse to fine (ends, middle, quarters, ...); an accepted one skips every sample
    that provably stays above the threshold (see ``_sweep``).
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
                if not first and k % (2 * stride) == 0:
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
    return float(
        segment_sweep(
            float(a_xz[0]), float(a_xz[1]), float(b_xz[0]), float(b_xz[1]), float(threshold_m),
            BRANCHES.index(branch), ik_params(arm, model.plane_y_m), arm.lower, arm.upper,
            *model.kernel_args,
        )
    )  # fmt: skip


# ----------------------------------------------------------------------------- slab


def carry_slab(arm: CarryArm, plane_y_m: float) -> tuple[float, float]:
    """(ymin, ymax) of the world y the carry arm's collision geometry occupies when its
    working plane is at ``plane_y_m``: the slab an obstacle must meet to matter.

    The revolute joints turn about y, so no motion in the plane changes this range.
    """
    moving, _ = _robot_elements_cached(arm, plane_y_m)
    return min(e.y_lo for e in moving), max(e.y_hi for e in moving)


@functools.lru_cache(maxsize=16)
def _robot_elements_cached(
    arm: CarryArm, plane_y_m: float
) -> tuple[list[_Element], list[_Element]]:
    return _robot_elements(arm, plane_y_m)
