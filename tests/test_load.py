"""Load on the browser app: sliders hammered at 100 changes/s, ten tabs at once.

Clients are scripted websockets speaking viser's protocol (tests/scripted_client.py),
so the load is what browsers would send, without the browser's 50 ms throttle. Every
server is on 127.0.0.1 and stopped by its fixture; every loop is bounded in time.
"""

from __future__ import annotations

import asyncio
import contextlib
import statistics
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from scripted_client import Problems, ScriptedClient, http_get_s, rss_bytes

from app.ui.app import NarrowspaceApp

RATE_HZ = 100.0
STORM_S = 10.0
WARMUP_S = 2.0


@pytest.fixture
def app(free_port: Callable[[], int]) -> Iterator[NarrowspaceApp]:
    # autoplay on, as a user runs it: playback competes with replanning for the lock.
    a = NarrowspaceApp(None, "127.0.0.1", free_port()).start()
    try:
        assert a.wait_idle(60), "the first plan did not finish"
        yield a
    finally:
        a.stop()


class PlanConcurrency:
    """Wraps the planner's entry points; records how many run at the same time."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.running = 0
        self.max_running = 0
        self.calls = 0
        self.busy_s = 0.0

    def wrap(self, fn: Callable[..., Any]) -> Callable[..., Any]:
        def wrapped(*args: Any, **kwargs: Any) -> Any:
            with self._lock:
                self.running += 1
                self.calls += 1
                self.max_running = max(self.max_running, self.running)
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                with self._lock:
                    self.running -= 1
                    self.busy_s += time.perf_counter() - t0

        return wrapped


def instrument(app: NarrowspaceApp, monkeypatch: pytest.MonkeyPatch) -> PlanConcurrency:
    c = PlanConcurrency()
    monkeypatch.setattr(app.planner, "plan", c.wrap(app.planner.plan))
    assert app.worker._refine is not None
    monkeypatch.setattr(app.worker, "_refine", c.wrap(app.worker._refine))
    return c


def weight_value(k: int) -> float:
    """A deterministic walk over the slider range [0.1, 10] in steps of 0.1."""
    return round(0.1 + ((k * 37) % 100) * 0.1, 1)


def test_slider_storm_100_per_s_keeps_server_responsive_and_plans_the_last_values(
    app: NarrowspaceApp, problems: Problems, monkeypatch: pytest.MonkeyPatch
) -> None:
    """100 weight-slider changes/s for 10 s from a scripted tab: pages and pings answer
    in time, replans never overlap, the final plan is the last values', no error is
    logged, and RSS grows < 10 % between the first and last second."""
    conc = instrument(app, monkeypatch)
    sliders = app.weights.handles.weights
    uuids = [s._impl.uuid for s in sliders]
    result_uuid = app.results.handles.result._impl.uuid
    port = app.port
    report: dict[str, Any] = {}

    async def storm(client: ScriptedClient, seconds: float, k0: int) -> tuple[int, float]:
        """Send RATE_HZ changes/s for `seconds`, paced on an absolute schedule."""
        t0 = time.perf_counter()
        k = 0
        while (now := time.perf_counter() - t0) < seconds:
            due = k / RATE_HZ
            if due > now:
                await asyncio.sleep(due - now)
            n = k0 + k
            await client.set_value(uuids[n % len(uuids)], weight_value(n))
            k += 1
        return k, time.perf_counter() - t0

    async def probe(
        watcher: ScriptedClient, stop: asyncio.Event, out: dict[str, list[float]]
    ) -> None:
        """Every 0.2 s: a second tab's ping, an HTTP GET of the page, and RSS."""
        t0 = time.perf_counter()
        while not stop.is_set():
            out["ping"].append(await watcher.ping_s())
            out["http"].append(await asyncio.to_thread(http_get_s, port))
            out["rss"].append(float(rss_bytes()))
            out["t"].append(time.perf_counter() - t0)
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), 0.2)

    async def scenario() -> None:
        async with (
            ScriptedClient(port, "hammer") as hammer,
            ScriptedClient(port, "watcher") as watcher,
        ):
            await hammer.wait_for(lambda: len(app.server.get_clients()) == 2, 10, "2 clients")
            # Warm-up: the same storm, so caches and buffers reach their working size.
            sent, _ = await storm(hammer, WARMUP_S, 0)
            samples: dict[str, list[float]] = {"ping": [], "http": [], "rss": [], "t": []}
            stop = asyncio.Event()
            prober = asyncio.create_task(probe(watcher, stop, samples))
            t_storm = time.perf_counter()
            n, elapsed = await storm(hammer, STORM_S, sent)
            stop.set()
            # The watcher tab followed the drag: result updates all through the storm.
            shown = [t_storm] + [
                t
                for t in watcher.update_times.get(result_uuid, [])
                if t_storm <= t <= t_storm + elapsed
            ]
            report["result_gap_s"] = max(np.diff(shown + [t_storm + elapsed]))
            report["result_updates"] = len(shown) - 1
            await prober
            total = sent + n
            last = {k % len(uuids): weight_value(k) for k in range(total - len(uuids), total)}
            want = [last[r] for r in range(len(uuids))]

            # The server ends on the last values sent (callbacks may still be queued).
            deadline = time.monotonic() + 20
            while [o.weight for o in app.scene.obstacles] != want:
                assert time.monotonic() < deadline, (
                    f"server scene {[o.weight for o in app.scene.obstacles]} != last sent {want}"
                )
                await asyncio.sleep(0.05)
            assert await asyncio.to_thread(app.wait_idle, 30)
            await asyncio.sleep(0.5)  # queued callbacks of the storm have all run
            assert await asyncio.to_thread(app.wait_idle, 30)
            # ...and the watcher tab shows them and the final result.
            await watcher.wait_for(
                lambda: [watcher.value(u) for u in uuids] == want, 10, "the final slider values"
            )
            await watcher.wait_for(
                lambda: (
                    watcher.value(result_uuid, "_markdown") == app.results.handles.result._markdown
                ),
                10,
                "the final result panel",
            )
            report.update(samples=samples, n=n, elapsed=elapsed, want=want, warmup=sent)

    asyncio.run(scenario())

    n, elapsed, want, s = report["n"], report["elapsed"], report["want"], report["samples"]
    rate = n / elapsed
    # The final published plan is the plan of the last values sent.
    out = app.outcome
    assert out is not None and out.plan is not None and out.error is None
    assert [o.weight for o in out.plan.scene.obstacles] == want
    assert [float(sl.value) for sl in sliders] == want
    fresh = app.planner.plan(app.scene)
    assert np.array_equal(fresh.path_cells, out.plan.path_cells)
    # Replans ran one at a time.
    assert conc.max_running == 1, conc.max_running
    assert conc.calls > 0
    # Responsive during the storm.
    ping, http, rss, t = s["ping"], s["http"], s["rss"], s["t"]
    assert len(ping) >= 20, len(ping)
    assert max(ping) < 1.0 and statistics.median(ping) < 0.2, (max(ping), statistics.median(ping))
    assert max(http) < 1.0 and statistics.median(http) < 0.2, (max(http), statistics.median(http))
    # Memory: first second vs last second of the storm (after the warm-up).
    first = statistics.median(r for r, ti in zip(rss, t, strict=True) if ti < 1.0)
    last_s = statistics.median(r for r, ti in zip(rss, t, strict=True) if ti > t[-1] - 1.0)
    growth = (last_s - first) / first
    assert growth < 0.10, f"RSS grew {growth:.1%}"
    # The watcher saw the result panel change at least every 1.5 s during the storm.
    assert report["result_gap_s"] < 1.5, report["result_gap_s"]
    assert problems.all() == []
    assert rate > 0.9 * RATE_HZ, rate
    print(
        f"\nstorm: {n} changes in {elapsed:.2f} s = {rate:.1f}/s; {conc.calls} plan calls "
        f"({conc.busy_s:.1f} s busy), "
        f"max concurrent {conc.max_running}; ping median {statistics.median(ping) * 1e3:.1f} "
        f"max {max(ping) * 1e3:.1f} ms; GET / median {statistics.median(http) * 1e3:.1f} "
        f"max {max(http) * 1e3:.1f} ms; RSS {first / 2**20:.1f} -> {last_s / 2**20:.1f} MiB "
        f"({growth:+.2%}); published {app.worker.published}, dropped {app.worker.dropped}; "
        f"watcher saw {report['result_updates']} result updates, longest gap "
        f"{report['result_gap_s']:.2f} s"
    )


def test_ten_tabs_see_one_state(app: NarrowspaceApp, problems: Problems) -> None:
    """Ten tabs connected at once: a change in any tab reaches all ten, with the same
    slider values and the same result panel as the server."""
    port = app.port
    sliders = app.weights.handles.weights
    uuids = [s._impl.uuid for s in sliders]
    eps_uuid = app.settings.handles.epsilon._impl.uuid
    result_uuid = app.results.handles.result._impl.uuid

    async def scenario() -> None:
        clients = [ScriptedClient(port, f"tab {i}") for i in range(10)]
        await asyncio.gather(*(c.connect() for c in clients))
        try:
            await clients[0].wait_for(
                lambda: len(app.server.get_clients()) == 10, 10, "10 registered clients"
            )
            changes = [(3, uuids[0], 7.5), (7, uuids[2], 0.5), (9, eps_uuid, 2.5)]
            for sender, uuid, value in changes:
                before = app.results.handles.result._markdown
                await clients[sender].set_value(uuid, value)
                await clients[sender].wait_for(
                    lambda b=before: app.wait_idle(0) and app.results.handles.result._markdown != b,
                    20,
                    "the replan",
                )
                want = app.results.handles.result._markdown
                for c in clients:
                    await c.wait_for(
                        lambda c=c, u=uuid, v=value: c.value(u) == v, 10, f"value {value}"
                    )
                    await c.wait_for(
                        lambda c=c, w=want: c.value(result_uuid, "_markdown") == w,
                        10,
                        "the result",
                    )
            # One state: every tab holds exactly the server's slider values.
            server_values = [float(s.value) for s in sliders]
            for c in clients:
                assert [c.value(u) for u in uuids] == server_values, c.name
                assert c.value(eps_uuid) == 2.5
                assert c.notifications == [], c.notifications
        finally:
            await asyncio.gather(*(c.close() for c in clients))

    asyncio.run(scenario())
    s = app.outcome.plan.scene
    assert (s.obstacles[0].weight, s.obstacles[2].weight, s.search.heuristic_weight) == (
        7.5,
        0.5,
        2.5,
    )
    assert problems.all() == []


def test_same_slider_queued_callbacks_end_on_the_last_value(
    app: NarrowspaceApp, problems: Problems
) -> None:
    """viser runs each change's callback on a pool thread; while the app is busy (its
    lock held, as during a publish) several callbacks of one slider queue up and may
    wake in any order. The scene must still end on the last value the tab sent."""
    port = app.port
    slider = app.weights.handles.weights[1]
    uuid = slider._impl.uuid
    rounds = [(2.0, 3.0, 4.0, 5.0, 6.0), (9.0, 8.0, 7.0, 1.5, 0.5), (4.5, 9.5, 2.5, 7.5, 3.5)]

    async def scenario() -> list[tuple[float, float]]:
        got = []
        async with ScriptedClient(port, "tab") as tab:
            await tab.wait_for(lambda: len(app.server.get_clients()) == 1, 10, "the client")
            for values in rounds:
                held, release = threading.Event(), threading.Event()

                def hold(held: threading.Event = held, release: threading.Event = release) -> None:
                    with app.lock:
                        held.set()
                        release.wait(10)

                holder = threading.Thread(target=hold)
                holder.start()
                try:
                    assert await asyncio.to_thread(held.wait, 10)
                    for v in values:
                        await tab.set_value(uuid, v)
                        await asyncio.sleep(0.03)
                    await asyncio.sleep(0.3)  # every callback is now waiting for the lock
                finally:
                    release.set()
                    await asyncio.to_thread(holder.join, 10)
                await asyncio.sleep(0.3)
                assert await asyncio.to_thread(app.wait_idle, 20)
                got.append((app.scene.obstacles[1].weight, values[-1]))
        return got

    got = asyncio.run(scenario())
    assert all(a == b for a, b in got), got
    assert app.outcome.plan.scene.obstacles[1].weight == rounds[-1][-1]
    assert problems.all() == []
