"""The Editor's document edits (app.ui.edits) and the UI's table of shape kinds
(app.ui.kinds), without a server."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.scene import load_scene
from app.scene.shapes import SHAPE_KINDS, MeshShape, PolygonShape, RectShape
from app.ui.edits import CORNERS, corner_points, default_depth, free_squares, new_name, with_corner
from app.ui.kinds import KINDS, describe, kind, mesh_file, xz_bounds, y_extent

coord = st.floats(-2.0, 2.0, allow_nan=False)


@given(st.lists(coord, min_size=4, max_size=4), st.integers(0, 3), coord, coord)
def test_a_corner_drag_keeps_the_opposite_corner_and_a_proper_rectangle(rect, k, x, z):
    """Whatever the drag, the opposite corner stays, the dragged one lands at (x, z)
    (rounded to a micrometre) and the result is ordered: xmin <= xmax, zmin <= zmax."""
    x0, x1 = sorted(rect[:2])
    z0, z1 = sorted(rect[2:])
    before = [x0, z0, x1, z1]
    after = with_corner(before, k, x, z)
    assert after[0] <= after[2] and after[1] <= after[3]
    opposite = corner_points((x0, z0, x1, z1))[(k + 2) % 4]
    corners = set(corner_points((after[0], after[1], after[2], after[3])))
    assert any(np.allclose(opposite, c, atol=1e-6) for c in corners)
    assert any(np.allclose((x, z), c, atol=1e-6) for c in corners)


def test_corners_go_round_the_rectangle():
    assert corner_points((0.0, 1.0, 2.0, 3.0)) == [(0.0, 1.0), (2.0, 1.0), (2.0, 3.0), (0.0, 3.0)]
    assert len(CORNERS) == 4


def test_new_names_and_depths():
    assert new_name(set()) == "rectangle 1"
    assert new_name({"rectangle 1", "rectangle 2", "rectangle 4"}) == "rectangle 3"
    assert default_depth(0.1) == (-0.2, 0.4)


def test_free_squares_avoid_every_occupied_cell_and_come_nearest_the_centre_first():
    scene = load_scene()
    g = scene.grid
    occupied = np.zeros(g.shape, dtype=bool)
    occupied[: g.shape[0] // 2] = True  # the left half is taken
    squares = list(free_squares(scene, occupied))
    assert squares
    centre = np.array([sum(g.x_range) / 2, sum(g.z_range) / 2])
    dist = [np.abs(np.array([(a + c) / 2, (b + d) / 2]) - centre).sum() for a, b, c, d in squares]
    assert dist[0] == pytest.approx(min(dist), abs=max(g.dx, g.dz))
    for rect in squares[:20]:
        i0, j0, i1, j1 = g.cell_range(tuple(rect))
        assert not occupied[i0 : i1 + 1, j0 : j1 + 1].any()


def test_every_shape_kind_has_its_ui_and_says_what_it_is():
    """One table entry per kind the scene knows; the Editor's line names the kind."""
    assert set(KINDS) == set(SHAPE_KINDS)
    rect = RectShape((0.1, 0.2, 0.4, 0.6), (-0.3, 0.3))
    poly = PolygonShape(((0.0, 0.0), (0.3, 0.0), (0.0, 0.2)))
    v = np.array([[0.0, -0.1, 0.0], [0.2, 0.1, 0.0], [0.0, 0.1, 0.3]])
    mesh = MeshShape("/x/box.stl", "d", vertices_m=v, faces=np.array([[0, 1, 2]]))
    assert describe(rect).startswith("rectangle 0.300 × 0.400 m")
    assert describe(poly).startswith("polygon of 3 vertices")
    assert describe(mesh).startswith("mesh from box.stl") and "uploaded" in describe(
        mesh, "uploaded"
    )
    assert xz_bounds(poly) == (0.0, 0.0, 0.3, 0.2) and xz_bounds(mesh) == (0.0, 0.0, 0.2, 0.3)
    assert y_extent(rect, 0.0) == (-0.3, 0.3) and y_extent(mesh, 0.0) == (-0.1, 0.1)
    assert y_extent(poly, 0.5)[0] < 0.5 < y_extent(poly, 0.5)[1]  # unbounded: near the plane
    assert len(kind(rect).corners(rect)) == 4 and kind(poly).corners(poly) == []
    assert [mesh_file(s) for s in (rect, poly, mesh)] == [None, None, "/x/box.stl"]
    assert [kind(s).has_depth for s in (rect, poly, mesh)] == [True, True, False]
