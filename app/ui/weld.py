"""The Weld room: the job's torch angle and weld speed in the Weld folder, and the seams
drawn in 3-D, their welded part growing while playback plays a welding segment.

The folder edits the scene document like every other control (:func:`wire_number`: a
value is applied at once when the schema takes it, reviewed once the typing pauses, a
refused one is a notification naming the key and the box shows the value in force
again), so each change replans the whole job (newest request wins) and enters the undo /
redo history. *seam* chooses what the boxes edit: every seam (the scene's default torch
angle, and each seam's own value) or one seam's own values.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from app.ui.context import Room
from app.ui.controls import ORDER_ENDS, on_value, set_value, show_number, wire_number
from app.ui.job import Segment, seams_done, segments_of

if TYPE_CHECKING:
    import viser

    from app.planning.result import Plan
    from app.scene import Scene
    from app.ui.context import Context
    from app.ui.state import Outcome

ORDER_WELD = ORDER_ENDS + 6.0
"""After the Task folder."""
ALL_SEAMS = "all seams"
TORCH_RANGE_DEG = (-45.0, 45.0)
"""The torch angle slider's range (the schema takes up to +-90 degrees)."""
SPEED_RANGE_MMPS = (1.0, 30.0)
"""The weld speed slider's range, mm/s (any speed > 0 is taken)."""
SEAM_COLOUR = (255, 140, 0)
"""A seam still to weld: orange, apart from the obstacles' muted tones and the part's green."""
WELDED_COLOUR = (200, 0, 0)
"""The welded part of a seam: deep red, drawn thicker over the seam."""
SEAM_THICKNESS_M = 0.004
WELDED_THICKNESS_M = 0.008


def seam_options(scene: Scene) -> tuple[str, ...]:
    """The seam dropdown: every seam, then each seam by name."""
    return (ALL_SEAMS, *(s.name for s in scene.weld.seams))


def shown_values(scene: Scene, chosen: str) -> tuple[float, float | None]:
    """(torch angle deg, weld speed mm/s) the boxes show for the choice: one seam's own,
    or for every seam the default angle and the first seam's speed (the Weld folder's
    table shows each seam's); None without seams."""
    w = scene.weld
    seam = next((s for s in w.seams if s.name == chosen), w.seams[0] if w.seams else None)
    angle = w.torch_angle_deg if chosen == ALL_SEAMS or seam is None else seam.torch_angle_deg
    return angle, None if seam is None else seam.speed_mps * 1e3


def set_torch_angle(d: dict[str, Any], chosen: str, angle_deg: float) -> None:
    """Put a torch angle into a scene document: one seam's own, or the default and every
    seam's own (so that every seam is welded at it)."""
    weld = d.setdefault("weld", {})
    seams = weld.get("seams") or []
    if chosen == ALL_SEAMS:
        weld["torch_angle_deg"] = angle_deg
        for s in seams:
            if isinstance(s, dict) and "torch_angle_deg" in s:
                s["torch_angle_deg"] = angle_deg
        return
    _seam_doc(seams, chosen)["torch_angle_deg"] = angle_deg


def set_speed(d: dict[str, Any], chosen: str, speed_mps: float) -> None:
    """Put a weld speed (m/s) into a scene document: one seam's, or every seam's."""
    seams = (d.get("weld") or {}).get("seams") or []
    for k, s in enumerate(seams):
        if chosen == ALL_SEAMS or _seam_name(s, k) == chosen:
            s["speed_mps"] = speed_mps


def _seam_name(s: object, k: int) -> str:
    """A seam's name as the scene parses it (unnamed: "seam 1", "seam 2", ...)."""
    name = s.get("name") if isinstance(s, dict) else None
    return str(name).strip() if name is not None else f"seam {k + 1}"


def _seam_doc(seams: list[Any], name: str) -> dict[str, Any]:
    for k, s in enumerate(seams):
        if _seam_name(s, k) == name and isinstance(s, dict):
            return s
    raise KeyError(name)


@dataclass
class WeldHandles:
    """The Weld folder."""

    folder: viser.GuiFolderHandle
    seams: viser.GuiMarkdownHandle
    """Each seam: its kind, length, torch angle and speed."""
    seam: viser.GuiDropdownHandle[str]
    """What the two boxes below edit: every seam, or one."""
    torch: viser.GuiSliderHandle[float]
    speed: viser.GuiSliderHandle[float]


def seams_markdown(scene: Scene) -> str:
    w = scene.weld
    if not w.seams:
        return "No seams: the job has no welding (``weld.seams`` in the scene file)."
    rows = ["| seam | along | mm | torch ° | mm/s |", "|---|---|---|---|---|"]
    for s in w.seams:
        rows.append(
            f"| {s.name} | {s.kind} | {s.length_m * 1e3:.0f} | {s.torch_angle_deg:g} | "
            f"{s.speed_mps * 1e3:g} |"
        )
    return "\n".join(rows)


class Weld(Room):
    """The Weld folder and the seams in 3-D; ``show_at`` follows playback."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self.handles: WeldHandles | None = None
        self.segments: tuple[Segment, ...] = ()
        """The timeline of the plan shown (its welding segments grow the seams)."""
        self._drawn: tuple[Any, ...] = ()
        """What the seam lines show now: (name, from, to) per seam."""
        self._nodes: dict[str, Any] = {}
        self._done: dict[str, float] = {}

    def _h(self) -> WeldHandles:
        assert self.handles is not None, "the Weld folder before it was built"
        return self.handles

    # ------------------------------------------------------------------- building

    def build(self, gui: viser.GuiApi) -> None:
        ctx = self.ctx
        scene = ctx.scene
        angle, speed = shown_values(scene, ALL_SEAMS)
        folder = gui.add_folder("Weld", order=ORDER_WELD, expand_by_default=bool(scene.weld.seams))
        with folder:
            md = gui.add_markdown(seams_markdown(scene))
            seam = gui.add_dropdown(
                "seam", seam_options(scene), initial_value=ALL_SEAMS,
                hint="what the torch angle and speed below set: every seam, or one seam's own",
            )  # fmt: skip
            torch = gui.add_slider(
                "torch angle (deg)", min=TORCH_RANGE_DEG[0], max=TORCH_RANGE_DEG[1], step=0.5,
                initial_value=float(angle),
                hint="the gun's axis from straight down, turned towards +x (0: straight down)",
            )  # fmt: skip
            speed_box = gui.add_slider(
                "weld speed (mm/s)", min=SPEED_RANGE_MMPS[0], max=SPEED_RANGE_MMPS[1], step=0.5,
                initial_value=float(speed if speed is not None else 10.0),
                hint="the nozzle's speed along the seam, millimetres per second",
            )  # fmt: skip
        self.handles = WeldHandles(folder, md, seam, torch, speed_box)
        disabled = not scene.weld.seams
        torch.disabled = speed_box.disabled = seam.disabled = disabled
        on_value(ctx, seam, lambda v, c: self._show_values())

        def torch_key() -> str | None:
            return self._key("torch_angle_deg")

        def speed_key() -> str | None:
            return self._key("speed_mps")

        def apply_torch(v: float) -> str | None:
            chosen = str(self._h().seam.value)
            return ctx.try_edit(lambda d: set_torch_angle(d, chosen, v))

        def apply_speed(v: float) -> str | None:
            if not v > 0:
                return f"{speed_key()}: must be a number > 0 (mm/s in the box), got {v:g}"
            chosen = str(self._h().seam.value)
            return ctx.try_edit(lambda d: set_speed(d, chosen, v / 1e3))

        wire_number(ctx, torch, torch_key, apply_torch, TORCH_RANGE_DEG)
        wire_number(ctx, speed_box, speed_key, apply_speed, SPEED_RANGE_MMPS)
        self.draw_seams()

    def _key(self, what: str) -> str | None:
        """The scene key a box edits now (None: there are no seams to edit)."""
        seams = self.ctx.scene.weld.seams
        if not seams:
            return None
        chosen = str(self._h().seam.value)
        if chosen == ALL_SEAMS:
            return (
                "weld.torch_angle_deg" if what == "torch_angle_deg" else "weld.seams[*].speed_mps"
            )
        k = next((k for k, s in enumerate(seams) if s.name == chosen), 0)
        return f"weld.seams[{k}].{what}"

    # -------------------------------------------------------------------- syncing

    def _show_values(self) -> None:
        """The boxes show the values of what *seam* chooses."""
        h, scene = self._h(), self.ctx.scene
        angle, speed = shown_values(scene, str(h.seam.value))
        with self.ctx.quiet():
            show_number(h.torch, float(angle), TORCH_RANGE_DEG)
            if speed is not None:
                show_number(h.speed, float(speed), SPEED_RANGE_MMPS)

    def sync(self) -> None:
        if self.handles is None:
            return
        h, scene = self.handles, self.ctx.scene
        options = seam_options(scene)
        with self.ctx.quiet():
            if tuple(h.seam.options) != options:
                keep = str(h.seam.value)
                h.seam.options = options
                set_value(h.seam, keep if keep in options else ALL_SEAMS)
        h.torch.disabled = h.speed.disabled = h.seam.disabled = not scene.weld.seams
        h.seams.content = seams_markdown(scene)
        self._show_values()
        self.draw_seams()

    def after_edit(self, before: Scene) -> None:
        if self.handles is not None:
            self._h().seams.content = seams_markdown(self.ctx.scene)
        self.draw_seams()

    def reset(self) -> None:
        """Another scene: the folder is built again, open when the scene has seams
        (viser 1.1.1 cannot open a folder once it is built)."""
        self.segments = ()
        if self.handles is not None:
            self.ctx.entries.flush()  # reviews of the old boxes run while those exist
            self.handles.folder.remove()
            self.build(self.ctx.server.gui)

    # -------------------------------------------------------------------- drawing

    def show(self, outcome: Outcome, refines: Plan | None) -> None:
        p = outcome.plan
        if refines is None:
            ok = p is not None and self.ctx.robot_ok
            self.segments = segments_of(p, self.ctx.planner.robot) if ok and p else ()
            self._done = {}
            self.show_at(0.0)

    def draw_seams(self) -> None:
        """A line per seam of the scene (redrawn only when the seams moved)."""
        seams = self.ctx.scene.weld.seams
        drawn = tuple((s.name, s.from_xyz_m, s.to_xyz_m) for s in seams)
        if drawn == self._drawn:
            return
        for node in self._nodes.values():
            node.remove()
        self._nodes, self._done = {}, {}
        self._drawn = drawn
        sc = self.ctx.server.scene
        for k, (name, a, b) in enumerate(drawn):
            pts = np.array([[a, b]], dtype=np.float32)
            self._nodes[f"seam{k}"] = sc.add_line_segments(
                f"/seams/{k}/line", pts, colors=SEAM_COLOUR, thickness=SEAM_THICKNESS_M
            )
            self._nodes[f"done{k}"] = sc.add_line_segments(
                f"/seams/{k}/welded", pts, colors=WELDED_COLOUR, thickness=WELDED_THICKNESS_M,
                visible=False,
            )  # fmt: skip
            self._nodes[f"label{k}"] = sc.add_label(
                f"/seams/{k}/name", name, position=np.asarray(a, dtype=float),
                font_size_mode="screen", font_screen_scale=0.7,
            )  # fmt: skip

    def show_at(self, t_s: float) -> None:
        """The welded part of each seam at time t_s of the job."""
        done = seams_done(self.segments, t_s) if self.segments else {}
        if done == self._done:
            return
        for k, (name, a, b) in enumerate(self._drawn):
            f = done.get(name, 0.0)
            if f == self._done.get(name, 0.0):
                continue
            node = self._nodes[f"done{k}"]
            if f <= 0:
                node.visible = False
                continue
            a_, b_ = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
            node.points = np.array([[a_, a_ + f * (b_ - a_)]], dtype=np.float32)
            node.visible = True
        self._done = done
