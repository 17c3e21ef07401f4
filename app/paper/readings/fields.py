"""The three cost fields (uniform, empirical, the paper's) of a scene at one size."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.errors import SceneError
from app.paper.readings.readings import Reading
from app.planning import cost as costmod
from app.scene import Scene
from app.scene.grid import Grid
from app.scene.shapes import footprint, rasterize


@dataclass(frozen=True)
class Fields:
    """The paper-setting cost fields of one scene at one grid size (no arm constraints:
    obstacle cells are the only blocked cells, as in ``narrowspace experiments``)."""

    shape: tuple[int, int]
    """(nx, nz) cells."""
    start: tuple[int, int]
    """(i, j) cell of the start."""
    goal: tuple[int, int]
    """(i, j) cell of the goal."""
    uniform: np.ndarray
    """(nx, nz) float64 G = 1, inf on obstacles (Experiment 1)."""
    empirical: np.ndarray
    """(nx, nz) float64 hand-set G with G = 0 at start and goal (Experiment 2)."""
    empirical_no_zero: np.ndarray
    """The same without the zeros: start and goal keep their ring value."""
    paper: np.ndarray
    """(nx, nz) float64 G = C / (w_r * Dmin_r), equation (2) (Experiment 3)."""
    C: float
    """The C of equation (2) applied to ``paper``."""
    dmin_nearest: np.ndarray
    """(nx, nz) float64 Manhattan distance in cells to the nearest obstacle."""

    def costs(self, method: str, reading: Reading) -> np.ndarray:
        if method == "uniform":
            return self.uniform
        if method == "empirical":
            return self.empirical if reading.empirical_zero else self.empirical_no_zero
        return self.paper


def obstacle_masks(grid: Grid, scene: Scene) -> np.ndarray:
    """(q, nx, nz) obstacle cells as the paper sees them: the planning plane only (the
    study is of the search; every obstacle blocks, whatever its extent along the rail)."""
    unbounded = (-math.inf, math.inf)
    return rasterize(grid, tuple(footprint(o.shape, unbounded) for o in scene.obstacles))


def method_fields(scene: Scene, size: int | None = None) -> Fields:
    """The three methods' fields of ``scene`` at n x n cells (default: its own grid),
    the same arrays ``narrowspace experiments`` searches. Raises SceneError when the
    start or goal is outside the plane or inside an obstacle at this size."""
    shape = scene.shape if size is None else (size, size)
    grid = Grid(scene.origin_m, scene.size_m, shape)
    masks = obstacle_masks(grid, scene)
    occupied = np.asarray(masks.any(axis=0))
    dmin = costmod.distance_fields(masks)
    nearest = dmin.min(axis=0)
    cells = []
    for key, ep in (("start", scene.start), ("goal", scene.goal)):
        try:
            c = ep.cell_in(grid)
        except ValueError as e:
            raise SceneError(key, str(e)) from None
        if occupied[c]:
            raise SceneError(key, f"cell {c} is inside an obstacle at {shape[0]}x{shape[1]}")
        cells.append(c)
    s, t = cells
    spec = scene.cost
    try:
        emp = [
            costmod.empirical_cost(
                nearest, occupied, s, t, spec.rings, spec.empirical_grid, zero_endpoints=z
            ).G
            for z in (True, False)
        ]
    except ValueError as e:
        raise SceneError("cost.empirical.grid", str(e)) from None
    paper = costmod.paper_cost(dmin, scene.weights, occupied, spec.C, spec.combine)
    assert paper.C_used is not None
    return Fields(
        shape, s, t, costmod.uniform_cost(occupied).G, emp[0], emp[1], paper.G,
        paper.C_used, nearest,
    )  # fmt: skip
