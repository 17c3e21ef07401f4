"""The plane of the step being played: during playback of a job the working plane (grid,
heat map, path) is drawn at the moving arm's rail position, with the cost field, the
obstacle masks, the arm's feasibility and the path of the step that segment belongs to.

Each step of a job is planned in its own plane with its own obstacles (the part lying,
held or placed; the other arm where it waits), so the whole job's first field is not
what the arm is moving through later. This room follows playback (:meth:`show_at`, told
by Playback's ``on_pose``) and redraws only when the step or the rail position changes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from app.ui.context import Room
from app.ui.job import Segment, segment_at, segments_of
from app.ui.palette import CUP_PATH_COLOUR, PATH_COLOUR

if TYPE_CHECKING:
    from app.planning.result import Plan
    from app.ui.context import Context
    from app.ui.state import Outcome


class Stage(Room):
    """The working plane of the segment playing (after the View room in panel order:
    it draws over the whole plan's field the View room has just drawn)."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self.plan: Plan | None = None
        """The plan being played, when it is a task of more than one step (else None:
        the whole plan's field is the step's)."""
        self.segments: tuple[Segment, ...] = ()
        self.step: int | None = None
        """The step whose field is drawn now (None: the whole plan's)."""

    def show(self, outcome: Outcome, refines: Plan | None) -> None:
        if refines is not None:
            return
        p = outcome.plan
        self.plan, self.step = None, None
        self.segments = ()
        if p is not None and p.task is not None and self.ctx.robot_ok:
            self.segments = segments_of(p, self.ctx.planner.robot)
            if len(p.task.steps) > 1:
                self.plan = p
        view = self.ctx.view
        if view is not None:
            view.set_plane_y(self.ctx.scene.plane_y_m)
        self.show_at(0.0)

    def reset(self) -> None:
        self.plan, self.step, self.segments = None, None, ()
        view = self.ctx.view
        if view is not None:
            view.set_plane_y(self.ctx.scene.plane_y_m)

    def option_changed(self, option: str) -> None:
        if option in ("heat", "infeasible") and self.step is not None:
            k, self.step = self.step, None
            self._show_step(k)

    def show_at(self, t_s: float) -> None:
        """The plane of the segment playing at time t_s of the job."""
        view = self.ctx.view
        if view is None or not self.segments:
            return
        seg = self.segments[segment_at(self.segments, t_s)]
        view.set_plane_y(seg.plane_y_at(t_s))
        if self.plan is not None and seg.step != self.step:
            self._show_step(seg.step)

    def _show_step(self, k: int) -> None:
        """Draw step k's field and path in the plane."""
        view, plan = self.ctx.view, self.plan
        if view is None or plan is None or plan.task is None:
            return
        sp = next((s for s in plan.task.steps if s.index == k), None)
        if sp is None:
            return
        p = sp.plan
        view.show_heat(
            p.cost_field,
            p.geometry.masks,
            p.feasible,
            show_cost=self.ctx.showing("heat"),
            show_infeasible=self.ctx.showing("infeasible"),
        )
        view.show_path("path", p.path_xz_m, PATH_COLOUR)
        if p.trajectory is not None:
            view.show_path("cup", p.trajectory.cup_xyz_m[:, [0, 2]], CUP_PATH_COLOUR)
        self.step = k
