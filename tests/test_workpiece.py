"""The held workpiece: parsed and refused by key, planned with, certified with, exported
and replayed with from the file alone; a pick -> place -> retreat task."""

from __future__ import annotations

import math

import coal
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_trajectory import _obstacle_solids, robot_of_export

from app.cli import main
from app.errors import NoPathError, SceneError
from app.motion.collision import densify
from app.motion.kinematics import load_robot
from app.planning.export import load_trajectory, resolve_robot_file, task_document, write_json
from app.planning.planner import Planner
from app.planning.task import plan_task
from app.scene import builtin_scenes, load_scene, parse_scene, read_scene_document
from app.scene.payload import RELEASE_TOL_M

_PLANNER = Planner()


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("payload.box=[0.1, -0.1, 0.04]", "payload.box[1]"),
        ("payload.box=[0.1, 0.1]", "payload.box"),
        ("payload.box=[0.1, .inf, 0.04]", "payload.box[1]"),
        ("payload.colour=red", "payload.colour"),
        ("payload.box=[2.0, 0.1, 0.04]", "payload.box"),
        ("payload.name=bottom", "payload.name"),
        ("payload.mesh=missing.stl", "payload"),
        ("payload={mesh: missing.stl}", "payload.mesh"),
        ("payload.held=maybe", "payload.held"),
        ("task=[{goal: [0.8, 0.25], then: pick}]", "task[0].then"),
    ],
)
def test_a_bad_payload_is_a_scene_error_naming_the_key(override, key):
    whole = override.startswith(("payload=", "payload.box=", "task="))
    sets = [override] if whole else ["payload.box=[0.1,0.1,0.04]", override]
    with pytest.raises(SceneError) as e:
        load_scene(None, sets)
    assert e.value.key == key, str(e.value)


def test_a_task_s_steps_must_alternate_pick_and_place():
    with pytest.raises(SceneError, match=r"task\[1\]\.then: pick while the part is held"):
        load_scene(
            None,
            ["payload.box=[0.1,0.1,0.04]",
             "task=[{goal: [0.8, 0.25], then: pick}, {goal: [0.8, 0.3], then: pick}]"],
        )  # fmt: skip


def test_set_payload_box_widens_the_slab_and_names_the_part_in_the_closest_pair():
    scene = load_scene(None, ["payload.box=[0.10,0.50,0.04]", "grid=[40,40]"])
    assert scene.payload is not None and scene.payload.box_m == (0.10, 0.50, 0.04)
    plain = _PLANNER.slab(load_scene(None, ["grid=[40,40]"]))
    wide = _PLANNER.slab(scene)
    assert wide[0] <= -0.25 + 1e-9 and wide[1] >= 0.25 - 1e-9 and wide[0] < plain[0]
    model = _PLANNER.collision_model(scene)
    assert "workpiece" in model.owner
    # the part is checked against every obstacle and never against the cup it hangs from
    a = model.owner.index("workpiece")
    others = {model.owner[b] for x, b in model.pairs if x == a} | {
        model.owner[x] for x, b in model.pairs if b == a
    }
    assert "carry_cup" not in others
    assert {o.name for o in scene.obstacles} <= others
    assert {"carry_forearm", "carry_upper_arm", "base_link"} <= others


def test_a_too_large_part_is_refused_naming_it_and_no_file_is_written(tmp_path, capsys):
    out = tmp_path / "t.json"
    rc = main(["plan", "--set", "payload.box=[0.30,0.10,0.10]", "--json", str(out)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "the workpiece (0.30 × 0.10 × 0.10 m)" in err, err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def _replay_with_part(doc: dict, obstacles: list) -> tuple[float, str]:
    """(minimum 3-D signed distance, its pair) of every segment of a task file, from the
    file alone: yourdfpy FK of the URDF it names, coal on its primitives and on the part
    (a box on carry_cup as ``payload`` says) while ``payload_held``, against the
    obstacles and, where it lies, the part (the cup may touch it: only its overlap
    counts, less the release tolerance)."""
    u, disabled, prims = robot_of_export(doc)
    pay = doc["payload"]
    T_cup_part = np.eye(4)
    T_cup_part[:3, 3] = np.array(pay["offset"]) + [0.0, 0.0, pay["box"][2] / 2]
    part = coal.Box(*pay["box"])
    arm = load_robot(str(resolve_robot_file(doc["urdf"])))
    far = float(np.linalg.norm(np.array(pay["box"]) * [0.5, 0.5, 1.0])) + 0.2
    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    req.gjk_tolerance = 1e-12
    best = (math.inf, "")
    tf = lambda T: coal.Transform3s(T[:3, :3], T[:3, 3])  # noqa: E731
    for seg in doc["segments"]:
        solids = list(obstacles)
        lies = seg["part_lies"]
        if lies is not None:
            lo, hi = (np.array(v) for v in lies["box_world"])
            T = np.eye(4)
            T[:3, 3] = (lo + hi) / 2
            solids.append((lies["name"], coal.Box(*(hi - lo)), T))
        q = np.array([pt["positions"] for pt in seg["points"]])
        for qd in densify(arm, q, far)[0]:
            cfg = dict(doc["other_joints"]) | dict(zip(doc["joint_names"], qd, strict=True))
            u.update_cfg(np.array([cfg[n] for n in u.actuated_joint_names]))
            placed = [(ln, s, u.get_transform(ln) @ T0) for ln, T0, s in prims]
            if seg["payload_held"]:
                placed.append((pay["name"], part, u.get_transform(pay["link"]) @ T_cup_part))
            for i, (la, sa, ta) in enumerate(placed):
                for lb, sb, tb in placed[i + 1 :]:
                    if la == lb or frozenset((la, lb)) in disabled:
                        continue
                    if pay["name"] in (la, lb) and pay["link"] in (la, lb):
                        continue  # the part hangs from the cup
                    d = coal.distance(sa, tf(ta), sb, tf(tb), req, coal.DistanceResult())
                    if d < best[0]:
                        best = (d, f"{la} vs {lb}")
                for on, ob, oT in solids:
                    d = coal.distance(sa, tf(ta), ob, tf(oT), req, coal.DistanceResult())
                    if lies is not None and on == lies["name"] and la == pay["link"]:
                        # touching allowed: count only a real overlap
                        assert d >= -RELEASE_TOL_M - 1e-9, (la, on, d)
                        continue
                    if d < best[0]:
                        best = (d, f"{la} vs '{on}'")
    return best


def test_the_carry_workpiece_task_replays_clear_with_the_part_from_the_file(tmp_path, capsys):
    """The built-in task plans and certifies; its file, replayed as an outside checker
    would, keeps the margin everywhere with the part held between pick and place."""
    out = tmp_path / "t.json"
    assert main(["plan", "carry_workpiece", "--json", str(out)]) == 0
    lines = capsys.readouterr().out
    assert lines.count("  step ") == 3 and "then pick" in lines and "then place" in lines
    doc = load_trajectory(out)
    assert [s["payload_held"] for s in doc["segments"]] == [False, True, False]
    assert [s["then"] for s in doc["segments"]] == ["pick", "place", None]
    assert doc["payload"]["link"] == "carry_cup" and doc["payload"]["box"] == [0.1, 0.1, 0.04]
    for a, b in zip(doc["segments"], doc["segments"][1:], strict=False):
        np.testing.assert_allclose(a["points"][-1]["positions"], b["points"][0]["positions"])
    scene = load_scene(builtin_scenes()["carry_workpiece"])
    d, pair = _replay_with_part(doc, _obstacle_solids(scene))
    assert d >= scene.search.arm_margin_m - 1e-9, (pair, d)


def test_the_placed_part_blocks_the_retreat_s_cells():
    scene = load_scene(builtin_scenes()["carry_workpiece"])
    task = plan_task(_PLANNER, scene)
    carry, retreat = task.steps[1].plan, task.steps[2].plan
    placed = retreat.scene.obstacles[-1]
    assert placed.name == "workpiece" and retreat.scene.cup_touches == "workpiece"
    r = len(retreat.scene.obstacles) - 1
    cells = retreat.geometry.masks[r]
    assert cells.sum() >= 2  # the part covers cells besides the one the cup stood in
    assert retreat.blocked[cells].all()
    assert not carry.geometry.occupied[cells].any()  # free while it was being carried
    path = {tuple(c) for c in retreat.search.path.tolist()}
    assert not path & {tuple(c) for c in np.argwhere(cells)}


@st.composite
def carry_scenes(draw):
    """The product box with its walls moved a few centimetres, the ceiling's gap changed,
    at 30-40 cells, and a square part of random size and thickness held from the start
    to a goal inside the box (a cell centre where the arm holding it fits)."""
    doc = read_scene_document(builtin_scenes()["product_box"])
    dx = draw(st.floats(-0.03, 0.03))
    for o in doc["obstacles"][:3]:
        o["rect"][0] += dx
        o["rect"][2] += dx
    doc["obstacles"][3]["rect"][1] += draw(st.floats(-0.03, 0.03))
    n = draw(st.sampled_from([30, 40]))
    doc["grid"] = [n, n]
    s = draw(st.floats(0.02, 0.30))
    doc["payload"] = {"box": [s, s, draw(st.floats(0.01, 0.12))]}
    scene = parse_scene(doc)
    ok = _PLANNER.feasibility(scene).feasible & ~_PLANNER.geometry(scene).occupied
    x = scene.grid.centres()[..., 0]
    inside = np.argwhere(ok & (x > doc["obstacles"][1]["rect"][2]))  # beyond the inner side
    if len(inside):
        cell = inside[draw(st.integers(0, len(inside) - 1))]
        doc["goal"] = [float(v) for v in scene.grid.centres_of(np.array([cell]))[0]]
    return doc


@settings(
    max_examples=8,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(doc=carry_scenes())
def test_every_exported_carry_replays_clear_with_the_part(doc, tmp_path):
    """On random boxes and part sizes, a plan is refused or its file, replayed from the
    file alone with the part attached, keeps the margin."""
    try:
        scene = parse_scene(doc)
        task = plan_task(_PLANNER, scene)
    except (SceneError, NoPathError):
        return
    out = tmp_path / "t.json"
    write_json(out, task_document(task, _PLANNER.robot))
    f = load_trajectory(out)
    assert f["segments"][0]["payload_held"]
    d, pair = _replay_with_part(f, _obstacle_solids(scene))
    assert d >= scene.search.arm_margin_m - 1e-9, (pair, d)


def test_a_scene_with_a_payload_and_a_task_dumps_and_parses_back_the_same():
    from app.scene import dump_scene, parse_scene_text

    scene = load_scene(builtin_scenes()["carry_workpiece"])
    again = parse_scene(parse_scene_text(dump_scene(scene)), source=scene.source)
    assert again == scene


def test_a_mesh_part_plans_like_the_box_it_is(tmp_path):
    """A part given as a mesh of a box is checked as that box would be: the same shadow
    in the plan, its hull in the certificate; the carry plans and certifies."""
    import trimesh

    trimesh.creation.box(extents=(0.10, 0.10, 0.04)).export(tmp_path / "part.stl")
    doc = read_scene_document(builtin_scenes()["product_box"])
    doc["grid"] = [40, 40]
    doc["payload"] = {"mesh": "part.stl", "pose": {"xyz": [0.0, 0.0, 0.02]}}
    mesh_scene = parse_scene(doc, source=str(tmp_path / "s.yaml"))
    doc["payload"] = {"box": [0.10, 0.10, 0.04]}
    box_scene = parse_scene(doc, source=str(tmp_path / "s.yaml"))
    assert mesh_scene.payload is not None and mesh_scene.payload.mesh is not None
    np.testing.assert_allclose(mesh_scene.payload.size_m(), (0.10, 0.10, 0.04))
    a, b = (_PLANNER.feasibility(s).feasible for s in (mesh_scene, box_scene))
    assert (a == b).all()
    p = _PLANNER.plan(mesh_scene)
    assert p.certificate is not None and p.certificate.ok


@st.composite
def carry_tasks(draw):
    """The built-in pick -> place -> retreat task with the box's walls moved out, a part of
    random side and thickness (its bracket under it), and a random place point (a cell
    centre inside the box, within 0.1 m of the bottom, where the arm holding the part
    fits)."""
    doc = read_scene_document(builtin_scenes()["carry_workpiece"])
    dx = draw(st.floats(0.0, 0.03))  # further left, the wrist meets the wall at the pick
    for o in doc["obstacles"][:3]:
        o["rect"][0] += dx
        o["rect"][2] += dx
    side, t = draw(st.floats(0.04, 0.16)), draw(st.floats(0.02, 0.05))
    doc["payload"]["box"] = [side, side, t]
    pick = doc["task"][0]["goal"]
    top = pick[1] - t - 0.006
    doc["obstacles"][5]["rect"] = [0.1575, top - 0.015, 0.2175, top]
    scene = parse_scene({**doc, "task": None})  # the part held: where may it go down?
    ok = _PLANNER.feasibility(scene).feasible & ~_PLANNER.geometry(scene).occupied
    xz = scene.grid.centres()
    inner = doc["obstacles"][1]["rect"][2]
    ok &= (xz[..., 0] > inner + 0.1) & (xz[..., 1] < 0.19 + t + 0.006 + 0.1)
    cells = np.argwhere(ok)
    if len(cells):
        c = cells[draw(st.integers(0, len(cells) - 1))]
        doc["task"][1]["goal"] = [float(v) for v in xz[c[0], c[1]]]
    return doc


@settings(
    max_examples=6,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(doc=carry_tasks())
def test_every_exported_task_segment_replays_clear_with_the_part(doc, tmp_path):
    """On random boxes, part sizes and place points, a task is refused (naming its step)
    or every segment of its file, replayed from the file alone, keeps the margin with
    the part held, lying or placed as the file says."""
    scene = parse_scene(doc)
    try:
        task = plan_task(_PLANNER, scene)
    except (SceneError, NoPathError) as e:
        assert str(e).startswith("task["), str(e)
        return
    out = tmp_path / "t.json"
    write_json(out, task_document(task, _PLANNER.robot))
    f = load_trajectory(out)
    assert [s["then"] for s in f["segments"]] == ["pick", "place", None]
    d, pair = _replay_with_part(f, _obstacle_solids(scene))
    assert d >= scene.search.arm_margin_m - 1e-9, (pair, d)
