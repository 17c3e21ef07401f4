"""The View room: what the working plane shows of a plan (the heat map, the paths, the
expanded cells, the arm's slab) and the View folder's options.

An option that another room draws (the pinned path, the closest points) is only held
here: toggling one tells every room (:meth:`Context.option_changed`), and each redraws
what it shows of it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import viser

from app.ui.context import Room
from app.ui.controls import ORDER_VIEW
from app.ui.palette import CUP_PATH_COLOUR, PATH_COLOUR

if TYPE_CHECKING:
    from app.planning.planner import Plan
    from app.scene import Scene
    from app.ui.context import Context
    from app.ui.state import Outcome

logger = logging.getLogger(__name__)

OPTIONS: dict[str, tuple[str, bool, str | None]] = {
    "heat": ("Heat map", True, None),
    "grid": ("Grid", True, None),
    "expanded": ("Expanded cells", False, None),
    "infeasible": ("Arm-infeasible cells", True, None),
    "collision": ("Collision geometry", False, None),
    "pinned": ("Pinned path", True, None),
    "closest": (
        "Closest points",
        True,
        "during playback: the 3-D check's closest pair at that moment, in red",
    ),
    "slab": (
        "Arm slab",
        False,
        "the y range the carry arm occupies along the rail: obstacles are cut over it into "
        "what blocks the plane",
    ),
    "shadows": (
        "Shadows",
        False,
        "the lights cast shadows; off by default: without a GPU every frame with them takes "
        "about 1.7x as long, and the panel waits for the frames",
    ),
}
"""The View folder's checkboxes, in order: option -> (label, initially on, hint)."""


@dataclass
class ViewHandles:
    """The View folder: one checkbox per option of :data:`OPTIONS`."""

    show_heat: viser.GuiCheckboxHandle
    show_grid: viser.GuiCheckboxHandle
    show_expanded: viser.GuiCheckboxHandle
    show_infeasible: viser.GuiCheckboxHandle
    show_collision: viser.GuiCheckboxHandle
    show_pinned: viser.GuiCheckboxHandle
    show_closest: viser.GuiCheckboxHandle
    show_slab: viser.GuiCheckboxHandle
    shadows: viser.GuiCheckboxHandle

    def option(self, key: str) -> viser.GuiCheckboxHandle:
        """The checkbox of option ``key`` of :data:`OPTIONS`."""
        box: viser.GuiCheckboxHandle = getattr(self, _field(key))
        return box


def _field(key: str) -> str:
    return "shadows" if key == "shadows" else f"show_{key}"


def build_view(gui: viser.GuiApi) -> ViewHandles:
    with gui.add_folder("View", order=ORDER_VIEW, expand_by_default=False):
        boxes = {
            _field(key): gui.add_checkbox(label, initial_value=on, hint=hint)
            for key, (label, on, hint) in OPTIONS.items()
        }
    return ViewHandles(**boxes)


class Display(Room):
    """The View folder and the plane's per-plan drawing."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self.handles: ViewHandles | None = None

    def build(self, gui: viser.GuiApi) -> None:
        ctx = self.ctx
        h = self.handles = build_view(gui)
        for key in OPTIONS:
            box = h.option(key)

            def toggled(event: viser.GuiEvent[Any], key: str = key) -> None:
                if ctx.is_quiet():
                    return
                with ctx.lock, ctx.server.atomic():
                    ctx.option_changed(key)

            box.on_update(toggled)

    def showing(self, option: str) -> bool:
        """Whether an option is on (its initial value before the folder is built)."""
        if self.handles is None:
            return OPTIONS[option][1]
        return bool(self.handles.option(option).value)

    def option_changed(self, option: str) -> None:
        view = self.ctx.view
        if view is None:
            return
        on = self.showing(option)
        if option in ("heat", "infeasible"):
            self.redraw_heat()
        elif option == "grid":
            view.set_grid_visible(on)
        elif option == "expanded":
            out = self.ctx.outcome
            view.show_expanded(out.plan if out is not None else None, on)
        elif option == "collision":
            view.set_collision_visible(on)
        elif option == "slab":
            self.redraw_slab()
        elif option == "shadows":
            self.ctx.server.scene.configure_default_lights(cast_shadow=on)

    def reset(self) -> None:
        self.redraw_slab()

    def redraw_slab(self) -> None:
        view = self.ctx.view
        assert view is not None
        shown = self.showing("slab") and self.ctx.robot_ok
        view.show_slab(self.ctx.planner.slab(self.ctx.scene) if shown else None)

    def redraw_heat(self) -> None:
        field, view = self.ctx.field, self.ctx.view
        if field is None or view is None:
            return
        G, masks, feasible = field
        view.show_heat(
            G,
            masks,
            feasible,
            show_cost=self.showing("heat"),
            show_infeasible=self.showing("infeasible"),
        )

    def show(self, outcome: Outcome, refines: Plan | None) -> None:
        view = self.ctx.view
        assert view is not None
        p = outcome.plan
        if refines is not None:
            assert p is not None
            if p.trajectory is not refines.trajectory:  # refused by the 3-D check
                self._show_cup(p)
            if p.search is not refines.search and self.showing("expanded"):
                view.show_expanded(p, True)
            return
        scene: Scene = outcome.scene
        view.set_grid_shape(scene, self.showing("grid"))
        view.show_endpoints(scene)
        self.redraw_heat()
        if p is None:
            view.show_path("path", None, PATH_COLOUR)
            view.show_path("cup", None, CUP_PATH_COLOUR)
            view.show_expanded(None, False)
            return
        view.show_path("path", p.path_xz_m, PATH_COLOUR)
        self._show_cup(p)
        view.show_expanded(p, self.showing("expanded"))

    def _show_cup(self, p: Plan) -> None:
        assert self.ctx.view is not None
        cup = None if p.trajectory is None else p.trajectory.cup_xyz_m[:, [0, 2]]
        self.ctx.view.show_path("cup", cup, CUP_PATH_COLOUR)
