"""The plane of the step being played: during playback of a job the working plane (grid,
heat map, path, start and goal) is drawn at the moving arm's rail position, with the cost field, the
obstacle masks, the arm's feasibility and the path of the step that segment belongs to.

Each step of a job is planned in its own plane with its own obstacles (the part lying,
held or placed; the other arm where it waits), so the whole job's first field is not
what the arm is moving through later. This room follows playback (:meth:`show_at`, told
by Playback's ``on_pose``) and redraws only when the step or the rail position changes.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from app.ui.context import Room
from app.ui.job import Segment, field_plan, segment_at, segments_of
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
        self.segments: tuple[Segment, ...] = ()
        """The timeline being played, when it has more than one segment (else the
        whole plan's field is the segment's)."""
        self.shown: Plan | None = None
        """The in-plane plan whose field and path the plane shows now (None: the whole
        plan's, as the View room drew it)."""

    def show(self, outcome: Outcome, refines: Plan | None) -> None:
        if refines is not None:
            return
        p = outcome.plan
        self.shown = None
        self.segments = ()
        if p is not None and p.task is not None and self.ctx.robot_ok:
            segments = segments_of(p, self.ctx.planner.robot)
            self.segments = segments if len(segments) > 1 else ()
        view = self.ctx.view
        if view is not None:
            view.set_plane_y(self.ctx.scene.plane_y_m)
        self.show_at(0.0)

    def reset(self) -> None:
        self.segments, self.shown = (), None
        view = self.ctx.view
        if view is not None:
            view.set_plane_y(self.ctx.scene.plane_y_m)

    def option_changed(self, option: str) -> None:
        if option in ("heat", "infeasible") and self.shown is not None:
            p, self.shown = self.shown, None
            self._show_field(p)

    def show_at(self, t_s: float) -> None:
        """The plane of the segment playing at time t_s of the job."""
        view = self.ctx.view
        if view is None or not self.segments:
            return
        k = segment_at(self.segments, t_s)
        view.set_plane_y(self.segments[k].plane_y_at(t_s))
        p = field_plan(self.segments, k)
        if p is not None and p is not self.shown:
            self._show_field(p)

    def _show_field(self, p: Plan) -> None:
        """Draw an in-plane plan's field and path in the plane."""
        view = self.ctx.view
        if view is None:
            return
        view.show_heat(
            p.cost_field,
            p.geometry.masks,
            p.feasible,
            show_cost=self.ctx.showing("heat"),
            show_infeasible=self.ctx.showing("infeasible"),
        )
        view.show_path("path", p.path_xz_m, PATH_COLOUR)
        # its start and goal, drawn in the plane's frame (which set_plane_y moves)
        view.show_endpoints(dataclasses.replace(p.scene, plane_y_m=self.ctx.scene.plane_y_m))
        if p.trajectory is not None:
            view.show_path("cup", p.trajectory.cup_xyz_m[:, [0, 2]], CUP_PATH_COLOUR)
        self.shown = p
