"""The obstacle editor in real headless Chromium: a mouse drag on a transform-control
handle moves an obstacle, the path and the exported scene follow, Ctrl+Z undoes it; a
corner resizes; a refused drag snaps back; a mesh file goes in through the file chooser.

The handles are found on screen by their colour (drei's x-z square, see HANDLE_RGB) near
where the camera projects them; the camera looks straight at the plane from -y.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from browser_helpers import aim_camera, gui_row, project, shot, wait_for

from app.ui import controls
from app.ui.upload import MAX_UPLOAD_BYTES

pytestmark = pytest.mark.e2e

HANDLE_RGB = (120, 216, 155)
"""The x-z square of viser 1.1.1's transform control as rendered here (drei's green,
half transparent, over the light heat map; measured in a screenshot)."""
OUTER, INNER, BOTTOM = 0, 1, 4


def tab(app):
    return list(app.server.get_clients().values())[-1]


def face_plane(app, client) -> None:
    """The camera 2.4 m in front of the plane's middle, looking along +y (x right, z up);
    wait until the browser reports it back."""
    s = app.scene
    (x0, x1), (z0, z1) = s.grid.x_range, s.grid.z_range
    look = np.array([(x0 + x1) / 2 + 0.08, s.plane_y_m, (z0 + z1) / 2])
    aim_camera(app, client, look, np.array([0.0, -2.4, 0.0]))


def to_screen(page, client, p: np.ndarray) -> tuple[float, float]:
    """Page pixel of a world point for the tab's camera."""
    box = page.locator("canvas").first.bounding_box()
    u, v = project(
        np.asarray(p, dtype=float),
        np.asarray(client.camera.position, dtype=float),
        np.asarray(client.camera.look_at, dtype=float),
        np.array([0.0, 0.0, 1.0]),
        float(client.camera.fov),
        (box["width"], box["height"]),
    )
    return box["x"] + u, box["y"] + v


SQUARE_OFFSET = 0.25
"""drei draws the x-z square this fraction of the handle's size off its centre, towards
+x and +z (measured: 0.032 m for a 0.126 m handle)."""


def find_square(page, client, gizmo, name: str) -> tuple[float, float]:
    """Centre (pixels) of a handle's x-z square: the blob of its colour nearest where
    the square should be."""
    from scipy import ndimage

    time.sleep(1.0)  # the handle is drawn
    img = shot(page, name).astype(int)
    expected = np.asarray(gizmo.position) + SQUARE_OFFSET * gizmo.scale * np.array([1, 0, 1])
    u0, v0 = to_screen(page, client, expected)
    blobs, n = ndimage.label(np.abs(img - np.array(HANDLE_RGB)).max(axis=-1) < 25)
    centres = ndimage.center_of_mass(blobs > 0, blobs, range(1, n + 1))
    sizes = ndimage.sum(blobs > 0, blobs, range(1, n + 1))
    found = [
        (float(np.hypot(x - u0, y - v0)), x, y)
        for (y, x), k in zip(centres, sizes, strict=True)
        if k > 15
    ]
    assert found, f"no handle square in {name}.png"
    d, x, y = min(found)
    assert d < 12, f"the nearest square in {name}.png is {d:.0f} px from ({u0:.0f}, {v0:.0f})"
    return float(x), float(y)


def mouse_drag(page, start: tuple[float, float], delta: tuple[float, float], steps=12):
    """A real drag: press, move in steps (the browser sends positions as it goes),
    release."""
    page.mouse.move(*start)
    page.mouse.down()
    for k in range(1, steps + 1):
        page.mouse.move(start[0] + delta[0] * k / steps, start[1] + delta[1] * k / steps)
        time.sleep(0.03)
    page.mouse.up()


def px_per_m(page, client, at: np.ndarray) -> float:
    a = np.array(to_screen(page, client, at))
    b = np.array(to_screen(page, client, at + np.array([0.1, 0.0, 0.0])))
    return float(np.linalg.norm(b - a) / 0.1)


def open_editor_and_select(app, page, r: int) -> None:
    """Open the Editor folder and pick obstacle r in its dropdown, in the browser."""
    if not gui_row(page, "Obstacle").first.is_visible():
        page.get_by_text("Editor", exact=True).click()
    gui_row(page, "Obstacle").locator("input").first.click()
    option = controls.obstacle_option(r, app.scene.obstacles[r].name)
    page.get_by_role("option", name=option, exact=True).click()
    wait_for(lambda: app.editor.selected == r, 10, f"obstacle {r} selected on the server")
    with app._lock:  # held by the selection until its handles are made
        assert app.editor._gizmos, "the selection's handles"


def planned(app) -> list[list[int]]:
    """The path once the plan of the scene in force is published."""
    wait_for(lambda: app.wait_idle(0.5) and app.outcome.scene == app.scene, 20, "the plan in force")
    assert app.outcome.plan is not None, app.outcome.error
    return app.outcome.plan.path_cells.tolist()


def download_scene(page) -> dict:
    with page.expect_download(timeout=15_000) as info:
        page.get_by_role("button", name="Export scene", exact=True).click()
    return yaml.safe_load(Path(info.value.path()).read_text())


def test_dragging_an_obstacle_moves_it_replans_exports_it_and_ctrl_z_undoes_it(app, page):
    """Drag the outer front side's square 10 cm down with the mouse: the server's
    rectangle moves about as far, the path changes, Export scene has the new rectangle;
    Ctrl+Z puts it back with the old path, Ctrl+Shift+Z moves it again."""
    client = tab(app)
    rect0 = app.scene.obstacles[OUTER].shape.rect_m
    path0 = app.outcome.plan.path_cells.tolist()
    face_plane(app, client)
    open_editor_and_select(app, page, OUTER)
    anchor = app.editor._anchors["move"]
    gizmo = app.editor._gizmos["move"]
    start = find_square(page, client, gizmo, "editor_selected")
    scale = px_per_m(page, client, anchor)
    mouse_drag(page, start, (0.0, 0.1 * scale))  # screen down = -z
    wait_for(lambda: app.scene.obstacles[OUTER].shape.rect_m != rect0, 10, "the move")
    # Where the browser last put the handle: in the plane's y (the y arrow is off).
    assert gizmo.position[1] == pytest.approx(anchor[1], abs=1e-6)
    assert gizmo.position[2] == pytest.approx(anchor[2] - 0.1, abs=0.01)
    x0, z0, x1, z1 = app.scene.obstacles[OUTER].shape.rect_m
    assert z0 - rect0[1] == pytest.approx(-0.1, abs=0.01)
    assert z1 - z0 == pytest.approx(rect0[3] - rect0[1], abs=1e-6)  # moved, not resized
    assert x0 == pytest.approx(rect0[0], abs=0.01)
    assert planned(app) != path0
    exported = download_scene(page)
    assert exported["obstacles"][OUTER]["rect"] == pytest.approx([x0, z0, x1, z1])
    time.sleep(1.0)
    shot(page, "editor_moved")
    page.mouse.click(*to_screen(page, client, np.array([0.1, app.scene.plane_y_m, 0.98])))
    page.keyboard.press("Control+z")
    wait_for(lambda: app.scene.obstacles[OUTER].shape.rect_m == rect0, 10, "Ctrl+Z")
    assert planned(app) == path0
    page.keyboard.press("Control+Shift+z")
    wait_for(lambda: app.scene.obstacles[OUTER].shape.rect_m != rect0, 10, "Ctrl+Shift+Z")
    page.get_by_role("button", name="Undo", exact=True).click()
    wait_for(lambda: app.scene.obstacles[OUTER].shape.rect_m == rect0, 10, "the Undo button")
    time.sleep(1.0)
    shot(page, "editor_undone")


def test_dragging_a_corner_square_resizes_the_rectangle(app, page):
    client = tab(app)
    x0, z0, x1, z1 = app.scene.obstacles[INNER].shape.rect_m
    face_plane(app, client)
    open_editor_and_select(app, page, INNER)
    anchor = app.editor._anchors["corner2"]  # upper right
    gizmo = app.editor._gizmos["corner2"]
    start = find_square(page, client, gizmo, "editor_corner")
    scale = px_per_m(page, client, anchor)
    mouse_drag(page, start, (0.04 * scale, 0.08 * scale))  # right and down
    wait_for(lambda: app.scene.obstacles[INNER].shape.rect_m[2] != x1, 10, "the resize")
    assert gizmo.position[1] == pytest.approx(anchor[1], abs=1e-6)
    nx0, nz0, nx1, nz1 = app.scene.obstacles[INNER].shape.rect_m
    assert (nx0, nz0) == pytest.approx((x0, z0))  # the opposite corner stays
    assert nx1 - x1 == pytest.approx(0.04, abs=0.01)
    assert nz1 - z1 == pytest.approx(-0.08, abs=0.01)
    planned(app)
    box = gui_row(page, "x max (m)").locator("input").first
    wait_for(lambda: abs(float(box.input_value()) - nx1) < 1e-3, 10, "the x max box")
    time.sleep(1.0)
    shot(page, "editor_resized")


def test_a_drag_over_the_goal_is_refused_and_the_square_snaps_back(app, page):
    client = tab(app)
    rect0 = app.scene.obstacles[BOTTOM].shape.rect_m
    face_plane(app, client)
    open_editor_and_select(app, page, BOTTOM)
    anchor = app.editor._anchors["move"].copy()
    start = find_square(page, client, app.editor._gizmos["move"], "editor_bottom")
    scale = px_per_m(page, client, anchor)
    mouse_drag(page, start, (0.0, -0.06 * scale))  # up, over the goal's cell
    page.get_by_text("Change refused").first.wait_for(timeout=10_000)
    assert app.notifications[-1][1].startswith("goal: cell (15, 3) is inside obstacle 'bottom'")
    assert app.scene.obstacles[BOTTOM].shape.rect_m == rect0
    wait_for(lambda: app.editor._dragged is False, 10, "the handles made anew")
    gizmo = app.editor._gizmos["move"]
    assert gizmo.position == pytest.approx(anchor)
    back = find_square(page, client, gizmo, "editor_snapped_back")
    assert np.hypot(back[0] - start[0], back[1] - start[1]) < 4.0


def test_clicking_an_obstacle_in_3d_selects_it(app, page):
    client = tab(app)
    face_plane(app, client)
    if not gui_row(page, "Obstacle").first.is_visible():
        page.get_by_text("Editor", exact=True).click()
    x0, z0, x1, z1 = app.scene.obstacles[INNER].shape.rect_m
    centre = np.array([(x0 + x1) / 2, app.scene.plane_y_m + 0.05, (z0 + z1) * 0.45])
    u, v = to_screen(page, client, centre)
    page.mouse.click(u - 0.5, v - 0.5)  # viser 1.1.1: clicks land half a pixel off
    wait_for(lambda: app.editor.selected == INNER, 10, "the click to select")
    option = controls.obstacle_option(INNER, app.scene.obstacles[INNER].name)
    wait_for(
        lambda: gui_row(page, "Obstacle").locator("input").first.input_value() == option,
        10,
        "the dropdown to show it",
    )


def test_a_mesh_file_chosen_in_the_browser_becomes_obstacles(app, page, tmp_path):
    """Load mesh, then the browser's file chooser: the file's two parts are added and
    drawn; a file over the limit is refused without a byte kept, and the button works
    again for the next file."""
    if not gui_row(page, "Obstacle").first.is_visible():
        page.get_by_text("Editor", exact=True).click()
    big = tmp_path / "big.stl"
    big.write_bytes(b"\0" * (MAX_UPLOAD_BYTES + 1000))
    with page.expect_file_chooser() as chooser:
        page.get_by_role("button", name="Load mesh", exact=True).click()
    chooser.value.set_files(str(big))
    page.get_by_text("Upload refused").first.wait_for(timeout=10_000)
    assert app.server.gui._current_file_upload_states == {}
    button = page.get_by_role("button", name="Load mesh", exact=True)
    wait_for(lambda: button.is_enabled(), 10, "the button to work again")
    wait_for(
        lambda: page.get_by_text("Uploading big.stl").count() == 0, 10, "the progress toast to go"
    )
    n = len(app.scene.obstacles)
    parts = []
    for cx in (100.0, 250.0):  # millimetres, in the plane's top left corner
        b = trimesh.creation.box(extents=(50.0, 200.0, 100.0))
        b.apply_translation((cx, 0.0, 950.0))
        parts.append(b)
    good = tmp_path / "two blocks.stl"
    good.write_bytes(trimesh.util.concatenate(parts).export(file_type="stl"))
    with page.expect_file_chooser() as chooser:
        button.click()
    chooser.value.set_files(str(good))
    wait_for(lambda: len(app.scene.obstacles) == n + 2, 20, "the parts on the server")
    assert [o.name for o in app.scene.obstacles[n:]] == ["two blocks part 1", "two blocks part 2"]
    page.get_by_text("Mesh loaded").first.wait_for(timeout=10_000)
    gui_row(page, "two blocks part 2").first.wait_for(timeout=10_000)  # its weight slider
    planned(app)
    client = tab(app)
    face_plane(app, client)
    time.sleep(1.5)
    img = shot(page, "editor_uploaded").astype(int)
    # The new block is drawn in its obstacle colour at the plane's top left.
    from app.ui.scene_view import obstacle_colour

    u, v = to_screen(page, client, np.array([0.1, app.scene.plane_y_m + 0.05, 0.95]))
    patch = img[int(v) - 3 : int(v) + 4, int(u) - 3 : int(u) + 4]
    colour = np.array(obstacle_colour(n), dtype=int)
    # seen through the translucent plane (scene_view.PLANE_ALPHA): nearer its colour than
    # the plane's white
    mean = patch.reshape(-1, 3).mean(axis=0)
    assert np.linalg.norm(mean - colour) < 0.6 * np.linalg.norm(mean - 250), mean
