"""The Result room: the metrics table, the chart along the path, and a pinned plan.

*Pin for comparison* keeps the current plan: its path stays drawn in grey and its
metrics get a second column, until *Clear pinned* or a scene switch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import viser
import viser.uplot

from app.ui.context import Room
from app.ui.controls import ORDER_RESULT, on_value, set_value
from app.ui.job import checks_markdown, segments_of
from app.ui.palette import MARK_COLOUR, PINNED_COLOUR, hex_colour

if TYPE_CHECKING:
    from app.planning.planner import Plan
    from app.ui.context import Context
    from app.ui.state import Outcome


def _fmt(v: float | None, spec: str, unit: str = "") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:{spec}}{unit}"


def metrics(plan: Plan) -> dict[str, str]:
    """The Result panel's rows for one plan (label -> text)."""
    traj = plan.trajectory
    clr = None if traj is None else float(traj.min_clearance_m)
    return {
        "expansions": "…" if plan.expansions_pending else f"{plan.expansions}",
        "path cells": f"{len(plan.path_cells)}",
        "length": _fmt(plan.path_length_m, ".3f", " m"),
        "cost": _fmt(plan.path_cost, ".4g"),
        "arm clearance (plane model)": _fmt(None if clr is None else clr * 1e3, ".1f", " mm"),
        "3-D check (coal)": check_text(plan),
        "plan time": _fmt(plan.plan_time_s * 1e3, ".1f", " ms"),
    }


def costed_apart(pinned: Plan, current: Plan) -> str:
    """A note when the pinned and the current plan's costs come from different cost
    fields (another C, method, weighting, combine or weights): their costs side by side
    are then not a comparison of paths."""
    a, b = pinned.scene.cost, current.scene.cost
    what = []
    if a.method != b.method:
        what.append(f"method {a.method} → {b.method}")
    if pinned.C_used != current.C_used and pinned.C_used is not None and current.C_used is not None:
        what.append(f"C {pinned.C_used:.4g} → {current.C_used:.4g}")
    if (a.combine, a.weighting) != (b.combine, b.weighting):
        what.append("combine / weighting")
    if [o.weight for o in pinned.scene.obstacles] != [o.weight for o in current.scene.obstacles]:
        what.append("weights")
    if not what:
        return ""
    return (
        f"\n\n_pinned and current costs come from different cost fields ({', '.join(what)}):"
        " compare their lengths and clearances, not their costs_"
    )


def snapped_note(plan: Plan) -> str:
    """Where the motion does not end at the requested start or goal point (the point is
    not reachable clear, so its cell's centre was used): by how much."""
    parts = [
        f"the motion {verb} {d * 1e3:.1f} mm from the requested {what} (its cell's centre)"
        for what, verb, d in zip(
            ("start", "goal"), ("starts", "ends"), plan.endpoint_offsets_m, strict=True
        )
        if d > 0
    ]
    return "".join(f"\n\n{s}" for s in parts)


def check_text(plan: Plan) -> str:
    """The 3-D check in a few words: its clearance, the closest pair and when, or that
    it is still running, or what it refused."""
    c = plan.certificate
    if c is None:
        return "–" if plan.trajectory is None else "checking…"
    a, b = c.pair
    where = f"{a} – {b} at {c.at_time_s:.2f} s"
    d = c.min_clearance_m * 1e3
    if c.ok:
        return f"✓ {d:.1f} mm, {where}"
    return f"✗ refused: {'overlap ' + format(-d, '.1f') if d < 0 else format(d, '.1f')} mm, {where}"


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


@dataclass
class ResultHandles:
    """The Result folder."""

    result: viser.GuiMarkdownHandle
    chart: viser.GuiUplotHandle
    path_cell: viser.GuiSliderHandle[int]
    """Picks a cell of the path (index from the start): marked in 3-D and in the chart,
    where viser's chart sends no hover to the server."""
    check_chart: viser.GuiUplotHandle
    """The 3-D check: whole-robot clearance over the motion's time, with the margin."""
    pin: viser.GuiButtonHandle
    unpin: viser.GuiButtonHandle


def build_results(gui: viser.GuiApi) -> ResultHandles:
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
    return ResultHandles(result, chart, path_cell, check_chart, pin, unpin)


class Results(Room):
    """What the Result folder shows about the current plan, and the pinned one."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self.handles: ResultHandles | None = None
        self.pinned: Plan | None = None
        """The plan pinned for comparison, or None."""
        self.compiled: tuple[int, int] | None = None
        """(request id, kernels) of a plan that compiled numba kernels (a first run)."""
        self.marked = False
        """The Path cell slider was used: its cell is marked (not before, so that no
        mark sits on the start marker of a fresh plan)."""
        self._mark_xz: np.ndarray | None = None
        """Where the marked cell is in the plane (a new path keeps the mark there)."""
        self._mark_plan: Plan | None = None
        """The plan ``_mark_xz`` was taken on."""
        self.failure: str | None = None
        """Why the newest change was not planned (an internal error) while the previous
        plan stays on screen; None once a change plans again."""

    def _handles(self) -> ResultHandles:
        assert self.handles is not None, "results before the GUI was built"
        return self.handles

    def build(self, gui: viser.GuiApi) -> None:
        h = self.handles = build_results(gui)
        on_value(self.ctx, h.path_cell, lambda v, c: self.pick_cell(int(v)))
        h.pin.on_click(lambda e: self.pin())
        h.unpin.on_click(lambda e: self.unpin())

    def show_panel(self, outcome: Outcome, refines: Plan | None) -> None:
        """The table first (the charts and the 3-D mark follow in :meth:`show`)."""
        self.failure = None
        if outcome.compiled:
            self.compiled = (outcome.request_id, outcome.compiled)
        if outcome.plan is None:
            self._handles().result.content = f"**no path**: {outcome.error}"
        else:
            self.show_table()

    def show(self, outcome: Outcome, refines: Plan | None) -> None:
        p = outcome.plan
        if p is None:
            self.show_no_path(outcome.error)
            return
        if refines is None:
            self.show_chart(p)
        self.show_check_chart(p)

    def show_failure(self, error: str) -> None:
        self.failure = error
        self.show_table()

    def option_changed(self, option: str) -> None:
        if option == "pinned":
            # View > Pinned path: the pinned plan in 3-D and in the chart, or in neither
            self.redraw_pinned()
            self.show_chart()

    def show_table(self) -> None:
        """The metrics of the current plan (and the pinned one), with notes below."""
        ctx = self.ctx
        out = ctx.outcome
        if out is None or out.plan is None:
            return
        cur = metrics(out.plan)
        if self.compiled is not None and self.compiled[0] == out.request_id:
            cur["plan time"] += f" (first run: {self.compiled[1]} kernels compiled)"
        pin = metrics(self.pinned) if self.pinned is not None else None
        head = "| | current | pinned |\n|---|---|---|\n" if pin else "| | current |\n|---|---|\n"
        rows = [f"| {k} | {v} | {pin[k]} |" if pin else f"| {k} | {v} |" for k, v in cur.items()]
        note = ""
        p = out.plan
        if p.trajectory is None and p.trajectory_error and ctx.robot_ok:
            note = f"\n\nno arm trajectory: {p.trajectory_error}"
        if p.trajectory is not None:
            note += snapped_note(p)
        if ctx.robot_note:
            note += f"\n\n_{ctx.robot_note}_"
        if self.failure:
            note += f"\n\n**last change not planned** ({self.failure}): previous plan shown"
        if self.pinned is not None:
            note += costed_apart(self.pinned, p)
        if p.task is not None and ctx.robot_ok:  # a job: each motion's own 3-D check
            job = checks_markdown(segments_of(p, ctx.planner.robot))
            note += f"\n\n**Each motion's 3-D check**\n\n{job}" if job else ""
        self._handles().result.content = head + "\n".join(rows) + note

    def show_waiting(self, why: str) -> None:
        """Before the first plan of a scene: say what is taking the time."""
        self._handles().result.content = f"planning... {why}"

    def show_no_path(self, error: str | None) -> None:
        h = self._handles()
        h.result.content = f"**no path**: {error}"
        h.chart.visible = False
        h.check_chart.visible = False
        self.show_mark(None)

    def show_check_chart(self, p: Plan) -> None:
        """The 3-D check's whole-robot clearance over the motion's time, in mm, with the
        margin; hidden until there is a check to show."""
        h = self._handles()
        c = p.certificate
        if c is None or not c.samples or not np.isfinite(c.clearance_m).any():
            h.check_chart.visible = False
            return
        t = np.asarray(c.time_s, dtype=np.float64)
        mm = np.asarray(c.clearance_m, dtype=np.float64) * 1e3
        if len(t) < 2:  # uPlot needs two points
            t, mm = np.array([t[0], t[0] + 1e-3]), np.repeat(mm, 2)
        margin = np.full(len(t), c.margin_m * 1e3)
        finite = mm[np.isfinite(mm)]
        lo = min(0.0, float(finite.min()))
        scales = {
            "x": viser.uplot.Scale(time=False, auto=False, range=(float(t[0]), float(t[-1]))),
            "y": viser.uplot.Scale(auto=False, range=(lo, _nice_ceil(finite, margin))),
        }
        _set_chart(h.check_chart, scales, (t, mm, margin))
        verdict = "clear" if c.ok else "REFUSED"
        h.check_chart.title = (
            f"3-D check over time: {verdict}, min {c.min_clearance_m * 1e3:.1f} mm "
            f"({c.samples} samples)"
        )
        h.check_chart.visible = True

    def show_chart(self, p: Plan | None = None) -> None:
        """G and the distance to the nearest obstacle (cells) at each cell of the path,
        the pinned plan's dashed beside them, and the picked path cell."""
        h = self._handles()
        if p is None:
            out = self.ctx.outcome
            if out is None or out.plan is None:
                return
            p = out.plan
        g, clr = _along(p)
        shown = self.pinned is not None and self.ctx.showing("pinned")  # View > Pinned path
        pg, pclr = _along(self.pinned) if shown and self.pinned else (np.zeros(0),) * 2
        n = max(len(g), len(pg), 2)  # uPlot needs two points
        k = self.picked_cell(p)
        mark = np.full(n, np.nan)
        if self.marked:
            mark[k] = g[k]
        # NaN is a gap for uPlot (the shorter path ends early; one point for the mark),
        # but poisons its automatic ranges: every range is set here instead. (An automatic
        # x range also went wrong on its own: viser 1.1.1 keeps the old chart's relative
        # x zoom when new scales rebuild it, and showed 0 to 80 for a 29-cell path.)
        scales = {
            "x": viser.uplot.Scale(time=False, auto=False, range=(0.0, float(n - 1))),
            "G": viser.uplot.Scale(auto=False, range=(0.0, _nice_ceil(g, pg))),
            "clr": viser.uplot.Scale(auto=False, range=(0.0, _nice_ceil(clr, pclr) + 1.0)),
        }
        data = (
            np.arange(n, dtype=np.float64),
            _padded(g, n),
            _padded(clr, n),
            _padded(pg, n),
            _padded(pclr, n),
            mark,
        )
        _set_chart(h.chart, scales, data)
        pinned = f", pinned {len(pg)}" if shown else ""
        h.chart.title = f"Along the path ({len(g)} cells{pinned})"
        h.chart.visible = True
        with self.ctx.quiet():
            h.path_cell.max = max(1, len(g) - 1)
            set_value(h.path_cell, k)
        self.show_mark(p)

    def picked_cell(self, p: Plan) -> int:
        """The path cell picked with the Path cell slider, within this path. A new path
        (a grid or an edit changed it) keeps the mark where it was in the plane, on the
        nearest cell of the new path, rather than its index (which clamps onto the goal
        of a shorter path and hides it)."""
        n = len(p.path_cells)
        k = int(np.clip(self._handles().path_cell.value, 0, n - 1))
        xz = self._mark_xz
        if self.marked and xz is not None and p is not self._mark_plan:
            d = np.linalg.norm(p.path_xz_m - xz, axis=1)
            k = int(np.argmin(d))
        if self.marked:
            self._mark_plan, self._mark_xz = p, p.path_xz_m[k].copy()
        return k

    def pick_cell(self, k: int) -> None:
        """The Path cell slider: mark cell ``k`` of the current path."""
        with self.ctx.lock, self.ctx.server.atomic():
            self.marked = True
            self._mark_xz = None  # the slider's own value decides
            self.show_chart()

    def show_mark(self, p: Plan | None) -> None:
        view = self.ctx.view
        if view is None:
            return
        if p is None:
            view.show_mark(None)
            return
        k = self.picked_cell(p)
        view.show_mark(p.path_xz_m[k] if self.marked else None)

    def pin(self) -> None:
        """Pin for comparison: keep the current plan's path and metrics on screen."""
        ctx = self.ctx
        with ctx.lock:
            out = ctx.outcome
            if out is None or out.plan is None:
                return
            self.pinned = out.plan
            with ctx.server.atomic():
                self._handles().unpin.visible = True
                self.redraw_pinned()
                self.show_table()
                self.show_chart()

    def unpin(self) -> None:
        ctx = self.ctx
        with ctx.lock:
            self.pinned = None
            with ctx.server.atomic():
                self._handles().unpin.visible = False
                self.redraw_pinned()
                self.show_table()
                self.show_chart()

    def reset(self) -> None:
        """A new scene: nothing pinned, no failure, "planning..." until its first plan."""
        h = self._handles()
        self.pinned = None
        self.failure = None
        self.marked = False
        self._mark_xz = None
        with self.ctx.quiet():  # the box and the (hidden) mark agree: no cell
            set_value(h.path_cell, 0)
        h.unpin.visible = False
        h.result.content = "planning..."

    def redraw_pinned(self) -> None:
        view = self.ctx.view
        assert view is not None
        xz = None
        if self.pinned is not None and self.ctx.showing("pinned"):
            xz = self.pinned.path_xz_m
        view.show_path("pinned", xz, PINNED_COLOUR)


def _set_chart(
    chart: viser.GuiUplotHandle, scales: dict[str, viser.uplot.Scale], data: tuple[np.ndarray, ...]
) -> None:
    """Give a chart new scales and data, sending only what differs from what it has.

    viser 1.1.1 compares a new GUI value with the old one only when it hashes: a dict
    of scales or a tuple of arrays is sent again even when equal, and new scales make
    the page rebuild the whole uPlot chart."""
    if chart.scales != scales:
        chart.scales = scales
    old = chart.data
    same = len(old) == len(data) and all(
        np.shape(a) == np.shape(b) and np.array_equal(a, b, equal_nan=True)
        for a, b in zip(old, data, strict=True)
    )
    if not same:
        chart.data = data


def _along(p: Plan) -> tuple[np.ndarray, np.ndarray]:
    """(G, clearance in cells) at each cell of a plan's path, start first."""
    path = p.path_cells
    g = np.asarray(p.cost_field[path[:, 0], path[:, 1]], dtype=np.float64)
    clr = np.asarray(p.geometry.dmin_nearest[path[:, 0], path[:, 1]], dtype=np.float64)
    return g, clr


def _nice_ceil(*arrays: np.ndarray) -> float:
    """A round number at or above the largest finite value (1 if there is none)."""
    vals = np.concatenate([np.asarray(a, dtype=np.float64).ravel() for a in arrays])
    vals = vals[np.isfinite(vals)]
    top = float(vals.max()) if len(vals) else 1.0
    if top <= 0:
        return 1.0
    e = 10.0 ** np.floor(np.log10(top))
    return float(next(m * e for m in (1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10) if m * e >= top))


def _padded(a: np.ndarray, n: int) -> np.ndarray:
    out = np.full(n, np.nan)
    out[: len(a)] = a
    return out
