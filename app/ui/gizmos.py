"""The gizmo room: the selected obstacle's handles in 3-D, dragged to move or resize it.

The selected obstacle gets a move handle at the centre of its extent in the
plane, a rectangle also one handle at each corner. They are viser transform controls
with only the x and z arrows and the x-z square active, no rotation rings, and y held at
the plane by their translation limits, so no drag can leave the working plane. While a
handle is dragged the obstacle's drawing follows it (its frame moves; a corner drag
outlines the new rectangle); at the release the change is made: a rectangle's corners,
a polygon's vertices or a mesh's ``pose.xyz`` move by the drag (the format's own keys),
and a corner drag sets that corner with the opposite one fixed.

Threads: viser 1.1.1 runs ``def`` callbacks of transform controls on its thread pool,
where a release can run before the last move. The callbacks here are ``async def``: they
run in order on viser's event loop and only post (handle, phase, position) to this
room's own thread, which takes the app's lock and does the work in that order.
"""

from __future__ import annotations

import concurrent.futures
import logging
import math
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from app.ui.context import Room
from app.ui.edits import DIGITS, with_corner
from app.ui.kinds import kind, xz_bounds
from app.ui.scene_view import LIFT_OUTLINE_M
from app.ui.solids import outline_segments

if TYPE_CHECKING:
    import viser

    from app.scene import Obstacle, Scene
    from app.ui.context import Context

logger = logging.getLogger(__name__)

HANDLE_LIFT_M = 0.012
"""The handles sit this far in front of the plane (towards the default camera at -y),
in front of the heat map, grid and paths."""
MOVE_HANDLE_SIZE = 0.14
CORNER_HANDLE_SIZE = 0.07
"""Handle sizes as fractions of the plane's smaller side."""

Move = Callable[[int, float, float, "viser.ClientHandle | None"], bool]
"""move(obstacle, dx, dz, client): move an obstacle in the plane (the Editor's edit)."""
SetCorner = Callable[[int, int, float, float, "viser.ClientHandle | None"], bool]
"""set_corner(rectangle, corner, x, z, client): put a rectangle's corner there."""


class Gizmos(Room):
    """The transform controls of the selection (``ctx.selected``)."""

    def __init__(self, ctx: Context, move: Move, set_corner: SetCorner) -> None:
        """``move`` and ``set_corner``: the edits a released drag makes."""
        self.ctx = ctx
        self._move = move
        self._set_corner = set_corner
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

    def sync(self) -> None:
        self._place_gizmos()

    def after_edit(self, before: Scene) -> None:
        self._place_gizmos()

    def selection_changed(self) -> None:
        self._place_gizmos()

    def reset(self) -> None:
        self._remove_gizmos()

    def stop(self) -> None:
        self._queue.shutdown(wait=True, cancel_futures=True)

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
        for k, p in enumerate(kind(o.shape).corners(o.shape)):
            points[f"corner{k}"] = p
        return points

    def _place_gizmos(self) -> None:
        """Put the selection's handles where the document says (made when the selection
        or its kind of shape changed)."""
        ctx = self.ctx
        if ctx.view is None:  # before start()
            return
        r = ctx.selected
        if ctx.view is not None:
            for k in range(len(ctx.scene.obstacles)):
                ctx.view.preview_move(k, None)
        self._clear_preview()
        if r is None:
            self._remove_gizmos()
            return
        y = ctx.scene.plane_y_m - HANDLE_LIFT_M
        anchors = {
            name: np.array([x, y, z], dtype=np.float64)
            for name, (x, z) in self._handle_points(ctx.scene.obstacles[r]).items()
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
        ctx = self.ctx
        scene = ctx.scene
        (x0, x1), (z0, z1) = scene.grid.x_range, scene.grid.z_range
        side = min(scene.size_m)
        for name, anchor in anchors.items():
            corner = name != "move"
            ax, az = float(anchor[0]), float(anchor[2])
            self._generation += 1  # a new node name each time (see SceneView._draw_obstacle)
            g = ctx.server.scene.add_transform_controls(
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
                with self.ctx.lock:
                    if self._gizmos.get(name) is gizmo:  # not a removed handle's
                        self._preview_drag(name, position)
            elif phase == "end":
                with self.ctx.lock:
                    if self._gizmos.get(name) is gizmo:
                        self._commit_drag(name, position, client)
        except Exception:
            logger.exception("a drag of the %s handle failed", name)

    def _drag(self, name: str, position: np.ndarray) -> tuple[int, float, float] | None:
        """(obstacle, dx, dz) of a handle's drag (None: nothing is selected)."""
        r = self.ctx.selected
        anchor = self._anchors.get(name)
        if r is None or anchor is None:
            return None
        return r, float(position[0] - anchor[0]), float(position[2] - anchor[2])

    def _preview_drag(self, name: str, position: np.ndarray) -> None:
        ctx = self.ctx
        with ctx.lock:
            drag = self._drag(name, position)
            if drag is None or ctx.view is None:
                return
            r, dx, dz = drag
            if name == "move":
                ctx.view.preview_move(r, (dx, dz))
                return
            shape = ctx.scene.obstacles[r].shape
            rect = with_corner(
                list(xz_bounds(shape)), int(name[-1]), float(position[0]), float(position[2])
            )
            self._show_preview(rect)

    def _show_preview(self, rect: list[float]) -> None:
        ctx = self.ctx
        x0, z0, x1, z1 = rect
        piece = np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]], dtype=np.float64)
        segs = outline_segments((piece,), ctx.scene.plane_y_m - 1.5 * LIFT_OUTLINE_M)
        self._clear_preview()
        self._preview = ctx.server.scene.add_line_segments(
            "/editor/preview", segs, colors=(230, 30, 30), thickness=0.005
        )

    def _commit_drag(
        self, name: str, position: np.ndarray, client: viser.ClientHandle | None
    ) -> None:
        ctx = self.ctx
        with ctx.lock:
            drag = self._drag(name, position)
            if drag is None:
                return
            r, dx, dz = drag
            self._dragged = True  # the handles are made anew, wherever they end up
            if math.hypot(dx, dz) < 10.0**-DIGITS:
                self._place_gizmos()  # a click on the handle, no drag
                return
            if name == "move":
                self._move(r, dx, dz, client)
            else:
                self._set_corner(r, int(name[-1]), float(position[0]), float(position[2]), client)
            self._place_gizmos()
