"""What a replan sends to the page: only what it changed, the Result panel first.

Counted on the server (every message the viser server queues, tests/message_tap.py)
and, for the order, as a scripted tab receives the websocket frames."""

from __future__ import annotations

import asyncio
from typing import Any

import imageio.v3 as iio
import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from message_tap import MessageTap
from scripted_client import connected_tab

from app.ui.heat import png_bytes

NEW_NODE_TYPES = ("LineSegmentsMessage", "ImageMessage", "RemoveSceneNodeMessage")


def _tap(app: Any) -> MessageTap:
    tap = getattr(app, "_test_tap", None)
    if tap is None:
        tap = app._test_tap = MessageTap.of(app.server)
    tap.clear()
    return tap


def _weight_pair_keeping_path(app: Any) -> tuple[float, float]:
    """Two weights of obstacle 0, the second in force now, that plan the same path
    (both plans done, so the motion of that path is checked and cached)."""
    w = app.weights.handles.weights[0]
    for step in (0.1, -0.1, 0.05, -0.05, 0.02, -0.02):
        v0 = float(w.value)
        before = app.outcome.plan.path_cells.copy()
        v1 = round(v0 + step, 4)
        w.value = v1
        assert app.wait_idle(30)
        p = app.outcome.plan
        assert p.scene.obstacles[0].weight == v1
        if np.array_equal(p.path_cells, before):
            return v0, v1
    raise AssertionError("no small weight change kept the path")


def test_a_weight_change_that_keeps_the_path_sends_no_new_nodes(box_app):
    """The path's and the cup's nodes stay (nothing removed, nothing added), the heat
    map is one texture update, the Result table one update, and no second publish
    re-sends the 3-D check the planner already had."""
    app = box_app
    v0, _ = _weight_pair_keeping_path(app)
    path = app.outcome.plan.path_cells.copy()
    tap = _tap(app)
    published = app.worker.published
    app.weights.handles.weights[0].value = v0  # back: the same path, another field
    assert app.wait_idle(30)
    publishes = app.worker.published - published
    p = app.outcome.plan
    assert np.array_equal(p.path_cells, path)
    assert p.certificate is not None and p.certificate.ok
    types, names = tap.types(), tap.names()
    assert not any(types[t] for t in NEW_NODE_TYPES), tap.summary()
    assert "/plane/path" not in names and "/plane/cup" not in names, tap.summary()
    assert names.count("/plane/heat") == 1, tap.summary()
    result = app.results.handles.result
    # one table per publish: the plan, and when its path came from the cached cost-to-go
    # the A* expansions filled in; the 3-D check is known, so no publish re-sends it
    assert 1 <= publishes <= 2 and names.count(result._impl.uuid) == publishes, tap.summary()
    assert "✓" in result.content
    assert "SetSceneNodeVisibilityMessage" not in types, tap.summary()  # no flicker


def test_publishing_the_same_outcome_again_sends_nothing(box_app):
    """Nothing the page already has is sent again: heat map, paths, charts, table,
    playback state and the closest pair all compare before sending."""
    app = box_app
    tap = _tap(app)
    with app.lock:
        app._publish_new(app.outcome)
    assert sum(tap.types().values()) == 0, tap.summary()


def test_a_new_path_moves_the_points_of_the_path_node(box_app):
    """A weight change that moves the path updates the path node's points in place:
    the page builds no new line object."""
    app = box_app
    tap = _tap(app)
    before = app.outcome.plan.path_cells.copy()
    w = app.weights.handles.weights[0]
    for value in (0.1, 10.0, 3.0):
        w.value = value
        assert app.wait_idle(30)
        if not np.array_equal(app.outcome.plan.path_cells, before):
            break
    else:
        raise AssertionError("no weight moved the path")
    names, types = tap.names(), tap.types()
    assert "/plane/path" in names
    assert types["RemoveSceneNodeMessage"] == 0 and types["LineSegmentsMessage"] == 0, tap.summary()


def test_the_result_panel_reaches_the_tab_before_the_3d_drawing(box_app):
    """The Result table's update comes in a websocket frame with no 3-D message in it
    (the page applies such a frame at once, not with its next 3-D frame), before the
    heat map's."""
    app = box_app
    uuid = app.results.handles.result._impl.uuid

    async def scenario() -> list[list[tuple[str, str]]]:
        c = await connected_tab(app)
        try:
            c.frames.clear()
            w = app.weights.handles.weights[0]
            w.value = round(float(w.value) + 0.3, 4)
            assert app.wait_idle(30)
            await c.wait_for(
                lambda: any(n == "/plane/heat" for f in c.frames for _, n in f), 10, "the heat map"
            )
            return list(c.frames)
        finally:
            await c.close()

    frames = asyncio.run(scenario())
    table = next(i for i, f in enumerate(frames) if any(n == uuid for _, n in f))
    heat = next(i for i, f in enumerate(frames) if any(n == "/plane/heat" for _, n in f))
    assert table < heat, frames
    assert all(t.startswith("Gui") for t, _ in frames[table]), frames[table]


@given(arrays(np.uint8, st.tuples(st.integers(1, 40), st.integers(1, 40), st.just(4))))
def test_the_heat_maps_png_decodes_to_its_image(rgba):
    """Our PNG encoder is lossless: any RGBA image decodes back bit for bit."""
    assert np.array_equal(iio.imread(png_bytes(rgba)), rgba)
