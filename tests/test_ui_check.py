"""The browser app and the 3-D check: a plan is shown at once, certified in the
background by coal, and what the certificate found is shown (Result row, chart over
time, the closest pair during playback); a refused motion is never played or exported."""

from __future__ import annotations

import asyncio
import dataclasses

import numpy as np
import pytest
from scripted_client import connected_tab
from test_ui_server import start_app

from app.errors import NarrowspaceError
from app.motion.certify import Certifier
from app.ui.app import NarrowspaceApp


@pytest.fixture
def app(free_port):
    a = start_app(free_port())
    yield a
    a.stop()


def test_the_motion_shown_is_certified_and_the_panel_says_by_what(app):
    """After the first plan settles, its motion carries a passed coal certificate; the
    Result row names the clearance, the closest pair and when, and the chart over time
    holds every checked sample with the margin."""
    p = app.outcome.plan
    c = p.certificate
    assert c is not None and c.ok and p.trajectory is not None
    text = app.results.handles.result.content
    a, b = c.pair
    assert f"| 3-D check (coal) | ✓ {c.min_clearance_m * 1e3:.1f} mm, {a} – {b} at" in text
    assert "| arm clearance (plane model) |" in text
    chart = app.results.handles.check_chart
    assert chart.visible and "clear" in chart.title
    t, mm, margin = chart.data
    np.testing.assert_array_equal(t, c.time_s)
    np.testing.assert_allclose(mm, c.clearance_m * 1e3)
    assert (margin == c.margin_m * 1e3).all() and mm.min() >= margin[0] - 1e-6


def test_a_replan_is_shown_before_its_check_and_then_certified(app, monkeypatch):
    """The plan of a motion not checked yet reaches the screen uncertified
    ("checking…"); the worker's second publish brings the certificate for the same
    trajectory (playback goes on). (A motion already checked among the same obstacles
    comes with its certificate at once: tests/test_ui_publish.py.)"""
    app.planner._certs.clear()  # no motion is known to be checked
    seen: list[tuple[object, object]] = []
    publish = app._publish

    def spy(out):
        p = out.plan
        seen.append((None if p is None else p.trajectory, None if p is None else p.certificate))
        if p is not None and p.certificate is None:
            seen.append(("text", app.results.handles.result.content))
        publish(out)
        if p is not None and p.certificate is None:
            seen.append(("after", app.results.handles.result.content))

    monkeypatch.setattr(app.worker, "_publish", spy)
    app.weights.handles.weights[0].value = 7.5
    assert app.wait_idle(20)
    first, second = seen[0], seen[-1]
    assert first[1] is None and first[0] is not None
    assert "checking…" in dict(seen[1:3])["after"]
    assert second[0] is first[0] and second[1] is not None and second[1].ok
    assert app.playback.certificate is second[1]


def test_playback_draws_the_closest_pair_of_the_moment(app):
    """Scrubbing to the certificate's closest moment draws the red segment between
    that sample's closest points and a label with its distance and pair; the View
    toggle hides it."""
    c = app.outcome.plan.certificate
    s = int(np.argmin(c.clearance_m))
    app.playback.scrub(float(c.time_s[s]))
    seg, label = app.view.nodes["closest"], app.view.nodes["closest_label"]
    assert seg.visible and label.visible
    shown = int(np.clip(np.searchsorted(c.time_s, app.playback.t_s), 0, c.samples - 1))
    np.testing.assert_allclose(np.asarray(seg.points)[0], c.points_m[shown], atol=1e-6)
    a, b = c.pair_names[int(c.sample_pair[shown])]
    assert label.text == f"{c.clearance_m[shown] * 1e3:.1f} mm {a} – {b}"
    # The points are a real closest pair: as far apart as the distance says.
    d = float(np.linalg.norm(c.points_m[shown][0] - c.points_m[shown][1]))
    assert d == pytest.approx(c.clearance_m[shown], abs=1e-6)
    for bead, point in zip(("closest_a", "closest_b"), c.points_m[shown], strict=True):
        node = app.view.nodes[bead]
        assert node.visible
        np.testing.assert_allclose(node.position, point, atol=1e-6)
    app.display.handles.show_closest.value = False
    assert not seg.visible and not label.visible and not app.view.nodes["closest_a"].visible


def test_the_arm_slab_is_drawn_on_demand(app):
    """View > Arm slab draws the wire box of the y range the arm occupies."""
    assert "slab" not in app.view.nodes
    app.display.handles.show_slab.value = True
    y0, y1 = app.planner.slab(app.scene)
    pts = np.asarray(app.view.nodes["slab"].points).reshape(-1, 3)
    assert pts[:, 1].min() == pytest.approx(y0) and pts[:, 1].max() == pytest.approx(y1)
    app.display.handles.show_slab.value = False
    assert "slab" not in app.view.nodes


def test_shadows_start_off_for_every_tab_and_view_turns_them_on(app):
    """A new tab gets the lights without shadows (software rendering pays for them in
    every frame); View > Shadows sends them on to every tab, and off again."""

    async def walk() -> None:
        tab = await connected_tab(app)
        try:
            assert tab.lights and tab.lights[-1] == (True, False)
            app.display.handles.shadows.value = True
            await tab.wait_for(lambda: tab.lights[-1] == (True, True), 10, "shadows on")
            app.display.handles.shadows.value = False
            await tab.wait_for(lambda: tab.lights[-1] == (True, False), 10, "shadows off")
        finally:
            await tab.close()

    asyncio.run(walk())


def test_a_motion_the_3d_check_refuses_is_not_played_or_exported(free_port, monkeypatch):
    """A certificate that fails (forced here: the in-plane model is conservative, so the
    shipped scenes never fail it) takes the trajectory away: the arm rests, the panel
    says what the check found, and Export trajectory refuses."""
    real = Certifier.certify

    def failing(self, q, times_s, margin_m=0.0):
        c = real(self, q, times_s, margin_m)
        return dataclasses.replace(c, ok=False, min_clearance_m=-0.002)

    monkeypatch.setattr(Certifier, "certify", failing)
    app = start_app(free_port())
    try:
        p = app.outcome.plan
        assert p.trajectory is None and p.certificate is not None and not p.certificate.ok
        assert "✗ refused: overlap 2.0 mm" in app.results.handles.result.content
        assert app.playback.traj is None and app.playback.handles.play.disabled
        assert "REFUSED" in app.results.handles.check_chart.title
        with pytest.raises(NarrowspaceError, match="3-D check"):
            app.export_bytes("trajectory")
    finally:
        app.stop()


def test_a_first_run_opens_the_page_at_once_and_plans_while_compiling(free_port, monkeypatch):
    """With no compiled kernels (simulated: the cache reads as cold, the background
    compile is recorded instead of started) the page answers and says it is compiling,
    the robot is hidden rather than drawn in an unchecked pose, and the first plan comes
    from the kernels run as Python, certified, without waiting for the compile."""
    import urllib.request

    import app.tools.kernels as kernels
    from app import jit

    started: list[bool] = []
    cold = [True]
    monkeypatch.setattr(kernels, "cache_is_warm", lambda: not cold[0])
    monkeypatch.setattr(kernels, "compile_in_background", lambda: started.append(True))
    app = NarrowspaceApp(None, "127.0.0.1", free_port())
    try:
        app.start()
        with urllib.request.urlopen(app.url, timeout=10) as r:
            assert r.status == 200
        assert app.wait_idle(120)
        assert started and not app.compiling and jit.running_as_python()
        assert app.outcome.plan is not None and app.outcome.plan.certificate.ok
        assert app.view.urdf_vis.show_visual
        cold[0] = False  # the compile is done: the next kernel call loads it
        assert not jit.running_as_python()
    finally:
        jit.run_as_python(False)
        app.stop()


def test_the_panel_says_when_the_motion_ends_at_a_cell_centre(app):
    """A goal point the arm cannot reach clear (at the edge of its cell, by the front
    wall) is served by its cell's centre, and the Result panel says so and by how much."""
    assert app.edit(lambda d: d.__setitem__("goal", [0.1495, 0.7075]))
    assert app.wait_idle(20)
    p = app.outcome.plan
    assert p.trajectory is not None and p.endpoint_offsets_m[1] > 0
    want = f"the motion ends {p.endpoint_offsets_m[1] * 1e3:.1f} mm from the requested goal"
    assert want in app.results.handles.result.content
