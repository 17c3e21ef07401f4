"""The Weights folder's legend and the heat map's colour bar, as HTML (no viser)."""

from __future__ import annotations

import html

import numpy as np

from app.scene import Scene
from app.ui.heat import HeatScale, ramp_rgb
from app.ui.palette import (
    CUP_PATH_COLOUR,
    GOAL_COLOUR,
    INFEASIBLE_COLOUR,
    PATH_COLOUR,
    PINNED_COLOUR,
    START_COLOUR,
    hex_colour,
    obstacle_colour,
)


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
