"""The obstacle editor's costs, server side, medians of repeated runs, side by side.

    python benchmarks/bench_editor.py [--sizes 20 200] [--repeats 9] [--json out.json]
    python benchmarks/bench_editor.py --quick        # 3 repeats: well under 2 minutes

1. Loading a box (target in TARGETS_MS): the shipped CAD box (``scenes/cad_box.yaml``,
   five STL parts in millimetres) read, parsed and sectioned over the carry arm's slab
   (what the app does before it can draw or plan it), beside the product box
   (``scenes/product_box.yaml``, the same box as five rectangles). The mesh cache is
   cleared before every run; the modules are imported once. The first load in a fresh
   Python process (importing trimesh and shapely included) is timed on its own.
2. An obstacle moved (the editor's drag: a geometry the planner has not seen, so the
   moved obstacle's section, rasterization and distance field, the feasibility map where
   the moved pieces decide, the cost field, A* and the trajectory are made again) beside
   a weight change (geometry and feasibility cached: the replan budget of
   bench_replan.py), per grid size, for a rectangle of the product box and a mesh of the
   CAD box (also at 40², its own grid); each move goes 1 mm further, so no run finds its
   geometry cached. ``check`` is the edit's validation on the callback thread
   (parse the document, Planner.check: sectioning and rasterizing the moved scene),
   which the plan then finds cached. Plans are timed as the app first shows them,
   without the 3-D certificate (it follows in the background; bench_certify.py).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import statistics
import subprocess
import sys
import time
from typing import Any

from app.planning.planner import Planner
from app.planning.search import warm_up
from app.scene import builtin_scene_path, load_scene, parse_scene, read_scene_document
from app.scene.shapes import _read_mesh, footprint
from app.ui.edits import move_entry

TARGETS_MS = {"cad_box_load_ms": 200.0}
MOVE_TARGETS_MS = {20: 15.0, 40: 15.0, 200: 40.0}
"""A drag's replan (check + plan) at n x n: 20² for the product box, 40² for the CAD box."""

_COLD = """
import time
t0 = time.perf_counter()
from app.planning.planner import Planner
from app.scene import builtin_scene_path, load_scene
from app.scene.shapes import footprint
scene = load_scene(builtin_scene_path("cad_box"))
slab = Planner().slab(scene)
[footprint(o.shape, slab) for o in scene.obstacles]
print((time.perf_counter() - t0) * 1e3)
"""


def _median_ms(xs: list[float]) -> float:
    return statistics.median(xs) * 1e3


def _timed(fn: Any) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def bench_load(repeats: int) -> dict[str, float]:
    planner = Planner()
    slab = planner.slab(load_scene(builtin_scene_path("product_box")))

    def load(name: str) -> None:
        scene = load_scene(builtin_scene_path(name))
        for o in scene.obstacles:
            footprint(o.shape, slab)

    times: dict[str, list[float]] = {"cad_box": [], "product_box": []}
    for _ in range(repeats):
        for name, ts in times.items():
            _read_mesh.cache_clear()
            ts.append(_timed(lambda name=name: load(name)))
    cold = subprocess.run([sys.executable, "-c", _COLD], capture_output=True, text=True, check=True)
    return {
        "cad_box_load_ms": _median_ms(times["cad_box"]),
        "rect_box_load_ms": _median_ms(times["product_box"]),
        "cad_over_rect": statistics.median(times["cad_box"])
        / statistics.median(times["product_box"]),
        "cad_box_cold_process_ms": float(cold.stdout.strip().splitlines()[-1]),
    }


def bench_move(name: str, r: int, n: int, repeats: int) -> dict[str, Any]:
    """Move obstacle r of a built-in scene 1 mm further down each run, at n x n."""
    path = builtin_scene_path(name)
    assert path is not None
    doc = read_scene_document(path)
    doc["grid"] = [n, n]
    planner = Planner()
    base = parse_scene(doc, source=path)
    planner.plan(
        base, reuse=True, certify=False
    )  # the robot read, the kernels loaded, the box's cache
    w0 = float(base.obstacles[r].weight)
    weighted = []
    for f in (1.5, 1.0):
        d = copy.deepcopy(doc)
        d["obstacles"][r]["weight"] = w0 * f
        weighted.append(parse_scene(d, source=path))
    planner.plan(weighted[0], reuse=True, certify=False)
    t_weight, t_move, t_check = [], [], []
    for rep in range(repeats):
        sc = weighted[rep % 2]
        t_weight.append(_timed(lambda sc=sc: planner.plan(sc, reuse=True, certify=False)))
        d = copy.deepcopy(doc)
        move_entry(d["obstacles"][r], 0.0, -0.001 * (rep + 1))

        def check(d: dict[str, Any] = d) -> Any:
            scene = parse_scene(d, source=path)
            planner.check(scene)
            return scene

        t_check.append(_timed(check))
        moved = parse_scene(d, source=path)
        t_move.append(_timed(lambda moved=moved: planner.plan(moved, reuse=True, certify=False)))
    # The plan after the check finds the geometry cached: what the app pays is the sum.
    move_ms, check_ms, weight_ms = _median_ms(t_move), _median_ms(t_check), _median_ms(t_weight)
    return {
        "scene": name,
        "obstacle": base.obstacles[r].name,
        "n": n,
        "weight_change_ms": weight_ms,
        "check_ms": check_ms,
        "move_plan_ms": move_ms,
        "move_total_ms": check_ms + move_ms,
        "move_over_weight": (check_ms + move_ms) / weight_ms,
    }


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 200])
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--json", default="", help="also write the figures to this file")
    ap.add_argument("--quick", action="store_true", help="3 repeats (a check, not a figure)")
    a = ap.parse_args(argv)
    if a.quick:
        a.repeats = min(a.repeats, 3)
    load_start = os.getloadavg()[0]
    warm_up()
    load = bench_load(a.repeats)
    target = TARGETS_MS["cad_box_load_ms"]
    verdict = "ok" if load["cad_box_load_ms"] <= target else "MISS"
    print("load and section over the slab        median ms")
    print(
        f"  CAD box (5 STL parts)               {load['cad_box_load_ms']:9.2f}  {verdict} <= {target:g}"
    )
    print(f"  product box (5 rectangles)          {load['rect_box_load_ms']:9.2f}")
    print(f"  ratio CAD / rectangles              {load['cad_over_rect']:9.1f}x")
    print(
        f"  CAD box, first in a new process     {load['cad_box_cold_process_ms']:9.2f}  (imports included)"
    )
    moves = [
        bench_move(scene, r, n, a.repeats)
        for scene, r, own in (("product_box", 0, 20), ("cad_box", 1, 40))
        for n in sorted({*a.sizes, own})
    ]
    print(
        f"\n{'scene':>12} {'moved':>17} {'grid':>5}  {'weight change':>13}  {'check':>7}"
        f"  {'move plan':>9}  {'move total':>10}  ratio"
    )
    for m in moves:
        t = MOVE_TARGETS_MS.get(m["n"])
        mark = "" if t is None else f"  {'ok' if m['move_total_ms'] <= t else 'MISS'} <= {t:g}"
        print(
            f"{m['scene']:>12} {m['obstacle']:>17} {m['n']:>4}²  {m['weight_change_ms']:13.2f}"
            f"  {m['check_ms']:7.2f}  {m['move_plan_ms']:9.2f}  {m['move_total_ms']:10.2f}"
            f"  {m['move_over_weight']:5.1f}x{mark}"
        )
    print(
        "medians in ms; move total = check (parse + Planner.check, on the callback thread) + "
        "move plan (the worker); ratio = move total / weight change"
    )
    load_avg = {"start": load_start, "end": os.getloadavg()[0]}
    print(
        f"load average (1 min) {load_avg['start']:.2f} at the start, {load_avg['end']:.2f} at the end"
    )
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"load": load, "move": moves, "load_avg": load_avg}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
