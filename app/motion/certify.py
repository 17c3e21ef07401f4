"""The 3-D certificate: a motion checked with coal (FCL) on the robot's own geometry.

Independently of the in-plane model the planner searches with, every shown or exported
motion is checked in 3-D by coal, the maintained fork of FCL (the collision library
MoveIt uses; coal is what Pinocchio uses), on the URDF's collision primitives as
written (spheres, cylinders, boxes), posed by forward
kinematics of the whole robot (the carry arm moving, the weld arm parked), against the
obstacle solids (``rect`` x ``depth`` boxes, polygon prisms, the meshes themselves) and
against the robot itself (every link pair the SRDF does not disable). The motion is
sampled as densely as the swept checks: linear in joint space between its samples, at
most 5 mm of cup travel and 1 degree of any joint apart.

coal is asked only where it can matter: each primitive is covered by spheres, each
obstacle by its bounding box, and a pair whose sphere bound cannot beat the closest
pair found so far at that sample is not evaluated (a sound bound: it never hides a
closer pair). Every sample's minimum is exact; so is the motion's. Distances of convex
pairs come from GJK run to a 1e-12 tolerance (:mod:`app.motion.distance`, the request
the SRDF generator shares), penetrations from EPA. A mesh obstacle is a surface to coal: a part wholly inside it is found by a
point-in-mesh test of the part's centre.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import coal
import numpy as np

from app.jit import kernel
from app.motion.collision import densify
from app.motion.distance import GJK_TOLERANCE, REQUEST, primitive_shape, transform
from app.motion.kinematics import CarryArm, fk, rail_for_plane
from app.motion.robot import CollisionPrimitive
from app.scene.payload import Payload
from app.scene.shapes import BoxSolid, ConvexSolid, MeshSolid, Shape

CHECKER = f"coal {coal.__version__} (signed distance: GJK to {GJK_TOLERANCE:g} m, EPA)"
"""What the certificate's numbers come from, as exports name it."""
GJK_TOL_M = 1e-9
"""A margin counts as met within this much (GJK converges to 1e-12 m here; 1e-9 m also
absorbs the rounding of a pose). Contact is never rounded away: a negative or zero
distance always fails."""

MESH_NO_DEPTH_M = 1e3
"""A signed distance below minus this is no depth but coal's "unknown" (-DBL_MAX)."""


@dataclass(frozen=True)
class Certificate:
    """What FCL found along a motion."""

    ok: bool
    """True when every sample clears every pair by the margin (see GJK_TOL_M)."""
    min_clearance_m: float
    """Smallest 3-D signed distance over all samples and pairs (0 for a mesh contact,
    whose depth FCL does not give), metres."""
    pair: tuple[str, str]
    """The closest pair: (carry-arm or robot link, link or 'obstacle name')."""
    at_time_s: float
    """When along the motion the minimum occurs."""
    margin_m: float
    samples: int
    """How many configurations were checked."""
    time_s: np.ndarray
    """(n,) time of each checked sample."""
    clearance_m: np.ndarray
    """(n,) the smallest distance at each sample."""
    points_m: np.ndarray
    """(n, 2, 3) the closest points of each sample's closest pair (world)."""
    sample_pair: np.ndarray
    """(n,) int: each sample's closest pair, an index into ``pair_names`` (-1: none)."""
    pair_names: tuple[tuple[str, str], ...]
    """Every checked pair as (link, link or 'obstacle name')."""
    queries: int
    """Narrow-phase distance queries made (for the benchmark)."""

    @property
    def reason(self) -> str:
        """One line: which pair, when, how close (what a refusal says)."""
        a, b = self.pair
        d = self.min_clearance_m
        how = (
            f"overlap by {-d * 1000:.1f} mm" if d < 0 else
            ("touch or overlap" if d == 0 else f"come within {d * 1000:.2f} mm")
        )  # fmt: skip
        need = (
            f" (the margin is {self.margin_m * 1000:g} mm)" if self.margin_m > 0 and d > 0 else ""
        )
        return f"3-D check (coal): {a} and {b} {how} at t = {self.at_time_s:.2f} s{need}"


@dataclass(frozen=True, eq=False)
class _Part:
    """One coal geometry and how to bound it."""

    owner: str
    """Link name, or obstacle name in quotes."""
    name: str
    """The URDF collision element's name (``piece k`` of an obstacle)."""
    link: str | None
    """The link it is fixed to (None for an obstacle)."""
    geom: coal.CollisionGeometry
    mesh: object | None
    """The obstacle's trimesh when it is a mesh (coal sees only its surface)."""
    T_link: np.ndarray
    """(4, 4) pose in its link; for an obstacle (no link), its pose in the world."""
    spheres: np.ndarray
    """(k, 4) covering spheres (x, y, z, r) in the part's own frame (robot parts)."""
    aabb: np.ndarray
    """(2, 3) world bounding box (obstacles and static robot parts)."""
    attached: bool = False
    """The held part: fixed to carry_cup, checked against everything but carry_cup."""
    cup_only: bool | None = None
    """For the obstacle the cup may touch: True for its lowered copy (checked against
    carry_cup only), False for the obstacle itself (checked against all but carry_cup)."""


class Certifier:
    """coal models of one robot at one working plane among one set of obstacles."""

    def __init__(
        self,
        arm: CarryArm,
        plane_y_m: float,
        shapes: Sequence[Shape] = (),
        obstacle_names: Sequence[str] = (),
        payload: Payload | None = None,
        touch: tuple[str, Shape] | None = None,
    ) -> None:
        """``payload``: the held part, attached to carry_cup (its touch link: the pair
        is not checked). ``touch``: (obstacle name, a copy of it lowered by the margin):
        carry_cup is checked against the copy, everything else against the obstacle."""
        self.arm = arm
        self.plane_y_m = float(plane_y_m)
        self._lock = threading.Lock()  # one query at a time (coal's results are reused)
        model = arm.model
        q0 = np.array([rail_for_plane(arm, plane_y_m), 0.0, 0.0, 0.0])
        world = model.link_poses(arm.full_cfg(q0))
        self.moving_links = tuple(n for n in arm.link_names if model.collision.get(n))
        self.tool = arm.link_names[4]
        """The tool (cup) link: a held part hangs from it."""
        parts: list[_Part] = []
        for link, prims in model.collision.items():
            for prim in prims:
                parts.append(_robot_part(link, prim, world[link]))
        if payload is not None:
            parts.append(_payload_part(payload, self.tool, world[self.tool]))
        self.n_robot = len(parts)
        for r, shape in enumerate(shapes):
            name = obstacle_names[r] if r < len(obstacle_names) else f"obstacle {r + 1}"
            own = [replace(p, cup_only=False) for p in _obstacle_parts(name, shape)]
            parts.extend(
                own if touch is not None and name == touch[0] else _obstacle_parts(name, shape)
            )
        if touch is not None:
            parts.extend(replace(p, cup_only=True) for p in _obstacle_parts(*touch))
        self.parts = parts
        self.attached_far_m = _far_from_wrist(arm, payload)
        moving = set(self.moving_links)
        self.moving = [i for i, p in enumerate(parts[: self.n_robot]) if p.link in moving]
        static = [i for i in range(len(parts)) if i not in set(self.moving)]
        # Pairs with a moving part (the static ones are checked once, below).
        self.pairs = [
            (a, b)
            for a in self.moving
            for b in range(len(parts))
            if b != a and (b not in self.moving or b > a) and self._checked(a, b)
        ]
        self.pair_names = tuple((parts[a].owner, parts[b].owner) for a, b in self.pairs)
        # World poses of the parts that do not move with the carry arm (an obstacle's
        # pose is its T_link: obstacles are posed in the world).
        self._static_pose = {
            i: (world[p.link] @ p.T_link if p.link is not None else p.T_link)
            for i, p in enumerate(parts)
        }
        self._static_tf = {  # posed once: only the moving parts change per query
            i: transform(T) for i, T in self._static_pose.items()
        }
        self.static_min = self._static_minimum(static)
        self._prepare_bounds()

    def _checked(self, a: int, b: int) -> bool:
        pa, pb = self.parts[a], self.parts[b]
        if pb.link is None:
            return pb.cup_only is None or (pa.link == self.tool and not pa.attached) == pb.cup_only
        if pa.attached or pb.attached:
            return pa.link != self.tool or pb.link != self.tool  # its touch link, or itself
        return pa.link != pb.link and self.arm.model.collision_checked(pa.link, pb.link)  # type: ignore[arg-type]

    def _static_minimum(self, static: list[int]) -> tuple[float, tuple[str, str], np.ndarray]:
        """The closest pair among parts that do not move with the carry arm."""
        best: tuple[float, tuple[str, str], np.ndarray] = (math.inf, ("", ""), np.zeros((2, 3)))
        for i, a in enumerate(static):
            for b in static[i + 1 :]:
                pa, pb = self.parts[a], self.parts[b]
                if pa.link is None and pb.link is None:
                    continue  # two obstacles
                if not (self._checked(a, b) if pa.link is not None else self._checked(b, a)):
                    continue
                if _aabb_gap(pa.aabb, pb.aabb) >= best[0]:
                    continue
                d, pts = self._distance(a, None, b, None)
                if d < best[0]:
                    best = (d, (pa.owner, pb.owner), pts)
        return best

    def _distance(
        self, a: int, Ta: np.ndarray | None, b: int, Tb: np.ndarray | None
    ) -> tuple[float, np.ndarray]:
        """Signed distance and closest points of parts a and b, the moving ones posed at
        Ta / Tb (None: a static part, posed once)."""
        pa, pb = self.parts[a], self.parts[b]
        tfa = self._static_tf[a] if Ta is None else transform(Ta)
        tfb = self._static_tf[b] if Tb is None else transform(Tb)
        res = coal.DistanceResult()
        d = float(coal.distance(pa.geom, tfa, pb.geom, tfb, REQUEST, res))
        if not d > -MESH_NO_DEPTH_M:
            # coal 3 gives -DBL_MAX for a primitive that cuts a mesh (no EPA on a BVH):
            # contact of unknown depth, reported as 0 (what the Certificate documents)
            d = 0.0
        pts = np.array([res.getNearestPoint1(), res.getNearestPoint2()], dtype=float)
        for mesh_part, other, T in ((pb, a, Ta), (pa, b, Tb)):
            if mesh_part.mesh is not None and d > 0.0:
                # A surface distance: negative when the other part is inside the solid.
                centre = (T if T is not None else self._static_pose[other])[:3, 3]
                # outside the mesh's box it is outside the mesh: the ray test (~0.1 ms,
                # most of a mesh query) only where it can say inside
                lo, hi = mesh_part.aabb.tolist()
                x, y, z = centre.tolist()
                in_box = lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1] and lo[2] <= z <= hi[2]
                if in_box and bool(mesh_part.mesh.contains(centre[None])[0]):  # type: ignore[attr-defined]
                    d = -d
        return d, pts

    def certify(self, q: np.ndarray, times_s: np.ndarray, margin_m: float = 0.0) -> Certificate:
        """Check the motion through carry-arm configurations q (n, 4) at times (n,),
        densified (<= 5 mm of cup travel, <= 1 degree of a joint, linear in joints)."""
        q = np.asarray(q, dtype=float).reshape(-1, 4)
        times_s = np.asarray(times_s, dtype=float).reshape(-1)
        qd, param = densify(self.arm, q, self.attached_far_m)
        td = (
            np.interp(param, np.arange(len(times_s)), times_s)
            if len(times_s) > 1
            else np.zeros(len(qd))
        )
        poses = fk(self.arm, qd)  # link -> (n, 4, 4)
        pose = {  # part -> (n, 4, 4) world pose
            i: poses[str(self.parts[i].link)] @ self.parts[i].T_link for i in self.moving
        }
        lb = self._bounds(pose, len(qd))
        order = np.argsort(lb, axis=1)
        per = np.full(len(qd), math.inf)
        where = np.zeros((len(qd), 2, 3))
        who = np.full(len(qd), -1)
        calls = 0
        with self._lock:
            for s in range(len(qd)):
                best = math.inf
                for k in order[s]:
                    if lb[s, k] >= best:
                        break
                    a, b = self.pairs[k]
                    d, pts = self._distance(a, pose[a][s], b, pose[b][s] if b in pose else None)
                    calls += 1
                    if d < best:
                        best, per[s], where[s], who[s] = d, d, pts, k
        s_min = int(np.argmin(per)) if len(per) else 0
        d_min = float(per[s_min]) if len(per) else math.inf
        pair = ("", "")
        if len(per) and who[s_min] >= 0:
            a, b = self.pairs[int(who[s_min])]
            pair = (self.parts[a].owner, self.parts[b].owner)
        t_min = float(td[s_min]) if len(td) else 0.0
        sd, spair, _ = self.static_min
        if sd < d_min:
            d_min, pair, t_min = sd, spair, 0.0
        ok = d_min > 0.0 and (d_min >= margin_m - GJK_TOL_M if margin_m > 0 else True)
        return Certificate(
            ok=bool(ok), min_clearance_m=d_min, pair=pair, at_time_s=t_min,
            margin_m=float(margin_m), samples=len(qd), time_s=td, clearance_m=per,
            points_m=where, sample_pair=who, pair_names=self.pair_names, queries=calls,
        )  # fmt: skip

    def all_pairs_count(self, q: np.ndarray) -> int:
        """How many narrow-phase queries checking every pair at every sample would be
        (what the sphere bounds save; for the benchmark)."""
        q = np.asarray(q, dtype=float).reshape(-1, 4)
        return len(densify(self.arm, q, self.attached_far_m)[0]) * len(self.pairs)

    def _bounds(self, pose: dict[int, np.ndarray], n: int) -> np.ndarray:
        """(n, P) sound lower bounds of every pair's distance at every sample."""
        T = np.ascontiguousarray(np.stack([pose[i] for i in self.moving], axis=1))
        return _bounds_kernel(T, *self._bound_args)

    def _prepare_bounds(self) -> None:
        """The arrays of :func:`_bounds_kernel`: covering spheres of the moving parts,
        bounding boxes of the others, and which of them each pair compares."""
        index = {i: m for m, i in enumerate(self.moving)}
        sph = [self.parts[i].spheres for i in self.moving]
        counts = np.array([len(x) for x in sph], dtype=np.int64)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        boxes = np.array([p.aabb for p in self.parts], dtype=float)
        pa = np.array([index[a] for a, _ in self.pairs], dtype=np.int64)
        pb = np.array([index.get(b, -1) for _, b in self.pairs], dtype=np.int64)
        box_b = np.array([b for _, b in self.pairs], dtype=np.int64)
        self._bound_args = (np.concatenate(sph), starts, counts, boxes, pa, pb, box_b)


@kernel
def _bounds_kernel(T, sph, starts, counts, boxes, pa, pb, box_b):  # pragma: no cover - compiled
    """lb[s, p]: min over the covering spheres of pair p's parts at sample s of the
    sphere-sphere (both moving) or sphere-box gap, minus the radii."""
    n, M = T.shape[0], T.shape[1]
    c = np.empty((n, sph.shape[0], 3))
    for s in range(n):
        for m in range(M):
            for k in range(starts[m], starts[m] + counts[m]):
                for d in range(3):
                    c[s, k, d] = (
                        T[s, m, d, 0] * sph[k, 0] + T[s, m, d, 1] * sph[k, 1]
                        + T[s, m, d, 2] * sph[k, 2] + T[s, m, d, 3]
                    )  # fmt: skip
    P = pa.shape[0]
    lb = np.empty((n, P))
    for s in range(n):
        for p in range(P):
            a = pa[p]
            best = np.inf
            for i in range(starts[a], starts[a] + counts[a]):
                if pb[p] >= 0:
                    b = pb[p]
                    for j in range(starts[b], starts[b] + counts[b]):
                        dx = c[s, i, 0] - c[s, j, 0]
                        dy = c[s, i, 1] - c[s, j, 1]
                        dz = c[s, i, 2] - c[s, j, 2]
                        v = math.sqrt(dx * dx + dy * dy + dz * dz) - sph[i, 3] - sph[j, 3]
                        best = min(best, v)
                else:
                    g2 = 0.0
                    for d in range(3):
                        lo, hi = boxes[box_b[p], 0, d], boxes[box_b[p], 1, d]
                        g = max(lo - c[s, i, d], c[s, i, d] - hi, 0.0)
                        g2 += g * g
                    best = min(best, math.sqrt(g2) - sph[i, 3])
            lb[s, p] = best
    return lb


def _aabb_gap(a: np.ndarray, b: np.ndarray) -> float:
    gap = np.maximum(np.maximum(a[0] - b[1], b[0] - a[1]), 0.0)
    return float(np.linalg.norm(gap))


def _robot_part(link: str, prim: CollisionPrimitive, T_world_link: np.ndarray) -> _Part:
    geom = primitive_shape(prim)
    if prim.kind == "sphere":
        half = np.full(3, prim.size[0])
        spheres = np.array([[0.0, 0.0, 0.0, prim.size[0]]])
    elif prim.kind == "cylinder":
        r, length = prim.size
        half = np.array([r, r, length / 2])
        n = max(1, math.ceil(length / (2 * r)))
        zs = (np.arange(n) + 0.5) / n * length - length / 2
        rad = math.sqrt(r * r + (length / (2 * n)) ** 2)
        spheres = np.array([[0.0, 0.0, z, rad] for z in zs])
    else:
        half = np.array(prim.size) / 2
        k = int(np.argmax(prim.size))
        n = max(1, math.ceil(prim.size[k] / max(1e-9, 2 * min(prim.size))))
        sub = np.array(prim.size, dtype=float)
        sub[k] /= n
        rad = float(np.linalg.norm(sub) / 2)
        spheres = np.zeros((n, 4))
        spheres[:, k] = (np.arange(n) + 0.5) / n * prim.size[k] - prim.size[k] / 2
        spheres[:, 3] = rad
    T = np.asarray(prim.T_link_shape, dtype=float)
    Tw = T_world_link @ T
    corners = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)]) * half
    world = corners @ Tw[:3, :3].T + Tw[:3, 3]
    aabb = np.stack([world.min(axis=0), world.max(axis=0)])
    return _Part(link, prim.name, link, geom, None, T, spheres, aabb)


def _payload_part(payload: Payload, tool: str, T_world_cup: np.ndarray) -> _Part:
    """The held part as a part of carry_cup: its box, or its mesh's convex hull (the
    solid it spans, never smaller than the mesh)."""
    if payload.box_m is not None:
        prim = CollisionPrimitive(
            tool, payload.name, "box", tuple(payload.box_m), payload.T_cup_part()
        )
        part = _robot_part(tool, prim, T_world_cup)
        return replace(part, owner=payload.name, attached=True, spheres=_box_cover(payload.box_m))
    v = payload.vertices_cup_m()
    centre = (v.min(axis=0) + v.max(axis=0)) / 2
    T = np.eye(4)
    T[:3, 3] = centre
    local = v - centre
    spheres = np.array([[0.0, 0.0, 0.0, float(np.linalg.norm(local, axis=1).max())]])
    world = v @ T_world_cup[:3, :3].T + T_world_cup[:3, 3]
    aabb = np.stack([world.min(axis=0), world.max(axis=0)])
    geom = _convex(local)
    return _Part(payload.name, "mesh", tool, geom, None, T, spheres, aabb, attached=True)


def _box_cover(size: tuple[float, float, float], most: int = 4) -> np.ndarray:
    """(k, 4) spheres covering a box centred at its origin: its sub-boxes' circumspheres,
    split along each axis into up to ``most`` near-cubes (a plate is covered far more
    tightly than by spheres along its longest axis alone)."""
    s = np.asarray(size, dtype=float)
    n = np.minimum(np.ceil(s / s.min()), most).astype(int)
    sub = s / n
    r = float(np.linalg.norm(sub) / 2)
    axes = [(np.arange(k) + 0.5) * d - w / 2 for k, d, w in zip(n, sub, s, strict=True)]
    c = np.array(np.meshgrid(*axes, indexing="ij")).reshape(3, -1).T
    return np.column_stack([c, np.full(len(c), r)])


def _far_from_wrist(arm: CarryArm, payload: Payload | None) -> float:
    """How far the held part's farthest point lies from the wrist axis (0 without one)."""
    if payload is None:
        return 0.0
    T = np.asarray(arm.T_joint_origins[3], dtype=float)
    v = payload.vertices_cup_m() @ T[:3, :3].T + T[:3, 3]
    return float(np.hypot(v[:, 0], v[:, 2]).max())


def _box_part(owner: str, piece: str, solid: BoxSolid) -> _Part:
    lo, hi = np.asarray(solid.lo_m, dtype=float), np.asarray(solid.hi_m, dtype=float)
    T = np.eye(4)
    T[:3, 3] = (lo + hi) / 2
    return _Part(owner, piece, None, coal.Box(*(hi - lo)), None, T, _NO_SPHERES, np.stack([lo, hi]))


def _convex_part(owner: str, piece: str, solid: ConvexSolid) -> _Part:
    verts = np.asarray(solid.vertices_m, dtype=float)
    aabb = np.stack([verts.min(axis=0), verts.max(axis=0)])
    return _Part(owner, piece, None, _convex(verts), None, np.eye(4), _NO_SPHERES, aabb)


def _mesh_part(owner: str, piece: str, solid: MeshSolid) -> _Part:
    import trimesh

    v = np.asarray(solid.vertices_m, dtype=float)
    faces = np.asarray(solid.faces, dtype=np.int64)
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(v), len(faces))
    bvh.addVertices(v)
    bvh.addTriangles(faces)
    bvh.endModel()
    inside = trimesh.Trimesh(vertices=v, faces=faces, process=False)
    box = np.stack([v.min(axis=0), v.max(axis=0)])
    return _Part(owner, piece, None, bvh, inside, np.eye(4), _NO_SPHERES, box)


_NO_SPHERES = np.zeros((0, 4))
"""An obstacle part is bounded by its box only."""
# How each kind of solid becomes a coal geometry (app.scene.shapes says which solids an
# obstacle is made of; a new kind of shape reuses these).
_PART_OF: dict[type, Callable[[str, str, Any], _Part]] = {
    BoxSolid: _box_part,
    ConvexSolid: _convex_part,
    MeshSolid: _mesh_part,
}


def _obstacle_parts(name: str, shape: Shape) -> list[_Part]:
    """The coal parts of an obstacle's solid: ``piece k`` (convex parts), ``mesh``."""
    out = []
    for k, solid in enumerate(shape.solids()):
        piece = "mesh" if isinstance(solid, MeshSolid) else f"piece {k + 1}"
        out.append(_PART_OF[type(solid)](repr(name), piece, solid))
    return out


def _convex(verts: np.ndarray) -> coal.ConvexBase:
    pts = coal.StdVec_Vec3s()
    for p in verts:
        pts.append(np.asarray(p, dtype=float))
    return coal.ConvexBase.convexHull(pts, False, "")
