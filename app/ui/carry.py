"""The held workpiece in the browser: the Payload and Task folders, the part drawn under
the cup (its collision solid, in its own colour) and where it lies or was placed, and the
step playing.

Edits go through the app's document (:meth:`Context.edit`), so they are
validated like every other control (a refused value is a notification naming the key),
replan the whole task (newest request wins) and enter the undo / redo history.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from app.scene import Scene
from app.scene.payload import DEFAULT_NAME, Payload
from app.ui.context import Room
from app.ui.controls import ORDER_ENDS, set_value

if TYPE_CHECKING:
    from app.planning.result import Plan, TaskPlan
    from app.ui.context import Context
    from app.ui.state import Outcome

PART_COLOUR = (46, 160, 67)
"""The held part's colour: neither an obstacle's nor the robot's."""
ORDER_PAYLOAD, ORDER_TASK = ORDER_ENDS + 2.0, ORDER_ENDS + 4.0
DEFAULT_BOX_M = (0.10, 0.10, 0.04)
THEN = ("-", "pick", "place")
NO_STEP = "-"
Accept = Callable[[str, bytes, "viser.ClientHandle | None"], bool]
"""accept(file name, content, client): the Load part button's upload (app.ui.upload)."""


def _num(text: str) -> float | str:
    """A typed number, or the text itself (the scene check then names what is wrong)."""
    try:
        return float(text)
    except ValueError:
        return text


def steps_markdown(scene: Scene, task: TaskPlan | None) -> str:
    """The Task folder's list: each step's goal and action, and its metrics once planned."""
    if not scene.task:
        return "No task: the plan is the plain start → goal move."
    rows = ["| # | goal (m) | then | cells | s | 3-D mm |", "|---|---|---|---|---|---|"]
    for k, st in enumerate(scene.task):
        sp = task.steps[k] if task is not None and k < len(task.steps) else None
        p = sp.plan if sp is not None else None
        t, c = (p.trajectory, p.certificate) if p is not None else (None, None)
        goal = (
            f"{st.goal_xz_m[0]:.3f}, {st.goal_xz_m[1]:.3f}"
            if st.goal_xz_m is not None
            else st.goal_state or f"weld {st.weld_seam}"
        )
        rows.append(
            f"| {k + 1} | {goal} | {st.then or '-'} | "
            f"{len(p.path_cells) if p is not None else ''} | "
            f"{f'{t.duration_s:.2f}' if t is not None else ''} | "
            f"{f'{c.min_clearance_m * 1000:.1f}' if c is not None else ''} |"
        )
    return "\n".join(rows)


def step_options(scene: Scene) -> tuple[str, ...]:
    """The step dropdown's options: "-" and each step's number."""
    return (NO_STEP, *(str(k + 1) for k in range(len(scene.task))))


def part_markdown(p: Payload | None) -> str:
    """The Payload folder's line on the part: its solid and size."""
    if p is None:
        return "No part: the cup is empty."
    what = "a box" if p.mesh is None else f"the mesh {Path(p.mesh.source).name}"
    return f"**{p.name}**: {what}, {' × '.join(f'{s:.3f}' for s in p.size_m())} m"


class Carry(Room):
    """The Payload and Task folders and the part's drawing. ``build``, ``wire``, then
    ``sync`` and ``show_plan`` / ``show_at`` as the app publishes and plays."""

    def __init__(self, ctx: Context, accept_part: Accept | None = None, hint: str = "") -> None:
        """``accept_part``: what Load part does with a file (None: no button)."""
        self.ctx = ctx
        self._accept_part = accept_part
        self._part_hint = hint
        self.task: TaskPlan | None = None
        """The task being shown (None: a plain move)."""
        self._bounds: np.ndarray | None = None
        self._nodes: dict[str, Any] = {}
        self._shown: tuple[str, ...] = ()

    # ------------------------------------------------------------------- building

    def build(self, gui: viser.GuiApi) -> None:
        scene = self.ctx.scene
        p = scene.payload
        box = p.box_m if p is not None and p.box_m is not None else DEFAULT_BOX_M
        with gui.add_folder("Payload", order=ORDER_PAYLOAD, expand_by_default=p is not None):
            self.on = gui.add_checkbox(
                "carry a part", initial_value=p is not None and p.held,
                hint="the part held by the suction cup, checked like a link of the arm",
            )  # fmt: skip
            self.size = [
                gui.add_text(f"size {axis} (m)", f"{v:g}", hint=hint)
                for axis, v, hint in zip(
                    "xyz",
                    box,
                    ("along x", "along the rail", "below the cup face"),
                    strict=True,
                )
            ]
            self.part = gui.add_markdown(part_markdown(p))
            self.load_part = (
                gui.add_upload_button("Load part", icon=viser.Icon.UPLOAD, hint=self._part_hint)
                if self._accept_part is not None
                else None
            )
        with gui.add_folder("Task", order=ORDER_TASK, expand_by_default=bool(scene.task)):
            self.steps = gui.add_markdown(steps_markdown(scene, None))
            self.step_now = gui.add_markdown("")
            self.goal = gui.add_text("goal of a new step (x, z)", "0.80, 0.25")
            self.pick_goal = gui.add_button(
                "Pick the new step's goal", hint="click a cell of the plane: its centre"
            )
            self.then = gui.add_dropdown("then", THEN, initial_value="-")
            self.add = gui.add_button("Add step")
            self.step = gui.add_dropdown("step", step_options(scene), initial_value=NO_STEP)
            self.remove = gui.add_button("Remove step", hint="the step chosen above")
        self.wire()

    def wire(self) -> None:
        ctx = self.ctx

        @self.on.on_update
        def _(event: viser.GuiEvent[Any]) -> None:
            if not ctx.is_quiet():
                self._set_payload(bool(event.target.value), event.client)

        for k, handle in enumerate(self.size):

            @handle.on_update
            def _(event: viser.GuiEvent[Any], k: int = k) -> None:
                if not ctx.is_quiet():
                    self._set_size(k, str(event.target.value), event.client)

        @self.add.on_click
        def _(event: viser.GuiEvent[Any]) -> None:
            self.add_step(str(self.goal.value), str(self.then.value), event.client)

        @self.remove.on_click
        def _(event: viser.GuiEvent[Any]) -> None:
            chosen = str(self.step.value)
            if chosen == NO_STEP:
                n = len(ctx.scene.task)
                why = "choose one in 'step'" if n else "the task has no steps"
                ctx.notify(event.client, "No step removed", why)
                return
            self.remove_step(int(chosen) - 1, event.client)

        if self.load_part is not None and self._accept_part is not None:
            accept = self._accept_part

            @self.load_part.on_upload
            def _(event: viser.GuiEvent[viser.GuiUploadButtonHandle]) -> None:
                f = event.target.value
                accept(str(f.name), bytes(f.content), event.client)

        @self.pick_goal.on_click
        def _(event: viser.GuiEvent[Any]) -> None:
            self.ctx.server.scene.remove_click_callback(self.on_scene_click)
            self.ctx.server.scene.on_click()(self.on_scene_click)

    def on_scene_click(self, event: viser.SceneClickEvent) -> None:
        """A click after *Pick the new step's goal*: the new step's goal becomes the
        centre of the cell the view ray hits on the plane (a pick or place point is best
        a cell centre: the planner vouches for it)."""
        ctx = self.ctx
        o = np.asarray(event.ray_origin, dtype=float)
        d = np.asarray(event.ray_direction, dtype=float)
        with ctx.lock:
            ctx.server.scene.remove_click_callback(self.on_scene_click)
            xz = self.cell_centre_hit(o, d)
            if xz is None:
                ctx.notify(event.client, "Goal not set", "the click missed the working plane")
                return
            set_value(self.goal, f"{xz[0]:.6g}, {xz[1]:.6g}")

    def cell_centre_hit(
        self, origin: np.ndarray, direction: np.ndarray
    ) -> tuple[float, float] | None:
        """The centre (x, z) of the cell a view ray hits on the plane, or None."""
        scene = self.ctx.scene
        if abs(direction[1]) < 1e-9:
            return None
        s = (scene.plane_y_m - origin[1]) / direction[1]
        p = origin + s * direction
        g = scene.grid
        (x0, x1), (z0, z1) = g.x_range, g.z_range
        if s < 0 or not (x0 <= p[0] <= x1 and z0 <= p[2] <= z1):
            return None
        c = g.centres_of(np.array([g.cell_of((float(p[0]), float(p[2])))]))[0]
        return float(c[0]), float(c[1])

    # -------------------------------------------------------------------- editing

    def _set_payload(self, on: bool, client: viser.ClientHandle | None) -> bool:
        sizes = [_num(str(h.value)) for h in self.size]

        def mutate(d: dict[str, Any]) -> None:
            if on:
                pd = d.get("payload") if isinstance(d.get("payload"), dict) else None
                d["payload"] = dict(pd or {"name": DEFAULT_NAME, "box": sizes})
                d["payload"]["held"] = True
            elif "payload" in d and not d.get("task"):
                del d["payload"]
            elif "payload" in d:  # a task picks it: keep the part, the cup starts empty
                d["payload"] = {**d["payload"], "held": False}

        return self.ctx.edit(mutate, client)

    def _set_size(self, k: int, text: str, client: viser.ClientHandle | None) -> bool:
        def mutate(d: dict[str, Any]) -> None:
            pd = d.get("payload")
            if not isinstance(pd, dict) or "box" not in pd:
                pd = {"name": DEFAULT_NAME, "box": list(DEFAULT_BOX_M), "held": False}
            box = list(pd["box"]) if isinstance(pd.get("box"), list) else list(DEFAULT_BOX_M)
            box[k] = _num(text)
            # A size typed makes the part a box (a loaded mesh part is dropped).
            rest = {k: v for k, v in pd.items() if k not in ("mesh", "scale", "pose")}
            d["payload"] = {**rest, "box": box}

        return self.ctx.edit(mutate, client)

    def add_step(self, goal_text: str, then: str, client: viser.ClientHandle | None) -> bool:
        """Append a step (goal typed "x, z"; then pick / place / -)."""
        parts = [p.strip() for p in str(goal_text).split(",")]
        goal = [_num(p) for p in parts]

        def mutate(d: dict[str, Any]) -> None:
            step: dict[str, Any] = {"goal": goal}
            if then in ("pick", "place"):
                step["then"] = then
            d["task"] = [*(d.get("task") or []), step]

        return self.ctx.edit(mutate, client)

    def remove_step(self, k: int, client: viser.ClientHandle | None) -> bool:
        """Remove step k (0-based) of the task; the last one removed leaves a plain move."""

        n = len(self.ctx.scene.task)
        if not 0 <= k < n:
            self.ctx.notify(client, "No step removed", f"task: has steps 1 to {n}, not {k + 1}")
            return False

        def mutate(d: dict[str, Any]) -> None:
            steps = list(d.get("task") or [])
            del steps[k]
            if steps:
                d["task"] = steps
            else:
                d.pop("task", None)

        return self.ctx.edit(mutate, client)

    def sync(self) -> None:
        """The folders' values from the app's scene (a switch, an undo, a refused edit)."""
        scene = self.ctx.scene
        p = scene.payload
        with self.ctx.quiet():
            set_value(self.on, p is not None and p.held)
            if p is not None and p.box_m is not None:
                for h, v in zip(self.size, p.box_m, strict=True):
                    set_value(h, f"{v:g}")
            self._sync_steps()
        self.part.content = part_markdown(p)
        self.steps.content = steps_markdown(scene, self.task)

    def after_edit(self, before: Scene) -> None:
        """The step list and the part's line follow an accepted edit at once (the plan
        follows later)."""
        self.part.content = part_markdown(self.ctx.scene.payload)
        with self.ctx.quiet():
            self._sync_steps()

    def _sync_steps(self) -> None:
        """The step dropdown's options: one per step of the scene's task."""
        options = step_options(self.ctx.scene)
        if tuple(self.step.options) != options:
            keep = str(self.step.value)
            self.step.options = options
            set_value(self.step, keep if keep in options else NO_STEP)

    # -------------------------------------------------------------------- drawing

    def show(self, outcome: Outcome, refines: Plan | None) -> None:
        if refines is None:  # a refined plan has the same path and part
            self.show_plan(outcome.plan)

    def show_plan(self, plan: Plan | None) -> None:
        """Draw the part for a new plan: held under the cup, lying before its pick, put
        down after its place (each shown at the playback time it is there)."""
        server = self.ctx.server
        self.task = None if plan is None else plan.task
        self._bounds = None
        for node in self._nodes.values():
            node.remove()
        self._nodes = {}
        self._shown = ()
        scene = self.ctx.scene
        self.steps.content = steps_markdown(scene, self.task)
        self.step_now.content = ""
        self.part.content = part_markdown(scene.payload)
        with self.ctx.quiet():
            self._sync_steps()
        payload = scene.payload
        if payload is None:
            return
        cup = self._cup_node()
        if cup is not None:
            self._nodes["held"] = _add_part(server, f"{cup}/payload", payload)
        if self.task is not None:
            from app.planning.task import step_bounds_s

            self._bounds = step_bounds_s(self.task)
            first, last = self.task.steps[0], self.task.steps[-1]
            for key, st in (("lying", first), ("placed", last)):
                extra = st.plan.scene.obstacles[len(scene.obstacles) :]
                if extra:
                    self._nodes[key] = _add_obstacle(server, f"/payload_{key}", extra[0].shape)
        self.show_at(0.0)

    def show_at(self, t_s: float) -> None:
        """The part where it is at time t_s of the motion, and the step playing."""
        task = self.task
        if task is None or self._bounds is None:
            held = self.ctx.scene.payload is not None and self.ctx.scene.payload.held
            self._show(("held",) if held else ())
            return
        from app.planning.task import step_at

        k = step_at(task, t_s)
        st = task.steps[k]
        shown = []
        if st.held:
            shown.append("held")
        picked = any(s.then == "pick" for s in task.steps[:k])
        placed = any(s.then == "place" for s in task.steps[:k])
        if not picked and not st.held and not placed:
            shown.append("lying")
        if placed and not st.held:
            shown.append("placed")
        self._show(tuple(shown))
        goal = self.ctx.scene.task[st.index].goal_xz_m if self.ctx.scene.task else None
        what = f", then {st.then}" if st.then else ""
        load = "holding the part" if st.held else "empty"
        where = f" → ({goal[0]:.3f}, {goal[1]:.3f})" if goal else ""
        text = f"**Step {k + 1} of {len(task.steps)}**{where}, {load}{what}"
        if self.step_now.content != text:
            self.step_now.content = text

    def _show(self, shown: tuple[str, ...]) -> None:
        if shown == self._shown:
            return
        for key, node in self._nodes.items():
            node.visible = key in shown
        self._shown = shown

    def _cup_node(self) -> str | None:
        """The scene-node path of carry_cup's frame in the drawn robot (the part is its
        child, so it moves with the arm), or None without a robot drawing."""
        urdf = getattr(self.ctx, "_urdf", None)
        if urdf is None:
            return None
        parent = {j.child: j.parent for j in urdf.joint_map.values()}
        chain = [self.ctx.planner.robot.link_names[4]]  # the tool (cup) link
        while chain[-1] in parent and parent[chain[-1]] != urdf.base_link:
            chain.append(parent[chain[-1]])
        return "/robot/visual/" + "/".join(reversed(chain))


def _add_part(server: viser.ViserServer, name: str, payload: Payload) -> Any:
    """The part's solid in the cup frame: its box, or its mesh (offset applied)."""
    if payload.box_m is not None:
        return server.scene.add_box(
            name, PART_COLOUR, payload.box_m, position=tuple(payload.T_cup_part()[:3, 3])
        )
    assert payload.mesh is not None
    return server.scene.add_mesh_simple(
        name, payload.vertices_cup_m(), np.asarray(payload.mesh.faces), color=PART_COLOUR
    )


def _add_obstacle(server: viser.ViserServer, name: str, shape: Any) -> Any:
    """The part lying in the world (a box from its rect and depth, or its mesh)."""
    faces = getattr(shape, "faces", None)
    if faces is None:  # a part lying is a bounded rectangle or a mesh (the schema's two)
        (x0, z0, x1, z1), (y0, y1) = shape.rect_m, shape.depth_m
        return server.scene.add_box(
            name,
            PART_COLOUR,
            (x1 - x0, y1 - y0, z1 - z0),
            position=((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2),
        )
    return server.scene.add_mesh_simple(
        name, np.asarray(shape.vertices_m), np.asarray(faces), color=PART_COLOUR
    )
