"""The SRDF beside a URDF: which link pairs need no check, the planning groups and
their named poses, read as MoveIt writes them.

:func:`read_srdf` is the one SRDF reader; :func:`app.motion.robot.load_robot_model`
calls it with what it read of the URDF (links, and the two links of each joint), so
every name the SRDF uses is checked against the URDF here, one line per
problem naming the element.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass

from app.errors import RobotError


@dataclass(frozen=True)
class JointLink:
    """What the SRDF reader needs of one URDF joint: the links it joins."""

    parent: str
    child: str


@dataclass(frozen=True)
class PlanningGroup:
    """One SRDF ``<group>``: a serial chain of joints and the tool link at its end."""

    name: str
    joints: tuple[str, ...]
    """Every joint of the chain from its base link to its tip, fixed ones included, in
    chain order (a ``<chain>``'s path through the tree, or the ``<joint>`` list)."""
    base_link: str
    """The link the chain starts from."""
    tip_link: str
    """The chain's last link."""
    tool_link: str
    """The link whose frame the group's tasks move: an ``<end_effector>``'s parent link
    when one names this group as its parent group, else the tip."""


@dataclass(frozen=True)
class GroupState:
    """One SRDF ``<group_state>``: a named pose of a group's joints."""

    group: str
    name: str
    values: tuple[tuple[str, float], ...]
    """(joint name, value in rad or m) for each joint the state sets, in file order."""


@dataclass(frozen=True)
class Srdf:
    """What an SRDF says about a robot."""

    disabled_pairs: dict[frozenset[str], str]
    """{link a, link b} -> the reason ("Adjacent", "Never", ...) for every pair whose
    collisions the SRDF disables."""
    groups: dict[str, PlanningGroup]
    """Planning groups by name, in file order."""
    group_states: tuple[GroupState, ...]
    """Named poses, in file order."""


def read_srdf(path: str, links: set[str], joints: Mapping[str, JointLink]) -> Srdf:
    """Read the SRDF at ``path`` for a URDF with these links and joints (name ->
    :class:`JointLink`); raises RobotError (one line naming the element) on a file that
    does not parse or names what the URDF lacks."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        first = (str(exc).splitlines() or [""])[0]
        raise RobotError(f"{path}: cannot parse SRDF ({type(exc).__name__}: {first})") from exc
    disabled: dict[frozenset[str], str] = {}
    for el in root.iter("disable_collisions"):
        a, b = el.get("link1"), el.get("link2")
        for name in (a, b):
            if name not in links:
                raise RobotError(f"{path}: disable_collisions names unknown link {name!r}")
        assert a is not None and b is not None
        disabled[frozenset((a, b))] = el.get("reason", "")
    groups = {}
    for el in root.findall("group"):
        g = _group(el, path, links, joints)
        groups[g.name] = g
    for el in root.findall("end_effector"):
        parent, link = el.get("parent_group"), el.get("parent_link")
        if parent not in groups or link not in links:
            raise RobotError(
                f"{path}: end_effector {el.get('name')!r} needs parent_group (one of "
                f"{', '.join(groups) or 'none'}) and parent_link (a URDF link)"
            )
        g = groups[str(parent)]
        groups[g.name] = PlanningGroup(g.name, g.joints, g.base_link, g.tip_link, str(link))
    states = tuple(_group_state(el, path, groups, joints) for el in root.findall("group_state"))
    return Srdf(disabled, groups, states)


def _group(
    el: ET.Element, path: str, links: set[str], joints: Mapping[str, JointLink]
) -> PlanningGroup:
    name = el.get("name")
    if not name:
        raise RobotError(f"{path}: a <group> needs a name")
    where = f"{path}: group {name}"
    chains = el.findall("chain")
    listed = [str(j.get("name")) for j in el.findall("joint")]
    if len(chains) + bool(listed) != 1:
        raise RobotError(f"{where}: needs one <chain base_link tip_link> or a <joint> list")
    chain: list[str] = []
    if chains:
        base, tip = chains[0].get("base_link"), chains[0].get("tip_link")
        for end in (base, tip):
            if end not in links:
                raise RobotError(f"{where}: chain names unknown link {end!r}")
        parent_joint = {j.child: jn for jn, j in joints.items()}
        link = str(tip)
        while link != base:
            if link not in parent_joint:
                raise RobotError(f"{where}: link {tip!r} does not descend from {base!r}")
            chain.append(parent_joint[link])
            link = joints[parent_joint[link]].parent
        chain.reverse()
    else:
        unknown = [n for n in listed if n not in joints]
        if unknown:
            raise RobotError(f"{where}: names unknown joint {unknown[0]!r}")
        for a, b in zip(listed[:-1], listed[1:], strict=True):
            if joints[b].parent != joints[a].child:
                raise RobotError(f"{where}: joint {b} does not follow {a}")
        chain = listed
    if not chain:
        raise RobotError(f"{where}: the chain has no joint")
    tip_link = joints[chain[-1]].child
    return PlanningGroup(str(name), tuple(chain), joints[chain[0]].parent, tip_link, tip_link)


def _group_state(
    el: ET.Element, path: str, groups: dict[str, PlanningGroup], joints: Mapping[str, JointLink]
) -> GroupState:
    name, group = el.get("name"), el.get("group")
    if not name or group not in groups:
        raise RobotError(
            f"{path}: group_state {name!r} needs a name and a group (one of "
            f"{', '.join(groups) or 'none'}), got group={group!r}"
        )
    where = f"{path}: group_state {name} of {group}"
    values = []
    for j in el.findall("joint"):
        jname, text = str(j.get("name")), j.get("value")
        if jname not in groups[str(group)].joints:
            raise RobotError(f"{where}: joint {jname!r} is not a joint of {group}")
        try:
            v = float(str(text))
        except ValueError:
            raise RobotError(f"{where}: joint {jname} value={text!r} is not a number") from None
        if not math.isfinite(v):
            raise RobotError(f"{where}: joint {jname} value={text!r} is not a finite number")
        values.append((jname, v))
    return GroupState(str(group), str(name), tuple(values))
