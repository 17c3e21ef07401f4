"""The narrowspace browser app: one shared state, one planning worker, many tabs.

State lives here as a scene *document* (the YAML mapping). A control change edits a
copy of it and validates it with :func:`app.scene.parse_scene`; a
:class:`~app.errors.SceneError` becomes a notification and the control snaps back to the
last good value. A valid document is posted to the :class:`~app.ui.state.PlanWorker`,
which plans the newest one and calls :meth:`NarrowspaceApp._publish` inside
``server.atomic()``. GUI handles are server-wide, so every tab sees the same state.

This module is the composition root: it owns the lifecycle, the document, publishing and
the wiring of controls to callbacks. The rooms of the panel keep their own state and
callbacks: :mod:`app.ui.playback`, :mod:`app.ui.picking`, :mod:`app.ui.results`,
:mod:`app.ui.export`, :mod:`app.ui.editor` (obstacles, undo / redo) and
:mod:`app.ui.upload` (meshes from the browser).
"""

from __future__ import annotations

import contextlib
import copy
import ipaddress
import logging
import math
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import viser

from app.errors import NarrowspaceError, SceneError
from app.planning.planner import Planner, build_cost_field
from app.scene import (
    Scene,
    builtin_scenes,
    default_scene_path,
    parse_scene,
    read_scene_document,
)
from app.ui import controls
from app.ui.carry import Carry
from app.ui.editor import Editor
from app.ui.entries import Entries
from app.ui.export import Export
from app.ui.labels import Labels
from app.ui.picking import Picking
from app.ui.playback import Playback
from app.ui.results import Results
from app.ui.scene_view import (
    CAMERA_FOV_RAD,
    CUP_PATH_COLOUR,
    PATH_COLOUR,
    HeatScale,
    SceneView,
    add_robot,
    camera_pose,
    camera_view,
    robot_bounds,
)
from app.ui.state import Outcome, PlanWorker
from app.ui.upload import MAX_UPLOAD_BYTES, Upload, upload_hint

if TYPE_CHECKING:
    import yourdfpy

    from app.motion.kinematics import CarryArm
    from app.planning.planner import Plan
    from app.scene.shapes import Footprint

logger = logging.getLogger(__name__)

SLOW_FIRST_PLAN_S = 2.0
"""A first plan slower than this gets a word on why (numba compiling, on a first run)."""
FIRST_PLAN_WAIT_S = 600.0
"""serve() reports the first plan's time if it comes within this (it always should)."""
SIGNAL_POLL_S = 0.25
"""How often the main thread of ``serve`` wakes to take a Ctrl-C, seconds."""
TOAST_DEDUPE_S = 8.0
"""A notification that stays until closed counts as shown for this long: the same
message again within it adds no second toast."""
COMPILING_NOTE = (
    "compiling the planner's kernels (first run only, in the background; numba caches "
    "them for every later start): the first plans run them uncompiled..."
)

Field = tuple[np.ndarray, np.ndarray, "np.ndarray | None"]
"""What the heat map draws: G (nx, nz), obstacle masks (q, nx, nz), arm feasibility
(nx, nz) bool or None."""


def _is_loopback(host: str) -> bool:
    if host.strip("[]").lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


class NarrowspaceApp:
    """The viser server plus state, worker and playback. ``start()``, then ``stop()``."""

    def __init__(
        self,
        scene_path: str | None = None,
        host: str = "127.0.0.1",
        port: int = 8080,
        urdf_path: str | None = None,
        allowed_hosts: Sequence[str] = (),
        autoplay: bool = True,
    ) -> None:
        self.host = host
        self.autoplay = autoplay
        """Start playback when a plan arrives (tests turn it off: software WebGL in
        headless Chromium slows every screenshot to seconds while the arm moves)."""
        self.requested_port = port
        self.urdf_path = urdf_path
        self.allowed_hosts = tuple(allowed_hosts)
        self.scene_paths: dict[str, str] = dict(builtin_scenes())
        path = scene_path or default_scene_path()
        self.scene_name = self._name_for(path)
        # Validate the scene before opening a port: a bad file is a one-line error.
        self.doc: dict[str, Any] = read_scene_document(path)
        self.scene = parse_scene(self.doc, source=path)
        self._lock = threading.RLock()
        """Guards the document, the outcome and every room's state. Callbacks run on
        viser's thread pool, the worker publishes and playback ticks on their own threads."""
        self._local = threading.local()
        self.planner = Planner(urdf_path=urdf_path)
        self.robot_ok = False
        self.robot_note: str | None = None
        self.compiling = False
        """The planner's kernels are being compiled (a first run): no plan, no rest pose
        yet; the page says so."""
        self.outcome: Outcome | None = None
        """The last published outcome (plan or failure)."""
        self._field: Field | None = None
        self.notifications: list[tuple[str, str]] = []
        self._toasts_lock = threading.Lock()
        self._open_toasts: dict[tuple[int, str, str], tuple[Any, float]] = {}
        """(client, title, body) -> (its toast, when it closes): one toast per message."""
        self._failure_toasts: list[Any] = []
        """The newest "No path" toasts, withdrawn when a plan arrives."""
        """Every (title, body) notification shown, newest last (tests read this)."""
        self._min_request_id = 0
        self.first_published = threading.Event()
        """Set once the first outcome (a plan or why there is none) is on the page."""
        self._server: viser.ViserServer | None = None
        self._slow: threading.Timer | None = None
        self.view: SceneView | None = None
        self.handles: controls.Handles | None = None
        self.worker = PlanWorker(self._plan, self._publish, refine=self._refine)
        self._urdf: yourdfpy.URDF | None = None
        self.playback = Playback(self)
        self.picking = Picking(self)
        self.results = Results(self)
        self.export = Export(self)
        self.labels = Labels(self)
        self.entries = Entries(self)
        """Reviews of typed values once the typing pauses (refused, clamped, unusual)."""
        self.editor = Editor(self)
        self.upload = Upload(self)
        self.carry = Carry(self)
        self.upload.note_scene(self.scene)

    def _name_for(self, path: str) -> str:
        for name, p in self.scene_paths.items():
            if Path(p).resolve() == Path(path).resolve():
                return name
        name = Path(path).stem
        while name in self.scene_paths:
            name += "*"
        self.scene_paths[name] = str(path)
        return name

    # ------------------------------------------------------------------ lifecycle

    @property
    def server(self) -> viser.ViserServer:
        assert self._server is not None, "call start() first"
        return self._server

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = (
            self.host
            if _is_loopback(self.host) or self.host not in ("0.0.0.0", "::")
            else "127.0.0.1"
        )
        if ":" in host and not host.startswith("["):
            host = f"[{host}]"
        return f"http://{host}:{self.port}"

    def start(self) -> NarrowspaceApp:
        from app.planning.search import warm_up
        from app.tools.kernels import cache_is_warm
        from app.ui.security import guard_gui_updates, harden, limit_uploads

        # A first run has no compiled kernels: the page opens at once and says so, and
        # the worker compiles them before its first plan (app.tools.kernels.warm).
        self.compiling = not cache_is_warm()
        self._load_robot()
        if not self.compiling:
            warm_up()  # load the A* kernel now, not on the first slider move
            # The arm's rest pose (a clearance search) before the port opens: the first
            # page must not show the arm anywhere else, and Ctrl-C right after the URL
            # is printed must find start() done.
            self.playback.rest_for_scene()
        server = viser.ViserServer(host=self.host, port=self.requested_port, verbose=False)
        harden(server, allowed_hosts=self.allowed_hosts)
        self._server = server
        limit_uploads(server, MAX_UPLOAD_BYTES, self.upload.refused)
        guard_gui_updates(server)
        # harden() resets the theme; every configure_theme call must hide the Share button.
        server.gui.configure_theme(
            show_share_button=False, control_width="medium", brand_color=(31, 95, 168)
        )
        server.scene.set_up_direction("+z")
        # Shadows off (View > Shadows): with software rendering (no GPU, headless
        # Chromium) they make each frame about 1.7x as long, and GUI updates that come
        # with a 3-D change wait for those frames.
        server.scene.configure_default_lights(cast_shadow=False)
        self._set_initial_camera()
        with server.atomic():
            urdf_vis = add_robot(server, self._urdf) if self._urdf is not None else None
            self.view = SceneView(
                server,
                self.scene,
                urdf_vis=urdf_vis,
                has_collision=self._has_collision(),
                footprints=self.footprints(self.scene),
                on_obstacle_click=self.editor.clicked,
            )
            self.view.build()
            self.handles = controls.build(
                server, self.scene, list(self.scene_paths), self.scene_name, upload_hint()
            )
            self._wire()
            self.carry.build(server.gui)
            self.carry.wire()
            self.editor.sync()
            self.playback.set_trajectory(None, ("planning...", "the first plan is being computed"))
            self.picking.show_endpoints()
            if self.compiling:
                self.results.show_waiting(COMPILING_NOTE)
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self.labels.detach)
        self.worker.start()
        self.playback.start()
        self._request()
        self._slow = threading.Timer(SLOW_FIRST_PLAN_S, self._first_plan_is_slow)
        self._slow.daemon = True
        self._slow.start()
        return self

    def _first_plan_is_slow(self) -> None:
        """The first plan is still not there: on a first run numba is compiling."""
        with self._lock:
            if self.outcome is None and self.handles is not None and self._server is not None:
                self.results.show_waiting(
                    "(a first run compiles the planner's numba kernels in the background; "
                    "they are cached for every later start)"
                )

    def stop(self) -> None:
        if self._slow is not None:
            self._slow.cancel()
        self.entries.stop()
        self.editor.stop()
        self.playback.stop()
        self.worker.stop()
        if self._server is not None:
            self._server.stop()
        self.upload.stop()

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until the worker has planned and published every request."""
        return self.worker.wait_idle(timeout)

    def _load_robot(self) -> None:
        try:
            robot: CarryArm = self.planner.robot
            # The description the planner read, with its meshes now (no second parse).
            self._urdf = robot.model.visual_urdf()
            self.robot_ok = True
        except NarrowspaceError as e:
            self.robot_note = f"robot not loaded: {e}"
        except Exception as e:  # a broken URDF must not stop the planner UI
            logger.exception("could not load the robot URDF")
            self.robot_note = f"robot not loaded: {e}"

    def _on_connect(self, client: viser.ClientHandle) -> None:
        """A new tab sees the shared state; tell it too if the current plan failed."""
        with self._lock:
            self.labels.attach(client)
        out = self.outcome
        if out is not None and out.plan is None:
            self.notify(client, "No path", out.error or "planning failed")

    def _has_collision(self) -> bool:
        return self._urdf is not None and self._urdf.collision_scene is not None

    def _set_initial_camera(self) -> None:
        position, look_at = camera_pose(self.scene)
        cam = self.server.initial_camera
        cam.position = position
        cam.look_at = look_at
        cam.up = (0.0, 0.0, 1.0)
        cam.fov = CAMERA_FOV_RAD

    def camera_preset(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(position, look_at) of a camera preset for the current scene."""
        bounds = None
        view = self.view
        if self.robot_ok and view is not None and getattr(view, "robot_cfg", None) is not None:
            # the robot as drawn (the weld arm parked beside the carry arm), not the
            # URDF's zero configuration
            bounds = robot_bounds(self.planner.robot.model, view.robot_cfg)
        if bounds is None and self._urdf is not None:
            with contextlib.suppress(Exception):  # a robot without geometry: box only
                bounds = np.asarray(self._urdf.scene.bounds, dtype=np.float64)
        return camera_view(name, self.scene, bounds)

    def set_camera(self, name: str, client: viser.ClientHandle | None) -> None:
        """A camera preset button: move that tab's camera (every tab when None)."""
        position, look_at = self.camera_preset(name)
        clients = [client] if client is not None else list(self.server.get_clients().values())
        for c in clients:
            with self.server.atomic():
                c.camera.up_direction = (0.0, 0.0, 1.0)
                c.camera.position = position  # position first: its setter moves look_at
                c.camera.look_at = look_at

    # -------------------------------------------------------------- notifications

    def notify(
        self,
        client: viser.ClientHandle | None,
        title: str,
        body: str,
        colour: Literal["red", "blue", "yellow"] = "red",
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

    # --------------------------------------------------------------------- editing

    @contextlib.contextmanager
    def _programmatic(self) -> Iterator[None]:
        """Set handle values without their callbacks editing the document."""
        prev = getattr(self._local, "quiet", False)
        self._local.quiet = True
        try:
            yield
        finally:
            self._local.quiet = prev

    def _quiet(self) -> bool:
        return bool(getattr(self._local, "quiet", False))

    def try_edit(
        self, mutate: Callable[[dict[str, Any]], None], *, replay: bool = False
    ) -> str | None:
        """Apply ``mutate`` to a copy of the document and plan it if valid; the
        SceneError's one-line message if not (nothing changes, nobody is told).

        Valid: the document parses, with its mesh files confined to the scene's folders
        and the upload folder, and, when it moves obstacles, the start or the goal, it
        passes the planner's checks that need the arm's slab (start and goal on free
        cells, every mesh meets the slab): an edit cannot break a scene that plans. (A
        scene that fails them already, as loaded, is not held to them: the plan says
        what is wrong, and the user may fix it one edit at a time.) Accepted edits go
        into the editor's history; ``replay``: a document from that history (undo,
        redo), parsed but neither checked again nor recorded.
        """
        with self._lock:
            doc = copy.deepcopy(self.doc)
            mutate(doc)
            if doc == self.doc:
                return None  # e.g. a queued callback re-applying the newest value
            before = self.scene
            try:
                scene = parse_scene(
                    doc, source=self.scene.source, mesh_roots=self.upload.mesh_roots()
                )
                if not replay and _moves_geometry(before, scene) and self._passes_checks(before):
                    self.planner.check(scene)
            except SceneError as e:
                return str(e)
            if not replay:
                self.editor.history.record(self.doc, doc)
            self.doc = doc
            self.scene = scene
            self._request()  # first: the worker starts while the changes are drawn
            self.picking.show_endpoints()
            self.editor.after_edit(before)
            return None

    def _passes_checks(self, scene: Scene) -> bool:
        """Whether a scene passes :meth:`Planner.check` (its geometry is cached)."""
        try:
            self.planner.check(scene)
        except NarrowspaceError:  # SceneError, or no robot model to take the slab from
            return False
        return True

    def footprints(self, scene: Scene) -> tuple[Footprint, ...]:
        """Each obstacle's section over the arm's slab (cached by the planner); none
        when the planner cannot take the slab (no robot model)."""
        try:
            return self.planner.geometry(scene).footprints
        except NarrowspaceError:
            return ()

    def edit(
        self, mutate: Callable[[dict[str, Any]], None], client: viser.ClientHandle | None = None
    ) -> bool:
        """Apply ``mutate`` to a copy of the document; plan it if valid.

        Invalid (SceneError): notify, put the controls back to the last good document,
        return False. Never blocks on planning. (Number boxes go through
        :meth:`_number_input` instead, which waits for the typing to pause.)
        """
        with self._lock:
            why = self.try_edit(mutate)
            if why is not None:
                self.notify(client, "Change refused", why)
                self._sync_controls()
            return why is None

    def _request(self) -> int:
        with self._lock:
            return self.worker.request(self.scene)

    def _sync_controls(self) -> None:
        assert self.handles is not None
        with self._programmatic():
            controls.sync_from_scene(self.handles, self.scene)
        self.editor.sync()
        self.carry.sync()

    def rebuild_weights(self) -> None:
        """A slider per obstacle again (a scene switch, an obstacle added or deleted)."""
        h = self.handles
        assert h is not None
        self.entries.flush()  # reviews of the old sliders run while those still exist
        h.weights.folder.remove()
        h.weights = controls.build_weights(self.server.gui, self.scene)
        self._wire_weights()

    def _plan(self, scene: Scene) -> Plan:
        if self.compiling:
            from app.tools.kernels import before_plan

            # a small grid plans with the kernels' Python source while they compile in
            # the background; a large one waits for them
            before_plan(scene.shape[0] * scene.shape[1])
            with self._lock:
                self.compiling = False
        if not self.robot_ok:
            scene = replace(scene, search=replace(scene.search, arm_constraints=False))
            return self.planner.plan(scene, with_trajectory=False, reuse=True)
        if scene.task:
            from app.planning.task import plan_task, whole_plan

            # every step certified as it is planned: a step's failure names the step
            return whole_plan(plan_task(self.planner, scene))
        # reuse: a start-only change follows the cached cost-to-go; the worker then
        # publishes at once and fills in the A* metrics (Planner.complete) afterwards.
        return self.planner.plan(scene, reuse=True, certify=False)

    def _refine(self, p: Plan) -> Plan:
        """After the plan is on screen: the A* metrics of a reused path, then the 3-D
        check of its motion (a refused motion comes back without its trajectory)."""
        return self.planner.certify(self.planner.complete(p), refuse=False)

    def _grid_for(self, nx: int) -> list[int]:
        """[nx, nz]: nz keeps the current grid's aspect ratio."""
        g0 = self.scene.shape
        return [nx, max(2, round(nx * g0[1] / g0[0]))]

    def set_grid(self, nx: int, client: viser.ClientHandle | None = None) -> bool:
        """Resize the grid to nx cells along x; nz keeps the scene file's aspect ratio."""
        with self._lock:
            grid = self._grid_for(nx)
            return self.edit(lambda d: d.__setitem__("grid", grid), client)

    def switch_scene(self, name: str, client: viser.ClientHandle | None = None) -> bool:
        """Load another scene: the view, the Weights folder and the camera rebuild."""
        with self._lock:
            path = self.scene_paths.get(name)
            try:
                if path is None:
                    raise SceneError("", f"unknown scene {name!r}")
                doc = read_scene_document(path)
                scene = parse_scene(doc, source=path)
            except SceneError as e:
                self.notify(client, "Scene not loaded", str(e))
                with self._programmatic():
                    assert self.handles is not None
                    controls.set_value(self.handles.scene, self.scene_name)
                return False
            self.doc, self.scene, self.scene_name = doc, scene, name
            self.upload.note_scene(scene)
            self.outcome = None
            self._field = None
            self.entries.stop()  # the boxes they would review are about to go
            self.picking.cancel()
            h = self.handles
            assert h is not None and self.view is not None
            with self.server.atomic():
                self.view.remove()
                self.view = SceneView(
                    self.server,
                    scene,
                    urdf_vis=self.view.urdf_vis,
                    has_collision=self._has_collision(),
                    footprints=self.footprints(scene),
                    on_obstacle_click=self.editor.clicked,
                )
                self.view.build()
                self.labels.rebuild()
                self._redraw_slab()
                h.title.content = controls.title_html(name)
                self.rebuild_weights()
                self.editor.reset()
                self.results.reset()
                self._sync_controls()
                self.picking.show_endpoints()
                self.playback.set_trajectory(
                    None, ("planning...", "the scene's first plan is being computed")
                )
                self._set_initial_camera()
                position, look_at = camera_pose(scene)
                for c in self.server.get_clients().values():
                    c.camera.position = position
                    c.camera.look_at = look_at
            self._min_request_id = self._request()
            return True

    # ------------------------------------------------------------------- publishing

    def _publish(self, out: Outcome) -> None:
        with self._lock:
            if out.request_id < self._min_request_id:
                return  # planned for a scene that has been switched away from
            view, h = self.view, self.handles
            assert view is not None and h is not None
            prev = self.outcome
            if out.internal and prev is not None and prev.plan is not None:
                # A bug in planning is not the user's "no path": keep the previous plan
                # (path, playback, export) and mark the Result panel.
                self.results.failure = out.error
                with self.server.atomic():
                    self.results.show_table()
                self.notify(
                    None, "Planning failed", f"{out.error}; the previous plan is still shown"
                )
                return
            self.results.failure = None
            if out.compiled:
                self.results.compiled = (out.request_id, out.compiled)
            refined = (
                prev is not None
                and prev.request_id == out.request_id
                and prev.plan is not None
                and out.plan is not None
            )
            if refined:
                assert prev is not None and prev.plan is not None
                self._publish_refined(prev.plan, out)
            else:
                self._publish_new(out)
        if out.compiled and out.plan is not None:
            self.notify(
                None,
                "Compiling kernels (first run)",
                f"numba compiled {out.compiled} kernels for this plan "
                f"(this plan took {out.wall_s:.1f} s with the compiling); they are "
                "cached, so later plans and "
                "later starts take milliseconds",
                "blue",
            )
        if out.plan is None:
            # A request typing has already superseded (1 of 1000 in Grid cells) says
            # nothing: its successor's result is on the way.
            if not self.worker.superseded(out.request_id):
                title = "Planning failed" if out.internal else "No path"
                self._failure_toasts = self.notify(None, title, out.error or "planning failed")
        else:
            # a plan arrived: an earlier request's failure no longer describes the scene
            gone = {id(t) for t in self._failure_toasts}
            for t in self._failure_toasts:
                with contextlib.suppress(Exception):  # a tab that just closed
                    t.remove()
            self._failure_toasts = []
            with self._toasts_lock:
                self._open_toasts = {
                    k: v for k, v in self._open_toasts.items() if id(v[0]) not in gone
                }
        self.first_published.set()

    def _publish_new(self, out: Outcome) -> None:
        """A new plan (or why there is none): everything it shows is drawn."""
        view, h = self.view, self.handles
        assert view is not None and h is not None
        with self.server.atomic():
            self.outcome = out
            view.set_grid_shape(out.scene, h.show_grid.value)
            view.show_endpoints(out.scene)
            self._field = self._field_of(out)
            self._redraw_heat()
            if out.plan is None:
                view.show_path("path", None, PATH_COLOUR)
                view.show_path("cup", None, CUP_PATH_COLOUR)
                view.show_expanded(None, False)
                self.results.show_no_path(out.error)
                self.carry.show_plan(None)
                self.playback.set_trajectory(None, ("no path", f"no path ({out.error})"))
            else:
                p = out.plan
                view.show_path("path", p.path_xz_m, PATH_COLOUR)
                cup = None if p.trajectory is None else p.trajectory.cup_xyz_m[:, [0, 2]]
                view.show_path("cup", cup, CUP_PATH_COLOUR)
                view.show_expanded(p, h.show_expanded.value)
                self.results.show_table()
                self.results.show_chart(p)
                self.carry.show_plan(p)
                # A plan served from the caches can bring the trajectory being played:
                # playback then goes on.
                if p.trajectory is not self.playback.traj or p.trajectory is None:
                    self.playback.set_trajectory(p.trajectory, self._why_still(p))
                self.playback.certificate = p.certificate
                self.playback.show_closest()
                self.results.show_check_chart(p)
                if p.C_used is not None:
                    with self._programmatic():
                        if h.weights.auto_c.value:
                            controls.set_value(h.weights.c_value, controls.c_text(p.C_used))

    def _publish_refined(self, before: Plan, out: Outcome) -> None:
        """The worker's second publish of a request (the A* metrics of a reused path,
        the 3-D check): the same path and field, so only what changed is sent; the
        browser re-renders the panel, not the heat map and the paths."""
        view, h = self.view, self.handles
        assert view is not None and h is not None and out.plan is not None
        p = out.plan
        with self.server.atomic():
            self.outcome = out
            if p.trajectory is not before.trajectory:  # refused by the 3-D check
                cup = None if p.trajectory is None else p.trajectory.cup_xyz_m[:, [0, 2]]
                view.show_path("cup", cup, CUP_PATH_COLOUR)
                self.playback.set_trajectory(p.trajectory, self._why_still(p))
            if p.search is not before.search and h.show_expanded.value:
                view.show_expanded(p, True)
            self.results.show_table()
            self.playback.certificate = p.certificate
            self.playback.show_closest()
            self.results.show_check_chart(p)

    def pose_shown(self, t_s: float) -> None:
        """Playback posed the arm at time t_s: the part follows (held, lying, placed)."""
        self.carry.show_at(t_s)

    def _why_still(self, p: Plan) -> tuple[str, str] | None:
        """(a few words, a sentence): why a plan has no arm motion to play (None when
        it has one)."""
        if p.trajectory is not None:
            return None
        if not self.robot_ok:
            return "no robot", self.robot_note or "the robot model is not loaded"
        if not p.scene.search.arm_constraints:
            return "the arm cannot follow this path", (
                "arm constraints are off, so only the cup's cell path is planned (the "
                f"paper's setting), and {p.trajectory_error}"
            )
        return "no arm trajectory", p.trajectory_error or "no arm trajectory"

    def _field_of(self, out: Outcome) -> Field | None:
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
            geom = self.planner.geometry(scene)
            start, goal = scene.start.cell_in(geom.grid), scene.goal.cell_in(geom.grid)
            G = build_cost_field(scene, geom, start, goal).G
            feasible = None
            if scene.search.arm_constraints and self.robot_ok:
                feasible = np.asarray(self.planner.feasibility(scene).feasible, dtype=bool)
            return G, geom.masks, feasible
        except Exception:  # the failure itself is already reported
            logger.debug("no field preview for a failed plan", exc_info=True)
            return None

    def _redraw_heat(self) -> None:
        assert self.view is not None and self.handles is not None
        if self._field is None:
            return
        h = self.handles
        G, masks, feasible = self._field
        self.view.show_heat(
            G,
            masks,
            feasible,
            show_cost=h.show_heat.value,
            show_infeasible=h.show_infeasible.value,
        )
        scale = HeatScale.of(G) if h.show_heat.value else None
        h.weights.colour_bar.content = controls.colour_bar_html(scale)

    def _redraw_expanded(self) -> None:
        assert self.view is not None and self.handles is not None
        out = self.outcome
        plan = out.plan if out is not None else None
        self.view.show_expanded(plan, self.handles.show_expanded.value)

    # ------------------------------------------------------------------- wiring

    def _wire(self) -> None:
        h = self.handles
        assert h is not None
        self._wire_weights()
        self.editor.wire()

        def on(
            handle: viser.GuiInputHandle[Any],
            fn: Callable[[Any, viser.ClientHandle | None], object],
        ) -> None:
            @handle.on_update
            def _(event: viser.GuiEvent[Any]) -> None:
                if self._quiet():
                    return
                # Read the value under the lock (see _wire_weights).
                with self._lock:
                    fn(event.target.value, event.client)

        on(h.method, lambda v, c: self.edit(lambda d: _set(d, "cost", "method", v), c))
        on(
            h.connectivity,
            lambda v, c: self.edit(lambda d: _set(d, "search", "connectivity", int(v)), c),
        )
        self._wire_number(
            h.epsilon,
            "search.heuristic_weight",
            controls.EPSILON_RANGE,
            lambda v: self.try_edit(lambda d: _set(d, "search", "heuristic_weight", v)),
        )
        on(
            h.arm,
            lambda v, c: self.edit(lambda d: _set(d, "search", "arm_constraints", bool(v)), c),
        )
        self._wire_number(
            h.grid_n,
            "grid",
            controls.GRID_RANGE,
            lambda v: self.try_edit(lambda d: d.__setitem__("grid", self._grid_for(int(round(v))))),
        )
        on(h.scene, lambda v, c: self.switch_scene(str(v), c))
        h.camera.on_click(lambda e: self.set_camera(str(e.target.value), e.client))
        h.pick_start.on_click(lambda e: self.picking.pick("start", e.client))
        h.pick_goal.on_click(lambda e: self.picking.pick("goal", e.client))
        h.escape.on_trigger(lambda e: self.picking.cancel())
        on(h.path_cell, lambda v, c: self.results.pick_cell(int(v)))
        h.pin.on_click(lambda e: self.results.pin())
        h.unpin.on_click(lambda e: self.results.unpin())
        h.export_traj.on_click(lambda e: self.export.download(e.client, "trajectory"))
        h.export_scene.on_click(lambda e: self.export.download(e.client, "scene"))
        h.play.on_click(lambda e: self.playback.toggle())
        on(h.time_s, self._on_time)
        self._wire_number(
            h.speed,
            "playback speed",
            controls.SPEED_RANGE,
            self.playback.set_speed,
            restore=self.playback.show_speed,
        )
        for toggle in (h.show_heat, h.show_infeasible):
            on(toggle, lambda v, c: self._with_atomic(self._redraw_heat))
        on(h.show_grid, lambda v, c: self._with_view(lambda view: view.set_grid_visible(bool(v))))
        on(h.show_expanded, lambda v, c: self._with_atomic(self._redraw_expanded))
        on(
            h.show_collision,
            lambda v, c: self._with_view(lambda view: view.set_collision_visible(bool(v))),
        )
        on(h.show_pinned, lambda v, c: self._with_atomic(self.results.show_pinned_toggled))
        on(h.show_closest, lambda v, c: self._with_atomic(self.playback.show_closest))
        on(h.show_slab, lambda v, c: self._with_atomic(self._redraw_slab))
        on(h.shadows, lambda v, c: self.server.scene.configure_default_lights(cast_shadow=bool(v)))

    def _redraw_slab(self) -> None:
        assert self.view is not None and self.handles is not None
        shown = self.handles.show_slab.value and self.robot_ok
        self.view.show_slab(self.planner.slab(self.scene) if shown else None)

    def _wire_weights(self) -> None:
        h = self.handles
        assert h is not None
        w = h.weights

        for r, slider in enumerate(w.weights):

            def weight(v: float, r: int = r) -> str | None:
                return self.try_edit(lambda d: d["obstacles"][r].__setitem__("weight", v))

            self._wire_number(slider, f"obstacles[{r}].weight", controls.WEIGHT_RANGE, weight)

        @w.auto_c.on_update
        def _(event: viser.GuiEvent[viser.GuiCheckboxHandle]) -> None:
            if self._quiet():
                return
            with self._lock:
                auto = bool(event.target.value)
                w.c_value.disabled = auto
                # Unticked: start from the C in force (the auto one just shown).
                c = _parse_c(str(w.c_value.value))
                if c is None:
                    c = self.outcome.plan.C_used if self.outcome and self.outcome.plan else 1.0
                self.edit(lambda d: _set(d, "cost", "C", "auto" if auto else c), event.client)

        @w.c_value.on_update
        def _(event: viser.GuiEvent[viser.GuiTextHandle]) -> None:
            if self._quiet():
                return
            with self._lock:
                if w.auto_c.value:
                    return
                text = str(event.target.value).strip()
                c = _parse_c(text)
                why = (
                    f"cost.C: must be a finite number > 0, got {text!r}"
                    if c is None
                    else self.try_edit(lambda d: _set(d, "cost", "C", c))
                )
                if why is not None:
                    self.entries.refused("cost.C", text, why, event.client, self._sync_controls)
                else:
                    self.entries.accepted(
                        "cost.C", c, event.client, lambda _: self._review_c(event.client)
                    )

        @w.weighting.on_update
        def _(event: viser.GuiEvent[viser.GuiDropdownHandle[str]]) -> None:
            if self._quiet():
                return
            with self._lock:
                label = str(event.target.value)
                v = next(k for k, t in controls.WEIGHTING_OPTIONS.items() if t == label)
                if self.edit(lambda d: _set(d, "cost", "weighting", v), event.client):
                    self._sync_controls()  # the sliders' hints follow the formula

        @w.combine.on_update
        def _(event: viser.GuiEvent[viser.GuiDropdownHandle[str]]) -> None:
            if self._quiet():
                return
            with self._lock:
                v = str(event.target.value)
                self.edit(lambda d: _set(d, "cost", "combine", v), event.client)

    def _wire_number(
        self,
        handle: viser.GuiSliderHandle[Any],
        key: str,
        base: tuple[float, float],
        apply: Callable[[float], str | None],
        restore: Callable[[], None] | None = None,
    ) -> None:
        """A slider with a number box: apply each value at once when it is valid, and
        review what was typed once the typing pauses (:mod:`app.ui.entries`).

        viser 1.1.1 runs each change's callback on a pool thread. Callbacks of one
        slider queued on the lock (held by a publish) wake in any order, so a value read
        before taking the lock could apply an older value last and leave the scene
        behind the slider. The handle's value is the newest one the server received:
        read it under the lock, and the last callback to run applies it.
        """
        label = handle.label

        @handle.on_update
        def _(event: viser.GuiEvent[viser.GuiSliderHandle[Any]]) -> None:
            if self._quiet():
                return
            with self._lock:
                v = event.target.value
                try:
                    value = float(v)
                except (TypeError, ValueError):
                    value = math.nan
                why = (
                    apply(value)
                    if math.isfinite(value)
                    else f"{key}: must be a finite number, got {v!r}"
                )
                if why is not None:
                    self.entries.refused(key, v, why, event.client, restore or self._sync_controls)
                    return
                controls.widen(handle, value)

                def review(clamped: tuple[Any, str] | None) -> None:
                    burst = self.entries.last_burst.get(key, [])
                    self._review_number(handle, label, base, clamped, event.client, burst)

                self.entries.accepted(key, value, event.client, review)

    def _on_time(self, v: Any, client: viser.ClientHandle | None) -> None:
        """The time slider: scrub; a typed time outside the motion shows its nearest end,
        and says so once the typing pauses."""
        t = float(v)
        shown = self.playback.scrub(t)
        if shown is None or abs(shown - t) < 0.005:
            return

        def review(_: object) -> None:
            traj = self.playback.traj
            if traj is None:
                return
            self.notify(
                client,
                "Time clamped",
                f"{t:g} s is outside the motion (0 to {float(traj.duration_s):.2f} s); "
                f"showing {self.playback.t_s:.2f} s",
                "yellow",
            )
            assert self.handles is not None
            with self._programmatic():
                controls.set_value(self.handles.time_s, round(self.playback.t_s, 2))

        self.entries.accepted("playback time", t, client, review)

    def _review_number(
        self,
        handle: viser.GuiSliderHandle[Any],
        label: str,
        base: tuple[float, float],
        clamped: tuple[Any, str] | None,
        client: viser.ClientHandle | None,
        burst: Sequence[Any] = (),
    ) -> None:
        """After the typing paused: say what is unusual about the value in force."""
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
            with self._programmatic():
                controls.show_number(handle, handle.value, wide)
            self.notify(
                client,
                "At the slider's end",
                f"{label} = {v:g}, the slider's end, is in force; if you typed more than "
                f"{v:g} and left the box at once, the box clamped it before it was sent: "
                f"type it again (the slider now spans {wide[0]:g} to {wide[1]:g})",
                "yellow",
            )
            return
        with self._programmatic():
            controls.show_number(handle, handle.value, base)  # drop transient widening
        if not lo <= v <= hi:
            self.notify(
                client,
                "Beyond the slider",
                f"{label} = {v:g} is in force; it is outside the slider's range "
                f"{lo:g} to {hi:g}, so the slider now spans {min(lo, v):g} to {max(hi, v):g}",
                "blue",
            )
        elif clamped is not None and v in (lo, hi) and not _may_continue(clamped[0], v):
            typed, why = clamped
            self.notify(
                client,
                "Value clamped",
                f"{label}: {typed!r} was refused ({why}); leaving the box set the slider's "
                f"end, {v:g}, which is in force",
                "yellow",
            )

    def _review_c(self, client: viser.ClientHandle | None) -> None:
        """After the C box paused: a C below Auto C's lets G drop below 1; say so."""
        scene = self.scene
        c = scene.cost.C
        if c is None or scene.cost.method != "paper":
            return
        auto = self.auto_c(scene)
        if auto is not None and c < auto * (1 - 1e-9):
            self.notify(
                client,
                "C below Auto C",
                f"C = {c:g} is in force, below {auto:.4g} (Auto C), so G drops to {c / auto:.3g} "
                "on the cheapest cells: the paper uses C to keep every G >= 1",
                "yellow",
            )

    def auto_c(self, scene: Scene) -> float | None:
        """The C that Auto C would use for this scene (None when it cannot be built)."""
        try:
            geom = self.planner.geometry(scene)
            start, goal = scene.start.cell_in(geom.grid), scene.goal.cell_in(geom.grid)
            auto = replace(scene, cost=replace(scene.cost, C=None))
            return build_cost_field(auto, geom, start, goal).C_used
        except Exception:  # only a hint: the plan itself reports real problems
            logger.debug("no Auto C for the hint", exc_info=True)
            return None

    def _with_view(self, fn: Callable[[SceneView], None]) -> None:
        with self._lock:
            if self.view is not None:
                fn(self.view)

    def _with_atomic(self, fn: Callable[[], None]) -> None:
        with self._lock, self.server.atomic():
            fn()

    # ---------------------------------------------------------------------- export

    def export_bytes(self, what: str) -> tuple[str, bytes]:
        """(filename, content) of the trajectory JSON or the scene YAML.

        The app's one export entry point: the Export buttons send what this returns
        (:meth:`app.ui.export.Export.download`). Raises NarrowspaceError when there is
        nothing to export.
        """
        return self.export.file(what)


def _moves_geometry(before: Scene, after: Scene) -> bool:
    """Whether an edit changes what Planner.check looks at: the obstacles' shapes, the
    plane, the grid, the start or the goal (not weights, names or the cost)."""
    return (
        [o.shape for o in before.obstacles] != [o.shape for o in after.obstacles]
        or (before.origin_m, before.size_m, before.plane_y_m, before.shape)
        != (after.origin_m, after.size_m, after.plane_y_m, after.shape)
        or (before.start, before.goal) != (after.start, after.goal)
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


def _parse_c(text: str) -> float | None:
    """The C box's text as a finite C > 0, or None."""
    try:
        c = float(text)
    except ValueError:
        return None
    return c if math.isfinite(c) and c > 0 else None


def _set(d: dict[str, Any], section: str, key: str, value: Any) -> None:
    sub = d.get(section)
    if not isinstance(sub, dict):
        sub = d[section] = {}
    sub[key] = value


def serve(
    scene_path: str | None = None,
    host: str = "127.0.0.1",
    port: int = 8080,
    urdf_path: str | None = None,
    allowed_hosts: Sequence[str] = (),
) -> None:
    """Run the browser app until Ctrl-C. Prints the URL; warns on a non-loopback host.

    ``allowed_hosts``: extra host names the page may be opened under (see
    :func:`app.ui.security.harden`), e.g. the machine's name when ``host="0.0.0.0"``.
    """
    app = NarrowspaceApp(scene_path, host, port, urdf_path, allowed_hosts=allowed_hosts)
    if not _is_loopback(host):
        print(
            f"narrowspace: warning: listening on {host}: anyone who can reach this machine "
            "on the network can open the app and control it (no authentication)",
            file=sys.stderr,
        )
    try:
        t0 = time.perf_counter()
        app.start()
        print(f"narrowspace: open {app.url}  (Ctrl-C to stop)", flush=True)
        if app.compiling:
            print(
                "narrowspace: first run: the planner compiles in the background; the "
                "first plans run uncompiled...",
                flush=True,
            )
        # Short waits: Ctrl-C's SIGINT may land on another thread, and then only the
        # main thread's next return to Python raises KeyboardInterrupt (a long sleep or
        # wait would keep it asleep).
        deadline = t0 + FIRST_PLAN_WAIT_S
        while not app.first_published.wait(SIGNAL_POLL_S) and time.perf_counter() < deadline:
            pass
        if app.first_published.is_set():
            print(
                f"narrowspace: first plan shown ({time.perf_counter() - t0:.1f} s after start)",
                flush=True,
            )
        while True:
            time.sleep(SIGNAL_POLL_S)
    except KeyboardInterrupt:
        pass
    finally:
        app.stop()
        print("narrowspace: stopped", flush=True)
