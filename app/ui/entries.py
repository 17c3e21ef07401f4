"""Typed values in the panel's number boxes: nothing is refused, clamped or kept quietly.

A number box sends every keystroke (typing 0.5 sends 0 first, typing 25 sends 2), so a
value the schema refuses is not refused at once: that would snap the box back in the
middle of the typing. Instead each box has a *review* that runs once the typing has
paused for ``pause_s``. It looks at what the box holds by then and says so:

- the newest value was refused: a notification with the schema's one-line reason, and
  the box shows the value in force again;
- the value is in force but outside the slider's range (the range is a convenience,
  not the schema): the slider was widened at once, so that leaving the box does not clamp
  it back, and a notification says so;
- the browser clamped a refused value to the slider's end when the box lost focus: a
  notification says which value was refused and which one is now in force (unless the
  end could be the user's own typing going on, 0 then 0.1: the browser sends the same);
- the browser clamped a value the server never saw: typed quickly and left at once
  (25, Tab), the box's clamp to the slider's end replaces the typed value inside viser's
  50 ms send window, so the server gets 2, then 10. A burst that ends on the slider's
  end with a value the end cannot continue (10 does not continue 2) is reported, and
  the slider widened so that typing the value again is not clamped;
- anything else the caller finds unusual (a C below the one that keeps G >= 1).

A text box (an obstacle's Name) is applied only then, as a whole (:meth:`Entries.later`).

The reviews run on timer threads and take the app's lock; :meth:`Entries.flush` runs the
pending ones at once (tests, and a scene switch, which must not review a gone control).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import viser

    from app.ui.app import NarrowspaceApp

TYPING_PAUSE_S = 1.0
"""How long a box must be left alone before its value is reviewed, seconds."""


@dataclass
class _Box:
    """The review state of one number box."""

    refused: tuple[Any, str] | None = None
    """The newest typed value and why it was refused, or None when it is in force."""
    clamped_from: tuple[Any, str] | None = None
    """A refused (value, reason) that a value in force replaced (perhaps the browser's
    clamp to the slider's end)."""
    generation: int = 0
    """Bumped by every input: a timer of an older generation does nothing."""
    client: Any | None = None
    """The tab that typed (its notifications go there)."""
    burst: list[Any] = field(default_factory=list)
    """Values accepted since the last review (one typing burst), oldest first."""
    timer: threading.Timer | None = field(default=None, repr=False)


class Entries:
    """The reviews of every number box, by key (e.g. ``"obstacles[0].weight"``)."""

    def __init__(self, app: NarrowspaceApp, pause_s: float = TYPING_PAUSE_S) -> None:
        self.app = app
        self.pause_s = pause_s
        self._boxes: dict[str, _Box] = {}
        self._reviews: dict[str, Callable[[_Box], None]] = {}
        self.last_burst: dict[str, list[Any]] = {}
        """Per box, the values of the typing burst a review is running for (a review
        reads it: 2 then 10 is a 25 the browser clamped, not a 10 that was typed)."""

    def _box(self, key: str) -> _Box:
        return self._boxes.setdefault(key, _Box())

    def refused(
        self,
        key: str,
        value: Any,
        why: str,
        client: viser.ClientHandle | None,
        restore: Callable[[], None],
    ) -> None:
        """The box's newest value was refused (``why``, naming the key): after the pause,
        notify and ``restore`` the box to the value in force."""
        box = self._box(key)
        box.refused = (value, why)
        box.clamped_from = None

        def review(b: _Box) -> None:
            if b.refused is None:
                return
            typed, reason = b.refused
            b.refused = None
            # Restore first: every tab gets the value in force before the sender reads
            # why (the browser that typed has shown its text to the other tabs too).
            restore()
            self.app.notify(b.client, "Change refused", reason)

        self._schedule(key, client, review)

    def accepted(
        self,
        key: str,
        value: Any,
        client: viser.ClientHandle | None,
        review: Callable[[tuple[Any, str] | None], None],
    ) -> None:
        """The box's value is in force: after the pause, ``review(clamped_from)`` says
        what is unusual about it. ``clamped_from`` is the refused (value, reason) that
        this one replaced, if any (the caller decides whether it was the browser's
        clamp)."""
        box = self._box(key)
        replaced = box.refused if box.refused is not None else box.clamped_from
        box.refused = None
        box.clamped_from = replaced
        box.burst.append(value)

        def run(b: _Box) -> None:
            clamped, b.clamped_from = b.clamped_from, None
            self.last_burst[key], b.burst = b.burst, []
            review(clamped)

        self._schedule(key, client, run)

    def later(self, key: str, client: viser.ClientHandle | None, apply: Callable[[], None]) -> None:
        """Run ``apply`` once the typing in this box pauses (a text box: viser sends every
        keystroke, and a half-typed name must never be in force or plan)."""
        self._schedule(key, client, lambda _b: apply())

    def pending(self, key: str) -> bool:
        """A review of this box is waiting for the typing to pause."""
        box = self._boxes.get(key)
        return box is not None and box.timer is not None

    def _schedule(
        self, key: str, client: viser.ClientHandle | None, review: Callable[[_Box], None]
    ) -> None:
        box = self._box(key)
        box.generation += 1
        box.client = client
        if box.timer is not None:
            box.timer.cancel()
        self._reviews[key] = review
        gen = box.generation
        timer = threading.Timer(self.pause_s, self._fire, args=(key, gen))
        timer.daemon = True
        box.timer = timer
        timer.start()

    def _fire(self, key: str, generation: int) -> None:
        with self.app._lock:
            box = self._boxes.get(key)
            if box is None or box.generation != generation:
                return  # a newer input re-scheduled the review
            box.timer = None
            review = self._reviews.pop(key, None)
            if review is not None:
                review(box)

    def flush(self) -> None:
        """Run every pending review now."""
        with self.app._lock:
            for key, box in list(self._boxes.items()):
                if box.timer is not None:
                    box.timer.cancel()
                    box.timer = None
                    review = self._reviews.pop(key, None)
                    if review is not None:
                        review(box)

    def stop(self) -> None:
        """Cancel every pending review (the app is stopping)."""
        with self.app._lock:
            for box in self._boxes.values():
                if box.timer is not None:
                    box.timer.cancel()
                    box.timer = None
            self._reviews.clear()
