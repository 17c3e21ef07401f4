"""Seeded, jittered variants of the product box, to test how robust a verdict is."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.errors import SceneError
from app.paper.experiments import FIGURE8_SIZES
from app.paper.readings.fields import obstacle_masks
from app.scene import Endpoint, Scene
from app.scene.grid import Grid
from app.scene.shapes import RectShape

JITTER_LATTICE = (20, 20)
"""The paper's grid (Figure 4): jittered boxes are laid out on it, in cells."""


@dataclass(frozen=True)
class BoxLayout:
    """The product box of Figures 2-4 on the 20 x 20 lattice, in cells (i along x, j
    along z, 0-based). Obstacles in the scene's order: outer front side, inner front
    side, back side, ceiling, bottom."""

    bottom_rows: int
    """The bottom fills rows 0 .. bottom_rows - 1, from the outer front side's column on."""
    ceiling_row: int
    """The ceiling fills rows ceiling_row .. 19, from one column before the outer front side."""
    outer_col: int
    """First column of the outer front side."""
    outer_cols: int
    """Thickness of the outer front side, columns."""
    front_gap_cols: int
    """Free columns between the outer and the inner front side."""
    inner_cols: int
    """Thickness of the inner front side, columns."""
    back_cols: int
    """Thickness of the back side, which fills the last columns up to the ceiling."""
    top_gap_rows: int
    """Free rows between the outer front side's top and the ceiling: the gap the cup
    passes through."""
    inner_lower_rows: int
    """How many rows lower the inner front side's top is than the outer's."""
    start: tuple[int, int]
    """In front of the box: a column clear of the outer front side, above the bottom's
    level and below the outer front side's top."""
    goal: tuple[int, int]
    """Inside the box, a column clear of the inner front and the back side, 0-2 rows
    above the bottom."""

    def cells(self) -> tuple[tuple[int, int, int, int], ...]:
        """Inclusive (i_lo, j_lo, i_hi, j_hi) of each obstacle, in the scene's order."""
        nx, nz = JITTER_LATTICE
        b, c0, o0 = self.bottom_rows, self.ceiling_row, self.outer_col
        jo = c0 - 1 - self.top_gap_rows
        i0 = o0 + self.outer_cols + self.front_gap_cols
        return (
            (o0, b, o0 + self.outer_cols - 1, jo),
            (i0, b, i0 + self.inner_cols - 1, jo - self.inner_lower_rows),
            (nx - self.back_cols, b, nx - 1, c0),
            (o0 - 1, c0, nx - 1, nz - 1),
            (o0, 0, nx - 1, b - 1),
        )


# The ranges jittered, inclusive; each contains SHIPPED_LAYOUT's value (the built-in
# product box). The paper's figures show the shape, not the sizes: walls one or two
# cells thick, a gap under the ceiling a few cells high, S in front of the box and D
# low inside it.
JITTER_RANGES: dict[str, tuple[int, int]] = {
    "bottom_rows": (1, 3),
    "ceiling_row": (15, 17),
    "outer_col": (5, 7),
    "outer_cols": (1, 2),
    "front_gap_cols": (1, 3),
    "inner_cols": (1, 2),
    "back_cols": (1, 2),
    "top_gap_rows": (2, 6),
    "inner_lower_rows": (0, 2),
}
SHIPPED_LAYOUT = BoxLayout(2, 16, 6, 1, 2, 1, 1, 4, 1, (2, 6), (15, 3))
"""scenes/product_box.yaml on the 20 x 20 lattice."""


def _endpoint_ranges(
    layout: BoxLayout,
) -> tuple[tuple[int, int], tuple[int, int], tuple[int, int], tuple[int, int]]:
    """Inclusive (start i, start j, goal i, goal j) ranges of a layout (may be empty)."""
    outer, inner, back, _, _ = layout.cells()
    b = layout.bottom_rows
    return (1, outer[0] - 2), (b + 1, outer[3] - 1), (inner[2] + 2, back[0] - 2), (b, b + 2)


def box_scene(scene: Scene, layout: BoxLayout, name: str | None = None) -> Scene:
    """``scene`` (plane, obstacle names and weights, cost spec) with its five
    obstacles, start and goal laid out as ``layout`` on the 20 x 20 lattice, in metres
    (cell edges and centres): it rasterizes to exactly ``layout`` at 20 x 20. The
    shipped scene's rectangles are not all on lattice edges, so it and
    ``box_scene(scene, SHIPPED_LAYOUT)`` agree at 20 x 20 but not at every size."""
    if len(scene.obstacles) != 5:
        raise SceneError(
            "--jitter",
            f"jitters the product box's five obstacles; {scene.name!r} has {len(scene.obstacles)}",
        )
    lat = Grid(scene.origin_m, scene.size_m, JITTER_LATTICE)
    x0, z0 = lat.origin_m
    obstacles = tuple(
        dataclasses.replace(
            ob,
            shape=RectShape(
                (
                    x0 + lo_i * lat.dx,
                    z0 + lo_j * lat.dz,
                    x0 + (hi_i + 1) * lat.dx,
                    z0 + (hi_j + 1) * lat.dz,
                ),
                getattr(ob.shape, "depth_m", None),
            ),  # fmt: skip
        )
        for ob, (lo_i, lo_j, hi_i, hi_j) in zip(scene.obstacles, layout.cells(), strict=True)
    )
    start, goal = lat.centres_of(np.array([layout.start, layout.goal]))
    return dataclasses.replace(
        scene,
        name=name or scene.name,
        obstacles=obstacles,
        start=Endpoint(xz_m=(float(start[0]), float(start[1]))),
        goal=Endpoint(xz_m=(float(goal[0]), float(goal[1]))),
    )


def jittered_scenes(
    scene: Scene, n: int, seed: int = 0, sizes: Sequence[int] = FIGURE8_SIZES
) -> list[Scene]:
    """``n`` seeded variants of the product box: every :class:`BoxLayout` field drawn
    uniformly from ``JITTER_RANGES``, then the start and the goal uniformly from where
    the layout allows them (see :class:`BoxLayout`). A draw is kept only if start and
    goal are free and connected at the scene's own grid and at every size in
    ``sizes``. ``scene`` supplies the plane, the obstacles' names and weights and the
    cost spec (:func:`box_scene`). Raises SceneError when ``scene`` is not a
    five-obstacle box."""
    from scipy import ndimage

    box_scene(scene, SHIPPED_LAYOUT)  # fail fast on a scene that is not a box
    rng = np.random.default_rng(seed)
    check = sorted({scene.shape, *((s, s) for s in sizes)})
    out: list[Scene] = []
    for _ in range(1000 * max(n, 1)):
        if len(out) == n:
            break
        drawn = {k: int(rng.integers(lo, hi + 1)) for k, (lo, hi) in JITTER_RANGES.items()}
        layout = BoxLayout(**drawn, start=(0, 0), goal=(0, 0))
        ranges = _endpoint_ranges(layout)
        if any(lo > hi for lo, hi in ranges):
            continue
        si, sj, gi, gj = (int(rng.integers(lo, hi + 1)) for lo, hi in ranges)
        layout = dataclasses.replace(layout, start=(si, sj), goal=(gi, gj))
        cand = box_scene(scene, layout, f"{scene.name} (jittered {len(out)})")
        if all(_connected(cand, shape, ndimage) for shape in check):
            out.append(cand)
    if len(out) < n:
        raise SceneError("--jitter", f"found only {len(out)} valid jittered scenes of {n}")
    return out


def _connected(scene: Scene, shape: tuple[int, int], ndimage: Any) -> bool:
    """Start and goal free, and in one 4-connected free region, at ``shape``."""
    grid = Grid(scene.origin_m, scene.size_m, shape)
    occupied = np.asarray(obstacle_masks(grid, scene).any(axis=0))
    s, t = scene.start.cell_in(grid), scene.goal.cell_in(grid)
    if occupied[s] or occupied[t]:
        return False
    labels, _ = ndimage.label(~occupied)
    return bool(labels[s] == labels[t])
