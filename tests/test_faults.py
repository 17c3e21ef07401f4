"""Faults: a planner that crashes, tabs that vanish mid-plan or mid-download, bad values
typed into the GUI, and exports that fail half-way through writing.

Clients are scripted websockets speaking viser's protocol (tests/scripted_client.py).
Only 127.0.0.1 is used; every server is stopped by its fixture.
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import threading
import time
from typing import Any

import pytest
from scripted_client import Problems, ScriptedClient

import app.planning.export as trajmod
from app import cli
from app.errors import ExportError
from app.planning.planner import plan as plan_scene
from app.scene import load_scene
from app.ui.app import NarrowspaceApp


@pytest.fixture
def app(served_app: NarrowspaceApp) -> NarrowspaceApp:
    """The module's server, reset to the scene file's values."""
    assert served_app.switch_scene(served_app.scene_name)
    assert served_app.wait_idle(30)
    served_app.notifications.clear()
    return served_app


def uuid_of(handle: Any) -> str:
    return str(handle._impl.uuid)


async def until(predicate: Any, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await asyncio.sleep(0.02)


async def two_tabs(app: NarrowspaceApp) -> tuple[ScriptedClient, ScriptedClient]:
    a, b = ScriptedClient(app.port, "a"), ScriptedClient(app.port, "b")
    await asyncio.gather(a.connect(), b.connect())
    await until(lambda: len(app.server.get_clients()) == 2, 10, "two registered clients")
    return a, b


# --------------------------------------------------------------------------------------
# A replan that raises
# --------------------------------------------------------------------------------------


def test_crashing_replan_keeps_the_previous_plan_and_notifies(
    app: NarrowspaceApp, problems: Problems, monkeypatch: pytest.MonkeyPatch
) -> None:
    """planner.plan raises RuntimeError once: the server keeps serving, the previous
    path and result stay on screen (marked), every tab is notified, and the next
    valid change plans again."""
    good = app.outcome
    assert good is not None and good.plan is not None
    real_plan = app.planner.plan
    calls = {"n": 0}

    def flaky(*args: Any, **kwargs: Any) -> Any:
        calls["n"] += 1
        if calls["n"] == 1:
            raise RuntimeError("injected fault")
        return real_plan(*args, **kwargs)

    monkeypatch.setattr(app.planner, "plan", flaky)
    slider = app.weights.handles.weights[0]
    result_uuid = uuid_of(app.results.handles.result)

    async def scenario() -> None:
        a, b = await two_tabs(app)
        try:
            await a.set_value(uuid_of(slider), 7.0)
            for tab in (a, b):
                await tab.wait_for(
                    lambda t=tab: any(n[0] == "Planning failed" for n in t.notifications),
                    10,
                    "the failure notification",
                )
            assert await asyncio.to_thread(app.wait_idle, 10)
            title, body = next(n for n in a.notifications if n[0] == "Planning failed")
            assert "RuntimeError: injected fault" in body and "previous plan" in body
            # Previous plan still shown: same outcome, path visible, result marked.
            assert app.outcome is good
            assert app.view.nodes["path"].visible
            text = app.results.handles.result.content
            assert "last change not planned" in text and "injected fault" in text
            assert f"| expansions | {good.plan.expansions} |" in text
            await b.wait_for(
                lambda: "last change not planned" in (b.value(result_uuid, "_markdown") or ""),
                10,
                "the marked result in the other tab",
            )
            name, data = app.export_bytes("trajectory")  # the shown plan is what exports
            assert json.loads(data)["plan"]["weights"][app.scene.obstacles[0].name] == 5.0
            # The next valid change plans again and clears the mark.
            await b.set_value(uuid_of(slider), 8.0)
            await until(
                lambda: (
                    app.outcome is not good
                    and app.outcome.plan is not None
                    and app.outcome.plan.scene.obstacles[0].weight == 8.0
                ),
                20,
                "the next plan",
            )
            assert await asyncio.to_thread(app.wait_idle, 10)
            assert "last change not planned" not in app.results.handles.result.content
            await a.wait_for(
                lambda: a.value(result_uuid, "_markdown") == app.results.handles.result._markdown,
                10,
                "the new result in tab a",
            )
        finally:
            await asyncio.gather(a.close(), b.close())

    asyncio.run(scenario())
    assert calls["n"] >= 2
    # Exactly the injected crash was logged, nothing else.
    logged = problems.all()
    assert len(logged) == 1 and "crashed" in logged[0], logged


# --------------------------------------------------------------------------------------
# Clients that vanish
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("how", ["close", "abort"])
def test_tab_leaving_mid_plan_does_not_disturb_the_other(
    app: NarrowspaceApp, problems: Problems, monkeypatch: pytest.MonkeyPatch, how: str
) -> None:
    """Tab a changes a weight and leaves (closing, or the connection dropped) while the
    slow plan runs: tab b still receives the published result; nothing is logged."""
    real_plan = app.planner.plan
    started = threading.Event()

    def slow(*args: Any, **kwargs: Any) -> Any:
        started.set()
        time.sleep(0.8)
        return real_plan(*args, **kwargs)

    monkeypatch.setattr(app.planner, "plan", slow)
    slider = app.weights.handles.weights[3]
    result_uuid = uuid_of(app.results.handles.result)

    async def scenario() -> None:
        a, b = await two_tabs(app)
        try:
            await a.set_value(uuid_of(slider), 2.5)
            assert await asyncio.to_thread(started.wait, 10), "the plan did not start"
            await (a.close() if how == "close" else a.abort())
            await until(lambda: len(app.server.get_clients()) == 1, 10, "a to be gone")
            assert await asyncio.to_thread(app.wait_idle, 20)
            assert app.outcome.plan is not None
            assert app.outcome.plan.scene.obstacles[3].weight == 2.5
            await b.wait_for(
                lambda: b.value(result_uuid, "_markdown") == app.results.handles.result._markdown,
                10,
                "the result in tab b",
            )
            assert b.value(uuid_of(slider)) == 2.5
            assert b.closed_error is None
        finally:
            await asyncio.gather(a.close(), b.close())

    asyncio.run(scenario())
    assert problems.all() == []


def test_tab_leaving_mid_download_does_not_disturb_the_other(
    app: NarrowspaceApp, problems: Problems, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Tab a asks for an 8 MiB export (8 parts) and drops its connection after the
    first message of the transfer; tab b then downloads and replans as usual."""
    real_export = app.export_bytes

    def big_export(what: str) -> tuple[str, bytes]:
        name, data = real_export(what)
        return name, data + b" " * (8 * 2**20)  # JSON allows trailing whitespace

    monkeypatch.setattr(app, "export_bytes", big_export)
    button = uuid_of(app.export.handles.export_traj)
    slider = app.weights.handles.weights[2]
    result_uuid = uuid_of(app.results.handles.result)

    async def scenario() -> None:
        a, b = await two_tabs(app)
        try:
            await a.click(button)
            await a.wait_for(lambda: bool(a.downloads), 10, "the download to start")
            await a.abort()
            await until(lambda: len(app.server.get_clients()) == 1, 10, "a to be gone")
            await b.click(button)
            await b.wait_for(
                lambda: len(b.downloads) == 1 and b.downloads[0].endswith(".json"),
                20,
                "b's download",
            )
            await b.set_value(uuid_of(slider), 3.5)
            await until(
                lambda: (
                    app.wait_idle(0)
                    and app.outcome.plan is not None
                    and app.outcome.plan.scene.obstacles[2].weight == 3.5
                ),
                20,
                "the replan",
            )
            await b.wait_for(
                lambda: b.value(result_uuid, "_markdown") == app.results.handles.result._markdown,
                10,
                "the result in tab b",
            )
            assert b.closed_error is None
            pong = await b.ping_s()
            assert pong < 1.0
        finally:
            await asyncio.gather(a.close(), b.close())

    asyncio.run(scenario())
    assert problems.all() == []


# --------------------------------------------------------------------------------------
# Bad values typed into the GUI
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("control", "value", "key"),
    [
        ("weight", 0.0, "obstacles[1].weight"),
        ("weight", -2.0, "obstacles[1].weight"),
        ("weight", math.nan, "obstacles[1].weight"),
        ("weight", math.inf, "obstacles[1].weight"),
        ("C", 0.0, "cost.C"),
        ("C", -1.0, "cost.C"),
        ("C", math.nan, "cost.C"),
        ("epsilon", 0.5, "search.heuristic_weight"),
    ],
)
def test_bad_value_from_a_tab_is_refused_and_snaps_back(
    app: NarrowspaceApp, problems: Problems, control: str, value: float, key: str
) -> None:
    """A value the browser's widget would not produce but a message can carry (weight 0,
    C = 0, NaN, ...) is refused with a notification naming the key, to the sender only;
    the scene, the plan and every tab keep the last good value."""
    w = app.weights.handles
    handle = {"weight": w.weights[1], "C": w.c_value, "epsilon": app.settings.handles.epsilon}[
        control
    ]

    async def scenario() -> None:
        a, b = await two_tabs(app)
        try:
            if control == "C":  # the number box is live only with Auto C off
                await a.set_value(uuid_of(w.auto_c), False)
                await until(lambda: app.scene.cost.C is not None, 10, "manual C")
                assert await asyncio.to_thread(app.wait_idle, 10)
            good_scene, good_plan = app.scene, app.outcome.plan
            good_value = handle.value
            await a.set_value(uuid_of(handle), value)
            await a.wait_for(
                lambda: any(n[0] == "Change refused" for n in a.notifications),
                10,
                "the refusal",
            )
            body = next(n[1] for n in a.notifications if n[0] == "Change refused")
            assert key in body, body
            # The sender's control snaps back, the other tab never leaves the good value.
            await a.wait_for(lambda: a.value(uuid_of(handle)) == good_value, 10, "snap back")
            assert b.value(uuid_of(handle)) == good_value
            assert await asyncio.to_thread(app.wait_idle, 10)
            assert app.scene is good_scene and app.outcome.plan is good_plan
            assert handle.value == good_value
            assert not any(n[0] == "Change refused" for n in b.notifications)
        finally:
            await asyncio.gather(a.close(), b.close())

    asyncio.run(scenario())
    assert problems.all() == []


# --------------------------------------------------------------------------------------
# Exports that fail while writing
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def planned() -> Any:
    p = plan_scene(load_scene())
    assert p.trajectory is not None
    return p


class _FailingFile:
    """Wraps a text file; the write that crosses `limit` characters writes a part of
    itself, then fails like a full disk (or is interrupted)."""

    def __init__(self, fh: Any, limit: int, exc: BaseException) -> None:
        self._fh, self._left, self._exc = fh, limit, exc

    def write(self, text: str) -> int:
        if len(text) >= self._left:
            self._fh.write(text[: self._left])
            self._fh.flush()
            raise self._exc
        self._left -= len(text)
        return int(self._fh.write(text))

    def __getattr__(self, name: str) -> Any:
        return getattr(self._fh, name)

    def __enter__(self) -> _FailingFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self._fh.close()


def _fail_mid_write(
    monkeypatch: pytest.MonkeyPatch, exc: BaseException, suffix: str | None = None
) -> None:
    """Make write_files' temporary file fail mid-write (only for targets ending in suffix)."""
    real_fdopen = os.fdopen
    real_mkstemp = trajmod.tempfile.mkstemp
    fds: set[int] = set()

    def mkstemp(*args: Any, **kwargs: Any) -> tuple[int, str]:
        fd, path = real_mkstemp(*args, **kwargs)
        if suffix is None or path.endswith(f"{suffix}.tmp") or f"{suffix}." in path:
            fds.add(fd)
        return fd, path

    def fdopen(fd: int, *args: Any, **kwargs: Any) -> Any:
        fh = real_fdopen(fd, *args, **kwargs)
        return _FailingFile(fh, 2000, exc) if fd in fds else fh

    monkeypatch.setattr(trajmod.tempfile, "mkstemp", mkstemp)
    monkeypatch.setattr(trajmod.os, "fdopen", fdopen)


@pytest.mark.parametrize(
    "exc", [OSError(28, "No space left on device"), KeyboardInterrupt()], ids=["ENOSPC", "ctrl-c"]
)
@pytest.mark.parametrize("fmt", ["json", "csv"])
def test_export_failing_mid_write_leaves_the_old_file_and_no_partial_file(
    planned: Any, tmp_path: Any, monkeypatch: pytest.MonkeyPatch, exc: BaseException, fmt: str
) -> None:
    """2000 characters into the file the write fails: the previous file is untouched
    and no partial or temporary file is left (write_json / write_csv)."""
    target = tmp_path / f"out.{fmt}"
    target.write_text("previous")
    _fail_mid_write(monkeypatch, exc)
    if fmt == "json":
        from app.planning.planner import Planner

        doc = trajmod.plan_document(planned, Planner().robot)
        call = lambda: trajmod.write_json(target, doc)  # noqa: E731
    else:
        call = lambda: trajmod.write_csv(target, planned.trajectory)  # noqa: E731
    with pytest.raises(ExportError if isinstance(exc, OSError) else KeyboardInterrupt):
        call()
    monkeypatch.undo()
    assert target.read_text() == "previous"
    assert [p.name for p in tmp_path.iterdir()] == [target.name]


@pytest.mark.parametrize("failing", [".json", ".csv"])
def test_cli_export_failing_mid_write_exits_2_and_writes_nothing(
    tmp_path: Any, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], failing: str
) -> None:
    """`narrowspace plan --json OUT --csv OUT` with the disk filling up mid-write of one
    of them: one line on stderr, exit code 2, no output file, no temporary file."""
    _fail_mid_write(monkeypatch, OSError(28, "No space left on device"), suffix=failing)
    out_json, out_csv = tmp_path / "t.json", tmp_path / "t.csv"
    code = cli.main(["plan", "--json", str(out_json), "--csv", str(out_csv)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "No space left" in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_exported_files_get_the_mode_the_umask_gives(planned: Any, tmp_path: Any, umask: int):
    """An export is an ordinary file (0666 less the umask), not the temporary file's
    private 0600, and replacing a file does not keep the old file's mode either."""
    target = tmp_path / "out.csv"
    target.write_text("previous")
    target.chmod(0o600)
    old = os.umask(umask)
    try:
        trajmod.write_csv(target, planned.trajectory)
    finally:
        os.umask(old)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask
