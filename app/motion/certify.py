"""The 3-D certificate: a motion checked with coal (FCL) on the robot's own geometry.

Independently of the in-plane model the planner searches with, every shown or exported
motion is checked in 3-D by coal, the maintained fork of FCL (the collision library
MoveIt uses; coal is what Pinocchio uses), on the URDF's collision primitives as
written (spheres, cylinders, boxes), posed by forward
kinematics of the whole robot (the carry arm moving, the weld arm parked), against the
obstacle solids (``rect`` x ``depth`` boxes, polygon prisms, the meshes themselves) and
against the robot itself (every link pair the SRDF does not disable). A tool link may be
allowed near an obstacle (:class:`Allowed`, MoveIt's allowed-collision entries): the cup
checked against a lowered copy of the part it rests on, the weld gun closer than the
margin to the two parts of its seam but never touching them. The motion is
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
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import coal
import numpy as np

from app.jit import kernel
from app.motion.coal_parts import Part as _Part
from app.motion.coal_parts import aabb_gap as _aabb_gap
from app.motion.coal_parts import obstacle_parts as _obstacle_parts
from app.motion.coal_parts import payload_part as _payload_part
from app.motion.coal_parts import robot_part as _robot_part
from app.motion.collision import densify
from app.motion.distance import GJK_TOLERANCE, REQUEST, transform
from app.motion.kinematics import Arm, fk, fk_planar, rail_for_plane
from app.motion.robot import CollisionPrimitive
from app.scene.payload import Payload
from app.scene.shapes import Shape

CHECKER = f"coal {coal.__version__} (signed distance: GJK to {GJK_TOLERANCE:g} m, EPA)"
"""What the certificate's numbers come from, as exports name it."""
GJK_TOL_M = 1e-9
"""A margin counts as met within this much (GJK converges to 1e-12 m here; 1e-9 m also
absorbs the rounding of a pose). Contact is never rounded away: a negative or zero
distance always fails."""

MESH_NO_DEPTH_M = 1e3
"""A signed distance below minus this is no depth but coal's "unknown" (-DBL_MAX)."""


@dataclass(frozen=True)
class Allowed:
    """An obstacle one tool link may come closer to than the margin (MoveIt's
    allowed-collision entry for a touch link or a torch). Every other link keeps the
    margin from the obstacle."""

    link: str
    """The robot link (the tool of a planning group) the entry is for."""
    obstacle: str
    """The obstacle's name."""
    stand_in: Shape | None = None
    """Checked against ``link`` instead of the obstacle, with the margin: the lowered
    copy of the part the cup picks or has just placed (so it may rest on it). None: the
    obstacle itself, which ``link`` may come closer to than the margin but never touch
    (distance > 0), reported apart (``Certificate.near_min_m``): the gun on its seam."""


@dataclass(frozen=True)
class Certificate:
    """What FCL found along a motion."""

    ok: bool
    """True when every sample clears every pair by the margin (see GJK_TOL_M) and no
    allowed-near pair touches."""
    min_clearance_m: float
    """Smallest 3-D signed distance over all samples and the pairs held to the margin
    (0 for a mesh contact, whose depth FCL does not give), metres."""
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
    near_min_m: float = math.inf
    """Smallest distance of an allowed-near pair (:class:`Allowed` without a stand-in),
    which must only stay above 0; inf without such a pair. Not in ``min_clearance_m``."""
    near_pair: tuple[str, str] = ("", "")
    """That pair (tool link, 'obstacle name')."""
    near_at_time_s: float = 0.0
    """When along the motion it occurs."""
    near_clearance_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(n,) the smallest allowed-near distance at each sample (inf without one); empty
    when no pair is allowed near."""
    near_sample_pair: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """(n,) int: each sample's closest allowed-near pair, an index into ``pair_names``
    (-1: none); empty when no pair is allowed near."""
    near_bound_m: float = math.inf
    """A lower bound of the allowed-near distance all along the motion, between the
    samples too: with no margin to spend there, two samples d1 and d2 apart from the
    parts, between which no point of the tool travels farther than D, keep the tool at
    least (d1 + d2 - D) / 2 away. At most ``near_min_m``."""

    @property
    def near_ok(self) -> bool:
        """No allowed-near pair touches, at a sample or between two."""
        return self.near_bound_m > 0.0

    @property
    def reason(self) -> str:
        """One line: which pair, when, how close (what a refusal says)."""
        if not self.near_ok and (self.min_clearance_m >= self.margin_m - GJK_TOL_M):
            a, b = self.near_pair
            d = self.near_min_m
            how = (
                f"overlap by {-d * 1000:.1f} mm" if d < 0 else
                ("touch" if d == 0 else "may touch between two samples")
            )  # fmt: skip
            return (
                f"3-D check (coal): {a} and {b} {how} at t = {self.near_at_time_s:.2f} s "
                "(allowed near, never touching)"
            )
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


class Certifier:
    """coal models of one robot at one working plane among one set of obstacles."""

    def __init__(
        self,
        arm: Arm,
        plane_y_m: float,
        shapes: Sequence[Shape] = (),
        obstacle_names: Sequence[str] = (),
        payload: Payload | None = None,
        allowed: Sequence[Allowed] = (),
    ) -> None:
        """``payload``: the held part, attached to carry_cup (its touch link: the pair
        is not checked). ``allowed``: the obstacles a tool link may come closer to than
        the margin (:class:`Allowed`): against a stand-in, or near but never touching."""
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
        names = [
            obstacle_names[r] if r < len(obstacle_names) else f"obstacle {r + 1}"
            for r in range(len(shapes))
        ]
        for a in allowed:
            if a.obstacle not in names:
                raise ValueError(f"allowed near: no obstacle {a.obstacle!r} among {names}")
            if a.stand_in is None and a.link != self.tool:
                # the bound between samples (_tool_travel) is the tool's
                raise ValueError(f"allowed near: only the tool {self.tool} may be, not {a.link}")
        stand_in = {a.obstacle: a for a in allowed if a.stand_in is not None}
        for name, shape in zip(names, shapes, strict=True):
            entry = stand_in.get(name)
            parts.extend(
                replace(p, not_link=None if entry is None else entry.link)
                for p in _obstacle_parts(name, shape)
            )
        for entry in stand_in.values():
            assert entry.stand_in is not None
            parts.extend(
                replace(p, only_link=entry.link)
                for p in _obstacle_parts(entry.obstacle, entry.stand_in)
            )
        near_of = {(a.link, repr(a.obstacle)) for a in allowed if a.stand_in is None}
        self.parts = parts
        self.attached_far_m = _far_from_wrist(arm, payload)
        self.tool_reach_m = _reach_from_wrist(arm, model.collision.get(self.tool, ()))
        """How far the tool's collision geometry reaches from the wrist axis."""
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
        self.near = np.array(
            [
                not parts[a].attached and (parts[a].link, parts[b].owner) in near_of
                for a, b in self.pairs
            ],
            dtype=bool,
        )
        """(P,) the pair is allowed near (kept above 0, not the margin)."""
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
            tool = pa.link if not pa.attached else None  # a held part is no tool
            if pb.only_link is not None:
                return tool == pb.only_link
            return pb.not_link is None or tool != pb.not_link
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
        near = self.near
        # Without allowed-near pairs the sorted bounds stop at the margin pairs' best
        # (an unset near minimum, inf, must not keep every pair in play).
        has_near = bool(near.any())
        per = np.full(len(qd), math.inf)
        per_near = np.full(len(qd), math.inf)
        where = np.zeros((len(qd), 2, 3))
        who = np.full(len(qd), -1)
        who_near = np.full(len(qd), -1)
        calls = 0
        with self._lock:
            for s in range(len(qd)):
                # the margin pairs and the allowed-near ones have a minimum each
                best = near_best = math.inf
                for k in order[s]:
                    bound = lb[s, k]
                    if bound >= best and (not has_near or bound >= near_best):
                        break
                    if bound >= (near_best if near[k] else best):
                        continue
                    a, b = self.pairs[k]
                    d, pts = self._distance(a, pose[a][s], b, pose[b][s] if b in pose else None)
                    calls += 1
                    if near[k]:
                        if d < near_best:
                            near_best, per_near[s], who_near[s] = d, d, k
                    elif d < best:
                        best, per[s], where[s], who[s] = d, d, pts, k
        d_min, pair, t_min = self._minimum(per, who, td)
        sd, spair, _ = self.static_min
        if sd < d_min:
            d_min, pair, t_min = sd, spair, 0.0
        near_min, near_pair, near_t = self._minimum(per_near, who_near, td)
        near_bound = near_min
        if len(qd) > 1 and bool(near.any()):
            step, bulge = self._tool_travel(qd)
            gap = (per_near[:-1] + per_near[1:] - step) / 2 - bulge
            k = int(np.argmin(gap))
            if gap[k] < near_bound:
                near_bound = float(gap[k])
                if near_min > 0.0:  # where it may touch: the step's closer end
                    near_t = float(td[k + int(per_near[k + 1] < per_near[k])])
        ok = (
            d_min > 0.0
            and (d_min >= margin_m - GJK_TOL_M if margin_m > 0 else True)
            and near_bound > 0.0
        )
        return Certificate(
            ok=bool(ok), min_clearance_m=d_min, pair=pair, at_time_s=t_min,
            margin_m=float(margin_m), samples=len(qd), time_s=td, clearance_m=per,
            points_m=where, sample_pair=who, pair_names=self.pair_names, queries=calls,
            near_min_m=near_min, near_pair=near_pair, near_at_time_s=near_t,
            near_clearance_m=per_near if bool(near.any()) else np.zeros(0),
            near_sample_pair=who_near if bool(near.any()) else np.zeros(0, dtype=np.int64),
            near_bound_m=near_bound,
        )  # fmt: skip

    def _tool_travel(self, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(C, e), each (n - 1,): between neighbouring samples of ``qd`` (n, 4), linear in
        joint space, a point of the tool link at fraction f of the step lies within
        f C + e of where it was and (1 - f) C + e of where it will be; so two samples d0
        and d1 away from a part keep it at least (d0 + d1 - C) / 2 - e away between them.

        The upper arm and forearm turn at constant rates. While the tool's angle is held
        (the wrist link does not turn) every point of it moves as the tool frame does:
        C is that frame's straight step and e bounds its path's bulge off the chord,
        max|p''| / 8 = (L1 dθ1² + L2 dθ2²) / 8. Else C is a point's whole path length
        (the rail's travel plus each link's length times its turn, the tool's reach
        from the wrist axis for the wrist link's) and e = 0."""
        arm = self.arm
        th = fk_planar(arm, qd)[:, :3, 2]  # upper arm, forearm, wrist link angles
        dth = np.abs(np.diff(th, axis=0))
        lever = np.array([arm.upper_arm_m, arm.forearm_m, self.tool_reach_m])
        path = np.abs(np.diff(qd[:, 0])) + dth @ lever
        origin = fk(arm, qd)[self.tool][:, :3, 3]
        chord = np.linalg.norm(np.diff(origin, axis=0), axis=1)
        bulge = (dth[:, :2] ** 2 @ lever[:2]) / 8
        # rounding: a chord and its bulge in metres are good to ~1e-15
        rigid = dth[:, 2] <= 1e-12
        return np.where(rigid, chord + 1e-12, path), np.where(rigid, bulge, 0.0)

    def _minimum(
        self, per: np.ndarray, who: np.ndarray, td: np.ndarray
    ) -> tuple[float, tuple[str, str], float]:
        """(distance, pair, time) of the smallest of per-sample minima ``per`` (n,)."""
        if not len(per):
            return math.inf, ("", ""), 0.0
        s = int(np.argmin(per))
        pair = ("", "")
        if who[s] >= 0:
            a, b = self.pairs[int(who[s])]
            pair = (self.parts[a].owner, self.parts[b].owner)
        return float(per[s]), pair, float(td[s])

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


def _far_from_wrist(arm: Arm, payload: Payload | None) -> float:
    """How far the held part's farthest point lies from the wrist axis (0 without one)."""
    if payload is None:
        return 0.0
    T = np.asarray(arm.T_joint_origins[3], dtype=float)
    v = payload.vertices_cup_m() @ T[:3, :3].T + T[:3, 3]
    return float(np.hypot(v[:, 0], v[:, 2]).max())


def _reach_from_wrist(arm: Arm, prims: Sequence[CollisionPrimitive]) -> float:
    """The farthest any point of the tool's primitives lies from the wrist axis: their
    bounding boxes' corners, in the wrist frame."""
    T_wrist_tool = np.asarray(arm.T_joint_origins[3], dtype=float)
    far = 0.0
    for p in prims:
        half = {
            "box": np.asarray(p.size, dtype=float) / 2,
            "cylinder": np.array([p.size[0], p.size[0], p.size[1] / 2]),
        }.get(p.kind, np.full(3, p.size[0]))
        c = np.array([[a, b, d, 1.0] for a in (-1, 1) for b in (-1, 1) for d in (-1, 1)])
        v = (T_wrist_tool @ np.asarray(p.T_link_shape, dtype=float) @ (c * [*half, 1.0]).T).T
        far = max(far, float(np.hypot(v[:, 0], v[:, 2]).max()))
    return far
