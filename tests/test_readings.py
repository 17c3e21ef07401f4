"""The readings study: every reading is an exact, independently checked variant of A*."""

from __future__ import annotations

import dataclasses
import heapq
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from app.errors import NoPathError, SceneError
from app.paper import readings as rd
from app.paper.experiments import FIGURE8_SIZES, TABLE1_METHODS, paper_setting
from app.planning.cost import empirical_cost, paper_cost, taxicab_distance, uniform_cost
from app.planning.planner import Planner
from app.planning.search import astar
from app.scene import load_scene

ORTH = ((1, 0), (-1, 0), (0, 1), (0, -1))  # the search's neighbour order
DIAG = ((1, 1), (1, -1), (-1, 1), (-1, -1))


def neighbours(costs, u, connectivity):
    """(v, step cost) in the search's order; no corner cutting."""
    nx, nz = costs.shape
    for di, dj in ORTH + (DIAG if connectivity == 8 else ()):
        v = (u[0] + di, u[1] + dj)
        if not (0 <= v[0] < nx and 0 <= v[1] < nz) or not np.isfinite(costs[v]):
            continue
        if di and dj:
            if not (np.isfinite(costs[u[0], v[1]]) and np.isfinite(costs[v[0], u[1]])):
                continue
            yield v, costs[v] * math.sqrt(2)
        else:
            yield v, costs[v]


def dijkstra_all(costs, start, connectivity):
    """Cheapest cost from ``start`` to every cell (textbook Dijkstra)."""
    dist = {start: 0.0}
    heap = [(0.0, start)]
    done = set()
    while heap:
        d, u = heapq.heappop(heap)
        if u in done:
            continue
        done.add(u)
        for v, c in neighbours(costs, u, connectivity):
            if d + c < dist.get(v, math.inf):
                dist[v] = d + c
                heapq.heappush(heap, (d + c, v))
    return dist


def distance(u, goal, connectivity):
    di, dj = abs(u[0] - goal[0]), abs(u[1] - goal[1])
    if connectivity == 8:
        return max(di, dj) - min(di, dj) + math.sqrt(2) * min(di, dj)
    return float(di + dj)


@st.composite
def problems(draw, min_cost=0.01, methods=("uniform", "empirical", "paper", "random")):
    """A random grid with a connected start and goal, and one of the cost methods."""
    nx, nz = draw(st.integers(2, 12)), draw(st.integers(2, 12))
    blocked = draw(
        hnp.arrays(bool, (nx, nz), elements=st.booleans().map(lambda b: b and draw(st.booleans())))
    )
    free = np.argwhere(~blocked)
    if len(free) < 2:
        blocked[:] = False
        free = np.argwhere(~blocked)
    a, b = draw(st.lists(st.integers(0, len(free) - 1), min_size=2, max_size=2, unique=True))
    start, goal = tuple(int(v) for v in free[a]), tuple(int(v) for v in free[b])
    conn = draw(st.sampled_from([4, 8]))
    method = draw(st.sampled_from(methods))
    if method == "uniform" or not blocked.any():
        costs = uniform_cost(blocked).G
    elif method == "empirical":
        costs = empirical_cost(taxicab_distance(blocked), blocked, start, goal, rings=[8, 4, 2]).G
    elif method == "paper":
        costs = paper_cost(taxicab_distance(blocked)[None], [draw(st.floats(0.2, 5))], blocked).G
    else:
        vals = draw(hnp.arrays(float, (nx, nz), elements=st.floats(min_cost, 20)))
        costs = np.where(blocked, np.inf, vals)
    if not math.isfinite(dijkstra_all(costs, start, conn).get(goal, math.inf)):
        blocked = np.zeros_like(blocked)  # keep the draw, make it solvable
        costs = np.where(np.isfinite(costs), costs, 1.0)
    return costs, start, goal, conn


# ----------------------------------------------------------------- the exact baseline


@pytest.mark.parametrize("connectivity", [4, 8])
def test_exact_reading_is_app_search_astar_on_the_shipped_scene(connectivity):
    scene = load_scene()
    planner = Planner()
    exact = dataclasses.replace(rd.EXACT, connectivity=connectivity)
    f = rd.method_fields(scene)
    for method in TABLE1_METHODS:
        s = paper_setting(scene, method)
        s = dataclasses.replace(s, search=dataclasses.replace(s.search, connectivity=connectivity))
        p = planner.plan(s, with_trajectory=False)
        o = rd.search(f.costs(method, exact), f.start, f.goal, exact, method, f.C)
        assert o.expanded == p.expansions
        assert np.array_equal(o.path, p.path_cells)
        assert o.cost == p.path_cost  # to the last bit


@given(problems())
def test_exact_reading_matches_app_search_astar_on_every_random_grid(problem):
    costs, start, goal, conn = problem
    exact = dataclasses.replace(rd.EXACT, connectivity=conn)
    r = astar(costs, start, goal, connectivity=conn)
    o = rd.search(costs, start, goal, exact)
    assert (o.expanded, o.cost) == (r.expansions, r.cost)
    assert np.array_equal(o.path, r.path)


@given(problems(), st.sampled_from([1.5, 2.0, 5.0]))
def test_epsilon_readings_are_app_search_astar_with_that_heuristic_weight(problem, eps):
    costs, start, goal, conn = problem
    r = astar(costs, start, goal, connectivity=conn, heuristic_weight=eps)
    o = rd.search(costs, start, goal, rd.Reading("e", "e", epsilon=eps, connectivity=conn))
    assert (o.expanded, o.cost) == (r.expansions, r.cost)
    assert np.array_equal(o.path, r.path)


@given(problems(methods=("paper",)))
def test_h_c_reading_is_app_search_astar_weighted_by_c_on_the_formulas_field(problem):
    """With C auto the formula's smallest G is 1, so h = C * distance is app.planning.search's
    heuristic with heuristic_weight = C."""
    costs, start, goal, conn = problem
    if rd._min_cost(costs, start, goal) != 1.0:
        return  # start and goal are the only free cells, or their G is the smallest
    C = float(np.nanmax(np.where(np.isfinite(costs), costs, np.nan)))  # any C > 0 would do
    h_c = dataclasses.replace(rd.reading_by_name(["h-C"])[0], connectivity=conn)
    r = astar(costs, start, goal, connectivity=conn, heuristic_weight=C)
    o = rd.search(costs, start, goal, h_c, "paper", C)
    assert (o.expanded, o.cost) == (r.expansions, r.cost)
    assert np.array_equal(o.path, r.path)


def test_h_c_readings_on_the_shipped_scene_are_app_search_astar_weighted_by_c():
    f = rd.method_fields(load_scene())
    for name, conn in (("h-C", 4), ("h-C+8-neighbour", 8)):
        r = astar(f.paper, f.start, f.goal, connectivity=conn, heuristic_weight=f.C)
        o = rd.search(f.paper, f.start, f.goal, rd.reading_by_name([name])[0], "paper", f.C)
        assert (o.expanded, o.cost) == (r.expansions, r.cost)
        assert np.array_equal(o.path, r.path)


def test_method_fields_are_the_arrays_narrowspace_experiments_searches():
    scene = load_scene()
    planner = Planner()
    for size in (None, 14):
        f = rd.method_fields(scene, size)
        for method in TABLE1_METHODS:
            p = planner.plan(paper_setting(scene, method, size), with_trajectory=False)
            searched = np.where(p.blocked, np.inf, p.cost_field)
            assert np.array_equal(f.costs(method, rd.EXACT), searched)
            assert (f.start, f.goal) == (p.start_cell, p.goal_cell)


# --------------------------------------------------------------- search properties


@given(problems(), st.sampled_from(rd._TIES), st.booleans())
def test_consistent_readings_find_the_optimum_whatever_the_ties_and_reopening(
    problem, ties, reopen
):
    costs, start, goal, conn = problem
    reading = rd.Reading("t", "t", ties=ties, reopen=reopen, connectivity=conn)
    o = rd.search(costs, start, goal, reading)
    assert o.cost == pytest.approx(dijkstra_all(costs, start, conn)[goal], rel=1e-12, abs=1e-12)
    assert o.expanded <= o.pops <= o.generated


@given(problems(), st.sampled_from(rd._TIES))
def test_expansions_lie_between_the_surely_and_the_possibly_expanded_cells(problem, ties):
    """A* with a consistent h expands every cell with g* + h < C* and none with
    g* + h > C*, whatever the tie rule (Hart, Nilsson and Raphael 1968)."""
    costs, start, goal, conn = problem
    reading = rd.Reading("t", "t", ties=ties, connectivity=conn)
    hmin = rd._min_cost(costs, start, goal)
    hk, slack = rd.heuristic_params(reading, "x", None, hmin, float(costs[goal]))
    g = dijkstra_all(costs, start, conn)
    best = g[goal]
    f = [gv + max(0.0, hk * distance(u, goal, conn) - slack) for u, gv in g.items()]
    tol = 1e-9 * max(1.0, best)
    surely = sum(v < best - tol for v in f)
    possibly = sum(v <= best + tol for v in f)
    o = rd.search(costs, start, goal, reading)
    assert surely + 1 <= o.expanded <= possibly  # + 1: the goal itself


@given(problems(), st.sampled_from([1.5, 2.0, 5.0]), st.booleans(), st.sampled_from(rd._TIES))
def test_inflated_epsilon_readings_stay_within_epsilon_times_the_optimum(
    problem, eps, reopen, ties
):
    costs, start, goal, conn = problem
    reading = rd.Reading("e", "e", epsilon=eps, reopen=reopen, ties=ties, connectivity=conn)
    o = rd.search(costs, start, goal, reading)
    assert o.cost <= eps * dijkstra_all(costs, start, conn)[goal] * (1 + 1e-12) + 1e-12


@given(problems(methods=("uniform",)))
def test_g_entered_on_uniform_cost_is_greedy_best_first_search(problem):
    """With G = 1 everywhere, g = G(v) makes f = 1 + h: pure greedy best-first search,
    here written from scratch (order by distance to the goal, then the lower cell)."""
    costs, start, goal, _ = problem
    heap = [(distance(start, goal, 4), start)]
    parent = {start: None}
    closed = set()
    expanded = 0
    while heap:
        _, u = heapq.heappop(heap)
        if u in closed:
            continue
        closed.add(u)
        expanded += 1
        if u == goal:
            break
        for v, _ in neighbours(costs, u, 4):
            if v not in parent:
                parent[v] = u
                heapq.heappush(heap, (distance(v, goal, 4), v))
    path = [goal]
    while parent[path[-1]] is not None:
        path.append(parent[path[-1]])
    o = rd.search(costs, start, goal, rd.reading_by_name(["g-entered"])[0])
    assert o.expanded == expanded
    assert o.path.tolist() == [list(c) for c in path[::-1]]


def expansions_by_networkx(costs, start, goal, scale):
    """(path, cells expanded, goal included) of networkx's astar_path on the grid
    (entering costs as edge weights, h = scale * Manhattan)."""
    nx = pytest.importorskip("networkx")
    G = nx.DiGraph()
    for i, j in np.argwhere(np.isfinite(costs)):
        u = (int(i), int(j))
        G.add_node(u)
        for v, c in neighbours(costs, u, 4):
            G.add_edge(u, v, weight=float(c))
    expansions = []

    class Adjacency(dict):
        """astar_path reads ``G._adj[node]`` once per expansion: count those reads (a
        count by weight calls would merge a cell expanded twice in a row)."""

        def __getitem__(self, u):
            expansions.append(u)
            return super().__getitem__(u)

    G._adj = Adjacency(G._adj)
    path = nx.astar_path(
        G, start, goal, heuristic=lambda u, t: scale * distance(u, t, 4), weight="weight"
    )
    return path, len(expansions) + 1  # the goal: returned when popped, not expanded


@given(problems(min_cost=1.0, methods=("uniform", "paper", "random")), st.sampled_from([1, 5]))
def test_networkx_reading_is_networkx_astar_path_expansion_for_expansion(problem, scale):
    """networkx's astar_path on the same grid: the same path and the same cells
    explored, re-explorations included (scale 5 makes h inconsistent, so closed cells
    reopen; with float rounding even scale 1 can pop a cell's older entry first, which
    networkx expands too)."""
    costs, start, goal, _ = problem
    path, explored = expansions_by_networkx(costs, start, goal, scale)
    reading = dataclasses.replace(rd.reading_by_name(["networkx"])[0], epsilon=float(scale))
    o = rd.search(costs, start, goal, reading)
    assert o.path.tolist() == [list(c) for c in path]
    assert o.expanded == explored


# Costs one ulp above 1.5 and 3 (the paper's formula after rounding): two entries of a cell whose f
# round to the same float, the older (larger g) first in FIFO order.
ROUNDING_TIE = (
    "ab11bbaa1",
    "1abbaa11a",
    "aaaa11aab",
    "1111aabb1",
    "aaaabb111",
    "bbbbbb11b",
    "b11baabba",
    "abba11aa1",
    "1abbaabba",
    "ab11bb11b",
)


def test_networkx_expands_a_cells_older_entry_when_float_rounding_ties_it():
    """On this grid networkx pops a cell's older entry first (equal f after rounding,
    FIFO) and expands it; the ``networkx`` reading does the same (``lazy``), a reading
    that skips the stale entry expands fewer cells."""
    letters = {"1": 1.0, "b": 1.5000000000000002, "a": 3.0000000000000004}
    costs = np.array([[letters[ch] for ch in row] for row in ROUNDING_TIE])
    start, goal = (6, 5), (0, 0)
    path, explored = expansions_by_networkx(costs, start, goal, 1)
    reading = rd.reading_by_name(["networkx"])[0]
    o = rd.search(costs, start, goal, reading)
    assert o.expanded == explored and o.path.tolist() == [list(c) for c in path]
    strict = rd.search(costs, start, goal, dataclasses.replace(reading, lazy=False))
    assert strict.expanded < explored


@given(problems(methods=("uniform", "empirical", "paper", "random")))
def test_redblob_reading_counts_the_loop_of_red_blob_games_implementation(problem):
    """Red Blob Games' a_star_search, transcribed: a heap of (priority, location), no
    closed set, cost_so_far; its loop runs once per pop (``pops``), and it pushes once
    per improvement (``generated``)."""
    costs, start, goal, _ = problem
    frontier = [(0.0, start)]
    came_from = {start: None}
    cost_so_far = {start: 0.0}
    loops = 0
    pushes = 1
    while frontier:
        _, current = heapq.heappop(frontier)
        loops += 1
        if current == goal:
            break
        for nxt, c in neighbours(costs, current, 4):
            new_cost = cost_so_far[current] + c
            if nxt not in cost_so_far or new_cost < cost_so_far[nxt]:
                cost_so_far[nxt] = new_cost
                heapq.heappush(frontier, (new_cost + distance(nxt, goal, 4), nxt))
                pushes += 1
                came_from[nxt] = current
    path = [goal]
    while came_from[path[-1]] is not None:
        path.append(came_from[path[-1]])
    reading = rd.reading_by_name(["redblob"])[0]
    o = rd.search(costs, start, goal, reading)
    assert o.steps(reading.steps) == loops
    assert o.generated == pushes
    assert o.path.tolist() == [list(c) for c in path[::-1]]


@given(problems(), st.sampled_from([1.0, 5.0]))
def test_a_full_heap_reruns_with_more_room_and_the_same_result(problem, eps):
    costs, start, goal, conn = problem
    reading = rd.Reading("r", "r", epsilon=eps, reopen=True, connectivity=conn)
    prep = rd._prepare(costs, start, goal)
    roomy = rd._run(prep, reading, "x", None, True)
    tight = rd._run(prep, reading, "x", None, True, cap=1)
    assert roomy[1:] == tight[1:]
    assert np.array_equal(roomy[0], tight[0])


def test_search_refuses_bad_input_and_unreachable_goals():
    costs = np.ones((3, 3))
    costs[1, :] = np.inf
    with pytest.raises(NoPathError, match="no path"):
        rd.search(costs, (0, 0), (2, 2))
    with pytest.raises(NoPathError, match="blocked"):
        rd.search(costs, (1, 1), (2, 2))
    with pytest.raises(ValueError, match="outside"):
        rd.search(costs, (0, 0), (5, 5))
    with pytest.raises(ValueError, match=">= 0"):
        rd.search(-np.ones((2, 2)), (0, 0), (1, 1))
    with pytest.raises(ValueError, match="needs the formula's C"):
        rd.search(np.ones((2, 2)), (0, 0), (1, 1), rd.reading_by_name(["h-C"])[0], "paper")


# ------------------------------------------------------------------ readings, verdicts


def test_readings_reject_invalid_combinations_with_a_reason():
    with pytest.raises(ValueError, match="epsilon"):
        rd.Reading("x", "x", epsilon=0.5)
    with pytest.raises(ValueError, match="cannot reopen"):
        rd.Reading("x", "x", g="entered", reopen=True)
    with pytest.raises(ValueError, match="connectivity"):
        rd.Reading("x", "x", connectivity=6)
    with pytest.raises(SceneError, match="unknown reading 'nope'; valid: all, exact"):
        rd.reading_by_name(["exact", "nope"])


def test_named_readings_vary_one_aspect_of_exact_except_the_documented_profiles():
    aspects = [f.name for f in dataclasses.fields(rd.Reading)][2:]
    names = [r.name for r in rd.READINGS]
    assert len(names) == len(set(names)) and names[0] == "exact"
    for r in rd.READINGS:
        changed = [a for a in aspects if getattr(r, a) != getattr(rd.EXACT, a)]
        assert len(changed) == 1 or r.name in {
            "exact", "networkx", "redblob", "h-C+8-neighbour", "h-C+8-neighbour+no-zero",
            "h-C+ties-fifo",
        }, (r.name, changed)  # fmt: skip


def test_combinations_are_every_valid_product_of_the_aspects_once():
    combos = rd.combinations()
    assert len(combos) == 3456
    assert len({r.name for r in combos}) == len(combos)
    assert not any(r.g == "entered" and r.reopen for r in combos)


def test_verdicts_follow_the_papers_claims():
    assert rd.table1_order({"uniform": 106, "empirical": 191, "paper": 76})
    assert not rd.table1_order({"uniform": 105, "empirical": 137, "paper": 258})
    assert rd.table1_factor({"uniform": 106, "empirical": 191, "paper": 76}) == 1.0
    assert rd.table1_factor({"uniform": 212, "empirical": 191, "paper": 38}) == 2.0
    paperlike = [(10, 5, 6), (12, 5, 6), (14, 6, 5), (40, 9, 8)]
    assert rd.figure8_agreement(paperlike) == 4
    assert rd.figure8_agreement([(10, 5, 5), (14, 5, 5)]) == 0  # a tie agrees with neither


# ----------------------------------------------------------------------------- jitter


def test_jittered_scenes_are_seeded_valid_at_every_size_and_vary():
    scene = load_scene()
    a = rd.jittered_scenes(scene, 12, seed=3)
    assert [s.obstacles for s in a] == [s.obstacles for s in rd.jittered_scenes(scene, 12, 3)]
    assert [s.obstacles for s in a] != [s.obstacles for s in rd.jittered_scenes(scene, 12, 4)]
    assert len({s.obstacles for s in a}) == 12
    for s in a:
        assert [o.name for o in s.obstacles] == [o.name for o in scene.obstacles]
        assert [o.weight for o in s.obstacles] == [o.weight for o in scene.obstacles]
        for n in (20, *FIGURE8_SIZES):
            f = rd.method_fields(s, n)  # raises if start or goal is inside an obstacle
            rd.search(f.paper, f.start, f.goal)  # raises if they are not connected
        masks = rd.obstacle_masks(s.grid, s)
        outer, inner, back = (np.argwhere(m.any(axis=1)).ravel() for m in masks[:3])
        assert {len(outer), len(inner), len(back)} <= {1, 2}  # wall thickness in cells
        assert 5 <= outer[0] <= 7 and 2 <= inner[0] - outer[-1] <= 4
        si, gi = (rd.method_fields(s).start[0], rd.method_fields(s).goal[0])
        assert si < outer[0] - 1 and inner[-1] + 1 < gi < back[0] - 1


def test_the_shipped_box_is_one_point_of_the_jitter_ranges():
    scene = load_scene()
    laid = rd.box_scene(scene, rd.SHIPPED_LAYOUT)
    # at 20 x 20 only: the shipped rectangles' z edges (0.62, 0.58, 0.85 m) are off the lattice
    assert np.array_equal(rd.obstacle_masks(laid.grid, laid), rd.obstacle_masks(scene.grid, scene))
    f, g = rd.method_fields(laid), rd.method_fields(scene)
    assert (
        (f.start, f.goal) == (g.start, g.goal) == (rd.SHIPPED_LAYOUT.start, rd.SHIPPED_LAYOUT.goal)
    )
    for name, (lo, hi) in rd.JITTER_RANGES.items():
        assert lo <= getattr(rd.SHIPPED_LAYOUT, name) <= hi, name
    (si_lo, si_hi), (sj_lo, sj_hi), (gi_lo, gi_hi), (gj_lo, gj_hi) = rd._endpoint_ranges(
        rd.SHIPPED_LAYOUT
    )
    assert si_lo <= f.start[0] <= si_hi and sj_lo <= f.start[1] <= sj_hi
    assert gi_lo <= f.goal[0] <= gi_hi and gj_lo <= f.goal[1] <= gj_hi


def test_jitter_needs_the_product_boxs_five_obstacles():
    scene = load_scene()
    with pytest.raises(SceneError, match="five obstacles"):
        rd.jittered_scenes(dataclasses.replace(scene, obstacles=scene.obstacles[:3]), 2)


# ------------------------------------------------------------------------------ study


def test_study_on_the_shipped_scene_gives_the_documented_verdicts():
    names = ["exact", "h-C", "h-C+8-neighbour", "steps-pops"]
    study = rd.run_study(load_scene(), rd.reading_by_name(names), sizes=(10, 12, 14, 20), jitter=0)
    v = {x.reading: x for x in study.verdicts}
    assert study.steps("exact") == {"uniform": 105, "empirical": 137, "paper": 258}
    assert not v["exact"].table1_order and v["exact"].figure8_sizes_agreeing == 2
    assert v["h-C"].table1_order and v["h-C"].figure8_sizes_agreeing == 2
    assert study.steps("h-C+8-neighbour") == {"uniform": 98, "empirical": 142, "paper": 70}
    assert study.steps("steps-pops")["uniform"] == next(
        r.pops for r in study.table if r.reading == "exact" and r.method == "uniform"
    )
    for r in study.table:
        assert r.path_cost >= r.optimal_cost * (1 - 1e-12)
        assert r.min_clearance_cells >= 1
    assert all(math.isnan(x.jitter_table1_fraction) for x in study.verdicts)


def test_study_counts_jitter_fractions_and_reports_progress():
    calls = []
    study = rd.run_study(
        load_scene(), rd.reading_by_name(["exact", "h-C"]), sizes=(10, 14), jitter=4,
        progress=lambda k, n: calls.append((k, n)),
    )  # fmt: skip
    assert calls[-1] == (15, 15) and [k for k, _ in calls] == list(range(1, 16))
    for v in study.verdicts:
        assert v.jitter_scenes == 4
        assert v.jitter_table1_fraction in {0, 0.25, 0.5, 0.75, 1}
    assert (
        study.verdicts[0]
        .line(study.steps("exact"))
        .startswith("exact: Table 1 order no (formula 258, uniform 105, empirical 137")
    )


def test_write_study_writes_tables_and_a_figure_per_reading_with_the_order(tmp_path):
    study = rd.run_study(
        load_scene(), rd.reading_by_name(["exact", "h-C"]), sizes=(10, 14), jitter=0,
        sweep=False,
    )  # fmt: skip
    paths = rd.write_study(tmp_path, study, "narrowspace experiments --readings exact,h-C")
    names = sorted(p.name for p in paths)
    assert names == sorted(
        [
            "readings.md", "readings_table1.csv", "readings_figure8.csv",
            "readings_verdicts.csv", "figure8_readings.png", "figure8_h-C.png",
        ]
    )  # fmt: skip
    md = (tmp_path / "readings.md").read_text()
    assert "| h-C |" in md and "**yes**" in md and "--readings exact,h-C" in md
    assert (tmp_path / "readings_table1.csv").read_text().count("\n") == 1 + 2 * 3
