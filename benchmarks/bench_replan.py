"""Replan latency in the browser app, server side, medians of alternating runs.

    python benchmarks/bench_replan.py [--sizes 20 200 1000] [--repeats 9] [--json out.json]
                                      [--no-publish] [--no-trajectory]
    python benchmarks/bench_replan.py --quick    # 20² and 200², new sizes 100² and 400²,
                                                 # 3 repeats, no viser app: about a minute

Per grid size n x n of the built-in product box:

Every plan is timed as the browser app first shows it: without the 3-D certificate,
which follows in the background (``benchmarks/bench_certify.py`` times it).

- first plan: Planner.plan() on a fresh Planner (rasterization, distance fields, the arm
  feasibility map, A*, trajectory): what the first plan at a new resolution costs.
- new size (targets in TARGETS_MS): Planner.plan() of a grid size the planner has not
  seen (n, n+1, n+2, ... alternately), the robot loaded and the kernels compiled: what a
  user waits for after changing the grid. Beside it the arm feasibility map alone and
  the brute-force map it replaces (IK and the exact clearance of every cell, the same
  compiled kernels), with their ratio.
- weight change (targets in TARGETS_MS): Planner.plan() after obstacle 0's weight
  changes (x1 and x1.5 alternate), geometry and feasibility cached: cost field + A* +
  IK + trajectory. The planner caches timed motions by path, so when both weights find
  the same cells the motion is reused; "motion redone" times the same call with that
  cache emptied first (what a weight change that moves the path costs).
- start-only (targets in TARGETS_MS): Planner.plan(reuse=True) with the start moving between two
  cells, goal and weights fixed (the browser app's call). Reported without the
  trajectory (cost field, masks, descent of the cached cost-to-go), the trajectory on
  its own, and the descent alone; cost_to_go is the reverse Dijkstra paid once per goal
  and cost field.
- publish (targets in TARGETS_MS): NarrowspaceApp._publish() of a finished plan on a real app
  (127.0.0.1, a free port, no browser connected): heat map, path, expanded cells,
  result table and chart, trajectory, inside server.atomic().

``--no-trajectory`` stops every plan after the search and skips the viser app (the
smoke run of the tests).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import sys
import time
from typing import Any

import numpy as np

from app.planning.planner import Planner
from app.planning.search import cost_to_go, descend, warm_up
from app.scene import load_scene

TARGETS_MS = {
    "new_size_plan_ms": {400: 80.0, 1000: 300.0},
    "weight_change_ms": {20: 2.0, 200: 25.0, 1000: 300.0},
    "start_only_ms": {20: 1.0, 200: 1.0, 1000: 1.0},
    "publish_ms": {1000: 50.0},
}


def _median_ms(xs: list[float]) -> float:
    return statistics.median(xs) * 1e3


def _timed(fn: Any) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def _scene(n: int, *extra: str) -> Any:
    return load_scene(None, [f"grid=[{n},{n}]", *extra])


def bench(n: int, repeats: int, traj: bool = True) -> dict[str, Any]:
    planner = Planner()
    base = _scene(n)
    w0 = float(base.obstacles[0].weight)
    weights = [_scene(n, f"obstacles[0].weight={w0 * f}") for f in (1.0, 1.5)]
    cold, first = _timed(lambda: planner.plan(weights[0], traj, certify=False))
    # A second start: a third of the way along the path, a cell the arm surely reaches.
    s2 = tuple(int(v) for v in first.path_cells[len(first.path_cells) // 3])
    x2 = first.grid.centres_of(np.array([s2]))[0]
    starts = [weights[0], _scene(n, f"start=[{x2[0]}, {x2[1]}]")]
    costs = np.where(first.blocked, np.inf, first.cost_field)
    conn = base.search.connectivity

    t_w, t_w_new, t_reuse, t_traj, t_desc, t_ctg, lengths = [], [], [], [], [], [], []
    planner.plan(weights[1], traj, certify=False)  # warm both weights
    # Two reuse calls for one field build its cost-to-go (the Planner's rule).
    for sc in starts:
        planner.plan(sc, with_trajectory=False, reuse=True)
    for rep in range(repeats):
        dt, p = _timed(lambda rep=rep: planner.plan(weights[(rep + 1) % 2], traj, certify=False))
        t_w.append(dt)
        lengths.append(len(p.path_cells))
        planner._motions.clear()
        w = weights[rep % 2]
        t_w_new.append(_timed(lambda w=w: planner.plan(w, traj, certify=False))[0])
        sc = starts[(rep + 1) % 2]
        dt, p = _timed(lambda sc=sc: planner.plan(sc, with_trajectory=False, reuse=True))
        assert p.expansions_pending, "start-only change did not reuse the cost-to-go"
        t_reuse.append(dt)
        if traj:
            t_traj.append(_timed(lambda p=p, sc=sc: planner._time_motion(sc, p.search))[0])
        dt, ctg = _timed(lambda: cost_to_go(costs, first.goal_cell, conn))
        t_ctg.append(dt)
        start = first.start_cell if rep % 2 == 0 else s2
        t_desc.append(_timed(lambda ctg=ctg, start=start: descend(ctg, start))[0])
    reuse_ms = _median_ms(t_reuse)
    traj_ms = _median_ms(t_traj) if traj else 0.0
    return {
        "n": n,
        "trajectory": traj,
        "path_cells": int(statistics.median(lengths)),
        "first_plan_ms": cold * 1e3,
        "weight_change_ms": _median_ms(t_w),
        "weight_change_new_motion_ms": _median_ms(t_w_new),
        "start_only_ms": reuse_ms,
        "start_only_trajectory_ms": traj_ms,
        "start_only_total_ms": reuse_ms + traj_ms,
        "start_only_reuse_ms": reuse_ms + traj_ms,  # name kept from the first version
        "descend_ms": _median_ms(t_desc),
        "cost_to_go_ms": _median_ms(t_ctg),
    }


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def bench_publish(sizes: list[int], repeats: int) -> dict[int, dict[str, float]]:
    """Median NarrowspaceApp._publish() time per size, expanded cells shown and hidden."""
    from app.ui.app import NarrowspaceApp
    from app.ui.state import Outcome

    app = NarrowspaceApp(None, "127.0.0.1", _free_port(), autoplay=False).start()
    try:
        app.wait_idle(60.0)
        out: dict[int, dict[str, float]] = {}
        rid = 10**9  # newer than anything the app's own worker posted
        for n in sizes:
            w0 = float(app.scene.obstacles[0].weight)
            plans = [
                app.planner.plan(_scene(n, f"obstacles[0].weight={w0 * f}")) for f in (1.0, 1.5)
            ]
            row = {}
            for shown in (False, True):
                assert app.display.handles is not None
                app.display.handles.show_expanded.value = shown
                ts = []
                for rep in range(repeats + 1):
                    p = plans[rep % 2]
                    rid += 1
                    dt, _ = _timed(
                        lambda p=p, rid=rid: app._publish(Outcome(rid, p.scene, p, None))
                    )
                    if rep:  # the first publish at a size also redraws the grid lines
                        ts.append(dt)
                row["publish_expanded_ms" if shown else "publish_ms"] = _median_ms(ts)
            out[n] = row
        assert app.display.handles is not None
        app.display.handles.show_expanded.value = False
        return out
    finally:
        app.stop()


def _map(model: Any, centres: np.ndarray, margin: float, occupied: np.ndarray) -> Any:
    from app.motion.collision import feasibility_map

    return feasibility_map(model, centres, margin, skip=occupied)


def _brute_map(model: Any, centres: np.ndarray, margin: float, occupied: np.ndarray) -> Any:
    """IK of every cell, then the exact clearance of every reachable free cell."""
    from app.motion.collision import clear_enough, clearance
    from app.motion.kinematics import ik

    sol = ik(model.arm, centres, model.plane_y_m)
    todo = sol.valid & ~occupied[None]
    return clear_enough(clearance(model, sol.q[todo]), margin)


def bench_new_size(n: int, repeats: int) -> dict[str, Any]:
    planner = Planner()
    planner.plan(_scene(20))  # the robot read, the kernels loaded
    t_plan, t_map, t_brute = [], [], []
    for rep in range(repeats):
        scene = _scene(n + rep)
        t_plan.append(_timed(lambda scene=scene: planner.plan(scene, certify=False))[0])
        args = (
            planner.collision_model(scene),
            scene.grid.centres(),
            scene.search.arm_margin_m,
            planner.geometry(scene).occupied,
        )
        t_map.append(_timed(lambda args=args: _map(*args))[0])
        t_brute.append(_timed(lambda args=args: _brute_map(*args))[0])
    return {
        "n": n,
        "new_size_plan_ms": _median_ms(t_plan),
        "map_ms": _median_ms(t_map),
        "brute_map_ms": _median_ms(t_brute),
        "brute_over_map": _median_ms(t_brute) / _median_ms(t_map),
    }


def _mark(value: float, target: float | None) -> str:
    if target is None:
        return f"{value:9.2f}        "
    return f"{value:9.2f} {'ok ' if value <= target else 'MISS'} ≤{target:g}"


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 200, 1000])
    ap.add_argument("--new-sizes", type=int, nargs="*", default=[100, 400, 1000])
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--json", default="bench_replan.json")
    ap.add_argument("--no-publish", action="store_true", help="skip the viser app")
    ap.add_argument(
        "--no-trajectory", action="store_true", help="stop after the search; no viser app"
    )
    ap.add_argument(
        "--quick", action="store_true", help="small sizes, 3 repeats, no viser app (a check)"
    )
    a = ap.parse_args(argv)
    if a.quick:
        a.sizes, a.new_sizes, a.repeats, a.no_publish = [20, 200], [100, 400], 3, True
    load_start = os.getloadavg()[0]
    warm_up()
    rows = [bench(n, a.repeats, not a.no_trajectory) for n in a.sizes]
    if not (a.no_publish or a.no_trajectory):
        pub = bench_publish(a.sizes, a.repeats)
        for r in rows:
            r.update(pub[r["n"]])
    cols = [
        ("first_plan_ms", "first plan"),
        ("weight_change_ms", "weight change"),
        ("weight_change_new_motion_ms", "motion redone"),
        ("start_only_ms", "start-only"),
        ("start_only_trajectory_ms", "+ trajectory"),
        ("descend_ms", "descend"),
        ("cost_to_go_ms", "cost_to_go"),
        ("publish_ms", "publish"),
        ("publish_expanded_ms", "publish +expanded"),
    ]
    print(f"{'grid':>6} {'path':>5}  " + "  ".join(f"{t:>22}" for _, t in cols))
    for r in rows:
        cells = []
        for key, _ in cols:
            if key not in r:
                cells.append(f"{'-':>22}")
                continue
            cells.append(f"{_mark(r[key], TARGETS_MS.get(key, {}).get(r['n'])):>22}")
        print(f"{r['n']:>5}² {r['path_cells']:>5}  " + "  ".join(cells))
    print(
        "medians in ms; start-only excludes the trajectory (its target: <= 1 ms plus the trajectory)"
    )
    new = [bench_new_size(n, max(3, a.repeats // 2)) for n in a.new_sizes]
    if new:
        print(f"\n{'grid':>6}  {'new size plan':>22}  {'map':>9}  {'brute-force map':>15}  ratio")
        for r in new:
            target = TARGETS_MS["new_size_plan_ms"].get(r["n"])
            print(
                f"{r['n']:>5}²  {_mark(r['new_size_plan_ms'], target):>22}  {r['map_ms']:9.2f}"
                f"  {r['brute_map_ms']:15.2f}  {r['brute_over_map']:5.1f}x"
            )
        print("medians in ms; ratio = brute-force map / map (higher: the map is faster)")
    load_avg = {"start": load_start, "end": os.getloadavg()[0]}
    print(
        f"load average (1 min) {load_avg['start']:.2f} at the start, {load_avg['end']:.2f} at the end"
    )
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"replan": rows, "new_size": new, "load_avg": load_avg}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
