"""The Editor's edits of the scene document, pure: no viser, no app.

Each works on the YAML mapping (an obstacle's entry, a rect list) in the format's own
keys, rounding metres to :data:`DIGITS` decimals so that edited files stay tidy; the app
parses and checks the result like any other edit.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

import numpy as np

from app.scene.shapes import kind_of_entry

if TYPE_CHECKING:
    from app.scene import Scene

NEW_RECT_FRACTION = 0.08
"""Side of an added rectangle, as a fraction of the plane's smaller side (at least two
cells)."""
NEW_RECT_DEPTH_M = 0.3
"""An added rectangle's depth either side of the plane (as the product box's walls)."""
DIGITS = 6
"""Metres are written with this many decimals (a micrometre): edited files stay tidy."""
CORNERS = ((0, 1), (2, 1), (2, 3), (0, 3))
"""Corner k of ``rect: [xmin, zmin, xmax, zmax]`` as indices (x, z) into the rect:
lower left, lower right, upper right, upper left."""


def metres(v: float) -> float:
    """A length as written into the document (rounded to DIGITS decimals)."""
    return round(float(v), DIGITS)


def box_text(v: float) -> str:
    """A number as its text box shows it (shortest form that reads back the same)."""
    return f"{float(v):.10g}"


def finite(v: Any) -> float:
    """A box's value as a float (NaN when it is not a number: the schema refuses it)."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def move_entry(entry: dict[str, Any], dx: float, dz: float) -> None:
    """Move one obstacle's document entry by (dx, dz) metres in the plane, in its own
    keys (a rect's corners, a polygon's vertices, a mesh's ``pose.xyz``: its kind's
    :meth:`~app.scene.shapes.ShapeKind.move_entry`), written in metres to DIGITS."""
    shape = kind_of_entry(entry)
    if shape is None:
        raise ValueError(f"not an obstacle entry of a known kind: {sorted(entry)}")
    shape.move_entry(entry, dx, dz, metres)


def with_corner(rect: list[float], k: int, x: float, z: float) -> list[float]:
    """``rect`` with its corner k (see CORNERS) at (x, z) and the opposite corner kept;
    a corner dragged past the opposite one swaps sides rather than fail."""
    ix, iz = CORNERS[k]
    ox, oz = float(rect[2 - ix]), float(rect[4 - iz])
    return [metres(min(x, ox)), metres(min(z, oz)), metres(max(x, ox)), metres(max(z, oz))]


def corner_points(rect: tuple[float, float, float, float]) -> list[tuple[float, float]]:
    """The rectangle's corners (x, z), in the order of CORNERS."""
    return [(rect[ix], rect[iz]) for ix, iz in CORNERS]


def free_square(
    scene: Scene, occupied: np.ndarray, avoid: np.ndarray | None = None
) -> list[float] | None:
    """``rect`` of a square of about NEW_RECT_FRACTION of the plane, on whole cells that
    are free, one cell away from every obstacle, the start, the goal and the ``avoid``
    cells ((k, 2) cell indices: the current path), as near the plane's centre as there
    is room; None when there is no such room."""
    return next(free_squares(scene, occupied, avoid), None)


def free_squares(
    scene: Scene, occupied: np.ndarray, avoid: np.ndarray | None = None
) -> Iterator[list[float]]:
    """Every such square (see :func:`free_square`), nearest the plane's centre first."""
    g = scene.grid
    nx, nz = g.shape
    side = max(2, round(NEW_RECT_FRACTION * min(g.size_m) / min(g.dx, g.dz)))
    if side + 2 > min(nx, nz):
        return
    bad = np.array(occupied, dtype=bool)
    for ep in (scene.start, scene.goal):
        bad[ep.cell_in(g)] = True
    if avoid is not None and len(avoid):
        cells = np.asarray(avoid, dtype=np.int64).reshape(-1, 2)
        bad[cells[:, 0], cells[:, 1]] = True
    # One cell of room around: a cell is bad when any neighbour is.
    pad = np.pad(bad, 1)
    grown = np.zeros_like(bad)
    for di in (0, 1, 2):
        for dj in (0, 1, 2):
            grown |= pad[di : di + nx, dj : dj + nz]
    s = np.pad(np.cumsum(np.cumsum(grown, axis=0), axis=1), ((1, 0), (1, 0)))
    window = s[side:, side:] - s[:-side, side:] - s[side:, :-side] + s[:-side, :-side]
    ok = np.argwhere(window == 0)
    centre = (np.array([nx, nz]) - side) / 2
    (x0, _), (z0, _) = g.x_range, g.z_range
    for i, j in ok[np.argsort(np.abs(ok - centre).sum(axis=1), kind="stable")]:
        yield [
            metres(x0 + i * g.dx),
            metres(z0 + j * g.dz),
            metres(x0 + (i + side) * g.dx),
            metres(z0 + (j + side) * g.dz),
        ]


def default_depth(plane_y_m: float) -> tuple[float, float]:
    """The depth along the rail of an added rectangle (and of a depth ticked on)."""
    return (metres(plane_y_m - NEW_RECT_DEPTH_M), metres(plane_y_m + NEW_RECT_DEPTH_M))


def new_name(taken: set[str], stem: str = "rectangle") -> str:
    """``"<stem> n"`` with the smallest n not in ``taken``."""
    n = 1
    while f"{stem} {n}" in taken:
        n += 1
    return f"{stem} {n}"
