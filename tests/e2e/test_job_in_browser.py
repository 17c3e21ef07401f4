"""The robot's whole job in real headless Chromium (scenes/weld_job.yaml): the Task
folder lists each step with its arm, the seams are drawn, playback moves both arms (each
in its own segments, the other one held), the Result panel checks each motion in 3-D,
and a seam's torch angle typed into the Weld folder at a person's speed replans the job."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from browser_helpers import VIEWPORT, aim_camera, gui_row, shot, wait_for

from app.scene import builtin_scenes

pytestmark = pytest.mark.e2e

SCENE = builtin_scenes()["weld_job"]
SEAM, ANGLE_DEG = "fixture line", -10.0
"""The seam whose torch angle is typed, and the angle (the job plans at it)."""


@pytest.fixture(scope="module")
def job_app(free_port: Callable[[], int]) -> Iterator[Any]:
    from app.ui.app import NarrowspaceApp

    a = NarrowspaceApp(SCENE, "127.0.0.1", free_port(), autoplay=False).start()
    try:
        assert a.wait_idle(300)
        yield a
    finally:
        a.stop()


@pytest.fixture(scope="module")
def job_page(browser: Any, job_app: Any) -> Iterator[Any]:
    ctx = browser.new_context(viewport=VIEWPORT)
    page = ctx.new_page()
    page.goto(job_app.url)
    page.wait_for_selector("canvas", timeout=30_000)
    page.get_by_text("Export trajectory").wait_for(timeout=30_000)
    wait_for(lambda: job_app.server.get_clients(), 20, "the tab's websocket")
    yield page
    ctx.close()


def _cells(page: Any) -> list[str]:
    return page.get_by_role("cell").all_inner_texts()


def _scrub(app: Any, t_s: float) -> None:
    """Move the Time slider as a drag does (its callbacks run); the page shows the rest."""
    from app.ui.controls import set_value

    set_value(app.playback.handles.time_s, round(float(t_s), 2))
    wait_for(lambda: abs(app.playback.t_s - round(float(t_s), 2)) < 1e-6, 10, "the scrub")


def _joints(app: Any, names: tuple[str, ...]) -> np.ndarray:
    """The drawn robot's values of these joints (what was sent to the browser)."""
    drawn = app.view.urdf_vis.get_actuated_joint_names()
    cfg = app.view.robot_cfg
    return np.array([cfg[drawn.index(n)] for n in names])


def _inside(seg: Any, f: float) -> float:
    return seg.start_s + f * (seg.end_s - seg.start_s)


def test_the_job_plays_both_arms_and_a_typed_torch_angle_replans_it(job_app, job_page):
    app, page = job_app, job_page
    out = app.outcome
    assert out is not None and out.plan is not None, out.error if out else "no outcome"
    segs = app.playback.segments
    groups = {s.group for s in segs}
    assert {"carry_arm", "weld_arm"} <= groups, groups
    # The Task folder lists every step with its arm; the Result panel each motion's check.
    wait_for(lambda: {"carry", "weld"} <= set(_cells(page)), 20, "the steps' arms")
    wait_for(lambda: any(c.startswith("✓") for c in _cells(page)), 20, "the motions' checks")
    assert all(s.certificate is not None and s.certificate.ok for s in segs)
    # Both arms move, each in its own segments, while the other one holds its pose.
    by_arm = {g: [s for s in segs if s.group == g and s.end_s - s.start_s > 0.2] for g in groups}
    for group, moving in by_arm.items():
        seg = max(moving, key=lambda s: s.end_s - s.start_s)
        held = tuple(seg.other_joints)
        _scrub(app, _inside(seg, 0.2))
        q0, h0 = _joints(app, seg.joint_names), _joints(app, held)
        img0 = shot(page, f"job_{group}_a")
        _scrub(app, _inside(seg, 0.8))
        q1, h1 = _joints(app, seg.joint_names), _joints(app, held)
        img1 = shot(page, f"job_{group}_b")
        assert np.abs(q1 - q0).max() > 0.01, (group, q0, q1)  # this arm moved
        assert np.allclose(h0, h1), group  # the other one held
        assert np.allclose(h0, [seg.other_joints[n] for n in held])
        changed = (np.abs(img1.astype(int) - img0.astype(int)).max(axis=2) > 30).mean()
        assert changed > 0.0005, (group, changed)  # and the browser drew it moving
    # Play: the time runs on in the browser's slider.
    page.get_by_role("button", name="Play", exact=True).click()
    wait_for(lambda: app.playback.playing, 10, "playing")
    t0 = app.playback.t_s
    wait_for(lambda: app.playback.t_s > t0 + 0.5, 20, "the time to run on")
    page.get_by_role("button", name="Pause", exact=True).click()
    wait_for(lambda: not app.playback.playing, 10, "paused")
    # A torch angle typed at a person's speed into one seam's box: the job is replanned
    # (each keystroke a request, the newest wins) and the Result follows.
    before_cells = _cells(page)
    before = app.outcome.request_id
    angle = app.scene.weld.seam(SEAM).torch_angle_deg
    gui_row(page, "seam").locator("input:not([type=hidden])").first.click()
    page.get_by_role("option", name=SEAM, exact=True).click()
    wait_for(lambda: app.weld.handles.seam.value == SEAM, 10, "the seam chosen")
    page.keyboard.press("Escape")
    box = gui_row(page, "torch angle (deg)").locator("input:not([type=hidden])").first
    wait_for(lambda: box.input_value() == f"{angle:g}", 10, "the seam's own angle shown")
    box.click()
    box.press("Control+a")
    box.type(f"{ANGLE_DEG:g}", delay=150)
    box.press("Tab")
    wait_for(lambda: app.scene.weld.seam(SEAM).torch_angle_deg == ANGLE_DEG, 20, "the angle")
    assert app.wait_idle(300)
    out = app.outcome
    assert out.request_id > before
    assert out.plan is not None, out.error
    assert out.scene.weld.seam(SEAM).torch_angle_deg == ANGLE_DEG
    assert app.scene.weld.torch_angle_deg == out.scene.weld.torch_angle_deg  # the default kept
    weld = [s for s in out.plan.task.segments if s.kind == "weld" and s.seam.name == SEAM]
    assert weld and weld[0].tool_angle_rad == pytest.approx(np.radians(ANGLE_DEG))
    wait_for(lambda: _cells(page) != before_cells, 20, "the Result to follow the new plan")
    # Ctrl+Z puts the angle back.
    canvas = page.locator("canvas").first.bounding_box()
    page.mouse.click(canvas["x"] + 40, canvas["y"] + canvas["height"] - 200)
    page.keyboard.press("Control+z")
    wait_for(lambda: app.scene.weld.seam(SEAM).torch_angle_deg == angle, 10, "Ctrl+Z")
    assert app.wait_idle(300)
    # A look at the whole job mid-weld: both arms, the seams, the plane at the weld arm.
    weld = max(by_arm["weld_arm"], key=lambda s: s.end_s - s.start_s)
    _scrub(app, _inside(weld, 0.5))
    client = list(app.server.get_clients().values())[-1]
    tool = weld.tool_xyz_m[len(weld.tool_xyz_m) // 2]
    aim_camera(app, client, np.asarray(tool) + [0.25, 0.0, 0.1], np.array([0.9, -1.8, 0.8]))
    time.sleep(1.5)
    shot(page, "job_mid_weld")
