"""The GUI panel: folders of controls, created here, wired in :mod:`app.ui.app`.

Creating controls and reacting to them are kept apart: this module only builds the
handles (and puts scene values into them); callbacks live with the app and its rooms.
"""

from __future__ import annotations

import html
import json
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
import viser
import viser.uplot

from app.scene import COMBINES, CONNECTIVITIES, METHODS, Scene
from app.ui.scene_view import (
    CAMERA_VIEWS,
    CUP_PATH_COLOUR,
    GOAL_COLOUR,
    INFEASIBLE_COLOUR,
    MARK_COLOUR,
    PATH_COLOUR,
    PINNED_COLOUR,
    START_COLOUR,
    HeatScale,
    hex_colour,
    obstacle_colour,
    ramp_rgb,
)

# Slider ranges: a convenience for dragging, not the schema. A typed value outside one
# that the schema accepts widens the slider (app.ui.entries says so).
GRID_RANGE = (10, 1000)
WEIGHT_RANGE = (0.1, 10.0)
EPSILON_RANGE = (1.0, 5.0)
SPEED_RANGE = (0.1, 4.0)
CONNECTIVITY_OPTIONS = tuple(str(c) for c in CONNECTIVITIES)
"""The dropdown shows text; the scene keeps the number."""

T = TypeVar("T")

# Explicit folder order, so that rebuilding the Weights folder keeps its place.
ORDER_SCENE, ORDER_EDITOR, ORDER_WEIGHTS, ORDER_PLANNER, ORDER_ENDS = 0.0, 5.0, 10.0, 20.0, 30.0
ORDER_RESULT, ORDER_PLAYBACK, ORDER_EXPORT, ORDER_VIEW = 40.0, 50.0, 60.0, 70.0


@dataclass
class WeightHandles:
    """The Weights folder; rebuilt when the scene (and its obstacles) changes."""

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


NO_OBSTACLE = "(none)"
"""The Obstacle dropdown's entry for "nothing selected"."""
RECT_LABELS = ("x min (m)", "z min (m)", "x max (m)", "z max (m)")
"""The rectangle's number boxes, in the order of ``rect: [xmin, zmin, xmax, zmax]``."""
DEPTH_LABELS = ("y min (m)", "y max (m)")


def obstacle_option(r: int, name: str) -> str:
    """The Obstacle dropdown's entry for obstacle r (numbered: names may look alike)."""
    return f"{r + 1}: {name}"


@dataclass
class EditorHandles:
    """The Editor folder (:mod:`app.ui.editor`)."""

    folder: viser.GuiFolderHandle
    obstacle: viser.GuiDropdownHandle[str]
    """Which obstacle the handles in 3-D and the boxes below edit."""
    info: viser.GuiMarkdownHandle
    """What the selected obstacle is, and how to move it."""
    name: viser.GuiTextHandle
    weight: viser.GuiTextHandle
    """Typed text (a number, or a refusal naming what was typed)."""
    rect: list[viser.GuiTextHandle]
    """x min, z min, x max, z max of a rectangle, metres (hidden for other shapes)."""
    bounded: viser.GuiCheckboxHandle
    """The obstacle has a depth along the rail (unticked: it spans the whole rail)."""
    depth: list[viser.GuiTextHandle]
    """y min, y max of a rectangle's or polygon's depth, metres."""
    add_rect: viser.GuiButtonHandle
    delete: viser.GuiButtonHandle
    undo: viser.GuiButtonHandle
    redo: viser.GuiButtonHandle
    upload: viser.GuiUploadButtonHandle
    undo_key: viser.CommandHandle
    """Ctrl+Z (a command-palette entry with that hotkey)."""
    redo_key: viser.CommandHandle
    """Ctrl+Shift+Z."""


def build_editor(gui: viser.GuiApi, upload_hint: str) -> EditorHandles:
    """The Editor folder, collapsed, with nothing selected."""
    with gui.add_folder("Editor", order=ORDER_EDITOR, expand_by_default=False) as folder:
        obstacle = gui.add_dropdown(
            "Obstacle",
            (NO_OBSTACLE,),
            initial_value=NO_OBSTACLE,
            hint="the obstacle to edit (clicking one in 3-D selects it too): drag its "
            "handles in the plane to move it, or a rectangle's corners to resize it",
        )
        info = gui.add_markdown("")
        name = gui.add_text("Name", initial_value="", visible=False)
        # Text boxes, as C's: viser's number box drops letters in the browser (the box
        # goes blank and the server hears nothing); typed text reaches the server, which
        # refuses what is not a number by name and shows the value in force again.
        weight = gui.add_text("Weight ω", "1", visible=False, hint="ω_r of equation (2), > 0")
        rect = [
            gui.add_text(label, "0", visible=False, hint="rect corner, metres")
            for label in RECT_LABELS
        ]
        bounded = gui.add_checkbox(
            "Depth along rail",
            initial_value=False,
            visible=False,
            hint="ticked: the obstacle spans y min to y max along the rail; unticked: the "
            "whole rail",
        )
        depth = [
            gui.add_text(label, "0", visible=False, hint="depth, metres") for label in DEPTH_LABELS
        ]
        add_rect = gui.add_button("Add rectangle", hint="a new rectangle on free cells")
        delete = gui.add_button("Delete obstacle", color="red", disabled=True)
        undo = gui.add_button("Undo", icon=viser.Icon.ARROW_BACK_UP, disabled=True, hint="Ctrl+Z")
        redo = gui.add_button(
            "Redo", icon=viser.Icon.ARROW_FORWARD_UP, disabled=True, hint="Ctrl+Shift+Z"
        )
        upload = gui.add_upload_button("Load mesh", icon=viser.Icon.UPLOAD, hint=upload_hint)
    undo_key = gui.add_command(
        "Undo", description="undo the last change of the scene", hotkey="Z", modifier="cmd/ctrl"
    )
    redo_key = gui.add_command(
        "Redo", description="redo what was undone", hotkey="Z", modifier="cmd/ctrl+shift"
    )
    return EditorHandles(
        folder=folder,
        obstacle=obstacle,
        info=info,
        name=name,
        weight=weight,
        rect=rect,
        bounded=bounded,
        depth=depth,
        add_rect=add_rect,
        delete=delete,
        undo=undo,
        redo=redo,
        upload=upload,
        undo_key=undo_key,
        redo_key=redo_key,
    )


@dataclass
class Handles:
    """Every GUI handle of the app, folder by folder."""

    # Scene
    title: viser.GuiHtmlHandle
    """Sets the browser tab's title (:func:`title_html`)."""
    scene: viser.GuiDropdownHandle[str]
    camera: viser.GuiButtonGroupHandle
    """Camera presets (scene_view.CAMERA_VIEWS), for the tab that clicks."""
    editor: EditorHandles
    weights: WeightHandles
    # Planner
    method: viser.GuiDropdownHandle[str]
    connectivity: viser.GuiDropdownHandle[str]
    epsilon: viser.GuiSliderHandle[float]
    arm: viser.GuiCheckboxHandle
    grid_n: viser.GuiSliderHandle[int]
    # Start / goal (app.ui.picking)
    pick_start: viser.GuiButtonHandle
    pick_goal: viser.GuiButtonHandle
    endpoints: viser.GuiMarkdownHandle
    escape: viser.CommandHandle
    """Esc (a command-palette entry with that hotkey): cancels pick mode."""
    # Result (app.ui.results)
    result: viser.GuiMarkdownHandle
    chart: viser.GuiUplotHandle
    path_cell: viser.GuiSliderHandle[int]
    """Picks a cell of the path (index from the start): marked in 3-D and in the chart,
    where viser's chart sends no hover to the server."""
    check_chart: viser.GuiUplotHandle
    """The 3-D check: whole-robot clearance over the motion's time, with the margin."""
    pin: viser.GuiButtonHandle
    unpin: viser.GuiButtonHandle
    # Playback (app.ui.playback)
    motion: viser.GuiMarkdownHandle
    """What the arm does: the trajectory's duration, or why it does not move."""
    play: viser.GuiButtonHandle
    time_s: viser.GuiSliderHandle[float]
    speed: viser.GuiSliderHandle[float]
    loop: viser.GuiCheckboxHandle
    # Export (app.ui.export)
    export_traj: viser.GuiButtonHandle
    export_scene: viser.GuiButtonHandle
    # View
    show_heat: viser.GuiCheckboxHandle
    show_grid: viser.GuiCheckboxHandle
    show_expanded: viser.GuiCheckboxHandle
    show_infeasible: viser.GuiCheckboxHandle
    show_collision: viser.GuiCheckboxHandle
    show_pinned: viser.GuiCheckboxHandle
    show_closest: viser.GuiCheckboxHandle
    show_slab: viser.GuiCheckboxHandle
    shadows: viser.GuiCheckboxHandle


def set_value(handle: viser.GuiInputHandle[T], value: T) -> None:
    """``handle.value = value``: runs the handle's on_update callbacks in this thread.

    mypy (2.4) reads viser 1.1.1's ``value`` property as read-only, because its setter
    is not defined right after its getter; this is the one assignment that says so.
    """
    handle.value = value  # type: ignore[misc]


def _css(rgb: np.ndarray) -> str:
    """(3,) RGB in 0..255 (float) -> "#rrggbb"."""
    r, g, b = (int(round(float(c))) for c in rgb[:3])
    return f"#{r:02x}{g:02x}{b:02x}"


def _swatch(css: str) -> str:
    return (
        f'<span style="display:inline-block;width:0.8em;height:0.8em;background:{css};'
        'margin-right:0.4em;border-radius:2px;vertical-align:-0.1em"></span>'
    )


def _line(rgb: tuple[int, int, int], dashed: bool = False, thin: bool = False) -> str:
    style = "dashed" if dashed else "solid"
    width = 2 if thin else 3
    return (
        f'<span style="display:inline-block;width:1.6em;border-top:{width}px {style} '
        f'{hex_colour(rgb)};margin-right:0.3em;vertical-align:0.25em"></span>'
    )


def legend_html(scene: Scene) -> str:
    """What each colour means: obstacles, arm-infeasible cells, markers and paths."""
    rows = [
        _swatch(hex_colour(obstacle_colour(r))) + html.escape(o.name)
        for r, o in enumerate(scene.obstacles)
    ]
    grey, dark = _css(INFEASIBLE_COLOUR), _css(INFEASIBLE_COLOUR * 0.75)
    stripes = f"repeating-linear-gradient(45deg,{grey} 0 3px,{dark} 3px 6px)"
    rows.append(_swatch(stripes) + "the arm cannot reach")
    rows.append(
        f'<span style="color:{hex_colour(START_COLOUR)}">&#9679;</span> start &nbsp; '
        f'<span style="color:{hex_colour(GOAL_COLOUR)}">&#9679;</span> goal'
    )
    rows.append(
        _line(PATH_COLOUR) + "grid path &nbsp; " + _line(CUP_PATH_COLOUR, thin=True) + "executed"
    )
    rows.append(_line(PINNED_COLOUR, dashed=True) + "pinned path")
    return (
        '<div style="font-size:0.8em;line-height:1.5;padding:0 0.5em">'
        + "<br>".join(rows)
        + "</div>"
    )


def _fmt_g(v: float) -> str:
    return f"{v:.3g}" if v < 1000 else f"{v:.2e}"


def colour_bar_html(scale: HeatScale | None, why_none: str = "not drawn") -> str:
    """The heat map's colour bar: the ramp with G at its ends and middle (log scale);
    without a scale, ``why_none``."""
    if scale is None:
        return f'<div style="font-size:0.8em;padding:0 0.5em">G: {html.escape(why_none)}</div>'
    t = np.linspace(0.0, 1.0, 9)
    stops = ",".join(_css(rgb) for rgb in ramp_rgb(t))
    if scale.flat:
        labels = f"<span>G = {_fmt_g(scale.lo_G)} on every free cell</span>"
        bar = _css(ramp_rgb(np.zeros(1))[0])
    else:
        ticks = scale.ticks(3)
        labels = "".join(f"<span>{_fmt_g(v)}</span>" for v in ticks)
        bar = f"linear-gradient(to right,{stops})"
    zero = " &middot; 0 at start and goal (lightest)" if scale.has_zero else ""
    return (
        '<div style="font-size:0.8em;padding:0 0.5em">'
        f"<div>G, entering cost (log scale){zero}</div>"
        f'<div style="height:0.7em;background:{bar};border:1px solid #999;'
        'border-radius:2px;margin:2px 0"></div>'
        f'<div style="display:flex;justify-content:space-between">{labels}</div></div>'
    )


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


def page_title(scene_name: str) -> str:
    return f"narrowspace: {scene_name}"


def title_html(scene_name: str) -> str:
    """An invisible element that sets the tab's title to :func:`page_title`.

    viser 1.1.1 serves an index.html titled "Viser" and has no API for the title; an
    HTML element's inline handler runs in the page (an image that cannot load fires
    onerror at once), and runs again whenever this content changes.
    """
    js = f"document.title={json.dumps(page_title(scene_name))}"
    return f'<img src="data:," alt="" style="display:none" onerror="{html.escape(js, quote=True)}">'


def c_text(C: float) -> str:
    """How the C box shows a C (the same text after a refusal as after a plan)."""
    return f"{C:.6g}"


def build_weights(gui: viser.GuiApi, scene: Scene) -> WeightHandles:
    folder = gui.add_folder("Weights", order=ORDER_WEIGHTS)
    with folder:
        legend = gui.add_html(legend_html(scene))
        colour_bar = gui.add_html(colour_bar_html(None, "with the first plan"))
        sliders = []
        for r, o in enumerate(scene.obstacles):
            lo, hi = _around(WEIGHT_RANGE, o.weight)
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


def _around(base: tuple[float, float], value: float) -> tuple[float, float]:
    """A slider range: ``base`` widened to hold ``value``."""
    return min(base[0], value), max(base[1], value)


def show_number(
    handle: viser.GuiSliderHandle[Any], value: float, base: tuple[float, float]
) -> None:
    """Put ``value`` into a slider, widening its range from ``base`` to hold it (or
    narrowing it back to ``base`` once it fits); runs the handle's callbacks."""
    lo, hi = _around(base, float(value))
    handle.min, handle.max = lo, hi
    set_value(handle, value)


def widen(handle: viser.GuiSliderHandle[Any], value: float) -> None:
    """Widen a slider's range to hold ``value`` now (before its box loses focus and the
    browser clamps the value to the old range)."""
    if value < handle.min:
        handle.min = value
    if value > handle.max:
        handle.max = value


CHART_G = "#1f5fa8"
"""The chart's G line (the heat map's blue)."""
CHART_CLEARANCE = "#c05a00"
"""The chart's clearance line (orange-brown: apart from the blue for colour-blind eyes)."""
CHART_MARK = hex_colour(MARK_COLOUR)
CHART_SERIES = 6
"""x, then G, clearance, pinned G, pinned clearance, the picked cell's G."""
# Integer path-cell ticks only (uPlot's default steps include 2.5 and, with its default
# spacing, left 0 and 20 as the only labels of a 29-cell path at the panel's width).
_CELL_STEPS = tuple(float(m * 10**e) for e in range(6) for m in (1, 2, 5))


def _add_chart(gui: viser.GuiApi) -> viser.GuiUplotHandle:
    """G and clearance along the path, the pinned plan's dashed (app.ui.results)."""
    return gui.add_uplot(
        data=tuple(np.zeros(2) for _ in range(CHART_SERIES)),
        series=(
            viser.uplot.Series(label="cell"),
            viser.uplot.Series(label="G", stroke=CHART_G, width=2, scale="G"),
            viser.uplot.Series(label="clearance", stroke=CHART_CLEARANCE, width=2, scale="clr"),
            viser.uplot.Series(
                label="G pinned", stroke=CHART_G, width=1.5, dash=(6.0, 4.0), scale="G"
            ),
            viser.uplot.Series(
                label="clr pinned", stroke=CHART_CLEARANCE, width=1.5, dash=(6.0, 4.0), scale="clr"
            ),
            viser.uplot.Series(
                label="picked",
                stroke=CHART_MARK,
                width=0,
                scale="G",
                points=viser.uplot.Series_Points(show=True, size=9, fill=CHART_MARK),
            ),
        ),
        scales={
            "x": viser.uplot.Scale(time=False, auto=True),
            "G": viser.uplot.Scale(auto=True),
            "clr": viser.uplot.Scale(auto=True),
        },
        axes=(
            viser.uplot.Axis(
                label="path cell (0 = start)", incrs=_CELL_STEPS, space=28, size=40, gap=3
            ),
            viser.uplot.Axis(label="G (entering cost)", scale="G", size=44, labelSize=16),
            viser.uplot.Axis(
                label="clearance (cells)",
                scale="clr",
                side=1,
                size=40,
                labelSize=16,
                grid=viser.uplot.Axis_Grid(show=False),
                incrs=_CELL_STEPS,
            ),
        ),
        title="Along the path",
        height=300,
        # Room above the top tick labels (the default 0 cut them off).
        padding=(14, 4, 0, 2),
    )


CHECK_SERIES = 3
"""time, 3-D clearance, the margin."""


def _add_check_chart(gui: viser.GuiApi) -> viser.GuiUplotHandle:
    """The certificate's clearance over time (app.ui.results.show_check_chart)."""
    return gui.add_uplot(
        data=tuple(np.zeros(2) for _ in range(CHECK_SERIES)),
        series=(
            viser.uplot.Series(label="t (s)"),
            viser.uplot.Series(label="3-D clearance (mm)", stroke=CHART_CLEARANCE, width=2),
            viser.uplot.Series(label="margin (mm)", stroke=CHART_MARK, width=1.5, dash=(6.0, 4.0)),
        ),
        scales={"x": viser.uplot.Scale(time=False, auto=True), "y": viser.uplot.Scale(auto=True)},
        axes=(
            viser.uplot.Axis(label="time along the motion (s)", size=40, gap=3),
            viser.uplot.Axis(label="clearance (mm)", size=48, labelSize=16),
        ),
        title="3-D check over time",
        height=220,
        padding=(14, 4, 0, 2),
        visible=False,
    )


def build(
    server: viser.ViserServer,
    scene: Scene,
    scene_names: list[str],
    scene_name: str,
    upload_hint: str = "",
) -> Handles:
    """Create every folder of the panel, in order, with the scene's values."""
    gui = server.gui
    with gui.add_folder("Scene", order=ORDER_SCENE):
        title = gui.add_html(title_html(scene_name))
        scene_dd = gui.add_dropdown("Scene", scene_names, initial_value=scene_name)
        camera = gui.add_button_group(
            "Camera",
            CAMERA_VIEWS,
            hint="face the working plane; look in from the box's open front; see the "
            "whole robot and its rail",
        )
    editor = build_editor(gui, upload_hint)
    weights = build_weights(gui, scene)
    with gui.add_folder("Planner", order=ORDER_PLANNER):
        method = gui.add_dropdown("Method", METHODS, initial_value=scene.cost.method)
        connectivity = gui.add_dropdown(
            "Connectivity", CONNECTIVITY_OPTIONS, initial_value=str(scene.search.connectivity)
        )
        eps = scene.search.heuristic_weight
        epsilon = gui.add_slider(
            "Heuristic weight ε",
            min=_around(EPSILON_RANGE, eps)[0],
            max=_around(EPSILON_RANGE, eps)[1],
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
            min=int(_around(GRID_RANGE, nx)[0]),
            max=int(_around(GRID_RANGE, nx)[1]),
            step=1,
            initial_value=nx,
            hint="cells along x; z keeps the scene's aspect ratio (at most 4,000,000 cells)",
        )
    with gui.add_folder("Start / goal", order=ORDER_ENDS):
        pick_start = gui.add_button("Pick start", color="green")
        pick_goal = gui.add_button("Pick goal", color="yellow")
        endpoints = gui.add_markdown("")
    escape = gui.add_command(
        "Cancel picking", description="leave pick mode without a change", hotkey="escape"
    )
    with gui.add_folder("Result", order=ORDER_RESULT):
        result = gui.add_markdown("planning...")
        chart = _add_chart(gui)
        path_cell = gui.add_slider(
            "Path cell",
            min=0,
            max=1,
            step=1,
            initial_value=0,
            hint="a cell of the path (0 = start): marked orange on the 3-D path and in the chart",
        )
        check_chart = _add_check_chart(gui)
        pin = gui.add_button("Pin for comparison")
        unpin = gui.add_button("Clear pinned", visible=False)
    with gui.add_folder("Playback", order=ORDER_PLAYBACK):
        motion = gui.add_markdown("")
        play = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
        time_s = gui.add_slider("Time (s)", min=0.0, max=1.0, step=0.01, initial_value=0.0)
        speed = gui.add_slider(
            "Speed", min=SPEED_RANGE[0], max=SPEED_RANGE[1], step=0.1, initial_value=1.0
        )
        loop = gui.add_checkbox("Loop", initial_value=True)
    with gui.add_folder("Export", order=ORDER_EXPORT):
        export_traj = gui.add_button("Export trajectory", icon=viser.Icon.DOWNLOAD)
        export_scene = gui.add_button("Export scene", icon=viser.Icon.DOWNLOAD)
    with gui.add_folder("View", order=ORDER_VIEW, expand_by_default=False):
        show_heat = gui.add_checkbox("Heat map", initial_value=True)
        show_grid = gui.add_checkbox("Grid", initial_value=True)
        show_expanded = gui.add_checkbox("Expanded cells", initial_value=False)
        show_infeasible = gui.add_checkbox("Arm-infeasible cells", initial_value=True)
        show_collision = gui.add_checkbox("Collision geometry", initial_value=False)
        show_pinned = gui.add_checkbox("Pinned path", initial_value=True)
        show_closest = gui.add_checkbox(
            "Closest points",
            initial_value=True,
            hint="during playback: the 3-D check's closest pair at that moment, in red",
        )
        show_slab = gui.add_checkbox(
            "Arm slab",
            initial_value=False,
            hint="the y range the carry arm occupies along the rail: obstacles are cut "
            "over it into what blocks the plane",
        )
        shadows = gui.add_checkbox(
            "Shadows",
            initial_value=False,
            hint="the lights cast shadows; off by default: without a GPU every frame "
            "with them takes about 1.7x as long, and the panel waits for the frames",
        )
    return Handles(
        title=title,
        scene=scene_dd,
        camera=camera,
        editor=editor,
        weights=weights,
        method=method,
        connectivity=connectivity,
        epsilon=epsilon,
        arm=arm,
        grid_n=grid_n,
        pick_start=pick_start,
        pick_goal=pick_goal,
        endpoints=endpoints,
        escape=escape,
        result=result,
        chart=chart,
        path_cell=path_cell,
        check_chart=check_chart,
        pin=pin,
        unpin=unpin,
        motion=motion,
        play=play,
        time_s=time_s,
        speed=speed,
        loop=loop,
        export_traj=export_traj,
        export_scene=export_scene,
        show_heat=show_heat,
        show_grid=show_grid,
        show_expanded=show_expanded,
        show_infeasible=show_infeasible,
        show_collision=show_collision,
        show_pinned=show_pinned,
        show_closest=show_closest,
        show_slab=show_slab,
        shadows=shadows,
    )


def sync_from_scene(h: Handles, scene: Scene) -> None:
    """Put a scene's values into the controls (the caller suppresses the callbacks).

    Every control shows the value in force: sliders widen to hold values beyond their
    range rather than show a clamped one.
    """
    w = h.weights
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
    set_value(h.method, scene.cost.method)
    set_value(h.connectivity, str(scene.search.connectivity))
    show_number(h.epsilon, scene.search.heuristic_weight, EPSILON_RANGE)
    set_value(h.arm, scene.search.arm_constraints)
    show_number(h.grid_n, scene.shape[0], GRID_RANGE)
