"""Slider to screen in real headless Chromium: a weight key press until the Result panel
shows the new plan, medians and p95.

    python benchmarks/bench_browser.py [--sizes 20 200] [--presses 20] [--json out.json]

Per grid size n x n of the built-in box, with the arm resting (idle) and with it
playing its trajectory: the app on a free loopback port, Debian's /usr/bin/chromium
(never ``playwright install``) on its page, the first weight slider focused, then
``presses`` times: ArrowRight / ArrowLeft (alternately, one slider step), and the time
from the key press until the Result table's text in the page has changed (the plan is
published: websocket in, viser's throttle, plan, publish, websocket out, React render).
Each press waits for the app to settle (the 3-D check included) before the next; the
first WARM_PRESSES presses, while the page is still settling, are not timed.

The split (medians, ms after the key press): ``server`` the app's edit callback runs
(the browser's input handling, viser's GUI throttle, the websocket), ``published`` the
new plan's publish has returned (the plan and what it sends), ``arrived`` the first
websocket frame after it reaches the page, and the rest until the table changed is the
browser's own work (applying the messages and rendering frames).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import socket
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "e2e"))
from browser_helpers import CHROMIUM, CHROMIUM_ARGS, gui_row, wait_for  # noqa: E402

WARM_PRESSES = 4
"""Presses before the timed ones: the page's first renders are still settling."""
TARGETS_MS = {20: 150.0, 200: 250.0}
"""Median targets, idle and playing."""
CHANGED = """([old]) => {
  const t = [...document.querySelectorAll('table')].find(e => e.innerText.includes('plan time'));
  return t !== undefined && t.innerText !== old;
}"""
RESULT = """() => {
  const t = [...document.querySelectorAll('table')].find(e => e.innerText.includes('plan time'));
  return t === undefined ? '' : t.innerText;
}"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _mark_calls(app: Any, marks: dict[str, float]) -> None:
    """Record when the app's edit callback first runs ("server") and when the publish
    of a new plan first returns ("published"), per press (the caller clears marks)."""
    edit, publish = app.try_edit, app._publish_new

    def try_edit(*a: Any, **k: Any) -> Any:
        marks.setdefault("server", time.perf_counter())
        return edit(*a, **k)

    def publish_new(out: Any) -> None:
        publish(out)
        marks.setdefault("published", time.perf_counter())

    app.try_edit, app._publish_new = try_edit, publish_new


def bench(n: int, playing: bool, presses: int, folder: Path) -> dict[str, Any]:
    from playwright.sync_api import sync_playwright

    from app.scene import read_scene_document
    from app.ui.app import NarrowspaceApp

    doc = read_scene_document(None)
    doc["grid"] = [n, n]
    path = folder / f"box_{n}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    app = NarrowspaceApp(str(path), "127.0.0.1", _free_port(), autoplay=playing)
    latencies: list[float] = []
    marks: dict[str, float] = {}
    frames: list[float] = []
    splits: list[list[float]] = []
    _mark_calls(app, marks)
    try:
        app.start()
        assert app.wait_idle(120), "the first plan did not finish"
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            try:
                page = browser.new_page(viewport={"width": 1100, "height": 760})
                page.on(
                    "websocket",
                    lambda ws: ws.on("framereceived", lambda _: frames.append(time.perf_counter())),
                )
                page.goto(app.url)
                page.wait_for_function(RESULT, timeout=60_000)
                wait_for(lambda: app.server.get_clients(), 20, "the tab's websocket")
                time.sleep(3.0)
                slider = gui_row(page, app.scene.obstacles[0].name).get_by_role("slider")
                slider.focus()
                for k in range(-WARM_PRESSES, presses):  # the first ones are not timed
                    assert app.wait_idle(60)
                    time.sleep(0.2)  # the last publish rendered
                    old = page.evaluate(RESULT)
                    marks.clear()
                    frames.clear()
                    t0 = time.perf_counter()
                    page.keyboard.press("ArrowRight" if k % 2 == 0 else "ArrowLeft")
                    page.wait_for_function(CHANGED, arg=[old], polling=5, timeout=30_000)
                    if k >= 0:
                        latencies.append(time.perf_counter() - t0)
                        published = marks.get("published", math.inf)
                        arrived = min((t for t in frames if t >= published), default=math.nan)
                        splits.append(
                            [marks.get("server", math.nan) - t0, published - t0, arrived - t0]
                        )
            finally:
                browser.close()
    finally:
        app.stop()
    ms = np.array(latencies) * 1e3
    split = np.nanmedian(np.array(splits) * 1e3, axis=0)
    return {
        "server_ms": float(split[0]),
        "published_ms": float(split[1]),
        "arrived_ms": float(split[2]),
        "n": n,
        "playing": playing,
        "presses": presses,
        "median_ms": float(np.median(ms)),
        "p95_ms": float(np.percentile(ms, 95)),
        "min_ms": float(ms.min()),
        "max_ms": float(ms.max()),
    }


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 200])
    ap.add_argument("--presses", type=int, default=20)
    ap.add_argument("--json", default="bench_browser.json")
    a = ap.parse_args(argv)
    if not Path(CHROMIUM).exists():
        print(f"{CHROMIUM} not found: apt-get install -y chromium", file=sys.stderr)
        return 2
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in a.sizes:
            for playing in (False, True):
                rows.append(bench(n, playing, a.presses, Path(tmp)))
    print(
        f"{'grid':>6} {'arm':>8} {'median':>16} {'p95':>8} {'min-max':>14}"
        f" {'server':>7} {'published':>10} {'arrived':>8}"
    )
    for r in rows:
        t = TARGETS_MS.get(r["n"])
        mark = "" if t is None else f"{'ok ' if r['median_ms'] <= t else 'MISS'} ≤{t:g}"
        spread = f"{r['min_ms']:.0f}-{r['max_ms']:.0f}"
        state = "playing" if r["playing"] else "idle"
        print(
            f"{r['n']:>5}² {state:>8} {r['median_ms']:7.0f} {mark:>8} {r['p95_ms']:8.0f}"
            f" {spread:>14} {r['server_ms']:7.0f} {r['published_ms']:10.0f}"
            f" {r['arrived_ms']:8.0f}"
        )
    print(f"ms from the key press to the Result table changing in Chromium; {a.presses} presses")
    print(
        f"machine: {os.cpu_count()} cores, {platform.machine()}, CPython {platform.python_version()}"
    )
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
