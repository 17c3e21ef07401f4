"""The arms of the robot as the planner moves them: a job's ``arm:`` word read as an SRDF
planning group, and the :class:`~app.motion.kinematics.Arm` of a
:class:`~app.scene.moving.MovingArm` request (its tool angle, the other arm's held pose).

Every name comes from the robot description: the groups, their joints, the park states.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

from app.errors import RobotError
from app.scene.moving import MovingArm

if TYPE_CHECKING:
    from app.motion.kinematics import Arm
    from app.motion.robot import RobotModel

GROUP_SUFFIX = "_arm"
"""A job may name a group without it: ``weld`` is the ``weld_arm`` group."""


def group_named(model: RobotModel, word: str) -> str:
    """The planning group a job's ``arm:`` value names (the group itself, or it without
    ``_arm``); raises RobotError listing the valid words."""
    if word in model.groups:
        return word
    if word + GROUP_SUFFIX in model.groups:
        return word + GROUP_SUFFIX
    valid = ", ".join(
        g[: -len(GROUP_SUFFIX)] if g.endswith(GROUP_SUFFIX) else g for g in model.groups
    )
    raise RobotError(f"arm {word!r} is no planning group of the robot; valid: {valid}")


def arm_word(group: str) -> str:
    """How a job and the CLI name a group: ``weld`` for ``weld_arm``."""
    return group[: -len(GROUP_SUFFIX)] if group.endswith(GROUP_SUFFIX) else group


def arm_words(arm: Arm) -> str:
    """``carry arm`` / ``weld arm``: how messages name an arm (its group, in words)."""
    return arm.group.replace("_", " ")


def moving_arm(carry: Arm, request: MovingArm) -> Arm:
    """The arm ``request`` moves, read from the description ``carry`` came from: its
    group (``""``: ``carry`` itself), tool angle, and the other groups' joints held at
    ``request.others_q`` (each joint given must belong to another group and lie within
    its limits; a group left out stays parked). Raises RobotError naming the joint."""
    from app.motion.kinematics import arm_of

    model = carry.model
    group = carry.group if request.group == "" else group_named(model, request.group)
    arm = carry if group == carry.group else arm_of(model, group)
    if request.tool_angle_rad != arm.tool_angle_rad:
        arm = arm.with_tool_angle(request.tool_angle_rad)
    others = request.others
    if others is not None:
        held = dict(arm.parked_q)
        for name, v in others.items():
            if name not in held:
                raise RobotError(
                    f"joint {name!r} is not a joint of another group than {arm.group} "
                    f"(those are {', '.join(arm.parked_q)})"
                )
            lim = model.joints[name].limit
            lo = lim.lower if lim is not None and lim.lower is not None else -math.inf
            hi = lim.upper if lim is not None and lim.upper is not None else math.inf
            if not lo - 1e-9 <= v <= hi + 1e-9:
                raise RobotError(f"joint {name} held at {v:g} is outside [{lo:g}, {hi:g}]")
            held[name] = float(v)
        arm = dataclasses.replace(arm, parked_q=held)
    return arm
