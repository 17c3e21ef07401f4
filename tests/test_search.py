"""Weighted A* against a plain Dijkstra oracle, on random grids and every cost method, and
its open list against a binary heap (heapq) on the same keys."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from app.errors import NoPathError
from app.planning.cost import empirical_cost, paper_cost, taxicab_distance, uniform_cost
from app.planning.search import astar, cost_to_go, path_cost


def dijkstra(costs: np.ndarray, start, goal, connectivity: int) -> float:
    """Textbook Dijkstra with the same step rules (no corner cutting, sqrt2 diagonals)."""
    nx, nz = costs.shape
    dist = {start: 0.0}
    heap = [(0.0, start)]
    steps = [(1, 0), (-1, 0), (0, 1), (0, -1)]
    if connectivity == 8:
        steps += [(1, 1), (1, -1), (-1, 1), (-1, -1)]
    done = set()
    while heap:
        d, u = heapq.heappop(heap)
        if u in done:
            continue
        done.add(u)
        if u == goal:
            return d
        for di, dj in steps:
            v = (u[0] + di, u[1] + dj)
            if not (0 <= v[0] < nx and 0 <= v[1] < nz) or not np.isfinite(costs[v]):
                continue
            c = costs[v]
            if di and dj:
                if not (np.isfinite(costs[u[0], v[1]]) and np.isfinite(costs[v[0], u[1]])):
                    continue
                c *= math.sqrt(2)
            if d + c < dist.get(v, math.inf):
                dist[v] = d + c
                heapq.heappush(heap, (d + c, v))
    return math.inf


@st.composite
def problems(draw):
    nx, nz = draw(st.integers(2, 14)), draw(st.integers(2, 14))
    blocked = draw(
        hnp.arrays(bool, (nx, nz), elements=st.booleans().map(lambda b: b and draw(st.booleans())))
    )
    free = np.argwhere(~blocked)
    if len(free) < 2:
        blocked[:] = False
        blocked[0, 0] = True
        free = np.argwhere(~blocked)
    a, b = draw(st.lists(st.integers(0, len(free) - 1), min_size=2, max_size=2, unique=True))
    start, goal = tuple(int(v) for v in free[a]), tuple(int(v) for v in free[b])
    method = draw(st.sampled_from(["uniform", "empirical", "paper-max", "paper-sum", "random"]))
    if method == "uniform" or not blocked.any():
        costs = uniform_cost(blocked).G
    elif method == "empirical":
        costs = empirical_cost(taxicab_distance(blocked), blocked, start, goal, rings=[8, 4, 2]).G
    elif method.startswith("paper"):
        C = draw(st.one_of(st.none(), st.floats(0.01, 50)))
        w = draw(st.floats(0.2, 5))
        costs = paper_cost(taxicab_distance(blocked)[None], [w], blocked, C, method.split("-")[1]).G
    else:  # arbitrary positive costs, also below 1
        vals = draw(hnp.arrays(float, (nx, nz), elements=st.floats(0.01, 20)))
        costs = np.where(blocked, np.inf, vals)
    return costs, start, goal, draw(st.sampled_from([4, 8]))


@given(problems())
def test_astar_cost_matches_dijkstra_on_every_random_grid(problem):
    costs, start, goal, conn = problem
    expect = dijkstra(costs, start, goal, conn)
    if math.isinf(expect):
        with pytest.raises(NoPathError):
            astar(costs, start, goal, conn)
        return
    r = astar(costs, start, goal, conn)
    assert r.cost == pytest.approx(expect, rel=1e-9, abs=1e-12)
    # the returned path is a valid path whose cost is the reported cost
    assert tuple(r.path[0]) == start and tuple(r.path[-1]) == goal
    steps = np.abs(np.diff(r.path, axis=0))
    assert (steps.max(axis=1) == 1).all() and (steps.sum(axis=1) <= (2 if conn == 8 else 1)).all()
    assert np.isfinite(costs[r.path[:, 0], r.path[:, 1]]).all()
    assert path_cost(costs, r.path) == pytest.approx(r.cost, rel=1e-12)
    assert 1 <= r.expansions <= np.isfinite(costs).sum()
    assert r.expanded.sum() == r.expansions


@given(problems(), st.floats(1.0, 5.0))
def test_weighted_astar_cost_is_within_epsilon_of_optimal(problem, eps):
    costs, start, goal, conn = problem
    expect = dijkstra(costs, start, goal, conn)
    if math.isinf(expect):
        return
    r = astar(costs, start, goal, conn, heuristic_weight=eps)
    assert expect - 1e-9 <= r.cost <= eps * expect * (1 + 1e-9) + 1e-12


def heapq_astar(costs: np.ndarray, start, goal, connectivity: int, eps: float = 1.0):
    """The kernel's A*, step for step, with heapq as the open list: the same f (in the same
    float64 arithmetic), the same (f, distance tie, padded node index) order, the same
    heuristic scaling. Returns (expansions, expanded mask, path, cost)."""
    nx, nz = costs.shape
    shift = max(1, nz.bit_length())
    conn8 = connectivity == 8
    r2 = 1.4142135623730951
    free = np.isfinite(costs)
    others = free.copy()
    others[start] = others[goal] = False
    hmin = float(costs[others].min()) if others.any() else 0.0
    slack = max(0.0, hmin - float(costs[goal])) * (r2 if conn8 else 1.0)

    def f_and_tie(v, g):
        di, dj = abs(v[0] - goal[0]), abs(v[1] - goal[1])
        if conn8:
            lo = min(di, dj)
            d = float(max(di, dj) - lo) + r2 * float(lo)
            tie = int(d * 1024.0)
        else:
            tie = di + dj
            d = float(tie)
        h = hmin * d - slack
        return g + eps * (h if h > 0.0 else 0.0), tie

    steps = [(1, 0), (-1, 0), (0, 1), (0, -1)]
    if conn8:
        steps += [(1, 1), (1, -1), (-1, 1), (-1, -1)]
    g = {start: 0.0}
    parent = {}
    closed = np.zeros(costs.shape, bool)
    heap = [(0.0, 0, 0, start)]
    expansions = 0
    while heap:
        _, _, _, u = heapq.heappop(heap)
        if closed[u]:
            continue
        closed[u] = True
        expansions += 1
        if u == goal:
            path = [u]
            while path[-1] != start:
                path.append(parent[path[-1]])
            return expansions, closed, np.array(path[::-1]), g[u]
        for di, dj in steps:
            v = (u[0] + di, u[1] + dj)
            if not (0 <= v[0] < nx and 0 <= v[1] < nz) or not free[v] or closed[v]:
                continue
            if di and dj and not (free[u[0], v[1]] and free[v[0], u[1]]):
                continue
            ng = g[u] + (costs[v] * r2 if di and dj else costs[v])
            if ng < g.get(v, math.inf):
                g[v] = ng
                parent[v] = u
                f, tie = f_and_tie(v, ng)
                heapq.heappush(heap, (f, tie, ((v[0] + 1) << shift) + v[1], v))
    return expansions, closed, None, math.inf


def assert_same_search(costs, start, goal, conn, eps):
    expansions, closed, path, cost = heapq_astar(costs, start, goal, conn, eps)
    if path is None:
        with pytest.raises(NoPathError):
            astar(costs, start, goal, conn, eps)
        return
    r = astar(costs, start, goal, conn, eps)
    assert r.expansions == expansions
    np.testing.assert_array_equal(r.expanded, closed)
    np.testing.assert_array_equal(r.path, path)
    assert r.cost == cost


@given(problems(), st.sampled_from([1.0, 1.0, 1.5, 4.0]))
def test_open_list_pops_exactly_what_a_binary_heap_pops(problem, eps):
    """Same expansions, expanded cells, path and cost (to the bit) as heapq on the same keys,
    for every cost method; eps > 1 makes f non-monotone (pushes below the last pop)."""
    costs, start, goal, conn = problem
    assert_same_search(costs, start, goal, conn, eps)


@pytest.mark.parametrize("conn", [4, 8])
@pytest.mark.parametrize("eps", [1.0, 2.5])
def test_open_list_on_plateaus_and_free_cells(conn, eps):
    """Many equal f values (uniform costs, and G = 0 cells that make hmin 0 and f = g), with
    walls; the queue must still pop in the binary heap's exact order."""
    rng = np.random.default_rng(7)
    for k in range(6):
        costs = np.ones((40, 37))
        costs[rng.random(costs.shape) < 0.2] = np.inf
        if k % 2:
            costs[rng.random(costs.shape) < 0.1] = 0.0  # G = 0 cells: hmin = 0
        start, goal = (0, 0), (39, 36)
        costs[start] = costs[goal] = 0.0  # the empirical method's start and goal
        assert_same_search(costs, start, goal, conn, eps)


def test_long_diagonal_grids_keep_the_node_index_exact():
    """An 8-neighbour distance tie above 2**21 (octile distance >= 2048 cells) once rounded
    the node index out of a float64 heap key."""
    costs = np.ones((3, 3000))
    costs[1, 1:-1] = np.inf  # two lanes joined at both ends
    r = astar(costs, (0, 0), (2, 2999), connectivity=8)
    assert r.cost == pytest.approx(dijkstra(costs, (0, 0), (2, 2999), 8), rel=1e-12)
    assert (np.abs(np.diff(r.path, axis=0)).max(axis=1) == 1).all()


def test_no_path_raises_with_reason():
    costs = np.ones((5, 5))
    costs[2, :] = np.inf
    with pytest.raises(NoPathError, match="no path"):
        astar(costs, (0, 0), (4, 4))


def test_diagonal_may_not_cut_a_corner():
    costs = np.ones((2, 2))
    costs[1, 0] = np.inf
    costs[0, 1] = np.inf
    with pytest.raises(NoPathError):
        astar(costs, (0, 0), (1, 1), connectivity=8)


def test_start_equals_goal_is_a_one_cell_path():
    r = astar(np.ones((3, 3)), (1, 1), (1, 1))
    assert r.path.tolist() == [[1, 1]] and r.cost == 0.0 and r.expansions == 1


def test_ties_break_deterministically():
    costs = np.ones((30, 30))
    a = astar(costs, (0, 0), (29, 29))
    b = astar(costs.copy(), (0, 0), (29, 29))
    np.testing.assert_array_equal(a.path, b.path)
    assert a.expansions == b.expansions == 59  # straight to the goal on a plateau


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="NaN or a negative"):
        astar(np.array([[1.0, -1.0]]), (0, 0), (0, 1))
    with pytest.raises(ValueError, match="connectivity"):
        astar(np.ones((2, 2)), (0, 0), (1, 1), connectivity=6)
    with pytest.raises(ValueError, match="heuristic_weight"):
        astar(np.ones((2, 2)), (0, 0), (1, 1), heuristic_weight=0.5)
    with pytest.raises(ValueError, match="outside"):
        astar(np.ones((2, 2)), (0, 0), (2, 1))
    with pytest.raises(NoPathError, match="blocked"):
        astar(np.array([[np.inf, 1.0]]), (0, 0), (0, 1))


def test_read_only_and_writable_costs_share_one_compiled_kernel():
    """The planner's costs are read-only; numba would otherwise compile the search twice."""
    from app.planning.search import _solve

    costs = np.ones((4, 5))
    astar(costs, (0, 0), (3, 4))
    frozen = costs.copy()
    frozen.setflags(write=False)
    astar(frozen, (0, 0), (3, 4), connectivity=8)
    cost_to_go(frozen, (3, 4))
    assert len(_solve.signatures) == 1
