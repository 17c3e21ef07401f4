"""What a new user hit in the first hour, each checked in real Chromium.

The tab's title, typed values (beyond a slider, letters in C), pick mode's Esc and its
prompt, the camera presets, the labels after an orbit, the empirical heat map.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from browser_helpers import gui_row, labels_overlap, orbit, project, shot, wait_for

pytestmark = pytest.mark.e2e

BOX = "input:not([type=hidden]):not([type=checkbox])"


def client_of(app):
    return list(app.server.get_clients().values())[-1]


def type_into(page, label: str, text: str) -> None:
    box = gui_row(page, label).locator(BOX).first
    box.click()
    box.press("Control+a")
    box.type(text, delay=60)
    box.press("Tab")


def box_value(page, label: str) -> str:
    return str(gui_row(page, label).locator(BOX).first.input_value())


def toast(page, title: str) -> None:
    page.get_by_text(title, exact=True).first.wait_for(timeout=10_000)


def preset(app, page, name: str) -> None:
    page.get_by_role("button", name=name, exact=True).click()
    want = np.asarray(app.scenes.camera_preset(name)[0])
    wait_for(lambda: np.allclose(client_of(app).camera.position, want, atol=1e-3), 10, "the camera")
    time.sleep(0.5)


def test_tab_title_names_the_app_and_the_scene(app, page):
    wait_for(lambda: page.title() == "narrowspace: product_box", 10, "the tab title")


def test_a_weight_typed_beyond_its_slider_stays_in_force(app, page):
    """25 into a weight box (slider 0.1 to 10): 25 is planned, the box keeps showing 25
    after it loses focus (it was clamped to 10), and a notification says so."""
    name = app.scene.obstacles[0].name
    type_into(page, name, "25")
    wait_for(lambda: app.scene.obstacles[0].weight == 25.0, 10, "the weight on the server")
    toast(page, "Beyond the slider")
    time.sleep(0.5)
    assert box_value(page, name) == "25"
    assert app.wait_idle(10) and app.outcome.plan.scene.obstacles[0].weight == 25.0
    shot(page, "weight_25")


def test_letters_in_c_are_refused_and_the_box_shows_the_c_in_force(app, page):
    gui_row(page, "Auto C").locator("input[type=checkbox]").first.click()
    wait_for(lambda: app.scene.cost.C is not None, 10, "manual C")
    assert app.wait_idle(10)
    c_in_force, scene_before = app.scene.cost.C, app.scene
    type_into(page, "C", "abc")
    toast(page, "Change refused")
    wait_for(lambda: box_value(page, "C") != "abc", 10, "the box restored")
    assert float(box_value(page, "C")) == pytest.approx(c_in_force, rel=1e-5)
    assert app.scene is scene_before
    shot(page, "c_abc")


def test_escape_cancels_pick_mode_and_closes_its_prompt(app, page):
    page.get_by_role("button", name="Pick start", exact=True).click()
    wait_for(lambda: app.picking.kind == "start", 10, "pick mode")
    prompt = page.get_by_text("Click a free cell of the plane to set the start", exact=False)
    prompt.first.wait_for(timeout=10_000)
    page.get_by_role("button", name="Cancel picking (Esc)", exact=True).wait_for(timeout=5_000)
    page.keyboard.press("Escape")
    wait_for(lambda: app.picking.kind is None, 10, "Esc to cancel")
    wait_for(lambda: prompt.count() == 0, 10, "the prompt to close")
    assert app.server.scene._scene_pointer_cb == []  # the camera orbits again
    page.get_by_role("button", name="Pick start", exact=True).wait_for(timeout=5_000)


def test_face_the_plane_preset_looks_straight_at_the_plane(app, page):
    preset(app, page, "Face the plane")
    cam = client_of(app).camera
    fwd = np.asarray(cam.look_at) - np.asarray(cam.position)
    np.testing.assert_allclose(fwd / np.linalg.norm(fwd), [0.0, 1.0, 0.0], atol=1e-3)
    shot(page, "face_the_plane")


def test_obstacle_labels_stay_apart_after_an_orbit(app, page):
    """From the front and after a drag, the tab's labels were re-laid out for its camera:
    no two of their screen boxes overlap (they piled up before)."""
    preset(app, page, "From the front")
    orbit(page)
    assert not labels_overlap(app, client_of(app))
    shot(page, "labels_after_orbit")


def test_empirical_heat_map_draws_free_cells_in_colour(app, page):
    """Method empirical (G = 0 at start and goal) drew every free cell black: a free
    cell off the path is drawn in a light-to-blue colour, not black."""
    gui_row(page, "Method").locator("input").first.click()
    page.get_by_role("option", name="empirical", exact=True).click()
    wait_for(lambda: app.scene.cost.method == "empirical", 10, "the method")
    assert app.wait_idle(10)
    preset(app, page, "Face the plane")
    img = shot(page, "empirical")
    p = app.outcome.plan
    on_path = {tuple(c) for c in p.path_cells.tolist()}
    cam = client_of(app).camera
    canvas = page.locator("canvas").first.bounding_box()
    checked = 0
    for cell in np.argwhere(~p.geometry.occupied & p.feasible):
        c = (int(cell[0]), int(cell[1]))
        near_path = any(abs(c[0] - a) + abs(c[1] - b) <= 1 for a, b in on_path)
        if near_path or c in (p.start_cell, p.goal_cell):
            continue
        x, z = app.scene.grid.centres_of(np.array([c]))[0]
        u, v = project(
            np.array([x, app.scene.plane_y_m, z]),
            np.asarray(cam.position, float),
            np.asarray(cam.look_at, float),
            np.array([0.0, 0.0, 1.0]),
            float(cam.fov),
            (canvas["width"], canvas["height"]),
        )
        px, py = int(canvas["x"] + u), int(canvas["y"] + v)
        if not (0 <= px < canvas["width"] * 0.7 and 0 <= py < img.shape[0]):
            continue  # under the control panel or off screen
        assert img[py, px].max() > 100, (c, img[py, px])
        checked += 1
    assert checked > 10
