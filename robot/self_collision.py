"""The robot's links as coal shapes, for the SRDF generator: which link pairs exist, how
far apart they are at many configurations, and which joints move them.

Everything is read through the app's one robot reader (:mod:`app.motion.robot`) and
placed by its forward kinematics; distances are coal signed distances
(:mod:`app.motion.distance`, the request the 3-D certificate makes; negative =
penetration depth) between the URDF collision primitives, a link pair's distance being
the minimum over its primitive pairs. A capsule around each primitive gives a cheap
lower bound, so coal only runs where that bound is below what is asked.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np

from app.motion.distance import primitive_shape, signed_distance
from app.motion.robot import CollisionPrimitive, RobotModel, load_robot_model


@dataclass(frozen=True)
class Primitive:
    """One URDF collision primitive with its coal shape and a bounding capsule."""

    link: str
    name: str
    T_link_prim: np.ndarray
    """(4, 4) primitive frame in its link frame (the URDF origin)."""
    shape: coal.ShapeBase
    """coal shape in the primitive frame (coal cylinders run along z, as URDF's do)."""
    seg_m: np.ndarray
    """(2, 3) ends of the bounding capsule's segment, in the primitive frame."""
    radius_m: float
    """Bounding capsule radius (the capsule contains the primitive)."""


@dataclass(frozen=True, eq=False)
class RobotShapes:
    """The robot's collision primitives and joints, as the SRDF generator samples them
    (not the planner's in-plane :class:`app.motion.collision.CollisionModel`)."""

    model: RobotModel
    """The robot description they were read from."""
    links: tuple[str, ...]
    """Links with collision geometry, in URDF order."""
    prims: dict[str, tuple[Primitive, ...]]
    """Link -> its primitives."""
    joint_names: tuple[str, ...]
    """Actuated joints in the order of a whole-robot configuration."""
    lower: np.ndarray
    """(dof,) lower joint limits."""
    upper: np.ndarray
    """(dof,) upper joint limits."""
    chain_joints: dict[str, tuple[int, ...]]
    """Link -> indices (into joint_names) of the actuated joints that move it."""


def load_shapes(urdf_path: str | Path | None = None) -> RobotShapes:
    """Read links, primitives and joint limits of a URDF (None = the built-in one)."""
    model = load_robot_model(urdf_path)
    prims = {link: tuple(primitive(p) for p in ps) for link, ps in model.collision.items() if ps}
    names = model.actuated_joint_names
    limits = [model.joints[n].limit for n in names]
    if any(lim is None or lim.lower is None or lim.upper is None for lim in limits):
        raise ValueError(f"{model.urdf_path}: every actuated joint needs position limits")
    lower = np.array([lim.lower for lim in limits], dtype=float)  # type: ignore[union-attr]
    upper = np.array([lim.upper for lim in limits], dtype=float)  # type: ignore[union-attr]
    chains = {
        link: tuple(sorted(names.index(j) for j in model.moving_joints(link)))
        for link in model.links
    }
    return RobotShapes(model, tuple(prims), prims, names, lower, upper, chains)


def primitive(p: CollisionPrimitive) -> Primitive:
    """A primitive's coal shape and a capsule that contains it."""
    if p.kind == "box":
        h = 0.5 * np.asarray(p.size, dtype=float)
        k = int(np.argmax(h))
        seg = np.zeros((2, 3))
        seg[0, k], seg[1, k] = -h[k], h[k]
        radius = float(np.linalg.norm(np.delete(h, k)))
    elif p.kind == "cylinder":
        r, half = float(p.size[0]), 0.5 * float(p.size[1])
        seg = np.array([[0.0, 0.0, -half], [0.0, 0.0, half]])
        radius = r
    else:
        radius = float(p.size[0])
        seg = np.zeros((2, 3))
    T = np.asarray(p.T_link_shape, dtype=float)
    return Primitive(p.link, p.name, T, primitive_shape(p), seg, radius)


def key(a: str, b: str) -> tuple[str, str]:
    """The sorted form of a link pair, as the SRDF lists it."""
    return (a, b) if a < b else (b, a)


def adjacent_pairs(shapes: RobotShapes) -> set[tuple[str, str]]:
    """MoveIt's adjacency: links joined by a joint, with geometry-less links bridged."""
    graph: dict[str, set[str]] = {name: set() for name in shapes.model.links}
    for j in shapes.model.joints.values():
        graph[j.parent].add(j.child)
        graph[j.child].add(j.parent)
    changed = True
    while changed:
        changed = False
        for name, nbrs in graph.items():
            if name in shapes.prims:
                continue
            for a, b in itertools.combinations(sorted(nbrs), 2):
                if b not in graph[a]:
                    graph[a].add(b)
                    graph[b].add(a)
                    changed = True
    return {
        key(a, b)
        for a, nbrs in graph.items()
        for b in nbrs
        if a in shapes.prims and b in shapes.prims
    }


def all_pairs(shapes: RobotShapes) -> list[tuple[str, str]]:
    """Every unordered pair of links with geometry, sorted."""
    return sorted(key(a, b) for a, b in itertools.combinations(shapes.links, 2))


def rail(shapes: RobotShapes, link: str) -> str | None:
    """The prismatic joint that carries ``link``, None for the base."""
    for k in shapes.chain_joints[link]:
        name = shapes.joint_names[k]
        if shapes.model.joints[name].type == "prismatic":
            return name
    return None


def sample_configurations(shapes: RobotShapes, n: int, seed: int) -> np.ndarray:
    """(n, dof) configurations uniform within the joint limits."""
    rng = np.random.default_rng(seed)
    return rng.uniform(shapes.lower, shapes.upper, size=(n, len(shapes.joint_names)))


def link_poses(shapes: RobotShapes, q: np.ndarray) -> np.ndarray:
    """(n, len(links), 4, 4) world poses of the geometry links for q (n, dof)."""
    poses = shapes.model.link_poses_many(np.atleast_2d(q))
    return np.stack([poses[name] for name in shapes.links], axis=1)


def seg_seg_distance(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """(...,) distance between segments p1-q1 and p2-q2 (..., 3) (Ericson, 5.1.9)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("...i,...i", d1, d1)
    e = np.einsum("...i,...i", d2, d2)
    f = np.einsum("...i,...i", d2, r)
    c = np.einsum("...i,...i", d1, r)
    b = np.einsum("...i,...i", d1, d2)
    eps = 1e-18
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(
            denom > eps * np.maximum(a * e, eps), np.clip((b * f - c * e) / denom, 0, 1), 0
        )
        s = np.where(e <= eps, np.where(a > eps, np.clip(-c / a, 0, 1), 0), s)
        t = np.where(e > eps, (b * s + f) / e, 0)
        t_cl = np.clip(t, 0, 1)
        s = np.where((t != t_cl) & (a > eps), np.clip((b * t_cl - c) / a, 0, 1), s)
    c1 = p1 + d1 * s[..., None]
    c2 = p2 + d2 * t_cl[..., None]
    return np.linalg.norm(c1 - c2, axis=-1)


def prim_world(shapes: RobotShapes, poses: np.ndarray, p: Primitive) -> np.ndarray:
    """(n, 4, 4) world frames of primitive p for link poses (n, L, 4, 4)."""
    return poses[:, shapes.links.index(p.link)] @ p.T_link_prim


def prim_distance(pa: Primitive, Ta: np.ndarray, pb: Primitive, Tb: np.ndarray) -> float:
    """Signed distance of two primitives at world frames Ta, Tb (4, 4); negative =
    penetration depth (coal's EPA)."""
    return signed_distance(pa.shape, Ta, pb.shape, Tb)


def pair_distances(
    shapes: RobotShapes,
    poses: np.ndarray,
    pairs: list[tuple[str, str]],
    exact_below_m: float,
) -> np.ndarray:
    """(n, len(pairs)) signed distance of each link pair at each pose set (n, L, 4, 4).

    Exact (coal) wherever a bounding-capsule lower bound is below ``exact_below_m``;
    elsewhere the value is that lower bound, which is then >= ``exact_below_m``.
    """
    out = np.full((len(poses), len(pairs)), np.inf)
    for k, (la, lb) in enumerate(pairs):
        for pa, pb in itertools.product(shapes.prims[la], shapes.prims[lb]):
            Ta, Tb = prim_world(shapes, poses, pa), prim_world(shapes, poses, pb)
            out[:, k] = np.minimum(out[:, k], prim_distances(pa, Ta, pb, Tb, exact_below_m))
    return out


def capsule_bound(pa: Primitive, Ta: np.ndarray, pb: Primitive, Tb: np.ndarray) -> np.ndarray:
    """(n,) lower bound of two primitives' distance at world frames (n, 4, 4): the
    distance of their bounding capsules."""
    ea = np.einsum("nij,kj->nki", Ta[:, :3, :3], pa.seg_m) + Ta[:, None, :3, 3]
    eb = np.einsum("nij,kj->nki", Tb[:, :3, :3], pb.seg_m) + Tb[:, None, :3, 3]
    bound = seg_seg_distance(ea[:, 0], ea[:, 1], eb[:, 0], eb[:, 1])
    return bound - (pa.radius_m + pb.radius_m)


def prim_distances(
    pa: Primitive, Ta: np.ndarray, pb: Primitive, Tb: np.ndarray, exact_below_m: float
) -> np.ndarray:
    """(n,) signed distance of two primitives at world frames Ta, Tb (n, 4, 4): exact
    where the bounding capsules' distance is below ``exact_below_m``, else that bound."""
    val = capsule_bound(pa, Ta, pb, Tb)
    for i in np.flatnonzero(val < exact_below_m):
        val[i] = prim_distance(pa, Ta[i], pb, Tb[i])
    return val


def y_extent(p: Primitive, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n,) lowest and highest world y of primitive p at world frames T (n, 4, 4)."""
    R = T[:, :3, :3]
    shape = p.shape
    if isinstance(shape, coal.Box):
        half = np.abs(R[:, 1, :]) @ np.asarray(shape.halfSide)
    elif isinstance(shape, coal.Cylinder):
        a = np.abs(R[:, 1, 2])
        half = a * shape.halfLength + shape.radius * np.sqrt(np.clip(1 - a * a, 0, 1))
    else:
        half = np.full(len(T), p.radius_m)
    return T[:, 1, 3] - half, T[:, 1, 3] + half
