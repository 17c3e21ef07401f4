"""A Chrome performance trace of key presses in the app's page, and where its time went.

:class:`Tracer` records a trace through Playwright's CDP session (the DevTools timeline
categories and V8's sampling profiler); the bench marks each press and the moment the
Result panel changed (``performance.mark``). :func:`top_items` sums, inside those
windows only, the self time of every timeline event on the page's main thread (Layout,
FunctionCall, ...), the JavaScript functions the profiler sampled there, and the busy
time of the GPU process's main thread (where software WebGL draws), per press.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

CATEGORIES = ",".join(
    (
        "devtools.timeline",
        "disabled-by-default-devtools.timeline",
        "disabled-by-default-devtools.timeline.frame",
        "v8.execute",
        "blink.user_timing",
        "disabled-by-default-v8.cpu_profiler",
        "gpu",
    )
)
MARKS = ("press", "shown")
"""The performance.mark names around each press (bench_browser.py sets them)."""


class Tracer:
    """Tracing from construction to :meth:`stop` (one page)."""

    def __init__(self, page: Any) -> None:
        self.page = page
        self.events: list[dict[str, Any]] = []
        self.cdp = page.context.new_cdp_session(page)
        self.cdp.on("Tracing.dataCollected", lambda e: self.events.extend(e["value"]))
        self._done = False
        self.cdp.on("Tracing.tracingComplete", lambda e: setattr(self, "_done", True))
        self.cdp.send("Tracing.start", {"categories": CATEGORIES, "transferMode": "ReportEvents"})

    def mark(self, name: str) -> None:
        self.page.evaluate("name => performance.mark(name)", name)

    def stop(self, out: Path | None = None) -> list[dict[str, Any]]:
        """End the trace, write it to ``out`` (Chrome's JSON trace format), return
        :func:`top_items` of it."""
        import time

        self.cdp.send("Tracing.end")
        deadline = time.monotonic() + 60
        while not self._done and time.monotonic() < deadline:
            self.page.wait_for_timeout(50)
        if out is not None:
            out.write_text(json.dumps({"traceEvents": self.events}))
        return top_items(self.events)


def _windows(events: list[dict[str, Any]]) -> tuple[int | None, list[tuple[float, float]]]:
    """(renderer pid, [(press ts, shown ts), ...]) in trace microseconds."""
    marks = sorted(
        (e["ts"], e["name"], e["pid"])
        for e in events
        if e.get("name") in MARKS and "user_timing" in e.get("cat", "")
    )
    out, start, pid = [], None, None
    for ts, name, p in marks:
        pid = p
        if name == "press":
            start = ts
        elif start is not None:
            out.append((float(start), float(ts)))
            start = None
    return pid, out


def _inside(a: float, b: float, windows: list[tuple[float, float]]) -> float:
    """Microseconds of [a, b] inside the windows."""
    return sum(max(0.0, min(b, w1) - max(a, w0)) for w0, w1 in windows)


def _thread(events: list[dict[str, Any]], pid: int | None, name: str) -> tuple[int, int] | None:
    for e in events:
        if (
            e.get("ph") == "M"
            and e.get("name") == "thread_name"
            and e["args"].get("name") == name
            and (pid is None or e["pid"] == pid)
        ):
            return e["pid"], e["tid"]
    return None


def _self_times(
    events: list[dict[str, Any]], key: tuple[int, int], windows: list[tuple[float, float]]
) -> dict[str, float]:
    """Event name -> self time (us) inside the windows, on one thread (complete events)."""
    spans = sorted(
        (float(e["ts"]), float(e["ts"]) + float(e.get("dur", 0)), e["name"])
        for e in events
        if (e.get("pid"), e.get("tid")) == key and e.get("ph") == "X" and e.get("dur")
    )
    spans.sort(key=lambda s: (s[0], -s[1]))
    out: dict[str, float] = defaultdict(float)
    stack: list[tuple[float, float, str]] = []

    def close_until(t: float) -> None:
        while stack and stack[-1][1] <= t:
            stack.pop()

    # self time = own span minus its children's spans, both clipped to the windows
    for a, b, name in spans:
        close_until(a)
        d = _inside(a, b, windows)
        out[name] += d
        if stack:
            out[stack[-1][2]] -= d
        stack.append((a, b, name))
    return out


def _busy(
    events: list[dict[str, Any]], key: tuple[int, int], windows: list[tuple[float, float]]
) -> float:
    """Microseconds one thread runs top-level tasks inside the windows."""
    total, end = 0.0, -1.0
    for e in sorted(
        (e for e in events if (e.get("pid"), e.get("tid")) == key and e.get("ph") == "X"),
        key=lambda e: e["ts"],
    ):
        a, b = float(e["ts"]), float(e["ts"]) + float(e.get("dur", 0))
        if a >= end:  # a top-level task (children start before their parent ends)
            total += _inside(a, b, windows)
            end = b
    return total


def _js_samples(
    events: list[dict[str, Any]], pid: int | None, windows: list[tuple[float, float]]
) -> dict[str, float]:
    """ "function (file)" -> sampled self time (us) inside the windows (V8's profiler)."""
    nodes: dict[tuple[Any, int], str] = {}
    out: dict[str, float] = defaultdict(float)
    starts: dict[Any, float] = {}
    clock: dict[Any, float] = {}
    for e in sorted(events, key=lambda e: e.get("ts", 0)):
        if pid is not None and e.get("pid") != pid:
            continue
        data = e.get("args", {}).get("data", {})
        if e.get("name") == "Profile":
            starts[e["id"]] = float(data.get("startTime", e["ts"]))
        elif e.get("name") == "ProfileChunk":
            pid_id = e["id"]
            prof = data.get("cpuProfile", {})
            for n in prof.get("nodes", []):
                cf = n.get("callFrame", {})
                url = cf.get("url", "").rsplit("/", 1)[-1]
                fn = cf.get("functionName") or "(anonymous)"
                nodes[(pid_id, n["id"])] = f"{fn} ({url})" if url else fn
            t = clock.get(pid_id, starts.get(pid_id, float(e["ts"])))
            for s, dt in zip(prof.get("samples", []), data.get("timeDeltas", []), strict=False):
                t += float(dt)
                if any(w0 <= t <= w1 for w0, w1 in windows):
                    out[nodes.get((pid_id, s), "?")] += float(dt)
            clock[pid_id] = t
    return out


def top_items(events: list[dict[str, Any]], n: int = 14) -> list[dict[str, Any]]:
    """The biggest items of the press windows, ms per press, largest first: page main
    thread events by self time ("main: Layout"), sampled JS functions ("js: f (file)"),
    and the GPU process's busy time ("gpu: busy")."""
    pid, windows = _windows(events)
    if not windows:
        return []
    per = 1e-3 / len(windows)
    items: list[tuple[float, str]] = [
        (sum(w1 - w0 for w0, w1 in windows) * per, "window: key press -> Result panel")
    ]
    main = _thread(events, pid, "CrRendererMain")
    if main is not None:
        items.append((_busy(events, main, windows) * per, "main: busy (top-level tasks)"))
        for name, us in _self_times(events, main, windows).items():
            items.append((us * per, f"main: {name}"))
    for name, us in _js_samples(events, pid, windows).items():
        items.append((us * per, f"js: {name}"))
    gpu = _thread(events, None, "CrGpuMain")
    if gpu is not None:
        items.append((_busy(events, gpu, windows) * per, "gpu: busy"))
    items.sort(key=lambda x: -x[0])
    return [{"what": w, "ms_per_press": round(ms, 2)} for ms, w in items[:n] if ms > 0.05]


def main(argv: list[str]) -> int:
    """``python benchmarks/browser_trace.py TRACE.json``: the top items of a saved trace."""
    doc = json.loads(Path(argv[0]).read_text())
    for item in top_items(doc["traceEvents"] if isinstance(doc, dict) else doc, n=30):
        print(f"{item['ms_per_press']:8.2f} ms/press  {item['what']}")
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main(sys.argv[1:]))
