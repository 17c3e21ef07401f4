"""The walkthrough's CAD step: two STL files from a public repository, as a new user
brings them (tests/data/third_party/README.md says where they come from).

    python scripts/walkthrough_cad.py OUT_DIR [--port N]

runs this step alone; ``scripts/walkthrough.py`` runs it among the others. Each file is
loaded with Load mesh in headless Chromium (it lies at its own CAD origin, in
millimetres: the app places it in the working area and says so, with the unit read),
planned, exported as a scene zip, and that zip planned again with ``narrowspace plan``;
``narrowspace import`` turns each file into a scene that plans with the whole arm.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
FILES = ROOT / "tests" / "data" / "third_party"
CAD_FILES = ("raspberry_cover.stl", "y-motor-holder.stl")
"""An enclosure cover and a motor bracket (Prusa Original i3 printed parts)."""


def cad_files(w: Any) -> None:
    """The step itself, on a walkthrough's ``Walk`` (screenshots, checks)."""
    from browser_helpers import gui_row, wait_for

    from app import cli

    app, page = w.app, w.page
    assert app.switch_scene("product_box")
    w.idle()
    w.scroll_to("Editor")
    if not gui_row(page, "Obstacle").first.is_visible():
        page.get_by_text("Editor", exact=True).first.click()
    for name in CAD_FILES:
        w.close_toasts()
        n = len(app.scene.obstacles)
        with page.expect_file_chooser() as chooser:
            w.button("Load mesh").click()
        chooser.value.set_files(str(FILES / name))
        wait_for(lambda n=n: len(app.scene.obstacles) > n, 30, f"{name}'s parts")
        w.check(w.toast("Mesh loaded", 20), f"Load mesh {name}: 'Mesh loaded'")
        body = next(b for t, b in reversed(app.notifications) if t == "Mesh loaded")
        w.check("read as millimetres" in body, f"the unit read is named: {body[:160]!r}")
        w.check("placed in the working area (moved" in body, "the placement is named, with how far")
        w.idle()
        out = app.outcome
        w.check(out is not None and out.plan is not None, f"{name}: the scene plans")
        w.camera("Face the plane")
        w.shot(f"cad_{Path(name).stem}", f"{name} loaded, placed in front of the arm, planned")
        with page.expect_download(timeout=20_000) as info:
            w.button("Export scene").click()
        zipped = Path(tempfile.mkdtemp()) / info.value.suggested_filename
        info.value.save_as(str(zipped))
        err = io.StringIO()
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            code = cli.main(["plan", str(zipped)])
        w.check(
            code == 0,
            f"narrowspace plan {zipped.name} (the app's zip) -> exit {code} {err.getvalue().strip()}",
        )
        while app.editor.history.can_undo:
            w.button("Undo").click()
            time.sleep(0.3)
        wait_for(lambda n=n: len(app.scene.obstacles) == n, 10, "the upload undone")
        w.idle()
    w.camera("Whole robot")
    w.shot("cad_whole_robot", "Whole robot: both arms framed (the weld arm parked)")
    page.get_by_text("Editor", exact=True).first.click()  # fold it again
    for name in CAD_FILES:
        out_dir = Path(tempfile.mkdtemp())
        scene = out_dir / f"{Path(name).stem}.yaml"
        text = io.StringIO()
        with contextlib.redirect_stdout(text):
            code = cli.main(["import", str(FILES / name), "--out", str(scene)])
        notes = [ln.strip() for ln in text.getvalue().splitlines() if "note:" in ln]
        w.check(code == 0, f"narrowspace import {name} -> exit {code}; {notes}")
        with contextlib.redirect_stdout(text):
            code = cli.main(["plan", str(scene)])
        arm = "arm constraints on" in text.getvalue()
        w.check(
            code == 0 and arm,
            f"narrowspace plan {scene.name}: exit {code}, whole arm checked {arm}",
        )


def main() -> int:
    sys.path.insert(0, str(ROOT / "scripts"))
    sys.path.insert(0, str(ROOT / "tests" / "e2e"))
    from browser_helpers import CHROMIUM, CHROMIUM_ARGS, wait_for
    from playwright.sync_api import sync_playwright
    from walkthrough import VIEWPORT, Walk, free_port

    from app.ui.app import NarrowspaceApp

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="folder for the screenshots and walkthrough.txt")
    ap.add_argument("--port", type=int, default=0)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    app = NarrowspaceApp(None, "127.0.0.1", args.port or free_port(), autoplay=False)
    failed: list[str] = []
    try:
        app.start()
        assert app.wait_idle(120)
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            try:
                page = browser.new_context(viewport=VIEWPORT, accept_downloads=True).new_page()
                page.goto(app.url)
                page.get_by_text("Export trajectory").wait_for(timeout=30_000)
                wait_for(lambda: app.server.get_clients(), 20, "the tab's websocket")
                w = Walk(out, app, page)
                w.step("third-party CAD files", lambda: cad_files(w))
                failed = w.failed
                w.note(f"{w.n} screenshots in {out}; {len(failed)} failed checks")
            finally:
                browser.close()
    finally:
        app.stop()
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
