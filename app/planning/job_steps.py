"""A job's steps as the job planner reads them (:mod:`app.planning.job`): the scene's
task steps with their arm, goal, state, seam and rail position, whether a task needs
the job planner at all, and the error of a step saying which step it is."""

from __future__ import annotations

from dataclasses import dataclass

from app.errors import NarrowspaceError, RailError, SceneError
from app.scene import Scene
from app.scene.task import CARRY
from app.scene.weld import Seam


@dataclass(frozen=True)
class JobStep:
    """One task step as the job plans it."""

    index: int
    arm: str
    """The arm word or group as written (``carry``, ``weld``, ``weld_arm``)."""
    goal_xz_m: tuple[float, float] | None
    state: str | None
    """A named state of the arm (``goal: park``)."""
    weld: str | None
    """The seam's name."""
    rail_m: float | None
    then: str | None


def job_steps(scene: Scene) -> tuple[JobStep, ...]:
    """The scene's task steps read as job steps."""
    return tuple(
        JobStep(k, s.arm, s.goal_xz_m, s.goal_state, s.weld_seam, s.rail_m, s.then)
        for k, s in enumerate(scene.task)
    )


def is_job(scene: Scene) -> bool:
    """A task that needs the job planner: another arm, a rail move, a state or a weld."""
    return any(
        st.arm != CARRY or st.state or st.weld or st.rail_m is not None for st in job_steps(scene)
    )


def seam_named(scene: Scene, k: int, name: str) -> Seam:
    """The scene's seam of that name (parsing checked it exists)."""
    try:
        return scene.weld.seam(name)
    except KeyError:
        valid = ", ".join(s.name for s in scene.weld.seams) or "none"
        raise SceneError(f"task[{k}].weld", f"no seam named {name!r}; seams: {valid}") from None


def at_step(e: NarrowspaceError, st: JobStep) -> NarrowspaceError:
    """The error of a step, saying which step (a scene key of it, or its arm)."""
    if isinstance(e, SceneError):
        key = e.key if e.key.startswith("task[") else f"task[{st.index}]"
        return SceneError(key, e.reason)
    if isinstance(e, RailError):
        return RailError(e.group, f"task[{st.index}] ({st.arm}): {e.reason}", e.rail_m)
    out = type(e)(f"task[{st.index}] ({st.arm}): {e}")
    return out
