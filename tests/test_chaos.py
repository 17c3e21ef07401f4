"""Load and faults with the editor: several scripted tabs at once send random valid and
invalid GUI messages for CHAOS_S seconds (weights, typed C, grid sizes, drags, uploads
cut off half-way, disconnects mid-drag, undo storms) while a probe tab changes a weight
every PROBE_EVERY_S and times the answer.

What must hold: the server stays responsive (every probe's weight is planned and
published, each within PROBE_LIMIT_S), every tab converges to one scene (the server's
slider values and Result panel) once the chaos stops, memory stays bounded, and nothing
is logged at WARNING or above (no traceback). Clients are scripted websockets speaking
viser 1.1.1's protocol (tests/scripted_client.py); only 127.0.0.1 is used.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import random
import statistics
import time
import uuid as uuidlib
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
import trimesh
import viser._messages as vm
from scripted_client import Problems, ScriptedClient, rss_bytes

from app.ui.app import NarrowspaceApp
from app.ui.editor import obstacle_option

CHAOS_S = float(os.environ.get("NARROWSPACE_CHAOS_S", "60"))
"""How long the chaos lasts."""
TABS = 4
"""Chaotic tabs at once (besides the probe)."""
PROBE_EVERY_S = 2.0
PROBE_LIMIT_S = 5.0
"""A probe's weight change must be planned and published within this, whatever the
chaos queued before it (a drag's replan, a grid change, an upload's sectioning)."""
RSS_GROWTH = 0.25
"""Most the resident set may grow from the chaos's first 5 s to its last 5 s."""


@pytest.fixture
def app(free_port: Callable[[], int]) -> Iterator[NarrowspaceApp]:
    a = NarrowspaceApp(None, "127.0.0.1", free_port()).start()  # autoplay on, as users run it
    try:
        assert a.wait_idle(60), "the first plan did not finish"
        yield a
    finally:
        a.stop()


def uuid_of(handle: Any) -> str:
    return str(handle._impl.uuid)


def small_stl() -> bytes:
    b = trimesh.creation.box(extents=(40.0, 200.0, 60.0))
    b.apply_translation((120.0, 0.0, 960.0))  # the plane's top left corner, millimetres
    return b.export(file_type="stl")


class Chaos:
    """One tab's random messages (seeded: a failure can be replayed)."""

    def __init__(self, app: NarrowspaceApp, seed: int) -> None:
        self.app = app
        self.rng = random.Random(seed)
        self.counts: dict[str, int] = {}
        self.stl = small_stl()

    def _count(self, what: str) -> None:
        self.counts[what] = self.counts.get(what, 0) + 1

    async def step(self, c: ScriptedClient) -> ScriptedClient:
        """One random action; returns the tab to go on with (a new one after a drop)."""
        app, rng = self.app, self.rng
        action = rng.choices(
            ["weight", "bad", "c", "grid", "drag", "drop_mid_drag", "undo", "upload_cut"],
            weights=[30, 10, 8, 4, 12, 3, 8, 3],
        )[0]
        self._count(action)
        sliders = app.weights.handles.weights
        if action == "weight":
            s = rng.choice(sliders[1:])  # obstacle 0's weight is the probe's
            await c.set_value(uuid_of(s), round(rng.uniform(0.1, 30.0), 2))
        elif action == "bad":
            s = rng.choice(sliders[1:])
            await c.set_value(uuid_of(s), rng.choice([0.0, -1.0, float("nan"), "x", None, 1e300]))
        elif action == "c":
            await c.set_value(
                uuid_of(app.weights.handles.c_value), rng.choice(["abc", "12", "-3", "1e9", "40"])
            )
        elif action == "grid":
            await c.set_value(uuid_of(app.settings.handles.grid_n), rng.choice([16, 20, 24, 30]))
        elif action in ("drag", "drop_mid_drag"):
            r = rng.randrange(1, len(app.scene.obstacles))
            await c.set_value(
                uuid_of(app.editor.handles.obstacle),
                obstacle_option(r, app.scene.obstacles[r].name),
            )
            await asyncio.sleep(0.05)
            gizmo = app.gizmos._gizmos.get("move")
            if gizmo is None:
                return c
            name = gizmo._impl.name
            start = np.asarray(gizmo.position, dtype=float)
            await c.send(vm.TransformControlsDragStartMessage(name))
            for k in range(1, 7):
                p = start + np.array([rng.uniform(-0.05, 0.05), 0.0, rng.uniform(-0.05, 0.05)]) * k
                await c.send(
                    vm.TransformControlsUpdateMessage(name, (1.0, 0.0, 0.0, 0.0), tuple(p))
                )
                if action == "drop_mid_drag" and k == 3:
                    await c.abort()  # the tab vanishes mid-drag: no release comes
                    fresh = ScriptedClient(app.port, "reconnected")
                    await fresh.connect()
                    return fresh
            await c.send(vm.TransformControlsDragEndMessage(name))
        elif action == "undo":
            button = app.editor.handles.undo if rng.random() < 0.7 else app.editor.handles.redo
            for _ in range(rng.randint(3, 12)):  # an undo storm
                await c.click(uuid_of(button))
        elif action == "upload_cut":
            tid = str(uuidlib.uuid4())
            half = self.stl[: len(self.stl) // 2]
            await c.send(
                vm.FileTransferStartUpload(
                    uuid_of(app.editor.handles.upload),
                    tid,
                    "cut.stl",
                    "model/stl",
                    2,
                    len(self.stl),
                )
            )
            await c.send(vm.FileTransferPart(uuid_of(app.editor.handles.upload), tid, 0, half))
            # ... and the second part never comes (the tab goes on with other things)
        return c


def test_tabs_sending_random_valid_and_invalid_messages_leave_the_server_responsive(
    app: NarrowspaceApp, problems: Problems
) -> None:
    result_uuid = uuid_of(app.results.handles.result)
    report: dict[str, Any] = {"probes": [], "rss": [], "ping": []}

    async def chaotic(k: int, stop: asyncio.Event, chaos: Chaos) -> None:
        c = ScriptedClient(app.port, f"chaos {k}")
        await c.connect()
        try:
            while not stop.is_set():
                c = await chaos.step(c)
                await asyncio.sleep(chaos.rng.uniform(0.01, 0.12))
        finally:
            await c.close()

    async def probe(stop: asyncio.Event, p: ScriptedClient) -> None:
        k = 0
        t_start = time.perf_counter()
        while not stop.is_set():
            k += 1
            value = round(1.0 + (k % 40) * 0.1 + 0.05, 2)  # never a value a chaos tab sends
            t0 = time.perf_counter()
            sent_after = app.worker._next_id
            # (the Weights folder is rebuilt when the obstacles change: look it up anew)
            await p.set_value(uuid_of(app.weights.handles.weights[0]), value)
            # answered: a request posted after the change was sent is planned and
            # published (an undo storm may take the weight itself back at once)
            deadline = t0 + PROBE_LIMIT_S * 4
            while time.perf_counter() < deadline:
                out = app.outcome
                if out is not None and out.request_id > sent_after:
                    break
                await asyncio.sleep(0.002)
            else:
                report.setdefault("unanswered", []).append(
                    (value, sent_after, p.notifications[-2:])
                )
            report["probes"].append(time.perf_counter() - t0)
            report["ping"].append(await p.ping_s())
            report["rss"].append((time.perf_counter() - t_start, float(rss_bytes())))
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), PROBE_EVERY_S)

    async def scenario() -> None:
        stop = asyncio.Event()
        chaos = [Chaos(app, seed) for seed in range(TABS)]
        async with ScriptedClient(app.port, "probe") as p:
            tasks = [asyncio.create_task(chaotic(k, stop, chaos[k])) for k in range(TABS)]
            prober = asyncio.create_task(probe(stop, p))
            await asyncio.sleep(CHAOS_S)
            stop.set()
            await asyncio.gather(*tasks, prober)
            report["counts"] = {k: sum(c.counts.get(k, 0) for c in chaos) for k in chaos[0].counts}
            # converge: the server settles, and the probe tab and a fresh tab show its state
            assert await asyncio.to_thread(app.wait_idle, 60)
            await asyncio.sleep(1.0)
            assert await asyncio.to_thread(app.wait_idle, 60)
            async with ScriptedClient(app.port, "late") as late:
                for tab in (p, late):
                    want = [float(s.value) for s in app.weights.handles.weights]
                    await tab.wait_for(
                        lambda t=tab, w=want: (
                            [t.value(uuid_of(s)) for s in app.weights.handles.weights] == w
                        ),
                        20,
                        f"{tab.name}: the server's weights",
                    )
                    await tab.wait_for(
                        lambda t=tab: (
                            t.value(result_uuid, "_markdown")
                            == app.results.handles.result._markdown
                        ),
                        20,
                        f"{tab.name}: the server's Result panel",
                    )
            report["clients_after"] = len(app.server.get_clients())

    asyncio.run(scenario())

    probes = report["probes"]
    rss = report["rss"]
    assert not report.get("unanswered"), report.get("unanswered")
    assert len(probes) >= CHAOS_S / (PROBE_EVERY_S + PROBE_LIMIT_S)
    assert max(probes) < PROBE_LIMIT_S, sorted(probes)[-5:]
    first = statistics.median(r for t, r in rss if t < 5.0)
    last = statistics.median(r for t, r in rss if t > rss[-1][0] - 5.0)
    growth = (last - first) / first
    assert growth < RSS_GROWTH, f"RSS grew {growth:.1%}"
    # the app's own state is as a scene edited by hand: it parses and plans
    assert app.outcome is not None
    assert not report.get("unanswered"), report.get("unanswered")
    # no traceback, no error: the only warnings are uploads refused while two cut-off
    # ones still held the in-flight slots (until they count as stalled)
    logs = [r for r in problems.records if not r.getMessage().startswith("Refused upload")]
    assert [f"{r.levelname}: {r.getMessage()}" for r in logs] == []
    assert not any(r.exc_info for r in problems.records)
    assert problems.thread_errors == [] and problems.callback_errors == []
    print(
        f"\nchaos: {TABS} tabs for {CHAOS_S:.0f} s, actions {report['counts']}; probe weight "
        f"change answered median {statistics.median(probes) * 1e3:.0f} ms, p90 "
        f"{sorted(probes)[int(0.9 * (len(probes) - 1))] * 1e3:.0f} ms, max "
        f"{max(probes) * 1e3:.0f} ms over {len(probes)} probes; ping median "
        f"{statistics.median(report['ping']) * 1e3:.1f} ms; RSS {first / 2**20:.0f} -> "
        f"{last / 2**20:.0f} MiB ({growth:+.1%}); published {app.worker.published}, dropped "
        f"{app.worker.dropped}"
    )


def test_a_value_that_does_not_fit_the_control_is_dropped_without_a_traceback(
    app: NarrowspaceApp, problems: Problems
) -> None:
    """ "x" for a slider, a property a button does not have: viser 1.1.1 would raise in
    its handler (a traceback in the log); the guard drops the message."""
    slider = app.weights.handles.weights[1]
    before = float(slider.value)

    async def scenario() -> None:
        async with ScriptedClient(app.port, "odd") as c:
            await c.wait_for(lambda: len(app.server.get_clients()) == 1, 10, "the client")
            await c.set_value(uuid_of(slider), "x")
            await c.send(vm.GuiUpdateMessage(uuid_of(slider), {"no_such_prop": 1}))
            await c.set_value(uuid_of(slider), 7.5)  # and the tab still works
            await c.wait_for(lambda: float(slider.value) == 7.5, 10, "the good value")

    assert before != 7.5
    asyncio.run(scenario())
    assert problems.all() == []


def test_cut_off_uploads_do_not_hold_the_upload_slots(
    app: NarrowspaceApp, problems: Problems, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Two uploads whose second half never comes (the in-flight cap is 2), then the tab
    goes away: a later upload from another tab is taken, not refused for ever."""
    button = uuid_of(app.editor.handles.upload)
    stl = small_stl()
    n = len(app.scene.obstacles)

    async def start(c: ScriptedClient, name: str, parts: int) -> None:
        tid = str(uuidlib.uuid4())
        await c.send(vm.FileTransferStartUpload(button, tid, name, "model/stl", parts, len(stl)))
        if parts == 1:
            await c.send(vm.FileTransferPart(button, tid, 0, stl))
        else:
            await c.send(vm.FileTransferPart(button, tid, 0, stl[: len(stl) // 2]))

    async def scenario() -> None:
        a = ScriptedClient(app.port, "cut")
        await a.connect()
        await a.wait_for(lambda: len(app.server.get_clients()) == 1, 10, "the client")
        await start(a, "cut1.stl", 2)
        await start(a, "cut2.stl", 2)
        await a.wait_for(lambda: len(app.server.gui._current_file_upload_states) == 2, 10, "2")
        await a.abort()
        async with ScriptedClient(app.port, "next") as b:
            await b.wait_for(lambda: len(app.server.get_clients()) == 1, 10, "the old tab gone")
            await start(b, "whole.stl", 1)
            await b.wait_for(lambda: len(app.scene.obstacles) == n + 1, 20, "the upload taken")

    asyncio.run(scenario())
    assert not [r for r in problems.records if r.getMessage().startswith("Refused upload")]
