"""The Planner room: the cost method, the search's connectivity, ε, arm constraints and
the grid's resolution."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

from app.scene import CONNECTIVITIES, METHODS, Scene
from app.ui.context import Room
from app.ui.controls import (
    EPSILON_RANGE,
    GRID_RANGE,
    ORDER_PLANNER,
    around,
    on_value,
    set_key,
    set_value,
    show_number,
    wire_number,
)

if TYPE_CHECKING:
    from app.ui.context import Context

CONNECTIVITY_OPTIONS = tuple(str(c) for c in CONNECTIVITIES)
"""The dropdown shows text; the scene keeps the number."""


@dataclass
class SettingsHandles:
    """The Planner folder."""

    method: viser.GuiDropdownHandle[str]
    connectivity: viser.GuiDropdownHandle[str]
    epsilon: viser.GuiSliderHandle[float]
    arm: viser.GuiCheckboxHandle
    grid_n: viser.GuiSliderHandle[int]


def build_settings(gui: viser.GuiApi, scene: Scene) -> SettingsHandles:
    """The Planner folder with the scene's values."""
    with gui.add_folder("Planner", order=ORDER_PLANNER):
        method = gui.add_dropdown("Method", METHODS, initial_value=scene.cost.method)
        connectivity = gui.add_dropdown(
            "Connectivity", CONNECTIVITY_OPTIONS, initial_value=str(scene.search.connectivity)
        )
        eps = scene.search.heuristic_weight
        epsilon = gui.add_slider(
            "Heuristic weight ε",
            min=around(EPSILON_RANGE, eps)[0],
            max=around(EPSILON_RANGE, eps)[1],
            step=0.1,
            initial_value=eps,
            hint="ε >= 1: weighted A*, path cost at most ε times the optimum",
        )
        arm = gui.add_checkbox(
            "Arm constraints",
            initial_value=scene.search.arm_constraints,
            hint="search only cells where the whole carry arm fits",
        )
        nx = scene.shape[0]
        grid_n = gui.add_slider(
            "Grid cells (x)",
            min=int(around(GRID_RANGE, nx)[0]),
            max=int(around(GRID_RANGE, nx)[1]),
            step=1,
            initial_value=nx,
            hint="cells along x; z keeps the scene's aspect ratio (at most 4,000,000 cells)",
        )
    return SettingsHandles(method, connectivity, epsilon, arm, grid_n)


class Settings(Room):
    """The Planner folder's controls, each an edit of the scene's ``cost`` or
    ``search`` section or its ``grid``."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self.handles: SettingsHandles | None = None

    def build(self, gui: viser.GuiApi) -> None:
        ctx = self.ctx
        h = self.handles = build_settings(gui, ctx.scene)
        on_value(ctx, h.method, lambda v, c: ctx.edit(lambda d: set_key(d, "cost", "method", v), c))
        on_value(
            ctx,
            h.connectivity,
            lambda v, c: ctx.edit(lambda d: set_key(d, "search", "connectivity", int(v)), c),
        )
        wire_number(
            ctx,
            h.epsilon,
            "search.heuristic_weight",
            lambda v: ctx.try_edit(lambda d: set_key(d, "search", "heuristic_weight", v)),
            EPSILON_RANGE,
        )
        on_value(
            ctx,
            h.arm,
            lambda v, c: ctx.edit(lambda d: set_key(d, "search", "arm_constraints", bool(v)), c),
        )
        wire_number(
            ctx,
            h.grid_n,
            "grid",
            lambda v: ctx.try_edit(lambda d: d.__setitem__("grid", self.grid_for(int(round(v))))),
            GRID_RANGE,
        )

    def grid_for(self, nx: int) -> list[int]:
        """[nx, nz]: nz keeps the current grid's aspect ratio."""
        g0 = self.ctx.scene.shape
        return [nx, max(2, round(nx * g0[1] / g0[0]))]

    def sync(self) -> None:
        h, scene = self.handles, self.ctx.scene
        if h is None:
            return
        set_value(h.method, scene.cost.method)
        set_value(h.connectivity, str(scene.search.connectivity))
        show_number(h.epsilon, scene.search.heuristic_weight, EPSILON_RANGE)
        set_value(h.arm, scene.search.arm_constraints)
        show_number(h.grid_n, scene.shape[0], GRID_RANGE)
