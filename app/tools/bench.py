"""``narrowspace bench``: our A* against peer libraries on the same float64 cost arrays.

Grids: ``box`` is the default scene (``scenes/product_box.yaml``) rasterized at n x n
with the paper's cost G = C / min_r(w_r Dmin_r) (C auto, so min G = 1); ``random`` has
25 % random blocked cells and G = C / Dmin to the nearest blocked cell. 4-neighbour, plus
our 8-neighbour search on the same grids (``narrowspace 8-nbr``: its ns per expansion
against the 4-neighbour one; the peers' diagonal rules differ, so it has no peer).

Every 4-neighbour method must return the same optimal cost (the sum of G over the cells entered,
start excluded); the peers' conventions are translated, not trusted:

- pyastar2d works in float32 and returns only a path: its cost is re-summed in float64
  over the path without the start (after its clock stops) and must match ours to 1e-6
  relative (float32 rounding may pick an equal-cost-in-float32 path).
- skimage.graph.MCP's cumulative cost includes the start cell: the start's cost is
  subtracted before comparing. Its timing includes building the MCP object.
- scipy.sparse.csgraph.dijkstra and networkx: graph building is excluded from the time
  (done once per grid); csgraph solves single-source to all cells (it has no target).

Runs alternate between methods inside one process (each repeat visits the methods in a
rotated order) and the table reports medians, so two noisy cores hit everyone alike.
A peer that is not installed is skipped with a note (``pip install narrowspace[bench]``).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import platform
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.planning import cost as costmod
from app.planning.search import astar, cost_to_go, path_cost, warm_up

DEFAULT_SIZES = (20, 100, 500, 1000)
NETWORKX_MAX_N = 500
"""networkx needs ~1 GB and seconds per query above this; it is skipped there."""


@dataclass(frozen=True)
class Problem:
    grid: str
    """'box' or 'random'."""
    n: int
    """The grid is n x n cells."""
    costs: np.ndarray
    """(n, n) float64 entering costs, inf = blocked."""
    start: tuple[int, int]
    goal: tuple[int, int]


def box_problem(n: int) -> Problem:
    """The default scene's narrow box at n x n cells, paper cost (scene weights, C auto)."""
    from app.planning.planner import Planner, build_cost_field
    from app.scene import load_scene

    scene = load_scene(None, [f"grid=[{n},{n}]"])
    geom = Planner().geometry(scene)
    start, goal = scene.start.cell_in(geom.grid), scene.goal.cell_in(geom.grid)
    field_ = build_cost_field(scene, geom, start, goal)
    return Problem("box", n, np.where(geom.occupied, np.inf, field_.G), start, goal)


def random_problem(n: int, blocked_fraction: float = 0.25, seed: int = 0) -> Problem:
    """n x n cells, each blocked with the given probability; corners free, G = C / Dmin.

    The first seed from ``seed`` on whose grid the corners are connected is used.
    """
    start, goal = (0, 0), (n - 1, n - 1)
    for k in range(seed, seed + 1000):
        blocked = np.random.default_rng(k).random((n, n)) < blocked_fraction
        blocked[start] = blocked[goal] = False
        G = costmod.paper_cost(costmod.taxicab_distance(blocked)[None], [1.0], blocked).G
        if np.isfinite(cost_to_go(G, goal).cost[start]):
            return Problem("random", n, G, start, goal)
    raise RuntimeError(f"no connected {n}x{n} random grid in 1000 seeds")


PROBLEMS: dict[str, Callable[[int], Problem]] = {"box": box_problem, "random": random_problem}


# ------------------------------------------------------------------------ methods
# prepare(problem) -> run; run() -> (optimal cost in our convention, expansions or None).
# The cost may be a callable, evaluated after the clock stops: translating a peer's answer
# into our convention is not the peer's time.

Runner = Callable[[], tuple["float | Callable[[], float]", "int | None"]]


def _ours(p: Problem, connectivity: int = 4) -> Runner:
    def run() -> tuple[float, int | None]:
        r = astar(p.costs, p.start, p.goal, connectivity)
        return r.cost, r.expansions

    return run


def _ours8(p: Problem) -> Runner:
    return _ours(p, 8)


def _pyastar2d(p: Problem) -> Runner:
    import pyastar2d

    w32 = p.costs.astype(np.float32)  # its only dtype; inf stays inf

    def run() -> tuple[Callable[[], float], int | None]:
        path = pyastar2d.astar_path(w32, p.start, p.goal, allow_diagonal=False)
        return lambda: path_cost(p.costs, np.asarray(path, dtype=np.int64)), None

    return run


def _skimage(p: Problem) -> Runner:
    from skimage.graph import MCP

    def run() -> tuple[float, int | None]:
        mcp = MCP(p.costs, fully_connected=False)
        cum, _ = mcp.find_costs([p.start], [p.goal])
        return float(cum[p.goal] - p.costs[p.start]), None  # MCP counts the start cell

    return run


def _edges(costs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Directed 4-neighbour edges u -> v between free cells, weight = cost of v."""
    nx, nz = costs.shape
    idx = np.arange(nx * nz).reshape(nx, nz)
    free = np.isfinite(costs)
    us, vs = [], []
    for a, b in (
        (idx[1:, :], idx[:-1, :]),
        (idx[:-1, :], idx[1:, :]),
        (idx[:, 1:], idx[:, :-1]),
        (idx[:, :-1], idx[:, 1:]),
    ):
        ok = free.ravel()[a.ravel()] & free.ravel()[b.ravel()]
        us.append(a.ravel()[ok])
        vs.append(b.ravel()[ok])
    u, v = np.concatenate(us), np.concatenate(vs)
    return u, v, costs.ravel()[v]


def _csgraph(p: Problem) -> Runner:
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    n = p.costs.size
    u, v, w = _edges(p.costs)
    graph = csr_matrix((w, (u, v)), shape=(n, n))  # all w >= 1 here: no implicit zeros
    s = p.start[0] * p.costs.shape[1] + p.start[1]
    t = p.goal[0] * p.costs.shape[1] + p.goal[1]

    def run() -> tuple[float, int | None]:
        d = dijkstra(graph, directed=True, indices=s)
        return float(d[t]), None

    return run


def _networkx(p: Problem) -> Runner:
    import networkx as nx

    nz = p.costs.shape[1]
    u, v, w = _edges(p.costs)
    g = nx.DiGraph()
    g.add_weighted_edges_from(
        ((a // nz, a % nz), (b // nz, b % nz), c)
        for a, b, c in zip(u.tolist(), v.tolist(), w.tolist(), strict=True)
    )
    free = p.costs[np.isfinite(p.costs)]
    hmin = float(free.min())
    gi, gj = p.goal

    def h(a: tuple[int, int], _b: tuple[int, int]) -> float:
        return hmin * (abs(a[0] - gi) + abs(a[1] - gj))

    def run() -> tuple[float, int | None]:
        return float(nx.astar_path_length(g, p.start, p.goal, heuristic=h)), None

    return run


@dataclass(frozen=True)
class Method:
    name: str
    module: str | None
    """Import name of the peer library (None for ours); skipped if not installed."""
    prepare: Callable[[Problem], Runner]
    max_n: int | None = None
    tol: float = 1e-9
    """Relative tolerance of the cost check against ours."""
    connectivity: int = 4
    """4: checked against our 4-neighbour cost; 8: a different problem, not checked."""


PEERS = (
    Method("narrowspace", None, _ours),
    Method("narrowspace 8-nbr", None, _ours8, connectivity=8),
    Method("pyastar2d", "pyastar2d", _pyastar2d, tol=1e-6),
    Method("skimage MCP", "skimage", _skimage),
    Method("scipy csgraph", "scipy", _csgraph),
    Method("networkx", "networkx", _networkx, max_n=NETWORKX_MAX_N),
)


@dataclass
class Row:
    grid: str
    n: int
    method: str
    times_s: list[float] = field(default_factory=list)
    cost: float = math.nan
    expansions: int | None = None
    note: str = ""

    @property
    def median_s(self) -> float:
        return statistics.median(self.times_s) if self.times_s else math.nan


def run(
    sizes: Sequence[int] = DEFAULT_SIZES,
    repeats: int = 5,
    grids: Sequence[str] = ("box", "random"),
    methods: Sequence[str] | None = None,
    out_json: str | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Time every method on every grid and size; returns (and writes) the JSON rows.

    Raises AssertionError if a method's optimal cost disagrees with ours.
    """
    chosen = [m for m in PEERS if methods is None or m.name in methods or m.module in methods]
    notes: list[str] = []
    available = []
    for m in chosen:
        if m.module is not None and importlib.util.find_spec(m.module) is None:
            notes.append(
                f"{m.name}: skipped, {m.module} is not installed (pip install narrowspace[bench])"
            )
        else:
            available.append(m)
    warm_up()
    rows: list[Row] = []
    total = len(grids) * len(sizes) * (repeats + 1) * len(available)
    with _progress(progress) as bar:
        task = bar.add_task("bench", total=total) if bar else None
        for grid in grids:
            for n in sizes:
                problem = PROBLEMS[grid](n)
                runners: list[tuple[Row, Method, Runner]] = []
                for m in available:
                    row = Row(grid, n, m.name)
                    rows.append(row)
                    if m.max_n is not None and n > m.max_n:
                        row.note = f"skipped above {m.max_n}^2"
                        _advance(bar, task, repeats + 1)
                        continue
                    runners.append((row, m, m.prepare(problem)))
                for rep in range(repeats + 1):  # repeat 0 is the warm-up
                    k = rep % max(1, len(runners))
                    for row, m, fn in runners[k:] + runners[:k]:
                        if bar:
                            bar.update(task, description=f"{grid} {n}² {m.name}")
                        t0 = time.perf_counter()
                        cost, exp = fn()
                        dt = time.perf_counter() - t0
                        if callable(cost):
                            cost = cost()
                        if rep:
                            row.times_s.append(dt)
                        row.cost, row.expansions = cost, exp
                        _advance(bar, task, 1)
                ref = runners[0][0].cost if runners and runners[0][1].module is None else None
                for row, m, _ in runners:
                    if m.connectivity != 4:
                        continue
                    if ref is not None and not math.isclose(row.cost, ref, rel_tol=m.tol):
                        raise AssertionError(
                            f"{m.name} found cost {row.cost!r} on {grid} {n}², ours {ref!r}"
                        )
    conn = {m.name: m.connectivity for m in PEERS}
    out = [_as_dict(r, rows, conn[r.method]) for r in rows]
    if out_json:
        with open(out_json, "w") as f:
            json.dump({"machine": _machine(), "notes": notes, "rows": out}, f, indent=1)
    _print_table(out, notes)
    return out


def _as_dict(r: Row, rows: list[Row], connectivity: int) -> dict[str, Any]:
    ours = next(
        (o for o in rows if o.grid == r.grid and o.n == r.n and o.method == "narrowspace"), None
    )
    ratio = ours.median_s / r.median_s if ours and r.times_s and ours.times_s else None
    return {
        "grid": r.grid,
        "n": r.n,
        "method": r.method,
        "connectivity": connectivity,
        "median_ms": r.median_s * 1e3 if r.times_s else None,
        "times_ms": [t * 1e3 for t in r.times_s],
        "cost": None if math.isnan(r.cost) else r.cost,
        "expansions": r.expansions,
        "ns_per_expansion": r.median_s * 1e9 / r.expansions if r.expansions else None,
        "ours_over_this": ratio if connectivity == 4 else None,
        "note": r.note,
    }


def _machine() -> dict[str, Any]:
    import os

    import numba

    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "cpu": _cpu_model(),
    }


def _cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (Linux), else the platform's processor."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _print_table(rows: list[dict[str, Any]], notes: list[str]) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(
        title="A* search, median ms (ratio = ours / this, 4-neighbour; < 1 means we are faster)"
    )
    for col in ("grid", "n²", "method", "median ms", "ours / this", "expansions", "ns/exp", "cost"):
        t.add_column(col, justify="right" if col not in ("grid", "method") else "left")
    for r in rows:
        t.add_row(
            r["grid"],
            str(r["n"]),
            r["method"],
            "–" if r["median_ms"] is None else f"{r['median_ms']:.3f}",
            ""
            if r["ours_over_this"] is None or r["method"] == "narrowspace"
            else f"{r['ours_over_this']:.2f}",
            "" if r["expansions"] is None else f"{r['expansions']:,}",
            "" if r["ns_per_expansion"] is None else f"{r['ns_per_expansion']:.0f}",
            r["note"] or ("" if r["cost"] is None else f"{r['cost']:.6f}"),
        )
    console = Console(width=max(Console().width, 120))
    console.print(t)
    for note in notes:
        console.print(f"note: {note}")


class _NoBar:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> None:
        return None


def _progress(enabled: bool) -> Any:
    if not enabled:
        return _NoBar()
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    return Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        transient=True,
    )


def _advance(bar: Any, task: Any, k: int) -> None:
    if bar is not None:
        bar.advance(task, k)


def main(argv: Sequence[str] | None = None) -> int:
    """``narrowspace bench [--sizes N ...] [--repeats R] [--grids box random]
    [--methods NAME ...] [--json PATH] [--no-progress]``; returns the exit code."""
    ap = argparse.ArgumentParser(prog="narrowspace bench", description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=list(DEFAULT_SIZES))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--grids", nargs="+", choices=sorted(PROBLEMS), default=["box", "random"])
    ap.add_argument(
        "--methods", nargs="+", default=None, help="method or module names (default: all)"
    )
    ap.add_argument("--json", default="bench_astar.json", help="output file ('' = none)")
    ap.add_argument("--no-progress", action="store_true")
    a = ap.parse_args(list(argv) if argv is not None else None)
    run(a.sizes, a.repeats, a.grids, a.methods, a.json or None, not a.no_progress)
    return 0
