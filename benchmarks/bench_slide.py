"""What a rail move costs, medians of repeats, per built-in scene.

    python benchmarks/bench_slide.py [--scenes product_box cad_box] [--repeats 11] [--json out.json]

For the carry arm at the scene's goal (rail 0) moving to its park rail, and the weld
arm moving from its park rail into the box: the slide's 3-D check alone (the coal
models of the robot and the scene's solids built, then the samples certified), the
whole slide (limits, carriages, timing and that check), the transfer poses (the
in-plane map of the slide), and for the carry arm the whole move through the Planner
(transfer poses, the approach planned and certified, the slide).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time
from collections.abc import Callable
from typing import Any

from app.motion.certify import Certifier
from app.motion.kinematics import arm_of
from app.motion.slide import plane_of_rail, slide_motion
from app.planning.planner import Planner
from app.planning.rail import plan_rail_move, replace_plane, slide, transfer_poses
from app.scene import builtin_scenes, load_scene

MOVES = (("carry_arm", 0.0, -0.55), ("weld_arm", 0.8, 0.0))
"""(group, from rail, to rail): out of the box to the carry arm's park rail, and the
weld arm from its park rail into the box."""


def _median_ms(f: Callable[[], object], repeats: int) -> float:
    f()  # caches, kernels
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def bench(name: str, repeats: int) -> list[dict[str, Any]]:
    planner = Planner()
    scene = dataclasses.replace(load_scene(builtin_scenes()[name]), task=())
    p = planner.plan(scene)
    assert p.trajectory is not None
    q_goal = p.trajectory.positions[-1]
    rows = []
    for group, r0, r1 in MOVES:
        arm = arm_of(planner.robot.model, group)
        here = replace_plane(scene, plane_of_rail(arm, r0))
        tp = transfer_poses(arm, here, r0, r1)[0]
        _, t, q, _, _ = slide_motion(arm, tp.q, r1, scene.trajectory.max_acceleration)
        shapes = [o.shape for o in scene.obstacles]
        names = [o.name for o in scene.obstacles]
        margin = scene.search.arm_margin_m

        def check(arm=arm, r0=r0, t=t, q=q, shapes=shapes, names=names, margin=margin) -> None:
            Certifier(arm, plane_of_rail(arm, r0), shapes, names).certify(q, t, margin)

        cert = Certifier(arm, plane_of_rail(arm, r0), shapes, names).certify(q, t, margin)
        row: dict[str, Any] = {
            "scene": name,
            "arm": group,
            "rail_from_m": r0,
            "rail_to_m": r1,
            "samples": cert.samples,
            "coal_queries": cert.queries,
            "min_clearance_mm": cert.min_clearance_m * 1e3,
            "certify_ms": _median_ms(check, repeats),
            "slide_ms": _median_ms(
                lambda arm=arm, here=here, tp=tp, r1=r1: slide(arm, here, tp.q, r1), repeats
            ),  # fmt: skip
            "transfer_ms": _median_ms(
                lambda arm=arm, here=here, r0=r0, r1=r1: transfer_poses(arm, here, r0, r1), repeats
            ),  # fmt: skip
            "move_ms": None,
        }
        if group == planner.robot.group:
            row["move_ms"] = _median_ms(
                lambda: plan_rail_move(planner, scene, planner.robot, q_goal, MOVES[0][2]), repeats
            )
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=["product_box", "carry_workpiece", "cad_box"])
    ap.add_argument("--repeats", type=int, default=11)
    ap.add_argument("--json", metavar="OUT")
    a = ap.parse_args(argv)
    rows = [r for name in a.scenes for r in bench(name, a.repeats)]
    print(
        f"{'scene':<16} {'arm':<10} {'samples':>7} {'queries':>8} {'certify ms':>11} "
        f"{'slide ms':>9} {'transfer ms':>12} {'move ms':>8}  min clearance"
    )
    for r in rows:
        move = "" if r["move_ms"] is None else f"{r['move_ms']:.1f}"
        print(
            f"{r['scene']:<16} {r['arm']:<10} {r['samples']:>7} {r['coal_queries']:>8} "
            f"{r['certify_ms']:>11.1f} {r['slide_ms']:>9.1f} {r['transfer_ms']:>12.1f} "
            f"{move:>8}  {r['min_clearance_mm']:.1f} mm"
        )
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
