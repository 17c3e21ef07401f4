"""The browser app's second first hour, on the server side: the path cell mark, the
plane's translucency, the closest pair drawn to be seen, the Whole robot preset."""

from __future__ import annotations

import numpy as np

from app.ui.scene_view import (
    CLOSEST_COLOUR,
    MARK_COLOUR,
    PLANE_ALPHA,
    camera_view,
    robot_bounds,
)


def test_the_path_cell_mark_follows_the_cell_in_the_plane_not_its_index(box_app):
    """Marked 5 cells before the goal on 20 x 20: on 40 x 40 the mark stays near the same
    point (not clamped onto the goal), and a scene switch resets the box with the mark."""
    app = box_app
    p = app.outcome.plan
    k = len(p.path_cells) - 5
    app.results.pick_cell(k)
    app.handles.path_cell.value = k
    app.results.pick_cell(k)
    where = p.path_xz_m[k].copy()
    assert app.set_grid(40) and app.wait_idle(30)
    q = app.outcome.plan
    with app._lock:
        app.results.show_chart(q)
    k2 = app.handles.path_cell.value
    assert k2 < len(q.path_cells) - 1  # not the goal
    assert np.linalg.norm(q.path_xz_m[k2] - where) <= 1.5 * max(q.grid.dx, q.grid.dz) * 2
    assert app.view.nodes["mark"].visible
    assert app.switch_scene("tight_gap") and app.wait_idle(30)
    assert app.handles.path_cell.value == 0 and not app.results.marked


def test_the_mark_and_the_closest_pair_do_not_share_a_hue():
    assert MARK_COLOUR != CLOSEST_COLOUR
    assert np.abs(np.array(MARK_COLOUR) - np.array(CLOSEST_COLOUR)).max() > 60


def test_the_plane_is_translucent_so_the_forearm_behind_it_shows(box_app):
    img = box_app.view.nodes["heat"].image
    assert img.shape[-1] == 4 and np.all(img[..., 3] == round(PLANE_ALPHA * 255))
    assert 0.5 <= PLANE_ALPHA < 0.9


def test_whole_robot_frames_both_arms_as_drawn(box_app):
    """The preset's box holds every collision primitive of the robot as drawn (the
    parked weld arm included), and the camera sees all of it."""
    app = box_app
    model = app.planner.robot.model
    cfg = app.view.robot_cfg
    assert cfg is not None
    lo, hi = robot_bounds(model, cfg)
    weld = [n for n in model.collision if n.startswith("weld")]
    assert weld, "the robot has a weld arm"
    world = model.link_poses(cfg)
    for link in weld + [n for n in model.collision if n.startswith("carry")]:
        p = world[link][:3, 3]
        assert np.all(p >= lo - 1e-9) and np.all(p <= hi + 1e-9), link
    position, look_at = app.camera_preset("Whole robot")
    # every corner of the box within the vertical field of view's cone from the camera
    from app.ui.scene_view import CAMERA_FOV_RAD

    view_dir = (look_at - position) / np.linalg.norm(look_at - position)
    for c in np.array(np.meshgrid(*zip(lo, hi, strict=True))).T.reshape(-1, 3):
        v = (c - position) / np.linalg.norm(c - position)
        assert np.degrees(np.arccos(np.clip(v @ view_dir, -1, 1))) < np.degrees(CAMERA_FOV_RAD) / 2
    np.testing.assert_allclose(
        camera_view("Whole robot", app.scene, np.stack([lo, hi]))[0], position
    )


def test_the_pinned_path_checkbox_hides_it_in_the_chart_too_and_costs_apart_are_named(box_app):
    app = box_app
    app.results.pin()
    h = app.handles
    n = len(app.outcome.plan.path_cells)
    assert f"pinned {n}" in h.chart.title
    h.show_pinned.value = False
    assert "pinned" not in h.chart.title  # the chart drops it with the 3-D path
    h.show_pinned.value = True
    assert "pinned" in h.chart.title
    # C changed with a plan pinned: the table says the costs are not comparable
    assert "different cost fields" not in h.result.content
    h.weights.weights[0].value = 2.5
    assert app.wait_idle(30)
    with app._lock:
        app.results.show_table()
    assert "different cost fields (weights" in h.result.content
