"""An obstacle drag redoes only what the move can change: the result is the full rebuild's."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.errors import NoPathError, SceneError
from app.motion.collision import closest
from app.planning import parts
from app.planning.planner import Planner, build_geometry
from app.scene import builtin_scene_path, parse_scene, read_scene_document
from app.ui.editor import move_entry

_PATH = builtin_scene_path("product_box")
_DOC = read_scene_document(_PATH)
_INCREMENTAL = Planner()  # one planner over every example: its caches carry across moves


@pytest.fixture(autouse=True)
def _update_small_grids() -> Any:
    """The planner updates maps from 64² up; these small grids take the same path."""
    with pytest.MonkeyPatch.context() as m:
        m.setattr(parts, "UPDATE_MIN_CELLS", 0)
        yield


moves = st.lists(
    st.tuples(
        st.integers(0, len(_DOC["obstacles"]) - 1),
        st.floats(-0.06, 0.06, allow_nan=False),
        st.floats(-0.06, 0.06, allow_nan=False),
    ),
    min_size=1,
    max_size=3,
)


def _assert_same(fast: Planner, scene: Any) -> None:
    full = Planner()
    g, h = fast.geometry(scene), full.geometry(scene)
    # and the plain build: every obstacle rasterized and transformed together, stacked
    plain = build_geometry(scene.grid, [o.shape for o in scene.obstacles], g.slab_m)
    for name in ("masks", "occupied", "dmin", "dmin_nearest"):
        assert np.array_equal(getattr(g, name), getattr(h, name)), name
        assert np.array_equal(getattr(g, name), getattr(plain, name)), name
    a, b = fast.feasibility(scene), full.feasibility(scene)
    for name in ("q", "ik_reason", "ik_valid", "feasible_branch", "feasible"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    # the bounds decide alike and hold: checked against the exact clearance
    cap = max(a.margin_m, 1e-9)
    rng = np.random.default_rng(0)
    checked = np.argwhere(np.isfinite(a.clearance_bound_m))
    for b_, i, j in checked[rng.permutation(len(checked))[:40]]:
        exact = closest(a.model, a.q[b_, i, j]).distance_m
        bound = a.clearance_bound_m[b_, i, j]
        if bound >= cap:
            assert exact >= bound - 1e-9, (b_, i, j, exact, bound)
        else:
            assert exact <= bound + 1e-9, (b_, i, j, exact, bound)
    # the plan made from the carried caches is the fresh planner's, to the last bit
    try:
        p = fast.plan(scene, certify=False)
    except (SceneError, NoPathError) as e:
        with pytest.raises(type(e)):
            full.plan(scene, certify=False)
        return
    q = full.plan(scene, certify=False)
    assert np.array_equal(p.path_cells, q.path_cells) and p.search.cost == q.search.cost
    assert np.array_equal(p.cost_field, q.cost_field)
    assert (p.trajectory is None) == (q.trajectory is None)
    if p.trajectory is not None and q.trajectory is not None:
        assert np.array_equal(p.trajectory.positions, q.trajectory.positions)


@settings(max_examples=25)
@given(moves, st.sampled_from([16, 23]))
def test_moved_rects_give_the_full_rebuild(steps: list[tuple[int, float, float]], n: int) -> None:
    """Random drags of the product box's rectangles, one after the other on one planner:
    geometry and feasibility map equal a fresh planner's (the bounds as valid)."""
    doc = copy.deepcopy(_DOC)
    doc["grid"] = [n, n]
    _INCREMENTAL.feasibility(parse_scene(doc, source=_PATH))
    for r, dx, dz in steps:
        moved = copy.deepcopy(doc)
        move_entry(moved["obstacles"][r], dx, dz)
        try:
            scene = parse_scene(moved, source=_PATH)
        except SceneError:  # moved off the plane: the editor refuses it too
            continue
        doc = moved
        _assert_same(_INCREMENTAL, scene)


def test_moved_meshes_give_the_full_rebuild() -> None:
    """The CAD box's inner wall dragged in the plane and along the rail, twice each."""
    path = builtin_scene_path("cad_box")
    doc = read_scene_document(path)
    doc["grid"] = [24, 24]
    fast = Planner()
    fast.feasibility(parse_scene(doc, source=path))
    for dx, dz in ((0.01, -0.02), (-0.03, 0.0)):
        move_entry(doc["obstacles"][1], dx, dz)
        _assert_same(fast, parse_scene(doc, source=path))


def test_a_mesh_moved_in_the_plane_is_not_sectioned_again(monkeypatch) -> None:
    """Its section is cached in its own frame and translated: the same pieces (to
    rounding) as sectioning it where it is now, with no section computed."""
    from app.scene.shapes import mesh as mesh_module

    path = builtin_scene_path("cad_box")
    doc = read_scene_document(path)
    planner = Planner()
    planner.geometry(parse_scene(doc, source=path))
    move_entry(doc["obstacles"][1], 0.013, -0.021)
    moved = parse_scene(doc, source=path)
    calls: list[int] = []
    real = mesh_module.mesh_section
    monkeypatch.setattr(mesh_module, "mesh_section", lambda *a: calls.append(1) or real(*a))
    fast = planner.geometry(moved).footprints[1]
    assert calls == []
    direct = moved.obstacles[1].shape.footprint(planner.slab(moved))
    assert len(fast.pieces) == len(direct.pieces) and calls
    for a, b in zip(fast.pieces, direct.pieces, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12)
