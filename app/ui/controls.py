"""The panel's shared wiring: how a control shows a value and how a change reaches the
document. Every room builds its own folder and wires it with these.

A callback never runs while the app itself sets a value (:meth:`Context.quiet`) and
reads the handle's value under the app's lock. viser 1.1.1 runs each change's callback
on a pool thread; callbacks of one control queued on the lock (held by a publish) wake
in any order, so a value read before taking the lock could apply an older value last
and leave the scene behind the control. The handle's value is the newest one the server
received: read under the lock, the last callback to run applies it.
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any, TypeVar, cast

if TYPE_CHECKING:
    import viser

    from app.ui.context import Context

T = TypeVar("T")

# Slider ranges: a convenience for dragging, not the schema. A typed value outside one
# that the schema accepts widens the slider (app.ui.entries says so).
GRID_RANGE = (10, 1000)
WEIGHT_RANGE = (0.1, 10.0)
EPSILON_RANGE = (1.0, 5.0)
SPEED_RANGE = (0.1, 4.0)

# Explicit folder order, so that rebuilding the Weights folder keeps its place.
ORDER_SCENE, ORDER_EDITOR, ORDER_WEIGHTS, ORDER_PLANNER, ORDER_ENDS = 0.0, 5.0, 10.0, 20.0, 30.0
ORDER_RESULT, ORDER_PLAYBACK, ORDER_EXPORT, ORDER_VIEW = 40.0, 50.0, 60.0, 70.0


def set_value(handle: viser.GuiInputHandle[T], value: T) -> None:
    """``handle.value = value``: runs the handle's on_update callbacks in this thread.

    mypy (2.4) reads viser 1.1.1's ``value`` property as read-only, because its setter
    is not defined right after its getter; this is the one assignment that says so.
    """
    handle.value = value  # type: ignore[misc]


def around(base: tuple[float, float], value: float) -> tuple[float, float]:
    """A slider range: ``base`` widened to hold ``value``."""
    return min(base[0], value), max(base[1], value)


def show_number(
    handle: viser.GuiSliderHandle[Any], value: float, base: tuple[float, float]
) -> None:
    """Put ``value`` into a slider, widening its range from ``base`` to hold it (or
    narrowing it back to ``base`` once it fits); runs the handle's callbacks."""
    lo, hi = around(base, float(value))
    handle.min, handle.max = lo, hi
    set_value(handle, value)


def widen(handle: viser.GuiSliderHandle[Any], value: float) -> None:
    """Widen a slider's range to hold ``value`` now (before its box loses focus and the
    browser clamps the value to the old range)."""
    if value < handle.min:
        handle.min = value
    if value > handle.max:
        handle.max = value


class Quiet:
    """A per-thread flag: handle values set inside :meth:`__call__` do not edit."""

    def __init__(self) -> None:
        self._local = threading.local()

    @contextlib.contextmanager
    def __call__(self) -> Iterator[None]:
        prev = getattr(self._local, "quiet", False)
        self._local.quiet = True
        try:
            yield
        finally:
            self._local.quiet = prev

    def on(self) -> bool:
        return bool(getattr(self._local, "quiet", False))


def on_value(
    ctx: Context,
    handle: viser.GuiInputHandle[Any],
    fn: Callable[[Any, viser.ClientHandle | None], object],
) -> None:
    """Call ``fn(value, client)`` under the lock when the user changes ``handle``."""

    @handle.on_update
    def _(event: viser.GuiEvent[Any]) -> None:
        if ctx.is_quiet():
            return
        with ctx.lock:
            fn(event.target.value, event.client)


def wire_number(
    ctx: Context,
    handle: viser.GuiInputHandle[Any],
    key: str | Callable[[], str | None],
    apply: Callable[[float], str | None],
    base: tuple[float, float] | None = None,
    restore: Callable[[], None] | None = None,
) -> None:
    """A number (a slider with its box, or a box): apply each value at once when it is
    valid, and review what was typed once the typing pauses (:mod:`app.ui.entries`).

    ``key`` names the value in messages (a callable: the key now, None: nothing to
    edit); ``apply`` returns why a value is refused, or None; ``base`` is a slider's
    range (a typed value beyond it widens the slider and is reviewed); ``restore``
    shows the value in force again after a refusal (default: every room re-syncs).
    """

    @handle.on_update
    def _(event: viser.GuiEvent[Any]) -> None:
        if ctx.is_quiet():
            return
        with ctx.lock:
            name = key() if callable(key) else key
            if name is None:
                return
            v = event.target.value
            try:
                value = float(v)
                why = apply(value) if math.isfinite(value) else None
                if why is None and not math.isfinite(value):
                    why = f"{name}: must be a finite number, got {v!r}"
            except (TypeError, ValueError):  # letters typed in a text box
                why = f"{name}: must be a number, got {str(v)!r}"
            if why is not None:
                ctx.entries.refused(name, v, why, event.client, restore or ctx.sync)
                return
            if base is None:
                ctx.entries.accepted(name, value, event.client, lambda _: None)
                return
            # Only a slider has a range to widen and review.
            slider = cast("viser.GuiSliderHandle[Any]", handle)
            widen(slider, value)
            lo_hi, client, box = base, event.client, name

            def review(clamped: tuple[Any, str] | None) -> None:
                burst = ctx.entries.last_burst.get(box, [])
                review_number(ctx, slider, lo_hi, clamped, client, burst)

            ctx.entries.accepted(name, value, client, review)


def wire_weight(
    ctx: Context,
    handle: viser.GuiInputHandle[Any],
    obstacle: Callable[[], int | None],
    base: tuple[float, float] | None = None,
    then: Callable[[], None] | None = None,
) -> None:
    """An obstacle's weight ω (the Weights folder's slider, the Editor's box): one
    wiring for one value. ``obstacle`` says whose weight (None: nobody's); ``then``
    runs after a value is in force (the Editor's box: every room shows it, the slider
    too). Not the slider's own: while a slider is dragged its handle holds values whose
    callbacks are still queued, and a re-sync would put an older one back.
    """

    def key() -> str | None:
        r = obstacle()
        return None if r is None else f"obstacles[{r}].weight"

    def apply(v: float) -> str | None:
        r = obstacle()
        assert r is not None

        def mutate(d: dict[str, Any]) -> None:
            d["obstacles"][r]["weight"] = v

        why = ctx.try_edit(mutate)
        if why is None and then is not None:
            then()
        return why

    wire_number(ctx, handle, key, apply, base)


def review_number(
    ctx: Context,
    handle: viser.GuiSliderHandle[Any],
    base: tuple[float, float],
    clamped: tuple[Any, str] | None,
    client: viser.ClientHandle | None,
    burst: Sequence[Any] = (),
) -> None:
    """After the typing paused: say what is unusual about the value in force.
    ``burst``: the values the box sent in this typing burst, oldest first."""
    label = handle.label
    v = float(handle.value)
    lo, hi = base
    before = [float(b) for b in burst[:-1]]
    typing = (
        bool(before)
        and all(  # 1, 12: keystrokes; 7.3, 8.1, 9: a drag
            _may_continue(a, b) for a, b in zip(before, before[1:], strict=False)
        )
    )
    if v in (lo, hi) and typing and not _may_continue(before[-1], v) and clamped is None:
        # 2 then 10 (the end): the browser clamped what was typed after the 2 when
        # the box lost focus, and the typed value never reached the server
        span = hi - lo
        wide = (lo, hi + 9 * span) if v == hi else (lo - 9 * span, hi)
        with ctx.quiet():
            show_number(handle, handle.value, wide)
        ctx.notify(
            client,
            "At the slider's end",
            f"{label} = {v:g}, the slider's end, is in force; if you typed more than "
            f"{v:g} and left the box at once, the box clamped it before it was sent: "
            f"type it again (the slider now spans {wide[0]:g} to {wide[1]:g})",
            "yellow",
        )
        return
    with ctx.quiet():
        show_number(handle, handle.value, base)  # drop transient widening
    if not lo <= v <= hi:
        ctx.notify(
            client,
            "Beyond the slider",
            f"{label} = {v:g} is in force; it is outside the slider's range "
            f"{lo:g} to {hi:g}, so the slider now spans {min(lo, v):g} to {max(hi, v):g}",
            "blue",
        )
    elif clamped is not None and v in (lo, hi) and not _may_continue(clamped[0], v):
        typed, why = clamped
        ctx.notify(
            client,
            "Value clamped",
            f"{label}: {typed!r} was refused ({why}); leaving the box set the slider's "
            f"end, {v:g}, which is in force",
            "yellow",
        )


def _may_continue(typed: Any, value: float) -> bool:
    """Whether ``value`` may simply be what the user went on typing after ``typed`` (0,
    then 0.1), rather than the browser clamping ``typed`` to the slider's end when the
    box lost focus: the two send the same values, so only a value that cannot continue
    the typing is reported as a clamp."""
    try:
        return f"{float(value):g}".startswith(f"{float(typed):g}")
    except (TypeError, ValueError):
        return False


def set_key(d: dict[str, Any], section: str, key: str, value: Any) -> None:
    """``d[section][key] = value``, making the section when the document has none."""
    sub = d.get(section)
    if not isinstance(sub, dict):
        sub = d[section] = {}
    sub[key] = value
