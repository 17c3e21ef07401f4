"""The job's scene keys: weld seams and task steps with an arm, a rail position, a named
state or a seam. Any valid job dumps and parses back the same; every refusal is one line
naming the key and what would be valid, in the CLI too (exit 2)."""

from __future__ import annotations

import copy
import dataclasses

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from app.cli import main
from app.errors import SceneError
from app.planning.planner import Planner
from app.planning.task import plan_task
from app.scene import (
    builtin_scene_path,
    dump_scene,
    load_scene,
    parse_scene,
    read_scene_document,
    scene_to_dict,
)
from app.scene.task import TaskStep
from app.scene.weld import Seam, Weld

BASE = read_scene_document(builtin_scene_path("carry_workpiece"))
PARTS = [o["name"] for o in BASE["obstacles"]] + [BASE["payload"]["name"]]
JOB = {
    "torch_angle_deg": 30,
    "seams": [
        {"name": "front edge", "from": [0.45, -0.05, 0.23], "to": [0.45, 0.05, 0.23],
         "between": ["workpiece", "bottom"]},
        {"from": [0.70, 0.0, 0.20], "to": [0.80, 0.0, 0.20], "torch_angle_deg": 10,
         "speed_mps": 0.02, "standoff": 0.01, "between": ["bottom", "back side"]},
    ],
}  # fmt: skip
STEPS = [
    {"goal": [0.1875, 0.29125], "then": "pick"},
    {"goal": [0.7875, 0.24625], "then": "place", "rail": -0.10},
    {"arm": "carry", "goal": "park"},
    {"arm": "weld", "weld": "front edge"},
    {"arm": "weld_arm", "goal": "park"},
]


def job_doc(weld: object = JOB, task: object = STEPS) -> dict:
    doc = copy.deepcopy(BASE)
    doc["weld"] = copy.deepcopy(weld)
    doc["task"] = copy.deepcopy(task)
    return doc


def test_the_design_s_job_parses_into_its_dataclasses():
    s = parse_scene(job_doc())
    edge, second = s.weld.seams
    assert s.weld.torch_angle_deg == 30.0
    assert edge == Seam(
        "front edge", (0.45, -0.05, 0.23), (0.45, 0.05, 0.23), 30.0, 0.01, 0.015,
        ("workpiece", "bottom"),
    )  # fmt: skip
    assert edge.kind == "rail" and second.kind == "plane"
    assert second.name == "seam 2" and second.torch_angle_deg == 10.0
    assert (second.speed_mps, second.standoff_m) == (0.02, 0.01)
    assert s.task[1] == TaskStep((0.7875, 0.24625), "place", "carry", -0.10)
    assert s.task[2] == TaskStep(arm="carry", goal_state="park")
    assert s.task[3] == TaskStep(arm="weld", weld_seam="front edge")
    assert s.task[4] == TaskStep(arm="weld", goal_state="park")  # the group's name, shortened
    assert s.weld.seam("seam 2") is second


def test_a_scene_without_the_new_keys_is_as_before():
    s = load_scene(builtin_scene_path("carry_workpiece"))
    assert s.weld == Weld()
    assert all(st.arm == "carry" and st.rail_m is None for st in s.task)
    assert "weld" not in scene_to_dict(s)
    assert scene_to_dict(s)["task"] == BASE["task"]


def test_set_weld_torch_angle_moves_the_seams_that_follow_the_default(tmp_path):
    path = tmp_path / "job.yaml"
    path.write_text(yaml.safe_dump(job_doc()))
    s = load_scene(path, ["weld.torch_angle_deg=45"])
    assert s.weld.torch_angle_deg == 45.0
    assert [m.torch_angle_deg for m in s.weld.seams] == [45.0, 10.0]
    assert s.weld == parse_scene(job_doc()).weld.with_torch_angle_deg(45.0)
    # on a scene with no weld key, --set makes one (with no seams)
    assert load_scene(None, ["weld.torch_angle_deg=-20"]).weld == Weld(-20.0)


def test_the_dump_writes_a_seam_s_angle_only_where_it_differs_from_the_job_s():
    doc = scene_to_dict(parse_scene(job_doc()))
    assert "torch_angle_deg" not in doc["weld"]["seams"][0]
    assert doc["weld"]["seams"][1]["torch_angle_deg"] == 10.0
    assert doc["task"][3] == {"arm": "weld", "weld": "front edge"}
    assert doc["task"][1] == {"goal": [0.7875, 0.24625], "then": "place", "rail": -0.1}


# ------------------------------------------------------------------ round trips

_coord = st.floats(0.06, 1.04, allow_nan=False)  # inside the plane's x range
_height = st.floats(0.11, 0.99, allow_nan=False)  # inside its z range
_y = st.floats(-0.5, 0.5, allow_nan=False)


@st.composite
def seams(draw, k: int) -> dict:
    y0 = draw(_y)
    if draw(st.booleans()):  # along the rail: only y changes
        x, z = draw(_coord), draw(_height)
        y1 = draw(_y.filter(lambda v: abs(v - y0) > 1e-6))
        a, b = [x, y0, z], [x, y1, z]
    else:  # in one x-z plane
        a = [draw(_coord), y0, draw(_height)]
        b = [draw(_coord), y0, draw(_height)]
        if abs(a[0] - b[0]) < 1e-6 and abs(a[2] - b[2]) < 1e-6:
            b[0] = 0.06 if a[0] > 0.5 else 1.0
    d: dict = {"from": a, "to": b, "between": draw(st.permutations(PARTS))[:2]}
    if draw(st.booleans()):
        d["name"] = f"s{k} " + draw(st.text("abc -", max_size=4))
    if draw(st.booleans()):
        d["torch_angle_deg"] = draw(st.floats(-90, 90))
    if draw(st.booleans()):
        d["speed_mps"] = draw(st.floats(0.001, 1.0))
    if draw(st.booleans()):
        d["standoff"] = draw(st.floats(0.001, 0.1))
    return d


@st.composite
def jobs(draw) -> dict:
    weld: dict = {"seams": [draw(seams(k)) for k in range(draw(st.integers(0, 4)))]}
    if draw(st.booleans()):
        weld["torch_angle_deg"] = draw(st.floats(-90, 90))
    names = [s.get("name", f"seam {k + 1}").strip() for k, s in enumerate(weld["seams"])]
    steps = copy.deepcopy(BASE["task"])  # the part's pick and place, then any moves
    for _ in range(draw(st.integers(0, 5))):
        arm = draw(st.sampled_from(["carry", "weld", "weld_arm", "carry_arm", "gantry"]))
        kind = draw(st.sampled_from(["xz", "state", "seam"]))
        step: dict = {"arm": arm}
        if kind == "seam" and names and arm not in ("carry", "carry_arm"):
            step["weld"] = draw(st.sampled_from(names))
        elif kind == "state":
            step["goal"] = draw(st.sampled_from(["park", "home", "over the box"]))
        else:
            step["goal"] = [draw(_coord), draw(_height)]
            if draw(st.booleans()):
                step["rail"] = draw(st.floats(-1.0, 1.0))
        steps.append(step)
    return job_doc(weld, steps)


@settings(max_examples=120, deadline=None)
@given(jobs())
def test_parse_of_dump_is_the_scene_for_any_job(doc):
    s = parse_scene(doc)
    assert parse_scene(scene_to_dict(s)) == s
    assert parse_scene(yaml.safe_load(dump_scene(s))) == s
    assert len(s.weld.seams) == len(doc["weld"]["seams"])
    assert len(s.task) == len(doc["task"])


@settings(max_examples=60, deadline=None)
@given(jobs(), st.floats(-90, 90))
def test_a_changed_torch_angle_survives_the_round_trip(doc, angle):
    s = parse_scene(doc)
    changed = dataclasses.replace(s, weld=s.weld.with_torch_angle_deg(angle))
    assert parse_scene(scene_to_dict(changed)) == changed


# ------------------------------------------------------------------ refusals


def _seam(**kw: object) -> dict:
    return {**JOB, "seams": [{**JOB["seams"][0], **kw}]}  # type: ignore[dict-item]


REFUSALS = [
    (
        job_doc(_seam(to=[0.50, 0.05, 0.23])),
        "weld.seams[0].to: a seam must run along the rail (only y changes) or lie in one x-z "
        "plane (same y); got from [0.45, -0.05, 0.23] to [0.5, 0.05, 0.23]",
    ),
    (
        job_doc(_seam(to=[0.45, -0.05, 0.23])),
        "weld.seams[0].to: a seam must have a length; from and to are both [0.45, -0.05, 0.23]",
    ),
    (
        job_doc(_seam(between=["workpiece", "lid"])),
        "weld.seams[0].between[1]: no obstacle or payload is named 'lid'; the scene's parts: "
        "'outer front side', 'inner front side', 'back side', 'ceiling', 'bottom', 'bracket', "
        "'workpiece'",
    ),
    (
        job_doc(_seam(between=["bottom", "bottom"])),
        "weld.seams[0].between: a seam joins two different parts, got 'bottom' twice",
    ),
    (
        job_doc(_seam(between=["bottom"])),
        "weld.seams[0].between: must be a list of 2 names [part, part] (obstacles or the "
        "payload), got ['bottom']",
    ),
    (
        job_doc(_seam(speed_mps=-0.01)),
        "weld.seams[0].speed_mps: must be a finite number > 0, got -0.01",
    ),
    (
        job_doc(_seam(standoff=-0.015)),
        "weld.seams[0].standoff: must be a finite number > 0, got -0.015",
    ),
    (
        job_doc(_seam(torch_angle_deg=120)),
        "weld.seams[0].torch_angle_deg: must be a finite number in [-90, 90] (degrees from "
        "straight down, towards +x), got 120",
    ),
    (
        job_doc({**JOB, "seams": [JOB["seams"][0], JOB["seams"][0]]}),
        "weld.seams[1].name: duplicate seam name 'front edge' (also weld.seams[0])",
    ),
    (
        job_doc({**JOB, "seams": [{**JOB["seams"][0], "name": "seam 2"}, JOB["seams"][1]]}),
        "weld.seams[1].name: duplicate seam name 'seam 2' (also weld.seams[0])",
    ),
    (
        job_doc(_seam(**{"from": [2.0, -0.05, 0.23], "to": [2.0, 0.05, 0.23]})),
        "weld.seams[0].from: (x, z) = (2, 0.23) m is outside the plane x [0.05, 1.05], z [0.1, 1]",
    ),
    (
        job_doc(_seam(stand_off=0.01)),
        "weld.seams[0].stand_off: unknown key; did you mean 'standoff'?",
    ),
    (
        job_doc({**JOB, "torch": 30}),
        "weld.torch: unknown key; valid keys: torch_angle_deg, seams",
    ),
    (
        job_doc(task=[*STEPS, {"arm": "weld", "weld": "back edge"}]),
        "task[5].weld: no seam is named 'back edge'; the scene's seams: 'front edge', 'seam 2'",
    ),
    (
        job_doc({"seams": []}, [*STEPS[:2], {"arm": "weld", "weld": "front edge"}]),
        "task[2].weld: no seam is named 'front edge'; the scene's seams: none (give weld.seams)",
    ),
    (
        job_doc(task=[{"goal": [0.1875, 0.29125], "then": "pick", "arm": "weld"}, *STEPS[1:]]),
        "task[0].then: only the carry arm picks and places (it has the cup), not 'weld'",
    ),
    (
        job_doc(task=[*STEPS, {"weld": "front edge"}]),
        "task[5].arm: the carry arm has no gun; a weld step needs arm: weld",
    ),
    (
        job_doc(task=[*STEPS, {"arm": "weld", "weld": "front edge", "then": "place"}]),
        "task[5].then: a weld step has no then (the seam sets where the gun goes); give it "
        "its own step",
    ),
    (
        job_doc(task=[*STEPS, {"arm": "weld", "weld": "front edge", "goal": [0.5, 0.5]}]),
        "task[5].goal: a weld step has no goal (the seam sets where the gun goes); give it "
        "its own step",
    ),
    (
        job_doc(task=[*STEPS, {"arm": "weld", "goal": "park", "rail": 0.3}]),
        "task[5].rail: the state 'park' sets the rail; give rail or goal: <state>, not both",
    ),
    (
        job_doc(task=[{"goal": "over the part", "then": "pick"}, *STEPS[1:]]),
        "task[0].then: a pick needs goal: [x, z], not the state 'over the part'",
    ),
    (
        job_doc(task=[*STEPS, {"arm": "weld"}]),
        "task[5].goal: missing; give goal: [x, z] (metres), goal: <state name> or weld: <seam>",
    ),
    (
        job_doc(task=[*STEPS, {"arm": "weld", "goal": [0.5, 0.5], "rail": ".inf"}]),
        "task[5].rail: must be a finite number, got '.inf'",
    ),
    (
        job_doc(task=[*STEPS, {"arm": "", "goal": [0.5, 0.5]}]),
        "task[5].arm: must be non-empty text, got ''",
    ),
    (
        job_doc(task=[*STEPS, {"arm": "weld", "goal": [0.5, 0.5], "rails": 0.1}]),
        "task[5].rails: unknown key; did you mean 'rail'?",
    ),
]


@pytest.mark.parametrize(("doc", "message"), REFUSALS, ids=lambda v: str(v)[:40])
def test_every_refusal_is_one_line_naming_the_key(doc, message):
    with pytest.raises(SceneError) as e:
        parse_scene(doc)
    assert str(e.value) == message
    assert "\n" not in str(e.value)


@pytest.mark.parametrize(("doc", "message"), REFUSALS[:1] + REFUSALS[13:17])
def test_the_cli_exits_2_with_that_line(doc, message, tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    assert main(["plan", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert message in err, err


def test_the_carry_task_planner_refuses_a_step_it_does_not_plan_naming_it():
    """Until the job is planned, a step of the weld arm, to a state or after a rail move is
    refused before anything is planned, not planned as a carry move."""
    s = parse_scene(job_doc())
    with pytest.raises(SceneError, match=r"^task\[1\]: rail: -0\.1 is not planned yet"):
        plan_task(Planner(), s)
    only_state = dataclasses.replace(s, task=(TaskStep(arm="carry", goal_state="park"),))
    with pytest.raises(SceneError, match=r"^task\[0\]: goal: park is not planned yet"):
        plan_task(Planner(), only_state)
