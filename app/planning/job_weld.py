"""A job's weld step (:mod:`app.planning.job`): A* in the seam's plane to where the gun's
approach starts, then :mod:`app.planning.seam`'s approach, weld and retreat, certified
with the gun allowed near the seam's two parts.

The search's cells are coarser than a seam: where the approach would start in a blocked
cell, or one the arm cannot use, or where the move cannot end exactly, the approach is
made longer (along the gun) until one works.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

import numpy as np

from app.errors import NarrowspaceError, NoPathError
from app.scene import Scene
from app.scene.weld import Seam

if TYPE_CHECKING:
    from app.motion.kinematics import Arm
    from app.planning.job_steps import JobStep
    from app.planning.moves import Motion
    from app.planning.planner import Planner
    from app.planning.result import Segment, StepPlan

_T = TypeVar("_T")


class _Job(Protocol):
    """What a weld step needs of the job being planned (app.planning.job's)."""

    planner: Planner
    q: dict[str, np.ndarray | None]
    segments: list[Segment]
    steps: list[StepPlan]

    def move(
        self, st: JobStep, sc: Scene, goal_xz: tuple[float, float], then: str | None
    ) -> None: ...

    def remember(self, sc: Scene, key: Hashable, make: Callable[[], _T]) -> _T: ...

    def add(
        self, st: JobStep, kind: str, sc: Scene, m: Motion, seam: Seam | None = None
    ) -> None: ...

    def _tool(self, arm: Arm, q: np.ndarray) -> Any: ...


MAX_APPROACH_M = 0.15
"""The longest approach of the gun to a seam (along its axis) the job tries, when the
cells where a shorter one starts are blocked or out of the arm's reach."""
APPROACH_STEP_M = 0.005
"""... in steps of this much from the seam module's APPROACH_M."""


def weld(job: _Job, st: JobStep, sc: Scene, arm: Arm, seam: Seam) -> None:
    """A* in the seam's plane to where the gun's approach starts, then the seam
    engineer's approach, weld and retreat, certified with the gun allowed near the
    seam's two parts."""

    line = seam  # the seam module takes the scene's seam as it is
    last: NarrowspaceError | None = None
    for back in back_offs(job, sc, line):
        # a longer approach when the move cannot end exactly where a shorter starts
        mark = (len(job.segments), len(job.steps), dict(job.q))
        try:
            _weld_from(job, st, sc, arm, seam, line, back)
            return
        except NarrowspaceError as e:
            last = e
            del job.segments[mark[0] :], job.steps[mark[1] :]
            job.q = mark[2]
    if last is not None:
        raise last
    raise NoPathError(
        f"seam {seam.name!r}: no free cell where the gun can start its approach "
        f"(backed off along it up to {MAX_APPROACH_M * 1000:g} mm)"
    )


def _weld_from(
    job: _Job, st: JobStep, sc: Scene, arm: Arm, seam: Seam, line: Seam, back: float
) -> None:
    from app.motion.weld import approach_start
    from app.planning.moves import Motion
    from app.planning.seam import plan_seam

    pre = approach_start(line, back)
    job.move(st, sc, (float(pre[0]), float(pre[2])), None)
    branch = job.segments[-1].plan.trajectory.branch  # type: ignore[union-attr]
    shapes = [o.shape for o in sc.obstacles]
    names = [o.name for o in sc.obstacles]
    sp = job.remember(
        sc, ("seam", line, branch, back),
        lambda: plan_seam(
            arm, line, shapes, names, sc.search.arm_margin_m,
            sc.trajectory.max_acceleration, branch, back,
            job.planner.seam_certifier(sc, line),
        ),
    )  # fmt: skip
    path = sp.path
    q_now = job.q[arm.group]
    assert q_now is not None
    if float(np.abs(path.positions[0] - q_now).max()) > 1e-6:
        raise NoPathError(
            f"seam {seam.name!r}: the weld would start elsewhere than the move to it ends"
        )
    m = Motion(
        path.times_s, path.positions, path.velocities, path.accelerations,
        job._tool(arm, path.positions), sp.certificate,
    )  # fmt: skip
    job.add(st, "weld", sc, m, seam)


def back_offs(job: _Job, sc: Scene, line: Seam) -> list[float]:
    """How far the gun's approach may run (along the gun, before the seam's start):
    APPROACH_M, APPROACH_M + 5 mm, ... up to MAX_APPROACH_M, those whose start lies
    in a free cell where the arm fits (A* brings it there; the cells are coarser
    than the seam)."""

    return job.remember(sc, ("back offs", line), lambda: _back_offs(job, sc, line))


def _back_offs(job: _Job, sc: Scene, line: Seam) -> list[float]:
    from app.motion.weld import APPROACH_M, approach_start

    fm = job.planner.feasibility(sc)
    occupied = job.planner.geometry(sc).occupied
    out = []
    for k in range(round((MAX_APPROACH_M - APPROACH_M) / APPROACH_STEP_M) + 1):
        back = APPROACH_M + k * APPROACH_STEP_M
        p = approach_start(line, back)
        try:
            cell = sc.grid.cell_of((float(p[0]), float(p[2])))
        except ValueError:
            break
        if fm.feasible[cell] and not occupied[cell]:
            out.append(back)
    return out
