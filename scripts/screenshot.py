"""Make docs/screenshot.png: the app on the default scene in headless Chromium.

    /work/venv/bin/python scripts/screenshot.py [--out docs/screenshot.png] [--scene S]

Uses Debian's /usr/bin/chromium through playwright (never ``playwright install``).
"""

from __future__ import annotations

import argparse
import contextlib
import time
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/screenshot.png")
    ap.add_argument("--scene", default=None, help="scene file (default: the built-in one)")
    ap.add_argument("--port", type=int, default=8097)
    ap.add_argument("--play-s", type=float, default=1.2, help="let playback run this long")
    args = ap.parse_args()

    from playwright.sync_api import sync_playwright

    from app.ui.app import NarrowspaceApp

    app = NarrowspaceApp(args.scene, "127.0.0.1", args.port).start()
    try:
        app.wait_idle(30)
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 860})
            page.goto(app.url)
            page.wait_for_selector("canvas", timeout=30_000)
            # Let the scene, the heat map and a few playback frames arrive.
            time.sleep(args.play_s + 2.0)
            # The software-rendering toast covers the canvas; close every notification.
            for btn in page.locator(".mantine-Notification-root button").all():
                with contextlib.suppress(Exception):
                    btn.click(timeout=500)
            time.sleep(0.5)
            out = Path(args.out)
            out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(out))
            browser.close()
        print(f"wrote {out}")
    finally:
        app.stop()


if __name__ == "__main__":
    main()
