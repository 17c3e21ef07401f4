"""Slider to screen in real headless Chromium: a weight key press until the Result panel
shows the new plan, medians and p95.

    python benchmarks/bench_browser.py [--sizes 20 200] [--presses 20]
        [--viewports 320x240 1100x760] [--trace DIR] [--json out.json]

Per viewport and grid size n x n of the built-in box, with the arm resting (idle) and
with it playing its trajectory: the app on a free loopback port, Debian's
/usr/bin/chromium (never ``playwright install``) on its page, the first weight slider
focused, then
``presses`` times: ArrowRight / ArrowLeft (alternately, one slider step), and the time
from the key press until the Result table's text in the page has changed (the plan is
published: websocket in, viser's throttle, plan, publish, websocket out, React render).
Each press waits for the app to settle (the 3-D check included) before the next; the
first WARM_PRESSES presses, while the page is still settling, are not timed.

The split (medians, ms after the key press): ``server`` the app's edit callback runs
(the browser's input handling, viser's GUI throttle, the websocket), ``published`` the
new plan's publish has returned (the plan and what it sends), ``arrived`` the first
websocket frame after it reaches the page, and the rest until the table changed is the
browser's own work (applying the messages and rendering frames). ``dom`` is the same
press timed inside the page: keydown to the table's text changing (a MutationObserver),
which frames of the page's own rendering cannot hold back as they can hold back the
polling wait. ``messages`` and
``bytes`` are what the server queued per press (medians), ``load`` the machine's 1-minute
load average when the row started (the machine may be shared). The small viewport leaves
the software rasteriser little to draw, so what it measures is the page's own work.

``--trace DIR``: a Chrome performance trace of the timed presses per row
(``DIR/<row>.json``, open it in chrome://tracing or Perfetto) and its top items inside
the press windows (benchmarks/browser_trace.py).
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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "e2e"))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))
from browser_helpers import CHROMIUM, CHROMIUM_ARGS, gui_row, wait_for  # noqa: E402
from message_tap import MessageTap  # noqa: E402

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


OBSERVE = """() => {
  // When the Result table's text changes, in the page's clock, next to the key press:
  // a MutationObserver runs right after the change, where a polling wait can be held
  // back for frames by the page's own rendering.
  const find = () => {
    const t = [...document.querySelectorAll('table')].find(e => e.textContent.includes('plan time'));
    return t === undefined ? '' : t.textContent;
  };
  const ns = window.__ns = {key: 0, changed: 0, last: find()};
  document.addEventListener('keydown', () => {
    ns.key = performance.now(); ns.changed = 0; ns.last = find();
  }, true);
  new MutationObserver(() => {
    if (ns.key === 0 || ns.changed !== 0) return;
    if (find() !== ns.last) ns.changed = performance.now();
  }).observe(document.body, {subtree: true, childList: true, characterData: true});
}"""
DOM_MS = "() => window.__ns.changed > 0 ? window.__ns.changed - window.__ns.key : NaN"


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


def bench(
    n: int,
    playing: bool,
    presses: int,
    folder: Path,
    viewport: tuple[int, int] = (1100, 760),
    trace: Path | None = None,
) -> dict[str, Any]:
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
    sent: list[tuple[int, int]] = []
    dom: list[float] = []
    top: list[dict[str, Any]] = []
    load = os.getloadavg()[0]
    _mark_calls(app, marks)
    try:
        app.start()
        tap = MessageTap.of(app.server)
        assert app.wait_idle(120), "the first plan did not finish"
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            try:
                page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
                page.on(
                    "websocket",
                    lambda ws: ws.on("framereceived", lambda _: frames.append(time.perf_counter())),
                )
                page.goto(app.url)
                page.wait_for_function(RESULT, timeout=60_000)
                wait_for(lambda: app.server.get_clients(), 20, "the tab's websocket")
                time.sleep(3.0)
                page.evaluate(OBSERVE)
                slider = gui_row(page, app.scene.obstacles[0].name).get_by_role("slider")
                slider.focus(timeout=120_000)  # a loaded machine draws the panel late
                tracer = None
                for k in range(-WARM_PRESSES, presses):  # the first ones are not timed
                    if k == 0 and trace is not None:
                        from browser_trace import Tracer

                        tracer = Tracer(page)
                    assert app.wait_idle(60)
                    time.sleep(0.2)  # the last publish rendered
                    old = page.evaluate(RESULT)
                    if tracer is not None:
                        tracer.mark("press")
                    marks.clear()
                    frames.clear()
                    tap.clear()
                    t0 = time.perf_counter()
                    page.keyboard.press("ArrowRight" if k % 2 == 0 else "ArrowLeft")
                    page.wait_for_function(CHANGED, arg=[old], polling=5, timeout=30_000)
                    if tracer is not None:
                        tracer.mark("shown")
                    if k >= 0:
                        dom.append(float(page.evaluate(DOM_MS)))
                        assert app.wait_idle(60)
                        sent.append((sum(tap.types().values()), tap.total_bytes()))
                        latencies.append(time.perf_counter() - t0)
                        published = marks.get("published", math.inf)
                        arrived = min((t for t in frames if t >= published), default=math.nan)
                        splits.append(
                            [marks.get("server", math.nan) - t0, published - t0, arrived - t0]
                        )
                if tracer is not None:
                    assert trace is not None
                    trace.mkdir(parents=True, exist_ok=True)
                    out = (
                        trace
                        / f"{n}-{'playing' if playing else 'idle'}-{viewport[0]}x{viewport[1]}.json"
                    )
                    top = tracer.stop(out)
            finally:
                browser.close()
    finally:
        app.stop()
    ms = np.array(latencies) * 1e3
    split = np.nanmedian(np.array(splits) * 1e3, axis=0)
    counts = np.array(sent, dtype=np.float64).reshape(-1, 2)
    return {
        "viewport": f"{viewport[0]}x{viewport[1]}",
        "load": round(load, 2),
        "dom_ms": float(np.nanmedian(dom)),
        "messages": float(np.median(counts[:, 0])),
        "bytes": float(np.median(counts[:, 1])),
        **({"trace_top": top} if top else {}),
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
    ap.add_argument(
        "--viewports",
        nargs="+",
        default=["320x240", "1100x760"],
        help="page sizes WxH (the small one leaves the rasteriser little to draw)",
    )
    ap.add_argument("--trace", type=Path, default=None, help="write Chrome traces here")
    ap.add_argument("--json", default="bench_browser.json")
    a = ap.parse_args(argv)
    if not Path(CHROMIUM).exists():
        print(f"{CHROMIUM} not found: apt-get install -y chromium", file=sys.stderr)
        return 2
    viewports = [tuple(int(v) for v in s.split("x")) for s in a.viewports]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in a.sizes:
            for playing in (False, True):
                for w, h in viewports:
                    rows.append(bench(n, playing, a.presses, Path(tmp), (w, h), a.trace))
    print(
        f"{'grid':>6} {'arm':>8} {'viewport':>9} {'median':>16} {'p95':>8} {'min-max':>14}"
        f" {'server':>7} {'published':>10} {'arrived':>8} {'dom':>5} {'msgs':>5} {'bytes':>8}"
        f" {'load':>5}"
    )
    for r in rows:
        t = TARGETS_MS.get(r["n"])
        mark = "" if t is None else f"{'ok ' if r['median_ms'] <= t else 'MISS'} ≤{t:g}"
        spread = f"{r['min_ms']:.0f}-{r['max_ms']:.0f}"
        state = "playing" if r["playing"] else "idle"
        print(
            f"{r['n']:>5}² {state:>8} {r['viewport']:>9} {r['median_ms']:7.0f} {mark:>8}"
            f" {r['p95_ms']:8.0f} {spread:>14} {r['server_ms']:7.0f} {r['published_ms']:10.0f}"
            f" {r['arrived_ms']:8.0f} {r['dom_ms']:5.0f} {r['messages']:5.0f} {r['bytes']:8.0f}"
            f" {r['load']:5.2f}"
        )
        for item in r.get("trace_top", [])[:8]:
            print(f"{'':>16} trace: {item['ms_per_press']:6.1f} ms/press  {item['what']}")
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
