"""plan(): the one entry point, its caches and its contract with the search."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from app.errors import NarrowspaceError, NoPathError
from app.planning.planner import Planner, build_cost_field, plan
from app.planning.search import astar, path_cost
from app.scene import builtin_scenes, load_scene


def paper_only(**over):
    return load_scene(
        None, ["search.arm_constraints=false", *(f"{k}={v}" for k, v in over.items())]
    )


def test_plan_result_matches_a_direct_search_on_its_cost_field():
    p = plan(paper_only(), with_trajectory=False)
    assert p.cost_field.shape == (20, 20) and p.blocked.shape == (20, 20)
    assert np.isinf(p.cost_field[p.geometry.occupied]).all()
    assert np.isfinite(p.cost_field[~p.geometry.occupied]).all()
    assert p.C_used is not None and p.cost_field[~p.geometry.occupied].min() == pytest.approx(1.0)
    r = astar(np.where(p.blocked, np.inf, p.cost_field), p.start_cell, p.goal_cell)
    assert r.cost == pytest.approx(p.path_cost, rel=1e-12)
    assert path_cost(p.cost_field, p.path_cells) == pytest.approx(p.path_cost, rel=1e-12)
    assert p.expansions == r.expansions and len(p.path_cells) == len(r.path)
    steps = np.linalg.norm(np.diff(p.path_xz_m, axis=0), axis=1)
    assert p.path_length_m == pytest.approx(steps.sum())


def test_weight_change_reuses_the_cached_geometry():
    planner = Planner()
    a = planner.plan(paper_only(), with_trajectory=False)
    b = planner.plan(paper_only(**{"obstacles[0].weight": 9}), with_trajectory=False)
    assert a.geometry is b.geometry
    assert not np.array_equal(a.cost_field, b.cost_field)
    c = planner.plan(paper_only(grid="[30,30]"), with_trajectory=False)
    assert c.geometry is not a.geometry and c.cost_field.shape == (30, 30)


def test_each_method_builds_its_own_field():
    s = paper_only()
    geom = Planner().geometry(s)
    st, go = s.start.cell_in(s.grid), s.goal.cell_in(s.grid)
    for method in ("uniform", "empirical", "paper"):
        sc = dataclasses.replace(s, cost=dataclasses.replace(s.cost, method=method))
        f = build_cost_field(sc, geom, st, go)
        assert np.isinf(f.G[geom.occupied]).all()
        if method == "empirical":
            assert f.G[st] == 0 and f.G[go] == 0


def test_a_walled_off_goal_raises_no_path():
    s = paper_only(**{"obstacles[3].rect": "[0.3,0.55,1.05,1.0]"})
    with pytest.raises(NoPathError, match="no path"):
        plan(s, with_trajectory=False)


def test_start_only_changes_follow_a_cached_cost_to_go_and_stay_optimal():
    planner = Planner()
    starts = ["[0.10, 0.30]", "[0.20, 0.50]", "[0.12, 0.80]", "[0.25, 0.15]"]
    plans = [
        planner.plan(paper_only(start=s, grid="[40,40]"), with_trajectory=False, reuse=True)
        for s in starts
    ]
    # a new field searches; the second start for it builds the cost-to-go and follows it
    assert [p.expansions_pending for p in plans] == [False, True, True, True]
    for p in plans:
        fresh = plan(p.scene, with_trajectory=False)
        assert p.path_cost == pytest.approx(fresh.path_cost, rel=1e-12)
        assert tuple(p.path_cells[0]) == p.start_cell and tuple(p.path_cells[-1]) == p.goal_cell
        assert path_cost(p.cost_field, p.path_cells) == p.path_cost
        done = planner.complete(p)
        assert not done.expansions_pending and done.expansions == fresh.expansions
        np.testing.assert_array_equal(done.path_cells, p.path_cells)
    assert plans[2].info()["expansions"] is None


def test_weight_change_never_reuses_a_stale_cost_to_go():
    planner = Planner()
    for s in ("[0.10, 0.30]", "[0.20, 0.50]"):
        planner.plan(paper_only(start=s), with_trajectory=False, reuse=True)
    p = planner.plan(
        paper_only(start="[0.12, 0.80]", **{"obstacles[0].weight": 0.5}),
        with_trajectory=False,
        reuse=True,
    )
    assert not p.expansions_pending
    assert p.path_cost == pytest.approx(plan(p.scene, with_trajectory=False).path_cost, rel=1e-12)


@pytest.mark.parametrize("name", sorted(builtin_scenes()))
def test_every_builtin_scene_plans_and_arm_scenes_get_a_clear_trajectory(name):

    s = load_scene(builtin_scenes()[name])
    p = plan(s)
    if s.search.arm_constraints:
        assert p.trajectory is not None and p.trajectory.min_clearance_m > 0
        assert p.feasible is not None and (p.blocked >= ~p.feasible).all()
    else:
        # these scenes show the paper's blind spot: the cup fits, the arm does not
        assert p.trajectory is None and "overlaps" in (p.trajectory_error or "")
        with pytest.raises(NarrowspaceError, match="not reachable by the carry arm|touches"):
            plan(dataclasses.replace(s, search=dataclasses.replace(s.search, arm_constraints=True)))


def test_arm_margin_change_never_reuses_a_stale_cost_to_go():
    """The margin changes the arm-feasible cells, hence the search costs: no reuse."""
    planner = Planner()
    for s in ("[0.10, 0.30]", "[0.12, 0.36]"):
        planner.plan(load_scene(None, [f"start={s}"]), with_trajectory=False, reuse=True)
    p = planner.plan(
        load_scene(None, ["start=[0.10, 0.33]", "search.arm_margin=0.02"]),
        with_trajectory=False,
        reuse=True,
    )
    assert not p.expansions_pending
    assert p.path_cost == pytest.approx(plan(p.scene, with_trajectory=False).path_cost, rel=1e-12)
