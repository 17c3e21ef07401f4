"""The Playback room: the carry arm replays the current trajectory at 30 Hz.

A daemon thread advances the time and poses the robot inside ``server.atomic()``;
the Play/Pause button and the time slider start, stop and scrub it. Every change of the
playback state happens under the app's lock, so a publish (a new trajectory) and a tick
never interleave.

Play / pause is the user's choice and survives replans: a new trajectory continues at
the same fraction of its duration, playing or paused as before. Without a trajectory
(no plan yet, no path, or no collision-free arm motion) the carry arm waits at a rest
pose that clears every obstacle of the scene, and the folder says why nothing moves.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from app.ui.context import Room
from app.ui.controls import ORDER_PLAYBACK, SPEED_RANGE, set_value, show_number, wire_number

if TYPE_CHECKING:
    from app.motion.certify import Certificate
    from app.motion.collision import CollisionModel
    from app.motion.kinematics import Arm
    from app.motion.trajectory import Trajectory
    from app.planning.planner import Plan
    from app.ui.context import Context
    from app.ui.state import Outcome

PLAYBACK_HZ = 30.0
SLIDER_EVERY = 3
"""Move the time slider every 3rd playback frame (10 Hz): enough to follow, less traffic."""
REST_CLEARANCE_M = 0.03
"""Whole-arm clearance a rest pose needs: clearly apart from every obstacle, not grazing."""
REST_STATE = "rest"
"""The SRDF group state of the carry arm the rest pose is chosen closest to (the upper
arm straight up from the rail beam in front of the box, the forearm folded back down
beside it, away from the box); its rail value, if any, is not used."""
REST_STEP_DEG = 4.0
"""Resolution of the search for a clear rest pose."""


@dataclass(frozen=True)
class RestPose:
    """Where the carry arm waits when there is no trajectory to play."""

    q: np.ndarray | None
    """(4,) carry joints (rail m, shoulder, elbow, wrist rad), or None when no pose of
    the search clears every obstacle by REST_CLEARANCE_M (the arm is then hidden)."""
    clearance_m: float
    """Whole-arm clearance of ``q`` to the scene's obstacles, metres (nan without q)."""


def rest_pose(model: CollisionModel) -> RestPose:
    """The pose closest to the arm's REST_STATE whose whole robot clearance (obstacles, the
    robot's static parts and the arm itself, as the planner checks it) is at least
    REST_CLEARANCE_M, at the model's rail position.

    Shoulder, elbow and wrist are searched on a REST_STEP_DEG grid inside their joint
    limits (the cup need not be level at rest), nearest first, in batches: the first
    clear batch ends the search.
    """
    from app.motion.collision import clearance
    from app.motion.kinematics import rail_for_plane

    arm = model.arm
    axes = [
        np.radians(np.arange(math.ceil(lo), hi, REST_STEP_DEG))
        for lo, hi in zip(np.degrees(arm.lower[1:]), np.degrees(arm.upper[1:]), strict=True)
    ]
    S, E, W = (a.ravel() for a in np.meshgrid(*axes, indexing="ij"))
    Q = np.stack([np.full(S.shape, rail_for_plane(arm, model.plane_y_m)), S, E, W], axis=-1)
    rest = arm.model.group_state(arm.group, REST_STATE)
    home = np.array([rest[n] for n in arm.joint_names[1:]])
    order = np.argsort((S - home[0]) ** 2 + (E - home[1]) ** 2 + (W - home[2]) ** 2, kind="stable")
    for lo in range(0, len(order), 2048):
        batch = order[lo : lo + 2048]
        c = clearance(model, Q[batch])
        ok = np.flatnonzero(np.nan_to_num(c, nan=-1.0) >= REST_CLEARANCE_M)
        if len(ok):
            return RestPose(Q[batch[ok[0]]].copy(), float(c[ok[0]]))
    return RestPose(None, math.nan)


@dataclass
class PlaybackHandles:
    """The Playback folder."""

    motion: viser.GuiMarkdownHandle
    """What the arm does: the trajectory's duration, or why it does not move."""
    play: viser.GuiButtonHandle
    time_s: viser.GuiSliderHandle[float]
    speed: viser.GuiSliderHandle[float]
    loop: viser.GuiCheckboxHandle


def build_playback(gui: viser.GuiApi) -> PlaybackHandles:
    with gui.add_folder("Playback", order=ORDER_PLAYBACK):
        motion = gui.add_markdown("")
        play = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
        time_s = gui.add_slider("Time (s)", min=0.0, max=1.0, step=0.01, initial_value=0.0)
        speed = gui.add_slider(
            "Speed", min=SPEED_RANGE[0], max=SPEED_RANGE[1], step=0.1, initial_value=1.0
        )
        loop = gui.add_checkbox("Loop", initial_value=True)
    return PlaybackHandles(motion, play, time_s, speed, loop)


class Playback(Room):
    """Play, pause, scrub and loop the current trajectory. ``start()``, then ``stop()``."""

    def __init__(
        self,
        ctx: Context,
        autoplay: bool = True,
        on_pose: Callable[[float], None] = lambda t_s: None,
    ) -> None:
        """``on_pose``: told each playback time the arm is posed at (the held part
        follows it)."""
        self.ctx = ctx
        self._on_pose = on_pose
        self.handles: PlaybackHandles | None = None
        self.traj: Trajectory | None = None
        """The trajectory being played, or None (no plan, or no arm trajectory)."""
        self.t_s = 0.0
        """Playback time, seconds from the trajectory's start."""
        self.playing = autoplay
        """The user's play / pause choice (the button), kept across replans."""
        self.speed = 1.0
        """Playback speed, a factor of real time (the speed slider's value in force)."""
        self.certificate: Certificate | None = None
        """The 3-D check of the trajectory being played (None until it is done)."""
        self.rest: RestPose | None = None
        """The rest pose for the current scene (made on first use per scene)."""
        self._rest_key: CollisionModel | None = None
        self.why_still: tuple[str, str] = ("planning...", "the first plan is being computed")
        """Why the arm does not move while it rests: (a few words for the label beside
        the arm, a sentence for the Playback folder)."""
        self._note: viser.LabelHandle | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._thread = threading.Thread(target=self._loop, name="narrowspace-playback", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)

    def _handles(self) -> PlaybackHandles:
        assert self.handles is not None, "playback before the GUI was built"
        return self.handles

    def build(self, gui: viser.GuiApi) -> None:
        ctx = self.ctx
        h = self.handles = build_playback(gui)
        h.play.on_click(lambda e: self.toggle())

        @h.time_s.on_update
        def _(event: viser.GuiEvent[viser.GuiSliderHandle[float]]) -> None:
            if ctx.is_quiet():
                return
            with ctx.lock:
                self._on_time(event.target.value, event.client)

        wire_number(
            ctx, h.speed, "playback speed", self.set_speed, SPEED_RANGE, restore=self.show_speed
        )

    def reset(self) -> None:
        self.set_trajectory(None, ("planning...", "the scene's first plan is being computed"))

    def show(self, outcome: Outcome, refines: Plan | None) -> None:
        p = outcome.plan
        if p is None:
            self.set_trajectory(None, ("no path", f"no path ({outcome.error})"))
            return
        # A plan served from the caches can bring the trajectory being played: playback
        # then goes on. A refined plan's motion changes only when the 3-D check refused it.
        before = self.traj if refines is None else refines.trajectory
        if p.trajectory is not before or (refines is None and p.trajectory is None):
            self.set_trajectory(p.trajectory, self.still_because(p))
        self.certificate = p.certificate
        self.show_closest()

    def option_changed(self, option: str) -> None:
        if option == "closest":
            self.show_closest()

    def still_because(self, p: Plan) -> tuple[str, str] | None:
        """(a few words, a sentence): why a plan has no arm motion to play (None when
        it has one)."""
        if p.trajectory is not None:
            return None
        if not self.ctx.robot_ok:
            return "no robot", self.ctx.robot_note or "the robot model is not loaded"
        if not p.scene.search.arm_constraints:
            return "the arm cannot follow this path", (
                "arm constraints are off, so only the cup's cell path is planned (the "
                f"paper's setting), and {p.trajectory_error}"
            )
        return "no arm trajectory", p.trajectory_error or "no arm trajectory"

    def _on_time(self, v: Any, client: viser.ClientHandle | None) -> None:
        """The time slider: scrub; a typed time outside the motion shows its nearest end,
        and says so once the typing pauses."""
        t = float(v)
        shown = self.scrub(t)
        if shown is None or abs(shown - t) < 0.005:
            return

        def review(_: object) -> None:
            traj = self.traj
            if traj is None:
                return
            self.ctx.notify(
                client,
                "Time clamped",
                f"{t:g} s is outside the motion (0 to {float(traj.duration_s):.2f} s); "
                f"showing {self.t_s:.2f} s",
                "yellow",
            )
            with self.ctx.quiet():
                set_value(self._handles().time_s, round(self.t_s, 2))

        self.ctx.entries.accepted("playback time", t, client, review)

    def _show_play_button(self) -> None:
        """The button offers what a click does: Pause while playing, Play otherwise."""
        play = self._handles().play
        play.label = "Pause" if self.playing else "Play"
        play.icon = viser.Icon.PLAYER_PAUSE if self.playing else viser.Icon.PLAYER_PLAY
        play.disabled = self.traj is None

    def _show_status(self) -> None:
        h = self._handles()
        if self.traj is not None:
            t = self.traj
            h.motion.content = f"arm trajectory {float(t.duration_s):.2f} s, elbow {t.branch}"
            return
        where = (
            "waits at a rest pose outside every obstacle"
            if self.rest is not None and self.rest.q is not None
            else "is hidden: no pose of it clears this scene's obstacles"
        )
        h.motion.content = f"**No arm motion**: {self.why_still[1]}. The carry arm {where}."

    def _show_note(self, q: np.ndarray | None) -> None:
        """The label beside the resting arm (hidden while a trajectory plays)."""
        ctx = self.ctx
        if q is None or ctx.view is None or ctx.view.urdf_vis is None:
            if self._note is not None:
                self._note.visible = False
            return
        from app.motion.kinematics import fk_planar

        elbow = fk_planar(ctx.planner.robot, q)[1, :2]
        position = (float(elbow[0]), float(ctx.scene.plane_y_m) - 0.05, float(elbow[1]) + 0.06)
        text = f"arm at rest: {self.why_still[0]}"
        if self._note is None:
            self._note = ctx.server.scene.add_label(
                "/rest_note", text, position=position, anchor="bottom-center"
            )
        else:
            self._note.text = text
            self._note.position = position
            self._note.visible = True

    def set_trajectory(
        self, traj: Trajectory | None, why_still: tuple[str, str] | None = None
    ) -> None:
        """Called inside publish: play the new trajectory, or rest and say ``why_still``.

        The play / pause state stays as the user left it; the time keeps its fraction of
        the duration (paused: the new path is shown at the scrubbed point).
        """
        h = self._handles()
        old = self.traj
        fraction = 0.0
        if old is not None and float(old.duration_s) > 0:
            fraction = min(1.0, self.t_s / float(old.duration_s))
        if traj is not old:
            self.certificate = None  # the new motion's check is still to come
        self.traj = traj
        if why_still:
            self.why_still = why_still
        dur = float(traj.duration_s) if traj is not None else 0.0
        self.t_s = fraction * dur
        with self.ctx.quiet():
            h.time_s.max = math.ceil(100 * dur) / 100 if traj is not None else 0.01
            set_value(h.time_s, round(self.t_s, 2) if traj is not None else 0.0)
        h.time_s.disabled = traj is None
        self._show_play_button()
        self._show_status()
        if traj is not None:
            self.show_pose(self.t_s)
        else:
            self.show_rest_pose()
            self.show_closest()

    def toggle(self) -> None:
        """The Play/Pause button; playing again from the end starts over."""
        with self.ctx.lock:
            if self.traj is None:
                return
            self.playing = not self.playing
            if self.playing and self.t_s >= float(self.traj.duration_s):
                self.t_s = 0.0
            self._show_play_button()

    def scrub(self, t_s: float) -> float | None:
        """The time slider: pause and show the pose at ``t_s`` (clipped to the motion).
        Returns the time shown, None without a trajectory."""
        with self.ctx.lock:
            if self.traj is None:
                return None
            self.playing = False
            self.t_s = float(np.clip(t_s, 0.0, float(self.traj.duration_s)))
            self._show_play_button()
            with self.ctx.server.atomic():
                self.show_pose(self.t_s)
            return self.t_s

    def set_speed(self, speed: float) -> str | None:
        """The speed slider: playback speed (a factor of real time, > 0); the reason
        when refused."""
        if not speed > 0:
            return f"playback speed: must be a number > 0, got {speed:g}"
        self.speed = float(speed)
        return None

    def show_speed(self) -> None:
        """Put the speed in force back into its slider (after a refused value)."""
        with self.ctx.quiet():
            show_number(self._handles().speed, self.speed, SPEED_RANGE)

    def rest_for_scene(self) -> RestPose | None:
        """The rest pose of the app's current scene (computed once per obstacle set)."""
        ctx = self.ctx
        if not ctx.robot_ok:
            return None
        model = ctx.planner.collision_model(ctx.scene)
        if model is not self._rest_key:  # the planner keeps one model per geometry
            self.rest = rest_pose(model)
            self._rest_key = model
        return self.rest

    def show_rest_pose(self, why_still: tuple[str, str] | None = None) -> None:
        """Carry arm at its rest pose (weld arm parked); hidden if no pose is clear."""
        view = self.ctx.view
        if why_still:
            self.why_still = why_still
        if view is None or view.urdf_vis is None or not self.ctx.robot_ok:
            return
        if self.ctx.compiling:  # the rest pose's search waits for the kernels
            view.urdf_vis.show_visual = False
            self._show_note(None)
            return
        rest = self.rest_for_scene()
        if rest is None:
            return
        view.urdf_vis.show_visual = rest.q is not None
        if rest.q is not None:
            self._pose(rest.q)
        self._show_note(rest.q)
        if self.handles is not None and self.traj is None:
            self._show_status()

    def _pose(self, q: np.ndarray) -> None:
        view = self.ctx.view
        assert view is not None and view.urdf_vis is not None
        names = view.urdf_vis.get_actuated_joint_names()
        robot: Arm = self.ctx.planner.robot
        if tuple(robot.urdf_joint_order) == tuple(names):
            cfg = robot.full_cfg(q)  # weld arm parked
        else:
            cfg = np.zeros(len(names))
            index = {n: i for i, n in enumerate(names)}
            for k, n in enumerate(robot.joint_names):
                if n in index:
                    cfg[index[n]] = q[k]
        view.set_robot_cfg(cfg)

    def show_pose(self, t_s: float) -> None:
        """Pose the robot drawing at time ``t_s`` of the trajectory (joints interpolated)."""
        traj, view = self.traj, self.ctx.view
        if traj is None or view is None or view.urdf_vis is None:
            return
        times = np.asarray(traj.times_s)
        q = np.array(
            [np.interp(t_s, times, traj.positions[:, k]) for k in range(len(traj.joint_names))]
        )
        view.urdf_vis.show_visual = True
        self._pose(q)
        self._on_pose(t_s)
        if self._note is not None and self._note.visible:
            self._note.visible = False
        self.show_closest(t_s)

    def show_closest(self, t_s: float | None = None) -> None:
        """The 3-D check's closest pair at time ``t_s`` of the motion (the certificate's
        nearest sample), drawn when the View folder asks for it."""
        view = self.ctx.view
        if view is None or self.handles is None:
            return
        cert = self.certificate
        shown = self.ctx.showing("closest")
        if cert is None or self.traj is None or not shown or not cert.samples:
            view.show_closest(None)
            return
        t = self.t_s if t_s is None else t_s
        s = int(np.clip(np.searchsorted(cert.time_s, t), 0, cert.samples - 1))
        k = int(cert.sample_pair[s])
        if k < 0:
            view.show_closest(None)
            return
        a, b = cert.pair_names[k]
        view.show_closest(cert.points_m[s], f"{cert.clearance_m[s] * 1000:.1f} mm {a} – {b}")

    def _loop(self) -> None:
        period = 1.0 / PLAYBACK_HZ
        frame = 0
        next_t = time.perf_counter()
        while not self._stop.is_set():
            next_t += period
            delay = next_t - time.perf_counter()
            if delay > 0:
                self._stop.wait(delay)
            else:
                next_t = time.perf_counter()  # fell behind: do not try to catch up
            with self.ctx.lock:
                traj, h = self.traj, self.handles
                if traj is None or not self.playing or h is None:
                    continue
                dur = float(traj.duration_s)
                self.t_s += period * self.speed
                if self.t_s > dur:
                    if h.loop.value:
                        self.t_s = 0.0 if dur <= 0 else self.t_s % dur
                    else:
                        self.t_s = dur
                        self.playing = False
                        self._show_play_button()
                frame += 1
                with self.ctx.server.atomic():
                    self.show_pose(self.t_s)
                    if frame % SLIDER_EVERY == 0 or not self.playing:
                        with self.ctx.quiet():
                            set_value(h.time_s, round(self.t_s, 2))
