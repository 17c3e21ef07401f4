"""Checks of one scene-document value: each returns the value as the model holds it or
raises a :class:`~app.errors.SceneError` naming the key path and what would be valid.

The scene's fields name their check (see :func:`app.scene.fields.key`), the shapes use
the same ones for their own keys, so every message reads alike.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from app.errors import SceneError

Check = Callable[[object, str], Any]
"""(document value, key path) -> the model's value; raises SceneError."""


def type_name(v: object) -> str:
    """How a message names the YAML type of ``v`` ("a list", "text", "null", ...)."""
    if v is None:
        return "null"
    return {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "text",
        list: "a list",
        dict: "a mapping",
    }.get(type(v), type(v).__name__)


def show(v: object) -> str:
    """``v`` as a message quotes it: at most 40 characters."""
    s = repr(v) if isinstance(v, str) else str(v)
    return s if len(s) <= 40 else s[:37] + "..."


def check_keys(m: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    """Every key of ``m`` is one of ``allowed`` (else: the closest one, or the list)."""
    for k in m:
        if k not in allowed:
            # a key can be any YAML scalar, even text with a newline: keep the message one line
            name = k if isinstance(k, str) and k.isidentifier() else repr(k)
            key = f"{where}.{name}" if where else name
            close = difflib.get_close_matches(str(k), allowed, n=1, cutoff=0.6)
            hint = (
                f"; did you mean {close[0]!r}?" if close else f"; valid keys: {', '.join(allowed)}"
            )
            raise SceneError(key, f"unknown key{hint}")


def mapping(v: object, where: str) -> Mapping[str, Any]:
    if not isinstance(v, dict):
        raise SceneError(where, f"must be a mapping, got {type_name(v)}")
    return v


def number(v: object, where: str, *, positive: bool = False, minimum: float | None = None) -> float:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if positive and (not ok or v <= 0):  # type: ignore[operator]
        raise SceneError(where, f"must be a finite number > 0, got {show(v)}")
    if minimum is not None and (not ok or v < minimum):  # type: ignore[operator]
        raise SceneError(where, f"must be a finite number >= {minimum:g}, got {show(v)}")
    if not ok:
        raise SceneError(where, f"must be a finite number, got {show(v)}")
    return float(v)  # type: ignore[arg-type]


def positive(v: object, where: str) -> float:
    return number(v, where, positive=True)


def at_least(minimum: float) -> Check:
    """The check of a finite number >= ``minimum``."""
    return lambda v, where: number(v, where, minimum=minimum)


def one_of(choices: Sequence[object], words: str | None = None) -> Check:
    """The check of a value among ``choices`` (``words``: how the message lists them)."""
    listed = words or f"one of {', '.join(str(c) for c in choices)}"

    def check(v: object, where: str) -> object:
        # True == 1 in Python: a boolean is never one of the numbers
        if isinstance(v, bool) or v not in choices:
            raise SceneError(where, f"must be {listed}, got {show(v)}")
        return v

    return check


def auto_or_positive(v: object, where: str) -> float | None:
    """``auto`` (None) or a finite number > 0."""
    if v == "auto":
        return None
    if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0:
        return float(v)
    raise SceneError(where, f"must be 'auto' or a finite number > 0, got {show(v)}")


def pair(v: object, where: str, what: str = "[x, z]") -> tuple[float, float]:
    if not isinstance(v, list) or len(v) != 2:
        raise SceneError(where, f"must be a list of 2 numbers {what}, got {show(v)}")
    return (number(v[0], f"{where}[0]"), number(v[1], f"{where}[1]"))


def triple(v: object, where: str) -> tuple[float, float, float]:
    if not isinstance(v, list) or len(v) != 3:
        raise SceneError(where, f"must be a list of 3 numbers, got {show(v)}")
    return (number(v[0], f"{where}[0]"), number(v[1], f"{where}[1]"), number(v[2], f"{where}[2]"))


def integer(v: object, where: str, lo: int) -> int:
    if not isinstance(v, int) or isinstance(v, bool):
        raise SceneError(where, f"must be an integer >= {lo}, got {show(v)}")
    if v < lo:
        raise SceneError(where, f"must be an integer >= {lo}, got {v}")
    return v


def boolean(v: object, where: str) -> bool:
    if not isinstance(v, bool):
        raise SceneError(where, f"must be true or false, got {show(v)}")
    return v


def text(v: object, where: str) -> str:
    """Non-empty text."""
    if not isinstance(v, str) or not v.strip():
        raise SceneError(where, f"must be non-empty text, got {show(v)}")
    return v
