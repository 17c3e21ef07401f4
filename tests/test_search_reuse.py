"""Goal-rooted reuse: cost_to_go + descend agree with a Dijkstra oracle and with astar."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from test_search import dijkstra, problems

from app.errors import NoPathError
from app.planning.search import astar, cost_to_go, descend, path_cost


@given(problems())
def test_cost_to_go_matches_dijkstra_from_every_start(problem):
    """cost_to_go(goal)[s] is the oracle's optimum for every start s (inf if cut off)."""
    costs, _, goal, conn = problem
    ctg = cost_to_go(costs, goal, conn)
    assert ctg.cost.shape == costs.shape
    for s in map(tuple, np.argwhere(np.isfinite(costs))[:12]):
        expect = dijkstra(costs, s, goal, conn)
        if math.isinf(expect):
            assert math.isinf(ctg.cost[s])
        else:
            assert ctg.cost[s] == pytest.approx(expect, rel=1e-9, abs=1e-12)
    assert np.isinf(ctg.cost[~np.isfinite(costs)]).all()


@given(problems())
def test_descend_walks_an_optimal_valid_path(problem):
    """descend(start) is a valid path, start first, whose cost is astar's optimum."""
    costs, start, goal, conn = problem
    ctg = cost_to_go(costs, goal, conn)
    if math.isinf(ctg.cost[start]):
        with pytest.raises(NoPathError):
            descend(ctg, start)
        return
    path = descend(ctg, start)
    assert tuple(path[0]) == start and tuple(path[-1]) == goal
    steps = np.abs(np.diff(path, axis=0))
    if len(path) > 1:
        assert (steps.max(axis=1) == 1).all()
        assert (steps.sum(axis=1) <= (2 if conn == 8 else 1)).all()
    assert np.isfinite(costs[path[:, 0], path[:, 1]]).all()
    r = astar(costs, start, goal, conn)
    assert path_cost(costs, path) == pytest.approx(r.cost, rel=1e-9, abs=1e-12)
    assert ctg.cost[start] == pytest.approx(r.cost, rel=1e-9, abs=1e-12)


def test_descend_never_cuts_a_corner():
    costs = np.ones((3, 3))
    costs[1, 0] = np.inf
    ctg = cost_to_go(costs, (2, 0), connectivity=8)
    path = descend(ctg, (0, 0))
    assert path_cost(costs, path) == pytest.approx(astar(costs, (0, 0), (2, 0), 8).cost)
    assert len(path) == 5  # around the blocked cell: no diagonal past its corner


def test_blocked_or_walled_off_start_raises():
    costs = np.ones((4, 4))
    costs[2, :] = np.inf
    ctg = cost_to_go(costs, (3, 3))
    with pytest.raises(NoPathError):
        descend(ctg, (0, 0))
    with pytest.raises(NoPathError):
        descend(ctg, (2, 1))
    with pytest.raises(NoPathError, match="blocked"):
        cost_to_go(costs, (2, 2))
