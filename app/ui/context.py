"""What a room of the panel sees of the app: the :class:`Context`, and the :class:`Room`
hooks the app calls.

A room (the Editor, the Weights, Playback, ...) builds, wires and re-syncs its own
folder. It sees the app only through a :class:`Context`: the lock, the document in force
and how to edit it, the planner and its latest outcome, the 3-D view, notifications and
a few shared states (the selected obstacle, the View folder's options, the typing
reviews). It never sees another room: what one room does that others show (a selection,
an accepted edit, a View option, a new plan) reaches them through the app, which calls
the hooks of :class:`Room` on every room in the panel's order.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager
from typing import TYPE_CHECKING, Any, Literal, Protocol

if TYPE_CHECKING:
    import numpy as np
    import viser

    from app.planning.planner import Plan, Planner
    from app.scene import Scene
    from app.scene.shapes import Footprint
    from app.ui.entries import Entries
    from app.ui.history import History
    from app.ui.scene_view import SceneView
    from app.ui.state import Outcome

Colour = Literal["red", "blue", "yellow"]
Field = tuple["np.ndarray", "np.ndarray", "np.ndarray | None"]
"""What the heat map draws: G (nx, nz), obstacle masks (q, nx, nz), arm feasibility
(nx, nz) bool or None."""


class Context(Protocol):
    """All a room sees of the app (:class:`app.ui.app.NarrowspaceApp` is one)."""

    @property
    def lock(self) -> AbstractContextManager[Any]:
        """Guards the document, the outcome and every room's state (re-entrant)."""

    @property
    def server(self) -> viser.ViserServer: ...

    @property
    def scene(self) -> Scene:
        """The scene in force (parsed from :attr:`doc`)."""

    @property
    def doc(self) -> dict[str, Any]:
        """The scene document in force: read it (copy before keeping); change it
        only through :meth:`edit` or :meth:`try_edit`."""

    @property
    def scene_name(self) -> str: ...

    @property
    def scene_names(self) -> list[str]:
        """The scenes the Scene dropdown offers."""

    @property
    def planner(self) -> Planner: ...

    @property
    def outcome(self) -> Outcome | None:
        """The last published outcome (plan or failure), None before the first."""

    @property
    def field(self) -> Field | None:
        """What the heat map shows for :attr:`outcome`, None when nothing."""

    @property
    def view(self) -> SceneView | None:
        """The 3-D content of the scene (None before ``start``)."""

    @property
    def robot_ok(self) -> bool:
        """The robot model is loaded (else only the cup's path is planned)."""

    @property
    def robot_note(self) -> str | None:
        """Why the robot is not loaded, or None."""

    @property
    def robot_bounds_m(self) -> np.ndarray | None:
        """(2, 3) bounds of the robot's drawing, or None."""

    @property
    def compiling(self) -> bool:
        """The planner's kernels are being compiled (a first run)."""

    @property
    def history(self) -> History:
        """The undo / redo steps of the scene document."""

    @property
    def entries(self) -> Entries:
        """The reviews of typed values once the typing pauses."""

    @property
    def selected(self) -> int | None:
        """The obstacle being edited, or None."""

    def notify(
        self,
        client: viser.ClientHandle | None,
        title: str,
        body: str,
        colour: Colour = "red",
        seconds: float | None = 8.0,
    ) -> list[viser.NotificationHandle]:
        """A notification to one tab (None: every tab)."""

    def edit(
        self, mutate: Callable[[dict[str, Any]], None], client: viser.ClientHandle | None = None
    ) -> bool:
        """Apply ``mutate`` to a copy of the document and plan it; refused: notify,
        re-sync every room, False."""

    def try_edit(
        self, mutate: Callable[[dict[str, Any]], None], *, replay: bool = False
    ) -> str | None:
        """As :meth:`edit`, but a refusal is returned (the one-line reason), not told."""

    def quiet(self) -> AbstractContextManager[None]:
        """Set handle values inside it without their callbacks editing the document."""

    def is_quiet(self) -> bool:
        """Inside :meth:`quiet` (on this thread): a callback does nothing."""

    def sync(self) -> None:
        """Every room shows the document in force again (a refused change snaps back)."""

    def select(self, r: int | None, client: viser.ClientHandle | None = None) -> None:
        """Edit obstacle r (None: nothing); the rooms that show it follow."""

    def showing(self, option: str) -> bool:
        """Whether a View option is on ("heat", "pinned", "closest", ...)."""

    def option_changed(self, option: str) -> None:
        """A View option was toggled: every room redraws what it shows of it."""

    def footprints(self, scene: Scene) -> tuple[Footprint, ...]:
        """Each obstacle's section over the arm's slab (none without a robot model)."""

    def switch_scene(self, name: str, client: viser.ClientHandle | None = None) -> bool:
        """Load another scene of :attr:`scene_names`."""


class Room:
    """A room of the panel. The app calls these hooks on every room, in panel order;
    each does nothing unless the room overrides it. Every hook but :meth:`build` and
    :meth:`stop` runs under the context's lock."""

    def build(self, gui: viser.GuiApi) -> None:
        """Create and wire the room's folder (once, inside ``server.atomic()``)."""

    def sync(self) -> None:
        """Put the document in force into the room's controls (inside ``ctx.quiet()``)."""

    def after_edit(self, before: Scene) -> None:
        """An edit was accepted (``before`` was in force); when it changed the obstacles
        :meth:`sync` follows."""

    def selection_changed(self) -> None:
        """``ctx.selected`` changed (or was confirmed)."""

    def reset(self) -> None:
        """Another scene is loaded; :meth:`sync` follows."""

    def show_panel(self, outcome: Outcome, refines: Plan | None) -> None:
        """The panel text a published outcome changes that is read first (the Result
        table), GUI only: sent before :meth:`show` in a websocket message of its own,
        which the page applies at once instead of with the next 3-D frame."""

    def show(self, outcome: Outcome, refines: Plan | None) -> None:
        """Draw a published outcome (inside ``server.atomic()``, after every room's
        :meth:`show_panel`); ``refines``: the plan of the same request this one
        completes (the same path), None for a new one."""

    def show_failure(self, error: str) -> None:
        """Planning crashed (a bug, not the user's input): the previous plan stays on
        screen (inside ``server.atomic()``)."""

    def option_changed(self, option: str) -> None:
        """A View option was toggled (inside ``server.atomic()``)."""

    def stop(self) -> None:
        """The app is stopping."""
