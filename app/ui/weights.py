"""The Weights room: the legend, the heat map's colour bar, one weight slider per
obstacle and the cost's C, weighting and combine.

The folder is built anew when the number of obstacles changes (a scene switch, an
obstacle added or deleted); its explicit order keeps its place in the panel.
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import viser

from app.planning.planner import build_cost_field
from app.scene import COMBINES, Scene
from app.ui.context import Room
from app.ui.controls import (
    ORDER_WEIGHTS,
    WEIGHT_RANGE,
    around,
    on_value,
    set_key,
    set_value,
    show_number,
    wire_weight,
)
from app.ui.heat import HeatScale
from app.ui.legend import colour_bar_html, legend_html

if TYPE_CHECKING:
    from app.planning.planner import Plan
    from app.ui.context import Context
    from app.ui.state import Outcome

logger = logging.getLogger(__name__)

WEIGHTING_OPTIONS = {
    "divide": "divide: C/(ω·D), eq. 2",
    "multiply": "multiply: C·ω/D",
}
"""The Weighting dropdown's text for each ``cost.weighting``."""


def weight_hint(r: int, name: str, weighting: str) -> str:
    """What a weight slider does, under the scene's weighting (the formula decides)."""
    if weighting == "multiply":
        return (
            f"ω of obstacle {r + 1} ({name}) in G = C·ω/Dmin (weighting: multiply): "
            "a larger ω makes the cells near it dearer, so the path keeps further away"
        )
    return (
        f"ω of obstacle {r + 1} ({name}) in the paper's G = C/(ω·Dmin) (weighting: divide): "
        "a larger ω makes the cells near it cheaper, so the path may come closer"
    )


def c_text(C: float) -> str:
    """How the C box shows a C (the same text after a refusal as after a plan)."""
    return f"{C:.6g}"


def parse_c(text: str) -> float | None:
    """The C box's text as a finite C > 0, or None."""
    try:
        c = float(text)
    except ValueError:
        return None
    return c if math.isfinite(c) and c > 0 else None


@dataclass
class WeightHandles:
    """The Weights folder; rebuilt when the number of obstacles changes."""

    folder: viser.GuiFolderHandle
    legend: viser.GuiHtmlHandle
    """What the colours mean (obstacles, markers, paths)."""
    colour_bar: viser.GuiHtmlHandle
    """The heat map's scale (:func:`colour_bar_html`), redrawn with every cost field."""
    weights: list[viser.GuiSliderHandle[float]]
    """One slider per obstacle, labelled with the obstacle's name, in scene order."""
    auto_c: viser.GuiCheckboxHandle
    c_value: viser.GuiTextHandle
    """C as text: a number box drops letters in the browser without a word to the
    server, a text box lets the app refuse them and show the C in force again."""
    combine: viser.GuiDropdownHandle[str]
    weighting: viser.GuiDropdownHandle[str]


def build_weights(gui: viser.GuiApi, scene: Scene) -> WeightHandles:
    folder = gui.add_folder("Weights", order=ORDER_WEIGHTS)
    with folder:
        legend = gui.add_html(legend_html(scene))
        colour_bar = gui.add_html(colour_bar_html(None, "with the first plan"))
        sliders = []
        for r, o in enumerate(scene.obstacles):
            lo, hi = around(WEIGHT_RANGE, o.weight)
            sliders.append(
                gui.add_slider(
                    o.name,
                    min=lo,
                    max=hi,
                    # 0.05, not 0.1: the box beside the slider takes as many decimals
                    # as the step has, so 0.05 and 0.25 can be typed.
                    step=0.05,
                    initial_value=float(o.weight),
                    hint=weight_hint(r, o.name, scene.cost.weighting),
                )
            )
        weighting = gui.add_dropdown(
            "Weighting",
            tuple(WEIGHTING_OPTIONS.values()),
            initial_value=WEIGHTING_OPTIONS[scene.cost.weighting],
            hint="how ω enters G. divide is the paper's formula (a larger ω lets the path "
            "closer); multiply reads ω as importance (a larger ω keeps the path away)",
        )
        auto_c = gui.add_checkbox(
            "Auto C", initial_value=scene.cost.C is None, hint="smallest C with min G = 1"
        )
        c_value = gui.add_text(
            "C",
            # Auto C's value arrives with the first plan.
            initial_value="auto" if scene.cost.C is None else c_text(scene.cost.C),
            disabled=scene.cost.C is None,
            hint="C of equation (2), a number > 0; below Auto C's value some G fall below 1",
        )
        combine = gui.add_dropdown(
            "Combine",
            COMBINES,
            initial_value=scene.cost.combine,
            hint="max: the obstacle with the largest term decides (eq. 2); sum: all add up",
        )
    return WeightHandles(
        folder=folder,
        legend=legend,
        colour_bar=colour_bar,
        weights=sliders,
        auto_c=auto_c,
        c_value=c_value,
        combine=combine,
        weighting=weighting,
    )


class Weights(Room):
    """The Weights folder: what the colours mean and the cost's parameters."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self.handles: WeightHandles | None = None

    def _h(self) -> WeightHandles:
        assert self.handles is not None, "the Weights folder before it was built"
        return self.handles

    def build(self, gui: viser.GuiApi) -> None:
        ctx = self.ctx
        w = self.handles = build_weights(gui, ctx.scene)
        for r, slider in enumerate(w.weights):
            wire_weight(ctx, slider, functools.partial(int, r), WEIGHT_RANGE)

        def auto(v: object, client: viser.ClientHandle | None) -> None:
            on = bool(v)
            w.c_value.disabled = on
            # Unticked: start from the C in force (the auto one just shown).
            c = parse_c(str(w.c_value.value))
            if c is None:
                out = ctx.outcome
                c = out.plan.C_used if out and out.plan else 1.0
            ctx.edit(lambda d: set_key(d, "cost", "C", "auto" if on else c), client)

        def typed_c(v: object, client: viser.ClientHandle | None) -> None:
            if w.auto_c.value:
                return
            text = str(v).strip()
            c = parse_c(text)
            why = (
                f"cost.C: must be a finite number > 0, got {text!r}"
                if c is None
                else ctx.try_edit(lambda d: set_key(d, "cost", "C", c))
            )
            if why is not None:
                ctx.entries.refused("cost.C", text, why, client, ctx.sync)
            else:
                ctx.entries.accepted("cost.C", c, client, lambda _: self._review_c(client))

        def weighting(v: object, client: viser.ClientHandle | None) -> None:
            key = next(k for k, t in WEIGHTING_OPTIONS.items() if t == str(v))
            if ctx.edit(lambda d: set_key(d, "cost", "weighting", key), client):
                ctx.sync()  # the sliders' hints follow the formula

        on_value(ctx, w.auto_c, auto)
        on_value(ctx, w.c_value, typed_c)
        on_value(ctx, w.weighting, weighting)
        on_value(
            ctx, w.combine, lambda v, c: ctx.edit(lambda d: set_key(d, "cost", "combine", v), c)
        )

    def rebuild(self) -> None:
        """A slider per obstacle again (a scene switch, an obstacle added or deleted)."""
        self.ctx.entries.flush()  # reviews of the old sliders run while those still exist
        self._h().folder.remove()
        self.build(self.ctx.server.gui)

    def reset(self) -> None:
        self.rebuild()

    def after_edit(self, before: Scene) -> None:
        if len(before.obstacles) != len(self.ctx.scene.obstacles):
            self.rebuild()

    def sync(self) -> None:
        if self.handles is None:
            return
        w, scene = self.handles, self.ctx.scene
        w.legend.content = legend_html(scene)
        for r, (slider, o) in enumerate(zip(w.weights, scene.obstacles, strict=False)):
            show_number(slider, float(o.weight), WEIGHT_RANGE)
            slider.label = o.name  # a rename in the Editor
            slider.hint = weight_hint(r, o.name, scene.cost.weighting)
        set_value(w.weighting, WEIGHTING_OPTIONS[scene.cost.weighting])
        set_value(w.auto_c, scene.cost.C is None)
        w.c_value.disabled = scene.cost.C is None
        if scene.cost.C is not None:
            set_value(w.c_value, c_text(scene.cost.C))
        set_value(w.combine, scene.cost.combine)

    def show(self, outcome: Outcome, refines: Plan | None) -> None:
        if refines is not None:
            return
        self._show_colour_bar()
        p = outcome.plan
        w = self._h()
        if p is not None and p.C_used is not None and w.auto_c.value:
            with self.ctx.quiet():
                set_value(w.c_value, c_text(p.C_used))

    def option_changed(self, option: str) -> None:
        if option in ("heat", "infeasible"):
            self._show_colour_bar()

    def _show_colour_bar(self) -> None:
        field = self.ctx.field
        if field is None:
            return
        scale = HeatScale.of(field[0]) if self.ctx.showing("heat") else None
        self._h().colour_bar.content = colour_bar_html(scale)

    def _review_c(self, client: viser.ClientHandle | None) -> None:
        """After the C box paused: a C below Auto C's lets G drop below 1; say so."""
        scene = self.ctx.scene
        c = scene.cost.C
        if c is None or scene.cost.method != "paper":
            return
        auto = self.auto_c(scene)
        if auto is not None and c < auto * (1 - 1e-9):
            self.ctx.notify(
                client,
                "C below Auto C",
                f"C = {c:g} is in force, below {auto:.4g} (Auto C), so G drops to {c / auto:.3g} "
                "on the cheapest cells: the paper uses C to keep every G >= 1",
                "yellow",
            )

    def auto_c(self, scene: Scene) -> float | None:
        """The C that Auto C would use for this scene (None when it cannot be built)."""
        try:
            geom = self.ctx.planner.geometry(scene)
            start, goal = scene.start.cell_in(geom.grid), scene.goal.cell_in(geom.grid)
            auto = replace(scene, cost=replace(scene.cost, C=None))
            return build_cost_field(auto, geom, start, goal).C_used
        except Exception:  # only a hint: the plan itself reports real problems
            logger.debug("no Auto C for the hint", exc_info=True)
            return None
