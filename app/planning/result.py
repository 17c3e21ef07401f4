"""What a plan is: the geometry it was made on and the Plan the CLI and the app show."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from app.planning.search import SearchResult
from app.scene import Obstacle, Scene
from app.scene.fields import exported
from app.scene.grid import Grid
from app.scene.shapes import Footprint

# The robot modules are imported lazily: the paper's experiments (arm_constraints off)
# must not pay for loading a URDF.
if TYPE_CHECKING:
    from app.motion.certify import Certificate
    from app.motion.trajectory import Trajectory


@dataclass(frozen=True)
class Geometry:
    """Everything that depends only on the grid, the obstacles and the arm's slab."""

    grid: Grid
    footprints: tuple[Footprint, ...]
    """Each obstacle's section in the working plane over the slab (empty: misses it)."""
    slab_m: tuple[float, float]
    """(ymin, ymax) the carry arm's collision geometry occupies along the rail, metres."""
    masks: np.ndarray
    """(q, nx, nz) bool, one conservative rasterization per obstacle."""
    occupied: np.ndarray
    """(nx, nz) bool, any obstacle."""
    dmin: tuple[np.ndarray, ...]
    """Dmin_r of equation (1) in cells: one (nx, nz) float64 array per obstacle (not
    stacked: the obstacles' own cached fields, which at 1000 x 1000 would cost a 40 MB
    copy per geometry; ``np.stack`` them for one (q, nx, nz) array)."""
    dmin_nearest: np.ndarray
    """(nx, nz) float64, min_r Dmin_r: distance to the nearest obstacle in cells."""


@dataclass(frozen=True)
class Plan:
    scene: Scene
    geometry: Geometry
    cost_field: np.ndarray
    """(nx, nz) float64: the method's G, inf on obstacle cells (not on arm-only cells)."""
    C_used: float | None
    """C of equation (2) actually applied (None for uniform / empirical)."""
    feasible: np.ndarray | None
    """(nx, nz) bool arm feasibility map (None when arm constraints are off)."""
    blocked: np.ndarray
    """(nx, nz) bool: the mask the search actually used."""
    start_cell: tuple[int, int]
    goal_cell: tuple[int, int]
    search: SearchResult
    path_length_m: float
    """Length of the polyline through the path's cell centres, metres."""
    min_clearance_cells: float
    """min over the path's cells of the Manhattan distance to the nearest obstacle."""
    trajectory: Trajectory | None
    """The timed arm motion, or None when no arm trajectory could be made."""
    trajectory_error: str | None
    """Why there is no trajectory (arm constraints off and the path is not arm-feasible)."""
    plan_time_s: float
    """Wall time of the whole plan() call, including cached steps' lookups."""
    certificate: Certificate | None = None
    """The 3-D check of the trajectory (None until certified: see Planner.certify); a
    failed one comes with no trajectory."""
    endpoint_offsets_m: tuple[float, float] = (0.0, 0.0)
    """How far the motion's first and last cup positions are from the requested start
    and goal (0 when the motion reaches the point itself; the cell centre's distance
    when the point is not reachable or not clear and the cell centre was used)."""
    repaired_cells: tuple[tuple[int, int], ...] = ()
    """Cells the planner took out of the search because the arm's swept motion through
    them came closer than the margin (see Planner._trajectory)."""
    expansions_pending: bool = False
    """True when the path came from a cached cost-to-go (a start-only change): the path
    and its cost are exact, but ``search.expansions`` / ``search.expanded`` are not the
    A* metrics yet. :meth:`Planner.complete` runs A* to fill them in."""
    task: TaskPlan | None = None
    """The task this plan shows whole (see :func:`app.planning.task.whole_plan`); None
    for a plain move."""

    @property
    def grid(self) -> Grid:
        return self.geometry.grid

    @property
    def path_cells(self) -> np.ndarray:
        """(k, 2) int64 cells of the path, start first."""
        return self.search.path

    @property
    def path_cost(self) -> float:
        return self.search.cost

    @property
    def expansions(self) -> int:
        return self.search.expansions

    @property
    def duration_s(self) -> float:
        """Search time (the paper's "duration time")."""
        return self.search.duration_s

    @property
    def path_xz_m(self) -> np.ndarray:
        """(k, 2) float64 cell centres of the path, metres."""
        return self.grid.centres_of(self.search.path)

    def info(self) -> dict[str, Any]:
        """The ``plan`` block of the trajectory export (JSON-ready)."""
        s = self.scene
        traj = self.trajectory
        # The scene's settings by their declared export names (app.scene.fields.key).
        return {
            **exported(s.cost),
            "weights": {o.name: o.weight for o in s.obstacles},
            "C": self.C_used,
            **exported(s),
            **exported(s.search),
            "start_cell": list(self.start_cell),
            "goal_cell": list(self.goal_cell),
            "path_cells": self.search.path.tolist(),
            "path_cost": self.search.cost,
            "path_length_m": self.path_length_m,
            "expansions": None if self.expansions_pending else self.search.expansions,
            "search_time_s": self.search.duration_s,
            "min_clearance_cells": self.min_clearance_cells,
            "min_clearance_m": None if traj is None else float(traj.min_clearance_m),
            "start_offset_m": self.endpoint_offsets_m[0],
            "goal_offset_m": self.endpoint_offsets_m[1],
            "repaired_cells": [list(c) for c in self.repaired_cells],
        }


@dataclass(frozen=True)
class StepPlan:
    """One planned step of a task."""

    index: int
    """Its place in ``scene.task`` (0 for a plain move)."""
    then: str | None
    """"pick", "place" or None: what happens at its goal."""
    held: bool
    """The part is in the cup during this step's motion."""
    plan: Plan
    """The step's plan (its scene: the step's start, goal, payload and obstacles)."""


@dataclass(frozen=True)
class TaskPlan:
    """Every step of a task, planned and certified, joined end to start."""

    scene: Scene
    steps: tuple[StepPlan, ...]
    plan_time_s: float
    segments: tuple[Segment, ...] = ()
    """A job's every motion in order, both arms (:mod:`app.planning.job`); () for a
    task of the carry arm alone, whose steps are its motions."""


@dataclass(frozen=True)
class Segment:
    """One motion of a job: an arm's in-plane move (the paper's A*), a joint move (a
    slide along the rail, to or from a named state) or a line of the tool (a weld's
    approach, the weld, its retreat). Certified in 3-D."""

    step: int
    """The task step it belongs to (index into ``scene.task``)."""
    kind: str
    """``move`` (A* in the plane), ``slide`` (a joint move that changes the rail),
    ``joint`` (one that does not), ``approach`` / ``weld`` / ``retreat``."""
    group: str
    """The SRDF planning group that moves."""
    joint_names: tuple[str, ...]
    """(4,) its joints."""
    times_s: np.ndarray
    """(n,) from 0."""
    positions: np.ndarray
    """(n, 4)."""
    velocities: np.ndarray
    """(n, 4)."""
    accelerations: np.ndarray
    """(n, 4)."""
    tool_xyz_m: np.ndarray
    """(n, 3) world position of the moving arm's tool frame."""
    other_joints: tuple[tuple[str, float], ...]
    """Every other actuated joint, held at this value throughout."""
    held: bool
    """The part is in the carry arm's cup during this motion."""
    certificate: Certificate
    """The 3-D check it passed."""
    tool_angle_rad: float = 0.0
    """The angle the tool was held at (see :class:`app.scene.moving.MovingArm`)."""
    plan: Plan | None = None
    """The in-plane plan of a ``move`` (its cost field, path, scene)."""
    seam: Any = None
    """The scene's seam a weld step works on (its approach, weld and retreat)."""
    then: str | None = None
    """``pick`` / ``place`` at the end of this motion, or None."""
    part_lies: Obstacle | None = None
    """The part where it lies during this motion (an obstacle), None while it is held
    (or a scene without one)."""
    cup_may_touch: bool = False
    """The carry arm's cup alone may touch ``part_lies`` (it picks it, or has just placed
    it)."""

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])
