"""The scene document in force: the YAML mapping every control edits, the scene parsed
from it, and its undo history.

A change edits a copy of the document and validates it with
:func:`app.scene.parse_scene`; a :class:`~app.errors.SceneError` refuses it and nothing
changes. No viser here: the app turns a refusal into a notification.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.errors import NarrowspaceError, SceneError
from app.scene import Scene, parse_scene
from app.ui.history import History

if TYPE_CHECKING:
    from app.planning.planner import Planner


def moves_geometry(before: Scene, after: Scene) -> bool:
    """Whether an edit changes what Planner.check looks at: the obstacles' shapes, the
    plane, the grid, the start or the goal (not weights, names or the cost)."""
    return (
        [o.shape for o in before.obstacles] != [o.shape for o in after.obstacles]
        or (before.origin_m, before.size_m, before.plane_y_m, before.shape)
        != (after.origin_m, after.size_m, after.plane_y_m, after.shape)
        or (before.start, before.goal) != (after.start, after.goal)
    )


def obstacles_changed(before: Scene, after: Scene) -> bool:
    """Whether an edit changed what lists or draws the obstacles: their names or shapes
    (or how many there are), not their weights."""
    return [(o.name, o.shape) for o in before.obstacles] != [
        (o.name, o.shape) for o in after.obstacles
    ]


class Document:
    """The document in force, its scene, and the history of accepted changes."""

    def __init__(self, doc: dict[str, Any], scene: Scene, planner: Planner) -> None:
        self.doc = doc
        self.scene = scene
        self.planner = planner
        self.history = History()

    def load(self, doc: dict[str, Any], scene: Scene) -> None:
        """Another scene: its document, no history."""
        self.doc, self.scene = doc, scene
        self.history.clear()

    def apply(
        self,
        mutate: Callable[[dict[str, Any]], None],
        mesh_roots: Sequence[Path],
        *,
        replay: bool = False,
    ) -> tuple[Scene | None, str | None]:
        """Apply ``mutate`` to a copy of the document: (the scene that was in force,
        None) when accepted, (None, the SceneError's one-line message) when refused,
        (None, None) when the document stays as it is.

        Valid: the document parses, with its mesh files confined to ``mesh_roots``, and,
        when it moves obstacles, the start or the goal, it passes the planner's checks
        that need the arm's slab (start and goal on free cells, every mesh meets the
        slab): an edit cannot break a scene that plans. (A scene that fails them already,
        as loaded, is not held to them: the plan says what is wrong, and the user may fix
        it one edit at a time.) Accepted edits go into the history; ``replay``: a
        document from that history (undo, redo), parsed but neither checked again nor
        recorded.
        """
        doc = copy.deepcopy(self.doc)
        mutate(doc)
        if doc == self.doc:
            return None, None  # e.g. a queued callback re-applying the newest value
        before = self.scene
        try:
            scene = parse_scene(doc, source=before.source, mesh_roots=tuple(mesh_roots))
            if not replay and moves_geometry(before, scene) and self._passes_checks(before):
                self.planner.check(scene)
        except SceneError as e:
            return None, str(e)
        if not replay:
            self.history.record(self.doc, doc)
        self.doc, self.scene = doc, scene
        return before, None

    def _passes_checks(self, scene: Scene) -> bool:
        """Whether a scene passes :meth:`Planner.check` (its geometry is cached)."""
        try:
            self.planner.check(scene)
        except NarrowspaceError:  # SceneError, or no robot model to take the slab from
            return False
        return True
