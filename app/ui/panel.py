"""The :class:`~app.ui.context.Context` the rooms see, over any set of rooms.

:class:`Panel` holds the shared state (the document, the lock, the latest outcome, the
3-D view), the edit path and publishing, and calls the :class:`~app.ui.context.Room`
hooks on its rooms, in their order. It does not know which rooms there are:
:class:`app.ui.app.NarrowspaceApp` composes them and answers what only one room knows
(the selection, the View options, where meshes may lie).
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from app.errors import NarrowspaceError
from app.planning.planner import Planner, build_cost_field
from app.ui.context import Colour, Field, Room
from app.ui.controls import Quiet
from app.ui.document import Document, obstacles_changed
from app.ui.entries import Entries
from app.ui.state import Outcome, PlanWorker

if TYPE_CHECKING:
    from app.planning.planner import Plan
    from app.scene import Scene
    from app.scene.shapes import Footprint
    from app.ui.history import History
    from app.ui.scene_view import SceneView

logger = logging.getLogger(__name__)

SEND_WAIT_S = 0.03
"""How long a publish waits for the tabs' websockets to take the Result panel before it
queues the 3-D drawing (a tab that does not keep up gets both in one message)."""
TOAST_DEDUPE_S = 8.0
"""A notification that stays until closed counts as shown for this long: the same
message again within it adds no second toast."""


def field_of(planner: Planner, robot_ok: bool, out: Outcome) -> Field | None:
    """(G, masks, feasible) to draw for an outcome.

    A failed plan has no Plan, but the user still needs the cost field and the arm's
    feasibility to pick a better start or goal: rebuild them (both are cached by the
    planner, so this is a few milliseconds).
    """
    if out.plan is not None:
        p = out.plan
        return p.cost_field, p.geometry.masks, p.feasible
    try:
        scene = out.scene
        geom = planner.geometry(scene)
        start, goal = scene.start.cell_in(geom.grid), scene.goal.cell_in(geom.grid)
        G = build_cost_field(scene, geom, start, goal).G
        feasible = None
        if scene.search.arm_constraints and robot_ok:
            feasible = np.asarray(planner.feasibility(scene).feasible, dtype=bool)
        return G, geom.masks, feasible
    except Exception:  # the failure itself is already reported
        logger.debug("no field preview for a failed plan", exc_info=True)
        return None


class Panel:
    """The rooms' context: shared state, the edit path, publishing, the hooks' calls."""

    rooms: tuple[Room, ...] = ()
    """Every room, in the panel's order (set by the composition root)."""

    def __init__(self, document: Document, planner: Planner) -> None:
        self.document = document
        self.planner = planner
        self._lock = threading.RLock()
        """Guards the document, the outcome and every room's state. Callbacks run on
        viser's thread pool, the worker publishes and playback ticks on their own threads."""
        self._quiet = Quiet()
        self.scene_name = ""
        self.scene_paths: dict[str, str] = {}
        self.robot_ok = False
        self.robot_note: str | None = None
        self.compiling = False
        """The planner's kernels are being compiled (a first run): no plan, no rest pose
        yet; the page says so."""
        self.outcome: Outcome | None = None
        self._field: Field | None = None
        self.notifications: list[tuple[str, str]] = []
        """Every (title, body) notification shown, newest last (tests read this)."""
        self._toasts_lock = threading.Lock()
        self._open_toasts: dict[tuple[int, str, str], tuple[Any, float]] = {}
        """(client, title, body) -> (its toast, when it closes): one toast per message."""
        self._failure_toasts: list[Any] = []
        """The newest "No path" toasts, withdrawn when a plan arrives."""
        self._min_request_id = 0
        """Outcomes of older requests are of a scene switched away from."""
        self.first_published = threading.Event()
        """Set once the first outcome (a plan or why there is none) is on the page."""
        self._server: viser.ViserServer | None = None
        self.view: SceneView | None = None
        self.worker = PlanWorker(self._plan, self._publish, refine=self._refine)
        self.entries = Entries(self._lock, self.notify)
        """Reviews of typed values once the typing pauses (refused, clamped, unusual)."""

    # ----------------------------------------------- answered by the composition root

    @property
    def selected(self) -> int | None:
        return None

    def select(self, r: int | None, client: viser.ClientHandle | None = None) -> None:
        """The selection is obstacle r: the root sets it, then every room follows."""
        with self._lock:
            for room in self.rooms:
                room.selection_changed()

    def showing(self, option: str) -> bool:
        return False

    def mesh_roots(self) -> Sequence[Path]:
        """Where the mesh files of an edited scene may lie."""
        return ()

    def _plan(self, scene: Scene) -> Plan:
        if self.compiling:
            from app.tools.kernels import before_plan

            # a small grid plans with the kernels' Python source while they compile in
            # the background; a large one waits for them
            before_plan(scene.shape[0] * scene.shape[1])
            with self.lock:
                self.compiling = False
        if not self.robot_ok:
            scene = replace(scene, search=replace(scene.search, arm_constraints=False))
            return self.planner.plan(scene, with_trajectory=False, reuse=True)
        if scene.task:
            from app.planning.job import plan_job
            from app.planning.job_steps import is_job
            from app.planning.task import plan_task, whole_plan

            # every step certified as it is planned: a step's failure names the step; a
            # job (either arm, rail moves, states, seams) is every motion of both arms
            plan = plan_job if is_job(scene) else plan_task
            return whole_plan(plan(self.planner, scene))
        # reuse: a start-only change follows the cached cost-to-go; the worker then
        # publishes at once and fills in the A* metrics (Planner.complete) afterwards.
        # A motion already checked among these obstacles (a weight change that keeps the
        # path) comes with its certificate: nothing is left to refine, so the page gets
        # one publish, not a second one that only re-sends the same check.
        p = self.planner.plan(scene, reuse=True, certify=False)
        return self.planner.certify(p, refuse=False, known_only=True)

    def _refine(self, p: Plan) -> Plan:
        """After the plan is on screen: the A* metrics of a reused path, then the 3-D
        check of its motion (a refused motion comes back without its trajectory)."""
        return self.planner.certify(self.planner.complete(p), refuse=False)

    # ---------------------------------------------------------------- state read

    @property
    def lock(self) -> threading.RLock:
        return self._lock

    @property
    def server(self) -> viser.ViserServer:
        assert self._server is not None, "call start() first"
        return self._server

    @property
    def scene(self) -> Scene:
        return self.document.scene

    @property
    def doc(self) -> dict[str, Any]:
        return self.document.doc

    @property
    def history(self) -> History:
        return self.document.history

    @property
    def scene_names(self) -> list[str]:
        return list(self.scene_paths)

    @property
    def field(self) -> Field | None:
        return self._field

    def quiet(self) -> contextlib.AbstractContextManager[None]:
        return self._quiet()

    def is_quiet(self) -> bool:
        return self._quiet.on()

    def footprints(self, scene: Scene) -> tuple[Footprint, ...]:
        """Each obstacle's section over the arm's slab (cached by the planner); none
        when the planner cannot take the slab (no robot model)."""
        try:
            return self.planner.geometry(scene).footprints
        except NarrowspaceError:
            return ()

    def notify(
        self,
        client: viser.ClientHandle | None,
        title: str,
        body: str,
        colour: Colour = "red",
        seconds: float | None = 8.0,
    ) -> list[viser.NotificationHandle]:
        """Show a notification to one client (None = every connected client); it closes
        itself after ``seconds`` (None: when closed by the user or by its handle)."""
        self.notifications.append((title, body))
        clients = [client] if client is not None else list(self.server.get_clients().values())
        handles = []
        now = time.monotonic()
        with self._toasts_lock:
            self._open_toasts = {k: v for k, v in self._open_toasts.items() if v[1] > now}
        for c in clients:
            key = (c.client_id, title, body)
            with self._toasts_lock:
                open_ = self._open_toasts.get(key)
            if open_ is not None:  # one toast per distinct message: it is still shown
                handles.append(open_[0])
                continue
            try:
                handles.append(
                    c.add_notification(
                        title,
                        body,
                        auto_close_seconds=seconds,
                        color=colour,
                        with_close_button=True,
                    )
                )
                with self._toasts_lock:
                    self._open_toasts[key] = (handles[-1], now + (seconds or TOAST_DEDUPE_S))
            except Exception:  # a client that just disconnected
                logger.debug("notification to a gone client dropped", exc_info=True)
        return handles

    # ---------------------------------------------------------------- the hooks

    def sync(self) -> None:
        with self._lock, self.quiet():
            for room in self.rooms:
                room.sync()

    def option_changed(self, option: str) -> None:
        for room in self.rooms:
            room.option_changed(option)

    # ----------------------------------------------------------------- editing

    def try_edit(
        self, mutate: Callable[[dict[str, Any]], None], *, replay: bool = False
    ) -> str | None:
        """Apply ``mutate`` to a copy of the document and plan it if valid; the
        SceneError's one-line message if not (nothing changes, nobody is told). See
        :meth:`app.ui.document.Document.apply`."""
        with self._lock:
            before, why = self.document.apply(mutate, self.mesh_roots(), replay=replay)
            if before is not None:
                self._request()  # first: the worker starts while the changes are drawn
                self._after_edit(before)
            return why

    def edit(
        self, mutate: Callable[[dict[str, Any]], None], client: viser.ClientHandle | None = None
    ) -> bool:
        """Apply ``mutate`` to a copy of the document; plan it if valid.

        Invalid (SceneError): notify, put the controls back to the last good document,
        return False. Never blocks on planning. (Number boxes go through
        :func:`app.ui.controls.wire_number` instead, which waits for the typing to pause.)
        """
        with self._lock:
            why = self.try_edit(mutate)
            if why is not None:
                self.notify(client, "Change refused", why)
                self.sync()
            return why is None

    def _after_edit(self, before: Scene) -> None:
        """Every room shows an accepted edit; one that changed the obstacles redraws
        them and re-syncs every room, in one message to the browser."""
        if not obstacles_changed(before, self.scene) or self.view is None:
            for room in self.rooms:
                room.after_edit(before)
            return
        with self.server.atomic():
            self.view.show_obstacles(self.scene.obstacles, self.footprints(self.scene))
            for room in self.rooms:
                room.after_edit(before)
            self.sync()

    def _request(self) -> int:
        with self._lock:
            return self.worker.request(self.scene)

    # -------------------------------------------------------------- publishing

    def _publish(self, out: Outcome) -> None:
        with self._lock:
            if out.request_id < self._min_request_id:
                return  # planned for a scene that has been switched away from
            prev = self.outcome
            if out.internal and prev is not None and prev.plan is not None:
                # A bug in planning is not the user's "no path": keep the previous plan
                # (path, playback, export) and say so.
                with self.server.atomic():
                    for room in self.rooms:
                        room.show_failure(out.error or "internal error")
                self.notify(
                    None, "Planning failed", f"{out.error}; the previous plan is still shown"
                )
                return
            if prev is not None and prev.request_id == out.request_id and prev.plan and out.plan:
                self._publish_refined(prev.plan, out)
            else:
                self._publish_new(out)
        if out.compiled and out.plan is not None:
            self.notify(
                None,
                "Compiling kernels (first run)",
                f"numba compiled {out.compiled} kernels for this plan "
                f"(this plan took {out.wall_s:.1f} s with the compiling); they are "
                "cached, so later plans and later starts take milliseconds",
                "blue",
            )
        if out.plan is None:
            # A request typing has already superseded (1 of 1000 in Grid cells) says
            # nothing: its successor's result is on the way.
            if not self.worker.superseded(out.request_id):
                title = "Planning failed" if out.internal else "No path"
                self._failure_toasts = self.notify(None, title, out.error or "planning failed")
        else:
            self._withdraw_failure_toasts()
        self.first_published.set()

    def _withdraw_failure_toasts(self) -> None:
        """A plan arrived: an earlier request's failure no longer describes the scene."""
        gone = {id(t) for t in self._failure_toasts}
        for t in self._failure_toasts:
            with contextlib.suppress(Exception):  # a tab that just closed
                t.remove()
        self._failure_toasts = []
        with self._toasts_lock:
            self._open_toasts = {k: v for k, v in self._open_toasts.items() if id(v[0]) not in gone}

    def _publish_new(self, out: Outcome) -> None:
        """A new plan (or why there is none): every room draws what it shows of it,
        the Result panel first (:meth:`_show`)."""
        self.outcome = out
        self._field = field_of(self.planner, self.robot_ok, out)
        self._show(out, None)

    def _publish_refined(self, before: Plan, out: Outcome) -> None:
        """The worker's second publish of a request (the A* metrics of a reused path,
        the 3-D check): the same path and field, so only what changed is sent; the
        browser re-renders the panel, not the heat map and the paths."""
        self.outcome = out
        self._show(out, before)

    def _show(self, out: Outcome, refines: Plan | None) -> None:
        """Every room's :meth:`~app.ui.context.Room.show_panel`, handed to the websocket
        on its own, then every room's :meth:`~app.ui.context.Room.show`, each part
        atomic. The page applies a batch that holds any 3-D message with its next 3-D
        frame, which without a GPU takes ~100 ms, and the frames the 3-D change then
        starts delay the panel further: a GUI-only batch it applies at once."""
        with self.server.atomic():
            for room in self.rooms:
                room.show_panel(out, refines)
        self._send_queued()
        with self.server.atomic():
            for room in self.rooms:
                room.show(out, refines)

    def _send_queued(self) -> None:
        """Wait (at most SEND_WAIT_S) until every tab's websocket has taken what is
        queued, so that what is queued next goes in a later websocket message.

        viser 1.1.1 has no public call for it: every tab's broadcast window generator
        keeps a cursor of the last message it took (``generator_cursors``); without
        them this only flushes."""
        server = self.server
        server.flush()
        buffer = getattr(getattr(server, "_websock_server", None), "_broadcast_buffer", None)
        cursors = getattr(buffer, "generator_cursors", None)
        if buffer is None or not isinstance(cursors, dict):
            return
        last = buffer.message_counter - 1
        deadline = time.monotonic() + SEND_WAIT_S
        while any(c < last for c in list(cursors.values())) and time.monotonic() < deadline:
            time.sleep(0.0005)
