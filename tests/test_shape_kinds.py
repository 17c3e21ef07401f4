"""Each obstacle kind carries its behaviour: its keys round-trip, a move moves it, its
solid is what its footprint and extent along the rail say, and the table lists every
kind a scene may name."""

from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from app.errors import SceneError
from app.scene import builtin_scenes, load_scene, parse_scene, read_scene_document
from app.scene.shapes import (
    SHAPE_KINDS,
    Y_UNBOUNDED_M,
    BoxSolid,
    ConvexSolid,
    MeshShape,
    MeshSolid,
    PolygonShape,
    RectShape,
    ShapeContext,
    footprint,
    kind_of_entry,
    y_range,
)

EVERYWHERE = (-math.inf, math.inf)


def _scene_of_every_kind():
    """The product box with its bottom a polygon, and the CAD box's meshes."""
    doc = read_scene_document()
    doc["obstacles"][4] = {
        "name": "bottom",
        "polygon": [[0.05, 0.10], [1.05, 0.10], [1.05, 0.16], [0.55, 0.19], [0.05, 0.16]],
        "depth": [-0.4, 0.4],
    }
    box = parse_scene(doc)
    cad = load_scene(builtin_scenes()["cad_box"])
    return box, cad


BOX, CAD = _scene_of_every_kind()
SHAPES = [o.shape for o in BOX.obstacles] + [o.shape for o in CAD.obstacles]


def test_the_table_names_every_kind_once_by_its_key():
    assert list(SHAPE_KINDS) == ["rect", "polygon", "mesh"]
    for name, kind in SHAPE_KINDS.items():
        assert kind.kind == name and kind.yaml_keys[0] == name
    assert {type(s) for s in SHAPES} == set(SHAPE_KINDS.values())


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.kind)
def test_a_shapes_keys_parse_back_to_the_shape(shape):
    scene = CAD if isinstance(shape, MeshShape) else BOX
    entry = shape.to_yaml(scene.base_dir)
    assert kind_of_entry(entry) is type(shape)
    ctx = ShapeContext(scene.grid, scene.base_dir)
    assert type(shape).parse(entry, "obstacles[0]", ctx) == shape


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.kind)
def test_the_module_functions_are_the_kinds_methods(shape):
    assert y_range(shape) == shape.y_range()
    slab = (-0.05, 0.05)
    a, b = footprint(shape, slab), shape.footprint(slab)
    assert a.y_range_m == b.y_range_m and len(a.pieces) == len(b.pieces)
    assert all(np.array_equal(p, q) for p, q in zip(a.pieces, b.pieces, strict=True))


@pytest.mark.parametrize("r", range(len(BOX.obstacles) + len(CAD.obstacles)))
@pytest.mark.parametrize(("dx", "dz"), [(0.02, -0.01), (-0.013, 0.0)])
def test_moving_an_entry_moves_the_shape_in_the_plane_only(r, dx, dz):
    scene, k = (BOX, r) if r < len(BOX.obstacles) else (CAD, r - len(BOX.obstacles))
    shape = scene.obstacles[k].shape
    entry = copy.deepcopy(shape.to_yaml(scene.base_dir))
    type(shape).move_entry(entry, dx, dz, lambda v: round(v, 9))
    moved = type(shape).parse(entry, "o", ShapeContext(scene.grid, scene.base_dir))
    x0, z0, x1, z1 = shape.xz_bounds()
    assert moved.xz_bounds() == pytest.approx((x0 + dx, z0 + dz, x1 + dx, z1 + dz), abs=1e-8)
    assert moved.y_range() == pytest.approx(shape.y_range(), abs=1e-8)
    a = shapely.unary_union([shapely.Polygon(p) for p in shape.footprint(EVERYWHERE).pieces])
    b = shapely.unary_union([shapely.Polygon(p) for p in moved.footprint(EVERYWHERE).pieces])
    assert shapely.affinity.translate(a, dx, dz).symmetric_difference(b).area < 1e-9


def _solid_bounds(solids) -> tuple[np.ndarray, np.ndarray]:
    pts = []
    for s in solids:
        pts.extend([s.lo_m, s.hi_m] if isinstance(s, BoxSolid) else list(s.vertices_m))
    v = np.asarray(pts, dtype=float)
    return v.min(axis=0), v.max(axis=0)


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.kind)
def test_the_solid_spans_the_shapes_plane_extent_and_rail_extent(shape):
    lo, hi = _solid_bounds(shape.solids())
    x0, z0, x1, z1 = shape.xz_bounds()
    y0, y1 = shape.y_range()
    assert lo == pytest.approx([x0, y0, z0]) and hi == pytest.approx([x1, y1, z1])


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0.0, 1.0), st.floats(0.0, 1.0)), min_size=3, max_size=8, unique=True
    ),
    st.floats(0.01, 0.5),
)
def test_a_prisms_solid_holds_its_area_times_its_depth(points, depth):
    hull = shapely.MultiPoint(points).convex_hull
    if hull.geom_type != "Polygon" or hull.area < 1e-4:
        return
    ring = tuple(tuple(p) for p in np.asarray(hull.exterior.coords)[:-1])
    for shape in (PolygonShape(ring, (0.0, depth)), RectShape(hull.bounds, (0.0, depth))):
        vol = 0.0
        for s in shape.solids():
            if isinstance(s, BoxSolid):
                vol += float(np.prod(s.hi_m - s.lo_m))
            else:
                assert isinstance(s, ConvexSolid)
                v = s.vertices_m
                vol += shapely.MultiPoint(v[:, [0, 2]]).convex_hull.area * float(np.ptp(v[:, 1]))
        area = hull.area if isinstance(shape, PolygonShape) else shapely.box(*hull.bounds).area
        assert vol == pytest.approx(area * depth, rel=1e-9)


def test_a_mesh_solid_is_the_mesh_itself():
    shape = CAD.obstacles[0].shape
    (solid,) = shape.solids()
    assert isinstance(solid, MeshSolid)
    assert np.array_equal(solid.vertices_m, shape.vertices_m)
    assert np.array_equal(solid.faces, shape.faces)


def test_a_shape_without_depth_spans_what_the_caller_calls_unbounded():
    rect = RectShape((0.1, 0.1, 0.2, 0.2))
    assert rect.y_range() == (-Y_UNBOUNDED_M, Y_UNBOUNDED_M)
    assert rect.y_range((-0.2, 0.2)) == (-0.2, 0.2)
    assert dataclasses.replace(rect, depth_m=(0.0, 0.1)).y_range((-0.2, 0.2)) == (0.0, 0.1)
    mesh = CAD.obstacles[0].shape
    assert mesh.y_range((-0.2, 0.2)) == mesh.y_range()


def test_only_a_mesh_must_meet_the_slab_and_only_a_mesh_names_files():
    assert [k.must_meet_slab for k in SHAPE_KINDS.values()] == [False, False, True]
    assert BOX.obstacles[0].shape.source_files() == ()
    (path,) = CAD.obstacles[0].shape.source_files()
    assert Path(path).is_file()


def test_a_mesh_entry_may_say_depth_null_but_not_a_depth():
    doc = read_scene_document(builtin_scenes()["cad_box"])
    doc["obstacles"][0]["depth"] = None
    src = builtin_scenes()["cad_box"]
    assert parse_scene(doc, source=src).obstacles[0] == CAD.obstacles[0]
    doc["obstacles"][0]["depth"] = [0, 1]
    with pytest.raises(SceneError, match=r"obstacles\[0\]\.depth: a mesh's extent"):
        parse_scene(doc, source=src)


def test_certificate_parts_follow_the_solids():
    from app.motion.certify import _obstacle_parts

    for shape in SHAPES:
        parts = _obstacle_parts("x", shape)
        assert len(parts) == len(shape.solids())
        want = (
            ["mesh"]
            if isinstance(shape, MeshShape)
            else [f"piece {k + 1}" for k in range(len(parts))]
        )
        assert [p.name for p in parts] == want
        assert all((p.mesh is not None) == isinstance(shape, MeshShape) for p in parts)
        for p, s in zip(parts, shape.solids(), strict=True):
            lo, hi = _solid_bounds((s,))
            assert p.aabb[0] == pytest.approx(lo) and p.aabb[1] == pytest.approx(hi)
