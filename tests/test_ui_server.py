"""Headless tests of the browser app: drive the GUI handles from Python, no browser."""

from __future__ import annotations

import json
import re
import threading
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from app.scene import default_scene_path, parse_scene, parse_scene_text, read_scene_document
from app.ui.app import NarrowspaceApp, _is_loopback
from app.ui.scene_view import heat_image
from app.ui.state import Outcome, PlanWorker


def start_app(port: int, scene_path: str | None = None) -> NarrowspaceApp:
    app = NarrowspaceApp(scene_path, "127.0.0.1", port).start()
    assert app.wait_idle(30), "the first plan did not finish"
    return app


@pytest.fixture
def app(free_port):
    a = start_app(free_port())
    yield a
    a.stop()


def ray_at(app: NarrowspaceApp, cell: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """A view ray from in front of the plane through a cell's centre."""
    s = app.scene
    x, z = s.grid.centres_of(np.array([cell]))[0]
    origin = np.array([x + 0.1, s.plane_y_m - 2.0, z + 0.3])
    target = np.array([x, s.plane_y_m, z])
    return origin, (target - origin) / np.linalg.norm(target - origin)


def free_cell(app: NarrowspaceApp, avoid: tuple[int, int]) -> tuple[int, int]:
    """A free cell (and arm-feasible when the plan has a feasibility map) near the start."""
    p = app.outcome.plan
    ok = ~p.blocked
    cells = np.argwhere(ok)
    d = np.abs(cells - np.array(p.start_cell)).sum(axis=1)
    for k in np.argsort(d):
        c = (int(cells[k][0]), int(cells[k][1]))
        if c != avoid and c != p.start_cell and d[k] >= 2:
            return c
    raise AssertionError("no free cell")


def test_first_plan_is_published_with_result_text(app):
    """On start the default scene is planned and the Result panel shows its metrics."""
    out = app.outcome
    assert out is not None and out.plan is not None and out.error is None
    text = app.handles.result.content
    assert f"| expansions | {out.plan.expansions} |" in text
    assert "path cells" in text and "plan time" in text
    assert app.view.nodes["path"].visible
    assert [s.label for s in app.handles.weights.weights] == [o.name for o in app.scene.obstacles]


def test_weight_slider_replans_and_changes_export(app):
    """Moving an obstacle's weight slider replans; the trajectory export changes."""
    _, before = app.export_bytes("trajectory")
    app.handles.weights.weights[0].value = 9.5
    assert app.wait_idle(10)
    p = app.outcome.plan
    assert p.scene.obstacles[0].weight == 9.5
    _, after = app.export_bytes("trajectory")
    assert json.loads(after)["plan"]["weights"][app.scene.obstacles[0].name] == 9.5
    assert before != after


def test_weight_hints_say_what_the_formula_does_and_the_weighting_switches_it(app):
    """Under the paper's divide a larger weight lets the path closer (the hint says so);
    the Weighting dropdown switches to multiply, where it keeps the path away."""
    w = app.handles.weights
    assert app.scene.cost.weighting == "divide"
    assert all("cheaper" in s.hint and "closer" in s.hint for s in w.weights)
    w.weighting.value = next(t for t in w.weighting.options if t.startswith("multiply"))
    assert app.wait_idle(10)
    assert app.outcome.plan.scene.cost.weighting == "multiply"
    assert all("dearer" in s.hint and "further away" in s.hint for s in w.weights)
    _, data = app.export_bytes("trajectory")
    assert json.loads(data)["plan"]["weighting"] == "multiply"
    _, scene_yaml = app.export_bytes("scene")
    assert yaml.safe_load(scene_yaml)["cost"]["weighting"] == "multiply"


def test_planner_controls_reach_the_plan(app):
    """Method, connectivity, epsilon and grid controls each end up in the planned scene."""
    h = app.handles
    h.method.value = "uniform"
    h.connectivity.value = "8"
    h.epsilon.value = 2.0
    h.grid_n.value = 40
    assert app.wait_idle(20)
    s = app.outcome.plan.scene
    assert (s.cost.method, s.search.connectivity, s.search.heuristic_weight) == ("uniform", 8, 2.0)
    assert s.shape[0] == 40
    assert app.outcome.plan.cost_field.shape[0] == 40


def test_manual_c_and_auto_c(app):
    """Unticking Auto C plans with the box's C; ticking it again goes back to auto."""
    w = app.handles.weights
    w.auto_c.value = False
    w.c_value.value = "50"
    assert app.wait_idle(10)
    assert app.outcome.plan.C_used == pytest.approx(50.0)
    w.auto_c.value = True
    assert app.wait_idle(10)
    assert app.scene.cost.C is None


def test_bad_value_is_refused_and_keeps_the_previous_state(app):
    """An invalid C is refused with a notification naming the key; the plan is kept."""
    w = app.handles.weights
    w.auto_c.value = False
    w.c_value.value = "30"
    assert app.wait_idle(10)
    good_plan = app.outcome.plan
    w.c_value.value = "-5"
    assert app.wait_idle(10)
    app.entries.flush()  # the review that runs once the typing pauses
    assert app.notifications[-1][0] == "Change refused"
    assert "cost.C" in app.notifications[-1][1]
    assert app.scene.cost.C == 30.0
    assert w.c_value.value == "30"  # the control snapped back
    assert app.outcome.plan is good_plan


def test_letters_in_the_c_box_are_refused_and_the_box_shows_the_c_in_force(app):
    """Typing abc into C (which once blanked the box without a word): a refusal naming
    cost.C and the text, once the typing pauses, and the box shows the C in force."""
    w = app.handles.weights
    w.auto_c.value = False
    w.c_value.value = "12"
    assert app.wait_idle(10)
    n = len(app.notifications)
    w.c_value.value = "abc"
    assert len(app.notifications) == n and w.c_value.value == "abc"  # still typing
    assert app.entries.pending("cost.C")
    app.entries.flush()
    title, body = app.notifications[-1]
    assert title == "Change refused" and body.startswith("cost.C:") and "'abc'" in body
    assert w.c_value.value == "12" and app.scene.cost.C == 12.0


def test_a_c_below_auto_c_is_used_and_the_user_is_told(app):
    """C = 0.5 makes some G < 1: it is in force (the user may want it), with a note."""
    w = app.handles.weights
    auto = app.outcome.plan.C_used
    w.auto_c.value = False
    w.c_value.value = "0.5"
    assert app.wait_idle(10)
    app.entries.flush()
    assert app.outcome.plan.C_used == 0.5
    title, body = app.notifications[-1]
    assert title == "C below Auto C" and f"{auto:.4g}" in body and "G >= 1" in body
    G = app.outcome.plan.cost_field
    assert f"{np.min(G[np.isfinite(G)]):.3g}" in body


def test_a_typed_weight_beyond_the_slider_is_in_force_and_widens_it(app):
    """25 typed into a weight box (range 0.1 to 10): 25 is planned and exported, the
    slider spans 0.1 to 25, and a notification says so; dragging back narrows it."""
    slider = app.handles.weights.weights[0]
    slider.value = 2.0  # the box sends each keystroke: 2, then 25
    slider.value = 25.0
    assert slider.max == 25.0  # widened at once: leaving the box must not clamp it
    assert app.wait_idle(10)
    app.entries.flush()
    assert app.scene.obstacles[0].weight == 25.0 and slider.value == 25.0
    assert slider.max == 25.0
    title, body = app.notifications[-1]
    assert title == "Beyond the slider" and "25" in body and "0.1 to 25" in body
    _, data = app.export_bytes("trajectory")
    assert json.loads(data)["plan"]["weights"][app.scene.obstacles[0].name] == 25.0
    slider.value = 4.0
    app.entries.flush()
    assert slider.max == 10.0 and app.scene.obstacles[0].weight == 4.0


def test_a_refused_weight_waits_for_the_typing_then_a_clamp_is_reported(app):
    """Typing 0.5 sends 0 first: not refused at once (the box would snap back under the
    user's fingers). -2 then a blur, which clamps to the slider's end: the -2 is named as
    refused and 0.1 is in force; 0 then 0.1 may be typing, and is not reported."""
    slider = app.handles.weights.weights[1]
    n = len(app.notifications)
    slider.value = 0.0
    assert len(app.notifications) == n and app.entries.pending("obstacles[1].weight")
    slider.value = 0.5
    assert app.wait_idle(10)
    app.entries.flush()
    assert app.scene.obstacles[1].weight == 0.5 and len(app.notifications) == n
    slider.value = -2.0
    slider.value = 0.1  # the browser's clamp when the box loses focus
    assert app.wait_idle(10)
    app.entries.flush()
    title, body = app.notifications[-1]
    assert title == "Value clamped" and "-2.0" in body and "0.1" in body
    assert "obstacles[1].weight" in body and app.scene.obstacles[1].weight == 0.1
    n = len(app.notifications)
    slider.value = 3.0
    slider.value = 0.0
    slider.value = 0.1  # typing 0.1 sends 0 first: the same values, but no clamp
    app.entries.flush()
    assert len(app.notifications) == n and app.scene.obstacles[1].weight == 0.1


def test_a_weight_refused_for_good_is_named_and_the_slider_shows_the_value_in_force(app):
    slider = app.handles.weights.weights[2]
    good = app.scene.obstacles[2].weight
    slider.value = -3.0
    app.entries.flush()
    title, body = app.notifications[-1]
    assert title == "Change refused" and body.startswith("obstacles[2].weight:")
    assert slider.value == good and app.scene.obstacles[2].weight == good


def test_typed_epsilon_and_speed_beyond_their_sliders(app):
    """The same rule for every number box: epsilon 7 (slider 1 to 5) is in force and
    widens; speed 0 is refused and the box shows the speed in force."""
    h = app.handles
    h.epsilon.value = 7.0
    assert app.wait_idle(10)
    app.entries.flush()
    assert app.scene.search.heuristic_weight == 7.0 and h.epsilon.max == 7.0
    assert app.notifications[-1][0] == "Beyond the slider"
    h.speed.value = 0.0
    app.entries.flush()
    assert app.notifications[-1][0] == "Change refused" and "speed" in app.notifications[-1][1]
    assert h.speed.value == 1.0 and app.playback.speed == 1.0


def test_click_on_a_free_cell_sets_the_start(app):
    """A pick ray through a free cell's centre makes that cell the start."""
    cell = free_cell(app, app.outcome.plan.goal_cell)
    origin, direction = ray_at(app, cell)
    assert app.picking.click_endpoint("start", origin, direction)
    assert app.wait_idle(10)
    assert app.outcome.plan.start_cell == cell
    assert app.scene.start.cell_in(app.scene.grid) == cell
    assert f"start: cell ({cell[0]}, {cell[1]})" in app.handles.endpoints.content


def test_click_on_an_obstacle_is_refused(app):
    """A click on an obstacle cell is refused, says which obstacle, and changes nothing."""
    p = app.outcome.plan
    cell = tuple(int(v) for v in np.argwhere(p.geometry.masks[0])[0])
    doc_before = yaml.safe_dump(app.doc)
    origin, direction = ray_at(app, cell)
    assert not app.picking.click_endpoint("goal", origin, direction)
    title, body = app.notifications[-1]
    assert title == "Goal not set" and app.scene.obstacles[0].name in body
    assert yaml.safe_dump(app.doc) == doc_before
    assert app.outcome.plan is p


def test_click_off_the_plane_is_refused(app):
    """Rays that miss the plane (pointing away, or outside its rectangle) are refused."""
    s = app.scene
    origin = np.array([0.5, s.plane_y_m - 2.0, 0.5])
    assert not app.picking.click_endpoint("start", origin, np.array([0.0, -1.0, 0.0]))
    assert "did not hit" in app.notifications[-1][1]
    d = np.array([5.0, 2.0, 0.0])
    assert not app.picking.click_endpoint("start", origin, d / np.linalg.norm(d))
    assert "off the working plane" in app.notifications[-1][1]


def test_arm_infeasible_click_is_refused(app):
    """With arm constraints on, a free but arm-infeasible cell is refused."""
    p = app.outcome.plan
    bad = np.argwhere(~p.feasible & ~p.geometry.occupied)
    if len(bad) == 0:
        pytest.skip("every free cell is arm-feasible in this scene")
    cell = (int(bad[0][0]), int(bad[0][1]))
    assert not app.picking.set_endpoint_cell("start", cell)
    assert "arm-infeasible" in app.notifications[-1][1]


def test_pick_registers_the_scene_click_only_while_picking(app):
    """Pick start registers a scene click callback; the click removes it again.

    Reads viser 1.1.1's private ``_scene_pointer_cb`` list: if viser renames it, this test
    fails loudly (the app itself uses only on_click / remove_click_callback).
    """
    registered = app.server.scene._scene_pointer_cb
    assert registered == []
    app.picking.pick("start")
    assert len(app.server.scene._scene_pointer_cb) == 1
    cell = free_cell(app, app.outcome.plan.goal_cell)
    origin, direction = ray_at(app, cell)
    app.picking.on_scene_click(
        SimpleNamespace(ray_origin=origin, ray_direction=direction, client=None)
    )
    assert app.server.scene._scene_pointer_cb == []
    assert app.wait_idle(10)
    assert app.outcome.plan.start_cell == cell


def test_pick_mode_cancels_on_a_second_click_or_esc_and_survives_a_refused_click(app):
    """The armed Pick button cancels; Esc (the command's hotkey) cancels; a click on an
    obstacle is refused but pick mode stays armed; a good click ends it and closes the
    "Pick ..." notification."""
    h, pk = app.handles, app.picking
    pk.pick("start")
    assert pk.kind == "start" and h.pick_start.label == "Cancel picking (Esc)"
    pk.pick("start")  # the same button again
    assert pk.kind is None and app.server.scene._scene_pointer_cb == []
    assert h.pick_start.label == "Pick start"
    pk.pick("goal")
    assert h.escape.hotkey == "escape"
    for cb in h.escape._impl.trigger_cb:  # what a press of Esc in the browser runs
        cb(SimpleNamespace(client=None))
    assert pk.kind is None and app.server.scene._scene_pointer_cb == []
    pk.pick("goal")
    p = app.outcome.plan
    wall = tuple(int(v) for v in np.argwhere(p.geometry.masks[1])[0])
    origin, direction = ray_at(app, wall)
    pk.on_scene_click(SimpleNamespace(ray_origin=origin, ray_direction=direction, client=None))
    assert app.notifications[-1][0] == "Goal not set"
    assert pk.kind == "goal" and len(app.server.scene._scene_pointer_cb) == 1
    cell = free_cell(app, p.start_cell)
    origin, direction = ray_at(app, cell)
    pk.on_scene_click(SimpleNamespace(ray_origin=origin, ray_direction=direction, client=None))
    assert pk.kind is None and pk._hints == [] and h.pick_goal.label == "Pick goal"
    assert app.wait_idle(10)
    assert app.outcome.plan.goal_cell == cell


def test_exported_scene_reproduces_the_plan(app):
    """Export scene -> YAML; planning that file again gives the same path."""
    app.handles.weights.weights[1].value = 7.0
    app.handles.method.value = "paper"
    app.handles.weights.combine.value = "sum"
    cell = free_cell(app, app.outcome.plan.goal_cell)
    app.picking.set_endpoint_cell("start", cell)
    assert app.wait_idle(10)
    name, data = app.export_bytes("scene")
    assert re.fullmatch(r"product_box_scene_\d{8}-\d{6}\.yaml", name), name
    scene = parse_scene(parse_scene_text(data), source="exported")
    again = app._plan(scene)  # the app's own planning call, on the re-read file
    assert np.array_equal(again.path_cells, app.outcome.plan.path_cells)
    assert again.path_cost == pytest.approx(app.outcome.plan.path_cost)


def test_latest_request_wins(app):
    """Many quick changes: the published plan is the one of the last value."""
    sliders = app.handles.weights.weights
    for k in range(30):
        sliders[k % len(sliders)].value = 1.0 + 0.25 * k
    assert app.wait_idle(20)
    s = app.outcome.plan.scene
    last = {k % len(sliders): 1.0 + 0.25 * k for k in range(30)}
    assert [o.weight for o in s.obstacles] == [last[r] for r in range(len(sliders))]


def test_pin_keeps_the_old_path_and_metrics(app):
    """Pin for comparison: a grey path and a second metrics column."""
    app.results.pin()
    assert app.view.nodes["pinned"].visible
    assert "| pinned |" in app.handles.result.content
    app.handles.weights.weights[0].value = 0.5
    assert app.wait_idle(10)
    assert app.results.pinned is not app.outcome.plan
    app.results.unpin()
    assert not app.view.nodes["pinned"].visible


def test_chart_along_the_path_overlays_the_pinned_plan_and_marks_a_picked_cell(app):
    """The chart: axes labelled with units, integer cell ticks, room above the top
    labels; G and clearance of the current plan, the pinned plan's beside them; the
    Path cell slider marks its cell in the chart and on the 3-D path."""
    h = app.handles
    axes = h.chart.axes
    assert [a["label"] for a in axes] == [
        "path cell (0 = start)",
        "G (entering cost)",
        "clearance (cells)",
    ]
    assert all(float(v).is_integer() for v in axes[0]["incrs"]) and h.chart.padding[0] > 0
    first = app.outcome.plan
    app.results.pin()
    app.handles.weights.weights[0].value = 0.2
    assert app.wait_idle(10)
    cur = app.outcome.plan
    x, g, clr, pg, pclr, mark = h.chart.data
    n_cur, n_pin = len(cur.path_cells), len(first.path_cells)
    assert len(x) == max(n_cur, n_pin)
    path = cur.path_cells
    np.testing.assert_array_equal(g[:n_cur], cur.cost_field[path[:, 0], path[:, 1]])
    ppath = first.path_cells
    np.testing.assert_array_equal(pg[:n_pin], first.cost_field[ppath[:, 0], ppath[:, 1]])
    np.testing.assert_array_equal(
        pclr[:n_pin], first.geometry.dmin_nearest[ppath[:, 0], ppath[:, 1]]
    )
    assert np.isnan(mark).all()  # nothing picked yet
    assert f"({n_cur} cells, pinned {n_pin})" in h.chart.title
    assert h.chart.scales["G"]["range"][1] >= np.nanmax(np.r_[g, pg])  # fixed: NaN-safe
    assert tuple(h.chart.scales["x"]["range"]) == (0.0, len(x) - 1.0)
    h.path_cell.value = 7
    x, g, *_, mark = h.chart.data
    assert np.flatnonzero(~np.isnan(mark)).tolist() == [7] and mark[7] == g[7]
    node = app.view.nodes["mark"]
    assert node.visible
    np.testing.assert_allclose(np.asarray(node.position)[[0, 2]], cur.path_xz_m[7])
    app.results.unpin()
    assert np.isnan(h.chart.data[3]).all()


def _boxed_goal_scene(tmp_path) -> str:
    doc = read_scene_document(default_scene_path())
    doc["name"] = "boxed goal"
    doc["grid"] = [20, 20]
    # A closed ring of walls around the goal (0.80, 0.25): no path can reach it.
    doc["obstacles"] = [
        {"name": "ring left", "rect": [0.65, 0.15, 0.70, 0.40], "weight": 1.0},
        {"name": "ring right", "rect": [0.90, 0.15, 0.95, 0.40], "weight": 1.0},
        {"name": "ring top", "rect": [0.65, 0.35, 0.95, 0.40], "weight": 1.0},
        {"name": "ring bottom", "rect": [0.65, 0.10, 0.95, 0.15], "weight": 1.0},
    ]
    doc["search"]["arm_constraints"] = False
    path = tmp_path / "boxed.yaml"
    path.write_text(yaml.safe_dump(doc))
    return str(path)


def test_no_path_is_reported_and_the_next_change_plans_again(tmp_path, free_port):
    """No path: result says "no path", the path is hidden, controls keep their values."""
    app = start_app(free_port(), _boxed_goal_scene(tmp_path))
    try:
        out = app.outcome
        assert out.plan is None and out.error
        assert app.handles.result.content.startswith("**no path**")
        assert "path" not in app.view.nodes or not app.view.nodes["path"].visible
        assert app.notifications[-1][0] == "No path"
        assert app.view.nodes["heat"].image.shape[0] > 2  # the cost field is still drawn
        app.handles.weights.weights[0].value = 3.0  # still no path, value kept
        assert app.wait_idle(10)
        assert app.outcome.plan is None and app.handles.weights.weights[0].value == 3.0
        assert app.picking.set_endpoint_cell("goal", (2, 15))
        assert app.wait_idle(10)
        assert app.outcome.plan is not None and app.view.nodes["path"].visible
    finally:
        app.stop()


def test_scene_dropdown_rebuilds_view_and_controls(tmp_path, free_port):
    """Switching scene replaces the weight sliders (names) and plans the new scene."""
    app = start_app(free_port(), _boxed_goal_scene(tmp_path))
    try:
        assert [s.label for s in app.handles.weights.weights][0] == "ring left"
        assert "product_box" in app.handles.scene.options
        app.handles.scene.value = "product_box"
        assert app.wait_idle(20)
        names = [o["name"] for o in read_scene_document(default_scene_path())["obstacles"]]
        assert [s.label for s in app.handles.weights.weights] == names
        assert app.outcome.plan is not None
        assert app.outcome.plan.scene.name == "product box"
        # The new sliders are wired.
        app.handles.weights.weights[2].value = 6.0
        assert app.wait_idle(10)
        assert app.outcome.plan.scene.obstacles[2].weight == 6.0
    finally:
        app.stop()


def _carry_q(app: NarrowspaceApp) -> np.ndarray:
    """The carry arm's drawn joints (rail, shoulder, elbow, wrist)."""
    robot = app.planner.robot
    order = list(robot.urdf_joint_order)
    return np.array([app.view.robot_cfg[order.index(n)] for n in robot.joint_names])


@pytest.mark.parametrize("name", ["tight_gap", "deep_box"])
def test_without_a_trajectory_the_arm_rests_clear_and_the_panel_says_why(free_port, name):
    """No arm trajectory (the arm cannot enter): the carry arm is drawn at a rest pose
    that clears every obstacle (checked with app.motion.collision), never at the zero pose
    lying through the box, and the Playback folder says why nothing moves."""
    from app.motion.collision import clearance
    from app.scene import builtin_scenes
    from app.ui.playback import REST_CLEARANCE_M

    app = start_app(free_port(), builtin_scenes()[name])
    try:
        assert app.outcome.plan.trajectory is None
        q = _carry_q(app)
        model = app.planner.collision_model(app.scene)  # obstacles, robot, self
        assert float(clearance(model, q)) >= REST_CLEARANCE_M
        assert not np.allclose(q[1:], 0.0)  # the zero pose lies through the box
        text = app.handles.motion.content
        assert "No arm motion" in text and "arm constraints are off" in text
        assert "rest pose" in text and app.view.urdf_vis.show_visual
        assert app.handles.play.disabled and app.handles.time_s.disabled
        note = app.playback._note  # the label beside the arm, in the 3-D view
        assert note.visible and note.text == "arm at rest: the arm cannot follow this path"
    finally:
        app.stop()


def test_arm_rests_while_the_first_plan_is_computed(free_port):
    """Before the first plan is published the arm is at its rest pose, and the panel says
    the plan is being computed."""
    import threading as th

    from app.motion.collision import clearance
    from app.ui.playback import REST_CLEARANCE_M

    app = NarrowspaceApp(None, "127.0.0.1", free_port())
    gate = th.Event()
    plan_fn = app.worker._plan_fn
    app.worker._plan_fn = lambda scene: (gate.wait(20), plan_fn(scene))[1]
    app.start()
    try:
        assert "first plan is being computed" in app.handles.motion.content
        assert app.playback._note.visible and app.playback._note.text == "arm at rest: planning..."
        model = app.planner.collision_model(app.scene)
        assert float(clearance(model, _carry_q(app))) >= REST_CLEARANCE_M
        gate.set()
        assert app.wait_idle(30)
        assert app.playback.traj is not None
        assert "arm trajectory" in app.handles.motion.content
        assert not app.playback._note.visible
    finally:
        gate.set()
        app.stop()


def test_pause_survives_a_replan_at_the_same_fraction(app):
    """Paused at 40 % of the motion, a weight change shows the new path paused at 40 %
    of its own duration; playing stays playing."""
    pb = app.playback
    old = pb.traj
    pb.scrub(0.4 * float(old.duration_s))
    assert not pb.playing
    app.handles.weights.weights[0].value = 0.3
    assert app.wait_idle(10)
    new = pb.traj
    assert new is not old and not pb.playing
    assert pb.t_s == pytest.approx(0.4 * float(new.duration_s), rel=1e-9)
    assert app.handles.play.label == "Play"
    pb.toggle()
    assert pb.playing
    app.handles.weights.weights[0].value = 6.0
    assert app.wait_idle(10)
    assert pb.playing and app.handles.play.label == "Pause"


def test_playback_moves_through_the_trajectory(app):
    """The playback thread advances the time slider; scrubbing pauses at that time."""
    ev = threading.Event()
    ev.wait(0.5)
    assert app.playback.t_s > 0.0
    app.playback.scrub(0.1)
    assert not app.playback.playing and app.playback.t_s == pytest.approx(0.1)
    app.playback.toggle()
    assert app.playback.playing


def test_worker_drops_stale_results():
    """A result whose request was superseded while planning is not published."""
    published: list[Outcome] = []
    gate = threading.Event()

    def slow_plan(scene):
        gate.wait(5)
        return scene

    w = PlanWorker(slow_plan, published.append)
    w.start()
    try:
        w.request("a")  # type: ignore[arg-type]
        threading.Event().wait(0.05)  # the worker is now inside slow_plan("a")
        w.request("b")  # type: ignore[arg-type]
        w.request("c")  # type: ignore[arg-type]
        gate.set()
        assert w.wait_idle(5)
        assert [o.plan for o in published] == ["c"]
        assert w.dropped == 1
    finally:
        w.stop()


def test_heat_image_orientation_and_colours():
    """Obstacle cells take their obstacle's colour; row 0 is the lowest z."""
    G = np.ones((4, 3))
    masks = np.zeros((1, 4, 3), dtype=bool)
    masks[0, 3, 0] = True  # high x, low z
    G[masks[0]] = np.inf
    img = heat_image(G, masks, None)
    k = img.shape[1] // 4
    assert img.shape[:2] == (3 * k, 4 * k)
    assert tuple(img[k // 2, 3 * k + k // 2]) != tuple(img[k // 2, k // 2])


@pytest.mark.parametrize(
    "G_free",
    [
        [0.0, 0.0, 1.0, 2.0, 8.0],  # empirical: G = 0 at start and goal
        [0.01, 0.1, 1.0, 10.0, 1e4],  # a small manual C: G below 1
        [3.0, 3.0, 3.0, 3.0, 3.0],  # flat
        [0.0, 0.0, 0.0, 0.0, 0.0],
    ],
)
def test_heat_map_draws_a_ramp_for_every_g_at_least_zero(G_free):
    """Any G >= 0 gives light-to-dark cells in G's order, no black, and no warning
    (log 0 once drew every free cell black)."""
    import warnings

    G = np.array([G_free + [np.inf]])  # one row of 6 cells, the last one an obstacle
    masks = np.zeros((1, 1, 6), dtype=bool)
    masks[0, 0, 5] = True
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        img = heat_image(G.T, masks.transpose(0, 2, 1), None)
    k = img.shape[1] // 6
    cells = img[0, k // 2 :: k][:5].astype(int)
    lightness = cells.sum(axis=1)
    assert (cells.max(axis=1) > 100).all(), cells  # not black
    order = np.argsort(G_free, kind="stable")
    assert (np.diff(lightness[order]) <= 0).all(), (G_free, lightness)
    if len(set(G_free)) > 1:
        assert lightness[order[0]] > lightness[order[-1]] + 60


def test_colour_bar_shows_the_scale_of_the_current_g(app):
    """The Weights folder's colour bar names G's range; empirical says 0 at start/goal."""
    bar = app.handles.weights.colour_bar
    G = app.outcome.plan.cost_field
    assert "G, entering cost (log scale)" in bar.content
    assert f"{np.min(G[np.isfinite(G)]):.3g}" in bar.content
    assert f"{np.max(G[np.isfinite(G)]):.3g}" in bar.content
    app.handles.method.value = "empirical"
    assert app.wait_idle(10)
    assert "0 at start and goal" in bar.content
    app.handles.show_heat.value = False
    assert "not drawn" in bar.content


def _cameras_around(scene, n=40, seed=0):
    """Cameras orbiting the plane's centre at random azimuths, elevations, distances."""
    from app.ui.labels import Camera

    rng = np.random.default_rng(seed)
    (x0, x1), (z0, z1) = scene.grid.x_range, scene.grid.z_range
    c = np.array([(x0 + x1) / 2, scene.plane_y_m, (z0 + z1) / 2])
    for _ in range(n):
        az, el = rng.uniform(-2.6, -0.5), rng.uniform(-0.3, 1.0)
        d = rng.uniform(1.2, 5.0)
        pos = c + d * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        yield Camera(pos, c, np.array([0.0, 0.0, 1.0]), np.radians(30), 1400.0, 900.0)


def test_obstacle_labels_never_overlap_on_screen_for_any_camera():
    """The label layout for a tab's camera: no two labels' screen boxes overlap, from
    any orbit of the default box (they piled up on each other before), and a label moves
    only by whole label heights along the screen's vertical."""
    from app.scene import load_scene
    from app.ui.labels import (
        BOX_EM,
        EM_PX,
        GAP_PX,
        _overlap,
        anchors_of,
        label_box,
        spread_labels,
    )

    scene = load_scene()
    rows, anchors = anchors_of(scene)
    texts = [scene.obstacles[r].name for r in rows]
    piled = 0
    for cam in _cameras_around(scene):
        before = [label_box(*cam.project(p)[:2], t) for p, t in zip(anchors, texts, strict=True)]
        piled += any(_overlap(a, b) for i, a in enumerate(before) for b in before[i + 1 :])
        moved, boxes = spread_labels(anchors, texts, cam)
        assert not any(_overlap(a, b) for i, a in enumerate(boxes) for b in boxes[i + 1 :])
        step = EM_PX * BOX_EM[1] + GAP_PX
        for p, q in zip(anchors, moved, strict=True):
            (u0, v0, _), (u1, v1, _) = cam.project(p), cam.project(q)
            k = abs(v1 - v0) / step
            assert abs(u1 - u0) < 0.5 and abs(k - round(k)) < 0.05
    assert piled > 5, "the cameras never made labels overlap: the test proves nothing"


def test_camera_presets_frame_what_they_say():
    """Face the plane looks straight along +y at it; Whole robot keeps the robot's
    bounds and the plane inside the field of view; From the front looks from -x."""
    from app.scene import load_scene
    from app.ui.scene_view import CAMERA_FOV_RAD, camera_view

    scene = load_scene()
    pos, look = camera_view("Face the plane", scene)
    fwd = (look - pos) / np.linalg.norm(look - pos)
    np.testing.assert_allclose(fwd, [0.0, 1.0, 0.0], atol=1e-12)
    pos, look = camera_view("From the front", scene)
    assert (look - pos)[0] > 0 and abs((look - pos)[0]) > abs((look - pos)[1])
    bounds = np.array([[-0.12, -1.2, -0.4], [1.84, 1.8, 0.9]])
    pos, look = camera_view("Whole robot", scene, bounds)
    fwd = (look - pos) / np.linalg.norm(look - pos)
    corners = np.array(
        [[bounds[i, 0], bounds[j, 1], bounds[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)]
    )
    angles = np.arccos(((corners - pos) @ fwd) / np.linalg.norm(corners - pos, axis=1))
    assert angles.max() < CAMERA_FOV_RAD / 2
    with pytest.raises(ValueError, match="unknown camera view"):
        camera_view("sideways", scene)


def test_downloads_and_the_tab_title_name_the_scene(app):
    """Downloads are <scene>_<what>_<time>.<ext>; the tab is titled narrowspace: scene."""
    from datetime import datetime

    from app.ui.controls import title_html
    from app.ui.export import download_name

    name, _ = app.export_bytes("trajectory")
    assert re.fullmatch(r"product_box_trajectory_\d{8}-\d{6}\.json", name), name
    when = datetime(2024, 5, 6, 7, 8, 9)
    assert (
        download_name("my box/../x", "scene", "yaml", when)
        == "my_box_.._x_scene_20240506-070809.yaml"
    )
    assert "narrowspace: product_box" in app.handles.title.content
    assert "&quot;" in title_html('a "quoted" name')  # safe inside the attribute
    assert app.switch_scene("tight_gap")
    assert "narrowspace: tight_gap" in app.handles.title.content


def test_a_first_plan_that_compiled_kernels_says_so(app):
    """A plan during which numba compiled kernels (a first run) says so in the plan time
    row and in a notification; a slow first plan says why while it runs."""
    from app.ui.state import Outcome, compiled_kernels

    assert compiled_kernels() >= 0
    p = app.outcome.plan
    app._publish(Outcome(app.worker._next_id, p.scene, p, None, compiled=23, wall_s=45.25))
    assert "(first run: 23 kernels compiled)" in app.handles.result.content
    title, body = app.notifications[-1]
    assert title == "Compiling kernels (first run)"
    assert "this plan took 45.2 s with the compiling" in body  # measured, not the plan's own
    app.outcome = None
    app._first_plan_is_slow()
    assert "compiles the planner's numba kernels" in app.handles.result.content


def test_loopback_detection():
    assert _is_loopback("127.0.0.1") and _is_loopback("localhost") and _is_loopback("::1")
    assert not _is_loopback("0.0.0.0") and not _is_loopback("192.168.1.2")


def test_view_toggles_change_the_drawing(app):
    """Heat map, expanded cells, grid and collision toggles change what is drawn."""
    h, view = app.handles, app.view
    heat_on = view.nodes["heat"].image.copy()
    h.show_heat.value = False
    assert not np.array_equal(view.nodes["heat"].image, heat_on)
    h.show_expanded.value = True
    assert "expanded" in view.nodes and view.nodes["expanded"].visible
    h.show_expanded.value = False
    assert "expanded" not in view.nodes
    h.show_grid.value = False
    assert not view.nodes["grid"].visible
    h.show_collision.value = True  # must not raise, with or without collision geometry


def test_scene_switch_keeps_one_robot_drawing(app, recwarn):
    """Switching scenes reuses the robot drawing (no removed-node warnings from viser)."""
    urdf_vis = app.view.urdf_vis
    assert app.switch_scene(app.scene_name)
    assert app.wait_idle(20)
    assert app.view.urdf_vis is urdf_vis
    assert not [w for w in recwarn if "already removed node" in str(w.message)]


def test_start_only_changes_reuse_the_cost_to_go_then_fill_in_metrics(app):
    """Start-only changes: published at once from the cost-to-go, then completed by A*."""
    cells = [free_cell(app, app.outcome.plan.goal_cell)]
    for _ in range(2):
        assert app.picking.set_endpoint_cell("start", cells[-1])
        assert app.wait_idle(20)
        cells.append(free_cell(app, cells[-1]))
    before = app.worker.published
    assert app.picking.set_endpoint_cell("start", cells[-1])
    assert app.wait_idle(20)
    p = app.outcome.plan
    assert p.start_cell == cells[-1]
    assert not getattr(p, "expansions_pending", False) and p.expansions > 0
    assert f"| expansions | {p.expansions} |" in app.handles.result.content
    fresh = app.planner.plan(p.scene)
    assert p.path_cost == pytest.approx(fresh.path_cost)
    assert app.worker.published - before in (1, 2)  # 2 when the cost-to-go was used


def test_grid_lines_follow_the_resolution(app):
    """After a grid change the drawn grid has nx+1 + nz+1 lines of the new grid."""
    app.handles.grid_n.value = 30
    assert app.wait_idle(20)
    nx, nz = app.scene.shape
    assert app.view.nodes["grid"].points.shape[0] == nx + 1 + nz + 1


def test_serve_prints_url_warns_off_loopback_and_stops_on_ctrl_c(free_port):
    """serve(): prints the URL, warns for 0.0.0.0, and Ctrl-C (SIGINT) stops it cleanly."""
    import signal
    import subprocess
    import sys
    import time
    import urllib.request

    port = free_port()
    # A test run started in the background of a non-interactive shell inherits SIGINT
    # ignored, and Python then installs no KeyboardInterrupt handler: the child asks
    # for the default one, as an interactive `narrowspace serve` has.
    code = (
        "import signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
        f"from app.ui.app import serve; serve(host='0.0.0.0', port={port})"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    lines: list[str] = []
    assert proc.stdout is not None
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)  # type: ignore[arg-type]
    reader.start()
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as r:
                    assert r.status == 200
                if any("narrowspace: open" in ln for ln in lines):  # start() has returned
                    break
            except OSError:
                pass
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "server did not come up"
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)
        reader.join(5)
        err = proc.stderr.read() if proc.stderr else ""
    finally:
        if proc.poll() is None:
            proc.kill()
    out = "".join(lines)
    assert proc.returncode == 0, err
    assert f"open http://127.0.0.1:{port}" in out
    assert "narrowspace: stopped" in out
    assert "anyone who can reach this machine" in err


def test_cup_path_of_the_trajectory_is_drawn_and_hidden_with_the_plan(tmp_path, free_port):
    """The executed (smoothed) cup path is drawn beside the cell path, and hidden when
    the scene has no collision-free trajectory."""
    app = start_app(free_port())
    try:
        node = app.view.nodes["cup"]
        assert node.visible
        np.testing.assert_allclose(
            node.points[0, 0, [0, 2]], app.outcome.plan.trajectory.cup_xyz_m[0, [0, 2]]
        )
    finally:
        app.stop()
    from app.scene import builtin_scenes

    app = start_app(free_port(), builtin_scenes()["tight_gap"])
    try:
        assert app.outcome.plan.trajectory is None
        assert "cup" not in app.view.nodes or not app.view.nodes["cup"].visible
    finally:
        app.stop()
