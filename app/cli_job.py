"""``narrowspace plan`` of a job (a task whose steps move either arm, along the rail, to a
named state or along a seam): every motion planned and certified, a line per segment
with its arm and time, then one document (nothing written when a step fails)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any


def plan_task_or_job(
    args: argparse.Namespace,
    scene: Any,
    planner: Any,
    write_all: Callable[[list, dict[str, Any], str | None, Any], list[str]],
    plan_task: Callable[[argparse.Namespace, Any, Any], int],
) -> int:
    """A job's plan (:func:`plan_job_command`), or ``plan_task`` for a task of the carry
    arm alone (its documents and lines as they always were)."""
    from app.planning.job_steps import is_job

    if is_job(scene):
        return plan_job_command(args, scene, planner, write_all)
    return plan_task(args, scene, planner)


def plan_job_command(
    args: argparse.Namespace,
    scene: Any,
    planner: Any,
    write_all: Callable[[list, dict[str, Any], str | None, Any], list[str]],
) -> int:
    """Plan the job, write what ``args`` asks (``write_all``: the CLI's all-or-nothing
    writer) and print its timeline."""
    from rich.console import Console

    from app.planning import export
    from app.planning.job import plan_job
    from app.planning.job_export import job_document, segment_lines

    task = plan_job(planner, scene, certify=True)
    outputs: list[str] = []
    if args.json or args.csv or args.bag:
        doc = job_document(task, planner.robot)
        jobs: list[tuple[str, export.Writer]] = []
        if args.json:
            jobs.append((args.json, export.json_writer(doc)))
        if args.csv:
            jobs.append((args.csv, export.doc_csv_writer(doc)))
        outputs = write_all(jobs, doc, args.bag, planner)
    con = Console(highlight=False, soft_wrap=True)
    total = sum(s.duration_s for s in task.segments)
    con.print(
        f"[bold]{scene.name}[/bold]  ({scene.source})  job of {len(scene.task)} steps, "
        f"{len(task.segments)} segments, {total:.2f} s"
    )
    for line in segment_lines(task):
        con.print(line)
    worst = min(task.segments, key=lambda s: s.certificate.min_clearance_m).certificate
    con.print(
        f"  3-D clearance {worst.min_clearance_m * 1000:.2f} mm ({worst.pair[0]} vs "
        f"{worst.pair[1]}), every segment certified by coal"
    )
    con.print(f"  plan {task.plan_time_s * 1e3:.1f} ms")
    for o in outputs:
        con.print(f"  wrote {o}")
    return 0
