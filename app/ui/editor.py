"""The Editor room: select an obstacle, move or resize it, add, delete, rename, undo.

Selecting: the Editor folder's Obstacle dropdown, or a click on an obstacle's solid in
3-D (viser 1.1.1's per-node click callbacks; ignored while a Pick button waits for its
click on the plane).

Handles: the selected obstacle gets a move handle at the centre of its extent in the
plane, a rectangle also one handle at each corner. They are viser transform controls
with only the x and z arrows and the x-z square active, no rotation rings, and y held at
the plane by their translation limits, so no drag can leave the working plane. While a
handle is dragged the obstacle's drawing follows it (its frame moves; a corner drag
outlines the new rectangle); at the release the change is made: a rectangle's corners,
a polygon's vertices or a mesh's ``pose.xyz`` move by the drag (the format's own keys),
and a corner drag sets that corner with the opposite one fixed.

Numbers: name, weight, a rectangle's corners in metres and the depth along the rail
(for rectangles and polygons; a mesh's extent along the rail is its own) are edited in
the folder's boxes, reviewed once the typing pauses (:mod:`app.ui.entries`).
*Add rectangle* puts a small rectangle on free cells near the plane's centre; *Delete
obstacle* removes the selected one.

Every change goes through the app's edit path (:meth:`NarrowspaceApp.edit` or
:meth:`~NarrowspaceApp.try_edit`): the edited document is parsed, checked against the
arm's slab (:meth:`app.planning.planner.Planner.check`) and replanned like a weight change. A refused
one is named in a notification, and the handles and boxes snap back to the document in
force. *Undo* / *Redo* (buttons, Ctrl+Z / Ctrl+Shift+Z) step through the document's
history (:mod:`app.ui.history`), whichever control made the change.

Threads: viser 1.1.1 runs ``def`` callbacks of transform controls on its thread pool,
where a release can run before the last move. The callbacks here are ``async def``: they
run in order on viser's event loop and only post (handle, phase, position) to this
room's own thread, which takes the app's lock and does the work in that order.
"""

from __future__ import annotations

import concurrent.futures
import copy
import functools
import itertools
import logging
import math
import threading
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any

import numpy as np

from app.scene.shapes import Footprint, MeshShape, PolygonShape, RectShape
from app.ui import controls
from app.ui.history import History
from app.ui.solids import xz_bounds

if TYPE_CHECKING:
    import viser

    from app.motion.trajectory import Trajectory
    from app.scene import Obstacle, Scene
    from app.ui.app import NarrowspaceApp

logger = logging.getLogger(__name__)

HANDLE_LIFT_M = 0.012
"""The handles sit this far in front of the plane (towards the default camera at -y),
in front of the heat map, grid and paths."""
MOVE_HANDLE_SIZE = 0.14
CORNER_HANDLE_SIZE = 0.07
"""Handle sizes as fractions of the plane's smaller side."""
NEW_RECT_FRACTION = 0.08
"""Side of an added rectangle, as a fraction of the plane's smaller side (at least two
cells)."""
NEW_RECT_DEPTH_M = 0.3
"""An added rectangle's depth either side of the plane (as the product box's walls)."""
ADD_TRIES = 64
"""Squares tried by *Add rectangle* against the current motion (a few ms each)."""
DIGITS = 6
"""Metres are written with this many decimals (a micrometre): edited files stay tidy."""
CORNERS = ((0, 1), (2, 1), (2, 3), (0, 3))
"""Corner k of ``rect: [xmin, zmin, xmax, zmax]`` as indices (x, z) into the rect:
lower left, lower right, upper right, upper left."""


# ------------------------------------------------------------------ document edits


def _m(v: float) -> float:
    return round(float(v), DIGITS)


def move_entry(entry: dict[str, Any], dx: float, dz: float) -> None:
    """Move one obstacle's document entry by (dx, dz) metres in the plane, in its own
    keys: a rect's corners, a polygon's vertices, a mesh's ``pose.xyz``."""
    if "rect" in entry:
        x0, z0, x1, z1 = (float(v) for v in entry["rect"])
        entry["rect"] = [_m(x0 + dx), _m(z0 + dz), _m(x1 + dx), _m(z1 + dz)]
    elif "polygon" in entry:
        entry["polygon"] = [[_m(float(x) + dx), _m(float(z) + dz)] for x, z in entry["polygon"]]
    else:
        pose = entry.get("pose")
        pose = dict(pose) if isinstance(pose, dict) else {}
        x, y, z = (float(v) for v in pose.get("xyz", [0.0, 0.0, 0.0]))
        pose["xyz"] = [_m(x + dx), _m(y), _m(z + dz)]
        pose.setdefault("rpy", [0.0, 0.0, 0.0])
        entry["pose"] = pose


def with_corner(rect: list[float], k: int, x: float, z: float) -> list[float]:
    """``rect`` with its corner k (see CORNERS) at (x, z) and the opposite corner kept;
    a corner dragged past the opposite one swaps sides rather than fail."""
    ix, iz = CORNERS[k]
    ox, oz = float(rect[2 - ix]), float(rect[4 - iz])
    return [_m(min(x, ox)), _m(min(z, oz)), _m(max(x, ox)), _m(max(z, oz))]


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
            _m(x0 + i * g.dx),
            _m(z0 + j * g.dz),
            _m(x0 + (i + side) * g.dx),
            _m(z0 + (j + side) * g.dz),
        ]


def kind_of(o: Obstacle) -> str:
    return (
        "rect"
        if isinstance(o.shape, RectShape)
        else "polygon"
        if isinstance(o.shape, PolygonShape)
        else "mesh"
    )


def describe(o: Obstacle, mesh_name: str | None = None) -> str:
    """The folder's line about the selected obstacle: what it is, how it moves
    (``mesh_name``: what to call a mesh's file, default its file name)."""
    shape = o.shape
    if isinstance(shape, RectShape):
        x0, z0, x1, z1 = shape.rect_m
        return (
            f"rectangle {x1 - x0:.3f} × {z1 - z0:.3f} m: drag the arrows or square at its "
            "centre to move it, at a corner to resize it"
        )
    if isinstance(shape, PolygonShape):
        return f"polygon of {len(shape.vertices_m)} vertices: drag its handle to move it"
    src = mesh_name or shape.source.replace("\\", "/").rsplit("/", 1)[-1]
    scale = f", scale {shape.scale:g}" if shape.scale != 1.0 else ""
    return f"mesh from {src}{scale}: drag its handle to move it (its pose.xyz)"


# ---------------------------------------------------------------------------- room


class Editor:
    """The Editor folder's state, its handles in 3-D and the scene's history."""

    def __init__(self, app: NarrowspaceApp) -> None:
        self.app = app
        self.history = History()
        self.selected: int | None = None
        """Index of the obstacle being edited, or None."""
        self._selected_name: str | None = None
        """Its name: the selection follows it when another tab deletes an obstacle
        before it (the indices shift)."""
        self._gizmos: dict[str, Any] = {}
        """"move", "corner0" ... "corner3": the transform controls of the selection."""
        self._anchors: dict[str, np.ndarray] = {}
        """Where each handle was put (the drag is measured from there)."""
        self._gizmo_owner: int | None = None
        """The obstacle the handles were made for."""
        self._dragged = False
        """A handle was released: the handles are made anew (see _make_gizmos)."""
        self._generation = 0
        """Numbers the handles' scene nodes (a new name for each, see _make_gizmos)."""
        self._preview: Any = None
        """The outline of a rectangle being resized, while its corner is dragged."""
        self._queue = concurrent.futures.ThreadPoolExecutor(
            max_workers=1, thread_name_prefix="narrowspace-editor"
        )
        """The one thread that handles drags, in the order viser received them."""
        self._posted = 0
        self._latest: dict[str, int] = {}
        """Handle -> number of its newest posted move (older moves are skipped)."""
        self._count_lock = threading.Lock()

    # --------------------------------------------------------------------- wiring

    def wire(self) -> None:
        """Connect the Editor folder's controls (called once by the app)."""
        app = self.app
        h = self._h()

        def quiet_cb(fn: Callable[[Any, viser.ClientHandle | None], None]) -> Callable[[Any], None]:
            def cb(event: Any) -> None:
                if app._quiet():
                    return
                with app._lock:
                    fn(event.target.value, event.client)

            return cb

        h.obstacle.on_update(quiet_cb(lambda v, c: self.select(self._index_of(str(v)), c)))
        h.name.on_update(quiet_cb(self._on_name))
        h.weight.on_update(quiet_cb(self._on_weight))
        for k, box in enumerate(h.rect):
            box.on_update(quiet_cb(functools.partial(self._on_rect, k)))
        h.bounded.on_update(quiet_cb(self._on_bounded))
        for k, box in enumerate(h.depth):
            box.on_update(quiet_cb(functools.partial(self._on_depth, k)))
        actions: list[tuple[Any, Callable[[viser.ClientHandle | None], bool]]] = [
            (h.add_rect.on_click, self.add_rectangle),
            (h.delete.on_click, self.delete),
            (h.undo.on_click, self.undo),
            (h.redo.on_click, self.redo),
            (h.undo_key.on_trigger, self.undo),
            (h.redo_key.on_trigger, self.redo),
        ]
        for register, action in actions:

            def run(
                event: Any, action: Callable[[viser.ClientHandle | None], bool] = action
            ) -> None:
                action(event.client)

            register(run)

        @h.upload.on_upload
        def _(event: viser.GuiEvent[viser.GuiUploadButtonHandle]) -> None:
            f = event.target.value  # live: copy what it holds now
            app.upload.accept(str(f.name), bytes(f.content), event.client)

    def _h(self) -> controls.EditorHandles:
        assert self.app.handles is not None
        return self.app.handles.editor

    def stop(self) -> None:
        self._queue.shutdown(wait=True, cancel_futures=True)

    # ------------------------------------------------------------------ selection

    def _index_of(self, option: str) -> int | None:
        for r, o in enumerate(self.app.scene.obstacles):
            if controls.obstacle_option(r, o.name) == option:
                return r
        return None

    def clicked(self, r: int, client: viser.ClientHandle | None) -> None:
        """An obstacle's solid was clicked in 3-D: select it (not while picking an
        endpoint: that click is the pick's)."""
        with self.app._lock:
            if self.app.picking.kind is None:
                self.select(r, client)

    def select(self, r: int | None, client: viser.ClientHandle | None = None) -> None:
        """Edit obstacle r (None: nothing) with the folder and handles in 3-D."""
        with self.app._lock:
            n = len(self.app.scene.obstacles)
            self.selected = r if r is not None and 0 <= r < n else None
            self._selected_name = (
                None if self.selected is None else self.app.scene.obstacles[self.selected].name
            )
            self.sync()

    def reset(self) -> None:
        """Another scene: nothing selected, no history."""
        with self.app._lock:
            self.history.clear()
            self.selected = self._selected_name = None
            self._remove_gizmos()
            self.sync()

    # ----------------------------------------------------------------- the panel

    def sync(self) -> None:
        """Show the document in force: dropdown, boxes, buttons and handles in 3-D (a
        refused change snaps back through here)."""
        app = self.app
        if app.handles is None:
            return
        h = self._h()
        scene = app.scene
        names = [o.name for o in scene.obstacles]
        if self.selected is not None:
            # Follow the selection by name (another tab may have deleted one before it);
            # a name gone with the index still there is a rename (an undo, another tab).
            if self._selected_name in names:
                self.selected = names.index(self._selected_name)
            elif self.selected >= len(names):
                self.selected = None
        self._selected_name = None if self.selected is None else names[self.selected]
        options = [controls.obstacle_option(r, o.name) for r, o in enumerate(scene.obstacles)]
        r = self.selected
        o = scene.obstacles[r] if r is not None else None
        with app._programmatic():
            h.obstacle.options = (controls.NO_OBSTACLE, *options)
            controls.set_value(h.obstacle, controls.NO_OBSTACLE if r is None else options[r])
            h.info.content = (
                "Pick an obstacle above, or click one in 3-D, to move or resize it."
                if o is None
                else describe(
                    o,
                    app.upload.shown_name(o.shape.source)
                    if isinstance(o.shape, MeshShape)
                    else None,
                )
            )
            for handle in (h.name, h.weight):
                handle.visible = o is not None
            h.delete.disabled = o is None
            is_rect = o is not None and isinstance(o.shape, RectShape)
            has_depth = o is not None and not isinstance(o.shape, MeshShape)
            for box in h.rect:
                box.visible = is_rect
            h.bounded.visible = has_depth
            for box in h.depth:
                box.visible = has_depth
            if o is not None:
                controls.set_value(h.name, o.name)
                controls.set_value(h.weight, _text(o.weight))
                if isinstance(o.shape, RectShape):
                    for box, v in zip(h.rect, o.shape.rect_m, strict=True):
                        controls.set_value(box, _text(v))
                if not isinstance(o.shape, MeshShape):
                    depth = o.shape.depth_m
                    controls.set_value(h.bounded, depth is not None)
                    shown = depth or self._default_depth()
                    for box, v in zip(h.depth, shown, strict=True):
                        controls.set_value(box, _text(v))
                        box.disabled = depth is None
            h.undo.disabled = not self.history.can_undo
            h.redo.disabled = not self.history.can_redo
        self._place_gizmos()

    def _default_depth(self) -> tuple[float, float]:
        y = self.app.scene.plane_y_m
        return (_m(y - NEW_RECT_DEPTH_M), _m(y + NEW_RECT_DEPTH_M))

    def after_edit(self, before: Scene) -> None:
        """The app accepted a change (``before`` was in force): redraw the obstacles that
        changed, rebuild what lists them, and show the new values here."""
        app = self.app
        scene = app.scene
        shapes_then = [(o.name, o.shape) for o in before.obstacles]
        shapes_now = [(o.name, o.shape) for o in scene.obstacles]
        if shapes_then != shapes_now and app.view is not None:
            with app.server.atomic():
                app.view.show_obstacles(scene.obstacles, app.footprints(scene))
                if len(before.obstacles) != len(scene.obstacles):
                    app.rebuild_weights()
                app.labels.rebuild()
                app._sync_controls()
        else:
            self.sync()

    # -------------------------------------------------------------------- edits

    def _edit(
        self,
        key: str,
        value: Any,
        client: viser.ClientHandle | None,
        mutate: Callable[[dict[str, Any]], None],
    ) -> None:
        """A typed value: in force at once when valid; a refusal is named once the
        typing pauses (the box then shows the value in force)."""
        app = self.app
        why = app.try_edit(mutate)
        if why is not None:
            app.entries.refused(key, value, why, client, app._sync_controls)
        else:
            app.entries.accepted(key, value, client, lambda _: None)

    def _entry_key(self) -> str | None:
        return None if self.selected is None else f"obstacles[{self.selected}]"

    def _on_name(self, v: Any, client: viser.ClientHandle | None) -> None:
        key, r = self._entry_key(), self.selected
        if key is None or r is None:
            return
        name = str(v)

        def apply() -> None:
            # once the typing paused: the whole name, or a refusal that names the
            # obstacle that has it; never a half-typed name in force
            app = self.app
            if self.selected != r or r >= len(app.scene.obstacles):
                return  # the selection moved on meanwhile
            before = self._selected_name
            self._selected_name = name  # the selection follows its new name

            def mutate(d: dict[str, Any]) -> None:
                d["obstacles"][r]["name"] = name

            why = app.try_edit(mutate)
            self._selected_name = app.scene.obstacles[r].name if why is None else before
            if why is not None:
                app._sync_controls()
                app.notify(client, "Change refused", why)

        self.app.entries.later(f"{key}.name", client, apply)

    def _on_weight(self, v: Any, client: viser.ClientHandle | None) -> None:
        key, r = self._entry_key(), self.selected
        if key is None or r is None:
            return
        value = _finite(v)
        if self._not_a_number(f"{key}.weight", v, value, client):
            return

        def mutate(d: dict[str, Any]) -> None:
            d["obstacles"][r]["weight"] = value

        self._edit(f"{key}.weight", v, client, mutate)
        self.app._sync_controls()  # the Weights folder's slider shows it too

    def _on_rect(self, k: int, v: Any, client: viser.ClientHandle | None) -> None:
        r = self.selected
        if r is not None and isinstance(self.app.scene.obstacles[r].shape, RectShape):
            self._set_number("rect", k, v, client)

    def _on_bounded(self, v: Any, client: viser.ClientHandle | None) -> None:
        r = self.selected
        if r is None or isinstance(self.app.scene.obstacles[r].shape, MeshShape):
            return
        h = self._h()
        depth = [_m(_finite(b.value)) for b in h.depth]
        if not depth[0] < depth[1]:
            depth = list(self._default_depth())

        def mutate(d: dict[str, Any]) -> None:
            if v:
                d["obstacles"][r]["depth"] = depth
            else:
                d["obstacles"][r].pop("depth", None)

        self.app.edit(mutate, client)

    def _on_depth(self, k: int, v: Any, client: viser.ClientHandle | None) -> None:
        r = self.selected
        shape = None if r is None else self.app.scene.obstacles[r].shape
        if shape is not None and not isinstance(shape, MeshShape) and shape.depth_m is not None:
            self._set_number("depth", k, v, client)

    def _not_a_number(
        self, key: str, typed: Any, value: float, client: viser.ClientHandle | None
    ) -> bool:
        """Letters (or nothing) typed in a number box: refused by name once the typing
        pauses, the box showing the value in force again (as the C box does)."""
        if math.isfinite(value):
            return False
        why = f"{key}: must be a number, got {str(typed)!r}"
        self.app.entries.refused(key, typed, why, client, self.app._sync_controls)
        return True

    def _set_number(self, field: str, k: int, v: Any, client: viser.ClientHandle | None) -> None:
        """Number k of the selected obstacle's list ``field`` (``rect``, ``depth``)."""
        r = self.selected
        assert r is not None
        value = _finite(v)
        if self._not_a_number(f"obstacles[{r}].{field}[{k}]", v, value, client):
            return
        value = _m(value)

        def mutate(d: dict[str, Any]) -> None:
            values = list(d["obstacles"][r][field])
            values[k] = value
            d["obstacles"][r][field] = values

        self._edit(f"obstacles[{r}].{field}[{k}]", v, client, mutate)

    def move(self, r: int, dx: float, dz: float, client: viser.ClientHandle | None = None) -> bool:
        """Move obstacle r by (dx, dz) metres in the plane (its move handle's drag)."""
        return self.app.edit(lambda d: move_entry(d["obstacles"][r], dx, dz), client)

    def set_corner(
        self, r: int, k: int, x: float, z: float, client: viser.ClientHandle | None = None
    ) -> bool:
        """Put rectangle r's corner k (see CORNERS) at (x, z) (a corner handle's drag)."""

        def mutate(d: dict[str, Any]) -> None:
            d["obstacles"][r]["rect"] = with_corner(list(d["obstacles"][r]["rect"]), k, x, z)

        return self.app.edit(mutate, client)

    def add_rectangle(self, client: viser.ClientHandle | None = None) -> bool:
        """A new rectangle on free cells near the plane's centre, off the current path,
        selected. Of the first ADD_TRIES such squares, the nearest the centre that the
        arm's current motion clears by the margin (its links sweep more than the path's
        cells): adding one leaves the motion as it was. With none of them clear, the
        nearest; the replan then says what it blocks. Move it, or undo."""
        app = self.app
        with app._lock:
            scene = app.scene
            plan = app.outcome.plan if app.outcome is not None else None
            path = plan.path_cells if plan is not None else None
            candidates = list(
                itertools.islice(
                    free_squares(scene, app.planner.geometry(scene).occupied, path), ADD_TRIES
                )
            )
            traj = plan.trajectory if plan is not None and plan.scene == scene else None
            rect = next(
                (r for r in candidates if traj is None or self._motion_clears(traj, r)),
                candidates[0] if candidates else None,
            )
            if rect is None:
                app.notify(
                    client, "No room", "no free square of the plane is left for a new rectangle"
                )
                return False
            taken = {o.name for o in scene.obstacles}
            n = 1
            while f"rectangle {n}" in taken:
                n += 1
            entry = {
                "name": f"rectangle {n}",
                "rect": rect,
                "depth": list(self._default_depth()),
                "weight": 1.0,
            }
            if not app.edit(lambda d: d["obstacles"].append(copy.deepcopy(entry)), client):
                return False
            self.select(len(app.scene.obstacles) - 1, client)
            return True

    def _motion_clears(self, traj: Trajectory, rect: list[float]) -> bool:
        """Whether the arm's motion ``traj`` clears a new rectangle ``rect`` (of the
        default depth) by the scene's margin, in the in-plane model."""
        from app.motion.collision import collision_model, swept_clearance

        scene = self.app.scene
        x0, z0, x1, z1 = rect
        square = np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]])
        fp = Footprint(pieces=(square,), y_range_m=self._default_depth(), axis_aligned=(True,))
        model = collision_model(self.app.planner.robot, scene.plane_y_m, [fp], ["new"])
        margin = scene.search.arm_margin_m
        sweep = swept_clearance(model, traj.positions, stop_below=margin)
        return sweep.min_clearance_m >= margin

    def delete(self, client: viser.ClientHandle | None = None) -> bool:
        """Remove the selected obstacle."""
        app = self.app
        with app._lock:
            r = self.selected
            if r is None:
                return False
            if not app.edit(lambda d: d["obstacles"].pop(r), client):
                return False
            self.select(None, client)
            return True

    def undo(self, client: viser.ClientHandle | None = None) -> bool:
        """Go back one step of the scene's history."""
        return self._step(self.history.undo_target, self.history.undone, "undo", client)

    def redo(self, client: viser.ClientHandle | None = None) -> bool:
        """Make again the step undone last."""
        return self._step(self.history.redo_target, self.history.redone, "redo", client)

    def _step(
        self,
        target: Callable[[], dict[str, Any] | None],
        done: Callable[[dict[str, Any]], None],
        what: str,
        client: viser.ClientHandle | None,
    ) -> bool:
        app = self.app
        with app._lock:
            doc = target()
            if doc is None:
                app.notify(
                    client, f"Nothing to {what}", f"no change of this scene to {what}", "blue", 4.0
                )
                return False
            current = copy.deepcopy(app.doc)

            def replace_all(d: dict[str, Any]) -> None:
                d.clear()
                d.update(doc)

            why = app.try_edit(replace_all, replay=True)
            if why is not None:  # e.g. a mesh file of that step is gone
                app.notify(client, f"Cannot {what}", why)
                return False
            done(current)
            app._sync_controls()
            return True

    # ------------------------------------------------------------ handles in 3-D

    def _remove_gizmos(self) -> None:
        for g in self._gizmos.values():
            try:
                g.remove()
            except Exception:  # gone with a scene reset
                logger.debug("transform control already removed", exc_info=True)
        self._gizmos.clear()
        self._anchors.clear()
        self._clear_preview()

    def _clear_preview(self) -> None:
        if self._preview is not None:
            try:
                self._preview.remove()
            except Exception:
                logger.debug("preview already removed", exc_info=True)
            self._preview = None

    def _handle_points(self, o: Obstacle) -> dict[str, tuple[float, float]]:
        """Where each handle of an obstacle goes, (x, z)."""
        x0, z0, x1, z1 = xz_bounds(o.shape)
        points = {"move": ((x0 + x1) / 2, (z0 + z1) / 2)}
        if isinstance(o.shape, RectShape):
            for k, p in enumerate(corner_points(o.shape.rect_m)):
                points[f"corner{k}"] = p
        return points

    def _place_gizmos(self) -> None:
        """Put the selection's handles where the document says (made when the selection
        or its kind of shape changed)."""
        app = self.app
        if app._server is None:
            return
        r = self.selected
        if app.view is not None:
            for k in range(len(app.scene.obstacles)):
                app.view.preview_move(k, None)
        self._clear_preview()
        if r is None:
            self._remove_gizmos()
            return
        y = app.scene.plane_y_m - HANDLE_LIFT_M
        anchors = {
            name: np.array([x, y, z], dtype=np.float64)
            for name, (x, z) in self._handle_points(app.scene.obstacles[r]).items()
        }
        same = (
            not self._dragged
            and self._gizmo_owner == r
            and anchors.keys() == self._anchors.keys()
            and all(np.allclose(anchors[n], self._anchors[n]) for n in anchors)
        )
        self._dragged = False
        if not same:
            self._remove_gizmos()
            self._make_gizmos(anchors)
            self._gizmo_owner = r

    def _make_gizmos(self, anchors: dict[str, np.ndarray]) -> None:
        """New transform controls at ``anchors``. Made anew after every drag and every
        move of an anchor: viser 1.1.1's gizmo (drei's PivotControls) measures its
        translation limits from where it was first shown, summing every drag since,
        and a snap back from the server does not reset that sum."""
        app = self.app
        scene = app.scene
        (x0, x1), (z0, z1) = scene.grid.x_range, scene.grid.z_range
        side = min(scene.size_m)
        for name, anchor in anchors.items():
            corner = name != "move"
            ax, az = float(anchor[0]), float(anchor[2])
            self._generation += 1  # a new node name each time (see SceneView._draw_obstacle)
            g = app.server.scene.add_transform_controls(
                f"/editor/{name}-{self._generation}",
                scale=side * (CORNER_HANDLE_SIZE if corner else MOVE_HANDLE_SIZE),
                active_axes=(True, False, True),
                disable_rotations=True,
                disable_axes=corner,  # a corner: only the x-z square, less clutter
                # Offsets from the anchor that keep the handle on the plane.
                translation_limits=((x0 - ax, x1 - ax), (0.0, 0.0), (z0 - az, z1 - az)),
                depth_test=False,
                line_width=3.0 if corner else 2.5,
                position=anchor,
            )
            g.on_update(self._gizmo_callback(name, g))
            self._gizmos[name] = g
            self._anchors[name] = anchor

    def _gizmo_callback(self, name: str, gizmo: Any) -> Callable[[Any], Any]:
        async def on_update(event: Any) -> None:
            # On viser's event loop, in the order of the messages: copy, post, return.
            position = np.array(event.target.position, dtype=np.float64)
            with self._count_lock:
                self._posted += 1
                seq = self._posted
                if event.phase == "update":
                    self._latest[name] = seq
            self._queue.submit(
                self._on_gizmo, name, gizmo, str(event.phase), position, event.client, seq
            )

        return on_update

    def _on_gizmo(
        self,
        name: str,
        gizmo: Any,
        phase: str,
        position: np.ndarray,
        client: viser.ClientHandle | None,
        seq: int,
    ) -> None:
        """One drag message, on this room's thread, in order."""
        try:
            if phase == "update":
                with self._count_lock:
                    if self._latest.get(name, 0) > seq:
                        return  # a newer position of this handle is queued
                with self.app._lock:
                    if self._gizmos.get(name) is gizmo:  # not a removed handle's
                        self._preview_drag(name, position)
            elif phase == "end":
                with self.app._lock:
                    if self._gizmos.get(name) is gizmo:
                        self._commit_drag(name, position, client)
        except Exception:
            logger.exception("a drag of the %s handle failed", name)

    def _drag(self, name: str, position: np.ndarray) -> tuple[int, float, float] | None:
        """(obstacle, dx, dz) of a handle's drag (None: nothing is selected)."""
        r = self.selected
        anchor = self._anchors.get(name)
        if r is None or anchor is None:
            return None
        return r, float(position[0] - anchor[0]), float(position[2] - anchor[2])

    def _preview_drag(self, name: str, position: np.ndarray) -> None:
        app = self.app
        with app._lock:
            drag = self._drag(name, position)
            if drag is None or app.view is None:
                return
            r, dx, dz = drag
            if name == "move":
                app.view.preview_move(r, (dx, dz))
                return
            shape = app.scene.obstacles[r].shape
            assert isinstance(shape, RectShape)
            rect = with_corner(
                list(shape.rect_m), int(name[-1]), float(position[0]), float(position[2])
            )
            self._show_preview(rect)

    def _show_preview(self, rect: list[float]) -> None:
        from app.ui.scene_view import LIFT_OUTLINE_M
        from app.ui.solids import outline_segments

        app = self.app
        x0, z0, x1, z1 = rect
        piece = np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]], dtype=np.float64)
        segs = outline_segments((piece,), app.scene.plane_y_m - 1.5 * LIFT_OUTLINE_M)
        self._clear_preview()
        self._preview = app.server.scene.add_line_segments(
            "/editor/preview", segs, colors=(230, 30, 30), thickness=0.005
        )

    def _commit_drag(
        self, name: str, position: np.ndarray, client: viser.ClientHandle | None
    ) -> None:
        app = self.app
        with app._lock:
            drag = self._drag(name, position)
            if drag is None:
                return
            r, dx, dz = drag
            self._dragged = True  # the handles are made anew, wherever they end up
            if math.hypot(dx, dz) < 10.0**-DIGITS:
                self.sync()  # a click on the handle, no drag
                return
            if name == "move":
                self.move(r, dx, dz, client)
            else:
                self.set_corner(r, int(name[-1]), float(position[0]), float(position[2]), client)
            self.sync()


def _text(v: float) -> str:
    """A number as its box shows it (shortest form that reads back the same)."""
    return f"{float(v):.10g}"


def _finite(v: Any) -> float:
    """A box's value as a float (NaN when it is not a number: the schema refuses it)."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan
