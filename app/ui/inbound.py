"""What a tab may send that viser 1.1.1 would take without a limit: uploads and GUI
updates. The app calls both right after :func:`app.ui.security.harden`.

1. **Upload cap** (:func:`limit_uploads`). viser 1.1.1 buffers a file upload in memory,
   part by part, for as many bytes as the client says it will send: there is no total
   cap, only one websocket message's (50 MiB). The server-side handlers of
   ``FileTransferStartUpload`` and ``FileTransferPart`` are wrapped: a transfer that
   declares more than the cap (or absurdly many parts, or arrives while others are
   still in flight) is refused at its first message, before a byte is buffered, and one
   whose parts add up to more than it declared is dropped at the part that crosses the
   line. A transfer whose tab went away, or that stalled, no longer holds a slot.
2. **GUI updates** (:func:`guard_gui_updates`): an update a control cannot take (a
   property it does not have, a value of another type) is dropped, not left to fail
   in viser's handler.

If a viser upgrade moves the internals these rely on, they raise
:class:`app.ui.security.ViserInternalsChanged` instead of running unprotected.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from typing import Any

import viser
import viser._messages
from viser import infra

from app.ui.security import _internals_changed, _websock_server

__all__ = ["MAX_UPLOADS_IN_FLIGHT", "guard_gui_updates", "limit_uploads"]

logger = logging.getLogger(__name__)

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
    docstring, item 1). ``on_refused`` runs on viser's event loop: it must not block.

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
