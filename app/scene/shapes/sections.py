"""Sections of a triangle mesh over a slab along the rail, as shapely polygons."""

from __future__ import annotations

import numpy as np

from app.scene.shapes.pieces import _AREA_TOL


def mesh_section(vertices: np.ndarray, faces: np.ndarray, lo: float, hi: float) -> list:
    """Shapely polygons whose union is the projection onto x-z of mesh ∩ {lo <= y <= hi}.

    Per connected component: a closed (watertight) one gives its exact section: the
    triangles clipped to the slab and projected, plus its cross-sections at y = lo and
    y = hi (the caps); an open one gives the convex hull of its part in the slab.
    """
    import shapely
    import trimesh

    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=True)
    out = []
    for part in mesh.split(only_watertight=False):
        if part.is_watertight:
            geoms = [_clip_project(t, lo, hi) for t in part.triangles]
            geoms += [_cap(part, y) for y in (lo, hi)]
            g = shapely.unary_union([x for x in geoms if x is not None])
        else:
            g = _hull_in_slab(part, lo, hi)
        if g is not None and not g.is_empty and g.area > _AREA_TOL:
            out.extend(list(getattr(g, "geoms", [g])))
    if not out:
        return []
    u = shapely.unary_union(out)
    return [p for p in getattr(u, "geoms", [u]) if p.geom_type == "Polygon" and p.area > _AREA_TOL]


def _clip_project(tri: np.ndarray, lo: float, hi: float) -> object | None:
    """The triangle clipped to lo <= y <= hi, projected onto x-z (None if no area)."""
    import shapely

    poly = [tuple(v) for v in tri]
    for y0, keep_above in ((lo, True), (hi, False)):
        nxt = []
        for k in range(len(poly)):
            a, b = np.array(poly[k - 1]), np.array(poly[k])
            ina = a[1] >= y0 if keep_above else a[1] <= y0
            inb = b[1] >= y0 if keep_above else b[1] <= y0
            if inb:
                if not ina:
                    nxt.append(tuple(a + (b - a) * (y0 - a[1]) / (b[1] - a[1])))
                nxt.append(tuple(b))
            elif ina:
                nxt.append(tuple(a + (b - a) * (y0 - a[1]) / (b[1] - a[1])))
        poly = nxt
        if len(poly) < 3:
            return None
    xz = np.array(poly)[:, [0, 2]]
    p = shapely.Polygon(xz)
    return p if abs(p.area) > _AREA_TOL else None


def _cap(part: object, y: float) -> object | None:
    """The cross-section of a closed mesh at y, as a shapely geometry (None if none)."""
    import shapely
    import trimesh

    lines = trimesh.intersections.mesh_plane(part, plane_normal=[0, 1, 0], plane_origin=[0, y, 0])
    if len(lines) == 0:
        return None
    # The segments' shared ends agree only to rounding (a unit in the last place):
    # snap ends within 1e-11 m onto each other, then node, so that the loops close.
    g = shapely.MultiLineString([seg[:, [0, 2]] for seg in lines])
    noded = shapely.unary_union(shapely.snap(g, g, 1e-11))
    faces = list(shapely.polygonize([noded]).geoms)
    if not faces:
        return None
    # polygonize returns every face of the loops' arrangement, the holes too: a face is
    # material when an odd number of loops encloses it (even-odd rule).
    loops = [shapely.Polygon(f.exterior) for f in faces]
    solid = [
        f for f in faces if sum(lp.contains(f.representative_point()) for lp in loops) % 2 == 1
    ]
    return shapely.unary_union(solid) if solid else None


def _hull_in_slab(part: object, lo: float, hi: float) -> object | None:
    import shapely

    pts: list[np.ndarray] = []
    for t in part.triangles:  # type: ignore[attr-defined]
        g = _clip_project(t, lo, hi)
        if g is not None:
            pts.extend(np.asarray(g.exterior.coords))  # type: ignore[attr-defined]
    if len(pts) < 3:
        return None
    return shapely.MultiPoint(pts).convex_hull
