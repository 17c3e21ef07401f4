"""Replan latency (issue 5, targets 2 and 3), server side, medians of alternating runs.

    python benchmarks/bench_replan.py [--sizes 20 200 1000] [--repeats 7] [--json out.json]

- weight change: Planner.plan() after one obstacle weight changes, geometry and the arm
  feasibility map already cached: cost field + A* + IK + trajectory.
- start-only, full: Planner.plan() with a new start (what the Planner does today).
- start-only, reuse: descend() in a goal-rooted cost_to_go() computed once per goal and
  cost field, plus the trajectory: what a start drag costs once Planner keeps it.
The cost_to_go() time itself (once per goal / weight change) is reported too.
Publishing to the browser is not measured here.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np

from app.plan import Planner
from app.scene import load_scene
from app.search import cost_to_go, descend, warm_up


def _median_ms(xs: list[float]) -> float:
    return statistics.median(xs) * 1e3


def bench(n: int, repeats: int, traj: bool = True) -> dict[str, float]:
    planner = Planner()
    base = load_scene(None, [f"grid=[{n},{n}]"])
    weights = [float(o.weight) for o in base.obstacles]
    scenes = [
        load_scene(None, [f"grid=[{n},{n}]", f"obstacles[0].weight={weights[0] * f}"])
        for f in (1.0, 1.5)
    ]
    t0 = time.perf_counter()
    first = planner.plan(scenes[0], traj)  # builds geometry + feasibility (cached from now on)
    cold = time.perf_counter() - t0
    # a second start: the goal-side end of the path, a cell the arm can surely reach
    s2 = tuple(int(v) for v in first.path_cells[len(first.path_cells) // 3])
    grid = first.grid
    x2 = grid.centres_of(np.array([s2]))[0]
    moved = load_scene(None, [f"grid=[{n},{n}]", f"start=[{x2[0]}, {x2[1]}]"])
    costs = np.where(first.blocked, np.inf, first.cost_field)
    w, full, reuse, ctg_t = [], [], [], []
    for rep in range(repeats):
        t0 = time.perf_counter()
        planner.plan(scenes[(rep + 1) % 2], traj)
        w.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        planner.plan(moved if rep % 2 == 0 else scenes[0], traj)
        full.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        ctg = cost_to_go(costs, first.goal_cell, base.search.connectivity)
        ctg_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        path = descend(ctg, s2 if rep % 2 == 0 else first.start_cell)
        if traj:
            planner._trajectory(base, grid.centres_of(path), True)
        reuse.append(time.perf_counter() - t0)
    return {
        "n": n,
        "trajectory": traj,
        "first_plan_ms": cold * 1e3,
        "weight_change_ms": _median_ms(w),
        "start_only_full_ms": _median_ms(full),
        "start_only_reuse_ms": _median_ms(reuse),
        "cost_to_go_ms": _median_ms(ctg_t),
    }


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 200, 1000])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", default="bench_replan.json")
    ap.add_argument("--no-trajectory", action="store_true", help="stop after the search")
    a = ap.parse_args(argv)
    warm_up()
    rows = []
    for n in a.sizes:
        r = bench(n, a.repeats, not a.no_trajectory)
        rows.append(r)
        print(
            f"{n:>5}²  first plan {r['first_plan_ms']:9.1f} ms | weight change {r['weight_change_ms']:8.2f} ms"
            f" | start-only: full {r['start_only_full_ms']:8.2f} ms, reuse {r['start_only_reuse_ms']:7.2f} ms"
            f" (cost_to_go once {r['cost_to_go_ms']:.1f} ms)",
            flush=True,
        )
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
