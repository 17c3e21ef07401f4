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
from browser_helpers import VIEWPORT, gui_row, shot, wait_for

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


def _cells(page: Any) -> list[str]:
    return page.get_by_role("cell").all_inner_texts()


def _part_pixels(img: np.ndarray) -> int:
    """Pixels within lighting of the part's colour (no obstacle, heat or robot colour
    is this green)."""
    rgb = np.asarray(PART_COLOUR, dtype=float)
    a = img.astype(float)
    ratio = a / np.maximum(a[..., 1:2], 1.0)
    want = rgb / rgb[1]
    return int((np.abs(ratio - want).max(axis=-1) < 0.12).sum())


def test_the_task_folder_lists_the_steps_and_playback_shows_the_step(carry_app, carry_page):
    page = carry_page
    assert carry_app.outcome.plan is not None and carry_app.outcome.plan.task is not None
    for folder in ("Payload", "Task"):
        wait_for(lambda f=folder: page.get_by_text(f, exact=True).count(), 20, folder)
    # the browser's table of steps (the panel scrolls: asked by content, not on screen)
    wait_for(lambda: {"pick", "place"} <= set(_cells(page)), 10, "the steps in the browser")
    bounds = carry_app.carry._bounds
    for k in range(3):
        t = (bounds[k] + bounds[k + 1]) / 2
        _type(page, "Time (s)", f"{t:.2f}")
        wait_for(lambda k=k: page.get_by_text(f"Step {k + 1} of 3").count(), 10, f"step {k + 1}")
    # Step 3: the part stays where it was placed; step 2: it rides in the cup.
    assert carry_app.carry._shown == ("placed",)
    _type(page, "Time (s)", f"{(bounds[1] + bounds[2]) / 2:.2f}")
    wait_for(lambda: carry_app.carry._shown == ("held",), 10, "the part in the cup")
    time.sleep(1.5)
    held = _part_pixels(shot(page, "carry_held"))
    assert held > 30, held  # drawn, in its own colour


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
    page.get_by_role("button", name="Remove last step", exact=True).click()
    wait_for(lambda: len(carry_app.scene.task) == 3, 10, "the removed step")
    assert carry_app.wait_idle(120)
    assert len(carry_app.outcome.plan.task.steps) == 3
