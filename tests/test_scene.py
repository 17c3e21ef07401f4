"""Scene loading: the schema's contract and every SceneError a user can hit."""

from __future__ import annotations

import copy

import pytest
import yaml

from app.errors import SceneError
from app.scene import (
    apply_overrides,
    builtin_scenes,
    dump_scene,
    load_scene,
    parse_scene,
    parse_scene_text,
    read_scene_document,
    scene_to_dict,
)

BASE = read_scene_document()


def doc_with(**changes):
    d = copy.deepcopy(BASE)
    for k, v in changes.items():
        d = apply_overrides(d, [f"{k}={yaml.safe_dump(v, default_flow_style=True).strip()}"])
    return d


def test_default_scene_loads_with_the_papers_five_obstacles():
    s = load_scene()
    assert [o.name for o in s.obstacles] == [
        "outer front side",
        "inner front side",
        "back side",
        "ceiling",
        "bottom",
    ]
    w = [o.weight for o in s.obstacles]
    assert w == sorted(w, reverse=True), "weights follow the paper's collision-probability order"
    assert s.shape == (20, 20)
    assert s.start.cell_in(s.grid) == (2, 6)


@pytest.mark.parametrize("name", sorted(builtin_scenes()))
def test_every_builtin_scene_loads_and_round_trips(name):
    s = load_scene(builtin_scenes()[name])
    again = parse_scene(yaml.safe_load(dump_scene(s)), source=s.source)
    assert again == s
    assert scene_to_dict(again) == scene_to_dict(s)


def test_weighting_defaults_to_the_papers_divide_and_round_trips():
    assert load_scene().cost.weighting == "divide"
    s = parse_scene(doc_with(**{"cost.weighting": "multiply"}))
    assert s.cost.weighting == "multiply"
    assert scene_to_dict(s)["cost"]["weighting"] == "multiply"
    assert parse_scene(yaml.safe_load(dump_scene(s)), source=s.source) == s


def test_start_cell_form_is_accepted():
    d = copy.deepcopy(BASE)
    del d["start"]
    d["start_cell"] = [1, 1]
    assert parse_scene(d).start.cell == (1, 1)


@pytest.mark.parametrize(
    ("changes", "key", "words"),
    [
        ({"obstacles[2].weight": -2}, "obstacles[2].weight", "finite number > 0, got -2"),
        ({"obstacles[0].weight": 0}, "obstacles[0].weight", "> 0"),
        ({"obstacles[0].weight": ".nan"}, "obstacles[0].weight", "finite"),
        ({"obstacles[0].weight": "heavy"}, "obstacles[0].weight", "finite number"),
        ({"obstacles[1].name": "outer front side"}, "obstacles[1].name", "duplicate"),
        ({"obstacles[0].rect": [0.4, 0.2, 0.3, 0.5]}, "obstacles[0].rect", "xmin < xmax"),
        ({"obstacles[0].rect": [1, 2, 3]}, "obstacles[0].rect", "[xmin, zmin, xmax, zmax]"),
        ({"obstacles[0].rect": [5, 5, 6, 6]}, "obstacles[0].rect", "entirely outside the plane"),
        ({"obstacles[0].depth": [0.3, -0.3]}, "obstacles[0].depth", "ymin < ymax"),
        ({"obstacles[0].colour": "red"}, "obstacles[0].colour", "unknown key"),
        ({"cost.C": 0}, "cost.C", "'auto' or a finite number > 0"),
        ({"cost.C": ".inf"}, "cost.C", "'auto'"),
        ({"cost.C": "big"}, "cost.C", "'auto'"),
        ({"cost.method": "magic"}, "cost.method", "paper, uniform, empirical"),
        ({"cost.combine": "avg"}, "cost.combine", "max, sum"),
        (
            {"cost.weighting": "inverse"},
            "cost.weighting",
            "must be one of divide, multiply, got 'inverse'",
        ),
        ({"cost.empirical.rings": [8, -1]}, "cost.empirical.rings[1]", "> 0"),
        ({"cost.empirical.grid": [[1, 2]]}, "cost.empirical", "either rings or grid"),
        ({"search.connectivity": 6}, "search.connectivity", "4 or 8"),
        ({"search.heuristic_weight": 0.5}, "search.heuristic_weight", ">= 1"),
        ({"search.arm_constraints": "yes please"}, "search.arm_constraints", "true or false"),
        ({"search.algorithm": "dfs"}, "search.algorithm", "unknown key"),
        ({"grid": [0, 20]}, "grid[0]", "integer >= 2"),
        ({"grid": [-3, 20]}, "grid[0]", "integer >= 2"),
        ({"grid": [20.5, 20]}, "grid[0]", "integer"),
        ({"grid": [100000, 100000]}, "grid", "at most 4,000,000 cells"),
        ({"grid": 20}, "grid", "list of 2 integers"),
        ({"plane.size": [0, 0.9]}, "plane.size[0]", "> 0"),
        ({"plane.origin": [".nan", 0]}, "plane.origin[0]", "finite"),
        ({"plane.rail": "left"}, "plane.rail", "finite number"),
        ({"start": [5.0, 5.0]}, "start", "outside the plane"),
        ({"goal": [0.1]}, "goal", "list of 2 numbers"),
        ({"trajectory.max_acceleration": -1}, "trajectory.max_acceleration", "> 0"),
        ({"nmae": "x"}, "nmae", "did you mean 'name'"),
    ],
)
def test_bad_scene_raises_scene_error_naming_the_key(changes, key, words):
    with pytest.raises(SceneError) as err:
        parse_scene(doc_with(**changes))
    msg = str(err.value)
    assert msg.startswith(f"{key}:"), msg
    assert words in msg, msg
    assert "\n" not in msg


@pytest.mark.parametrize(
    ("changes", "key"), [({"goal": [0.37, 0.30]}, "goal"), ({"start_cell": [6, 5]}, "start_cell")]
)
def test_an_endpoint_inside_an_obstacle_is_refused_when_planning(changes, key):
    """Which cells an obstacle blocks depends on the arm's slab, so the planner checks it
    (Planner.check), still as one SceneError naming the key."""
    from app.planning.planner import Planner

    d = doc_with(**changes)
    if "start_cell" in changes:
        del d["start"]
    scene = parse_scene(d)
    with pytest.raises(SceneError) as err:
        Planner().check(scene)
    msg = str(err.value)
    assert msg.startswith(f"{key}:") and "inside obstacle 'outer front side'" in msg, msg


def test_start_cell_outside_grid_and_both_forms():
    d = copy.deepcopy(BASE)
    d["start_cell"] = [40, 1]
    with pytest.raises(SceneError, match="start: give either"):
        parse_scene(d)
    del d["start"]
    with pytest.raises(SceneError, match=r"start_cell: cell \(40, 1\) is outside the 20x20 grid"):
        parse_scene(d)


def test_empirical_grid_of_wrong_shape():
    d = copy.deepcopy(BASE)
    d["cost"]["empirical"] = {"grid": [[1.0] * 20] * 19}
    with pytest.raises(
        SceneError, match=r"cost.empirical.grid: must have nz = 20 rows .* got 19 rows"
    ):
        parse_scene(d)
    d["cost"]["empirical"] = {"grid": [[1.0] * 20] * 19 + [[1.0] * 3]}
    with pytest.raises(
        SceneError, match=r"cost.empirical.grid\[19\]: must have nx = 20 numbers, got 3"
    ):
        parse_scene(d)


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("", "empty"),
        ("- 1\n- 2\n", "must be a YAML mapping, got a list"),
        ("name: [unclosed\n", "not valid YAML at line"),
        ("just text", "must be a YAML mapping, got text"),
    ],
)
def test_unreadable_documents(text, words):
    with pytest.raises(SceneError, match=words):
        parse_scene(parse_scene_text(text))


def test_missing_file_and_oversized_text(tmp_path):
    with pytest.raises(SceneError, match="does not exist"):
        load_scene(tmp_path / "nope.yaml")
    with pytest.raises(SceneError, match="at most"):
        parse_scene_text("#" * 2_000_000)


def test_overrides_set_nested_keys_and_refuse_bad_paths():
    s = load_scene(None, ["obstacles[1].weight=2", "grid=[40, 40]", "cost.C=12.5"])
    assert s.obstacles[1].weight == 2.0 and s.shape == (40, 40) and s.cost.C == 12.5
    with pytest.raises(SceneError, match="key.path=value"):
        load_scene(None, ["grid"])
    with pytest.raises(SceneError, match="index out of range"):
        load_scene(None, ["obstacles[7].weight=1"])
    with pytest.raises(SceneError, match="malformed key path"):
        load_scene(None, ["obstacles[x].weight=1"])
