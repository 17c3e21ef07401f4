"""Convex pieces of a simple polygon, and whether a vertex list is one.

The footprints, the in-plane collision model, the certificate's prisms and the drawing
all work on convex polygons; these functions cut any simple polygon (or a shapely
polygon with holes) into them.
"""

from __future__ import annotations

import numpy as np

_AREA_TOL = 1e-14
"""Square metres below which a section piece is a sliver of rounding, not area."""


def polygon_problem(vertices: np.ndarray) -> str | None:
    """Why a vertex list is not a usable simple polygon, or None if it is."""
    import shapely

    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
        return "needs at least 3 vertices [x, z]"
    if not np.isfinite(v).all():
        return "has a vertex that is not a finite number"
    poly = shapely.Polygon(v)
    if poly.convex_hull.area <= _AREA_TOL:
        return "is degenerate (its vertices are collinear or repeated: no area)"
    if not poly.is_valid or not poly.exterior.is_simple or poly.area <= _AREA_TOL:
        return "intersects itself; give the vertices in order around the outline"
    return None


def convex_pieces(vertices: np.ndarray) -> tuple[np.ndarray, ...]:
    """Convex polygons whose union is the simple polygon ``vertices`` (k, 2)."""
    import shapely

    return convex_pieces_of(shapely.Polygon(np.asarray(vertices, dtype=float)))


def convex_pieces_of(poly: object) -> tuple[np.ndarray, ...]:
    """Convex pieces (counter-clockwise (k, 2) arrays) of a shapely Polygon, holes
    included: the polygon itself when convex, else its constrained Delaunay triangles
    merged across shared edges while the union stays convex (Hertel-Mehlhorn)."""
    import shapely
    from shapely.geometry.polygon import orient

    p = orient(shapely.make_valid(poly) if not poly.is_valid else poly, 1.0)  # type: ignore[attr-defined]
    if p.geom_type != "Polygon":
        return tuple(
            q
            for g in getattr(p, "geoms", ())
            if g.geom_type == "Polygon"
            for q in convex_pieces_of(g)
        )
    if p.area <= _AREA_TOL:
        return ()
    ring = _drop_collinear(_ccw(np.asarray(p.exterior.coords)[:-1]))
    if not p.interiors and _is_convex(ring):
        pieces = [ring]
    else:
        tris = shapely.constrained_delaunay_triangles(p)
        pieces = _merge_convex(
            [_ccw(np.asarray(t.exterior.coords)[:-1]) for t in tris.geoms if t.area > _AREA_TOL]
        )
    cleaned = (_drop_collinear(q) for q in pieces)
    return tuple(q for q in cleaned if len(q) >= 3 and shapely.Polygon(q).area > _AREA_TOL)


def _ccw(ring: np.ndarray) -> np.ndarray:
    x, z = ring[:, 0], ring[:, 1]
    area2 = float(np.dot(x, np.roll(z, -1)) - np.dot(np.roll(x, -1), z))
    return ring if area2 >= 0 else ring[::-1].copy()


def _is_convex(ring: np.ndarray) -> bool:
    """Every turn of the counter-clockwise ring is a left turn (or straight, up to
    rounding relative to the two edges' lengths)."""
    d = np.roll(ring, -1, axis=0) - ring
    dn = np.roll(d, -1, axis=0)
    cross = d[:, 0] * dn[:, 1] - d[:, 1] * dn[:, 0]
    lengths = np.linalg.norm(d, axis=1) * np.linalg.norm(dn, axis=1)
    return bool(np.all(cross >= -1e-12 * lengths))


def _drop_collinear(ring: np.ndarray) -> np.ndarray:
    """The ring without repeated vertices and vertices on the line through their
    neighbours, removed one at a time (each removal changes its neighbours' test)."""
    pts = [p for k, p in enumerate(ring) if not np.array_equal(p, ring[k - 1])]
    k = 0
    while len(pts) > 3 and k < len(pts):
        a, b, c = pts[k - 1], pts[k], pts[(k + 1) % len(pts)]
        cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
        scale = max(abs(b[0] - a[0]) + abs(b[1] - a[1]), abs(c[0] - b[0]) + abs(c[1] - b[1]))
        if abs(cross) <= 1e-12 * scale * scale:
            del pts[k]
            k = max(k - 1, 0)
        else:
            k += 1
    return np.array(pts, dtype=float)


def _merge_convex(pieces: list[np.ndarray]) -> list[np.ndarray]:
    """Merge pairs of convex polygons sharing an edge while the union is convex
    (Hertel-Mehlhorn). Each piece tries the neighbours across its edges, found in an
    edge table: linear in the pieces, where trying every pair again after each merge
    took 80 s on the section of a real bracket with holes (a few hundred triangles)."""
    pieces = list(pieces)
    alive = [True] * len(pieces)
    owner: dict[tuple[tuple[float, float], tuple[float, float]], int] = {}

    def edges(ring: np.ndarray) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        pts = [(float(x), float(z)) for x, z in ring]
        return [(pts[k], pts[(k + 1) % len(pts)]) for k in range(len(pts))]

    for i, ring in enumerate(pieces):
        for e in edges(ring):
            owner[e] = i
    for i in range(len(pieces)):
        merged = True
        while merged and alive[i]:
            merged = False
            for a, b in edges(pieces[i]):
                j = owner.get((b, a))  # the neighbour across this edge runs it backwards
                if j is None or j == i or not alive[j]:
                    continue
                m = _merge_pair(pieces[i], pieces[j])
                if m is None:
                    continue
                for e in edges(pieces[i]) + edges(pieces[j]):
                    owner.pop(e, None)
                pieces[i], alive[j] = m, False
                for e in edges(m):
                    owner[e] = i
                merged = True
                break
    return [p for p, keep in zip(pieces, alive, strict=True) if keep]


def _merge_pair(p: np.ndarray, q: np.ndarray) -> np.ndarray | None:
    """p ∪ q as one ring if they share an edge (opposite directions) and it is convex."""
    n, m = len(p), len(q)
    for i in range(n):
        a, b = p[i], p[(i + 1) % n]
        for j in range(m):
            if np.array_equal(q[j], b) and np.array_equal(q[(j + 1) % m], a):
                # p from b round to a, then q from a round to b (skipping the shared edge)
                ring = [p[(i + 1 + k) % n] for k in range(n)]  # b ... a
                ring += [q[(j + 2 + k) % m] for k in range(m - 2)]  # after a ... before b
                r = np.array(ring)
                return r if _is_convex(r) else None
    return None
