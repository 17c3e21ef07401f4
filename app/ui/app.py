"""The narrowspace browser app: one shared state, one planning worker, many tabs.

This module is the composition root: it puts the panel together from its rooms and runs
it (the viser server, the planning worker, the robot's drawing, scene switches). Each
room builds, wires and re-syncs its own folder and sees the app only as a
:class:`~app.ui.context.Context` (:class:`~app.ui.panel.Panel` holds the shared state,
the edit path and publishing): :mod:`~app.ui.scenes`, :mod:`~app.ui.editor` and its
handles in 3-D (:mod:`~app.ui.gizmos`), :mod:`~app.ui.weights`, :mod:`~app.ui.settings`
(the Planner folder), :mod:`~app.ui.picking`, :mod:`~app.ui.results`,
:mod:`~app.ui.playback`, :mod:`~app.ui.export`, :mod:`~app.ui.display` (the View
folder), :mod:`~app.ui.labels`, :mod:`~app.ui.upload`, and the job's :mod:`~app.ui.weld`
(the Weld folder, the seams) and :mod:`~app.ui.stage` (the plane of the step playing).
What one room needs of another is passed in here (the Editor's upload button is the
upload room's ``accept``; Playback's ``on_pose`` tells the rooms that follow it).

A control change edits a copy of the scene document; a :class:`~app.errors.SceneError`
becomes a notification and the control snaps back to the last good value. A valid
document is posted to the :class:`~app.ui.state.PlanWorker`, which plans the newest one
and publishes it inside ``server.atomic()``. GUI handles are server-wide, so every tab
sees the same state.
"""

from __future__ import annotations

import contextlib
import logging
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from app.errors import NarrowspaceError, SceneError
from app.planning.planner import Planner
from app.scene import builtin_scenes, default_scene_path, parse_scene, read_scene_document
from app.ui.camera import robot_bounds
from app.ui.carry import Carry
from app.ui.display import Display
from app.ui.document import Document
from app.ui.editor import Editor
from app.ui.export import Export
from app.ui.gizmos import Gizmos
from app.ui.labels import Labels
from app.ui.panel import Panel
from app.ui.picking import Picking
from app.ui.playback import Playback
from app.ui.results import Results
from app.ui.scene_view import SceneView, add_robot
from app.ui.scenes import Scenes
from app.ui.security import is_loopback
from app.ui.settings import Settings
from app.ui.stage import Stage
from app.ui.upload import MAX_UPLOAD_BYTES, Upload, part_hint, upload_hint
from app.ui.weights import Weights
from app.ui.weld import Weld

if TYPE_CHECKING:
    import yourdfpy


logger = logging.getLogger(__name__)

SLOW_FIRST_PLAN_S = 2.0
"""A first plan slower than this gets a word on why (numba compiling, on a first run)."""
COMPILING_NOTE = (
    "compiling the planner's kernels (first run only, in the background; numba caches "
    "them for every later start): the first plans run them uncompiled..."
)


class NarrowspaceApp(Panel):
    """The viser server, the worker and the rooms. ``start()``, then ``stop()``."""

    def __init__(
        self,
        scene_path: str | None = None,
        host: str = "127.0.0.1",
        port: int = 8080,
        urdf_path: str | None = None,
        allowed_hosts: Sequence[str] = (),
        autoplay: bool = True,
    ) -> None:
        """``autoplay``: start playback when a plan arrives (tests turn it off: software
        WebGL in headless Chromium slows every screenshot to seconds while the arm
        moves)."""
        path = scene_path or default_scene_path()
        # Validate the scene before opening a port: a bad file is a one-line error.
        doc = read_scene_document(path)
        planner = Planner(urdf_path=urdf_path)
        super().__init__(Document(doc, parse_scene(doc, source=path), planner), planner)
        self.host = host
        self.requested_port = port
        self.allowed_hosts = tuple(allowed_hosts)
        self.scene_paths = dict(builtin_scenes())
        self.scene_name = self._name_for(path)
        self._slow: threading.Timer | None = None
        self._urdf: yourdfpy.URDF | None = None
        # The rooms, in the panel's order.
        self.upload = Upload(self)
        self.scenes = Scenes(self)
        self.editor = Editor(self, self.upload.accept, self.upload.shown_name, upload_hint())
        self.gizmos = Gizmos(self, self.editor.move, self.editor.set_corner)
        self.weights = Weights(self)
        self.settings = Settings(self)
        self.picking = Picking(self)
        self.results = Results(self)
        self.carry = Carry(self, self.upload.accept_part, part_hint())
        self.weld = Weld(self)
        self.stage = Stage(self)
        self.playback = Playback(self, autoplay, self._posed)
        self.export = Export(self)
        self.display = Display(self)
        self.labels = Labels(self)
        self.rooms = (
            *(self.scenes, self.editor, self.gizmos, self.weights, self.settings),
            *(self.picking, self.results, self.carry, self.weld, self.playback),
            *(self.export, self.display, self.stage),
            *(self.labels, self.upload),
        )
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

    # ------------------------------------------- what only one room knows

    @property
    def selected(self) -> int | None:
        return self.editor.selected

    def select(self, r: int | None, client: viser.ClientHandle | None = None) -> None:
        with self.lock:
            self.editor.choose(r)
            super().select(r, client)

    def showing(self, option: str) -> bool:
        return self.display.showing(option)

    def mesh_roots(self) -> tuple[Path, ...]:
        return self.upload.mesh_roots()

    @property
    def robot_bounds_m(self) -> np.ndarray | None:
        view = self.view
        if self.robot_ok and view is not None and getattr(view, "robot_cfg", None) is not None:
            # the robot as drawn (the weld arm parked beside the carry arm), not the
            # URDF's zero configuration
            bounds = robot_bounds(self.planner.robot.model, view.robot_cfg)
            if bounds is not None:
                return bounds
        if self._urdf is not None:
            with contextlib.suppress(Exception):  # a robot without geometry: box only
                return np.asarray(self._urdf.scene.bounds, dtype=np.float64)
        return None

    def _posed(self, t_s: float) -> None:
        """Playback posed the robot at time t_s of the job: the part, the seams' welded
        part and the plane of the step playing follow."""
        self.carry.show_at(t_s)
        self.weld.show_at(t_s)
        self.stage.show_at(t_s)

    def _obstacle_clicked(self, r: int, client: viser.ClientHandle | None) -> None:
        """An obstacle's solid was clicked in 3-D: select it (not while picking an
        endpoint: that click is the pick's)."""
        with self.lock:
            if self.picking.kind is None:
                self.select(r, client)

    # ------------------------------------------------------------------ lifecycle

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = (
            self.host
            if is_loopback(self.host) or self.host not in ("0.0.0.0", "::")
            else "127.0.0.1"
        )
        if ":" in host and not host.startswith("["):
            host = f"[{host}]"
        return f"http://{host}:{self.port}"

    def start(self) -> NarrowspaceApp:
        from app.planning.search import warm_up
        from app.tools.kernels import cache_is_warm
        from app.ui.inbound import guard_gui_updates, limit_uploads
        from app.ui.security import harden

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
        with server.atomic():
            urdf_vis = add_robot(server, self._urdf) if self._urdf is not None else None
            self.view = self._new_view(urdf_vis)
            for room in self.rooms:
                room.build(server.gui)
            self.sync()
            self.playback.set_trajectory(None, ("planning...", "the first plan is being computed"))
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

    def _new_view(self, urdf_vis: Any) -> SceneView:
        has_collision = self._urdf is not None and self._urdf.collision_scene is not None
        view = SceneView(
            self.server,
            self.scene,
            urdf_vis=urdf_vis,
            has_collision=has_collision,
            footprints=self.footprints(self.scene),
            on_obstacle_click=self._obstacle_clicked,
        )
        view.build()
        return view

    def _first_plan_is_slow(self) -> None:
        """The first plan is still not there: on a first run numba is compiling."""
        with self.lock:
            if self.outcome is None and self._server is not None:
                self.results.show_waiting(
                    "(a first run compiles the planner's numba kernels in the background; "
                    "they are cached for every later start)"
                )

    def stop(self) -> None:
        if self._slow is not None:
            self._slow.cancel()
        self.entries.stop()
        for room in self.rooms:
            room.stop()
        self.worker.stop()
        if self._server is not None:
            self._server.stop()

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until the worker has planned and published every request."""
        return self.worker.wait_idle(timeout)

    def _load_robot(self) -> None:
        try:
            # The description the planner read, with its meshes now (no second parse).
            self._urdf = self.planner.robot.model.visual_urdf()
            self.robot_ok = True
        except NarrowspaceError as e:
            self.robot_note = f"robot not loaded: {e}"
        except Exception as e:  # a broken URDF must not stop the planner UI
            logger.exception("could not load the robot URDF")
            self.robot_note = f"robot not loaded: {e}"

    def _on_connect(self, client: viser.ClientHandle) -> None:
        """A new tab sees the shared state; tell it too if the current plan failed."""
        with self.lock:
            self.labels.attach(client)
        out = self.outcome
        if out is not None and out.plan is None:
            self.notify(client, "No path", out.error or "planning failed")

    def switch_scene(self, name: str, client: viser.ClientHandle | None = None) -> bool:
        """Load another scene: the view, the Weights folder and the camera rebuild."""
        with self.lock:
            path = self.scene_paths.get(name)
            try:
                if path is None:
                    raise SceneError("", f"unknown scene {name!r}")
                doc = read_scene_document(path)
                scene = parse_scene(doc, source=path)
            except SceneError as e:
                self.notify(client, "Scene not loaded", str(e))
                return False
            self.document.load(doc, scene)
            self.scene_name = name
            self.outcome = None
            self._field = None
            self.entries.stop()  # the boxes they would review are about to go
            assert self.view is not None
            with self.server.atomic():
                self.view.remove()
                self.view = self._new_view(self.view.urdf_vis)
                for room in self.rooms:
                    room.reset()
                self.sync()
            self._min_request_id = self._request()
            return True

    def export_bytes(self, what: str) -> tuple[str, bytes]:
        """(filename, content) of the trajectory JSON or the scene YAML: what the Export
        buttons send (:meth:`app.ui.export.Export.file`). Raises NarrowspaceError when
        there is nothing to export."""
        return self.export.file(what)
