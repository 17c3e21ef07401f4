"""A new user's first hour, scripted: the app in headless Chromium, every control.

    python scripts/walkthrough.py OUT_DIR [--port N]

Starts the app on a free loopback port, drives Debian's /usr/bin/chromium (1400 x 900,
through playwright; never ``playwright install``) through the scenes, the cost methods
and weightings, the number boxes (good, refused, clamped and unusual values), picking,
pinning, the chart, playback, the camera presets, the downloads, two third-party CAD
files (scripts/walkthrough_cad.py) and the robot's whole job (scripts/walkthrough_job.py,
``--only job``), and saves numbered
screenshots into OUT_DIR with a line each in OUT_DIR/walkthrough.txt saying what was
checked. Exits 1 if a check failed. The app is stopped at the end, whatever happened.
"""

from __future__ import annotations

import argparse
import contextlib
import socket
import sys
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

# The browser tests' launch flags and selectors are the one source of truth here.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "e2e"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from browser_helpers import (
    CHROMIUM,
    CHROMIUM_ARGS,
    gui_row,
    labels_overlap,
    orbit,
    project,
    wait_for,
)

VIEWPORT = {"width": 1400, "height": 900}
BOX = "input:not([type=hidden]):not([type=checkbox])"
"""A row's typing box (a slider's number box has type=text, a text box no type)."""


class Walk:
    """Numbered screenshots and a log of checks."""

    def __init__(self, out: Path, app: Any, page: Any) -> None:
        self.out, self.app, self.page = out, app, page
        self.n = 0
        self.failed: list[str] = []
        self.log = (out / "walkthrough.txt").open("w")

    def note(self, text: str) -> None:
        print(text, flush=True)
        self.log.write(text + "\n")
        self.log.flush()

    def check(self, ok: object, what: str) -> None:
        self.note(f"    {'ok  ' if ok else 'FAIL'} {what}")
        if not ok:
            self.failed.append(what)

    def shot(self, name: str, what: str, locator: Any = None) -> None:
        self.n += 1
        path = self.out / f"{self.n:02d}_{name}.png"
        time.sleep(0.8)  # the last messages render
        (locator or self.page).screenshot(path=str(path))
        self.note(f"{path.name}: {what}")

    only = ""
    """Run only the steps whose title holds this (``--only``), case-insensitive."""

    def step(self, title: str, fn: Callable[[], None]) -> None:
        if self.only.lower() not in title.lower():
            return
        self.note(f"== {title}")
        try:
            fn()
        except Exception as e:  # record it and walk on: the next steps still say something
            self.failed.append(f"{title}: {type(e).__name__}: {e}")
            self.note(f"    FAIL {title}: {type(e).__name__}: {e}")
            self.note(traceback.format_exc())

    # ------------------------------------------------------------------ helpers

    def idle(self) -> None:
        assert self.app.wait_idle(60), "the planner did not finish"
        time.sleep(0.3)

    def client(self) -> Any:
        return list(self.app.server.get_clients().values())[-1]

    def close_toasts(self) -> None:
        for button in self.page.locator(".mantine-Notification-closeButton").all():
            with contextlib.suppress(Exception):
                button.click(timeout=1000)

    def toast(self, title: str, timeout: float = 10.0) -> bool:
        try:
            self.page.get_by_text(title, exact=True).first.wait_for(timeout=timeout * 1000)
            return True
        except Exception:
            return False

    def button(self, name: str) -> Any:
        return self.page.get_by_role("button", name=name, exact=True)

    def choose(self, label: str, option: str) -> None:
        """A dropdown row: open it, click the option."""
        gui_row(self.page, label).locator("input").first.click()
        self.page.get_by_role("option", name=option, exact=True).click()

    def type_into(self, label: str, text: str) -> None:
        """Type into a row's box as a user does: select all, type, leave with Tab."""
        box = gui_row(self.page, label).locator(BOX).first
        box.click()
        box.press("Control+a")
        box.type(text, delay=60)
        box.press("Tab")

    def box_value(self, label: str) -> str:
        return str(gui_row(self.page, label).locator(BOX).first.input_value())

    def camera(self, name: str) -> None:
        self.button(name).click()
        self.page.mouse.move(5, 450)  # off the button: its hint would cover the panel
        want = np.asarray(self.app.scenes.camera_preset(name)[0])
        wait_for(
            lambda: np.allclose(self.client().camera.position, want, atol=1e-3),
            10,
            "the camera preset",
        )
        time.sleep(0.5)

    def pixel_of(self, cell: tuple[int, int]) -> tuple[float, float]:
        s, cam = self.app.scene, self.client().camera
        x, z = s.grid.centres_of(np.array([cell]))[0]
        box = self.page.locator("canvas").first.bounding_box()
        u, v = project(
            np.array([x, s.plane_y_m, z]),
            np.asarray(cam.position, float),
            np.asarray(cam.look_at, float),
            np.array([0.0, 0.0, 1.0]),
            float(cam.fov),
            (box["width"], box["height"]),
        )
        return box["x"] + u - 0.5, box["y"] + v - 0.5  # viser 1.1.1: half a pixel off

    def scroll_to(self, text: str) -> None:
        self.page.get_by_text(text, exact=True).first.scroll_into_view_if_needed()
        time.sleep(0.3)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def walk(w: Walk, gate: threading.Event) -> None:
    app, page = w.app, w.page

    def first_plan() -> None:
        # The worker is held at its first plan: what a cold start shows meanwhile.
        text = app.playback.handles.motion.content
        w.check("first plan is being computed" in text, "Playback says the first plan is computing")
        w.shot("first_plan_computing", "arm at its rest pose while the first plan computes")
        gate.set()
        w.idle()
        w.check(app.outcome.plan is not None, "the first plan arrives")
        w.check(page.title() == "narrowspace: product_box", f"tab title {page.title()!r}")
        w.close_toasts()
        w.shot("default_scene", "the default scene: heat map, paths, legend and colour bar")

    def cameras() -> None:
        for name in ("Face the plane", "From the front", "Whole robot"):
            w.camera(name)
            w.shot(name.lower().replace(" ", "_"), f"camera preset {name}")
        w.camera("From the front")
        orbit(page)
        w.check(
            not labels_overlap(app, w.client()),
            "after an orbit no two obstacle labels overlap on screen",
        )
        w.shot("orbit_labels", "after an orbit: labels apart")
        w.camera("Face the plane")

    def methods() -> None:
        for method in ("uniform", "empirical", "paper"):
            w.choose("Method", method)
            wait_for(lambda m=method: app.scene.cost.method == m, 10, f"method {method}")
            w.idle()
            img = np.asarray(app.view.nodes["heat"].image)
            free = ~app.outcome.plan.geometry.occupied
            dark = (img.max(axis=2) < 40).mean()
            w.check(dark < 0.01, f"{method}: no black heat-map cells ({dark:.1%} dark pixels)")
            bar = app.weights.handles.colour_bar.content
            w.check("G, entering cost" in bar, f"{method}: colour bar shown")
            if method == "empirical":
                w.check("0 at start and goal" in bar, "empirical: the bar explains G = 0")
            w.check(bool(free.any()), "free cells exist")
            w.scroll_to("Weights")
            w.shot(f"method_{method}", f"method {method}: heat map and colour bar")

    def weighting() -> None:
        name = app.scene.obstacles[0].name
        gaps = {}
        # The paper's setting (end-effector only): with the arm's feasibility map the path
        # has no room to move in this box, whatever the weights.
        gui_row(page, "Arm constraints").locator("input[type=checkbox]").first.click()
        wait_for(lambda: not app.scene.search.arm_constraints, 10, "arm constraints off")
        for mode in ("divide", "multiply"):
            option = next(t for t in app.weights.handles.weighting.options if t.startswith(mode))
            w.choose("Weighting", option)
            wait_for(lambda m=mode: app.scene.cost.weighting == m, 10, f"weighting {mode}")
            for value in ("0.1", "10"):
                w.type_into(name, value)
                wait_for(
                    lambda v=value: app.scene.obstacles[0].weight == float(v), 10, "the weight"
                )
                w.idle()
                p = app.outcome.plan
                gaps[mode, value] = float(
                    p.geometry.dmin[0][p.path_cells[:, 0], p.path_cells[:, 1]].min()
                )
            hint = app.weights.handles.weights[0].hint
            w.check(
                ("closer" in hint) if mode == "divide" else ("further away" in hint),
                f"{mode}: the hint says what a larger weight does",
            )
            w.shot(f"weighting_{mode}", f"weighting {mode}, {name} at 10, end-effector only")
        w.note(f"    min distance to {name} (cells) by (weighting, weight): {gaps}")
        w.check(gaps["divide", "10"] < gaps["divide", "0.1"], "divide: a larger weight, closer")
        w.check(
            gaps["multiply", "10"] > gaps["multiply", "0.1"], "multiply: a larger weight, further"
        )
        option = next(t for t in app.weights.handles.weighting.options if t.startswith("divide"))
        w.choose("Weighting", option)
        wait_for(lambda: app.scene.cost.weighting == "divide", 10, "divide again")
        gui_row(page, "Arm constraints").locator("input[type=checkbox]").first.click()
        wait_for(lambda: app.scene.search.arm_constraints, 10, "arm constraints on")
        w.idle()

    def number_boxes() -> None:
        name = app.scene.obstacles[0].name
        w.close_toasts()
        # Typed and left at once with Tab: 25 arrives (then it is in force, with a note),
        # or the browser clamps it to the slider's end (10) before anything is sent, and
        # the app says so and widens the slider. Never silent.
        w.type_into(name, "25")
        said = w.toast("Beyond the slider", 5) or w.toast("At the slider's end", 5)
        w.check(said, "typed 25, Tab at once: in force with a note, or clamped and said")
        w.shot("weight_25_fast", "25 typed and left at once: never clamped without a word")
        w.close_toasts()
        w.type_into(name, "25")  # again, into the widened slider
        wait_for(lambda: app.scene.obstacles[0].weight == 25.0, 10, "the weight 25")
        w.check(app.scene.obstacles[0].weight == 25.0, "typed again: 25 is in force")
        w.check(w.box_value(name) == "25", f"the box shows 25 ({w.box_value(name)!r})")
        w.shot("weight_25", "a weight of 25 typed again: in force, the slider widened")
        w.type_into(name, "5")
        w.idle()
        w.close_toasts()
        gui_row(page, "Auto C").locator("input[type=checkbox]").first.click()
        wait_for(lambda: app.scene.cost.C is not None, 10, "manual C")
        w.idle()
        good_c = app.scene.cost.C
        w.type_into("C", "abc")
        w.check(w.toast("Change refused"), "C = abc: refused with a notification")
        wait_for(lambda: w.box_value("C") != "abc", 10, "the C box restored")
        c_now = app.scene.cost.C
        w.check(c_now == good_c, f"C stays {good_c:g}; the box shows {w.box_value('C')}")
        w.shot("c_abc", "C = abc refused; the box shows the C in force")
        w.close_toasts()
        w.type_into("C", "0.5")
        w.check(w.toast("C below Auto C"), "C = 0.5: a note that G drops below 1")
        w.idle()
        w.shot("c_half", "C = 0.5 in force, with the note")
        gui_row(page, "Auto C").locator("input[type=checkbox]").first.click()
        wait_for(lambda: app.scene.cost.C is None, 10, "auto C")
        w.idle()
        w.close_toasts()

    def picking() -> None:
        w.camera("Face the plane")
        w.button("Pick start").click()
        wait_for(lambda: app.picking.kind == "start", 10, "pick mode")
        w.check(w.toast("Pick start"), "the Pick start prompt shows")
        w.shot("pick_armed", "pick mode armed: prompt, button says how to cancel")
        page.keyboard.press("Escape")
        wait_for(lambda: app.picking.kind is None, 10, "Esc cancels")
        prompt = page.get_by_text("Click a free cell of the plane to set the start", exact=False)
        with contextlib.suppress(AssertionError):
            wait_for(lambda: prompt.count() == 0, 5, "the prompt to close")
        w.check(prompt.count() == 0, "Esc cancels pick mode and closes its prompt")
        w.button("Pick goal").click()
        wait_for(lambda: app.picking.kind == "goal", 10, "pick goal")
        w.button("Cancel picking (Esc)").click()
        wait_for(lambda: app.picking.kind is None, 10, "second click cancels")
        w.check(True, "a second click on the armed button cancels")
        p = app.outcome.plan
        wall = tuple(int(v) for v in np.argwhere(p.geometry.masks[1])[5])
        w.button("Pick goal").click()
        wait_for(lambda: app.picking.kind == "goal", 10, "pick goal")
        time.sleep(0.3)
        page.mouse.click(*w.pixel_of(wall))
        w.check(w.toast("Goal not set"), "a click on an obstacle is refused")
        w.check(app.picking.kind == "goal", "pick mode stays armed after the refused click")
        w.shot("pick_refused", "refused click: still armed")
        free = np.argwhere(~p.blocked)
        cell = tuple(int(v) for v in free[np.argmin(np.abs(free - np.array([15, 5])).sum(axis=1))])
        page.mouse.click(*w.pixel_of(cell))
        wait_for(lambda: app.scene.goal.cell_in(app.scene.grid) == cell, 10, f"goal {cell}")
        w.idle()
        time.sleep(0.5)
        w.check(app.picking.kind is None, "a good click ends pick mode")
        prompt = page.get_by_text("Click a free cell of the plane to set the goal", exact=False)
        with contextlib.suppress(AssertionError):
            wait_for(lambda: prompt.count() == 0, 5, "the prompt to close")
        w.check(prompt.count() == 0, "the prompt closed after the pick")
        w.shot("picked_goal", f"goal picked at {cell}")

    def pin_and_chart() -> None:
        w.close_toasts()
        w.button("Pin for comparison").click()
        wait_for(lambda: app.results.pinned is not None, 10, "pinned")
        app.weights.handles.weights[0].value = 0.2
        w.idle()
        app.results.handles.path_cell.value = 12
        time.sleep(0.5)
        w.check(app.view.nodes["mark"].visible, "the picked path cell is marked in 3-D")
        w.check(
            np.isfinite(app.results.handles.chart.data[3]).any(),
            "the chart overlays the pinned plan",
        )
        w.shot("pinned_3d", "the pinned plan dashed beside the new one, a path cell marked")
        chart = page.locator(".uplot-container").first
        chart.scroll_into_view_if_needed()
        w.shot("chart", "the chart along the path: units, pinned overlay, picked cell", chart)
        w.button("Clear pinned").click()
        app.weights.handles.weights[0].value = 5.0
        w.idle()

    def playback() -> None:
        pb = app.playback
        w.scroll_to("Playback")
        w.button("Play").click()
        wait_for(lambda: pb.playing, 10, "playing")
        time.sleep(1.0)
        w.button("Pause").click()
        wait_for(lambda: not pb.playing, 10, "paused")
        frac = pb.t_s / float(pb.traj.duration_s)
        app.weights.handles.weights[1].value = 7.0
        w.idle()
        w.check(not pb.playing, "paused stays paused after a replan")
        now = pb.t_s / float(pb.traj.duration_s)
        w.check(abs(now - frac) < 1e-6, f"at the same fraction ({frac:.3f} -> {now:.3f})")
        w.shot("paused_after_replan", "paused mid-motion; the new path shown at that fraction")
        app.weights.handles.weights[1].value = 4.0
        w.idle()

    def scenes() -> None:
        for name in ("tight_gap", "deep_box", "low_start", "cad_box"):
            w.choose("Scene", name)
            wait_for(lambda n=name: app.scene_name == n, 20, f"scene {name}")
            w.idle()
            with contextlib.suppress(AssertionError):
                wait_for(lambda n=name: page.title() == f"narrowspace: {n}", 5, "the title")
            w.check(page.title() == f"narrowspace: {name}", f"tab title {page.title()!r}")
            traj = app.outcome.plan.trajectory if app.outcome.plan else None
            if traj is None:
                text = app.playback.handles.motion.content
                w.check("No arm motion" in text, f"{name}: Playback says why nothing moves")
                from app.motion.collision import clearance

                robot = app.planner.robot
                order = list(robot.urdf_joint_order)
                q = np.array([app.view.robot_cfg[order.index(n)] for n in robot.joint_names])
                c = float(clearance(app.planner.collision_model(app.scene), q))
                w.check(c > 0.02, f"{name}: the resting arm clears every obstacle ({c:.3f} m)")
            if traj is not None:
                w.camera("Face the plane")
            # else the scene's default camera: the resting arm and its label in front
            w.scroll_to("Playback")
            w.shot(f"scene_{name}", f"scene {name}")
        w.choose("Scene", "product_box")
        wait_for(lambda: app.scene_name == "product_box", 20, "back to product_box")
        w.idle()
        gui_row(page, "Arm constraints").locator("input[type=checkbox]").first.click()
        wait_for(lambda: not app.scene.search.arm_constraints, 10, "arm constraints off")
        w.idle()
        w.camera("Face the plane")
        w.shot("arm_constraints_off", "product box, arm constraints off (the paper's setting)")
        gui_row(page, "Arm constraints").locator("input[type=checkbox]").first.click()
        wait_for(lambda: app.scene.search.arm_constraints, 10, "arm constraints on")
        w.idle()

    def check_3d() -> None:
        c = app.outcome.plan.certificate
        w.check(c is not None and c.ok, "the shown motion is certified by the 3-D check")
        text = app.results.handles.result.content
        w.check("3-D check (coal) | ✓" in text, "the Result panel shows the passed 3-D check")
        chart = page.locator(".uplot-container").nth(1)
        chart.scroll_into_view_if_needed()
        w.shot("check_chart", "the 3-D check over time: clearance in mm and the margin", chart)
        s = int(np.argmin(c.clearance_m))
        app.playback.scrub(float(c.time_s[s]))
        w.camera("From the front")
        label = app.view.nodes["closest_label"]
        w.check(label.visible and "mm" in label.text, f"closest pair drawn: {label.text!r}")
        w.shot("closest_pair", "scrubbed to the closest moment: the closest pair in red")
        w.scroll_to("View")
        box = gui_row(page, "Arm slab").locator("input[type=checkbox]").first
        if not box.is_visible():
            page.get_by_text("View", exact=True).first.click()  # the folder starts closed
            box.wait_for(state="visible", timeout=10_000)
        gui_row(page, "Arm slab").locator("input[type=checkbox]").first.click()
        wait_for(lambda: "slab" in app.view.nodes, 10, "the slab drawn")
        w.camera("Whole robot")
        w.shot("arm_slab", "View > Arm slab: the y range the carry arm occupies")
        gui_row(page, "Arm slab").locator("input[type=checkbox]").first.click()
        wait_for(lambda: "slab" not in app.view.nodes, 10, "the slab hidden")

    def editor() -> None:
        from app.ui.editor import obstacle_option

        w.scroll_to("Editor")
        if not gui_row(page, "Obstacle").first.is_visible():
            page.get_by_text("Editor", exact=True).first.click()
        w.camera("Face the plane")
        w.choose("Obstacle", obstacle_option(0, app.scene.obstacles[0].name))
        wait_for(lambda: app.editor.selected == 0, 10, "obstacle 1 selected")
        w.shot("editor_selected", "Editor: the outer front side selected, its handles drawn")
        rect0 = app.scene.obstacles[0].shape.rect_m
        w.type_into("z max (m)", f"{rect0[3] - 0.05:.3f}")
        wait_for(lambda: app.scene.obstacles[0].shape.rect_m != rect0, 10, "the typed edit")
        w.idle()
        got = app.scene.obstacles[0].shape.rect_m[3]
        w.check(abs(got - (rect0[3] - 0.05)) < 1e-6, f"z max typed: {rect0[3]:.3f} -> {got:.3f}")
        w.shot("editor_typed", "the outer front side 5 cm lower, the path replanned")
        w.button("Undo").click()
        wait_for(lambda: app.scene.obstacles[0].shape.rect_m == rect0, 10, "undo")
        w.check(True, "Undo puts the rectangle back")
        w.button("Redo").click()
        wait_for(lambda: app.scene.obstacles[0].shape.rect_m != rect0, 10, "redo")
        w.check(True, "Redo moves it again")
        page.keyboard.press("Control+z")
        wait_for(lambda: app.scene.obstacles[0].shape.rect_m == rect0, 10, "Ctrl+Z")
        w.check(True, "Ctrl+Z undoes")
        w.idle()
        # An x max left of x min is refused and the rectangle stays.
        w.type_into("x max (m)", f"{rect0[0] - 0.05:.3f}")
        refused = w.toast("Change refused")
        w.check(refused, f"x max < x min: 'Change refused' ({app.notifications[-1][1]!r})")
        w.check(app.scene.obstacles[0].shape.rect_m == rect0, "the rectangle is unchanged")
        w.shot("editor_refused", "the refusal, and the number box back at the old value")
        w.close_toasts()
        n = len(app.scene.obstacles)
        w.button("Add rectangle").click()
        wait_for(lambda: len(app.scene.obstacles) == n + 1, 10, "a rectangle added")
        w.idle()
        w.shot("editor_added", "Add rectangle: a new obstacle on free cells, selected")
        w.button("Delete obstacle").click()
        wait_for(lambda: len(app.scene.obstacles) == n, 10, "the rectangle deleted")
        w.idle()
        w.check(True, "Add rectangle then Delete obstacle")
        import tempfile

        import trimesh

        block = trimesh.creation.box(extents=(60.0, 200.0, 80.0))  # millimetres
        x0, x1 = app.scene.grid.x_range
        z1 = app.scene.grid.z_range[1]
        block.apply_translation((1000 * (x0 + 0.1 * (x1 - x0)), 0.0, 1000 * z1 - 60.0))
        path = Path(tempfile.mkdtemp()) / "bracket.stl"
        path.write_bytes(block.export(file_type="stl"))
        with page.expect_file_chooser() as chooser:
            w.button("Load mesh").click()
        chooser.value.set_files(str(path))
        wait_for(lambda: len(app.scene.obstacles) == n + 1, 20, "the mesh on the server")
        w.check(w.toast("Mesh loaded"), "Load mesh: 'Mesh loaded'")
        w.idle()
        w.camera("From the front")
        w.shot("editor_mesh", "Load mesh: an STL bracket drawn as a mesh, planned around")
        with page.expect_download(timeout=15_000) as info:
            w.button("Export scene").click()
        name = info.value.suggested_filename
        w.check(name.endswith(".zip"), f"Export scene with a mesh obstacle -> {name}")
        w.button("Undo").click()
        wait_for(lambda: len(app.scene.obstacles) == n, 10, "the mesh undone")
        w.idle()
        page.get_by_text("Editor", exact=True).first.click()  # fold it again

    def downloads() -> None:
        w.scroll_to("Export")
        for button, ext in (("Export trajectory", "json"), ("Export scene", "yaml")):
            with page.expect_download(timeout=15_000) as info:
                w.button(button).click()
            name = info.value.suggested_filename
            w.check(
                name.startswith("product_box_") and name.endswith("." + ext),
                f"{button} -> {name}",
            )
        w.shot("export", "the Export folder")

    w.step("first plan and the default scene", first_plan)
    w.step("camera presets and labels", cameras)
    w.step("cost methods", methods)
    w.step("weighting divide / multiply", weighting)
    w.step("number boxes", number_boxes)
    w.step("picking", picking)
    w.step("pin and chart", pin_and_chart)
    w.step("playback", playback)
    w.step("the 3-D check", check_3d)
    w.step("scenes", scenes)
    w.step("the editor", editor)
    w.step("downloads", downloads)
    from walkthrough_cad import cad_files  # two third-party CAD files

    w.step("third-party CAD files", lambda: cad_files(w))
    from walkthrough_job import job  # the robot's whole job, both arms

    w.step("the whole job (both arms, seams, Weld folder)", lambda: job(w))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="folder for the numbered screenshots and walkthrough.txt")
    ap.add_argument("--port", type=int, default=0, help="port (default: a free one)")
    ap.add_argument("--only", default="", help="run only the steps whose title holds this")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    from playwright.sync_api import sync_playwright

    from app.ui.app import NarrowspaceApp

    if not Path(CHROMIUM).exists():
        print(f"{CHROMIUM} not found: apt-get install -y chromium", file=sys.stderr)
        return 2
    app = NarrowspaceApp(None, "127.0.0.1", args.port or free_port(), autoplay=False)
    gate = threading.Event()
    plan_fn = app.worker._plan_fn
    # Hold the first plan until the page has shown what it shows meanwhile.
    app.worker._plan_fn = lambda scene: (gate.wait(60), plan_fn(scene))[1]
    failed: list[str] = []
    try:
        app.start()
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            try:
                ctx = browser.new_context(viewport=VIEWPORT, accept_downloads=True)
                page = ctx.new_page()
                page.goto(app.url)
                page.wait_for_selector("canvas", timeout=30_000)
                page.get_by_text("Export trajectory").wait_for(timeout=30_000)
                wait_for(lambda: app.server.get_clients(), 20, "the tab's websocket")
                time.sleep(1.5)
                w = Walk(out, app, page)
                w.only = args.only
                if args.only:
                    gate.set()  # the held first plan is the first step's subject only
                    w.idle()  # the steps after it start from the first plan
                walk(w, gate)
                failed = w.failed
                w.note(f"{w.n} screenshots in {out}; {len(failed)} failed checks")
                for f in failed:
                    w.note(f"  FAIL {f}")
            finally:
                browser.close()
    finally:
        gate.set()
        app.stop()
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
