"""The 3-D certificate's cost beside the replan it follows, medians of repeats.

    python benchmarks/bench_certify.py [--sizes 20 200] [--repeats 11] [--json out.json]

Per grid size n x n of the built-in product box: a weight change replanned without the
certificate (what the browser app shows at once: cost field, A*, IK, trajectory and
its in-plane swept check), then the certificate of that trajectory (coal on the URDF's
primitives, the whole robot, sampled at <= 5 mm of cup travel and <= 1 degree), and for
comparison every sample's every pair asked of coal without the sphere bounds.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from typing import Any

from app.planning.planner import Planner
from app.scene import load_scene

TARGETS_MS = {"certify_ms": {20: 30.0, 200: 100.0}, "replan_ms": {20: 2.0}}


def bench(n: int, repeats: int) -> dict[str, Any]:
    planner = Planner()
    scenes = [load_scene(None, [f"grid=[{n},{n}]", f"obstacles[0].weight={w}"]) for w in (5.0, 7.5)]
    for s in scenes:
        planner.plan(s, certify=False)  # caches, kernels
    replan = []
    for k in range(repeats):
        t0 = time.perf_counter()
        p = planner.plan(scenes[k % 2], certify=False)
        replan.append(time.perf_counter() - t0)
    assert p.trajectory is not None
    cert = planner.certifier(scenes[0])
    t = p.trajectory
    times, queries = [], 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        c = cert.certify(t.positions, t.times_s, scenes[0].search.arm_margin_m)
        times.append(time.perf_counter() - t0)
        queries = c.queries
    brute = cert.all_pairs_count(t.positions)
    return {
        "n": n,
        "samples": c.samples,
        "pairs": len(cert.pairs),
        "queries": queries,
        "queries_without_bounds": brute,
        "replan_ms": statistics.median(replan) * 1e3,
        "certify_ms": statistics.median(times) * 1e3,
        "min_clearance_mm": c.min_clearance_m * 1e3,
        "closest_pair": " vs ".join(c.pair),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 200])
    ap.add_argument("--repeats", type=int, default=11)
    ap.add_argument("--json", metavar="OUT")
    a = ap.parse_args(argv)
    rows = [bench(n, a.repeats) for n in a.sizes]
    print(f"{'n':>6} {'samples':>8} {'pairs':>6} {'coal queries':>13} {'(all pairs)':>12} "
          f"{'replan ms':>10} {'certify ms':>11}  closest")  # fmt: skip
    for r in rows:
        tc = TARGETS_MS["certify_ms"].get(r["n"])
        tr = TARGETS_MS["replan_ms"].get(r["n"])
        print(
            f"{r['n']:>5}² {r['samples']:>8} {r['pairs']:>6} {r['queries']:>13} "
            f"{r['queries_without_bounds']:>12} {r['replan_ms']:>10.2f}{'' if tr is None else f' (<= {tr:g})'} "
            f"{r['certify_ms']:>8.1f}{'' if tc is None else f' (<= {tc:g})'}  "
            f"{r['min_clearance_mm']:.2f} mm {r['closest_pair']}"
        )
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
