"""The second first hour (real CAD files, fast typing, seeing the check), each checked in
real Chromium."""

from __future__ import annotations

import time

import pytest
from browser_helpers import gui_row, wait_for

pytestmark = pytest.mark.e2e

BOX = "input:not([type=hidden]):not([type=checkbox])"


def toast_texts(page) -> list[str]:
    return [t.strip() for t in page.locator(".mantine-Notification-root").all_inner_texts()]


def test_a_weight_typed_fast_past_the_slider_is_never_clamped_without_a_word(app, page):
    """25 typed and Tab at once: either 25 is in force, or the browser's clamp to 10
    (before 25 was sent) is reported and the slider widened so that 25 can be typed."""
    name = app.scene.obstacles[0].name
    box = gui_row(page, name).locator(BOX).first
    box.click()
    box.press("Control+a")
    box.type("25", delay=0)
    box.press("Tab")
    wait_for(
        lambda: (
            app.scene.obstacles[0].weight in (10.0, 25.0)
            and not app.entries.pending("obstacles[0].weight")
        ),
        15,
        "the review",
    )
    time.sleep(0.5)
    weight = app.scene.obstacles[0].weight
    texts = " ".join(toast_texts(page))
    print("typed fast: weight", weight, "|", texts[:200])
    if weight == 10.0:
        assert "At the slider's end" in texts and "type it again" in texts, texts
        box.click()
        box.press("Control+a")
        box.type("25", delay=0)
        box.press("Tab")
        wait_for(lambda: app.scene.obstacles[0].weight == 25.0, 10, "25 typed again")
    else:
        assert "Beyond the slider" in texts, texts


def test_a_superseded_requests_failure_is_not_left_beside_the_plan(app, page):
    """Typing 100 into Grid cells plans 1 (refused or no path) on the way: once 100's plan
    is shown, no "No path" / "Change refused"-for-1 toast is left on screen."""
    box = gui_row(page, "Grid cells (x)").locator(BOX).first
    box.click()
    box.press("Control+a")
    box.type("30", delay=80)
    box.press("Tab")
    wait_for(lambda: app.scene.shape[0] == 30, 15, "the grid on the server")
    assert app.wait_idle(30) and app.outcome.plan is not None
    time.sleep(1.0)
    texts = toast_texts(page)
    assert not any(t.startswith("No path") for t in texts), texts


def test_the_same_message_twice_is_one_toast(app, page):
    app.notify(None, "Same title", "the very same body")
    app.notify(None, "Same title", "the very same body")
    wait_for(lambda: any("the very same body" in t for t in toast_texts(page)), 10, "the toast")
    time.sleep(0.5)
    assert sum("the very same body" in t for t in toast_texts(page)) == 1


def test_undo_after_delete_brings_the_rectangle_back(app, page):
    """Add rectangle, Delete obstacle, Undo: the rectangle is back; Undo again removes it."""
    n = len(app.scene.obstacles)
    if not page.get_by_role("button", name="Add rectangle", exact=True).is_visible():
        page.get_by_text("Editor", exact=True).click()

    def click(name: str) -> None:
        page.get_by_role("button", name=name, exact=True).click()

    click("Add rectangle")
    wait_for(lambda: len(app.scene.obstacles) == n + 1, 10, "the new rectangle")
    added = app.scene.obstacles[-1]
    wait_for(lambda: app.editor.selected == n, 10, "the new rectangle selected")
    click("Delete obstacle")
    wait_for(lambda: len(app.scene.obstacles) == n, 10, "the rectangle deleted")
    click("Undo")
    wait_for(lambda: len(app.scene.obstacles) == n + 1, 10, "the rectangle back")
    assert app.scene.obstacles[-1] == added
    click("Undo")
    wait_for(lambda: len(app.scene.obstacles) == n, 10, "the add undone")


def test_letters_in_an_editor_number_box_are_refused_by_name_and_the_value_comes_back(app, page):
    """As in the C box: "abc" typed into Weight ω (and a corner) is named in a
    notification and the box shows the value in force again."""
    from app.ui import controls

    if not page.get_by_role("button", name="Add rectangle", exact=True).is_visible():
        page.get_by_text("Editor", exact=True).click()
    gui_row(page, "Obstacle").locator("input").first.click()
    option = controls.obstacle_option(0, app.scene.obstacles[0].name)
    page.get_by_role("option", name=option, exact=True).click()
    wait_for(lambda: app.editor.selected == 0, 10, "obstacle 1 selected")
    for label, key in (("Weight ω", "obstacles[0].weight"), ("x max (m)", "obstacles[0].rect[2]")):
        box = gui_row(page, label).locator(BOX).first
        before = box.input_value()
        box.click()
        box.press("Control+a")
        box.type("abc", delay=60)
        box.press("Tab")
        wait_for(
            lambda k=key: any(f"{k}: must be a number, got 'abc'" in t for t in toast_texts(page)),
            15,
            f"the refusal of {label}",
        )
        wait_for(lambda b=box, v=before: b.input_value() == v, 10, f"{label} restored")
    assert app.scene.obstacles[0].weight == 5.0
