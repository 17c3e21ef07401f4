"""What the robot's whole job costs: scenes/weld_job.yaml planned warm, and a torch-angle
change replanned beside bench_replan's weight change, side by side in one run; medians.

    python benchmarks/bench_job.py [--repeats 9] [--json out.json]

- job warm (target JOB_WARM_MS at 20 x 20): plan_job() of the unchanged job, every cache
  filled by a first run (the browser's newest-request-wins replans): 5 steps, 15
  segments, every one certified in 3-D.
- torch-angle change (target: at most TORCH_VS_WEIGHT times the weight change): the
  weld arm's in-plane move (the job's move to the first seam) replanned after its
  torch angle changed to one the planner has not seen (-30, -30.25, -30.5, ...
  degrees): the feasibility map at the new angle, the cost field, A*, IK and the
  trajectory, without the certificate, as bench_replan's weight change is timed.
- weight change: bench_replan's figures, measured here in the same run on the same box
  at 20 x 20 (obstacle 0's weight x1 / x1.5 alternately, the carry arm's move): the
  motion reused by its path, and redone (its cache emptied first). A torch-angle change
  always redoes the feasibility map and the motion.
- whole job at a new torch angle: plan_job() after ``weld.torch_angle_deg`` changes
  (the seams that follow it turn too), certificates included: what the browser's
  *Torch angle* edit waits for (reported, no target).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import statistics
import time
from typing import Any

from app.planning.job import plan_job
from app.planning.planner import Planner
from app.scene import builtin_scenes, load_scene

JOB_WARM_MS = 100.0
TORCH_VS_WEIGHT = 2.0


def _timed(fn: Any) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def bench(repeats: int) -> dict[str, Any]:
    job = load_scene(builtin_scenes()["weld_job"])
    planner = Planner()
    task = plan_job(planner, job)  # every cache, the kernels
    t_job = [_timed(lambda: plan_job(planner, job)) for _ in range(repeats)]

    # the weld arm's first in-plane move, as the job planned it
    move = next(s for s in task.segments if s.group != planner.robot.group and s.kind == "move")
    assert move.plan is not None
    weld_scene = move.plan.scene
    planner.plan(weld_scene, certify=False)
    # the weight change of bench_replan on the same box, the same grid
    box = load_scene(None, ["grid=[20,20]"])
    w0 = float(box.obstacles[0].weight)
    weights = [
        load_scene(None, ["grid=[20,20]", f"obstacles[0].weight={w0 * f}"]) for f in (1.0, 1.5)
    ]
    for sc in weights:
        planner.plan(sc, certify=False)
    t_w, t_w_new, t_torch, t_job_angle = [], [], [], []
    base = weld_scene.moving.tool_angle_rad
    for rep in range(repeats):
        sc = weights[(rep + 1) % 2]
        t_w.append(_timed(lambda sc=sc: planner.plan(sc, certify=False)))
        planner._motions.clear()  # as bench_replan's "motion redone"
        sc = weights[rep % 2]
        t_w_new.append(_timed(lambda sc=sc: planner.plan(sc, certify=False)))
        angle = base - math.radians(0.25 * (rep + 1))
        tilted = dataclasses.replace(
            weld_scene, moving=dataclasses.replace(weld_scene.moving, tool_angle_rad=angle)
        )
        t_torch.append(_timed(lambda tilted=tilted: planner.plan(tilted, certify=False)))
    for rep in range(repeats):  # apart: a whole job's new entries evict the box's
        deg = job.weld.torch_angle_deg - 0.25 * (rep + 1)
        turned = dataclasses.replace(job, weld=job.weld.with_torch_angle_deg(deg))
        t_job_angle.append(_timed(lambda turned=turned: plan_job(planner, turned)))
    med = lambda xs: statistics.median(xs) * 1e3  # noqa: E731
    out = {
        "segments": len(task.segments),
        "job_warm_ms": med(t_job),
        "weight_change_ms": med(t_w),
        "weight_change_new_motion_ms": med(t_w_new),
        "torch_angle_change_ms": med(t_torch),
        "job_new_torch_angle_ms": med(t_job_angle),
    }
    out["torch_vs_weight"] = out["torch_angle_change_ms"] / out["weight_change_ms"]
    out["torch_vs_weight_new_motion"] = (
        out["torch_angle_change_ms"] / out["weight_change_new_motion_ms"]
    )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args()
    r = bench(args.repeats)
    print(f"weld_job at 20 x 20 ({r['segments']} segments), medians of {args.repeats}:")
    print(f"  job warm                 {r['job_warm_ms']:8.1f} ms  (target <= {JOB_WARM_MS:g})")
    print(f"  weight change            {r['weight_change_ms']:8.2f} ms  (bench_replan's, this run)")
    print(
        f"  weight change, motion redone {r['weight_change_new_motion_ms']:4.2f} ms  "
        "(bench_replan's, this run)"
    )
    print(
        f"  torch-angle change       {r['torch_angle_change_ms']:8.2f} ms  "
        f"({r['torch_vs_weight']:.2f}x the weight change, "
        f"{r['torch_vs_weight_new_motion']:.2f}x with its motion redone; "
        f"target <= {TORCH_VS_WEIGHT:g}x)"
    )
    print(f"  job at a new torch angle {r['job_new_torch_angle_ms']:8.1f} ms  (no target)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(r, fh, indent=1)


if __name__ == "__main__":
    main()
