"""The planning worker: one thread plans the newest request; stale results are dropped.

GUI callbacks never plan. They validate the edited scene document and post it here
(:meth:`PlanWorker.request`); the worker takes the newest request, plans it, and calls
``publish`` only if no newer request arrived meanwhile (that one will publish instead).
``publish`` is where the app draws, inside ``server.atomic()``.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from app.errors import NarrowspaceError
from app.scene import Scene

if TYPE_CHECKING:
    from app.planning.planner import Plan

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Outcome:
    """What one planning request produced."""

    request_id: int
    """Increasing id of the request (the newest request has the largest id)."""
    scene: Scene
    """The scene that was planned."""
    plan: Plan | None
    """The plan, or None when planning failed."""
    error: str | None
    """One-line reason when planning failed (no path, IK failure, infeasible endpoint)."""
    publish_time_s: float = 0.0
    """Wall time of the previous ``publish`` call (filled in for diagnostics)."""
    internal: bool = False
    """True when planning raised an unexpected exception (a bug, not the user's input):
    the app keeps the previous plan on screen instead of showing "no path"."""
    compiled: int = 0
    """How many numba kernels were compiled while planning (a first run: they are cached
    afterwards), so that a slow plan can say why."""
    wall_s: float = 0.0
    """Wall time of planning this request, compiling included, seconds (what a first
    run's note reports: the plan's own time leaves the compiling out)."""


def compiled_kernels() -> int:
    """How many times the package's numba kernels have been compiled in this process
    (cache misses; a kernel read from numba's cache does not count)."""
    import sys

    try:
        from numba.core.registry import CPUDispatcher
    except ImportError:  # numba moved it: no count, no note
        return 0
    total = 0
    for name, module in list(sys.modules.items()):
        if not name.startswith("app.") or module is None:
            continue
        for obj in list(vars(module).values()):
            if isinstance(obj, CPUDispatcher):
                total += sum(obj.stats.cache_misses.values())
    return total


class PlanWorker:
    """A single background thread that plans the latest posted scene ("latest wins")."""

    def __init__(
        self,
        plan_fn: Callable[[Scene], Plan],
        publish: Callable[[Outcome], None],
        refine: Callable[[Plan], Plan] | None = None,
        name: str = "narrowspace-planner",
        show_every_s: float = 0.25,
    ) -> None:
        self._plan_fn = plan_fn
        self.show_every_s = show_every_s
        """A result superseded by a newer request is still published when nothing was
        published for this long: while a slider is dragged faster than plans finish,
        every result is superseded, and dropping them all froze the view until the
        drag stopped (seen at 20-100 changes/s with 75 ms plans)."""
        self._last_shown = time.monotonic()
        self._publish = publish
        self._refine = refine
        """Optional second step: plan -> a more complete plan (or the same object), run
        after the first publish unless a newer request is already waiting."""
        self._cond = threading.Condition()
        self._pending: tuple[int, Scene] | None = None
        self._busy = False
        self._stopped = False
        self._next_id = 0
        self.last_publish_s = 0.0
        """Wall time of the last ``publish`` call, seconds."""
        self.published = 0
        """How many outcomes were published."""
        self.dropped = 0
        """How many results were dropped because a newer request had arrived."""
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def request(self, scene: Scene) -> int:
        """Post a scene to plan; replaces any request not yet started. Never blocks."""
        with self._cond:
            self._next_id += 1
            self._pending = (self._next_id, scene)
            self._cond.notify_all()
            return self._next_id

    def superseded(self, request_id: int) -> bool:
        """A newer request than ``request_id`` has been posted (its result will follow)."""
        with self._cond:
            return self._next_id > request_id

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until nothing is pending or running (True) or the timeout passes."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._pending is not None or self._busy:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True

    def stop(self, timeout: float = 5.0) -> None:
        with self._cond:
            self._stopped = True
            self._pending = None
            self._cond.notify_all()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout)

    def _run(self) -> None:
        while True:
            with self._cond:
                while self._pending is None and not self._stopped:
                    self._cond.wait()
                if self._stopped:
                    return
                assert self._pending is not None
                request_id, scene = self._pending
                self._pending = None
                self._busy = True
            try:
                self._handle(request_id, scene)
            except Exception:  # the worker must survive any bug in one request
                logger.exception("planning worker: request %d failed", request_id)
            finally:
                with self._cond:
                    self._busy = False
                    self._cond.notify_all()

    def _handle(self, request_id: int, scene: Scene) -> None:
        plan: Plan | None = None
        error: str | None = None
        internal = False
        compiled = compiled_kernels()
        t0 = time.perf_counter()
        try:
            plan = self._plan_fn(scene)
        except NarrowspaceError as e:
            error = str(e)
        except Exception as e:  # a bug must show in the UI, not only in the log
            logger.exception("planning worker: request %d crashed", request_id)
            error = f"internal error: {type(e).__name__}: {e}"
            internal = True
        wall_s = time.perf_counter() - t0
        with self._cond:
            if self._stopped:
                return
            superseded = self._pending is not None
            if superseded and time.monotonic() - self._last_shown < self.show_every_s:
                # A newer request is waiting: its result supersedes this one.
                self.dropped += 1
                return
        compiled = compiled_kernels() - compiled
        self._timed_publish(
            Outcome(request_id, scene, plan, error, self.last_publish_s, internal, compiled, wall_s)
        )
        if self._refine is None or plan is None or superseded:
            return
        try:
            better = self._refine(plan)
        except Exception:  # keep the first result on screen
            logger.exception("planning worker: refining request %d failed", request_id)
            return
        with self._cond:
            if better is plan or self._pending is not None or self._stopped:
                return
        self._timed_publish(Outcome(request_id, scene, better, None, self.last_publish_s))

    def _timed_publish(self, out: Outcome) -> None:
        t0 = time.perf_counter()
        self._publish(out)
        self.last_publish_s = time.perf_counter() - t0
        self._last_shown = time.monotonic()
        self.published += 1
