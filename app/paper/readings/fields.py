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
from app.scene.shapes import rasterize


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
    by_method: dict[str, np.ndarray]
    """(nx, nz) float64 G of every method of COST_METHODS, inf on obstacles."""
    without_endpoints: dict[str, np.ndarray]
    """The same of each method whose G depends on the start and goal, built without
    that (the empirical field with no G = 0 there: start and goal keep their ring value)."""
    C: float
    """The C of equation (2) applied to ``paper``."""
    dmin_nearest: np.ndarray
    """(nx, nz) float64 Manhattan distance in cells to the nearest obstacle."""

    @property
    def uniform(self) -> np.ndarray:
        """G = 1, inf on obstacles (Experiment 1)."""
        return self.by_method["uniform"]

    @property
    def empirical(self) -> np.ndarray:
        """Hand-set G with G = 0 at start and goal (Experiment 2)."""
        return self.by_method["empirical"]

    @property
    def paper(self) -> np.ndarray:
        """G = C / (w_r * Dmin_r), equation (2) (Experiment 3)."""
        return self.by_method["paper"]

    def costs(self, method: str, reading: Reading) -> np.ndarray:
        """The field a reading searches: the paper's G = 0 at the endpoints only when
        the reading keeps it (``empirical_zero``)."""
        if not reading.empirical_zero and method in self.without_endpoints:
            return self.without_endpoints[method]
        return self.by_method[method]


def obstacle_masks(grid: Grid, scene: Scene) -> np.ndarray:
    """(q, nx, nz) obstacle cells as the paper sees them: the planning plane only (the
    study is of the search; every obstacle blocks, whatever its extent along the rail)."""
    unbounded = (-math.inf, math.inf)
    return rasterize(grid, tuple(o.shape.footprint(unbounded) for o in scene.obstacles))


@dataclass(frozen=True)
class _Distances:
    occupied: np.ndarray
    dmin: np.ndarray
    dmin_nearest: np.ndarray


def method_fields(scene: Scene, size: int | None = None) -> Fields:
    """Every method's field of ``scene`` at n x n cells (default: its own grid), the
    same arrays ``narrowspace experiments`` searches. Raises SceneError when the start
    or goal is outside the plane or inside an obstacle at this size."""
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
    dist = _Distances(occupied, dmin, nearest)
    built: dict[str, costmod.CostField] = {}
    bare: dict[str, np.ndarray] = {}
    try:
        for name, m in costmod.COST_METHODS.items():
            built[name] = m.build(scene.cost, scene.weights, dist, (s, t))
            if m.uses_endpoints:
                bare[name] = m.build(scene.cost, scene.weights, dist, None).G
    except ValueError as e:
        raise SceneError("cost.empirical.grid", str(e)) from None
    C = built["paper"].C_used
    assert C is not None
    return Fields(shape, s, t, {k: f.G for k, f in built.items()}, bare, C, nearest)
