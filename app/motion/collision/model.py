"""The in-plane collision model: its elements, how they are built from the URDF and the
obstacle footprints, and the queries on one or many configurations.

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

import dataclasses
import math
import threading
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from app.errors import RobotError, SceneError
from app.motion.collision.kernels import _many_serial, _place, _poly_sd
from app.motion.kinematics import (
    AXIS_TOL,
    Arm,
    fk,
    planar_pose,
    rail_for_plane,
)
from app.motion.robot import CollisionPrimitive, RobotModel
from app.scene.payload import Payload
from app.scene.shapes import Footprint

_DEG = math.pi / 180.0
MAX_CUP_STEP_M = 0.005
"""Densification of swept checks: at most this much cup travel between two checks."""
MAX_JOINT_STEP_RAD = 1.0 * _DEG
"""... and at most this much motion of any revolute joint."""
TOUCH_TOL_M = 1e-9
"""Clearances within this of zero are contact (rounding makes exact contact +-1e-16)."""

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

    arm: Arm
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
    payload: Payload | None = None
    """The held part, one more element of the wrist frame (owner: its name)."""
    attached_far_m: float = 0.0
    """Farthest point of the held part from the wrist axis (the swept checks' lever)."""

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
    arm: Arm,
    plane_y_m: float,
    footprints: Sequence[Footprint] = (),
    obstacle_names: Sequence[str] = (),
    payload: Payload | None = None,
    touch: tuple[str, Footprint] | None = None,
) -> CollisionModel:
    """The model of the carry arm at the plane y = ``plane_y_m`` among obstacles.

    ``payload``: the held part, checked like a link of the wrist frame against every
    obstacle, the static robot and the other carry links, but not against carry_cup,
    the link it hangs from (its touch link). ``touch``: (obstacle name, footprint of a
    copy of it lowered by the margin): the obstacle the cup alone may touch (the part it
    picks or has just placed); carry_cup is checked against the copy instead, every
    other element against the obstacle itself.

    Raises RobotError when two parts of one carry-arm frame that the SRDF does not
    exempt overlap (they would overlap at every configuration), SceneError when the
    held part overlaps the wrist it hangs under.
    """
    # copies: the obstacles are appended to these lists, the cache's stay the robot's
    moving, static = (list(x) for x in _robot_elements_cached(arm, plane_y_m))
    far = 0.0
    if payload is not None:
        held = _payload_elements(arm, plane_y_m, payload)
        moving = moving + held
        far = max(float(np.hypot(*e.core.T).max()) + e.radius for e in held)
    n_obstacle = 0
    for r, fp in enumerate(footprints):
        name = obstacle_names[r] if r < len(obstacle_names) else f"obstacle {r + 1}"
        for k, piece in enumerate(fp.pieces):
            static.append(_Element(name, f"piece {k + 1}", -1, piece, 0.0, *fp.y_range_m, True))
        n_obstacle += len(fp.pieces)
    if touch is not None:
        for k, piece in enumerate(touch[1].pieces):
            part = f"piece {k + 1} (lowered by the margin: the cup may touch it)"
            static.append(_Element(touch[0], part, -1, piece, 0.0, *touch[1].y_range_m, True))
        n_obstacle += len(touch[1].pieces)
    elements = moving + static
    first_obstacle = len(elements) - n_obstacle
    first_copy = len(elements) - (len(touch[1].pieces) if touch is not None else 0)
    attached = payload.name if payload is not None else None
    cup = arm.link_names[4]  # the tool link the part hangs from
    pairs, kinds = [], []
    model = arm.model
    for a, ea in enumerate(moving):
        for b in range(a + 1, len(elements)):
            eb = elements[b]
            if b >= first_obstacle:
                # the cup meets the lowered copy of the part it may touch, the rest the part
                if (
                    touch is not None
                    and eb.owner == touch[0]
                    and (ea.owner == cup) != (b >= first_copy)
                ):
                    continue
                pairs.append((a, b))
                kinds.append(PAIR_OBSTACLE)
                continue
            if attached in (ea.owner, eb.owner):
                if cup in (ea.owner, eb.owner) or ea.owner == eb.owner:
                    continue  # the part hangs from the cup: its touch link
            elif ea.owner == eb.owner or not model.collision_checked(ea.owner, eb.owner):
                continue
            if eb.frame == ea.frame:
                _check_rigid_pair(arm, ea, eb, attached)
                continue
            pairs.append((a, b))
            kinds.append(PAIR_ROBOT if eb.frame < 0 else PAIR_SELF)
    return dataclasses.replace(
        _pack(arm, plane_y_m, elements, pairs, kinds), payload=payload, attached_far_m=far
    )


def _payload_elements(arm: Arm, plane_y_m: float, payload: Payload) -> list[_Element]:
    """The held part as elements of the wrist frame (the cup's): a box exactly (its
    edges lie along the cup's axes, one along y), a mesh as its shadow's convex hull."""
    q0 = np.array([rail_for_plane(arm, plane_y_m), 0.0, 0.0, 0.0])
    y_frame = float(fk(arm, q0)[arm.link_names[3]][1, 3])
    T_wrist_cup = np.asarray(arm.T_joint_origins[3], dtype=float)
    if payload.box_m is not None:
        prim = CollisionPrimitive(
            payload.name, payload.name, "box", tuple(payload.box_m), payload.T_cup_part()
        )
        return _elements_of(payload.name, 3, [(prim, T_wrist_cup @ prim.T_link_shape)], y_frame)
    import shapely

    v = payload.vertices_cup_m() @ T_wrist_cup[:3, :3].T + T_wrist_cup[:3, 3]
    hull = shapely.MultiPoint(v[:, [0, 2]]).convex_hull
    if hull.geom_type != "Polygon":
        hull = hull.buffer(1e-6)
    core = _ccw(np.asarray(hull.exterior.coords)[:-1])
    y_lo, y_hi = y_frame + float(v[:, 1].min()), y_frame + float(v[:, 1].max())
    return [_Element(payload.name, "mesh", 3, core, 0.0, y_lo, y_hi, False)]


def _pack(
    arm: Arm,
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


def _robot_elements(arm: Arm, plane_y_m: float) -> tuple[list[_Element], list[_Element]]:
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
        if p.kind == "cylinder" and abs(T[1, 2]) <= AXIS_TOL:  # axis in the x-z plane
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
        elif p.kind == "cylinder" and abs(abs(T[1, 2]) - 1.0) <= AXIS_TOL:  # along y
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
        if abs(abs(T[1, k]) - 1.0) <= AXIS_TOL:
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


def _check_rigid_pair(arm: Arm, a: _Element, b: _Element, attached: str | None) -> None:
    """Two links moving as one (the wrist and the cup): their distance never changes,
    so an overlap the SRDF does not exempt is a broken robot description (or, for the
    held part, a part that does not fit under the cup)."""
    d = _sd_elements(a.core, a.radius, a.y_lo, a.y_hi, b.core, b.radius, b.y_lo, b.y_hi)
    if d <= 0.0 and attached in (a.owner, b.owner):
        other = b.owner if a.owner == attached else a.owner
        raise SceneError(
            "payload.offset",
            f"puts the {attached} into {other} ({d * 1000:.1f} mm); it must hang below the cup face",
        )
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


def _chain_params(arm: Arm) -> np.ndarray:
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


# ----------------------------------------------------------------------------- slab


def carry_slab(arm: Arm, plane_y_m: float, payload: Payload | None = None) -> tuple[float, float]:
    """(ymin, ymax) of the world y the carry arm's collision geometry (and the part it
    holds) occupies when its working plane is at ``plane_y_m``: the slab an obstacle
    must meet to matter.

    The revolute joints turn about y, so no motion in the plane changes this range.
    """
    moving, _ = _robot_elements_cached(arm, plane_y_m)
    if payload is not None:
        moving = moving + _payload_elements(arm, plane_y_m, payload)
    return min(e.y_lo for e in moving), max(e.y_hi for e in moving)


_ELEMENTS: OrderedDict[tuple, tuple[list[_Element], list[_Element], RobotModel]] = OrderedDict()
_ELEMENTS_KEPT = 16
_ELEMENTS_LOCK = threading.Lock()


def _robot_elements_cached(arm: Arm, plane_y_m: float) -> tuple[list[_Element], list[_Element]]:
    """:func:`_robot_elements`, cached by what they depend on: the robot description,
    the group, where the other groups are held and the plane; not the tool angle (the
    elements lie in the arm's own frames), so an arm with its tool turned (another
    object) finds them built."""
    key = (id(arm.model), arm.group, tuple(sorted(arm.parked_q.items())), float(plane_y_m))
    with _ELEMENTS_LOCK:
        hit = _ELEMENTS.get(key)
        if hit is not None and hit[2] is arm.model:
            _ELEMENTS.move_to_end(key)
            return hit[0], hit[1]
    made = _robot_elements(arm, plane_y_m)
    with _ELEMENTS_LOCK:
        _ELEMENTS[key] = (*made, arm.model)  # the model kept: its id is not reused
        while len(_ELEMENTS) > _ELEMENTS_KEPT:
            _ELEMENTS.popitem(last=False)
    return made
