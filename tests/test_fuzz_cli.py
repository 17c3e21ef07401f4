"""`narrowspace plan --set` with random values over every scene key: exit 0, or one line
and exit 2, never a traceback (and never "inf" or "nan" in what it prints)."""

from __future__ import annotations

import re

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context

from app import cli
from app.scene import builtin_scenes, read_scene_document

EXTREMES = st.sampled_from([0, 1e-9, -1e-9, 1e-3, 0.25, 0.45, 0.6, -0.6, 1e6, -1e6, 1e300])
"""Values at and past the edges for a length, a weight, a rail (metres, unitless)."""

SMALL_GRID = st.integers(-1, 24)
"""Grid sizes around the valid minimum of 2, small enough to plan quickly."""


def _near(base: float) -> st.SearchStrategy:
    """Mostly the scene's value moved a little (plans), sometimes an extreme (refusals)."""
    return st.one_of(
        st.floats(-0.15, 0.15, allow_nan=False).map(lambda d: round(base + d, 4)),
        st.floats(-2.0, 2.0, allow_nan=False),
        EXTREMES,
    )


def _keys(scene: str) -> list[tuple[str, st.SearchStrategy]]:
    """Every key of the scene's document with values to try: (key path, strategy)."""
    doc = read_scene_document(builtin_scenes()[scene])
    keys: list[tuple[str, st.SearchStrategy]] = [("plane.rail", _near(doc["plane"]["rail"]))]
    for k in ("origin", "size"):
        keys += [(f"plane.{k}[{i}]", _near(v)) for i, v in enumerate(doc["plane"][k])]
    keys += [(f"grid[{i}]", SMALL_GRID) for i in range(2)]
    for r, o in enumerate(doc["obstacles"]):
        keys.append((f"obstacles[{r}].weight", _near(o["weight"])))
        for k in ("rect", "depth"):
            keys += [(f"obstacles[{r}].{k}[{i}]", _near(v)) for i, v in enumerate(o.get(k, ()))]
    keys += [(f"{k}[{i}]", _near(v)) for k in ("start", "goal") for i, v in enumerate(doc[k])]
    return keys + [
        ("cost.C", st.one_of(_near(10.0), st.just("auto"))),
        ("cost.method", st.sampled_from(["paper", "uniform", "empirical", "x"])),
        ("cost.combine", st.sampled_from(["max", "sum", "min"])),
        ("cost.weighting", st.sampled_from(["divide", "multiply"])),
        ("cost.empirical.rings", st.sampled_from(["[8,4,2]", "[0.5]", "[]", "[-1]"])),
        ("search.connectivity", st.sampled_from([4, 8, 6])),
        ("search.heuristic_weight", _near(1.0)),
        ("search.arm_constraints", st.booleans()),
        ("search.arm_margin", _near(0.0)),
        ("trajectory.max_acceleration", _near(2.0)),
        ("trajectory.smoothing", st.booleans()),
    ]


def _value(v: object) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    return repr(v) if isinstance(v, float) else str(v)


@st.composite
def overrides(draw, scene: str) -> list[str]:
    keys = _keys(scene)
    # grids of at most 30 x 30 keep each plan quick (coarser ones mostly leave the arm no
    # room); the drawn keys may still override them
    grid = draw(st.sampled_from([None, "[20,20]", "[24,30]", "[30,30]", "random"]))
    if grid == "random":
        grid = f"[{draw(st.integers(4, 30))},{draw(st.integers(4, 30))}]"
    out = [] if grid is None else [f"grid={grid}"]
    for _ in range(draw(st.integers(1, 3))):
        key, values = draw(st.sampled_from(keys))
        out.append(f"{key}={_value(draw(values))}")
    return out


def _run(scene: str, sets: list[str], capsys, *extra: str) -> None:
    argv = ["plan", scene, *extra]
    for s in sets:
        argv += ["--set", s]
    code = cli.main(argv)  # a traceback would propagate out of here and fail the test
    out, err = capsys.readouterr()
    assert code in (0, 2), (sets, code, err)
    if currently_in_test_context():  # the statistics of the hypothesis test
        event(f"exit {code}" + (f": {err.split(':')[2].strip()}" if code else ""))
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("narrowspace: error: "), (sets, err)
    assert not re.search(r"\b(inf|nan)\b", out + err, re.IGNORECASE), (sets, out, err)


@pytest.mark.parametrize("scene", ["product_box", "cad_box"])
@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_plan_with_random_set_values_exits_0_or_one_typed_line(scene, data, tmp_path, capsys):
    """Every key of the scene (rail, plane, grid, weights, rects, depths, endpoints, cost,
    search, margins, trajectory); one run in three also exports (the 3-D check)."""
    export = data.draw(st.sampled_from([(), (), ("--json", str(tmp_path / "p.json"))]))
    _run(scene, data.draw(overrides(scene)), capsys, *export)


@pytest.mark.parametrize(
    "sets",
    [
        ["plane.rail=0.45"],
        ["plane.rail=0.5"],
        ["plane.rail=-0.6"],
        ["plane.rail=0.45", "cost.C=3"],
        ["plane.rail=0.45", "cost.combine=sum"],
    ],
)
def test_an_empty_plane_plans_or_refuses_in_one_line(sets, capsys):
    """No obstacle section reaches the arm's plane: a plan (every cell costs 1) with a
    note, never a NaN cost."""
    _run("product_box", sets, capsys)


def test_a_mesh_overlap_names_no_infinite_depth(tmp_path, capsys):
    """coal gives no depth for a primitive inside a mesh: the refusal says they meet."""
    _run("cad_box", ["plane.rail=0.25"], capsys, "--json", str(tmp_path / "p.json"))
