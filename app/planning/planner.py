"""plan(scene) -> Plan: the one entry point that the CLI and the browser app call.

Build, then solve: rasterize the obstacles, build the cost field, intersect with the
arm's feasibility map, run weighted A*, then turn the cell path into a timed joint
trajectory. :class:`Planner` keeps what a change does not invalidate (distance fields
for a geometry, the feasibility map for a geometry and rail position), so dragging a
weight slider redoes only the cost field, the search and the trajectory.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable, Sequence
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from app.errors import NoPathError, SceneError
from app.planning import cost as costmod
from app.planning import parts
from app.planning.arms import arm_words, moving_arm
from app.planning.keys import (
    _cost_to_go_key,
    _feasibility_key,
    _field_key,
    _geometry_key,
    _model_key,
    _motion_key,
)
from app.planning.motion import follow_path, time_motion
from app.planning.parts import MAX_MOVED_FOR_UPDATE, Parts, moved_obstacles
from app.planning.result import Geometry, Plan
from app.planning.search import CostToGo, SearchResult, astar, cost_to_go, descend, path_cost
from app.scene import Scene
from app.scene.grid import Grid
from app.scene.moving import MovingArm
from app.scene.payload import held_part, touch_copy
from app.scene.shapes import Shape, rasterize

# The robot modules are imported lazily: the paper's experiments (arm_constraints off)
# must not pay for loading a URDF.
if TYPE_CHECKING:
    from app.motion.certify import Certificate, Certifier
    from app.motion.collision import CollisionModel, FeasibilityMap
    from app.motion.kinematics import Arm
    from app.motion.trajectory import Trajectory
    from app.motion.weld import SeamLine

_T = TypeVar("_T")
_K = TypeVar("_K", bound=Hashable)


def build_geometry(
    grid: Grid,
    shapes: Sequence[Shape],
    slab_m: tuple[float, float],
    free: tuple[int, Sequence[tuple[int, int]]] | None = None,
) -> Geometry:
    """Footprints over the slab, their cells (equation 1's obstacle sets) and Dmin_r.

    ``free``: (obstacle r, cells) that obstacle does not block: the cells the cup
    stands in where it touches the part it picks or has just placed."""
    footprints = tuple(shape.footprint(slab_m) for shape in shapes)
    masks = rasterize(grid, footprints)
    if free is not None:
        for cell in free[1]:
            masks[free[0], cell[0], cell[1]] = False
    dmin = costmod.distance_fields(masks)
    return Geometry(
        grid, footprints, slab_m, masks, np.asarray(masks.any(axis=0)), tuple(dmin),
        np.asarray(dmin.min(axis=0)),
    )  # fmt: skip


def build_cost_field(
    scene: Scene, geom: Geometry, start: tuple[int, int], goal: tuple[int, int]
) -> costmod.CostField:
    """The scene's cost method's G on the geometry (see :data:`costmod.COST_METHODS`)."""
    method = costmod.COST_METHODS[scene.cost.method]
    return method.build(scene.cost, scene.weights, geom, (start, goal))


def _search_inputs(
    scene: Scene,
    geom: Geometry,
    start: tuple[int, int],
    goal: tuple[int, int],
    feasible: np.ndarray | None,
) -> tuple[costmod.CostField, np.ndarray, np.ndarray]:
    """(cost field, blocked mask, search costs: G with inf on blocked cells)."""
    field = build_cost_field(scene, geom, start, goal)
    blocked = geom.occupied.copy() if feasible is None else geom.occupied | ~feasible
    for a in (field.G, blocked):
        a.setflags(write=False)  # shared by every plan made from this cache entry
    costs = np.where(blocked, np.inf, field.G)
    costs.setflags(write=False)
    return field, blocked, costs


class Planner:
    """Plans scenes, caching geometry and arm feasibility across calls. Thread-safe.

    An obstacle moved (the editor's drag) redoes only what the move can change: that
    obstacle's section, rasterization and distance field (the others' are cached by
    their shape), and the feasibility map where the arm can reach the obstacle before
    or after (:func:`app.motion.collision.update_feasibility_map`)."""

    def __init__(self, urdf_path: str | None = None, cache_size: int = 8) -> None:
        self.urdf_path = urdf_path
        self._robot: Arm | None = None
        self._arms: dict[MovingArm, Arm] = {}
        self._lock = threading.Lock()
        self._geoms: OrderedDict[Scene, Geometry] = OrderedDict()
        self._feas: OrderedDict[Scene, FeasibilityMap] = OrderedDict()
        self._models: OrderedDict[Scene, CollisionModel] = OrderedDict()
        self._certifiers: OrderedDict[Scene, Certifier] = OrderedDict()
        self._ctg: OrderedDict[Scene, CostToGo] = OrderedDict()
        self._fields: OrderedDict[Scene, tuple[costmod.CostField, np.ndarray, np.ndarray]] = (
            OrderedDict()
        )
        self._motions: OrderedDict[tuple[Scene, bytes], tuple[Trajectory, tuple[float, float]]] = (
            OrderedDict()
        )
        self._certs: OrderedDict[tuple[Scene, bytes], Certificate] = OrderedDict()
        self._seam_certs: OrderedDict[tuple[Scene, SeamLine], Certifier] = OrderedDict()
        self._job_motions: OrderedDict[Hashable, object] = OrderedDict()
        self._last_ctg_key: Scene | None = None
        self._parts = Parts(max(2 * cache_size, 16))
        self._last_feas: tuple[Scene, FeasibilityMap, Geometry] | None = None
        self._size = cache_size

    @property
    def robot(self) -> Arm:
        """The carry arm read from the URDF (loaded on first use)."""
        with self._lock:
            if self._robot is None:
                from app.motion.kinematics import load_robot

                self._robot = load_robot(self.urdf_path)
            return self._robot

    def arm(self, scene: Scene) -> Arm:
        """The arm a scene moves (``scene.moving``): its planning group with its tool at
        the angle asked and the other arm held where asked. One object per request, so
        the caches keyed by the arm (collision elements, sweep levers) stay warm.
        Raises RobotError naming the valid groups or joints."""
        # the branch constrains the search, not the arm: one object for both
        m = dataclasses.replace(scene.moving, branch=None)
        with self._lock:
            hit = self._arms.get(m)
        if hit is not None:
            return hit
        made = moving_arm(self.robot, m)
        with self._lock:
            return self._arms.setdefault(m, made)

    def _cached(
        self,
        store: OrderedDict[_K, _T],
        key: _K,
        make: Callable[[], _T],
        size: int | None = None,
    ) -> _T:
        with self._lock:
            if key in store:
                store.move_to_end(key)
                return store[key]
        value = make()
        with self._lock:
            store[key] = value
            while len(store) > (size or self._size):
                store.popitem(last=False)
        return value

    def slab(self, scene: Scene) -> tuple[float, float]:
        """The y range the moving arm occupies at the scene's plane (see carry_slab)."""
        from app.motion.collision import carry_slab

        return carry_slab(self.arm(scene), scene.plane_y_m, held_part(scene.payload))

    def geometry(self, scene: Scene) -> Geometry:
        """The scene's :class:`Geometry` (cached; :func:`build_geometry`'s result, its
        obstacles' parts cached one by one)."""
        return self._cached(self._geoms, _geometry_key(scene), lambda: self._geometry(scene))

    def _geometry(self, scene: Scene) -> Geometry:
        slab = self.slab(scene)
        grid = scene.grid
        if scene.cup_touches is not None:
            # the touched part's cells under the cup are freed: its mask is the scene's own
            r = [o.name for o in scene.obstacles].index(scene.cup_touches)
            free = (r, [ep.cell_in(grid) for ep in (scene.start, scene.goal)])
            return build_geometry(grid, [o.shape for o in scene.obstacles], slab, free)
        parts = self._parts.geometry_parts(scene, slab)
        masks = np.array([p.mask for p in parts]).reshape(len(parts), *grid.shape)
        nearest = np.full(grid.shape, np.inf)
        for p in parts:  # min is exact: the same numbers as over a stacked array
            np.minimum(nearest, p.dmin, out=nearest)
        return Geometry(
            grid, tuple(p.footprint for p in parts), slab, masks, np.asarray(masks.any(axis=0)),
            tuple(p.dmin for p in parts), nearest,
        )  # fmt: skip

    def touch(self, scene: Scene) -> tuple[str, Shape] | None:
        """(name, lowered copy) of the obstacle the cup may touch, or None."""
        shapes = {o.name: o.shape for o in scene.obstacles}
        return touch_copy(shapes, scene.cup_touches, scene.search.arm_margin_m)

    def check(self, scene: Scene) -> Geometry:
        """The scene's geometry, after the checks that need the arm's slab: every mesh
        meets the slab, and the start and goal are free cells. Raises SceneError naming
        the key."""
        geom = self.geometry(scene)
        lo, hi = geom.slab_m
        for r, (o, fp) in enumerate(zip(scene.obstacles, geom.footprints, strict=True)):
            if o.shape.must_meet_slab and fp.empty:
                raise SceneError(
                    f"obstacles[{r}].{o.shape.kind}",
                    f"misses the {arm_words(self.arm(scene))}'s slab y [{lo:.3f}, {hi:.3f}] m "
                    f"at plane.rail = "
                    f"{scene.plane_y_m:g}: nothing of it is where the arm works",
                )
        for kind, ep in (("start", scene.start), ("goal", scene.goal)):
            cell = ep.cell_in(geom.grid)
            hit = np.flatnonzero(geom.masks[:, cell[0], cell[1]])
            if len(hit):
                raise SceneError(
                    ep.yaml_key(kind),
                    f"cell {cell} is inside obstacle {scene.obstacles[int(hit[0])].name!r}; "
                    "pick a free cell",
                )
        return geom

    def collision_model(self, scene: Scene) -> CollisionModel:
        """The in-plane collision model of the arm among the scene's obstacles (cached)."""
        from app.motion.collision import collision_model

        geom = self.geometry(scene)
        touch = self.touch(scene)
        return self._cached(
            self._models,
            _feasibility_key(scene) if touch is not None else _model_key(scene),
            lambda: collision_model(
                self.arm(scene),
                scene.plane_y_m,
                geom.footprints,
                [o.name for o in scene.obstacles],
                held_part(scene.payload),
                None if touch is None else (touch[0], touch[1].footprint(geom.slab_m)),
            ),
        )

    def certifier(self, scene: Scene) -> Certifier:
        """The FCL models of the robot and the scene's obstacle solids (cached)."""
        from app.motion.certify import Allowed, Certifier

        touch = self.touch(scene)
        cup = self.robot.link_names[4]
        return self._cached(
            self._certifiers,
            _feasibility_key(scene) if touch is not None else _model_key(scene),
            lambda: Certifier(
                self.arm(scene),
                scene.plane_y_m,
                [o.shape for o in scene.obstacles],
                [o.name for o in scene.obstacles],
                held_part(scene.payload),
                () if touch is None else (Allowed(cup, touch[0], touch[1]),),
            ),
        )

    def remember(self, scene: Scene, key: Hashable, make: Callable[[], _T]) -> _T:
        """``make()`` cached by the scene (as a timed motion depends on it: geometry,
        arm, endpoints, margin, trajectory spec) and ``key``: a job's joint moves, rail
        moves and seam motions, so a replan of an unchanged job only looks them up."""
        size = max(4 * self._size, 32)
        out = self._cached(self._job_motions, (_motion_key(scene), key), make, size)
        return out  # type: ignore[return-value]

    def seam_certifier(self, scene: Scene, seam: SeamLine) -> Certifier:
        """The 3-D checker of a seam's motion in the scene, the gun allowed near the
        seam's two parts (:func:`app.planning.seam.seam_certifier`; cached)."""
        from app.planning.seam import seam_certifier

        return self._cached(
            self._seam_certs,
            (_model_key(scene), seam),
            lambda: seam_certifier(
                self.arm(scene), seam, [o.shape for o in scene.obstacles],
                [o.name for o in scene.obstacles],
            ),
        )  # fmt: skip

    def feasibility(self, scene: Scene) -> FeasibilityMap:
        """The arm feasibility map for the scene's geometry and plane (cached; after an
        obstacle moved, the last map updated where the move can matter)."""
        key = _feasibility_key(scene)
        fm = self._cached(self._feas, key, lambda: self._feasibility(scene, key))
        geom = self.geometry(scene)
        with self._lock:
            self._last_feas = (key, fm, geom)
        return fm

    def _feasibility(self, scene: Scene, key: Scene) -> FeasibilityMap:
        from app.motion.collision import (
            feasibility_map,
            obstacle_elements,
            update_feasibility_map,
        )

        model = self.collision_model(scene)
        geom = self.geometry(scene)
        occupied = geom.occupied  # blocked anyway: not worth checking
        with self._lock:
            last = self._last_feas
        big = scene.shape[0] * scene.shape[1] >= parts.UPDATE_MIN_CELLS
        # a touched part adds its lowered copy to the model: not one element per piece
        if last is not None and big and scene.cup_touches is None:
            old_key, old, old_geom = last
            moved = moved_obstacles(old_key, key)
            pieces = [[len(fp.pieces) for fp in g.footprints] for g in (old_geom, geom)]
            try:
                before = obstacle_elements(old.model, pieces[0])
                after = obstacle_elements(model, pieces[1])
            except ValueError:
                moved = None
            if moved is not None and len(moved) <= MAX_MOVED_FOR_UPDATE:
                return update_feasibility_map(
                    old, model, scene.grid.centres(), occupied, old_geom.occupied,
                    np.concatenate([before[r] for r in moved]),
                    np.concatenate([after[r] for r in moved]),
                )  # fmt: skip
        return feasibility_map(model, scene.grid.centres(), scene.search.arm_margin_m, occupied)

    def plan(
        self,
        scene: Scene,
        with_trajectory: bool = True,
        reuse: bool = False,
        certify: bool = True,
    ) -> Plan:
        """Plan one scene. Raises SceneError (bad start/goal), NoPathError.

        ``with_trajectory=False`` stops after the search (the paper's experiments).
        ``reuse=True`` (the browser app): when only the start changed since the last call
        for the same cost field and goal, follow a goal-rooted cost-to-go instead of
        searching (O(path length)); the result then has ``expansions_pending`` set.
        ``certify=False`` leaves the trajectory's 3-D check to :meth:`certify` (the
        browser app shows the plan first and certifies it in the background).
        """
        t0 = time.perf_counter()
        geom = self.check(scene)
        grid = geom.grid
        start = scene.start.cell_in(grid)
        goal = scene.goal.cell_in(grid)
        feasible = None
        if scene.search.arm_constraints:
            fm = self.feasibility(scene)
            branch = scene.moving.branch
            feasible = np.asarray(
                fm.feasible if branch is None else fm.feasible_branch[fm.branches.index(branch)],
                dtype=bool,
            )
            for key, cell in (("start", start), ("goal", goal)):
                if not feasible[cell]:
                    raise SceneError(
                        key,
                        f"cell {cell} is not reachable by the {arm_words(self.arm(scene))} "
                        "without collision "
                        f"({fm.explain(cell)}); pick another cell or set "
                        "search.arm_constraints: false",
                    )
        # The cost field, the search mask and the search costs depend on the geometry,
        # the feasibility map and the cost spec, not on the start (except the empirical
        # field's G = 0 there): a start-only change reuses them (1000 x 1000: ~20 ms).
        field, blocked, costs = self._cached(
            self._fields,
            _field_key(scene),
            lambda: _search_inputs(scene, geom, start, goal, feasible),
            2,
        )
        result = self._reuse(scene, costs, start, goal) if reuse else None
        pending = result is not None
        if result is None:
            result = self._search(scene, costs, start, goal)
        traj: Trajectory | None = None
        traj_err: str | None = "not requested"
        offsets: tuple[float, float] = (0.0, 0.0)
        repaired: tuple[tuple[int, int], ...] = ()
        if with_trajectory:
            must = feasible is not None
            traj, traj_err, offsets, result, repaired = follow_path(
                scene,
                result,
                costs,
                must,
                collision_model=self.collision_model,
                feasibility=self.feasibility,
                search=self._search,
                timed=self._timed_motion,
            )
            pending = pending and not repaired
        xz = grid.centres_of(result.path)
        length = float(np.linalg.norm(np.diff(xz, axis=0), axis=1).sum())
        clearance = float(geom.dmin_nearest[result.path[:, 0], result.path[:, 1]].min())
        p = Plan(
            scene, geom, field.G, field.C_used, feasible, blocked, start, goal, result,
            length, clearance, traj, traj_err, 0.0, None, offsets, repaired, pending,
        )  # fmt: skip
        if certify and traj is not None:
            p = self.certify(p)
        return dataclasses.replace(p, plan_time_s=time.perf_counter() - t0)

    def certify(self, p: Plan, refuse: bool = True) -> Plan:
        """The plan with its trajectory checked in 3-D (:mod:`app.motion.certify`).

        A motion that fails is never kept: with arm constraints on and ``refuse`` it is
        NoPathError; otherwise the plan keeps its path, loses the trajectory, says why
        in ``trajectory_error`` and keeps the failed certificate (the browser app shows
        which pair, where and when)."""
        if p.trajectory is None or p.certificate is not None:
            return p
        t = p.trajectory
        # A replan that keeps the motion (a task's unchanged steps) keeps its certificate.
        key = (_motion_key(p.scene), t.positions.tobytes() + t.times_s.tobytes())
        cert = self._cached(
            self._certs,
            key,
            lambda: self.certifier(p.scene).certify(
                t.positions, t.times_s, p.scene.search.arm_margin_m
            ),
        )
        if cert.ok:
            return dataclasses.replace(p, certificate=cert)
        if p.scene.search.arm_constraints and refuse:
            raise NoPathError(f"the motion was refused: {cert.reason}")
        return dataclasses.replace(
            p,
            trajectory=None,
            trajectory_error=f"no collision-free arm trajectory: {cert.reason}",
            certificate=cert,
        )

    def complete(self, p: Plan) -> Plan:
        """Fill in the A* metrics of a plan made from a cached cost-to-go (no-op otherwise).

        The path is kept: it is optimal either way, and the one already shown.
        """
        if not p.expansions_pending:
            return p
        costs = np.where(p.blocked, np.inf, p.cost_field)
        r = self._search(p.scene, costs, p.start_cell, p.goal_cell)
        search = SearchResult(p.search.path, p.search.cost, r.expansions, r.duration_s, r.expanded)
        return dataclasses.replace(p, search=search, expansions_pending=False)

    def _search(
        self, scene: Scene, costs: np.ndarray, start: tuple[int, int], goal: tuple[int, int]
    ) -> SearchResult:
        try:
            return astar(
                costs, start, goal, scene.search.connectivity, scene.search.heuristic_weight
            )
        except NoPathError as e:
            why = " with the arm's feasibility map" if scene.search.arm_constraints else ""
            held = held_part(scene.payload)
            if why and held is not None:
                why += f" holding {held.words()}"
            raise NoPathError(f"{e}{why}") from None

    def _reuse(
        self, scene: Scene, costs: np.ndarray, start: tuple[int, int], goal: tuple[int, int]
    ) -> SearchResult | None:
        """A path from a cached cost-to-go, or None when there is none for this field.

        The cost-to-go is built on the second start for the same field, so dragging a
        weight slider (a new field each time) never pays for a reverse Dijkstra. The
        empirical field depends on the start (G = 0 there), and epsilon > 1 asks for
        weighted A*'s own path: both always search.
        """
        uses_ends = costmod.COST_METHODS[scene.cost.method].uses_endpoints
        if uses_ends or scene.search.heuristic_weight != 1.0:
            return None
        conn = scene.search.connectivity
        key = _cost_to_go_key(scene)
        with self._lock:
            ctg = self._ctg.get(key)
            second = ctg is None and key == self._last_ctg_key
            self._last_ctg_key = key
        if ctg is None and second:
            ctg = self._cached(self._ctg, key, lambda: cost_to_go(costs, goal, conn))
        if ctg is None:
            return None
        t0 = time.perf_counter()
        path = descend(ctg, start)
        cost = path_cost(costs, path)
        return SearchResult(path, cost, 0, time.perf_counter() - t0, np.zeros(costs.shape, bool))

    def _timed_motion(
        self, scene: Scene, result: SearchResult
    ) -> tuple[Trajectory, tuple[float, float]]:
        """:func:`app.planning.motion.time_motion`, cached by the path: a replan that
        finds the same cells (most weight changes) reuses the motion, and the app's
        playback goes on."""
        path = np.ascontiguousarray(result.path, dtype=np.int64)
        key = (_motion_key(scene), path.tobytes() + bytes(str(path.shape), "ascii"))
        return self._cached(self._motions, key, lambda: self._time_motion(scene, result))

    def _time_motion(
        self, scene: Scene, result: SearchResult
    ) -> tuple[Trajectory, tuple[float, float]]:
        return time_motion(self.collision_model(scene), scene, result)


_default = Planner()


def plan(scene: Scene, planner: Planner | None = None, with_trajectory: bool = True) -> Plan:
    """Plan a scene with the built-in robot (or the given planner and its caches)."""
    return (planner or _default).plan(scene, with_trajectory)
