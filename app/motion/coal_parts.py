"""The coal geometries the 3-D certificate checks: each URDF collision primitive, the
held part and each obstacle solid as a :class:`Part`, with what bounds it cheaply
(covering spheres for the robot's parts, a world bounding box for the others)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import coal
import numpy as np

from app.motion.distance import primitive_shape
from app.motion.robot import CollisionPrimitive
from app.scene.payload import Payload
from app.scene.shapes import BoxSolid, ConvexSolid, MeshSolid, Shape


@dataclass(frozen=True, eq=False)
class Part:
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
    only_link: str | None = None
    """An obstacle's stand-in (``certify.Allowed.stand_in``): checked against this link only."""
    not_link: str | None = None
    """An obstacle with a stand-in: checked against every link but this one."""


def aabb_gap(a: np.ndarray, b: np.ndarray) -> float:
    gap = np.maximum(np.maximum(a[0] - b[1], b[0] - a[1]), 0.0)
    return float(np.linalg.norm(gap))


def robot_part(link: str, prim: CollisionPrimitive, T_world_link: np.ndarray) -> Part:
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
    return Part(link, prim.name, link, geom, None, T, spheres, aabb)


def payload_part(payload: Payload, tool: str, T_world_cup: np.ndarray) -> Part:
    """The held part as a part of carry_cup: its box, or its mesh's convex hull (the
    solid it spans, never smaller than the mesh)."""
    if payload.box_m is not None:
        prim = CollisionPrimitive(
            tool, payload.name, "box", tuple(payload.box_m), payload.T_cup_part()
        )
        part = robot_part(tool, prim, T_world_cup)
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
    return Part(payload.name, "mesh", tool, geom, None, T, spheres, aabb, attached=True)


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


def _box_part(owner: str, piece: str, solid: BoxSolid) -> Part:
    lo, hi = np.asarray(solid.lo_m, dtype=float), np.asarray(solid.hi_m, dtype=float)
    T = np.eye(4)
    T[:3, 3] = (lo + hi) / 2
    return Part(owner, piece, None, coal.Box(*(hi - lo)), None, T, _NO_SPHERES, np.stack([lo, hi]))


def _convex_part(owner: str, piece: str, solid: ConvexSolid) -> Part:
    verts = np.asarray(solid.vertices_m, dtype=float)
    aabb = np.stack([verts.min(axis=0), verts.max(axis=0)])
    return Part(owner, piece, None, _convex(verts), None, np.eye(4), _NO_SPHERES, aabb)


def _mesh_part(owner: str, piece: str, solid: MeshSolid) -> Part:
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
    return Part(owner, piece, None, bvh, inside, np.eye(4), _NO_SPHERES, box)


_NO_SPHERES = np.zeros((0, 4))
"""An obstacle part is bounded by its box only."""
# How each kind of solid becomes a coal geometry (app.scene.shapes says which solids an
# obstacle is made of; a new kind of shape reuses these).
_PART_OF: dict[type, Callable[[str, str, Any], Part]] = {
    BoxSolid: _box_part,
    ConvexSolid: _convex_part,
    MeshSolid: _mesh_part,
}


def obstacle_parts(name: str, shape: Shape) -> list[Part]:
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
