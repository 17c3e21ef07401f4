"""`narrowspace plan --set` with random values over every scene key: exit 0, or one line
and exit 2, never a traceback (and never "inf" or "nan" in what it prints)."""

from __future__ import annotations

import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app import cli

NUMBERS = st.one_of(
    st.floats(-2.0, 2.0, allow_nan=False),
    st.sampled_from([0, 1e-9, -1e-9, 1e-3, 0.05, 0.25, 0.45, 0.6, 1e6, -1e6, 1e300]),
)
"""Plausible and extreme values for a length, a weight or a rail (metres, unitless)."""

SMALL_GRID = st.integers(-1, 24)
"""Grid sizes around the valid minimum of 2, small enough to plan quickly."""


def _keys(scene: str) -> list[tuple[str, st.SearchStrategy]]:
    rect_keys = [] if scene == "cad_box" else [
        (f"obstacles[{r}].{k}[{i}]", NUMBERS)
        for r in range(5) for k, n in (("rect", 4), ("depth", 2)) for i in range(n)
    ]  # fmt: skip
    return [
        ("plane.rail", NUMBERS),
        *((f"plane.origin[{i}]", NUMBERS) for i in range(2)),
        *((f"plane.size[{i}]", NUMBERS) for i in range(2)),
        *((f"grid[{i}]", SMALL_GRID) for i in range(2)),
        *((f"obstacles[{r}].weight", NUMBERS) for r in range(5)),
        *rect_keys,
        *((f"{k}[{i}]", NUMBERS) for k in ("start", "goal") for i in range(2)),
        ("cost.C", st.one_of(NUMBERS, st.just("auto"))),
        ("cost.method", st.sampled_from(["paper", "uniform", "empirical", "x"])),
        ("cost.combine", st.sampled_from(["max", "sum", "min"])),
        ("cost.weighting", st.sampled_from(["divide", "multiply"])),
        ("search.connectivity", st.sampled_from([4, 8, 6])),
        ("search.heuristic_weight", NUMBERS),
        ("search.arm_constraints", st.booleans()),
        ("search.arm_margin", NUMBERS),
        ("trajectory.max_acceleration", NUMBERS),
        ("trajectory.smoothing", st.booleans()),
    ]


def _value(v: object) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    return repr(v) if isinstance(v, float) else str(v)


@st.composite
def overrides(draw, scene: str) -> list[str]:
    keys = _keys(scene)
    # small grids keep each plan quick; the drawn keys may still override them
    out = [f"grid=[{draw(st.integers(4, 16))},{draw(st.integers(4, 16))}]"]
    for _ in range(draw(st.integers(1, 4))):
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
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("narrowspace: error: "), (sets, err)
    assert not re.search(r"\b(inf|nan)\b", out + err, re.IGNORECASE), (sets, out, err)


@pytest.mark.parametrize("scene", ["product_box", "cad_box"])
@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_plan_with_random_set_values_exits_0_or_one_typed_line(scene, data, capsys):
    _run(scene, data.draw(overrides(scene)), capsys)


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
