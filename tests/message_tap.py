"""Count what the viser server sends: every message a server or a tab's handle queues,
by type, with its size on the wire (the benchmark of the browser and the tests of what
a replan publishes read it)."""

from __future__ import annotations

import threading
from collections import Counter
from dataclasses import dataclass, field
from typing import Any


def wire_bytes(message: Any) -> int:
    """The size of one message as viser 1.1.1 sends it: msgpack of its fields plus its
    binary buffers (before zstd, which only the msgpack part gets)."""
    import msgspec

    buffers: list[memoryview] = []
    inner = msgspec.msgpack.encode(message.as_serializable_dict(buffers))
    return len(inner) + sum(b.nbytes for b in buffers)


@dataclass
class MessageTap:
    """Wraps ``queue_message`` of a server (and of tabs added with :meth:`watch_client`):
    every message queued while :attr:`on` is set is kept, in order."""

    messages: list[Any] = field(default_factory=list)
    on: bool = True
    _lock: threading.Lock = field(default_factory=threading.Lock)

    @classmethod
    def of(cls, server: Any) -> MessageTap:
        tap = cls()
        tap._wrap(server._websock_server)
        return tap

    def watch_client(self, client: Any) -> None:
        """Also count what is sent to one tab only (its labels, its notifications)."""
        self._wrap(client._websock_connection)

    def _wrap(self, handler: Any) -> None:
        inner = handler.queue_message

        def queue_message(message: Any) -> None:
            if self.on:
                with self._lock:
                    self.messages.append(message)
            inner(message)

        handler.queue_message = queue_message

    def clear(self) -> None:
        with self._lock:
            self.messages.clear()

    def types(self) -> Counter[str]:
        """Message class name -> how many."""
        with self._lock:
            return Counter(type(m).__name__ for m in self.messages)

    def total_bytes(self) -> int:
        with self._lock:
            kept = list(self.messages)
        return sum(wire_bytes(m) for m in kept)

    def names(self) -> list[str]:
        """The scene node or GUI element each message is about (its ``name`` or ``uuid``),
        in order ("" when it has neither)."""
        with self._lock:
            kept = list(self.messages)
        return [str(getattr(m, "name", getattr(m, "uuid", ""))) for m in kept]

    def summary(self) -> str:
        """ "N messages, B bytes: Type xk, ..." (most frequent first)."""
        t = self.types()
        parts = ", ".join(f"{k} x{v}" for k, v in t.most_common())
        return f"{sum(t.values())} messages, {self.total_bytes()} bytes: {parts}"
