"""The scene model declares each key once: every field has its YAML name, and dumping then
parsing any scene gives the scene back."""

from __future__ import annotations

import dataclasses

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from app.errors import SceneError
from app.scene import (
    COMBINES,
    CONNECTIVITIES,
    METHODS,
    WEIGHTINGS,
    CostSpec,
    Endpoint,
    Obstacle,
    Scene,
    SearchSpec,
    TrajectorySpec,
    dump_scene,
    load_scene,
    parse_scene,
    scene_to_dict,
)
from app.scene.fields import exported, section_keys, yaml_fields, yaml_keys
from app.scene.parse import TOP_KEYS
from app.scene.shapes import PolygonShape, RectShape
from app.scene.task import TaskStep
from app.scene.weld import Seam, Weld

MODEL = (Scene, Obstacle, CostSpec, SearchSpec, TrajectorySpec, Seam, Weld, TaskStep)


@pytest.mark.parametrize("cls", MODEL)
def test_every_field_but_the_source_declares_its_yaml_name(cls):
    """... and but cup_touches and moving, which a task's step sets (in no file)."""
    missing = {f.name for f in dataclasses.fields(cls)} - {f.name for f in yaml_fields(cls)}
    assert missing == ({"source", "cup_touches", "moving"} if cls is Scene else set())


def test_the_allowed_keys_are_the_declared_names():
    assert TOP_KEYS == (
        "name", "plane", "grid", "obstacles", "start", "start_cell", "goal", "goal_cell",
        "cost", "search", "trajectory", "payload", "weld", "task",
    )  # fmt: skip
    assert yaml_keys(Scene, "plane") == ("origin", "size", "rail")
    assert section_keys(CostSpec) == ("method", "C", "combine", "weighting", "empirical")
    assert yaml_keys(CostSpec, "empirical") == ("rings", "grid")
    assert yaml_keys(SearchSpec) == (
        "connectivity",
        "heuristic_weight",
        "arm_constraints",
        "arm_margin",
    )


def test_a_key_read_under_a_wrong_name_is_refused_naming_the_declared_one():
    doc = scene_to_dict(load_scene())
    doc["search"]["arm_margin_m"] = 0.01  # the field's name, not its YAML name
    with pytest.raises(
        SceneError, match=r"search\.arm_margin_m: unknown key; did you mean 'arm_margin'"
    ):
        parse_scene(doc)


def test_the_export_names_are_the_plan_blocks_settings():
    s = load_scene()
    assert exported(s.cost) == {"method": "paper", "combine": "max", "weighting": "divide"}
    assert exported(s) == {"grid": [20, 20]}
    assert list(exported(s.search)) == [
        "connectivity",
        "heuristic_weight",
        "arm_constraints",
        "arm_margin_m",
    ]
    assert exported(s.search)["arm_margin_m"] == s.search.arm_margin_m


# ------------------------------------------------------------------ round trips

_finite = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)
_pos = st.floats(0.01, 100.0, allow_nan=False, allow_infinity=False)


@st.composite
def scenes(draw) -> Scene:
    """Any valid scene of rectangles and convex polygons (inside the plane)."""
    x0, z0 = draw(_finite), draw(_finite)
    w, h = draw(st.floats(0.1, 3.0)), draw(st.floats(0.1, 3.0))
    nx, nz = draw(st.integers(2, 12)), draw(st.integers(2, 12))
    depth = st.none() | st.tuples(st.floats(-1.0, 0.0), st.floats(0.01, 1.0))
    obstacles = []
    for r in range(draw(st.integers(1, 4))):
        u0, u1 = sorted(draw(st.lists(st.floats(0.0, 1.0), min_size=2, max_size=2, unique=True)))
        v0, v1 = sorted(draw(st.lists(st.floats(0.0, 1.0), min_size=2, max_size=2, unique=True)))
        if (u1 - u0) < 1e-3 or (v1 - v0) < 1e-3:  # a sliver: rounding could close it
            u0, u1, v0, v1 = 0.2, 0.6, 0.3, 0.7
        if draw(st.booleans()):
            shape: RectShape | PolygonShape = RectShape(
                (x0 + u0 * w, z0 + v0 * h, x0 + u1 * w, z0 + v1 * h), draw(depth)
            )
        else:  # a triangle inside the rectangle's box
            shape = PolygonShape(
                (
                    (x0 + u0 * w, z0 + v0 * h),
                    (x0 + u1 * w, z0 + v0 * h),
                    (x0 + u0 * w, z0 + v1 * h),
                ),
                draw(depth),
            )
        obstacles.append(Obstacle(f"o{r}", shape, draw(_pos)))

    def endpoint():
        if draw(st.booleans()):
            return Endpoint(cell=(draw(st.integers(0, nx - 1)), draw(st.integers(0, nz - 1))))
        return Endpoint(xz_m=(x0 + draw(st.floats(0, 1)) * w, z0 + draw(st.floats(0, 1)) * h))

    rings = st.lists(_pos, min_size=1, max_size=4).map(tuple)
    grid_rows = st.tuples(*[st.tuples(*[st.floats(0.0, 9.0)] * nx)] * nz)
    empirical = draw(st.sampled_from(["rings", "grid"]))
    cost = CostSpec(
        method=draw(st.sampled_from(METHODS)),
        C=draw(st.none() | _pos),
        combine=draw(st.sampled_from(COMBINES)),
        rings=draw(rings) if empirical == "rings" else None,
        empirical_grid=draw(grid_rows) if empirical == "grid" else None,
        weighting=draw(st.sampled_from(WEIGHTINGS)),
    )
    search = SearchSpec(
        connectivity=draw(st.sampled_from(CONNECTIVITIES)),
        heuristic_weight=draw(st.floats(1.0, 10.0)),
        arm_constraints=draw(st.booleans()),
        arm_margin_m=draw(st.floats(0.0, 0.1)),
    )
    traj = TrajectorySpec(smoothing=draw(st.booleans()), max_acceleration=draw(_pos))
    return Scene(
        draw(st.text("abc xyz", min_size=1).filter(str.strip)), (x0, z0), (w, h),
        draw(_finite), (nx, nz), tuple(obstacles), endpoint(), endpoint(), cost, search, traj,
    )  # fmt: skip


@settings(max_examples=150, deadline=None)
@given(scenes())
def test_parse_of_dump_is_the_scene_for_any_scene(s):
    assert parse_scene(scene_to_dict(s)) == s
    assert parse_scene(yaml.safe_load(dump_scene(s))) == s


@settings(max_examples=50, deadline=None)
@given(scenes())
def test_every_section_field_survives_the_round_trip_when_changed(s):
    """A field the dump forgot would come back as its default: change each in turn."""
    for section in ("cost", "search", "trajectory"):
        spec = getattr(s, section)
        for f in yaml_fields(type(spec)):
            if f.metadata["check"] is None:
                continue
            value = getattr(spec, f.name)
            if isinstance(value, bool):
                other = not value
            elif f.name == "C":
                other = 7.5 if value is None else None
            elif isinstance(value, str) or f.name == "connectivity":
                choices = {
                    "method": METHODS,
                    "combine": COMBINES,
                    "weighting": WEIGHTINGS,
                    "connectivity": CONNECTIVITIES,
                }[f.name]
                other = next(c for c in choices if c != value)
            else:
                other = value + 0.5
            changed = dataclasses.replace(
                s, **{section: dataclasses.replace(spec, **{f.name: other})}
            )
            assert parse_scene(scene_to_dict(changed)) == changed, (section, f.name)


def test_a_grid_of_empirical_g_is_written_instead_of_the_rings():
    s = load_scene()
    rows = tuple(tuple(1.0 for _ in range(s.shape[0])) for _ in range(s.shape[1]))
    with_grid = dataclasses.replace(s, cost=dataclasses.replace(s.cost, empirical_grid=rows))
    doc = scene_to_dict(with_grid)
    assert doc["cost"]["empirical"] == {"grid": [list(r) for r in rows]}
    assert parse_scene(doc).cost.empirical_grid == rows


def test_the_dump_keeps_the_documented_key_order():
    doc = scene_to_dict(load_scene())
    assert list(doc) == [
        "name", "plane", "grid", "obstacles", "start", "goal", "cost", "search", "trajectory",
    ]  # fmt: skip
    assert list(doc["cost"]) == ["method", "C", "combine", "weighting", "empirical"]
    assert list(doc["obstacles"][0]) == ["name", "rect", "depth", "weight"]


def test_the_scene_layer_imports_nothing_above_it_and_no_heavy_library_at_load():
    """app.scene is the bottom of the house: planning, motion, the UI and coal import it,
    never the other way round (a module-level import; a lazy one inside a function that
    needs trimesh or shapely is fine)."""
    import ast
    from pathlib import Path

    import app.scene

    root = Path(app.scene.__file__).parent
    above = ("app.planning", "app.motion", "app.paper", "app.tools", "app.ui", "app.cli")
    heavy = ("coal", "viser", "trimesh", "shapely", "numba")
    for path in sorted(root.rglob("*.py")):
        for node in ast.parse(path.read_text()).body:
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            for name in names:
                assert not name.startswith(above + heavy), f"{path.name} imports {name}"
