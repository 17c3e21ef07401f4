"""A scripted viser client: a raw websocket that speaks viser 1.1.1's protocol like a tab.

Used by tests/test_load.py, tests/test_faults.py, tests/test_editor.py and
tests/test_upload.py. It connects with the server's own
Origin (app/ui/security.py refuses any other), reads the replay, sends the first
``ViewerCameraMessage`` (viser registers a client, and runs GUI callbacks for it, only
after that message), then keeps reading in a background task: the latest value of every
GUI property and every notification are recorded, so a test can wait for what a tab
would show. Only 127.0.0.1 is used.
"""

from __future__ import annotations

import asyncio
import contextlib
import http.client
import logging
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import msgspec.msgpack
import viser
import viser._gui_api
import viser._messages as vm
import websockets.asyncio.client
import websockets.typing
import zstandard

SUBPROTOCOL = f"viser-v{viser.__version__}"


def decode_frame(frame: bytes) -> list[dict[str, Any]]:
    """One server->client frame (viser.infra._infra._message_producer) -> messages."""
    inner_len = int.from_bytes(frame[0:8], "little")
    compressed_len = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(
        frame[16 : 16 + compressed_len], max_output_size=inner_len
    )
    return list(msgspec.msgpack.decode(inner)["messages"])


def encode(message: vm.Message) -> bytes:
    """A client->server message as viser's client sends it: a msgpack map with "type"."""
    return msgspec.msgpack.encode(message.as_serializable_dict())


def http_get_s(port: int, timeout: float = 10.0) -> float:
    """Seconds for one GET / of the page (with our own Host header)."""
    t0 = time.perf_counter()
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout)
    try:
        conn.request("GET", "/")
        resp = conn.getresponse()
        resp.read()
        assert resp.status == 200, resp.status
    finally:
        conn.close()
    return time.perf_counter() - t0


def camera_message() -> vm.ViewerCameraMessage:
    return vm.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0),
        position=(0.5, -2.0, 0.5),
        fov=0.9,
        near=0.01,
        far=100.0,
        image_height=720,
        image_width=1280,
        look_at=(0.5, 0.0, 0.3),
        up_direction=(0.0, 0.0, 1.0),
    )


class Problems:
    """Everything that went wrong off the test's thread: WARNING+ log records, thread
    exceptions, and exceptions in viser's callback thread pool (which viser 1.1.1 only
    prints to stderr, in viser._threadpool_exceptions.print_threadpool_errors)."""

    def __init__(self) -> None:
        self.records: list[logging.LogRecord] = []
        self.thread_errors: list[str] = []
        self.callback_errors: list[str] = []

    def all(self) -> list[str]:
        logs = [f"{r.name}: {r.levelname}: {r.getMessage()}" for r in self.records]
        return logs + self.thread_errors + self.callback_errors


class _Collect(logging.Handler):
    def __init__(self, into: list[logging.LogRecord]) -> None:
        super().__init__(logging.WARNING)
        self.into = into

    def emit(self, record: logging.LogRecord) -> None:
        self.into.append(record)


def rss_bytes() -> int:
    """Resident set size of this process (a server under test runs in it), bytes."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise AssertionError("no VmRSS in /proc/self/status")


@contextlib.contextmanager
def watch_problems(monkeypatch: Any) -> Iterator[Problems]:
    """Collect Problems while the block runs (monkeypatch: pytest's fixture)."""
    p = Problems()
    handler = _Collect(p.records)
    root = logging.getLogger()
    root.addHandler(handler)

    def on_thread_error(args: threading.ExceptHookArgs) -> None:
        p.thread_errors.append(f"thread {args.thread}: {args.exc_type.__name__}: {args.exc_value}")

    def on_callback_done(future: Any) -> None:
        if not future.cancelled() and future.exception() is not None:
            e = future.exception()
            p.callback_errors.append(f"GUI callback: {type(e).__name__}: {e}")

    monkeypatch.setattr(threading, "excepthook", on_thread_error)
    monkeypatch.setattr(viser._gui_api, "print_threadpool_errors", on_callback_done)
    try:
        yield p
    finally:
        root.removeHandler(handler)


async def until(predicate: Callable[[], bool], timeout: float, what: str) -> None:
    """Poll ``predicate`` on the event loop until it holds; fail naming ``what``."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await asyncio.sleep(0.02)


async def connected_tab(app: Any, name: str = "tab") -> ScriptedClient:
    """A scripted tab of a running NarrowspaceApp, once the server has registered it."""
    c = ScriptedClient(app.port, name)
    await c.connect()
    await until(
        lambda: c.closed_error is None and len(app.server.get_clients()) >= 1,
        10,
        "a registered tab",
    )
    return c


class ScriptedClient:
    """One tab. ``async with ScriptedClient(port) as c:`` connects and registers."""

    def __init__(self, port: int, name: str = "client") -> None:
        self.port = port
        self.name = name
        self.values: dict[str, dict[str, Any]] = {}
        """GUI uuid -> property -> latest value received (creation messages included)."""
        self.notifications: list[tuple[str, str]] = []
        """(title, body) of every NotificationShowMessage received, in order."""
        self.downloads: list[str] = []
        """Filenames of FileTransferStartDownload messages received."""
        self.transfer: list[dict[str, Any]] = []
        """Upload acknowledgements and notification removals received, in order."""
        self.update_times: dict[str, list[float]] = {}
        """GUI uuid -> time.perf_counter() of every GuiUpdateMessage received for it."""
        self.lights: list[tuple[bool, bool]] = []
        """(enabled, cast_shadow) of every EnableLightsMessage received, in order."""
        self.messages = 0
        self.frames: list[list[tuple[str, str]]] = []
        """(type, scene node name or GUI uuid) of every message, one list per websocket
        frame received after the replay, in order."""
        self._ws: websockets.asyncio.client.ClientConnection | None = None
        self._reader: asyncio.Task[None] | None = None
        self._changed = asyncio.Event()
        self.closed_error: BaseException | None = None

    async def __aenter__(self) -> ScriptedClient:
        await self.connect()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def connect(self) -> None:
        self._ws = await websockets.asyncio.client.connect(
            f"ws://127.0.0.1:{self.port}",
            origin=websockets.typing.Origin(f"http://127.0.0.1:{self.port}"),
            subprotocols=[websockets.typing.Subprotocol(SUBPROTOCOL)],
            open_timeout=10,
            max_size=None,
        )
        async with asyncio.timeout(20):
            done = False
            while not done:
                frame = await self._ws.recv()
                assert isinstance(frame, bytes)
                for m in decode_frame(frame):
                    self._record(m)
                    done = done or m["type"] == "ReplayDoneMessage"
        self._reader = asyncio.create_task(self._read_forever())
        await self.send(camera_message())  # a browser's first message; registers us

    async def close(self) -> None:
        if self._reader is not None:
            self._reader.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await self._reader
        if self._ws is not None:
            await self._ws.close()

    async def abort(self) -> None:
        """Drop the TCP connection without a closing handshake (a killed tab)."""
        assert self._ws is not None
        if self._reader is not None:
            self._reader.cancel()
        self._ws.transport.abort()

    async def send(self, message: vm.Message) -> None:
        assert self._ws is not None
        await self._ws.send(encode(message))

    async def set_value(self, uuid: str, value: Any) -> None:
        """What the browser sends when a slider/number/dropdown changes (the browser
        shows its own value at once; the server echoes it only to the other tabs)."""
        self.values.setdefault(uuid, {})["value"] = value
        await self.send(vm.GuiUpdateMessage(uuid, {"value": value}))

    async def click(self, uuid: str) -> None:
        """What the browser sends when a button is clicked."""
        await self.send(vm.GuiUpdateMessage(uuid, {"value": True}))

    async def ping_s(self) -> float:
        """Round trip of a websocket ping through the server's event loop, seconds."""
        assert self._ws is not None
        t0 = time.perf_counter()
        pong = await self._ws.ping()
        await asyncio.wait_for(pong, timeout=10)
        return time.perf_counter() - t0

    def value(self, uuid: str, prop: str = "value") -> Any:
        return self.values.get(uuid, {}).get(prop)

    async def wait_for(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"{self.name}: timed out waiting for {what}")
            self._changed.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._changed.wait(), min(left, 0.1))

    async def _read_forever(self) -> None:
        assert self._ws is not None
        try:
            async for frame in self._ws:
                assert isinstance(frame, bytes)
                ms = decode_frame(frame)
                self.frames.append([(m["type"], str(m.get("name", m.get("uuid", "")))) for m in ms])
                for m in ms:
                    self._record(m)
                self._changed.set()
        except websockets.exceptions.ConnectionClosed as e:
            self.closed_error = e

    def _record(self, m: dict[str, Any]) -> None:
        self.messages += 1
        kind = m["type"]
        if kind == "GuiUpdateMessage":
            self.values.setdefault(m["uuid"], {}).update(m["updates"])
            self.update_times.setdefault(m["uuid"], []).append(time.perf_counter())
        elif kind.startswith("Gui") and "uuid" in m and isinstance(m.get("props"), dict):
            state = self.values.setdefault(m["uuid"], {})
            state.update(m["props"])
            if "value" in m:
                state["value"] = m["value"]
        elif kind == "NotificationShowMessage":
            self.notifications.append((m["props"]["title"], m["props"]["body"]))
        elif kind == "EnableLightsMessage":
            self.lights.append((m["enabled"], m["cast_shadow"]))
        elif kind == "FileTransferStartDownload":
            self.downloads.append(m["filename"])
        elif kind in ("FileTransferPartAck", "RemoveNotificationMessage"):
            self.transfer.append(m)
