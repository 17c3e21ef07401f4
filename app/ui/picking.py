"""The Start / goal room: pick the start or goal by clicking a cell of the working plane.

A Pick button arms scene clicks; a click's view ray is intersected with the plane
y = ``scene.plane_y_m`` and the cell it hits becomes the endpoint, unless it is an
obstacle cell or a cell the carry arm cannot reach (a notification says which, and pick
mode stays armed for the next click). The same button again, or Esc, cancels.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from app.ui.context import Room
from app.ui.controls import ORDER_ENDS

if TYPE_CHECKING:
    from app.motion.collision import FeasibilityMap
    from app.scene import Scene
    from app.ui.context import Context

PICK_LABELS = {"start": "Pick start", "goal": "Pick goal"}
CANCEL_LABEL = "Cancel picking (Esc)"
"""The armed button's label: a second click on it cancels, as Esc does."""


@dataclass
class PickingHandles:
    """The Start / goal folder."""

    pick_start: viser.GuiButtonHandle
    pick_goal: viser.GuiButtonHandle
    endpoints: viser.GuiMarkdownHandle
    escape: viser.CommandHandle
    """Esc (a command-palette entry with that hotkey): cancels pick mode."""


def build_picking(gui: viser.GuiApi) -> PickingHandles:
    with gui.add_folder("Start / goal", order=ORDER_ENDS):
        pick_start = gui.add_button("Pick start", color="green")
        pick_goal = gui.add_button("Pick goal", color="yellow")
        endpoints = gui.add_markdown("")
    escape = gui.add_command(
        "Cancel picking", description="leave pick mode without a change", hotkey="escape"
    )
    return PickingHandles(pick_start, pick_goal, endpoints, escape)


class Picking(Room):
    """Pick mode, the ray-plane click and the endpoint text of the Start / goal folder."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self.handles: PickingHandles | None = None
        self.kind: str | None = None
        """"start" or "goal" while a Pick button waits for its click on the plane."""
        self._hints: list[viser.NotificationHandle] = []

    def build(self, gui: viser.GuiApi) -> None:
        h = self.handles = build_picking(gui)
        h.pick_start.on_click(lambda e: self.pick("start", e.client))
        h.pick_goal.on_click(lambda e: self.pick("goal", e.client))
        h.escape.on_trigger(lambda e: self.cancel())

    def sync(self) -> None:
        self.show_endpoints()

    def after_edit(self, before: Scene) -> None:
        self.show_endpoints()

    def reset(self) -> None:
        self.cancel()

    def pick(self, kind: str, client: viser.ClientHandle | None = None) -> None:
        """A Pick button: arm clicks on the working plane that set the start or goal;
        the armed button again cancels.

        The scene click callback is registered only while picking, so the camera
        orbits freely otherwise.
        """
        assert kind in ("start", "goal")
        ctx = self.ctx
        with ctx.lock:
            if self.kind == kind:
                self.cancel()
                return
            self._clear_hints()
            self.kind = kind
            ctx.server.scene.remove_click_callback(self.on_scene_click)
            ctx.server.scene.on_click()(self.on_scene_click)
            self._show_buttons()
            self.show_endpoints()
        hints = ctx.notify(
            client,
            f"Pick {kind}",
            f"Click a free cell of the plane to set the {kind}; Esc or the button cancels.",
            "blue",
            seconds=None,
        )
        with ctx.lock:
            if self.kind == kind:
                self._hints.extend(hints)
            else:  # picked or cancelled meanwhile
                _close(hints)

    def cancel(self) -> None:
        """Leave pick mode without a change (Esc, the armed button, a scene switch)."""
        ctx = self.ctx
        with ctx.lock:
            self.kind = None
            ctx.server.scene.remove_click_callback("all")
            self._clear_hints()
            self._show_buttons()
            self.show_endpoints()

    def _clear_hints(self) -> None:
        hints, self._hints = self._hints, []
        _close(hints)

    def _show_buttons(self) -> None:
        h = self.handles
        if h is None:
            return
        for kind, button in (("start", h.pick_start), ("goal", h.pick_goal)):
            button.label = CANCEL_LABEL if self.kind == kind else PICK_LABELS[kind]

    def on_scene_click(self, event: viser.SceneClickEvent) -> None:
        """A click while armed: set the endpoint, or say why not and stay armed."""
        origin = np.asarray(event.ray_origin, dtype=np.float64).copy()
        direction = np.asarray(event.ray_direction, dtype=np.float64).copy()
        ctx = self.ctx
        with ctx.lock:
            kind = self.kind
            if kind is None:
                return
            if self.click_endpoint(kind, origin, direction, event.client):
                self.cancel()

    def click_endpoint(
        self,
        kind: str,
        ray_origin: np.ndarray,
        ray_direction: np.ndarray,
        client: viser.ClientHandle | None = None,
    ) -> bool:
        """Set the start/goal to the cell a view ray hits on the plane y = rail.

        Refused, with a notification saying why, when the ray misses the plane or hits
        an obstacle cell or a cell the arm cannot reach.
        """
        title = f"{kind.capitalize()} not set"
        ctx = self.ctx
        with ctx.lock:
            scene = ctx.scene
            g = scene.grid
            o = np.asarray(ray_origin, np.float64)
            d = np.asarray(ray_direction, np.float64)
            if abs(d[1]) < 1e-9 or (scene.plane_y_m - o[1]) / d[1] < 0:
                ctx.notify(client, title, "the click did not hit the working plane")
                return False
            t = (scene.plane_y_m - o[1]) / d[1]
            x, z = float(o[0] + t * d[0]), float(o[2] + t * d[2])
            if not g.contains((x, z)):
                ctx.notify(
                    client,
                    title,
                    f"({x:.3f}, {z:.3f}) m is off the working plane; click inside the grid",
                )
                return False
            cell = g.cell_of((x, z))
            return self.set_endpoint_cell(kind, cell, client)

    def set_endpoint_cell(
        self, kind: str, cell: tuple[int, int], client: viser.ClientHandle | None = None
    ) -> bool:
        """Set the start/goal to a cell (stored as its centre in metres)."""
        title = f"{kind.capitalize()} not set"
        ctx = self.ctx
        with ctx.lock:
            scene = ctx.scene
            g = scene.grid
            masks = ctx.planner.geometry(scene).masks
            hit = np.flatnonzero(masks[:, cell[0], cell[1]])
            if len(hit):
                name = scene.obstacles[int(hit[0])].name
                ctx.notify(client, title, f"cell {cell} is inside obstacle {name!r}")
                return False
            if scene.search.arm_constraints and ctx.robot_ok:
                fm: FeasibilityMap = ctx.planner.feasibility(scene)
                if not bool(np.asarray(fm.feasible)[cell]):
                    ctx.notify(client, title, f"cell {cell} is arm-infeasible: {fm.explain(cell)}")
                    return False
            xz = g.centres_of(np.array([cell]))[0]
            value = [round(float(xz[0]), 9), round(float(xz[1]), 9)]

            def mutate(d: dict[str, Any]) -> None:
                d.pop(f"{kind}_cell", None)
                d[kind] = value

            return ctx.edit(mutate, client)

    def show_endpoints(self) -> None:
        """The folder's text: both endpoints' cells and metres, and the pick prompt."""
        h = self.handles
        if h is None:
            return
        s = self.ctx.scene
        g = s.grid
        parts = []
        for key, ep in (("start", s.start), ("goal", s.goal)):
            cell = ep.cell_in(g)
            xz = g.centres_of(np.array([cell]))[0]
            parts.append(f"{key}: cell ({cell[0]}, {cell[1]}), ({xz[0]:.3f}, {xz[1]:.3f}) m")
        if self.kind:
            parts.append(f"**click the plane to set the {self.kind}**")
        h.endpoints.content = "  \n".join(parts)


def _close(hints: list[viser.NotificationHandle]) -> None:
    for hint in hints:
        with contextlib.suppress(Exception):  # closed by the user already, or a gone tab
            hint.remove()
