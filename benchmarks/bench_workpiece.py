"""What the held workpiece costs: a 3-step task warm, the feasibility map and the
certificate with and without the part, and a payload change's replan; medians.

    python benchmarks/bench_workpiece.py [--sizes 20 200] [--repeats 7] [--json out.json]

The task is scenes/carry_workpiece.yaml (pick in front of the box, place inside,
retreat). At 20 x 20 its points are not cell centres and its 0.04 m part does not get
through the gap in the coarse cells, so the 20² row plans the same task with a 0.02 m
part at that grid's cell centres. "Warm" = every cache filled by a first run: what a
replan of an unchanged task costs (the browser's newest-request-wins replans).
The map and the certificate are timed cold (their caches emptied) beside each other.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time
from typing import Any

from app.planning.planner import Planner
from app.planning.task import plan_task
from app.scene import builtin_scenes, load_scene

TARGETS = {"task_warm_ms": {20: 30.0}, "part_overhead_pct": 30.0, "payload_replan_ms": {20: 4.0}}
COARSE = [
    "payload.box=[0.10,0.10,0.02]",
    "obstacles[5].rect=[0.145,0.26,0.205,0.275]",
    "task=[{goal: [0.175, 0.3025], then: pick}, {goal: [0.775, 0.2575], then: place}, "
    "{goal: [0.175, 0.5725]}]",
]


def _median_ms(f, repeats: int) -> float:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        out.append(time.perf_counter() - t0)
    return statistics.median(out) * 1e3


def bench(n: int, repeats: int) -> dict[str, Any]:
    sets = [f"grid=[{n},{n}]"] + (COARSE if n == 20 else [])
    scene = load_scene(builtin_scenes()["carry_workpiece"], sets)
    planner = Planner()
    plan_task(planner, scene)  # caches, kernels
    task_ms = _median_ms(lambda: plan_task(planner, scene), repeats)
    # the carry step's scene, with and without the part (fresh planners: nothing cached)
    carry = plan_task(planner, scene).steps[1].plan
    held = carry.scene
    bare = dataclasses.replace(held, payload=None)
    rows: dict[str, float] = {}
    for label, sc in (("with", held), ("without", bare)):

        def feas(sc=sc):
            Planner.feasibility(_fresh(planner), sc)

        rows[f"map_{label}_ms"] = _median_ms(feas, repeats)
    t = carry.trajectory
    assert t is not None
    for label, sc in (("with", held), ("without", bare)):
        cert = planner.certifier(sc)
        m = sc.search.arm_margin_m
        rows[f"certify_{label}_ms"] = _median_ms(
            lambda cert=cert, m=m: cert.certify(t.positions, t.times_s, m), repeats
        )
    # a payload change of a plain move, once its map is cached (two sizes alternate)
    plain = [
        load_scene(None, [f"grid=[{n},{n}]", f"payload.box=[{s},{s},0.01]"]) for s in (0.04, 0.05)
    ]
    for s in plain:
        planner.plan(s, certify=False)
    k = iter(range(10**6))
    replan_ms = _median_ms(lambda: planner.plan(plain[next(k) % 2], certify=False), repeats)
    return {
        "n": n,
        "task_warm_ms": task_ms,
        **rows,
        "map_overhead_pct": 100.0 * (rows["map_with_ms"] / rows["map_without_ms"] - 1.0),
        "certify_overhead_pct": 100.0
        * (rows["certify_with_ms"] / rows["certify_without_ms"] - 1.0),
        "payload_replan_ms": replan_ms,
    }


def _fresh(planner: Planner) -> Planner:
    """A planner sharing the robot but no cache (the map is built, not looked up)."""
    p = Planner()
    p._robot = planner.robot
    return p


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 200])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", metavar="OUT")
    a = ap.parse_args(argv)
    rows = [bench(n, a.repeats) for n in a.sizes]
    print(
        f"{'n':>6} {'task warm ms':>13} {'map ms (part / none)':>22} {'certify ms (part / none)':>26} {'payload replan ms':>18}"
    )
    for r in rows:
        tt = TARGETS["task_warm_ms"].get(r["n"])
        tr = TARGETS["payload_replan_ms"].get(r["n"])
        print(
            f"{r['n']:>5}² {r['task_warm_ms']:>8.1f}{'' if tt is None else f' (<= {tt:g})':>5}"
            f" {r['map_with_ms']:>9.1f} / {r['map_without_ms']:<7.1f}({r['map_overhead_pct']:+.0f} %)"
            f" {r['certify_with_ms']:>9.1f} / {r['certify_without_ms']:<7.1f}({r['certify_overhead_pct']:+.0f} %)"
            f" {r['payload_replan_ms']:>10.2f}{'' if tr is None else f' (<= {tr:g})'}"
        )
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"targets": TARGETS, "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
