"""Server-side hardening of the viser server that narrowspace's browser app runs on.

Call :func:`harden` right after creating the server::

    server = viser.ViserServer(host="127.0.0.1", port=port)
    harden(server, allowed_hosts=user_hosts)   # before adding any GUI or scene content
    server.gui.configure_theme(..., show_share_button=False)   # every later call too

``harden`` itself calls ``configure_theme(show_share_button=False)``, which resets every
other theme option, so the app's own ``configure_theme`` must come after it.

What it does (viser 1.1.1, websockets 16):

1. **Share tunnel off.** viser lets *any* connected client send ``ShareUrlRequest``, which
   opens a tunnel to a public relay (``share.viser.studio``). :func:`harden` replaces the
   server-side handlers for ``ShareUrlRequest`` / ``ShareUrlDisconnect`` with ones that
   only log, makes ``server.request_share_url()`` raise :class:`ShareTunnelDisabledError`,
   and replaces viser's tunnel factory (``viser._viser.ViserTunnel``) with one that
   refuses to construct. The factory is replaced as soon as this module is imported, so
   it also covers the deprecated ``ViserServer(share=True)`` as long as this module was
   imported first. It also hides the Share button.
2. **Origin and Host checks.** viser serves the page and the websocket on one port
   through a ``websockets`` server with no Origin check. :func:`harden` wraps that
   server's ``process_request`` hook so that every request (websocket handshake or plain
   HTTP GET) is answered ``403 Forbidden`` unless

   * its ``Host`` header is one of this server's own ``host:port`` pairs (loopback names,
     the bound host, and ``allowed_hosts``, all with the real port), which stops DNS
     rebinding, and
   * its ``Origin`` header, if any, is ``http://`` plus one of those same ``host:port``
     pairs, which stops foreign web pages from opening the websocket (cross-site
     websocket hijacking).

   A request with **no** Origin header is let through on purpose. Browsers always send
   Origin on websocket handshakes (and on cross-origin requests), so a request without
   one is not a web page acting for the user. It comes from a local non-browser client,
   such as our own Python tests, which could send any header it liked anyway.
   ``Origin: null`` (sandboxed iframes, ``file://`` pages) is refused.

Not protected: any local process or user on this machine can still connect (there is no
authentication), and if the app binds a non-loopback host, anyone on the network who
sends a matching Host header can too. No TLS. Plain HTTP GETs with no Origin (top-level
navigation) are checked on Host only. The page must be opened on the server's own port:
an SSH/port forward to a *different* local port is refused (Host/Origin port mismatch).

3. **Upload cap** (:func:`limit_uploads`, called by the app after ``harden``). viser 1.1.1
   buffers a file upload in memory, part by part, for as many bytes as the client says
   it will send: there is no total cap, only one websocket message's (50 MiB). The
   server-side handlers of ``FileTransferStartUpload`` and ``FileTransferPart`` are
   wrapped: a transfer that declares more than the cap (or absurdly many parts, or
   arrives while others are still in flight) is refused at its first message, before a
   byte is buffered, and one whose parts add up to more than it declared is dropped at
   the part that crosses the line.

If a viser upgrade moves the internals this relies on, :func:`harden` raises
:class:`ViserInternalsChanged` (and stops the server) instead of running unprotected;
``tests/test_security.py`` checks the same internals.
"""

from __future__ import annotations

import asyncio
import gc
import http
import ipaddress
import logging
import time
from collections.abc import Awaitable, Callable, Sequence
from typing import Any, NoReturn

import viser
import viser._messages
import viser._viser
import websockets.asyncio.server
from viser import infra
from websockets.asyncio.server import ServerConnection
from websockets.http11 import Request, Response

__all__ = [
    "LOOPBACK_HOSTS",
    "MAX_UPLOADS_IN_FLIGHT",
    "REVIEWED_VISER_VERSION",
    "ShareTunnelDisabledError",
    "ViserInternalsChanged",
    "harden",
    "limit_uploads",
]

logger = logging.getLogger(__name__)

#: The viser version whose internals this module was written against.
REVIEWED_VISER_VERSION = "1.1.1"

#: Host names that always count as "this server" (with the server's real port).
LOOPBACK_HOSTS: tuple[str, ...] = ("127.0.0.1", "localhost", "::1")

_WILDCARD_HOSTS = frozenset({"", "0.0.0.0", "::", "*"})
_RECHECK = "re-check app/ui/security.py"

ProcessRequest = Callable[[ServerConnection, Request], Any]


class ViserInternalsChanged(RuntimeError):
    """A viser/websockets internal that :func:`harden` hooks is missing or changed."""


class ShareTunnelDisabledError(RuntimeError):
    """The viser share tunnel is disabled in narrowspace."""


def _internals_changed(what: str) -> NoReturn:
    raise ViserInternalsChanged(f"viser internals changed: {what}; {_RECHECK}")


# --------------------------------------------------------------------------------------
# Share tunnel
# --------------------------------------------------------------------------------------


class _RefusedTunnel:
    """Stands in for ``viser._tunnel.ViserTunnel``: refuses to construct."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        logger.warning("Refused to create a viser share tunnel (disabled in narrowspace)")
        raise ShareTunnelDisabledError("the viser share tunnel is disabled in narrowspace")


def _install_tunnel_refuser(*, strict: bool) -> None:
    """Replace viser's tunnel factory for the whole process (idempotent)."""
    current = getattr(viser._viser, "ViserTunnel", None)
    if current is _RefusedTunnel:
        return
    if not isinstance(current, type):
        if strict:
            _internals_changed("viser._viser.ViserTunnel is not a class")
        return
    viser._viser.ViserTunnel = _RefusedTunnel  # type: ignore[misc,assignment]


def _refuse_share_request(client_id: int, message: object) -> None:
    logger.warning(
        "Refused ShareUrlRequest from client %s: the share tunnel is disabled", client_id
    )


def _ignore_share_disconnect(client_id: int, message: object) -> None:
    logger.debug("Ignored ShareUrlDisconnect from client %s", client_id)


def _refused_request_share_url(verbose: bool = True) -> str | None:
    logger.warning("Refused request_share_url(): the share tunnel is disabled")
    raise ShareTunnelDisabledError("the viser share tunnel is disabled in narrowspace")


def _disable_share_tunnel(server: viser.ViserServer, ws: infra.WebsockServer) -> None:
    _install_tunnel_refuser(strict=True)
    replacements: tuple[tuple[type[Any], Callable[[int, object], None]], ...] = (
        (viser._messages.ShareUrlRequest, _refuse_share_request),
        (viser._messages.ShareUrlDisconnect, _ignore_share_disconnect),
    )
    for message_cls, replacement in replacements:
        if message_cls not in ws._incoming_handlers:
            _internals_changed(f"no handler registered for {message_cls.__name__}")
        # Swap the whole list in one assignment: no moment where viser's handler and
        # ours coexist, and the event loop (which snapshots the list) sees old or new.
        ws._incoming_handlers[message_cls] = [replacement]
    # viser's handler lambda looks up ``self.request_share_url`` at call time, so this
    # instance override also covers a viser handler that somehow got re-registered.
    setattr(server, "request_share_url", _refused_request_share_url)  # noqa: B010
    server.gui.configure_theme(show_share_button=False)


# --------------------------------------------------------------------------------------
# Host / Origin checks
# --------------------------------------------------------------------------------------


def _normalize_host(host: str) -> str:
    """Lower-case a host name; put IPv6 literals in brackets. Raise on ports or junk."""
    name = host.strip().lower()
    if name.startswith("[") and name.endswith("]"):
        name = name[1:-1]
    if name in _WILDCARD_HOSTS:
        raise ValueError(f"allowed host {host!r} is a wildcard, not a host name")
    if any(c in name for c in "/@?#[] \t") or name.startswith("."):
        raise ValueError(f"allowed host {host!r} must be a bare host name or IP address")
    if ":" in name:
        try:
            return f"[{ipaddress.IPv6Address(name).compressed}]"
        except ValueError:
            raise ValueError(
                f"allowed host {host!r} must not include a port (the real port is added)"
            ) from None
    return name


class _Policy:
    """The exact ``Host`` and ``Origin`` header values this server accepts."""

    def __init__(self, hosts: Sequence[str], port: int) -> None:
        self.port = port
        host_values: set[str] = set()
        for host in hosts:
            name = _normalize_host(host)
            host_values.add(f"{name}:{port}")
            if port == 80:  # Browsers omit the default port.
                host_values.add(name)
        self.host_values = frozenset(host_values)
        self.origin_values = frozenset(f"http://{value}" for value in host_values)

    def refusal_reason(self, request: Request) -> str | None:
        """Why this request must be refused, or None if it may go through."""
        hosts = request.headers.get_all("Host")
        if len(hosts) != 1:
            return f"expected one Host header, got {len(hosts)}"
        if hosts[0].strip().lower() not in self.host_values:
            return f"Host {hosts[0][:100]!r} is not this server"
        origins = request.headers.get_all("Origin")
        if not origins:
            return None  # Not a browser page: see the module docstring.
        if len(origins) > 1:
            return f"expected at most one Origin header, got {len(origins)}"
        if origins[0].strip().lower() not in self.origin_values:
            return f"Origin {origins[0][:100]!r} is not this server"
        return None


class _RequestFilter:
    """Replacement for the websockets server's ``process_request`` hook."""

    def __init__(self, inner: ProcessRequest | None, policy: _Policy) -> None:
        self.inner = inner
        self.policy = policy

    def __call__(
        self, connection: ServerConnection, request: Request
    ) -> Response | None | Awaitable[Response | None]:
        reason = self.policy.refusal_reason(request)
        if reason is not None:
            kind = "websocket handshake" if "Sec-WebSocket-Key" in request.headers else "request"
            logger.warning("Refused %s for %r: %s", kind, request.path[:100], reason)
            return connection.respond(http.HTTPStatus.FORBIDDEN, "Forbidden\n")
        if self.inner is None:
            return None
        return self.inner(connection, request)


def _find_websockets_server(
    loop: asyncio.AbstractEventLoop, port: int
) -> websockets.asyncio.server.Server:
    """The websockets ``Server`` viser runs on ``loop``.

    viser keeps it only in a local variable of ``WebsockServer._background_worker``, so it
    is found among live objects: the one ``websockets.asyncio.server.Server`` whose event
    loop is viser's background loop and whose sockets listen on ``port``.
    """
    found = [
        obj
        for obj in gc.get_objects()
        if isinstance(obj, websockets.asyncio.server.Server) and getattr(obj, "loop", None) is loop
    ]
    if len(found) != 1:
        _internals_changed(
            f"expected one websockets.asyncio.server.Server on viser's event loop, "
            f"found {len(found)}"
        )
    ws_server = found[0]
    ports = {sock.getsockname()[1] for sock in ws_server.sockets}
    if ports != {port}:
        _internals_changed(f"websockets server listens on {sorted(ports)}, not on {port}")
    if not hasattr(ws_server, "process_request") or not isinstance(ws_server.handlers, dict):
        _internals_changed("websockets Server has no process_request / handlers attributes")
    return ws_server


def _install_request_filter(ws: infra.WebsockServer, policy: _Policy) -> None:
    loop = getattr(ws, "_background_event_loop", None)
    if not isinstance(loop, asyncio.AbstractEventLoop) or not loop.is_running():
        _internals_changed("WebsockServer._background_event_loop is not a running loop")

    async def install() -> int:
        # Runs on viser's event loop, so no handshake can start half-way through.
        ws_server = _find_websockets_server(loop, policy.port)
        current = ws_server.process_request
        first_time = not isinstance(current, _RequestFilter)
        inner: ProcessRequest | None = (
            current.inner if isinstance(current, _RequestFilter) else current
        )
        if inner is not None and getattr(inner, "__name__", None) != "viser_http_server":
            _internals_changed(f"unexpected process_request {inner!r}")
        ws_server.process_request = _RequestFilter(inner, policy)
        dropped = 0
        if first_time:
            # Connections accepted before the swap already captured the old hook (or
            # passed it): drop them. Browsers reconnect and are checked this time.
            for connection in list(ws_server.handlers):
                connection.transport.abort()
                dropped += 1
        return dropped

    dropped = asyncio.run_coroutine_threadsafe(install(), loop).result(timeout=10.0)
    if dropped:
        logger.warning("Dropped %d connection(s) opened before harden()", dropped)


# --------------------------------------------------------------------------------------
# Entry point
# --------------------------------------------------------------------------------------


def _websock_server(server: viser.ViserServer) -> infra.WebsockServer:
    ws = getattr(server, "_websock_server", None)
    if not isinstance(ws, infra.WebsockServer):
        _internals_changed("ViserServer._websock_server is not a viser.infra.WebsockServer")
    if not isinstance(getattr(ws, "_incoming_handlers", None), dict):
        _internals_changed("WebsockServer._incoming_handlers is not a dict")
    return ws


def harden(server: viser.ViserServer, *, allowed_hosts: Sequence[str] = ()) -> None:
    """Lock down a freshly created :class:`viser.ViserServer` (see the module docstring).

    Args:
        server: the server, created with ``host="127.0.0.1"`` unless the user asked
            for another address. Call this right after creating it.
        allowed_hosts: extra host names or IP addresses (no scheme, no port) under which
            the user opens the page, e.g. ``["mybox.local"]``. Loopback names and the
            bound host are always allowed, with the server's real port.

    Raises:
        ValueError: an entry of ``allowed_hosts`` is not a bare host name.
        ViserInternalsChanged: viser's internals no longer match; the server has been
            stopped, because running it unprotected is worse than not running it.
    """
    if isinstance(allowed_hosts, str):
        raise TypeError("allowed_hosts must be a sequence of host names, not a string")
    if viser.__version__ != REVIEWED_VISER_VERSION:
        logger.warning(
            "viser %s is not the reviewed version %s: %s",
            viser.__version__,
            REVIEWED_VISER_VERSION,
            _RECHECK,
        )
    extra_hosts = [_normalize_host(host) for host in allowed_hosts]  # ValueError first.
    try:
        ws = _websock_server(server)
        bound_host = server.get_host()
        hosts = [*LOOPBACK_HOSTS, *extra_hosts]
        if bound_host.strip("[]").lower() in _WILDCARD_HOSTS:
            logger.warning(
                "viser listens on all interfaces (%r): anyone on the network can connect "
                "by sending an allowed Host header; there is no authentication",
                bound_host,
            )
        else:
            hosts.append(bound_host)
        policy = _Policy(hosts, server.get_port())
        _disable_share_tunnel(server, ws)
        _install_request_filter(ws, policy)
    except ViserInternalsChanged:
        logger.error("viser internals changed: stopping the server instead of running it open")
        try:
            server.stop()
        except Exception:
            logger.exception("could not stop the viser server")
        raise
    logger.info(
        "viser server hardened: share tunnel off, Host/Origin allowed for %s",
        sorted(policy.host_values),
    )


# --------------------------------------------------------------------------------------
# Upload cap
# --------------------------------------------------------------------------------------

UPLOAD_STALL_S = 15.0
"""A transfer with no part for this long is dropped when the next one starts (the
browser sends its parts back to back; a cut-off upload never finishes)."""
MAX_UPLOADS_IN_FLIGHT = 2
"""Transfers buffered at once, over every tab: a third waits its turn (refused, with a
word), so no client can multiply the cap by starting many."""
UPLOAD_PART_BYTES = 512 * 1024
"""The part size viser 1.1.1's browser client sends (UploadButton.tsx, ``chunkSize``)."""
UPLOAD_TOAST_PREFIX = "upload-"
"""viser 1.1.1's browser shows an upload's progress in a notification with the id
``"upload-" + transfer_uuid``; a refused transfer removes it (it would spin forever)."""

UploadRefused = Callable[["viser.ClientHandle | None", str, str], None]
"""Told (tab, uploaded file name, one-line reason) when a transfer is refused."""


def _bound_handler(
    ws: infra.WebsockServer, message_cls: type[Any], owner: object, name: str
) -> Any:
    """The one handler viser registered for ``message_cls``: ``owner.<name>``."""
    handlers = ws._incoming_handlers.get(message_cls)
    expected = getattr(owner, name, None)
    if (
        not isinstance(handlers, list)
        or len(handlers) != 1
        or getattr(handlers[0], "__func__", None) is not getattr(expected, "__func__", None)
        or getattr(handlers[0], "__self__", None) is not owner
    ):
        _internals_changed(f"the {message_cls.__name__} handler is not GuiApi.{name}")
    return handlers[0]


def guard_gui_updates(server: viser.ViserServer) -> None:
    """Drop a GUI update that viser 1.1.1 would fail on in its message handler (a
    traceback in the log for each): a property the control does not have, or a value
    that does not convert to the control's type ("x" for a slider). A browser never
    sends these; a scripted or stale client may."""
    ws = _websock_server(server)
    gui = server.gui
    inner = _bound_handler(ws, viser._messages.GuiUpdateMessage, gui, "_handle_gui_updates")
    handles = getattr(gui, "_gui_input_handle_from_uuid", None)
    if not isinstance(handles, dict):
        _internals_changed("GuiApi._gui_input_handle_from_uuid is not a dict")

    def convertible(state: Any, name: str, value: Any) -> bool:
        if not hasattr(state, name):
            return False
        if name != "value":
            return True
        current = state.value
        try:
            if isinstance(current, tuple):
                if len(current) > 0:
                    [type(current[0])(v) for v in value]
            else:
                type(current)(value)
        except (TypeError, ValueError, OverflowError):
            return False
        return True

    async def guarded(client_id: int, message: Any) -> None:
        handle = handles.get(message.uuid)
        updates = getattr(message, "updates", None)
        if handle is not None and isinstance(updates, dict):
            state = handle._impl
            bad = [k for k, v in updates.items() if not convertible(state, k, v)]
            if bad:
                logger.info("dropped a GUI update of client %s with bad %s", client_id, bad)
                return
        result = inner(client_id, message)
        if asyncio.iscoroutine(result):
            await result

    ws._incoming_handlers[viser._messages.GuiUpdateMessage] = [guarded]


def limit_uploads(server: viser.ViserServer, max_bytes: int, on_refused: UploadRefused) -> None:
    """Refuse every upload to ``server`` of more than ``max_bytes`` (see the module
    docstring, item 3). ``on_refused`` runs on viser's event loop: it must not block.

    A refused browser upload gets an acknowledgement of every byte, so that its button
    works again, and its progress notification is removed (``on_refused`` says why).

    Raises:
        ViserInternalsChanged: viser's upload handling moved (the server is not stopped:
            the caller decides; without the cap an upload is unbounded).
    """
    ws = _websock_server(server)
    gui = server.gui
    states = getattr(gui, "_current_file_upload_states", None)
    if not isinstance(states, dict):
        _internals_changed("GuiApi._current_file_upload_states is not a dict")
    start_inner = _bound_handler(
        ws, viser._messages.FileTransferStartUpload, gui, "_handle_file_transfer_start"
    )
    part_inner = _bound_handler(
        ws, viser._messages.FileTransferPart, gui, "_handle_file_transfer_part"
    )
    max_parts = -(-max_bytes // UPLOAD_PART_BYTES) + 1

    def client_of(client_id: int) -> viser.ClientHandle | None:
        return server.get_clients().get(client_id)

    seen: dict[str, tuple[int, float]] = {}
    """transfer -> (its client, when its last message came): a transfer whose tab went
    away, or that stalled, is dropped, or two cut-off uploads would hold the in-flight
    slots (and refuse every later upload) for the app's lifetime."""

    def drop_stale() -> None:
        now = time.monotonic()
        clients = server.get_clients()
        for tid in list(states):
            client_id, last = seen.get(tid, (-1, now))
            if client_id not in clients or now - last > UPLOAD_STALL_S:
                states.pop(tid, None)
                seen.pop(tid, None)
                logger.info("dropped a stalled upload (transfer %s of client %s)", tid, client_id)
        for tid in list(seen):
            if tid not in states:
                seen.pop(tid, None)

    def start(client_id: int, message: Any) -> None:
        drop_stale()
        size, parts = message.size_bytes, message.part_count
        why = None
        if size > max_bytes:
            why = f"the file is {size:,} bytes; at most {max_bytes:,} bytes can be uploaded"
        elif size < 0 or parts < 0 or parts > max(max_parts, 1) or (size > 0) != (parts > 0):
            why = f"the transfer declares {parts} parts for {size:,} bytes"
        elif len(states) >= MAX_UPLOADS_IN_FLIGHT:
            why = "other uploads are still in progress; try again once they are done"
        if why is None:
            start_inner(client_id, message)
            seen[message.transfer_uuid] = (client_id, time.monotonic())
            return
        logger.warning(
            "Refused upload of %r from client %s: %s", message.filename[:100], client_id, why
        )
        client = client_of(client_id)
        _release_refused(client, message)
        on_refused(client, message.filename, why)

    def part(client_id: int, message: Any) -> None:
        state = states.get(message.transfer_uuid)
        if state is not None:
            seen[message.transfer_uuid] = (client_id, time.monotonic())
            declared = min(int(state["total_bytes"]), max_bytes)
            if int(state["transferred_bytes"]) + len(message.content) > declared:
                states.pop(message.transfer_uuid, None)
                why = f"its parts add up to more than the {declared:,} bytes it declared"
                logger.warning(
                    "Dropped upload of %r from client %s: %s",
                    str(state["filename"])[:100],
                    client_id,
                    why,
                )
                on_refused(client_of(client_id), str(state["filename"]), why)
                return
        part_inner(client_id, message)

    ws._incoming_handlers[viser._messages.FileTransferStartUpload] = [start]
    ws._incoming_handlers[viser._messages.FileTransferPart] = [part]


def _release_refused(
    client: viser.ClientHandle | None, message: viser._messages.FileTransferStartUpload
) -> None:
    """Tell the tab its refused transfer is over: its upload button is disabled until
    every byte is acknowledged, and its progress notification would stay."""
    conn = getattr(client, "_websock_connection", None)
    if conn is None or not hasattr(conn, "queue_message"):
        return
    conn.queue_message(
        viser._messages.FileTransferPartAck(
            source_component_uuid=message.source_component_uuid,
            transfer_uuid=message.transfer_uuid,
            transferred_bytes=message.size_bytes,
            total_bytes=message.size_bytes,
        )
    )
    conn.queue_message(
        viser._messages.RemoveNotificationMessage(UPLOAD_TOAST_PREFIX + message.transfer_uuid)
    )


# Refuse tunnels from the moment this module is imported (covers ViserServer(share=True)).
_install_tunnel_refuser(strict=False)
