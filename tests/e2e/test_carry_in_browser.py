"""The held workpiece in real headless Chromium: the Payload and Task folders show and
edit the part and the steps (a refused size is named, Undo puts a size back), the part
is drawn in its own colour under the cup, playback plays the whole task with the step
shown, and a step added in the Task folder replans the whole task."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from browser_helpers import VIEWPORT, aim_camera, gui_row, project, shot, wait_for

from app.scene import builtin_scenes
from app.ui.carry import PART_COLOUR

pytestmark = pytest.mark.e2e


@pytest.fixture(scope="module")
def carry_app(free_port: Callable[[], int]) -> Iterator[Any]:
    from app.ui.app import NarrowspaceApp

    a = NarrowspaceApp(
        builtin_scenes()["carry_workpiece"], "127.0.0.1", free_port(), autoplay=False
    ).start()
    assert a.wait_idle(120)
    yield a
    a.stop()


@pytest.fixture(scope="module")
def carry_page(browser: Any, carry_app: Any) -> Iterator[Any]:
    ctx = browser.new_context(viewport=VIEWPORT)
    page = ctx.new_page()
    page.goto(carry_app.url)
    page.wait_for_selector("canvas", timeout=30_000)
    page.get_by_text("Export trajectory").wait_for(timeout=30_000)
    yield page
    ctx.close()


def _type(page: Any, label: str, text: str) -> None:
    box = gui_row(page, label).locator("input:not([type=hidden])").first
    box.fill(text)
    box.press("Enter")


def _scrub(app: Any, t_s: float) -> None:
    """Move the Time slider as a drag does (its callbacks run); the page shows the rest."""
    from app.ui.controls import set_value

    set_value(app.playback.handles.time_s, round(float(t_s), 2))


def _cells(page: Any) -> list[str]:
    return page.get_by_role("cell").all_inner_texts()


def _part_pixels(img: np.ndarray) -> int:
    """Pixels of the part's green as lit (PART_COLOUR: green well above red and blue;
    no obstacle, heat-map or robot colour here is)."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    assert PART_COLOUR[1] > PART_COLOUR[0] + 60 and PART_COLOUR[1] > PART_COLOUR[2] + 60
    return int(((g > 80) & (g > r + 60) & (g > b + 40)).sum())


def test_the_task_folder_lists_the_steps_and_playback_shows_the_step(carry_app, carry_page):
    page = carry_page
    assert carry_app.outcome.plan is not None and carry_app.outcome.plan.task is not None
    for folder in ("Payload", "Task"):
        wait_for(lambda f=folder: page.get_by_text(f, exact=True).count(), 20, folder)
    # the browser's table of steps (the panel scrolls: asked by content, not on screen)
    wait_for(lambda: {"pick", "place"} <= set(_cells(page)), 10, "the steps in the browser")
    bounds = carry_app.carry._bounds
    for k in range(3):
        _scrub(carry_app, (bounds[k] + bounds[k + 1]) / 2)
        wait_for(lambda k=k: page.get_by_text(f"Step {k + 1} of 3").count(), 10, f"step {k + 1}")
    # Step 3: the part stays where it was placed; step 2: it rides in the cup.
    assert carry_app.carry._shown == ("placed",)
    t = (bounds[1] + bounds[2]) / 2
    _scrub(carry_app, t)
    wait_for(lambda: carry_app.carry._shown == ("held",), 10, "the part in the cup")
    # Look at the cup from in front, 0.8 m away: the part fills a patch of the view.
    traj = carry_app.playback.traj
    cup = np.array([np.interp(t, traj.times_s, traj.cup_xyz_m[:, k]) for k in range(3)])
    client = list(carry_app.server.get_clients().values())[-1]
    aim_camera(carry_app, client, cup - [0.0, 0.0, 0.02], np.array([0.0, -0.8, 0.0]))
    time.sleep(1.5)
    held = _part_pixels(shot(page, "carry_held"))
    carry_app.carry._nodes["held"].visible = False
    time.sleep(1.5)
    hidden = _part_pixels(shot(page, "carry_hidden"))
    carry_app.carry._nodes["held"].visible = True
    assert held > 200 + hidden, (held, hidden)  # drawn under the cup, in its own colour


def test_a_refused_size_is_named_and_undo_puts_a_size_back(carry_app, carry_page):
    page = carry_page
    box0 = carry_app.scene.payload.box_m
    _type(page, "size z (m)", "-1")
    wait_for(lambda: page.get_by_text("payload.box[2]").count(), 10, "the refusal")
    assert carry_app.scene.payload.box_m == box0
    _type(page, "size z (m)", "0.03")
    wait_for(lambda: carry_app.scene.payload.box_m[2] == 0.03, 10, "the new size")
    assert carry_app.wait_idle(120)
    assert carry_app.outcome.plan is not None and carry_app.outcome.scene.payload.box_m[2] == 0.03
    box = page.locator("canvas").first.bounding_box()
    page.mouse.click(box["x"] + 40, box["y"] + box["height"] - 200)  # keys go to the page
    page.keyboard.press("Control+z")
    wait_for(lambda: carry_app.scene.payload.box_m == box0, 10, "Ctrl+Z")
    box = gui_row(page, "size z (m)").locator("input:not([type=hidden])").first
    wait_for(lambda: box.input_value() == f"{box0[2]:g}", 10, "the size box")


def test_a_step_added_and_removed_in_the_task_folder_replans_the_task(carry_app, carry_page):
    page = carry_page
    _type(page, "goal of a new step (x, z)", "0.15, 0.45")
    page.get_by_role("button", name="Add step", exact=True).click()
    wait_for(lambda: len(carry_app.scene.task) == 4, 10, "the added step")
    assert carry_app.wait_idle(120)
    out = carry_app.outcome
    assert out.error is not None or len(out.plan.task.steps) == 4
    wait_for(lambda: "0.150, 0.450" in _cells(page), 10, "the new step in the browser")
    # Any step can go: the old retreat (step 3), chosen in the step dropdown.
    steps = [dict(s) for s in carry_app.doc["task"]]
    gui_row(page, "step").locator("input:not([type=hidden])").first.click()
    page.get_by_role("option", name="3", exact=True).click()
    wait_for(lambda: carry_app.carry.step.value == "3", 10, "step 3 chosen")
    page.get_by_role("button", name="Remove step", exact=True).click()
    wait_for(lambda: len(carry_app.scene.task) == 3, 10, "the removed step")
    assert carry_app.doc["task"] == [*steps[:2], steps[3]]
    assert carry_app.wait_idle(120)
    assert len(carry_app.outcome.plan.task.steps) == 3
    page.keyboard.press("Escape")
    box = page.locator("canvas").first.bounding_box()
    page.mouse.click(box["x"] + 40, box["y"] + box["height"] - 200)  # keys go to the page
    page.keyboard.press("Control+z")
    wait_for(lambda: len(carry_app.scene.task) == 4, 10, "Ctrl+Z")
    page.keyboard.press("Control+z")
    wait_for(lambda: carry_app.doc["task"] == steps[:3], 10, "Ctrl+Z again")
    assert carry_app.wait_idle(120)


def test_a_part_chosen_in_the_browser_becomes_the_held_part(carry_app, carry_page, tmp_path):
    """Load part, then the browser's file chooser: a text file is refused by name; an STL
    box in millimetres becomes the held part (a mesh, the size the toast says) and the
    task is planned with it."""
    import trimesh

    page = carry_page
    bad = tmp_path / "notes.txt"
    bad.write_text("not a mesh")
    button = page.get_by_role("button", name="Load part", exact=True)
    with page.expect_file_chooser() as chooser:
        button.click()
    chooser.value.set_files(str(bad))
    page.get_by_text("Part not loaded").first.wait_for(timeout=10_000)
    assert carry_app.scene.payload.mesh is None
    part = tmp_path / "square part.stl"
    part.write_bytes(trimesh.creation.box(extents=(90.0, 90.0, 40.0)).export(file_type="stl"))
    wait_for(lambda: button.is_enabled(), 10, "the button to work again")
    with page.expect_file_chooser() as chooser:
        button.click()
    chooser.value.set_files(str(part))
    wait_for(lambda: carry_app.scene.payload.mesh is not None, 20, "the part on the server")
    page.get_by_text("Part loaded").first.wait_for(timeout=10_000)
    page.get_by_text("0.09 × 0.09 × 0.04 m", exact=False).first.wait_for(timeout=10_000)
    assert carry_app.wait_idle(120)
    out = carry_app.outcome
    assert out.plan is not None, out.error
    assert out.scene.payload is not None and out.scene.payload.mesh is not None
    assert any(s.held for s in out.plan.task.steps)


def test_pick_the_new_step_s_goal_takes_the_clicked_cell_s_centre(carry_app, carry_page):
    """The Task folder's pick button, then a click on the plane: the new step's goal box
    shows the centre of the cell under the mouse."""
    page, app = carry_page, carry_app
    client = list(app.server.get_clients().values())[-1]
    y = app.scene.plane_y_m
    aim_camera(app, client, np.array([0.55, y, 0.55]), np.array([0.0, -2.4, 0.0]))
    page.get_by_role("button", name="Pick the new step's goal", exact=True).click()
    target = np.array([0.1625, y, 0.60])
    box = page.locator("canvas").first.bounding_box()
    u, v = project(
        target,
        np.asarray(client.camera.position, dtype=float),
        np.asarray(client.camera.look_at, dtype=float),
        np.array([0.0, 0.0, 1.0]),
        float(client.camera.fov),
        (box["width"], box["height"]),
    )
    time.sleep(0.5)  # the click callback is registered with the browser
    page.mouse.click(box["x"] + u, box["y"] + v)
    goal = gui_row(page, "goal of a new step (x, z)").locator("input:not([type=hidden])").first
    wait_for(lambda: goal.input_value() != "0.15, 0.45", 10, "the picked goal")
    x, z = (float(t) for t in goal.input_value().split(","))
    g = app.scene.grid
    centre = g.centres_of(np.array([g.cell_of((x, z))]))[0]
    assert np.allclose((x, z), centre, atol=1e-5)  # a cell centre ...
    assert abs(x - 0.1625) <= g.dx and abs(z - 0.60) <= g.dz  # ... the one clicked
