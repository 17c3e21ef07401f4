"""The job in the browser, what is pure (app.ui.job, app.ui.weld's document edits): the
whole robot posed from each segment, the segment playing, the seams' welded part, each
motion's 3-D check, and the Weld folder's edits of the scene document."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.motion.arm import arm_of
from app.motion.kinematics import load_robot
from app.scene import builtin_scenes, load_scene
from app.ui.job import (
    SeamPass,
    Segment,
    check_cell,
    checks_markdown,
    gun_axis,
    robot_cfg_at,
    seam_fraction,
    seams_done,
    segment_at,
    segments_of,
)
from app.ui.weld import ALL_SEAMS, set_speed, set_torch_angle


@pytest.fixture(scope="module")
def carry_task():
    """The carry task planned (three steps: pick, place, retreat) and its arm."""
    from app.planning.planner import Planner
    from app.planning.task import plan_task, whole_plan

    planner = Planner()
    scene = load_scene(builtin_scenes()["carry_workpiece"])
    return whole_plan(plan_task(planner, scene)), planner.robot


def _tool_at_rail(positions) -> np.ndarray:
    """A tool in the plane 0.2 m past the rail's value (its y is the arm's plane)."""
    q = np.asarray(positions, dtype=float)
    return np.stack([np.full(len(q), 0.5), 0.2 + q[:, 0], np.full(len(q), 0.3)], axis=-1)


def _segment(times, positions, names, other, *, seam=None, tool=None, step=0, group="weld_arm"):
    times = np.asarray(times, dtype=float)
    return Segment(
        step=step,
        group=group,
        kind="weld" if seam is not None else "move",
        times_s=times,
        joint_names=tuple(names),
        positions=np.asarray(positions, dtype=float),
        other_joints=dict(other),
        tool_xyz_m=_tool_at_rail(positions) if tool is None else np.asarray(tool, dtype=float),
        seam=seam,
    )


def test_the_carry_task_s_segments_pose_the_robot_as_the_planner_s_full_cfg(carry_task):
    """One segment per step, end to start, and at every sample the whole robot is the
    arm's full_cfg of the step's joints (the other arm at its park)."""
    plan, arm = carry_task
    segs = segments_of(plan, arm)
    assert len(segs) == len(plan.task.steps) == 3
    for a, b in zip(segs, segs[1:], strict=False):
        assert a.end_s == pytest.approx(b.start_s)
    assert segs[-1].end_s == pytest.approx(float(plan.trajectory.duration_s))
    names = arm.urdf_joint_order
    for seg, st_ in zip(segs, plan.task.steps, strict=True):
        traj = st_.plan.trajectory
        for i in range(0, len(traj.times_s), max(1, len(traj.times_s) // 7)):
            t = seg.start_s + float(traj.times_s[i])
            if i and t == seg.start_s:
                continue
            cfg = robot_cfg_at(segs, t, names)
            assert np.allclose(cfg, arm.full_cfg(traj.positions[i]), atol=1e-9)
        assert seg.plane_y_at(seg.start_s) == pytest.approx(st_.plan.scene.plane_y_m)


def test_the_whole_task_played_is_the_whole_plan_s_trajectory(carry_task):
    """Posed from the segments, the carry arm follows the task's one trajectory."""
    plan, arm = carry_task
    segs = segments_of(plan, arm)
    traj = plan.trajectory
    idx = [arm.urdf_joint_order.index(n) for n in traj.joint_names]
    for t in np.linspace(0, float(traj.duration_s), 41):
        q = [np.interp(t, traj.times_s, traj.positions[:, k]) for k in range(4)]
        assert np.allclose(robot_cfg_at(segs, float(t), arm.urdf_joint_order)[idx], q, atol=1e-6)


def test_both_arms_posed_from_a_weld_segment_after_a_carry_one():
    """A weld segment after a carry one: each moves its own joints, the other one held
    at the segment's other_joints, every other joint 0."""
    arm = load_robot()
    weld = arm_of(arm.model, "weld_arm")
    names = arm.urdf_joint_order
    q_carry = np.array([[0.0, 0.1, 0.2, 0.3], [0.0, 0.4, 0.5, 0.6]])
    q_weld = np.array([[0.5, -0.1, -0.2, -0.3], [0.3, -0.4, -0.5, -0.6]])
    held_carry = dict(zip(arm.joint_names, q_carry[-1], strict=True))
    segs = (
        _segment([0.0, 1.0], q_carry, arm.joint_names, arm.parked_q, group="carry_arm"),
        _segment([1.0, 3.0], q_weld, weld.joint_names, held_carry, step=1),
    )
    cfg = dict(zip(names, robot_cfg_at(segs, 0.5, names), strict=True))
    assert [cfg[n] for n in arm.joint_names] == pytest.approx((q_carry[0] + q_carry[1]) / 2)
    assert [cfg[n] for n in weld.joint_names] == pytest.approx(
        [arm.parked_q[n] for n in weld.joint_names]
    )
    cfg = dict(zip(names, robot_cfg_at(segs, 2.0, names), strict=True))
    assert [cfg[n] for n in weld.joint_names] == pytest.approx((q_weld[0] + q_weld[1]) / 2)
    assert [cfg[n] for n in arm.joint_names] == pytest.approx(q_carry[-1])
    # the plane follows the moving arm's rail
    assert segs[1].plane_y_at(2.0) == pytest.approx(0.2 + 0.4)
    assert segs[1].arm == "weld" and segs[0].arm == "carry"


@given(st.lists(st.floats(0.01, 5.0), min_size=1, max_size=6), st.floats(-1.0, 30.0))
def test_the_segment_playing_is_the_last_one_started(durations, t):
    """segment_at matches a brute-force scan over the segments' start times."""
    t0 = np.concatenate([[0.0], np.cumsum(durations)])
    segs = [
        _segment([t0[k], t0[k + 1]], np.zeros((2, 4)), "abcd", {}) for k in range(len(durations))
    ]
    started = [k for k, s in enumerate(segs) if s.start_s <= t]
    assert segment_at(segs, t) == (started[-1] if started else 0)


xyz = st.tuples(*(st.floats(-1.0, 1.0) for _ in range(3)))


@given(xyz, xyz, st.floats(0.0, 1.0), st.floats(-1.2, 1.2), st.floats(0.0, 0.05))
def test_the_welded_fraction_is_where_the_gun_aims_along_the_seam(a, b, f, angle, standoff):
    """With the tool held ``standoff`` back along the gun's axis from the point f of the
    way along the seam, the welded fraction is f."""
    a_, b_ = np.array(a), np.array(b)
    if np.linalg.norm(b_ - a_) < 1e-3:
        return
    seam = SeamPass("s", a, b, angle, standoff)
    tool = a_ + f * (b_ - a_) - standoff * gun_axis(angle)
    assert seam_fraction(seam, tool) == pytest.approx(f, abs=1e-9)


def test_the_gun_axis_is_straight_down_turned_towards_plus_x():
    assert np.allclose(gun_axis(0.0), [0, 0, -1])
    assert np.allclose(gun_axis(math.pi / 2), [1, 0, 0])


def test_a_seam_is_welded_while_its_segment_plays_and_stays_welded():
    """0 before its welding segment, growing monotonically during it, 1 after; a seam of
    no segment is not listed."""
    a, b = (0.4, -0.05, 0.2), (0.4, 0.05, 0.2)
    seam = SeamPass("front edge", a, b, 0.0, 0.015)
    ys = np.linspace(-0.05, 0.05, 11)
    tool = np.stack([np.full(11, 0.4), ys, np.full(11, 0.2 + 0.015)], axis=-1)
    segs = (
        _segment([0.0, 1.0], np.zeros((2, 4)), "abcd", {}),
        _segment(np.linspace(1.0, 3.0, 11), np.zeros((11, 4)), "abcd", {}, seam=seam, tool=tool),
        _segment([3.0, 4.0], np.zeros((2, 4)), "abcd", {}),
    )
    ts = np.linspace(0, 4, 81)
    f = [seams_done(segs, float(t))["front edge"] for t in ts]
    assert f[0] == 0.0 and f[-1] == 1.0
    assert all(x <= y + 1e-12 for x, y in zip(f, f[1:], strict=False))
    assert seams_done(segs, 2.0)["front edge"] == pytest.approx(0.5)
    assert seams_done(segs, 0.5)["front edge"] == 0.0


def test_each_motion_s_check_is_listed_with_its_arm(carry_task):
    """The Result panel's per-segment table: one row per segment with ✓ / ✗, the
    clearance and the closest pair of that segment's own certificate."""
    plan, arm = carry_task
    segs = segments_of(plan, arm)
    md = checks_markdown(segs)
    rows = md.splitlines()[2:]
    assert len(rows) == len(segs)
    for row, seg in zip(rows, segs, strict=True):
        c = seg.certificate
        assert c is not None and c.ok
        assert row.startswith(f"| {segs.index(seg) + 1} | {seg.step + 1} | carry | move |")
        assert f"✓ {c.min_clearance_m * 1e3:.1f} mm {c.pair[0]} – {c.pair[1]}" in row
    assert checks_markdown(segs[:1]) == ""  # a plain move: the metrics table says it


def test_a_refused_check_is_crossed():
    from dataclasses import replace

    from app.motion.certify import Certificate

    c = Certificate(
        ok=True, min_clearance_m=0.012, pair=("weld_gun", "'workpiece'"), at_time_s=1.0,
        margin_m=0.01, samples=1, time_s=np.zeros(1), clearance_m=np.zeros(1),
        points_m=np.zeros((1, 2, 3)), sample_pair=np.zeros(1, dtype=int), pair_names=(), queries=0,
    )  # fmt: skip
    assert check_cell(c) == "✓ 12.0 mm weld_gun – 'workpiece'"
    assert check_cell(replace(c, ok=False, min_clearance_m=-0.002)).startswith("✗ -2.0 mm")
    assert check_cell(None) == "checking…"


WELD_DOC = {
    "weld": {
        "torch_angle_deg": 10,
        "seams": [
            {"name": "front edge", "from": [0, 0, 0], "to": [0, 1, 0], "speed_mps": 0.01},
            {"from": [0, 0, 0], "to": [1, 0, 0], "torch_angle_deg": 5},
        ],
    }
}


def test_the_torch_angle_for_every_seam_sets_the_default_and_each_seam_s_own():
    d = copy.deepcopy(WELD_DOC)
    set_torch_angle(d, ALL_SEAMS, 30.0)
    assert d["weld"]["torch_angle_deg"] == 30.0
    assert "torch_angle_deg" not in d["weld"]["seams"][0]  # it follows the default
    assert d["weld"]["seams"][1]["torch_angle_deg"] == 30.0


def test_the_torch_angle_and_speed_of_one_seam_set_only_its_own():
    d = copy.deepcopy(WELD_DOC)
    set_torch_angle(d, "seam 2", -20.0)  # an unnamed seam goes by its default name
    set_speed(d, "front edge", 0.004)
    assert d["weld"]["torch_angle_deg"] == 10
    assert d["weld"]["seams"][1]["torch_angle_deg"] == -20.0
    assert d["weld"]["seams"][0]["speed_mps"] == 0.004
    assert "speed_mps" not in d["weld"]["seams"][1]
    set_speed(d, ALL_SEAMS, 0.02)
    assert [s["speed_mps"] for s in d["weld"]["seams"]] == [0.02, 0.02]


# ------------------------------------------------------------ the Weld room on a server

SEAMS = {
    "torch_angle_deg": 20,
    "seams": [
        {
            "name": "front edge",
            "from": [0.7375, -0.05, 0.206],
            "to": [0.7375, 0.05, 0.206],
            "between": ["workpiece", "bottom"],
        },
        {
            "from": [0.70, 0.0, 0.19],
            "to": [0.74, 0.0, 0.19],
            "torch_angle_deg": 15,
            "speed_mps": 0.005,
            "between": ["workpiece", "bottom"],
        },
    ],
}


@pytest.fixture(scope="module")
def weld_app(free_port, tmp_path_factory):
    """The carry task with two seams in its file (planned as the carry task: the seams
    are drawn and edited)."""
    import yaml

    from app.ui.app import NarrowspaceApp

    doc = yaml.safe_load(Path(builtin_scenes()["carry_workpiece"]).read_text())
    doc["weld"] = copy.deepcopy(SEAMS)
    path = tmp_path_factory.mktemp("weld") / "seams.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    a = NarrowspaceApp(str(path), "127.0.0.1", free_port(), autoplay=False).start()
    try:
        assert a.wait_idle(120)
        yield a
    finally:
        a.stop()


def test_the_seams_are_drawn_where_the_scene_puts_them(weld_app):
    app = weld_app
    seams = app.scene.weld.seams
    for k, s in enumerate(seams):
        pts = app.weld._nodes[f"seam{k}"].points
        assert np.allclose(pts[0], [s.from_xyz_m, s.to_xyz_m], atol=1e-6)
        assert app.weld._nodes[f"label{k}"].text == s.name
    md = app.weld.handles.seams.content
    assert "| front edge | rail | 100 | 20 | 10 |" in md
    assert "| seam 2 | plane | 40 | 15 | 5 |" in md


def test_a_torch_angle_for_every_seam_replans_and_undo_redo_take_it_back_and_forth(weld_app):
    app = weld_app
    h = app.weld.handles
    doc0 = copy.deepcopy(app.doc)
    before = app.outcome.request_id
    assert h.seam.value == ALL_SEAMS and h.torch.value == 20.0
    h.torch.value = 30.0
    assert app.wait_idle(60)
    assert app.scene.weld.torch_angle_deg == 30.0
    assert [s.torch_angle_deg for s in app.scene.weld.seams] == [30.0, 30.0]
    assert app.outcome.request_id > before and app.outcome.scene.weld.torch_angle_deg == 30.0
    app.editor.undo()
    assert app.wait_idle(60)
    assert app.doc == doc0 and h.torch.value == 20.0
    app.editor.redo()
    assert app.wait_idle(60)
    assert app.scene.weld.torch_angle_deg == 30.0 and h.torch.value == 30.0
    app.editor.undo()
    assert app.wait_idle(60)


def test_one_seam_s_speed_in_mm_per_s_sets_only_its_own(weld_app):
    app = weld_app
    h = app.weld.handles
    h.seam.value = "seam 2"
    assert h.torch.value == 15.0 and h.speed.value == 5.0  # the boxes show its own
    h.speed.value = 2.5
    assert app.wait_idle(60)
    assert [s.speed_mps for s in app.scene.weld.seams] == [0.01, 0.0025]
    app.editor.undo()
    assert app.wait_idle(60)
    assert h.speed.value == 5.0
    h.seam.value = ALL_SEAMS


@pytest.mark.parametrize(
    ("box", "value", "key"),
    [("torch", 120.0, "weld.torch_angle_deg"), ("speed", 0.0, "weld.seams[*].speed_mps")],
)
def test_a_bad_weld_value_is_named_in_one_line_and_the_box_shows_the_value_in_force(
    weld_app, box, value, key
):
    app = weld_app
    handle = getattr(app.weld.handles, box)
    doc0, good = copy.deepcopy(app.doc), handle.value
    handle.value = value
    app.entries.flush()
    title, body = app.notifications[-1]
    assert title == "Change refused" and body.startswith(key.split("[")[0]) and "\n" not in body
    assert app.doc == doc0 and handle.value == good


def _scrub(app, t_s: float) -> None:
    from app.ui.controls import set_value

    set_value(app.playback.handles.time_s, round(float(t_s), 2))


def test_the_plane_shows_the_field_of_the_step_playing(weld_app):
    """Scrubbed into each step, the heat map is that step's own cost field, masks and
    feasibility (the part lying, held or placed), and the path is its path."""
    from app.ui.heat import heat_image, with_alpha

    app = weld_app
    segs = app.playback.segments
    assert len(segs) == 3
    images = []
    for seg in segs:
        _scrub(app, (seg.start_s + seg.end_s) / 2)
        p = seg.plan
        assert app.stage.shown is p
        want = with_alpha(heat_image(p.cost_field, p.geometry.masks, p.feasible,
                                     show_cost=True, show_infeasible=True))  # fmt: skip
        assert np.array_equal(app.view.nodes["heat"].image, want)
        assert np.allclose(app.view.nodes["path"].points[0, 0, [0, 2]], p.path_xz_m[0])
        start = p.grid.centres_of(np.array([p.start_cell]))[0]  # the step's own start
        assert np.allclose(np.asarray(app.view.nodes["start"].position)[[0, 2]], start)
        images.append(want)
    assert not np.array_equal(images[0], images[1])  # the part lies, then it is held


def test_the_plane_follows_the_moving_arm_s_rail(weld_app):
    """A segment whose tool runs along the rail (a slide) draws the plane where the
    tool is at each time; back at the scene's plane for the next plan."""
    from dataclasses import replace

    app = weld_app
    seg = app.stage.segments[0]
    tool = seg.tool_xyz_m.copy()
    tool[:, 1] = np.linspace(0.0, 0.3, len(tool))
    slide = replace(seg, tool_xyz_m=tool)
    app.stage.segments = (slide, *app.stage.segments[1:])
    with app.lock:
        app.stage.show_at(slide.times_s[len(tool) // 2])
    dy = tool[len(tool) // 2, 1] - app.scene.plane_y_m
    assert app.view.nodes["plane"].position[1] == pytest.approx(dy)
    app.switch_scene(app.scene_name)
    assert app.wait_idle(60)
    assert app.view.nodes["plane"].position[1] == pytest.approx(0.0)


# ------------------------------------------------------------ a whole job on a server

JOB = Path(__file__).resolve().parent / "data" / "bracket_job.yaml"


@pytest.fixture(scope="module")
def job_app(free_port):
    """Both arms' job (tests/data/bracket_job.yaml), planned."""
    from app.ui.app import NarrowspaceApp

    a = NarrowspaceApp(str(JOB), "127.0.0.1", free_port(), autoplay=False).start()
    try:
        assert a.wait_idle(300)
        yield a
    finally:
        a.stop()


def _drawn(app, names) -> np.ndarray:
    order = app.view.urdf_vis.get_actuated_joint_names()
    return np.array([app.view.robot_cfg[order.index(n)] for n in names])


def test_the_job_plays_both_arms_each_holding_while_the_other_moves(job_app):
    """Every segment poses the drawn robot: its arm at its joints, the other arm where
    its own last motion left it; the time runs over every motion of the job."""
    app = job_app
    plan = app.outcome.plan
    assert plan is not None, app.outcome.error
    segs = app.playback.segments
    assert [s.group for s in segs] == [s.group for s in plan.task.segments]
    assert {s.group for s in segs} == {"carry_arm", "weld_arm"}
    assert app.playback.traj.duration_s == pytest.approx(segs[-1].end_s)
    last: dict[str, np.ndarray] = {}
    for seg in segs:
        for f in (0.3, 0.7):
            t = seg.start_s + f * (seg.end_s - seg.start_s)
            _scrub(app, t)
            t = app.playback.t_s
            assert np.allclose(_drawn(app, seg.joint_names), seg.joints_at(t), atol=1e-9)
            for other, q in last.items():
                if other != seg.group:  # held where its own last motion ended
                    names = next(s.joint_names for s in segs if s.group == other)
                    assert np.allclose(_drawn(app, names), q, atol=1e-9)
        last[seg.group] = seg.positions[-1]


def test_a_seam_is_welded_as_its_segment_plays(job_app):
    """Mid-weld the seam's welded line runs from its start to where the gun aims; before
    it nothing is welded, after it the whole seam."""
    app = job_app
    segs = app.playback.segments
    for seg in (s for s in segs if s.kind == "weld"):
        seam = seg.seam
        k = [s.name for s in app.scene.weld.seams].index(seam.name)
        _scrub(app, seg.start_s - 0.05)
        assert app.weld._done.get(seam.name, 0.0) == 0.0
        assert not app.weld._nodes[f"done{k}"].visible
        _scrub(app, (seg.start_s + seg.end_s) / 2)
        f = app.weld._done[seam.name]
        assert 0.2 < f < 0.8
        a, b = np.array(seam.from_xyz_m), np.array(seam.to_xyz_m)
        pts = app.weld._nodes[f"done{k}"].points[0]
        assert np.allclose(pts, [a, a + f * (b - a)], atol=1e-6)
        _scrub(app, seg.end_s + 0.05)
        assert app.weld._done[seam.name] == 1.0


def test_the_plane_is_at_the_moving_arm_s_rail_and_shows_its_step(job_app):
    app = job_app
    for seg in app.playback.segments:
        t = (seg.start_s + seg.end_s) / 2
        _scrub(app, t)
        t = app.playback.t_s
        dy = app.view.nodes["plane"].position[1]
        assert dy == pytest.approx(seg.plane_y_at(t) - app.scene.plane_y_m, abs=1e-9)
        if seg.plan is not None:
            assert app.stage.shown is seg.plan


def test_the_task_and_result_folders_list_the_job(job_app):
    """The Task folder: every step with its arm and goal (point, state or seam); the
    Result folder: every motion with its own 3-D check."""
    app = job_app
    md = app.carry.steps.content
    for k, (arm, goal) in enumerate(
        [("carry", "0.188, 0.291"), ("carry", "0.787, 0.246"), ("carry", "park"),
         ("weld", "weld bracket edge"), ("weld", "weld bracket top"), ("weld", "park")]
    ):  # fmt: skip
        assert f"| {k + 1} | {arm} | {goal} |" in md
    res = app.results.handles.result.content
    rows = [r for r in res.splitlines() if r.startswith("| ") and "| ✓" in r and "coal" not in r]
    segs = app.playback.segments
    assert len(rows) == len(segs)
    for row, seg in zip(rows, segs, strict=True):
        c = seg.certificate
        assert f"| {seg.arm} | {segment_label_of(seg)} |" in row
        assert f"✓ {c.min_clearance_m * 1e3:.1f} mm {c.pair[0]} – {c.pair[1]}" in row
    _scrub(app, next(s for s in segs if s.kind == "weld").start_s + 0.5)
    assert "(weld arm) → weld bracket edge, weld bracket edge" in app.carry.step_now.content


def segment_label_of(seg) -> str:
    from app.ui.job import segment_label

    return segment_label(seg)


def test_a_torch_angle_typed_replans_the_job_at_that_angle(job_app):
    """The weld arm's motions are replanned with the gun at the new angle (its tool's
    +z turned from straight down towards +x), and undo brings the old job back."""
    from app.motion.kinematics import fk

    app = job_app
    before = app.outcome.plan
    app.weld.handles.torch.value = 10.0
    assert app.wait_idle(300)
    out = app.outcome
    assert out.plan is not None, out.error
    weld = [s for s in out.plan.task.segments if s.kind == "weld"]
    assert weld and all(s.tool_angle_rad == pytest.approx(math.radians(10.0)) for s in weld)
    arm = arm_of(app.planner.robot.model, "weld_arm")
    T = fk(arm, weld[0].positions[[0, -1]])[arm.link_names[4]]
    assert np.allclose(T[:, :3, 2], gun_axis(math.radians(10.0)), atol=1e-6)
    app.editor.undo()
    assert app.wait_idle(300)
    assert app.scene.weld.torch_angle_deg == 0.0
    assert [s.duration_s for s in app.outcome.plan.task.segments] == pytest.approx(
        [s.duration_s for s in before.task.segments]
    )


def test_export_trajectory_of_a_job_is_the_cli_s_job_document(job_app):
    """The browser's Export trajectory writes what ``plan --json`` writes for a job:
    one segment per motion, each with its arm, joint names, held joints and check."""
    import json

    from app.planning.job_export import job_document

    app = job_app
    _, data = app.export_bytes("trajectory")
    doc = json.loads(data)
    want = json.loads(json.dumps(job_document(app.outcome.plan.task, app.planner.robot)))
    assert doc == want
    assert len(doc["segments"]) == len(app.playback.segments)
