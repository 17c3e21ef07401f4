"""Typed errors. Each carries a one-line message a user can act on.

The CLI turns any :class:`NarrowspaceError` into one line on stderr and exit code 2;
the browser app turns it into a notification and keeps the previous good state.
"""

from __future__ import annotations


class NarrowspaceError(Exception):
    """Base class of every error this package raises on purpose."""


class SceneError(NarrowspaceError, ValueError):
    """A scene document (or an override of one) is malformed.

    The message starts with the key path, e.g. ``obstacles[2].weight: must be ...``.
    """

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        self.reason = message
        super().__init__(f"{key}: {message}" if key else message)


class NoPathError(NarrowspaceError):
    """The search exhausted every reachable cell without reaching the goal."""


class RailError(NoPathError):
    """A move along the rail is refused: the rail position is outside the joint's
    limits, the carriages would come too close, no transfer pose is clear of what the
    slide passes, or the slide would come too close to something in 3-D.

    The message names the arm, the rail position and what it would meet, e.g.
    ``rail move of weld_arm from 0.80 to 0.00 m: weld_forearm would be 3 mm inside
    'back side' at rail 0.31 m``.
    """

    def __init__(self, group: str, message: str, rail_m: float | None = None) -> None:
        self.group = group
        self.reason = message
        self.rail_m = rail_m
        """Where along the rail the refusal happens (None: not one position)."""
        super().__init__(message)


class UsageError(NarrowspaceError, ValueError):
    """A command-line flag has a value the command cannot use.

    The message starts with the flag, e.g. ``--sizes: needs grid sizes >= 2, got '1'``.
    """

    def __init__(self, flag: str, message: str) -> None:
        self.flag = flag
        self.reason = message
        super().__init__(f"{flag}: {message}")


class IkError(NarrowspaceError):
    """A cup position has no joint solution (out of reach or outside a joint limit)."""


class TrajectoryError(NarrowspaceError):
    """A path has no motion that respects the joint velocity and acceleration limits."""


class SeamError(NarrowspaceError):
    """A weld seam the gun cannot follow: the message names the seam, the sample (its
    index and where the nozzle is) and why (reach, a joint limit, a joint velocity, a
    collision with what)."""


class RobotError(NarrowspaceError):
    """The URDF is missing, unreadable, or lacks the joints the planner needs."""


class ExportError(NarrowspaceError):
    """A trajectory file could not be written or does not validate when read back."""
