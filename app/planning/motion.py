"""The arm's motion along a searched path: the timed trajectory whose swept clearance
holds ``search.arm_margin``, and the repairs that get one.

The feasibility map vouches only for cell centres, so the motion between two cells is
checked swept; where it comes too close, the cell nearest that point leaves the search
and A* runs again. The planner owns the caches (collision model, feasibility map, timed
motions) and passes them in as callables, so this module keeps no state.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from app.errors import IkError, NoPathError, TrajectoryError
from app.planning.search import SearchResult
from app.scene import Scene
from app.scene.grid import Grid

# The robot modules are imported lazily, as in the planner: the paper's experiments
# (arm constraints off) never ask for a motion.
if TYPE_CHECKING:
    from app.motion.collision import CollisionModel, FeasibilityMap, SweptClearance
    from app.motion.trajectory import Trajectory

Cell = tuple[int, int]
Search = Callable[[Scene, np.ndarray, Cell, Cell], SearchResult]
"""A* on a cost array between two cells (the planner's, with its error words)."""
Timed = Callable[[Scene, SearchResult], "tuple[Trajectory, tuple[float, float]]"]
"""The (cached) timed motion along a search's path and its endpoint offsets."""

MAX_REPAIRS = 25
"""How many cells the planner takes out of the search, one per failed swept check,
before it says there is no path that keeps the margin."""


def follow_path(
    scene: Scene,
    result: SearchResult,
    costs: np.ndarray,
    must: bool,
    *,
    collision_model: Callable[[Scene], CollisionModel],
    feasibility: Callable[[Scene], FeasibilityMap],
    search: Search,
    timed: Timed,
) -> tuple[
    Trajectory | None,
    str | None,
    tuple[float, float],
    SearchResult,
    tuple[Cell, ...],
]:
    """(trajectory, why none, endpoint offsets, the search it follows, repaired
    cells): the timed motion, whose swept clearance holds the margin.

    The motion ends at the requested start and goal points when they are reachable
    and clear, else at their cells' centres. ``must`` (arm constraints on): when the
    swept motion between two cells comes closer than ``search.arm_margin`` (the map
    only vouches for cell centres), the cell nearest that point leaves the search
    and A* runs again, up to MAX_REPAIRS times; no motion below the margin is ever
    returned. Otherwise (the paper's setting) the path stands and the trajectory is
    reported missing.
    """
    from app.motion.kinematics import cup_xyz

    margin = scene.search.arm_margin_m
    repaired: list[Cell] = []
    extra = costs
    last = ""
    one_branch = False
    ends = (
        (int(result.path[0][0]), int(result.path[0][1])),
        (int(result.path[-1][0]), int(result.path[-1][1])),
    )
    for _ in range(MAX_REPAIRS + 1):
        try:
            traj, offsets = timed(scene, result)
        except (IkError, NoPathError, TrajectoryError) as e:
            if must and isinstance(e, IkError) and not one_branch:
                # The cells are reachable, but not all on one elbow branch (the arm
                # would have to flip its elbow on the way): search each branch's
                # own map and keep the cheaper path.
                one_branch = True
                alt = one_branch_search(scene, feasibility(scene), search, extra, ends)
                if alt is None:
                    raise NoPathError(
                        f"no path on one elbow branch from {ends[0]} to {ends[1]} (the "
                        f"arm would have to flip its elbow on the way): {e}"
                    ) from None
                result, extra = alt
                continue
            if must:
                raise
            return (
                None,
                f"no collision-free arm trajectory for this path: {e}",
                (0.0, 0.0),
                result,
                (),
            )
        if clear_of_margin(traj.min_clearance_m, margin):
            return traj, None, offsets, result, tuple(repaired)
        model = collision_model(scene)
        last = distance_words_of(model, traj.sweep, margin)
        if not must:
            return (
                None,
                f"no collision-free arm trajectory for this path: {last}",
                (0.0, 0.0),
                result,
                (),
            )
        cup = cup_xyz(model.arm, traj.sweep.q_at)[[0, 2]]
        cell = _nearest_inner_cell(scene.grid, result.path, cup)
        if cell is None:
            break
        repaired.append(cell)
        extra = np.array(extra)
        extra[cell] = np.inf
        try:
            result = search(scene, extra, *ends)
        except NoPathError:
            break
    raise NoPathError(
        f"no path whose swept arm motion keeps search.arm_margin = {margin * 1000:g} mm: "
        f"{last} (after taking {len(repaired)} cells out); lower search.arm_margin or "
        "move the start or goal"
    )


def one_branch_search(
    scene: Scene,
    fm: FeasibilityMap,
    search: Search,
    costs: np.ndarray,
    ends: tuple[Cell, Cell],
) -> tuple[SearchResult, np.ndarray] | None:
    """The cheaper of the searches restricted to one elbow branch's feasible cells
    (and its costs), or None when neither branch connects start and goal."""
    best: tuple[SearchResult, np.ndarray] | None = None
    for b in range(len(fm.branches)):
        ok = fm.feasible_branch[b]
        if not (ok[ends[0]] and ok[ends[1]]):
            continue
        c = np.where(ok, costs, np.inf)
        try:
            r = search(scene, c, *ends)
        except NoPathError:
            continue
        if best is None or r.cost < best[0].cost:
            best = (r, c)
    return best


def time_motion(
    model: CollisionModel, scene: Scene, result: SearchResult
) -> tuple[Trajectory, tuple[float, float]]:
    """The trajectory along a search's path, through the requested endpoints when
    that motion holds the margin, else through the cells' centres (with how far each
    endpoint then lies from the point asked for)."""
    from app.motion.trajectory import build_trajectory

    centres = scene.grid.centres_of(result.path)
    if len(centres) == 1:
        # start and goal in one cell: the motion still runs from the one to the other
        centres = np.repeat(centres, 2, axis=0)
    exact = centres.copy()
    for k, ep in ((0, scene.start), (-1, scene.goal)):
        if ep.xz_m is not None:
            exact[k] = ep.xz_m
    offsets = tuple(float(np.linalg.norm(exact[k] - centres[k])) for k in (0, -1))
    build = functools.partial(
        build_trajectory,
        model,
        smoothing=scene.trajectory.smoothing,
        max_acceleration=scene.trajectory.max_acceleration,
        branch=scene.moving.branch,
    )
    if any(offsets):
        try:
            traj = build(exact)
            if clear_of_margin(traj.min_clearance_m, scene.search.arm_margin_m):
                return traj, (0.0, 0.0)
        except (IkError, TrajectoryError):
            pass  # the requested point is out of reach or not clear: its cell centre
    return build(centres), offsets  # type: ignore[return-value]


def clear_of_margin(clearance_m: float, margin_m: float) -> bool:
    """The margin rule of the whole package (see app.motion.collision.clear_enough)."""
    from app.motion.collision import clear_enough

    return bool(clear_enough(clearance_m, margin_m))


def distance_words_of(model: CollisionModel, sweep: SweptClearance, margin_m: float) -> str:
    from app.motion.collision import distance_words

    return distance_words(model, sweep.pair, sweep.min_clearance_m, margin_m)


def _nearest_inner_cell(grid: Grid, path: np.ndarray, xz: np.ndarray) -> Cell | None:
    """The path cell (not the start, not the goal) whose centre is nearest xz."""
    if len(path) <= 2:
        return None
    inner = path[1:-1]
    d = np.linalg.norm(grid.centres_of(inner) - xz, axis=1)
    c = inner[int(np.argmin(d))]
    return (int(c[0]), int(c[1]))
