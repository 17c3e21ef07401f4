"""The obstacle editor (app.ui.editor) on a headless server: selecting, handles held to the
plane, drags sent as a tab sends them, refusals that snap back, undo / redo, add, delete,
rename, typed numbers, every kind of shape, the drawing, and exports that plan the same.

Drags and clicks come through scripted websockets (tests/scripted_client.py) speaking
viser 1.1.1's protocol; only 127.0.0.1 is used and every server is stopped.
"""

from __future__ import annotations

import asyncio
import io
import time
import zipfile
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import viser
import viser._messages as vm
import yaml
from scripted_client import ScriptedClient, connected_tab, until

from app.scene import default_scene_path, parse_scene, parse_scene_text, read_scene_document
from app.scene.shapes import MeshShape
from app.ui import controls
from app.ui.app import NarrowspaceApp
from app.ui.editor import HANDLE_LIFT_M, free_square, move_entry, with_corner

OUTER, INNER, BACK, CEILING, BOTTOM = range(5)
"""The product box's obstacles."""


@pytest.fixture
def app(box_app: NarrowspaceApp) -> NarrowspaceApp:
    return box_app


def select(app: NarrowspaceApp, r: int) -> None:
    """Pick obstacle r in the Editor's dropdown (its callback runs at once)."""
    h = app.handles.editor
    h.obstacle.value = controls.obstacle_option(r, app.scene.obstacles[r].name)
    assert app.editor.selected == r


def path_of(app: NarrowspaceApp) -> list[list[int]]:
    """The path once the plan of the scene in force is published (a drag's edit runs on
    the editor's thread: waiting for the worker alone could see the plan before it)."""
    deadline = time.monotonic() + 30
    while not (app.wait_idle(1) and app.outcome.scene == app.scene):
        assert time.monotonic() < deadline, "the plan of the scene in force"
    assert app.outcome.plan is not None, app.outcome.error
    return app.outcome.plan.path_cells.tolist()


async def drag(c: ScriptedClient, gizmo: Any, to: np.ndarray, steps: int = 8) -> None:
    """What the browser sends while a handle is dragged to ``to``: a start, the
    positions on the way, the release (nothing awaited in between)."""
    name = gizmo._impl.name
    start = np.asarray(gizmo.position, dtype=float).copy()
    await c.send(vm.TransformControlsDragStartMessage(name))
    for k in range(1, steps + 1):
        p = start + (np.asarray(to, dtype=float) - start) * k / steps
        await c.send(vm.TransformControlsUpdateMessage(name, (1.0, 0.0, 0.0, 0.0), tuple(p)))
    await c.send(vm.TransformControlsDragEndMessage(name))


# ---------------------------------------------------------------------- pure edits


def test_moves_use_each_shapes_own_keys():
    """A rect's corners, a polygon's vertices, a mesh's pose.xyz (made when missing)."""
    rect = {"rect": [0.1, 0.2, 0.3, 0.4]}
    move_entry(rect, 0.05, -0.1)
    assert rect["rect"] == pytest.approx([0.15, 0.1, 0.35, 0.3])
    poly = {"polygon": [[0.0, 0.0], [0.1, 0.0], [0.0, 0.1]]}
    move_entry(poly, 0.5, 0.25)
    assert poly["polygon"] == [[0.5, 0.25], [0.6, 0.25], [0.5, 0.35]]  # rounded to 1 µm
    mesh: dict[str, Any] = {"mesh": "a.stl"}
    move_entry(mesh, 0.02, 0.03)
    assert mesh["pose"] == {"xyz": [0.02, 0.0, 0.03], "rpy": [0.0, 0.0, 0.0]}
    posed = {"mesh": "a.stl", "pose": {"xyz": [1.0, 2.0, 3.0], "rpy": [0.1, 0.0, 0.0]}}
    move_entry(posed, -1.0, 1.0)
    assert posed["pose"] == {"xyz": [0.0, 2.0, 4.0], "rpy": [0.1, 0.0, 0.0]}


def test_a_corner_moves_with_the_opposite_corner_fixed_and_may_cross_it():
    rect = [0.1, 0.2, 0.3, 0.4]
    assert with_corner(rect, 2, 0.5, 0.6) == [0.1, 0.2, 0.5, 0.6]  # upper right
    assert with_corner(rect, 0, 0.0, 0.1) == [0.0, 0.1, 0.3, 0.4]  # lower left
    assert with_corner(rect, 1, 0.05, 0.3) == [0.05, 0.3, 0.1, 0.4]  # past the left side


def test_a_new_rectangle_goes_on_free_cells_away_from_the_start_goal_and_path(app):
    path = app.outcome.plan.path_cells
    occupied = app.planner.geometry(app.scene).occupied
    rect = free_square(app.scene, occupied, path)
    assert rect is not None
    g = app.scene.grid
    i0, j0, i1, j1 = g.cell_range(tuple(rect))
    assert not occupied[i0 - 1 : i1 + 2, j0 - 1 : j1 + 2].any()
    g = app.scene.grid
    keep_clear = [app.scene.start.cell_in(g), app.scene.goal.cell_in(g), *map(tuple, path)]
    for i, j in keep_clear:
        assert not (i0 - 1 <= i <= i1 + 1 and j0 - 1 <= j <= j1 + 1)
    assert free_square(app.scene, np.ones_like(occupied)) is None


# --------------------------------------------------------------------- selection


def test_a_selected_rectangle_gets_a_move_handle_and_four_corner_handles_on_the_plane(app):
    h = app.handles.editor
    assert app.editor.selected is None and not h.name.visible and h.delete.disabled
    select(app, OUTER)
    x0, z0, x1, z1 = app.scene.obstacles[OUTER].shape.rect_m
    assert [float(b.value) for b in h.rect] == pytest.approx([x0, z0, x1, z1])
    assert h.name.value == "outer front side" and h.weight.value == "5"
    assert h.bounded.value and [b.value for b in h.depth] == ["-0.3", "0.3"]
    gizmos = app.editor._gizmos
    assert set(gizmos) == {"move", "corner0", "corner1", "corner2", "corner3"}
    y = app.scene.plane_y_m - HANDLE_LIFT_M
    assert gizmos["move"].position == pytest.approx(((x0 + x1) / 2, y, (z0 + z1) / 2))
    assert gizmos["corner2"].position == pytest.approx((x1, y, z1))
    (gx0, gx1), (gz0, gz1) = app.scene.grid.x_range, app.scene.grid.z_range
    for g in gizmos.values():
        # Only the x and z arrows and the x-z square; no rings; y never moves; the
        # limits (offsets from where the handle stands) keep it on the plane.
        assert g.active_axes == (True, False, True) and g.disable_rotations
        px, _, pz = g.position
        assert np.array(g.translation_limits) == pytest.approx(
            np.array([(gx0 - px, gx1 - px), (0.0, 0.0), (gz0 - pz, gz1 - pz)])
        )
    select(app, CEILING)
    assert h.name.value == "ceiling"
    h.obstacle.value = controls.NO_OBSTACLE
    assert app.editor.selected is None and app.editor._gizmos == {}


def test_clicking_an_obstacle_in_3d_selects_it_except_while_picking(app):
    """The solid's click callback (registered on the node) selects; in pick mode the
    click belongs to the pick."""
    node = app.view.nodes[f"obstacle{INNER}"]
    solids = [
        h for n, h in app.server.scene._handle_from_node_name.items()
        if n.startswith(node._impl.name + "/solid")
    ]  # fmt: skip
    assert len(solids) == 1
    callback = solids[0]._impl.click_cb[0].callback
    app.picking.pick("start")
    callback(SimpleNamespace(client=None))
    assert app.editor.selected is None
    app.picking.cancel()
    callback(SimpleNamespace(client=None))
    assert app.editor.selected == INNER


# ------------------------------------------------------------------------- drags


def test_dragging_the_move_handle_moves_the_rectangle_replans_and_exports_it(app, problems):
    """A drag sent as a tab sends it (many positions, then the release) moves the
    rectangle by the drag, once, at the release; the path changes; Export scene writes
    the new rectangle and plans the same path again."""
    before_path = path_of(app)
    select(app, OUTER)
    gizmo = app.editor._gizmos["move"]
    rect0 = app.scene.obstacles[OUTER].shape.rect_m
    target = np.asarray(gizmo.position) + np.array([0.0, 0.0, -0.1])

    async def scenario() -> None:
        c = await connected_tab(app)
        try:
            await drag(c, gizmo, target)
            await until(lambda: app.scene.obstacles[OUTER].shape.rect_m != rect0, 10, "the move")
        finally:
            await c.close()

    asyncio.run(scenario())
    assert app.scene.obstacles[OUTER].shape.rect_m == pytest.approx(
        (rect0[0], rect0[1] - 0.1, rect0[2], rect0[3] - 0.1)
    )
    assert app.doc["obstacles"][OUTER]["rect"] == pytest.approx([0.35, 0.09, 0.4, 0.52])
    after_path = path_of(app)
    assert after_path != before_path
    # The handles stand at the moved rectangle.
    assert app.editor._gizmos["move"].position[2] == pytest.approx((0.09 + 0.52) / 2)
    name, data = app.export_bytes("scene")
    assert name.endswith(".yaml")
    exported = parse_scene(parse_scene_text(data), source="exported")
    assert exported.obstacles[OUTER].shape.rect_m == pytest.approx((0.35, 0.09, 0.4, 0.52))
    assert app._plan(exported).path_cells.tolist() == after_path
    assert problems.all() == []


def test_dragging_a_corner_resizes_the_rectangle(app, problems):
    select(app, INNER)
    gizmo = app.editor._gizmos["corner2"]  # upper right
    x0, z0, x1, z1 = app.scene.obstacles[INNER].shape.rect_m
    target = np.asarray(gizmo.position) + np.array([0.03, 0.0, -0.08])

    async def scenario() -> None:
        c = await connected_tab(app)
        try:
            await drag(c, gizmo, target)
            await until(lambda: app.scene.obstacles[INNER].shape.rect_m[2] != x1, 10, "the resize")
        finally:
            await c.close()

    asyncio.run(scenario())
    assert app.scene.obstacles[INNER].shape.rect_m == pytest.approx((x0, z0, x1 + 0.03, z1 - 0.08))
    assert app.editor._gizmos["corner2"].position[[0, 2]] == pytest.approx([x1 + 0.03, z1 - 0.08])
    path_of(app)
    assert problems.all() == []


def test_a_drag_over_the_goal_is_refused_and_the_handles_snap_back(app, problems):
    """The bottom moved up over the goal's cell: refused with Planner.check's reason
    naming the goal, to that tab; the scene, the plan and the handle stay as they were."""
    path_of(app)
    good_scene, good_plan = app.scene, app.outcome.plan
    select(app, BOTTOM)
    gizmo = app.editor._gizmos["move"]
    anchor = np.asarray(gizmo.position).copy()

    async def scenario() -> None:
        c = await connected_tab(app)
        try:
            await drag(c, gizmo, anchor + np.array([0.0, 0.0, 0.05]))
            await c.wait_for(
                lambda: any(t == "Change refused" for t, _ in c.notifications), 10, "refusal"
            )
            body = next(b for t, b in c.notifications if t == "Change refused")
            assert body.startswith("goal: cell (15, 3) is inside obstacle 'bottom'"), body
            # The handle is made anew where it stood (see Editor._make_gizmos).
            await until(
                lambda: (
                    app.editor._gizmos.get("move", gizmo) is not gizmo
                    and len(app.editor._gizmos) == 5
                ),  # all made (another thread makes them)
                10,
                "snap back",
            )
        finally:
            await c.close()

    asyncio.run(scenario())
    assert app.wait_idle(10)
    assert app.scene is good_scene and app.outcome.plan is good_plan
    moved = app.editor._gizmos["move"]
    assert moved.position == pytest.approx(anchor)
    assert [float(b.value) for b in app.handles.editor.rect] == pytest.approx(
        good_scene.obstacles[BOTTOM].shape.rect_m
    )
    assert problems.all() == []


def test_a_release_without_a_move_changes_nothing(app):
    select(app, OUTER)
    gizmo = app.editor._gizmos["move"]

    async def scenario() -> None:
        c = await connected_tab(app)
        try:
            await drag(c, gizmo, np.asarray(gizmo.position), steps=1)
            await until(lambda: app.editor._gizmos.get("move") is not gizmo, 10, "the release")
        finally:
            await c.close()

    doc = app.doc
    asyncio.run(scenario())
    assert app.doc is doc and not app.editor.history.can_undo


# ------------------------------------------------------------------ undo and redo


def test_undo_and_redo_step_through_every_change_of_the_document(app, problems):
    """A move and a weight change (from the Weights folder), undone and redone: the
    document and the path come back each time; Ctrl+Z and Ctrl+Shift+Z are the same
    commands as the buttons."""
    doc0, path0 = app.doc, path_of(app)
    assert app.editor.move(OUTER, 0.0, -0.1)
    doc1, path1 = app.doc, path_of(app)
    assert path1 != path0
    app.handles.weights.weights[INNER].value = 7.0
    doc2 = app.doc
    path_of(app)
    h = app.handles.editor
    assert not h.undo.disabled and h.redo.disabled
    assert app.editor.undo()
    assert app.doc == doc1 and app.handles.weights.weights[INNER].value == 4.0
    assert app.editor.undo()
    assert app.doc == doc0 and path_of(app) == path0
    assert h.undo.disabled and not h.redo.disabled
    assert not app.editor.undo() and app.notifications[-1][0] == "Nothing to undo"

    async def scenario() -> None:
        c = await connected_tab(app)
        try:
            await c.send(vm.CommandTriggerMessage(h.redo_key._impl.uuid))
            await until(lambda: app.doc == doc1, 10, "Ctrl+Shift+Z")
            await c.click(h.redo._impl.uuid)
            await until(lambda: app.doc == doc2, 10, "the Redo button")
            await c.send(vm.CommandTriggerMessage(h.undo_key._impl.uuid))
            await until(lambda: app.doc == doc1, 10, "Ctrl+Z")
        finally:
            await c.close()

    asyncio.run(scenario())
    assert path_of(app) == path1
    assert h.undo_key.hotkey == "Z" and h.undo_key.modifier == "cmd/ctrl"
    assert h.redo_key.hotkey == "Z" and h.redo_key.modifier == "cmd/ctrl+shift"
    assert problems.all() == []


def test_another_scene_starts_a_new_history(app):
    assert app.editor.move(OUTER, 0.0, -0.1)
    assert app.editor.history.can_undo
    assert app.switch_scene("product_box")
    assert not app.editor.history.can_undo and app.editor.selected is None


# ------------------------------------------------------------ add, delete, rename


def test_add_rectangle_then_delete_it_rebuilds_the_weights_and_labels(app):
    n = len(app.scene.obstacles)
    assert app.editor.add_rectangle()
    assert len(app.scene.obstacles) == n + 1 and app.editor.selected == n
    new = app.scene.obstacles[n]
    assert new.name == "rectangle 1" and new.weight == 1.0
    assert [s.label for s in app.handles.weights.weights][-1] == "rectangle 1"
    assert controls.obstacle_option(n, "rectangle 1") in app.handles.editor.obstacle.options
    assert f"obstacle{n}" in app.view.nodes
    assert app.wait_idle(30) and app.outcome.scene.obstacles[n].name == "rectangle 1"
    assert app.editor.add_rectangle() and app.scene.obstacles[-1].name == "rectangle 2"
    assert app.editor.delete() and app.editor.delete() is False  # nothing selected now
    assert [o.name for o in app.scene.obstacles][-1] == "rectangle 1"
    select(app, n)
    assert app.editor.delete()
    assert len(app.scene.obstacles) == n and len(app.handles.weights.weights) == n
    assert f"obstacle{n}" not in app.view.nodes
    path_of(app)


def test_an_added_rectangle_leaves_the_current_motion_clear(app):
    """The nearest-centre free square blocks the arm on the way to the default goal (its
    forearm sweeps over it); Add rectangle passes it over for one the motion clears, and
    the replan still reaches the goal along the same cells."""
    from app.ui.editor import free_square

    before = path_of(app)
    plan = app.outcome.plan
    occupied = app.planner.geometry(app.scene).occupied
    nearest = free_square(app.scene, occupied, plan.path_cells)
    assert not app.editor._motion_clears(plan.trajectory, nearest)  # the case this is for
    assert app.editor.add_rectangle()
    added = app.scene.obstacles[-1].shape.rect_m
    assert list(added) != nearest
    assert app.editor._motion_clears(plan.trajectory, list(added))
    assert path_of(app) == before


def test_rename_follows_the_selection_and_a_taken_name_is_refused(app):
    """A name applies once the typing pauses, as a whole (each keystroke does not edit
    or replan); a taken one is refused naming the obstacle that has it."""
    h = app.handles.editor
    select(app, OUTER)
    doc = app.doc
    for k in range(1, len("front wall") + 1):
        h.name.value = "front wall"[:k]  # a keystroke each, as the browser sends them
    assert app.doc == doc  # nothing half-typed is in force
    app.entries.flush()
    assert app.scene.obstacles[OUTER].name == "front wall"
    assert app.handles.weights.weights[OUTER].label == "front wall"
    assert h.obstacle.value == controls.obstacle_option(OUTER, "front wall")
    assert "front wall" in app.handles.weights.legend.content
    h.name.value = "back side"  # taken: refused once the typing pauses
    app.entries.flush()
    title, body = app.notifications[-1]
    assert title == "Change refused" and "duplicate name 'back side'" in body
    assert h.name.value == "front wall" and app.scene.obstacles[OUTER].name == "front wall"
    assert app.editor.selected == OUTER


def test_typed_corners_weight_and_depth_are_edits_and_bad_values_snap_back(app):
    h = app.handles.editor
    select(app, OUTER)
    xmax = h.rect[2]
    xmax.value = "0.3"  # left of xmin 0.35 (the boxes are text, as the browser sends them)
    app.entries.flush()
    title, body = app.notifications[-1]
    assert title == "Change refused" and "obstacles[0].rect" in body and "xmin < xmax" in body
    assert xmax.value == "0.4"
    xmax.value = "0.42"
    assert app.scene.obstacles[OUTER].shape.rect_m[2] == pytest.approx(0.42)
    assert app.editor._gizmos["corner2"].position[0] == pytest.approx(0.42)
    h.weight.value = "2.5"
    assert app.scene.obstacles[OUTER].weight == 2.5
    assert app.handles.weights.weights[OUTER].value == 2.5
    h.weight.value = "-1"
    app.entries.flush()
    assert "obstacles[0].weight" in app.notifications[-1][1] and h.weight.value == "2.5"
    # letters, as the C box takes them: refused by name, the box back at the value
    for box, key in ((h.weight, "obstacles[0].weight"), (xmax, "obstacles[0].rect[2]")):
        before = box.value
        box.value = "abc"
        app.entries.flush()
        title, body = app.notifications[-1]
        assert title == "Change refused" and body == f"{key}: must be a number, got 'abc'"
        assert box.value == before
    h.bounded.value = False
    assert app.scene.obstacles[OUTER].shape.depth_m is None
    assert "depth" not in app.doc["obstacles"][OUTER]
    assert all(b.disabled for b in h.depth)
    h.bounded.value = True
    assert app.scene.obstacles[OUTER].shape.depth_m == (-0.3, 0.3)
    h.depth[1].value = "0.25"
    assert app.scene.obstacles[OUTER].shape.depth_m == (-0.3, 0.25)
    path_of(app)


# ------------------------------------------------------------- planner's checks


def test_edits_are_checked_against_the_arms_slab_unless_the_scene_fails_already(
    tmp_path, free_port
):
    """A scene whose start lies in an obstacle as loaded is not held to the check: the
    user can fix it edit by edit; once it passes, an edit that breaks it is refused."""
    doc = read_scene_document(default_scene_path())
    doc["obstacles"][OUTER]["rect"] = [0.12, 0.19, 0.18, 0.62]  # over the start
    path = tmp_path / "start_covered.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    app = NarrowspaceApp(str(path), "127.0.0.1", free_port(), autoplay=False).start()
    try:
        assert app.wait_idle(60)
        assert app.outcome.plan is None and "inside obstacle" in app.outcome.error
        assert app.try_edit(lambda d: d["obstacles"][INNER].__setitem__("weight", 2.0)) is None
        assert app.editor.move(OUTER, 0.0, 0.0) is True  # no change, nothing to refuse
        assert app.editor.move(OUTER, 0.23, 0.0)  # off the start: plans again
        assert app.wait_idle(30) and app.outcome.plan is not None
        assert not app.editor.move(OUTER, -0.23, 0.0)  # back over the start: refused now
        assert app.notifications[-1][0] == "Change refused"
        assert app.notifications[-1][1].startswith("start: cell (2, 6) is inside obstacle")
    finally:
        app.stop()


# ------------------------------------------------------------ polygons and meshes


def test_a_polygon_is_drawn_as_a_prism_and_moves_by_its_vertices(tmp_path, free_port):
    doc = read_scene_document(default_scene_path())
    doc["obstacles"][INNER] = {
        "name": "wedge",
        "polygon": [[0.5, 0.19], [0.58, 0.19], [0.55, 0.5], [0.52, 0.58], [0.5, 0.4]],
        "depth": [-0.3, 0.3],
        "weight": 4.0,
    }
    path = tmp_path / "wedge.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    app = NarrowspaceApp(str(path), "127.0.0.1", free_port(), autoplay=False).start()
    try:
        assert app.wait_idle(60)
        root = app.view.nodes[f"obstacle{INNER}"]._impl.name
        nodes = app.server.scene._handle_from_node_name
        assert isinstance(nodes[root + "/solid"], viser.MeshHandle)
        assert isinstance(
            nodes[app.view.nodes[f"obstacle{OUTER}"]._impl.name + "/solid"], viser.BoxHandle
        )
        assert root + "/footprint" in nodes
        select(app, INNER)
        assert set(app.editor._gizmos) == {"move"}
        assert not any(b.visible for b in app.handles.editor.rect)
        assert app.handles.editor.bounded.visible  # a polygon has a depth
        assert app.editor.move(INNER, 0.02, -0.01)
        assert app.doc["obstacles"][INNER]["polygon"][0] == pytest.approx([0.52, 0.18])
        assert app.wait_idle(30) and app.outcome.plan is not None
    finally:
        app.stop()


def test_a_mesh_moves_by_its_pose_its_section_follows_and_the_zip_plans_the_same(app, tmp_path):
    """cad_box: the leaning inner wall moved 2 cm along x by pose.xyz; its drawn
    footprint moves with it; Export scene is a zip whose YAML names the meshes beside it
    and plans the same path from another folder."""
    assert app.switch_scene("cad_box")
    assert app.wait_idle(60)
    root = app.view.nodes[f"obstacle{INNER}"]._impl.name
    assert isinstance(app.server.scene._handle_from_node_name[root + "/solid"], viser.MeshHandle)
    before = app.footprints(app.scene)[INNER].bounds_m
    select(app, INNER)
    assert set(app.editor._gizmos) == {"move"}
    assert not app.handles.editor.bounded.visible  # a mesh's extent along y is its own
    assert app.editor.move(INNER, 0.02, 0.0)
    assert app.doc["obstacles"][INNER]["pose"] == {"xyz": [0.02, 0.0, 0.0], "rpy": [0.0, 0.0, 0.0]}
    shape = app.scene.obstacles[INNER].shape
    assert isinstance(shape, MeshShape) and shape.xyz_m == (0.02, 0.0, 0.0)
    after = app.footprints(app.scene)[INNER].bounds_m
    assert np.array(after) - np.array(before) == pytest.approx([0.02, 0.0, 0.02, 0.0], abs=1e-9)
    path = path_of(app)
    name, data = app.export_bytes("scene")
    assert name.startswith("cad_box_scene_") and name.endswith(".zip")
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        names = z.namelist()
        z.extractall(tmp_path)
    yaml_name = name.removesuffix(".zip") + ".yaml"
    assert yaml_name in names and sum(n.startswith("meshes/") for n in names) == 5
    saved = tmp_path / yaml_name
    doc = read_scene_document(saved)
    assert [o["mesh"] for o in doc["obstacles"]] == [
        f"meshes/{Path(o.shape.source).name}" for o in app.scene.obstacles
    ]
    again = parse_scene(doc, source=str(saved), mesh_roots=[tmp_path])
    assert again.obstacles[INNER].shape.digest == shape.digest
    assert app._plan(again).path_cells.tolist() == path
