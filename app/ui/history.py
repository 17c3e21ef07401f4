"""Undo and redo over the scene document.

Every accepted change of the document (an obstacle moved, a weight, C, the start ...)
is one step, with one exception: consecutive changes of the *same single value* (a
number, not a list: adding and deleting obstacles are steps of their own) are one step, so that a slider drag or the keystrokes of a typed number (0, 0.3, 0.35) undo at
once. A new change after an undo drops the redo steps, as in any editor. The history
holds whole documents (a scene document is a few kilobytes), so undoing restores
exactly what was in force, whichever control changed it.
"""

from __future__ import annotations

import copy
import re
from dataclasses import dataclass, field
from typing import Any

DEPTH = 200
"""Undo steps kept; older ones are dropped."""

Doc = dict[str, Any]


def changed_paths(a: object, b: object, path: str = "") -> set[str]:
    """The key paths (``obstacles[0].rect[2]``) of the leaves that differ between two
    YAML documents; a list that changed length, or a value that changed type, is one
    leaf."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: set[str] = set()
        for k in a.keys() | b.keys():
            sub = f"{path}.{k}" if path else str(k)
            if k not in a or k not in b:
                out.add(sub)
            else:
                out |= changed_paths(a[k], b[k], sub)
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        out = set()
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            out |= changed_paths(x, y, f"{path}[{i}]")
        return out
    return set() if a == b and type(a) is type(b) else {path}


def _at(doc: object, path: str) -> object:
    """The value at a key path of :func:`changed_paths` (None when absent)."""
    node = doc
    for name, index in re.findall(r"([^.\[\]]+)|\[(\d+)\]", path):
        try:
            node = node[int(index)] if index else node[name]  # type: ignore[index]
        except (KeyError, IndexError, TypeError):
            return None
    return node


def _scalar_change(before: Doc, after: Doc, path: str) -> bool:
    """A change of one value (a number, a flag), not of a list or a mapping's keys."""
    return not any(isinstance(_at(d, path), (list, dict)) for d in (before, after))


@dataclass
class _Step:
    before: Doc
    """The document as it was before this step."""
    changed: set[str]
    """What the step changed (for merging the next change of the same value)."""


@dataclass
class History:
    """The undo and redo stacks of one scene (cleared when another scene is loaded)."""

    depth: int = DEPTH
    _undo: list[_Step] = field(default_factory=list)
    _redo: list[Doc] = field(default_factory=list)
    _open: bool = False
    """The last undo step may still take in changes of its one value (no undo, redo
    or other change came since)."""

    def record(self, before: Doc, after: Doc) -> None:
        """An accepted change from ``before`` to ``after`` (both left as they are)."""
        changed = changed_paths(before, after)
        if not changed:
            return
        self._redo.clear()
        last = self._undo[-1] if self._undo else None
        if self._open and last is not None and len(changed) == 1 and last.changed == changed:
            return  # the same value again: the step keeps its first "before"
        self._undo.append(_Step(copy.deepcopy(before), changed))
        del self._undo[: max(0, len(self._undo) - self.depth)]
        # An obstacle added or deleted changes the list itself: a step of its own, so
        # that Add then Delete undoes the Delete first
        self._open = len(changed) == 1 and _scalar_change(before, after, next(iter(changed)))

    def undo_target(self) -> Doc | None:
        """The document an undo goes back to (a copy), or None when there is none."""
        return copy.deepcopy(self._undo[-1].before) if self._undo else None

    def undone(self, current: Doc) -> None:
        """:meth:`undo_target` is now in force; ``current`` was (it can be redone)."""
        self._undo.pop()
        self._redo.append(copy.deepcopy(current))
        self._open = False

    def redo_target(self) -> Doc | None:
        """The document undone last (a copy), or None."""
        return copy.deepcopy(self._redo[-1]) if self._redo else None

    def redone(self, current: Doc) -> None:
        """:meth:`redo_target` is now in force; ``current`` was (it can be undone)."""
        after = self._redo.pop()
        self._undo.append(_Step(copy.deepcopy(current), changed_paths(current, after)))
        self._open = False

    def clear(self) -> None:
        self._undo.clear()
        self._redo.clear()
        self._open = False

    @property
    def can_undo(self) -> bool:
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        return bool(self._redo)
