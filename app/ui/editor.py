"""The Editor room: select an obstacle, move or resize it, add, delete, rename, undo.

Selecting: the Editor folder's Obstacle dropdown, or a click on an obstacle's solid in
3-D (viser 1.1.1's per-node click callbacks; ignored while a Pick button waits for its
click on the plane).

Handles in 3-D: the selection's move and corner handles are :mod:`app.ui.gizmos`.

Numbers: name, weight, a rectangle's corners in metres and the depth along the rail
(for rectangles and polygons; a mesh's extent along the rail is its own) are edited in
the folder's boxes, reviewed once the typing pauses (:mod:`app.ui.entries`).
*Add rectangle* puts a small rectangle on free cells near the plane's centre; *Delete
obstacle* removes the selected one.

Every change goes through the app's edit path (:meth:`Context.edit` or
:meth:`~Context.try_edit`): the edited document is parsed, checked against the arm's
slab (:meth:`app.planning.planner.Planner.check`) and replanned like a weight change. A
refused one is named in a notification, and the handles and boxes snap back to the document in
force. *Undo* / *Redo* (buttons, Ctrl+Z / Ctrl+Shift+Z) step through the document's
history (:mod:`app.ui.history`), whichever control made the change.
"""

from __future__ import annotations

import copy
import functools
import itertools
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from app.scene.shapes import Footprint
from app.ui.context import Room
from app.ui.controls import ORDER_EDITOR, on_value, set_value, wire_weight
from app.ui.edits import (
    box_text,
    default_depth,
    finite,
    free_squares,
    metres,
    move_entry,
    new_name,
    with_corner,
)
from app.ui.kinds import describe, kind, mesh_file

if TYPE_CHECKING:
    from app.motion.trajectory import Trajectory
    from app.scene import Scene
    from app.ui.context import Context
    from app.ui.history import History

logger = logging.getLogger(__name__)

ADD_TRIES = 64
"""Squares tried by *Add rectangle* against the current motion (a few ms each)."""

Accept = Callable[[str, bytes, "viser.ClientHandle | None"], bool]
"""accept(file name, content, client): the Load mesh button's upload (app.ui.upload)."""


NO_OBSTACLE = "(none)"
"""The Obstacle dropdown's entry for "nothing selected"."""
RECT_LABELS = ("x min (m)", "z min (m)", "x max (m)", "z max (m)")
"""The rectangle's number boxes, in the order of ``rect: [xmin, zmin, xmax, zmax]``."""
DEPTH_LABELS = ("y min (m)", "y max (m)")


def obstacle_option(r: int, name: str) -> str:
    """The Obstacle dropdown's entry for obstacle r (numbered: names may look alike)."""
    return f"{r + 1}: {name}"


@dataclass
class EditorHandles:
    """The Editor folder."""

    folder: viser.GuiFolderHandle
    obstacle: viser.GuiDropdownHandle[str]
    """Which obstacle the handles in 3-D and the boxes below edit."""
    info: viser.GuiMarkdownHandle
    """What the selected obstacle is, and how to move it."""
    name: viser.GuiTextHandle
    weight: viser.GuiTextHandle
    """Typed text (a number, or a refusal naming what was typed)."""
    rect: list[viser.GuiTextHandle]
    """x min, z min, x max, z max of a rectangle, metres (hidden for other shapes)."""
    bounded: viser.GuiCheckboxHandle
    """The obstacle has a depth along the rail (unticked: it spans the whole rail)."""
    depth: list[viser.GuiTextHandle]
    """y min, y max of a rectangle's or polygon's depth, metres."""
    add_rect: viser.GuiButtonHandle
    delete: viser.GuiButtonHandle
    undo: viser.GuiButtonHandle
    redo: viser.GuiButtonHandle
    upload: viser.GuiUploadButtonHandle
    undo_key: viser.CommandHandle
    """Ctrl+Z (a command-palette entry with that hotkey)."""
    redo_key: viser.CommandHandle
    """Ctrl+Shift+Z."""


def build_editor(gui: viser.GuiApi, upload_hint: str) -> EditorHandles:
    """The Editor folder, collapsed, with nothing selected."""
    with gui.add_folder("Editor", order=ORDER_EDITOR, expand_by_default=False) as folder:
        obstacle = gui.add_dropdown(
            "Obstacle",
            (NO_OBSTACLE,),
            initial_value=NO_OBSTACLE,
            hint="the obstacle to edit (clicking one in 3-D selects it too): drag its "
            "handles in the plane to move it, or a rectangle's corners to resize it",
        )
        info = gui.add_markdown("")
        name = gui.add_text("Name", initial_value="", visible=False)
        # Text boxes, as C's: viser's number box drops letters in the browser (the box
        # goes blank and the server hears nothing); typed text reaches the server, which
        # refuses what is not a number by name and shows the value in force again.
        weight = gui.add_text("Weight ω", "1", visible=False, hint="ω_r of equation (2), > 0")
        rect = [
            gui.add_text(label, "0", visible=False, hint="rect corner, metres")
            for label in RECT_LABELS
        ]
        bounded = gui.add_checkbox(
            "Depth along rail",
            initial_value=False,
            visible=False,
            hint="ticked: the obstacle spans y min to y max along the rail; unticked: the "
            "whole rail",
        )
        depth = [
            gui.add_text(label, "0", visible=False, hint="depth, metres") for label in DEPTH_LABELS
        ]
        add_rect = gui.add_button("Add rectangle", hint="a new rectangle on free cells")
        delete = gui.add_button("Delete obstacle", color="red", disabled=True)
        undo = gui.add_button("Undo", icon=viser.Icon.ARROW_BACK_UP, disabled=True, hint="Ctrl+Z")
        redo = gui.add_button(
            "Redo", icon=viser.Icon.ARROW_FORWARD_UP, disabled=True, hint="Ctrl+Shift+Z"
        )
        upload = gui.add_upload_button("Load mesh", icon=viser.Icon.UPLOAD, hint=upload_hint)
    undo_key = gui.add_command(
        "Undo", description="undo the last change of the scene", hotkey="Z", modifier="cmd/ctrl"
    )
    redo_key = gui.add_command(
        "Redo", description="redo what was undone", hotkey="Z", modifier="cmd/ctrl+shift"
    )
    return EditorHandles(
        folder=folder,
        obstacle=obstacle,
        info=info,
        name=name,
        weight=weight,
        rect=rect,
        bounded=bounded,
        depth=depth,
        add_rect=add_rect,
        delete=delete,
        undo=undo,
        redo=redo,
        upload=upload,
        undo_key=undo_key,
        redo_key=redo_key,
    )


class Editor(Room):
    """The Editor folder: the selection, its boxes, add, delete, undo and redo."""

    def __init__(
        self,
        ctx: Context,
        accept_upload: Accept,
        mesh_name: Callable[[str], str | None] = lambda source: None,
        upload_hint: str = "",
    ) -> None:
        """``accept_upload``: what the Load mesh button does with a file; ``mesh_name``:
        what to call a mesh file in the folder (None: its file name); ``upload_hint``:
        the button's hint (what it takes)."""
        self.ctx = ctx
        self._upload_hint = upload_hint
        self.handles: EditorHandles | None = None
        self._accept_upload = accept_upload
        self._mesh_name = mesh_name
        self.selected: int | None = None
        """Index of the obstacle being edited, or None."""
        self._selected_name: str | None = None
        """Its name: the selection follows it when another tab deletes an obstacle
        before it (the indices shift)."""

    @property
    def history(self) -> History:
        """The scene's undo / redo steps (the app's; the buttons here step them)."""
        return self.ctx.history

    # --------------------------------------------------------------------- wiring

    def build(self, gui: viser.GuiApi) -> None:
        ctx = self.ctx
        h = self.handles = build_editor(gui, self._upload_hint)
        on_value(ctx, h.obstacle, lambda v, c: ctx.select(self._index_of(str(v)), c))
        on_value(ctx, h.name, self._on_name)
        wire_weight(ctx, h.weight, lambda: self.selected, then=ctx.sync)
        for k, box in enumerate(h.rect):
            on_value(ctx, box, functools.partial(self._on_rect, k))
        on_value(ctx, h.bounded, self._on_bounded)
        for k, box in enumerate(h.depth):
            on_value(ctx, box, functools.partial(self._on_depth, k))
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
            self._accept_upload(str(f.name), bytes(f.content), event.client)

    def _h(self) -> EditorHandles:
        assert self.handles is not None, "the Editor folder before it was built"
        return self.handles

    # ------------------------------------------------------------------ selection

    def _index_of(self, option: str) -> int | None:
        for r, o in enumerate(self.ctx.scene.obstacles):
            if obstacle_option(r, o.name) == option:
                return r
        return None

    def select(self, r: int | None, client: viser.ClientHandle | None = None) -> None:
        """Edit obstacle r (None: nothing) with the folder and handles in 3-D."""
        self.ctx.select(r, client)

    def choose(self, r: int | None) -> None:
        """The selection is obstacle r (None: nothing); the app then tells every room
        (:meth:`Context.select`)."""
        n = len(self.ctx.scene.obstacles)
        self.selected = r if r is not None and 0 <= r < n else None
        self._selected_name = (
            None if self.selected is None else self.ctx.scene.obstacles[self.selected].name
        )

    def selection_changed(self) -> None:
        self.sync()

    def reset(self) -> None:
        """Another scene: nothing selected (the app drops the history)."""
        self.selected = self._selected_name = None

    # ----------------------------------------------------------------- the panel

    def sync(self) -> None:
        """Show the document in force: dropdown, boxes and buttons (a refused change
        snaps back through here)."""
        if self.handles is None:
            return
        h = self.handles
        ctx = self.ctx
        scene = ctx.scene
        names = [o.name for o in scene.obstacles]
        if self.selected is not None:
            # Follow the selection by name (another tab may have deleted one before it);
            # a name gone with the index still there is a rename (an undo, another tab).
            if self._selected_name in names:
                self.selected = names.index(self._selected_name)
            elif self.selected >= len(names):
                self.selected = None
        self._selected_name = None if self.selected is None else names[self.selected]
        options = [obstacle_option(r, o.name) for r, o in enumerate(scene.obstacles)]
        r = self.selected
        o = scene.obstacles[r] if r is not None else None
        ui = kind(o.shape) if o is not None else None
        with ctx.quiet():
            if tuple(h.obstacle.options) != (NO_OBSTACLE, *options):
                # (viser 1.1.1 sends a dropdown's options again even when equal)
                h.obstacle.options = (NO_OBSTACLE, *options)
            set_value(h.obstacle, NO_OBSTACLE if r is None else options[r])
            if o is None or ui is None:
                h.info.content = (
                    "Pick an obstacle above, or click one in 3-D, to move or resize it."
                )
            else:
                source = mesh_file(o.shape)
                h.info.content = describe(
                    o.shape, None if source is None else self._mesh_name(source)
                )
            for handle in (h.name, h.weight):
                handle.visible = o is not None
            h.delete.disabled = o is None
            for box in h.rect:
                box.visible = ui is not None and ui.has_rect_boxes
            has_depth = ui is not None and ui.has_depth
            h.bounded.visible = has_depth
            for box in h.depth:
                box.visible = has_depth
            if o is not None and ui is not None:
                set_value(h.name, o.name)
                set_value(h.weight, box_text(o.weight))
                if ui.has_rect_boxes:
                    for box, v in zip(h.rect, o.shape.xz_bounds(), strict=True):
                        set_value(box, box_text(v))
                if ui.has_depth:
                    depth = ui.depth(o.shape)
                    set_value(h.bounded, depth is not None)
                    shown = depth or default_depth(scene.plane_y_m)
                    for box, v in zip(h.depth, shown, strict=True):
                        set_value(box, box_text(v))
                        box.disabled = depth is None
            h.undo.disabled = not ctx.history.can_undo
            h.redo.disabled = not ctx.history.can_redo

    def after_edit(self, before: Scene) -> None:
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
        ctx = self.ctx
        why = ctx.try_edit(mutate)
        if why is not None:
            ctx.entries.refused(key, value, why, client, ctx.sync)
        else:
            ctx.entries.accepted(key, value, client, lambda _: None)

    def _entry_key(self) -> str | None:
        return None if self.selected is None else f"obstacles[{self.selected}]"

    def _selected_kind(self) -> Any:
        r = self.selected
        return None if r is None else kind(self.ctx.scene.obstacles[r].shape)

    def _on_name(self, v: Any, client: viser.ClientHandle | None) -> None:
        key, r = self._entry_key(), self.selected
        if key is None or r is None:
            return
        name = str(v)

        def apply() -> None:
            # once the typing paused: the whole name, or a refusal that names the
            # obstacle that has it; never a half-typed name in force
            ctx = self.ctx
            if self.selected != r or r >= len(ctx.scene.obstacles):
                return  # the selection moved on meanwhile
            before = self._selected_name
            self._selected_name = name  # the selection follows its new name

            def mutate(d: dict[str, Any]) -> None:
                d["obstacles"][r]["name"] = name

            why = ctx.try_edit(mutate)
            self._selected_name = ctx.scene.obstacles[r].name if why is None else before
            if why is not None:
                ctx.sync()
                ctx.notify(client, "Change refused", why)

        self.ctx.entries.later(f"{key}.name", client, apply)

    def _on_rect(self, k: int, v: Any, client: viser.ClientHandle | None) -> None:
        ui = self._selected_kind()
        if ui is not None and ui.has_rect_boxes:
            self._set_number("rect", k, v, client)

    def _on_bounded(self, v: Any, client: viser.ClientHandle | None) -> None:
        r, ui = self.selected, self._selected_kind()
        if r is None or ui is None or not ui.has_depth:
            return
        depth = [metres(finite(b.value)) for b in self._h().depth]
        if not depth[0] < depth[1]:
            depth = list(default_depth(self.ctx.scene.plane_y_m))

        def mutate(d: dict[str, Any]) -> None:
            if v:
                d["obstacles"][r]["depth"] = depth
            else:
                d["obstacles"][r].pop("depth", None)

        self.ctx.edit(mutate, client)

    def _on_depth(self, k: int, v: Any, client: viser.ClientHandle | None) -> None:
        r, ui = self.selected, self._selected_kind()
        if r is not None and ui is not None and ui.depth(self.ctx.scene.obstacles[r].shape):
            self._set_number("depth", k, v, client)

    def _not_a_number(
        self, key: str, typed: Any, value: float, client: viser.ClientHandle | None
    ) -> bool:
        """Letters (or nothing) typed in a number box: refused by name once the typing
        pauses, the box showing the value in force again (as the C box does)."""
        if math.isfinite(value):
            return False
        why = f"{key}: must be a number, got {str(typed)!r}"
        self.ctx.entries.refused(key, typed, why, client, self.ctx.sync)
        return True

    def _set_number(self, field: str, k: int, v: Any, client: viser.ClientHandle | None) -> None:
        """Number k of the selected obstacle's list ``field`` (``rect``, ``depth``)."""
        r = self.selected
        assert r is not None
        value = finite(v)
        if self._not_a_number(f"obstacles[{r}].{field}[{k}]", v, value, client):
            return
        value = metres(value)

        def mutate(d: dict[str, Any]) -> None:
            values = list(d["obstacles"][r][field])
            values[k] = value
            d["obstacles"][r][field] = values

        self._edit(f"obstacles[{r}].{field}[{k}]", v, client, mutate)

    def move(self, r: int, dx: float, dz: float, client: viser.ClientHandle | None = None) -> bool:
        """Move obstacle r by (dx, dz) metres in the plane (its move handle's drag)."""
        return self.ctx.edit(lambda d: move_entry(d["obstacles"][r], dx, dz), client)

    def set_corner(
        self, r: int, k: int, x: float, z: float, client: viser.ClientHandle | None = None
    ) -> bool:
        """Put rectangle r's corner k (see CORNERS) at (x, z) (a corner handle's drag)."""

        def mutate(d: dict[str, Any]) -> None:
            d["obstacles"][r]["rect"] = with_corner(list(d["obstacles"][r]["rect"]), k, x, z)

        return self.ctx.edit(mutate, client)

    def add_rectangle(self, client: viser.ClientHandle | None = None) -> bool:
        """A new rectangle on free cells near the plane's centre, off the current path,
        selected. Of the first ADD_TRIES such squares, the nearest the centre that the
        arm's current motion clears by the margin (its links sweep more than the path's
        cells): adding one leaves the motion as it was. With none of them clear, the
        nearest; the replan then says what it blocks. Move it, or undo."""
        ctx = self.ctx
        with ctx.lock:
            scene = ctx.scene
            plan = ctx.outcome.plan if ctx.outcome is not None else None
            path = plan.path_cells if plan is not None else None
            candidates = list(
                itertools.islice(
                    free_squares(scene, ctx.planner.geometry(scene).occupied, path), ADD_TRIES
                )
            )
            traj = plan.trajectory if plan is not None and plan.scene == scene else None
            rect = next(
                (r for r in candidates if traj is None or self._motion_clears(traj, r)),
                candidates[0] if candidates else None,
            )
            if rect is None:
                ctx.notify(
                    client, "No room", "no free square of the plane is left for a new rectangle"
                )
                return False
            entry = {
                "name": new_name({o.name for o in scene.obstacles}),
                "rect": rect,
                "depth": list(default_depth(scene.plane_y_m)),
                "weight": 1.0,
            }
            if not ctx.edit(lambda d: d["obstacles"].append(copy.deepcopy(entry)), client):
                return False
            self.select(len(ctx.scene.obstacles) - 1, client)
            return True

    def _motion_clears(self, traj: Trajectory, rect: list[float]) -> bool:
        """Whether the arm's motion ``traj`` clears a new rectangle ``rect`` (of the
        default depth) by the scene's margin, in the in-plane model."""
        from app.motion.collision import collision_model, swept_clearance

        scene = self.ctx.scene
        x0, z0, x1, z1 = rect
        square = np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]])
        depth = default_depth(scene.plane_y_m)
        fp = Footprint(pieces=(square,), y_range_m=depth, axis_aligned=(True,))
        model = collision_model(self.ctx.planner.robot, scene.plane_y_m, [fp], ["new"])
        margin = scene.search.arm_margin_m
        sweep = swept_clearance(model, traj.positions, stop_below=margin)
        return sweep.min_clearance_m >= margin

    def delete(self, client: viser.ClientHandle | None = None) -> bool:
        """Remove the selected obstacle."""
        ctx = self.ctx
        with ctx.lock:
            r = self.selected
            if r is None:
                return False
            if not ctx.edit(lambda d: d["obstacles"].pop(r), client):
                return False
            self.select(None, client)
            return True

    def undo(self, client: viser.ClientHandle | None = None) -> bool:
        """Go back one step of the scene's history."""
        h = self.ctx.history
        return self._step(h.undo_target, h.undone, "undo", client)

    def redo(self, client: viser.ClientHandle | None = None) -> bool:
        """Make again the step undone last."""
        h = self.ctx.history
        return self._step(h.redo_target, h.redone, "redo", client)

    def _step(
        self,
        target: Callable[[], dict[str, Any] | None],
        done: Callable[[dict[str, Any]], None],
        what: str,
        client: viser.ClientHandle | None,
    ) -> bool:
        ctx = self.ctx
        with ctx.lock:
            doc = target()
            if doc is None:
                ctx.notify(
                    client, f"Nothing to {what}", f"no change of this scene to {what}", "blue", 4.0
                )
                return False
            current = copy.deepcopy(ctx.doc)

            def replace_all(d: dict[str, Any]) -> None:
                d.clear()
                d.update(doc)

            why = ctx.try_edit(replace_all, replay=True)
            if why is not None:  # e.g. a mesh file of that step is gone
                ctx.notify(client, f"Cannot {what}", why)
                return False
            done(current)
            ctx.sync()
            return True
