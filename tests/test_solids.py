"""What obstacles look like in 3-D (app.ui.solids, app.ui.kinds): solids, edges, footprint outlines."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import trimesh

from app.scene.shapes import PolygonShape, RectShape, convex_pieces, footprint, pose_mesh
from app.ui.kinds import UNBOUNDED_DRAW_M, anchor_of, look_of, xz_bounds
from app.ui.solids import feature_edges, mesh_beyond, outline_segments, prism

L_SHAPE = np.array([[0.0, 0.0], [0.3, 0.0], [0.3, 0.1], [0.1, 0.1], [0.1, 0.4], [0.0, 0.4]])


def volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    m = trimesh.Trimesh(vertices=vertices.astype(float), faces=faces.astype(int), process=True)
    return abs(float(m.volume))


def total_length(segs: np.ndarray) -> float:
    return float(np.linalg.norm(segs[:, 1] - segs[:, 0], axis=-1).sum())


def test_a_polygon_prism_is_closed_and_holds_area_times_depth():
    """An L-shaped (non-convex) polygon extruded over 0.2 m: a closed solid of volume
    area x 0.2, inside the polygon's bounds."""
    solid = prism(convex_pieces(L_SHAPE), L_SHAPE, -0.05, 0.15)
    m = trimesh.Trimesh(solid.vertices.astype(float), solid.faces.astype(int), process=True)
    assert m.is_watertight
    area = shapely.Polygon(L_SHAPE).area
    assert volume(solid.vertices, solid.faces) == pytest.approx(area * 0.2, rel=1e-5)
    assert solid.vertices[:, 1].min() == pytest.approx(-0.05)
    assert solid.vertices[:, 1].max() == pytest.approx(0.15)


def test_outline_of_overlapping_pieces_is_the_outline_of_their_union():
    a = np.array([[0.0, 0.0], [0.2, 0.0], [0.2, 0.1], [0.0, 0.1]])
    b = np.array([[0.1, 0.0], [0.3, 0.0], [0.3, 0.1], [0.1, 0.1]])
    segs = outline_segments((a, b), y=-0.004)
    assert total_length(segs) == pytest.approx(2 * (0.3 + 0.1))
    assert np.allclose(segs[..., 1], -0.004)
    assert outline_segments((), 0.0).shape == (0, 2, 3)


def test_a_box_mesh_has_twelve_feature_edges():
    """The diagonals splitting each face into triangles are not edges of the part."""
    box = trimesh.creation.box(extents=(0.1, 0.2, 0.3))
    segs = feature_edges(np.asarray(box.vertices), np.asarray(box.faces))
    assert len(segs) == 12
    assert total_length(segs) == pytest.approx(4 * (0.1 + 0.2 + 0.3))


def test_the_mesh_behind_the_plane_is_cut_at_the_plane():
    box = trimesh.creation.box(extents=(0.2, 0.6, 0.2))  # y from -0.3 to 0.3
    solid = mesh_beyond(np.asarray(box.vertices), np.asarray(box.faces), 0.1)
    assert solid is not None
    assert solid.vertices[:, 1].min() == pytest.approx(0.1)
    assert solid.vertices[:, 1].max() == pytest.approx(0.3)
    assert mesh_beyond(np.asarray(box.vertices), np.asarray(box.faces), 0.5) is None


def test_every_shape_is_drawn_solid_only_behind_the_plane_with_edges_over_its_depth():
    rect = RectShape((0.1, 0.2, 0.3, 0.5), (-0.3, 0.3))
    look = look_of(rect, footprint(rect, (-0.1, 0.1)), 0.0, 0.001, -0.004)
    assert look.box == ((0.1, 0.001, 0.2), (0.3, 0.3, 0.5))
    assert look.edges[..., 1].min() == pytest.approx(-0.3)
    assert total_length(look.outline) == pytest.approx(2 * (0.2 + 0.3))
    # Without a depth: drawn UNBOUNDED_DRAW_M either side of the plane.
    flat = RectShape((0.1, 0.2, 0.3, 0.5))
    look = look_of(flat, None, 0.25, 0.251, 0.246)
    assert look.box is not None and look.box[1][1] == pytest.approx(0.25 + UNBOUNDED_DRAW_M)
    assert look.outline.shape == (0, 2, 3)
    # A polygon: its prism from the plane back.
    poly = PolygonShape(tuple(map(tuple, L_SHAPE)), (-0.2, 0.2))
    look = look_of(poly, footprint(poly, (-0.1, 0.1)), 0.0, 0.001, -0.004)
    assert look.box is None and look.solid is not None
    assert look.solid.vertices[:, 1].min() == pytest.approx(0.001)
    # A mesh: the part of it behind the plane, its section outlined in the plane.
    box = trimesh.creation.box(extents=(0.2, 0.6, 0.2))
    mesh = pose_mesh(box.vertices, box.faces, "box", 1.0, (0.5, 0.0, 0.4))
    look = look_of(mesh, footprint(mesh, (-0.1, 0.1)), 0.0, 0.001, -0.004)
    assert look.solid is not None and look.solid.vertices[:, 1].min() == pytest.approx(0.001)
    xs, zs = look.outline[..., 0], look.outline[..., 2]
    assert (xs.min(), xs.max(), zs.min(), zs.max()) == pytest.approx((0.4, 0.6, 0.3, 0.5))


def test_labels_sit_above_the_near_face_of_every_kind_of_shape():
    rect = RectShape((0.1, 0.2, 0.3, 0.5), (-0.3, 0.3))
    assert anchor_of(rect, 0.0) == pytest.approx((0.2, -0.3, 0.51))
    poly = PolygonShape(tuple(map(tuple, L_SHAPE)))
    assert anchor_of(poly, 0.0) == pytest.approx((0.15, -UNBOUNDED_DRAW_M, 0.41))
    box = trimesh.creation.box(extents=(0.2, 0.6, 0.2))
    mesh = pose_mesh(box.vertices, box.faces, "box", 1.0, (0.5, 0.0, 0.4))
    assert anchor_of(mesh, 0.0) == pytest.approx((0.5, -0.3, 0.51))
    assert xz_bounds(mesh) == pytest.approx((0.4, 0.3, 0.6, 0.5))
