"""Start-up as a user meets it: `narrowspace plan` and `narrowspace serve`, cold and warm.

    python benchmarks/bench_startup.py [--runs 3] [--json out.json]
    python benchmarks/bench_startup.py --quick     # one run of `plan` alone: about a minute

Cold = a fresh, empty numba cache folder (NUMBA_CACHE_DIR), as on a first run after
installing (which starts the compile in a background process); warm = the same folder
again once that compile has filled it (``compiled_after_cold_plan``: seconds from the
cold run's start). For each, ``runs`` processes of

- ``narrowspace plan`` (the built-in scene): wall time of the whole process, and
- ``narrowspace scenes`` (warm only: it loads no kernel, nor numpy), and
- ``narrowspace serve --port P``: time until the page answers HTTP, and until the app
  prints that its first plan is on the page; then Ctrl-C (SIGINT), and the process
  must exit 0.

Reported as medians with the spread (min-max), beside the targets.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

TARGETS_S = {
    "plan_cold": 6.0,
    "plan_warm": 1.0,
    "scenes_warm": 0.3,
    "serve_page_cold": 3.0,
    "serve_first_plan_cold": 8.0,
}
CLI = [sys.executable, "-m", "app.cli"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _env(cache: str) -> dict[str, str]:
    return {**os.environ, "NUMBA_CACHE_DIR": cache}


def time_plan(cache: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([*CLI, "plan"], env=_env(cache), check=True, capture_output=True)
    return time.perf_counter() - t0


def time_scenes(cache: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([*CLI, "scenes"], env=_env(cache), check=True, capture_output=True)
    return time.perf_counter() - t0


def time_serve(cache: str) -> tuple[float, float]:
    """(seconds to the first HTTP answer, seconds to the first plan on the page)."""
    port = _free_port()
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [*CLI, "serve", "--port", str(port)],
        env=_env(cache),
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        # Ctrl-C must reach it as a KeyboardInterrupt even when this benchmark runs as a
        # background job (the shell then starts it with SIGINT ignored, and Python keeps
        # an ignored SIGINT ignored).
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        page = None
        while page is None:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as r:
                    if r.status == 200:
                        page = time.perf_counter() - t0
            except OSError:
                if proc.poll() is not None:
                    raise RuntimeError("serve exited before the page answered") from None
                time.sleep(0.05)
        assert proc.stdout is not None
        first = None
        for line in proc.stdout:  # the app prints a line when its first plan is shown
            if "first plan shown" in line:
                first = time.perf_counter() - t0
                break
        if first is None:
            raise RuntimeError("serve never reported its first plan")
        proc.send_signal(signal.SIGINT)
        if proc.wait(30) != 0:
            raise RuntimeError(f"serve exited with {proc.returncode} on Ctrl-C")
        return page, first
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def wait_compiled(cache: str, t0: float, timeout_s: float = 900.0) -> float:
    """Seconds from t0 until the background compile a cold run started has filled the
    cache (its marker file is there): a warm run measured earlier would not be warm."""
    while time.perf_counter() - t0 < timeout_s:
        if any(Path(cache).glob("**/narrowspace-kernels-*.ok")):
            return time.perf_counter() - t0
        time.sleep(0.1)
    raise RuntimeError("the background compile never finished")


def _summary(xs: list[float]) -> dict[str, float]:
    return {"median_s": statistics.median(xs), "min_s": min(xs), "max_s": max(xs)}


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--json", default="bench_startup.json")
    ap.add_argument("--quick", action="store_true", help="one run, `plan` only (no serve): a check")
    a = ap.parse_args(argv)
    if a.quick:
        a.runs = 1
    load_start = os.getloadavg()[0]
    rows: dict[str, list[float]] = {k: [] for k in (*TARGETS_S, "serve_page_warm")}
    rows["serve_first_plan_warm"] = []
    rows["compiled_after_cold_plan"] = []
    for _ in range(a.runs):
        with tempfile.TemporaryDirectory(prefix="narrowspace-bench-cache-") as cache:
            t0 = time.perf_counter()
            rows["plan_cold"].append(time_plan(cache))
            rows["compiled_after_cold_plan"].append(wait_compiled(cache, t0))
            rows["plan_warm"].append(time_plan(cache))
            rows["scenes_warm"].append(time_scenes(cache))
        if a.quick:
            continue
        with tempfile.TemporaryDirectory(prefix="narrowspace-bench-cache-") as cache:
            t0 = time.perf_counter()
            page, first = time_serve(cache)
            rows["serve_page_cold"].append(page)
            rows["serve_first_plan_cold"].append(first)
            wait_compiled(cache, t0)
            page, first = time_serve(cache)
            rows["serve_page_warm"].append(page)
            rows["serve_first_plan_warm"].append(first)
    out: dict[str, Any] = {k: _summary(v) for k, v in rows.items() if v}
    print(f"{'what':<24} {'median':>8} {'min-max':>14}  target")
    for k, v in out.items():
        t = TARGETS_S.get(k)
        mark = "" if t is None else f"{'ok ' if v['median_s'] <= t else 'MISS'} <= {t:g} s"
        spread = f"{v['min_s']:.2f}-{v['max_s']:.2f}"
        print(f"{k:<24} {v['median_s']:8.2f} {spread:>14}  {mark}")
    print(f"seconds; {a.runs} runs each, a fresh numba cache per cold run")
    out["load_avg"] = {"start": load_start, "end": os.getloadavg()[0]}
    print(
        f"load average (1 min) {load_start:.2f} at the start, {out['load_avg']['end']:.2f} at the end"
    )
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
