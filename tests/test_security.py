"""Tests of app/ui/security.py against real viser servers on 127.0.0.1.

Only loopback is used. The share tunnel is never reached: every test that could get to
viser's tunnel code puts a tripwire in place of viser's tunnel class first.
"""

from __future__ import annotations

import asyncio
import base64
import errno
import http.client
import logging
import os
import socket
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import msgspec.msgpack
import pytest
import viser
import viser._messages
import viser._viser
import websockets.asyncio.client
import websockets.asyncio.server
import websockets.exceptions
from scripted_client import decode_frame
from viser import infra

from app.ui import security

SUBPROTOCOL = f"viser-v{viser.__version__}"


# --------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------


def _new_server() -> viser.ViserServer:
    """Create the server the way the app does: loopback only."""
    return viser.ViserServer(host="127.0.0.1", port=0, verbose=False)


@pytest.fixture
def raw_server() -> Iterator[viser.ViserServer]:
    """A server that is NOT hardened (for controls)."""
    server = _new_server()
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture
def server() -> Iterator[viser.ViserServer]:
    server = _new_server()
    try:
        security.harden(server, allowed_hosts=["narrowspace.test"])
        yield server
    finally:
        server.stop()


class Tripwire:
    """Stands in for viser's tunnel class; records any use instead of connecting."""

    def __init__(self) -> None:
        self.calls: list[tuple[Any, ...]] = []

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        self.calls.append(args)
        raise AssertionError(f"share tunnel constructed with {args!r}")


@pytest.fixture
def tripwire(monkeypatch: pytest.MonkeyPatch) -> Tripwire:
    wire = Tripwire()
    monkeypatch.setattr(viser._viser, "ViserTunnel", wire)
    return wire


def _ws_key() -> str:
    return base64.b64encode(os.urandom(16)).decode()


def _raw_request(port: int, headers: dict[str, str], path: str = "/") -> int:
    """Send one GET to 127.0.0.1:port with exactly these headers; return the status."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    try:
        conn.putrequest("GET", path, skip_host=True, skip_accept_encoding=True)
        for name, value in headers.items():
            conn.putheader(name, value)
        conn.endheaders()
        return conn.getresponse().status
    finally:
        conn.close()


def _handshake_headers(host: str, origin: str | None) -> dict[str, str]:
    headers = {
        "Host": host,
        "Upgrade": "websocket",
        "Connection": "Upgrade",
        "Sec-WebSocket-Key": _ws_key(),
        "Sec-WebSocket-Version": "13",
    }
    if origin is not None:
        headers["Origin"] = origin
    return headers


async def _read_until_replay_done(ws: websockets.asyncio.client.ClientConnection) -> list[str]:
    types: list[str] = []
    async with asyncio.timeout(5):
        while "ReplayDoneMessage" not in types:
            frame = await ws.recv()
            assert isinstance(frame, bytes)
            types.extend(m["type"] for m in decode_frame(frame))
    return types


def _encode_client_message(message: viser._messages.Message) -> bytes:
    """Encode a client->server message as viser's client does: a msgpack map with a
    "type" key (the server decodes it in infra.Message.deserialize)."""
    payload = msgspec.msgpack.encode(message.as_serializable_dict())
    assert viser._messages.Message.deserialize(payload) == message  # As the server does.
    return payload


def _wait_for(predicate: Callable[[], bool], timeout: float = 3.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


async def _send_share_request(port: int, then_wait: Callable[[], bool]) -> bool:
    """Connect as a legitimate client, send ShareUrlRequest, wait for then_wait()."""
    async with websockets.asyncio.client.connect(
        f"ws://127.0.0.1:{port}",
        origin=websockets.typing.Origin(f"http://127.0.0.1:{port}"),
        subprotocols=[websockets.typing.Subprotocol(SUBPROTOCOL)],
        open_timeout=5,
    ) as ws:
        await _read_until_replay_done(ws)
        await ws.send(_encode_client_message(viser._messages.ShareUrlRequest()))
        ok = await asyncio.to_thread(_wait_for, then_wait)
        # Give the thread pool time to run anything a handler might have submitted.
        await asyncio.sleep(0.3)
        # The connection is still alive.
        pong = await ws.ping()
        await asyncio.wait_for(pong, timeout=2)
        return ok


# --------------------------------------------------------------------------------------
# Guard: the viser internals security.py relies on
# --------------------------------------------------------------------------------------


def test_viser_internals_still_match(raw_server: viser.ViserServer) -> None:
    msg = "viser internals changed: {}; re-check app/ui/security.py"
    ws = getattr(raw_server, "_websock_server", None)
    assert isinstance(ws, infra.WebsockServer), msg.format("ViserServer._websock_server")
    handlers = getattr(ws, "_incoming_handlers", None)
    assert isinstance(handlers, dict), msg.format("WebsockServer._incoming_handlers")
    for name in ("ShareUrlRequest", "ShareUrlDisconnect"):
        cls = getattr(viser._messages, name, None)
        assert isinstance(cls, type), msg.format(f"viser._messages.{name}")
        assert issubclass(cls, infra.Message), msg.format(f"{name} is not a Message")
        assert len(handlers.get(cls, [])) == 1, msg.format(f"one handler for {name}")
    assert isinstance(getattr(viser._viser, "ViserTunnel", None), type), msg.format(
        "viser._viser.ViserTunnel (tunnel factory used by request_share_url)"
    )
    assert callable(getattr(raw_server, "request_share_url", None)), msg.format(
        "ViserServer.request_share_url"
    )
    loop = getattr(ws, "_background_event_loop", None)
    assert isinstance(loop, asyncio.AbstractEventLoop) and loop.is_running(), msg.format(
        "WebsockServer._background_event_loop"
    )
    ws_server = security._find_websockets_server(loop, raw_server.get_port())
    assert isinstance(ws_server, websockets.asyncio.server.Server)
    assert getattr(ws_server.process_request, "__name__", None) == "viser_http_server", msg.format(
        "process_request of the websockets server"
    )
    assert "show_share_button" in raw_server.gui.configure_theme.__code__.co_varnames, msg.format(
        "GuiApi.configure_theme(show_share_button=...)"
    )


def test_viser_version_is_the_reviewed_one() -> None:
    assert viser.__version__ == security.REVIEWED_VISER_VERSION, (
        f"viser is {viser.__version__}, security.py was reviewed against "
        f"{security.REVIEWED_VISER_VERSION}: re-check app/ui/security.py, then update "
        "REVIEWED_VISER_VERSION"
    )


def test_harden_fails_closed_when_internals_are_missing(
    raw_server: viser.ViserServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(raw_server, "_websock_server", object())
    stopped: list[bool] = []
    monkeypatch.setattr(raw_server, "stop", lambda: stopped.append(True))
    with pytest.raises(security.ViserInternalsChanged, match="re-check app/ui/security.py"):
        security.harden(raw_server, allowed_hosts=[])
    assert stopped == [True]


@pytest.mark.parametrize("bad", ["0.0.0.0", "*", "evil.example:80", "http://x", "a b"])
def test_harden_rejects_bad_allowed_hosts(raw_server: viser.ViserServer, bad: str) -> None:
    with pytest.raises(ValueError):
        security.harden(raw_server, allowed_hosts=[bad])


# --------------------------------------------------------------------------------------
# Binding
# --------------------------------------------------------------------------------------


def test_server_listens_on_loopback_only(server: viser.ViserServer) -> None:
    port = server.get_port()
    assert server.get_host() == "127.0.0.1"
    ws = server._websock_server
    assert ws._background_event_loop is not None
    ws_server = security._find_websockets_server(ws._background_event_loop, port)
    bound = [sock.getsockname()[:2] for sock in ws_server.sockets]
    assert bound == [("127.0.0.1", port)]
    # Another address of this machine must not reach it. 127.0.0.2 is routed to the
    # loopback interface too, so it answers only if the server had bound a wildcard.
    with socket.socket() as probe:
        probe.settimeout(2)
        assert probe.connect_ex(("127.0.0.2", port)) == errno.ECONNREFUSED
    with socket.create_connection(("127.0.0.1", port), timeout=2):
        pass


# --------------------------------------------------------------------------------------
# Origin / Host checks
# --------------------------------------------------------------------------------------


def test_forged_origin_is_refused(server: viser.ViserServer) -> None:
    port = server.get_port()

    async def attempt() -> None:
        async with websockets.asyncio.client.connect(
            f"ws://127.0.0.1:{port}",
            origin=websockets.typing.Origin("http://evil.example"),
            subprotocols=[websockets.typing.Subprotocol(SUBPROTOCOL)],
            open_timeout=5,
        ):
            pass

    with pytest.raises(websockets.exceptions.InvalidStatus) as info:
        asyncio.run(attempt())
    assert info.value.response.status_code == 403


def test_forged_origin_connects_on_unhardened_server(raw_server: viser.ViserServer) -> None:
    """Control: without harden() the same forged Origin gets in (the hole is real)."""
    port = raw_server.get_port()
    status = _raw_request(port, _handshake_headers(f"127.0.0.1:{port}", "http://evil.example"))
    assert status == 101


@pytest.mark.parametrize("host", ["127.0.0.1", "localhost"])
def test_own_origin_connects_and_gets_initial_messages(
    server: viser.ViserServer, host: str
) -> None:
    port = server.get_port()

    async def attempt() -> list[str]:
        async with websockets.asyncio.client.connect(
            f"ws://127.0.0.1:{port}",
            origin=websockets.typing.Origin(f"http://{host}:{port}"),
            subprotocols=[websockets.typing.Subprotocol(SUBPROTOCOL)],
            open_timeout=5,
        ) as ws:
            return await _read_until_replay_done(ws)

    types = asyncio.run(attempt())
    assert "ReplayDoneMessage" in types
    assert len(types) > 1, types  # The persistent scene/GUI state came first.


def test_missing_origin_is_allowed(server: viser.ViserServer) -> None:
    port = server.get_port()

    async def attempt() -> list[str]:
        async with websockets.asyncio.client.connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=[websockets.typing.Subprotocol(SUBPROTOCOL)],
            open_timeout=5,
        ) as ws:
            return await _read_until_replay_done(ws)

    assert "ReplayDoneMessage" in asyncio.run(attempt())


def test_handshake_header_matrix(server: viser.ViserServer) -> None:
    port = server.get_port()
    own = f"127.0.0.1:{port}"
    cases: list[tuple[str, str | None, int]] = [
        (own, f"http://127.0.0.1:{port}", 101),
        (f"localhost:{port}", f"http://localhost:{port}", 101),
        (f"LOCALHOST:{port}", f"http://localhost:{port}", 101),
        (f"[::1]:{port}", f"http://[::1]:{port}", 101),
        (f"narrowspace.test:{port}", f"http://narrowspace.test:{port}", 101),
        (own, f"http://narrowspace.test:{port}", 101),
        (own, None, 101),
        (own, "http://evil.example", 403),
        (own, f"http://evil.example:{port}", 403),
        (own, f"http://127.0.0.1:{port + 1}", 403),
        (own, "http://127.0.0.1", 403),
        (own, f"https://127.0.0.1:{port}", 403),
        (own, f"http://127.0.0.1.evil.example:{port}", 403),
        (own, "null", 403),
        (own, "", 403),
        (f"evil.example:{port}", f"http://evil.example:{port}", 403),  # DNS rebinding
        (f"evil.example:{port}", None, 403),
        ("127.0.0.1", f"http://127.0.0.1:{port}", 403),  # wrong (default) port
        (f"127.0.0.1:{port + 1}", None, 403),
    ]
    for host, origin, expected in cases:
        status = _raw_request(port, _handshake_headers(host, origin))
        assert status == expected, (host, origin, status)


def test_http_get_checks_host(server: viser.ViserServer) -> None:
    port = server.get_port()
    assert _raw_request(port, {"Host": f"127.0.0.1:{port}"}) == 200
    assert _raw_request(port, {"Host": f"localhost:{port}"}) == 200
    assert _raw_request(port, {"Host": f"narrowspace.test:{port}"}) == 200
    assert _raw_request(port, {"Host": f"evil.example:{port}"}) == 403
    assert _raw_request(port, {"Host": "evil.example"}) == 403
    assert _raw_request(port, {}) == 403  # No Host at all.
    # A foreign page's cross-origin fetch carries its Origin: refused too.
    headers = {"Host": f"127.0.0.1:{port}", "Origin": "http://evil.example"}
    assert _raw_request(port, headers) == 403
    # Same-origin module scripts send our own Origin: fine.
    headers = {"Host": f"127.0.0.1:{port}", "Origin": f"http://127.0.0.1:{port}"}
    assert _raw_request(port, headers) == 200


def test_duplicate_headers_are_refused(server: viser.ViserServer) -> None:
    port = server.get_port()
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    try:
        conn.putrequest("GET", "/", skip_host=True)
        conn.putheader("Host", f"127.0.0.1:{port}")
        conn.putheader("Host", f"evil.example:{port}")
        conn.endheaders()
        assert conn.getresponse().status == 403
    finally:
        conn.close()


def test_harden_is_idempotent(server: viser.ViserServer) -> None:
    security.harden(server, allowed_hosts=[])
    port = server.get_port()
    assert _raw_request(port, {"Host": f"127.0.0.1:{port}"}) == 200
    assert _raw_request(port, {"Host": f"narrowspace.test:{port}"}) == 403  # Policy replaced.
    assert _raw_request(port, _handshake_headers(f"127.0.0.1:{port}", "http://evil.example")) == (
        403
    )


# --------------------------------------------------------------------------------------
# Share tunnel
# --------------------------------------------------------------------------------------


def test_share_request_reaches_viser_handler_on_unhardened_server(
    raw_server: viser.ViserServer, tripwire: Tripwire
) -> None:
    """Control: our encoding of ShareUrlRequest is what viser acts on (the tripwire,
    not a real tunnel, is what gets constructed)."""
    port = raw_server.get_port()
    touched = asyncio.run(_send_share_request(port, lambda: bool(tripwire.calls)))
    assert touched
    assert tripwire.calls == [("share.viser.studio", port)]


def test_share_request_never_opens_a_tunnel(
    server: viser.ViserServer, tripwire: Tripwire, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING, logger=security.__name__)

    def refused() -> bool:
        return any("Refused ShareUrlRequest" in r.getMessage() for r in caplog.records)

    port = server.get_port()
    assert asyncio.run(_send_share_request(port, refused)), "ShareUrlRequest never arrived"
    assert tripwire.calls == []
    assert server._share_tunnel is None
    # The server still serves.
    assert _raw_request(port, {"Host": f"127.0.0.1:{port}"}) == 200


def test_share_handlers_and_button_are_replaced(server: viser.ViserServer) -> None:
    handlers = server._websock_server._incoming_handlers
    assert handlers[viser._messages.ShareUrlRequest] == [security._refuse_share_request]
    assert handlers[viser._messages.ShareUrlDisconnect] == [security._ignore_share_disconnect]
    theme = server._websock_server._broadcast_buffer.message_from_id
    themes = [m for m in theme.values() if type(m).__name__ == "ThemeConfigurationMessage"]
    assert themes and all(m.show_share_button is False for m in themes)


def test_request_share_url_refuses(server: viser.ViserServer, tripwire: Tripwire) -> None:
    with pytest.raises(security.ShareTunnelDisabledError):
        server.request_share_url()
    assert tripwire.calls == []


def test_tunnel_factory_refuses_even_via_viser_code(server: viser.ViserServer) -> None:
    # Bypass the instance override: viser's own request_share_url must hit our refusing
    # factory. Check the factory first, so that a failure here can't open a tunnel.
    assert viser._viser.ViserTunnel is security._RefusedTunnel
    with pytest.raises(security.ShareTunnelDisabledError):
        viser.ViserServer.request_share_url(server, verbose=False)
    assert server._share_tunnel is None


def test_no_threads_left_behind() -> None:
    before = set(threading.enumerate())
    server = _new_server()
    try:
        security.harden(server, allowed_hosts=[])
    finally:
        server.stop()
    assert _wait_for(lambda: set(threading.enumerate()) <= before, timeout=3)
