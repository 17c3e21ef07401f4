"""Obstacle shapes: rasterization of rectangles, polygons and meshes, mesh sections,
convex pieces, and the millimetre CAD box that plans exactly like its rectangles."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from app.scene.grid import EDGE_TOL, Grid
from app.scene.shapes import (
    PolygonShape,
    RectShape,
    convex_pieces,
    footprint,
    mesh_section,
    polygon_problem,
    pose_mesh,
    rasterize,
)

G = Grid((0.05, 0.10), (1.00, 0.90), (20, 20))  # dx = 0.05, dz = 0.045
EVERYWHERE = (-math.inf, math.inf)


def rects(grid: Grid, rs) -> np.ndarray:
    return rasterize(grid, tuple(footprint(RectShape(tuple(r)), EVERYWHERE) for r in rs))


def polygon_mask(grid: Grid, vertices) -> np.ndarray:
    return rasterize(grid, (footprint(PolygonShape(tuple(map(tuple, vertices))), EVERYWHERE),))[0]


def brute_mask(grid: Grid, rect) -> np.ndarray:
    """A cell is an obstacle cell iff its square overlaps the rectangle with positive area."""
    out = np.zeros(grid.shape, dtype=bool)
    for i in range(grid.shape[0]):
        for j in range(grid.shape[1]):
            cx0 = grid.origin_m[0] + i * grid.dx
            cz0 = grid.origin_m[1] + j * grid.dz
            ox = min(cx0 + grid.dx, rect[2]) - max(cx0, rect[0])
            oz = min(cz0 + grid.dz, rect[3]) - max(cz0, rect[1])
            out[i, j] = ox > 1e-12 and oz > 1e-12
    return out


def test_edge_on_cell_boundary_does_not_claim_the_neighbour():
    """A rectangle whose edges lie exactly on cell boundaries covers exactly those cells."""
    m = rects(G, [[0.35, 0.19, 0.40, 0.28]])[0]
    assert m.sum() == 2 and m[6, 2] and m[6, 3]


def test_touching_only_at_an_edge_or_corner_is_free():
    m = rects(G, [[0.30, 0.10, 0.35, 0.145]])[0]
    assert np.argwhere(m).tolist() == [[5, 0]]


def test_thin_rectangle_inside_one_cell_claims_it():
    m = rects(G, [[0.361, 0.2, 0.362, 0.21]])[0]
    assert np.argwhere(m).tolist() == [[6, 2]]


def test_partly_outside_is_clipped_and_fully_outside_is_empty():
    m = rects(G, [[-1.0, -1.0, 0.10, 0.145], [2.0, 2.0, 3.0, 3.0]])
    assert np.argwhere(m[0]).tolist() == [[0, 0]]
    assert not m[1].any()


@given(st.floats(0.0, 1.1), st.floats(0.0, 1.1), st.floats(0.001, 0.6), st.floats(0.001, 0.6))
def test_rasterize_matches_brute_force_overlap(x, z, w, h):
    rect = (x, z, x + w, z + h)
    np.testing.assert_array_equal(rects(G, [rect])[0], brute_mask(G, rect))


def test_huge_coordinates_are_clipped_not_overflowed():
    """A rectangle reaching 1e306 m past the plane still rasterizes (to the plane's edge)."""
    m = rects(G, [[0.95, -8.09e306, 1e306, 0.2]])[0]
    assert np.argwhere(m).tolist() == [[18, 0], [18, 1], [18, 2], [19, 0], [19, 1], [19, 2]]


# ------------------------------------------------------------------------ polygons


def brute_polygon_mask(grid: Grid, vertices) -> np.ndarray:
    """A cell is blocked iff its square, shrunk by the edge tolerance, overlaps the
    polygon with positive area (shapely's exact intersection area)."""
    poly = shapely.Polygon(vertices)
    out = np.zeros(grid.shape, dtype=bool)
    ex, ez = EDGE_TOL * grid.dx, EDGE_TOL * grid.dz
    for i in range(grid.shape[0]):
        for j in range(grid.shape[1]):
            x0 = grid.origin_m[0] + i * grid.dx
            z0 = grid.origin_m[1] + j * grid.dz
            cell = shapely.box(x0 + ex, z0 + ez, x0 + grid.dx - ex, z0 + grid.dz - ez)
            out[i, j] = poly.intersection(cell).area > 0.0
    return out


@st.composite
def star_polygons(draw):
    """Random simple polygons: points at increasing angles around a centre."""
    n = draw(st.integers(3, 9))
    cx, cz = draw(st.floats(0.0, 1.1)), draw(st.floats(0.0, 1.1))
    angles = sorted(draw(st.lists(st.floats(0, 2 * math.pi), min_size=n, max_size=n, unique=True)))
    radii = draw(st.lists(st.floats(0.02, 0.5), min_size=n, max_size=n))
    pts = [(cx + r * math.cos(a), cz + r * math.sin(a)) for a, r in zip(angles, radii, strict=True)]
    if polygon_problem(np.array(pts)) is not None:
        pts = [(cx - 0.1, cz - 0.1), (cx + 0.2, cz - 0.05), (cx, cz + 0.15)]
    return pts


@settings(max_examples=80, deadline=None)
@given(
    star_polygons(),
    st.integers(2, 40),
    st.integers(2, 40),
    st.floats(-0.2, 0.2),
    st.floats(-0.2, 0.2),
)
def test_polygon_rasterization_matches_shapely_areas(pts, nx, nz, ox, oz):
    """On random polygons and grids, the blocked cells are exactly those whose square
    overlaps the polygon with positive area (shapely's exact areas)."""
    grid = Grid((ox, oz), (1.2, 1.1), (nx, nz))
    np.testing.assert_array_equal(polygon_mask(grid, pts), brute_polygon_mask(grid, pts))


@settings(max_examples=60, deadline=None)
@given(star_polygons())
def test_convex_pieces_are_convex_and_cover_the_polygon_exactly(pts):
    poly = shapely.Polygon(pts)
    pieces = convex_pieces(np.array(pts))
    for p in pieces:
        q = shapely.Polygon(p)
        assert q.is_valid and abs(q.convex_hull.area - q.area) <= 1e-12
    union = shapely.unary_union([shapely.Polygon(p) for p in pieces])
    assert abs(union.area - poly.area) <= 1e-9 * max(1.0, poly.area)
    assert union.symmetric_difference(poly).area <= 1e-9


def test_a_rectangle_given_as_a_polygon_blocks_the_rectangle_cells():
    r = (0.35, 0.19, 0.40, 0.62)
    poly = [(r[0], r[1]), (r[2], r[1]), (r[2], r[3]), (r[0], r[3])]
    np.testing.assert_array_equal(polygon_mask(G, poly), rects(G, [r])[0])


@pytest.mark.parametrize(
    ("pts", "words"),
    [
        ([(0, 0), (1, 1), (1, 0), (0, 1)], "intersects itself"),
        ([(0, 0), (0.5, 0.5), (1, 1)], "degenerate"),
        ([(0, 0), (1, 0)], "at least 3"),
        ([(0, 0), (1, 0), (float("nan"), 1)], "finite"),
    ],
)
def test_bad_polygons_are_named(pts, words):
    assert words in polygon_problem(np.array(pts, dtype=float))


# -------------------------------------------------------------------------- meshes


def box_mesh(lo, hi) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    m = trimesh.creation.box(extents=hi - lo)
    m.apply_translation((lo + hi) / 2)
    return m


def section_of(mesh: trimesh.Trimesh, lo: float, hi: float):
    return shapely.unary_union(mesh_section(mesh.vertices, mesh.faces, lo, hi))


def test_section_of_a_box_across_the_slab_is_its_rectangle():
    m = box_mesh((0.3, -0.3, 0.2), (0.4, 0.3, 0.6))
    s = section_of(m, -0.05, 0.05)
    assert s.symmetric_difference(shapely.box(0.3, 0.2, 0.4, 0.6)).area < 1e-15


def test_a_part_beside_the_slab_has_no_section():
    m = box_mesh((0.3, 0.2, 0.2), (0.4, 0.3, 0.6))
    assert mesh_section(m.vertices, m.faces, -0.05, 0.05) == []


def test_section_of_a_box_turned_about_z_is_its_shadow_over_the_slab():
    """A box turned 30 degrees about z: its section over |y| <= 0.05 spans the x range
    of the turned rectangle within that strip (computed here in the x-y plane)."""
    m = box_mesh((-0.1, -0.2, 0.3), (0.1, 0.2, 0.5))
    T = trimesh.transformations.rotation_matrix(math.radians(30), [0, 0, 1])
    m.apply_transform(T)
    xy = shapely.affinity.rotate(shapely.box(-0.1, -0.2, 0.1, 0.2), 30, origin=(0, 0))
    strip = xy.intersection(shapely.box(-1, -0.05, 1, 0.05))
    x0, _, x1, _ = strip.bounds
    s = section_of(m, -0.05, 0.05)
    assert s.symmetric_difference(shapely.box(x0, 0.3, x1, 0.5)).area < 1e-12


def test_section_of_a_frame_keeps_its_hole():
    outer = box_mesh((0.2, -0.3, 0.2), (0.8, 0.3, 0.8))
    inner = box_mesh((0.3, -0.4, 0.3), (0.7, 0.4, 0.7))
    frame = outer.difference(inner)
    s = section_of(frame, -0.05, 0.05)
    # manifold3d (trimesh's boolean engine) returns float32 vertices: 1e-6 m, not 1e-12
    assert s.area == pytest.approx(0.6 * 0.6 - 0.4 * 0.4, abs=1e-6)
    assert not s.contains(shapely.Point(0.5, 0.5))


def test_mesh_footprint_in_millimetres_blocks_the_rectangle_cells():
    """A wall given as a box mesh in millimetres (scale 0.001) whose faces lie on cell
    boundaries blocks exactly the cells its rectangle blocks."""
    r = (0.35, 0.19, 0.40, 0.62)
    m = box_mesh((350.0, -300.0, 190.0), (400.0, 300.0, 620.0))
    shape = pose_mesh(m.vertices, m.faces, "inline", scale=0.001)
    got = rasterize(G, (footprint(shape, (-0.05, 0.05)),))[0]
    np.testing.assert_array_equal(got, rects(G, [r])[0])
