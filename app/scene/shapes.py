"""Obstacle shapes: rectangles, polygons and CAD meshes become one footprint type.

A scene writes each obstacle as one shape (:class:`RectShape`, :class:`PolygonShape`,
:class:`MeshShape`). :func:`footprint` turns any of them into a :class:`Footprint`: the
convex pieces of its section in the working plane over the carry arm's slab (the y
range the arm's collision geometry occupies), its extent along the rail and its 3-D
solid. Rasterization, the cost field, the in-plane collision model, the 3-D
certificate and the drawing all take footprints; nothing downstream asks which kind of
shape it was.

Coordinates: the working plane is world x-z; y runs along the rail. Polygons are
``[x, z]`` in metres; meshes are posed in the world frame (the robot's base frame).
"""

from __future__ import annotations

import functools
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from app.scene.grid import EDGE_TOL, Grid

Y_UNBOUNDED_M = 1.0e3
"""Half-length along the rail of an obstacle written without ``depth``: it extends
across any plane the rail can reach (a solid this long is what the 3-D check uses)."""
_AREA_TOL = 1e-14
"""Square metres below which a section piece is a sliver of rounding, not area."""


@dataclass(frozen=True)
class RectShape:
    """``rect: [xmin, zmin, xmax, zmax]`` with an optional ``depth: [ymin, ymax]``."""

    rect_m: tuple[float, float, float, float]
    depth_m: tuple[float, float] | None = None
    """Extent along the rail, metres; None = unbounded (blocks at every plane)."""


@dataclass(frozen=True)
class PolygonShape:
    """``polygon: [[x, z], ...]`` (a simple polygon) with an optional ``depth``."""

    vertices_m: tuple[tuple[float, float], ...]
    """Vertices in the working plane as written (either orientation, not closed)."""
    depth_m: tuple[float, float] | None = None


@dataclass(frozen=True)
class MeshShape:
    """``mesh: FILE`` (or an inline ``{vertices, faces}``), scaled, then posed."""

    source: str
    """The file it was read from (absolute), or ``"inline"``."""
    digest: str
    """SHA-256 of the posed vertices and faces: two shapes with the same digest are the
    same solid (this, not the arrays, is what equality and hashing use)."""
    scale: float = 1.0
    xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    vertices_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), compare=False)
    """(n, 3) world vertices after scale and pose."""
    faces: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int64), compare=False)
    """(f, 3) int64 triangles."""


Shape = RectShape | PolygonShape | MeshShape


@dataclass(frozen=True, eq=False)
class Footprint:
    """An obstacle as the planner and the collision checks see it."""

    pieces: tuple[np.ndarray, ...]
    """Convex polygons (k, 2) [x, z] in metres, counter-clockwise, whose union is the
    obstacle's section over the slab; empty when the obstacle misses the slab."""
    y_range_m: tuple[float, float]
    """Extent along the rail of what the pieces stand for, metres."""
    axis_aligned: tuple[bool, ...]
    """Per piece: it is an axis-aligned rectangle (rasterized by the rectangle rule)."""

    @property
    def empty(self) -> bool:
        return not self.pieces

    @property
    def bounds_m(self) -> tuple[float, float, float, float] | None:
        """(xmin, zmin, xmax, zmax) of the pieces, or None when empty."""
        if not self.pieces:
            return None
        v = np.concatenate(self.pieces)
        return (
            float(v[:, 0].min()),
            float(v[:, 1].min()),
            float(v[:, 0].max()),
            float(v[:, 1].max()),
        )


def y_range(shape: Shape) -> tuple[float, float]:
    """The shape's own extent along the rail (metres)."""
    if isinstance(shape, MeshShape):
        return float(shape.vertices_m[:, 1].min()), float(shape.vertices_m[:, 1].max())
    if shape.depth_m is None:
        return (-Y_UNBOUNDED_M, Y_UNBOUNDED_M)
    return shape.depth_m


def footprint(shape: Shape, slab_m: tuple[float, float]) -> Footprint:
    """The section of a shape over the slab y in [slab_m[0], slab_m[1]] (closed).

    Rectangles and polygons are prisms along y: their section is the shape itself when
    their depth meets the slab, else nothing. A mesh's section is the union of its
    cross-sections over the slab (the projection of mesh ∩ slab onto x-z), exact for a
    closed mesh; an open one is replaced by the convex hull of what lies in the slab
    (larger, never smaller).
    """
    lo, hi = slab_m
    ylo, yhi = y_range(shape)
    if yhi < lo or ylo > hi:
        return Footprint((), (ylo, yhi), ())
    if isinstance(shape, RectShape):
        xmin, zmin, xmax, zmax = shape.rect_m
        piece = np.array([[xmin, zmin], [xmax, zmin], [xmax, zmax], [xmin, zmax]], dtype=float)
        return Footprint((piece,), (ylo, yhi), (True,))
    if isinstance(shape, PolygonShape):
        pieces = convex_pieces(np.asarray(shape.vertices_m, dtype=float))
        return Footprint(pieces, (ylo, yhi), tuple(False for _ in pieces))
    section = mesh_section(shape.vertices_m, shape.faces, lo, hi)
    pieces = tuple(p for poly in section for p in convex_pieces_of(poly))
    return Footprint(pieces, (max(ylo, lo), min(yhi, hi)), tuple(False for _ in pieces))


# ------------------------------------------------------------------ polygon validity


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


# ------------------------------------------------------------------- mesh sections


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


# -------------------------------------------------------------------- rasterization


def rasterize(grid: Grid, footprints: tuple[Footprint, ...]) -> np.ndarray:
    """(q, nx, nz) bool: cell (i, j) belongs to obstacle r when its square overlaps the
    footprint with positive area (touching along an edge or at a corner does not count;
    edges are compared with a 1e-9-cell tolerance, as :meth:`Grid.cell_range`)."""
    masks = np.zeros((len(footprints), *grid.shape), dtype=bool)
    for r, fp in enumerate(footprints):
        for piece, aligned in zip(fp.pieces, fp.axis_aligned, strict=True):
            if aligned:
                i_lo, j_lo, i_hi, j_hi = grid.cell_range(
                    (piece[0, 0], piece[0, 1], piece[2, 0], piece[2, 1])
                )
                if i_lo <= i_hi and j_lo <= j_hi:
                    masks[r, i_lo : i_hi + 1, j_lo : j_hi + 1] = True
            else:
                _raster_convex(grid, piece, masks[r])
    return masks


def _raster_convex(grid: Grid, piece: np.ndarray, out: np.ndarray) -> None:
    """Mark the cells whose square overlaps the convex polygon (k, 2) with positive area.

    In cell units (u, w): column i's square spans [i + tol, i + 1 - tol] once shrunk by
    the edge tolerance. The polygon meets that strip with positive area iff its u range
    overlaps the strip's interior; the section is convex, so its w range (from the
    vertices inside the strip and the edges' crossings of the strip's sides) decides
    the rows exactly as the rectangle rule does.
    """
    import shapely

    nx, nz = grid.shape
    (x0, z0), dx, dz = grid.origin_m, grid.dx, grid.dz
    # Clip to one cell beyond the plane first, as Grid.cell_range does: huge coordinates
    # cannot overflow, and what lies inside the plane is the same.
    (xa, xb), (za, zb) = grid.x_range, grid.z_range
    clipped = shapely.clip_by_rect(shapely.Polygon(piece), xa - dx, za - dz, xb + dx, zb + dz)
    if clipped.is_empty or clipped.area <= 0.0 or clipped.geom_type != "Polygon":
        return
    v = np.asarray(clipped.exterior.coords)[:-1]
    u = (v[:, 0] - x0) / dx
    w = (v[:, 1] - z0) / dz
    tol = EDGE_TOL
    i_lo = max(math.floor(float(u.min()) + tol), 0)
    i_hi = min(math.ceil(float(u.max()) - tol) - 1, nx - 1)
    if i_lo > i_hi:
        return
    ua, wa = u, w
    ub, wb = np.roll(u, -1), np.roll(w, -1)
    for i in range(i_lo, i_hi + 1):
        a, b = i + tol, i + 1 - tol
        if not (float(u.min()) < b and float(u.max()) > a):
            continue
        ws = list(w[(u >= a) & (u <= b)])
        for s in (a, b):
            cross = (np.minimum(ua, ub) <= s) & (np.maximum(ua, ub) >= s) & (ua != ub)
            if cross.any():
                t = (s - ua[cross]) / (ub[cross] - ua[cross])
                ws.extend(wa[cross] + t * (wb[cross] - wa[cross]))
        if not ws:
            continue
        j_lo = max(math.floor(min(ws) + tol), 0)
        j_hi = min(math.ceil(max(ws) - tol) - 1, nz - 1)
        if j_lo <= j_hi:
            out[i, j_lo : j_hi + 1] = True


# ------------------------------------------------------------------------ mesh files

MAX_MESH_BYTES = 50_000_000
"""Largest mesh file a scene may reference (a CAD part is far smaller)."""


def read_mesh(
    path: str,
    scale: float = 1.0,
    xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> MeshShape:
    """Load a mesh file (any format trimesh reads), scale it, then pose it (URDF
    roll-pitch-yaw about fixed x, y, z). Raises ValueError saying what is wrong."""
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise ValueError(f"{path!r} does not exist") from None
    except OSError as e:
        raise ValueError(f"{path!r} cannot be read ({e.strerror})") from None
    if not p.is_file():
        raise ValueError(f"{path!r} is not a file")
    if st.st_size > MAX_MESH_BYTES:
        raise ValueError(f"{path!r} is {st.st_size:,} bytes, at most {MAX_MESH_BYTES:,}")
    return _read_mesh(str(p.resolve()), st.st_mtime_ns, st.st_size, scale, xyz_m, rpy_rad)


@functools.lru_cache(maxsize=64)
def _read_mesh(
    path: str,
    mtime_ns: int,
    size: int,
    scale: float,
    xyz_m: tuple[float, float, float],
    rpy_rad: tuple[float, float, float],
) -> MeshShape:
    import trimesh

    from app.scene.meshfile import format_problem

    problem = format_problem(path)
    if problem:
        raise ValueError(f"{Path(path).name!r} {problem}")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as e:  # any loader failure means the file is not a mesh we can use
        first = (str(e).splitlines() or [type(e).__name__])[0]
        raise ValueError(f"{Path(path).name!r} cannot be read as a mesh ({first})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{Path(path).name!r} has no triangles")
    return pose_mesh(mesh.vertices, mesh.faces, path, scale, xyz_m, rpy_rad)


def pose_mesh(
    vertices: np.ndarray,
    faces: np.ndarray,
    source: str,
    scale: float = 1.0,
    xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> MeshShape:
    """A :class:`MeshShape` of raw vertices (n, 3) and faces (f, 3): scaled, then posed."""
    v = np.asarray(vertices, dtype=float) * float(scale)
    if not np.isfinite(v).all():
        raise ValueError("has vertices that are not finite numbers")
    v = v @ rpy_matrix(rpy_rad).T + np.asarray(xyz_m, dtype=float)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ValueError("has no triangles")
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError("has a face that refers to a vertex it does not have")
    v.setflags(write=False)
    f.setflags(write=False)
    h = hashlib.sha256(np.ascontiguousarray(v).tobytes() + f.tobytes()).hexdigest()
    return MeshShape(source, h, float(scale), tuple(xyz_m), tuple(rpy_rad), v, f)  # type: ignore[arg-type]


def rpy_matrix(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF's rotation for roll, pitch, yaw: Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
