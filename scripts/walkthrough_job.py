"""The walkthrough's job step: the robot's whole job (scenes/weld_job.yaml) in the browser.

``scripts/walkthrough.py`` runs it among its steps (``--only job`` runs it alone). The job
is loaded from the Scene dropdown and planned; the Task folder lists each step's arm,
the Result folder each motion's 3-D check; playback is scrubbed into a carry motion and
a weld motion (each arm moves while the other holds, the seam's welded part grows, the
plane sits at the moving arm's rail); a torch angle is typed into the Weld folder at a
person's speed (the job is replanned), a refused one is named, and Ctrl+Z takes it back.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

SCENE = "weld_job"
NEW_ANGLE_DEG = -10.0
"""The torch angle typed for the job's last seam (weld_job.yaml plans at it)."""
FALLBACK = Path(__file__).resolve().parents[1] / "tests" / "data" / "bracket_job.yaml"
"""The browser tests' own job, walked while scenes/weld_job.yaml is not shipped."""


def _cells(page: Any) -> list[str]:
    return page.get_by_role("cell").all_inner_texts()


def job(w: Any) -> None:
    """The step itself, on a walkthrough's ``Walk`` (screenshots, checks)."""
    from browser_helpers import aim_camera, wait_for

    from app.ui.controls import set_value

    app, page = w.app, w.page
    if SCENE in app.scene_names:
        w.choose("Scene", SCENE)
        wait_for(lambda: app.scene_name == SCENE, 20, "the job scene")
    else:
        w.note(f"    (scenes/{SCENE}.yaml is not shipped: walking {FALLBACK.name})")
        app.scene_paths[FALLBACK.stem] = str(FALLBACK)
        app.switch_scene(FALLBACK.stem)
    # the switch sets the name before it asks for the plan: wait for the plan itself
    wait_for(lambda: app.outcome is not None, 300, "the job's first plan")
    w.idle()
    out = app.outcome
    w.check(out is not None and out.plan is not None, f"the job plans ({out and out.error})")
    if out is None or out.plan is None:
        return
    w.close_toasts()
    segs = app.playback.segments
    groups = sorted({s.group for s in segs})
    w.check(groups == ["carry_arm", "weld_arm"], f"both arms move in the job: {groups}")
    w.scroll_to("Task")
    w.check({"carry", "weld"} <= set(_cells(page)), "the Task folder lists each step's arm")
    w.shot("job_task", "the Task folder: every step with its arm, goal, rail and metrics")
    w.scroll_to("Result")
    # each motion's check ("✓ 5.0 mm a – b"), not the metrics row ("✓ 5.0 mm, a – b at ...")
    checks = [c for c in _cells(page) if c[:1] in "✓✗" and " mm," not in c]
    w.check(
        len(checks) == len(segs) and all(c.startswith("✓") for c in checks),
        f"the Result folder checks every motion in 3-D: {len(checks)} of {len(segs)} ✓",
    )
    w.shot("job_result", "the Result folder: each motion's 3-D check and closest pair")

    def drawn(names: tuple[str, ...]) -> np.ndarray:
        order = app.view.urdf_vis.get_actuated_joint_names()
        return np.array([app.view.robot_cfg[order.index(n)] for n in names])

    for group in groups:
        seg = max((s for s in segs if s.group == group), key=lambda s: s.end_s - s.start_s)
        qs, held = [], []
        for f in (0.25, 0.75):
            t = seg.start_s + f * (seg.end_s - seg.start_s)
            with app.lock:
                set_value(app.playback.handles.time_s, round(t, 2))
            qs.append(drawn(seg.joint_names))
            held.append(drawn(tuple(seg.other_joints)))
            client = w.client()
            tool = seg.tool_xyz_m[len(seg.tool_xyz_m) // 2]
            aim_camera(app, client, np.asarray(tool), np.array([0.9, -1.5, 0.6]))
            w.shot(f"job_{group}_{int(f * 100)}", f"{group} {seg.kind} at t = {t:.2f} s")
        w.check(np.abs(qs[1] - qs[0]).max() > 0.01, f"{group} moves during its {seg.kind}")
        w.check(np.allclose(held[0], held[1]), f"the other arm holds while {group} moves")
        if seg.seam is not None:
            done = app.weld._done.get(seg.seam.name, 0.0)
            w.check(0.0 < done < 1.0, f"mid-weld, {seg.seam.name} is {done:.0%} welded")
    w.scroll_to("Weld")
    seam = app.scene.weld.seams[-1].name
    w.choose("seam", seam)
    wait_for(lambda: app.weld.handles.seam.value == seam, 10, "the seam chosen")
    page.keyboard.press("Escape")
    before = app.outcome.request_id
    angle = app.scene.weld.seam(seam).torch_angle_deg
    new = NEW_ANGLE_DEG if angle != NEW_ANGLE_DEG else angle + 5.0
    w.type_into("torch angle (deg)", f"{new:g}")
    wait_for(lambda: app.scene.weld.seam(seam).torch_angle_deg == new, 20, "the angle in force")
    w.idle()
    out = app.outcome
    w.check(
        out.request_id > before and out.plan is not None,
        f"{seam}: torch angle {angle:g} -> {new:g} deg, the job replanned "
        f"({out.error or 'planned'})",
    )
    w.shot("job_torch", f"the Weld folder: {seam} at {new:g} deg, the job replanned")
    w.type_into("torch angle (deg)", "100")
    refused = w.toast("Change refused", 30)
    why = next((b for t, b in reversed(app.notifications) if t == "Change refused"), "")
    w.check(refused and "torch_angle_deg" in why, f"100 deg refused: {why!r}")
    # "1" and "10" on the way to "100" were angles the scene takes: 10 is in force
    force = app.scene.weld.seam(seam).torch_angle_deg
    shown = w.box_value("torch angle (deg)")
    w.check(force == 10.0 and float(shown) == force, f"in force and shown: {force:g} ({shown})")
    w.shot("job_torch_refused", "a torch angle of 100 deg refused, named in one line")
    w.close_toasts()
    canvas = page.locator("canvas").first.bounding_box()
    page.mouse.click(canvas["x"] + 40, canvas["y"] + canvas["height"] - 200)
    page.keyboard.press("Control+z")
    wait_for(lambda: app.scene.weld.seam(seam).torch_angle_deg == angle, 10, "Ctrl+Z")
    w.check(True, f"Ctrl+Z puts the torch angle back to {angle:g} deg")
    w.idle()
    time.sleep(0.5)
