"""What an obstacle looks like in 3-D, as arrays: its solid, its edges, its footprint.

A rectangle is a box, a polygon a prism extruded along the rail over its depth, a mesh
itself. Every obstacle is drawn solid only behind the working plane and as edges in front
of it (a solid in front, even a translucent one, would cover the plane the user clicks
on; :mod:`app.ui.kinds` says which of these functions draws which kind). Its footprint (the section over the carry arm's slab, what actually blocks cells)
is outlined in the plane. Nothing here calls viser: :class:`app.ui.scene_view.SceneView`
draws what these functions return.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

SHARP_EDGE_RAD = math.radians(20.0)
"""A mesh edge whose two faces meet at more than this angle is drawn (CAD faces are
split into flat triangles; the edges between coplanar ones are not edges of the part)."""
MAX_EDGE_SEGMENTS = 20_000
"""At most this many edges of one mesh are sent to the browser (the sharpest ones)."""


@dataclass(frozen=True)
class Solid:
    """Triangles to draw as one mesh."""

    vertices: np.ndarray
    """(n, 3) float32, world metres."""
    faces: np.ndarray
    """(f, 3) uint32."""


def box_edges(lo: Sequence[float], hi: Sequence[float]) -> np.ndarray:
    """(12, 2, 3) edges of the axis-aligned box [lo, hi]."""
    corners = np.array(
        [
            [(lo, hi)[a][0], (lo, hi)[b][1], (lo, hi)[c][2]]
            for a in (0, 1)
            for b in (0, 1)
            for c in (0, 1)
        ]
    )
    pairs = [(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1]
    return np.array([[corners[i], corners[j]] for i, j in pairs], dtype=np.float32)


def prism(pieces: Sequence[np.ndarray], ring: np.ndarray, y0: float, y1: float) -> Solid:
    """A polygon in x-z extruded along y from y0 to y1: caps from its convex ``pieces``
    ((k, 2) each, fanned into triangles), sides from its outline ``ring`` (n, 2)."""
    verts: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    count = 0

    def add(v: np.ndarray, f: np.ndarray) -> None:
        nonlocal count
        verts.append(v)
        faces.append(f + count)
        count += len(v)

    for piece in pieces:
        k = len(piece)
        fan = np.array([[0, i, i + 1] for i in range(1, k - 1)], dtype=np.int64)
        for y in (y0, y1):
            add(_at_y(piece, y), fan)
    n = len(ring)
    for i in range(n):
        a, b = ring[i], ring[(i + 1) % n]
        quad = np.array([[a[0], y0, a[1]], [b[0], y0, b[1]], [b[0], y1, b[1]], [a[0], y1, a[1]]])
        add(quad, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64))
    return Solid(np.concatenate(verts).astype(np.float32), np.concatenate(faces).astype(np.uint32))


def prism_edges(ring: np.ndarray, y0: float, y1: float) -> np.ndarray:
    """(3n, 2, 3) edges of the prism: the outline at both ends and each side edge."""
    a = np.asarray(ring, dtype=np.float64)
    b = np.roll(a, -1, axis=0)
    segs = [
        np.stack([_at_y(a, y0), _at_y(b, y0)], axis=1),
        np.stack([_at_y(a, y1), _at_y(b, y1)], axis=1),
        np.stack([_at_y(a, y0), _at_y(a, y1)], axis=1),
    ]
    return np.concatenate(segs).astype(np.float32)


def mesh_beyond(vertices: np.ndarray, faces: np.ndarray, y_cut: float) -> Solid | None:
    """The part of a mesh with y >= y_cut (open where it is cut), or None if nothing."""
    import trimesh

    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    if float(vertices[:, 1].min()) < y_cut:
        mesh = trimesh.intersections.slice_mesh_plane(
            mesh, plane_normal=[0.0, 1.0, 0.0], plane_origin=[0.0, y_cut, 0.0]
        )
    if len(mesh.faces) == 0:
        return None
    return Solid(
        np.asarray(mesh.vertices, dtype=np.float32), np.asarray(mesh.faces, dtype=np.uint32)
    )


def feature_edges(
    vertices: np.ndarray, faces: np.ndarray, angle_rad: float = SHARP_EDGE_RAD
) -> np.ndarray:
    """(k, 2, 3) float32: the edges of a mesh where its faces meet at more than
    ``angle_rad``, and its open (boundary) edges; at most MAX_EDGE_SEGMENTS."""
    import trimesh

    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=True)
    angles = np.asarray(mesh.face_adjacency_angles)
    sharp = angles > angle_rad
    edges = np.asarray(mesh.face_adjacency_edges)[sharp]
    order = np.argsort(-angles[sharp], kind="stable")
    edges = edges[order]
    # An edge used by one face only is an open border: always an edge of the drawing.
    single = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
    edges = np.concatenate([np.asarray(mesh.edges_sorted)[single].reshape(-1, 2), edges])
    edges = edges[:MAX_EDGE_SEGMENTS]
    v = np.asarray(mesh.vertices)
    return np.stack([v[edges[:, 0]], v[edges[:, 1]]], axis=1).astype(np.float32)


def outline_segments(pieces: Sequence[np.ndarray], y: float) -> np.ndarray:
    """(m, 2, 3) float32: the outline (outer rings and holes) of the union of convex
    pieces ((k, 2) each, [x, z]) at height y; (0, 2, 3) when there are none."""
    import shapely

    if not pieces:
        return np.zeros((0, 2, 3), dtype=np.float32)
    union = shapely.unary_union([shapely.Polygon(p) for p in pieces])
    segs = []
    for poly in getattr(union, "geoms", [union]):
        if poly.geom_type != "Polygon":
            continue
        for ring in (poly.exterior, *poly.interiors):
            xz = np.asarray(ring.coords)
            segs.append(np.stack([_at_y(xz[:-1], y), _at_y(xz[1:], y)], axis=1))
    if not segs:
        return np.zeros((0, 2, 3), dtype=np.float32)
    return np.concatenate(segs).astype(np.float32)


def _at_y(xz: np.ndarray, y: float) -> np.ndarray:
    """(k, 2) [x, z] -> (k, 3) [x, y, z]."""
    xz = np.asarray(xz, dtype=np.float64)
    return np.stack([xz[:, 0], np.full(len(xz), y), xz[:, 1]], axis=-1)
