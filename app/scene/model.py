"""The scene model: frozen dataclasses, each field declaring its scene-file key once
(:func:`app.scene.fields.key`; the plain ``search`` and ``trajectory`` sections are
:mod:`app.scene.settings`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from app.scene import checks
from app.scene.fields import exported as exported  # callers import the key helpers from here
from app.scene.fields import key
from app.scene.fields import yaml_fields as yaml_fields
from app.scene.fields import yaml_keys as yaml_keys
from app.scene.grid import Grid
from app.scene.moving import MovingArm
from app.scene.payload import Payload
from app.scene.settings import SearchSpec, TrajectorySpec
from app.scene.shapes import Shape
from app.scene.task import TaskStep
from app.scene.weld import Weld

METHODS = ("paper", "uniform", "empirical")
"""The cost methods a scene may name (app.planning.cost.COST_METHODS implements them)."""
COMBINES = ("max", "sum")
WEIGHTINGS = ("divide", "multiply")
"""How omega_r enters G: ``divide`` is equation (2), ``multiply`` the opposite reading."""
# A 2000 x 2000 grid already needs ~1 GB across cost field, distance fields, search
# arrays and the arm feasibility map; beyond it a laptop starts swapping.
MAX_CELLS = 4_000_000
DEFAULT_RINGS = (8.0, 4.0, 2.0)


def base_dir_of(source: str) -> Path:
    """The folder a scene's mesh paths are relative to: its file's, else the cwd."""
    p = Path(source)
    return p.resolve().parent if p.is_file() or p.suffix in (".yaml", ".yml") else Path.cwd()


@dataclass(frozen=True)
class Obstacle:
    """One obstacle r of the paper: a named shape with a weight."""

    name: str = field(metadata=key("name"))
    """Shown in the UI and used as the key of the weight in exports (default: its
    place in the list, ``obstacle 3``)."""
    shape: Shape = field(metadata=key(""))
    """A rectangle, polygon or mesh (see :mod:`app.scene.shapes`), metres, world frame;
    written in its kind's own keys."""
    weight: float = field(default=1.0, metadata=key("weight", checks.positive))
    """omega_r of equation (2), > 0."""


CELL_SUFFIX = "_cell"
"""``start_cell`` / ``goal_cell``: an endpoint written as a cell rather than in metres."""


@dataclass(frozen=True)
class Endpoint:
    """A start or goal, given either in metres or as a cell (exactly one is set)."""

    xz_m: tuple[float, float] | None = None
    cell: tuple[int, int] | None = None

    def cell_in(self, grid: Grid) -> tuple[int, int]:
        """The grid cell of this endpoint (raises ValueError when outside the grid)."""
        if self.cell is not None:
            i, j = self.cell
            if not (0 <= i < grid.shape[0] and 0 <= j < grid.shape[1]):
                raise ValueError(
                    f"cell {self.cell} is outside the {grid.shape[0]}x{grid.shape[1]} grid"
                )
            return (i, j)
        assert self.xz_m is not None
        return grid.cell_of(self.xz_m)

    def yaml_key(self, kind: str) -> str:
        """The scene key it was written with: ``start`` / ``goal`` or ``*_cell``."""
        return kind if self.xz_m is not None else f"{kind}{CELL_SUFFIX}"

    def to_yaml(self) -> list[float] | list[int]:
        return list(self.cell) if self.cell is not None else list(self.xz_m or ())


@dataclass(frozen=True)
class CostSpec:
    """How G(i, j) is built (paper section 4.1 and the three experiments of 4.2)."""

    method: Literal["paper", "uniform", "empirical"] = field(
        default="paper", metadata=key("method", checks.one_of(METHODS), export="method")
    )
    C: float | None = field(
        default=None,
        metadata=key("C", checks.auto_or_positive, dump=lambda c: "auto" if c is None else c),
    )
    """The adjustment parameter of equation (2); None = auto (smallest C with min G = 1)."""
    combine: Literal["max", "sum"] = field(
        default="max", metadata=key("combine", checks.one_of(COMBINES), export="combine")
    )
    """max: G = C / min_r(w_r Dmin_r) (equation 2 for the nearest-weighted obstacle); sum."""
    rings: tuple[float, ...] | None = field(default=DEFAULT_RINGS, metadata=key("empirical.rings"))
    """Empirical G at distance 1, 2, ... from the nearest obstacle; 1 beyond."""
    empirical_grid: tuple[tuple[float, ...], ...] | None = field(
        default=None, metadata=key("empirical.grid")
    )
    """Empirical G written as seen: nz rows of nx values, first row = top (highest z)."""
    weighting: Literal["divide", "multiply"] = field(
        default="divide",
        metadata=key("weighting", checks.one_of(WEIGHTINGS), export="weighting"),
    )
    """How omega_r enters the paper's G. divide: C / (w_r Dmin_r), equation (2), where a
    larger weight makes the obstacle's cells cheaper; multiply: C w_r / Dmin_r, the
    paper's words ("set according to the possibility of collision"): larger keeps away."""


@dataclass(frozen=True)
class Scene:
    """A validated scene. Build it with :func:`load_scene` or :func:`parse_scene`."""

    name: str = field(metadata=key("name"))
    origin_m: tuple[float, float] = field(metadata=key("plane.origin"))
    """(x, z) of the lower-left corner of cell (0, 0), metres."""
    size_m: tuple[float, float] = field(metadata=key("plane.size"))
    """(width along x, height along z) of the planning plane, metres."""
    plane_y_m: float = field(metadata=key("plane.rail"))
    """y of the working plane along the rail (the carry arm's rail position), metres."""
    shape: tuple[int, int] = field(metadata=key("grid", export="grid"))
    """(nx, nz): cells along x (index i) and along z (index j)."""
    obstacles: tuple[Obstacle, ...] = field(metadata=key("obstacles"))
    start: Endpoint = field(metadata=key("start"))
    """Written as ``start: [x, z]`` or ``start_cell: [i, j]``."""
    goal: Endpoint = field(metadata=key("goal"))
    cost: CostSpec = field(default_factory=CostSpec, metadata=key("cost"))
    search: SearchSpec = field(default_factory=SearchSpec, metadata=key("search"))
    trajectory: TrajectorySpec = field(default_factory=TrajectorySpec, metadata=key("trajectory"))
    source: str = "<scene>"
    """Where the scene came from, for messages only (not in the file)."""
    payload: Payload | None = field(default=None, metadata=key("payload"))
    """The part the suction cup holds (:mod:`app.scene.payload`); None = the empty cup."""
    weld: Weld = field(default_factory=Weld, metadata=key("weld"))
    """The seams the weld gun follows and its torch angle (:mod:`app.scene.weld`);
    ``Weld()`` = no welding."""
    task: tuple[TaskStep, ...] = field(default=(), metadata=key("task"))
    """Steps from ``start`` (:mod:`app.scene.task`); () = the plain start -> goal move."""
    cup_touches: str | None = None
    """Set by a task's step, not by a file: the obstacle (the part it picks or has just
    placed) the cup link alone may touch, as MoveIt's touch links."""
    moving: MovingArm = MovingArm()
    """Set by a job's step, not by a file: the arm that moves, its tool angle and the
    pose the other arm holds (:mod:`app.scene.moving`); the default moves the carry arm."""

    @property
    def grid(self) -> Grid:
        return Grid(self.origin_m, self.size_m, self.shape)

    @property
    def base_dir(self) -> Path:
        """The folder mesh paths are relative to: the scene file's (else the cwd)."""
        return base_dir_of(self.source)

    @property
    def weights(self) -> np.ndarray:
        """(q,) float64 omega_r."""
        return np.array([o.weight for o in self.obstacles], dtype=np.float64)
