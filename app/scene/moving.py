"""Which arm a planned scene moves: a planning group of the robot, the angle its tool is
held at in the plane, and the pose every other arm holds meanwhile.

Set by a job's step (:mod:`app.planning.task`), never by a scene file: a plain scene
moves the robot's carry arm with its cup level and the other arm at its park state. It
is a field of the :class:`~app.scene.Scene`, so every cache key of the planner (a scene
with some fields blanked) tells two arms, two tool angles or two held poses apart.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MovingArm:
    """The moving planning group and how the robot's other joints are held."""

    group: str = ""
    """The SRDF planning group that moves (``""``: the robot's carry arm)."""
    tool_angle_rad: float = 0.0
    """The tool's +z turned from straight down towards +x by this much (0: the carry
    arm's level cup, the weld gun straight down)."""
    branch: str | None = None
    """The elbow branch (``up`` / ``down``) the arm must stay on, as a job's step that
    starts where the last one ended is (None: the planner picks one)."""
    others_q: tuple[tuple[str, float], ...] | None = None
    """(joint name, value in m or rad) of every other group's joints, held while this
    one moves (the pose they ended the step before in); None: each at its SRDF park
    state."""

    @property
    def others(self) -> dict[str, float] | None:
        """``others_q`` as joint name -> value (None: the park states)."""
        return None if self.others_q is None else dict(self.others_q)
