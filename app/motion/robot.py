"""The robot description: the URDF and its SRDF read once, shared by everything that computes.

:func:`load_robot_model` parses a URDF (and, beside it, the SRDF of the same stem) into
a :class:`RobotModel`: its joints (type, parent, child, origin, axis, limits), every
link's collision primitives with their poses, the link pairs the SRDF disables, and the
robot's identity as MoveIt keeps it in the SRDF: the planning groups (``<group>`` with
a ``<chain>`` or a list of ``<joint>`` elements; the tool link is the chain's tip, or an
``<end_effector>``'s parent link) and their named poses (``<group_state>``, e.g. where
an arm parks while the other works). :meth:`RobotModel.link_poses` is the forward
kinematics of the whole tree. No module outside the robot description names a joint
or a link. The carry
arm's kinematics (:mod:`app.motion.kinematics`), the in-plane collision model
(:mod:`app.motion.collision`) and the 3-D certificate (:mod:`app.motion.certify`) all start from
this one object, so no module repeats a dimension of the robot.

The reader is the standard library's XML parser: planning from the command line needs
no mesh library. Only the browser app draws the robot's meshes; for that
:meth:`RobotModel.visual_urdf` hands the same file to yourdfpy, the loader viser's
URDF view takes.
"""

from __future__ import annotations

import functools
import importlib.resources
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from app.errors import RobotError
from app.motion.srdf import GroupState, JointLink, PlanningGroup, read_srdf

if TYPE_CHECKING:
    import yourdfpy

URDF_NAME = "narrowspace_robot.urdf"
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


@dataclass(frozen=True, eq=False)
class CollisionPrimitive:
    """One ``<collision>`` element of a link: a URDF primitive and its pose in the link."""

    link: str
    """The link it belongs to."""
    name: str
    """The element's ``name`` attribute, or ``<link>#<k>`` when it has none."""
    kind: Literal["sphere", "cylinder", "box"]
    size: tuple[float, ...]
    """sphere: (radius,); cylinder: (radius, length) along its local z; box: (x, y, z)
    full edge lengths. Metres."""
    T_link_shape: np.ndarray
    """(4, 4) pose of the primitive in its link's frame."""


@dataclass(frozen=True)
class JointLimit:
    lower: float | None
    upper: float | None
    velocity: float | None
    effort: float | None


@dataclass(frozen=True, eq=False)
class Joint:
    """One ``<joint>``: parent link -> child link through origin, then the motion."""

    name: str
    type: str
    """One of JOINT_TYPES."""
    parent: str
    child: str
    origin: np.ndarray
    """(4, 4) pose of the joint frame in the parent link's frame."""
    axis: np.ndarray
    """(3,) unit axis in the joint frame (URDF's default (1, 0, 0))."""
    limit: JointLimit | None
    mimic: bool
    """True for a joint that follows another (not an actuated degree of freedom)."""

    def motion(self, q: float) -> np.ndarray:
        """(4, 4) transform of the joint at value q (rad or m) in its joint frame."""
        T = np.eye(4)
        if self.type in ("revolute", "continuous"):
            T[:3, :3] = _axis_rotation(self.axis, q)
        elif self.type == "prismatic":
            T[:3, 3] = self.axis * q
        return T


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A robot read from one URDF file (and its SRDF, when there is one)."""

    urdf_path: str
    """Absolute path of the URDF."""
    name: str
    """The robot's name."""
    joints: dict[str, Joint]
    """Joint name -> joint, in file order."""
    links: tuple[str, ...]
    """Every link name, in file order."""
    root: str
    """The link no joint has as child (the base)."""
    collision: dict[str, tuple[CollisionPrimitive, ...]]
    """Link name -> its collision primitives, in file order (links without any: empty)."""
    srdf_path: str | None
    """The SRDF beside the URDF (same stem, ``.srdf``), or None when there is none."""
    disabled_pairs: dict[frozenset[str], str]
    """{link a, link b} -> the SRDF's reason ("Adjacent", "Never", ...) for every pair
    whose collisions the SRDF disables."""
    groups: dict[str, PlanningGroup]
    """The SRDF's planning groups by name, in file order (empty without an SRDF)."""
    group_states: tuple[GroupState, ...]
    """The SRDF's named poses, in file order."""
    visual_meshes: dict[str, tuple[str, ...]]
    """Link name -> the mesh file names its ``<visual>`` elements draw, as written (a
    path relative to the URDF's folder), for links that draw any."""

    def group(self, name: str) -> PlanningGroup:
        """The planning group ``name``; raises RobotError naming the groups there are."""
        if self.srdf_path is None:
            srdf = Path(self.urdf_path).with_suffix(".srdf").name
            raise RobotError(
                f"{self.urdf_path}: no SRDF beside it ({srdf}) to define <group name={name!r}>"
            )
        if name not in self.groups:
            have = ", ".join(self.groups) or "none"
            raise RobotError(f"{self.srdf_path}: no <group name={name!r}> (groups: {have})")
        return self.groups[name]

    def group_state(self, group: str, name: str) -> dict[str, float]:
        """Joint -> value of the named pose ``name`` of ``group``; raises RobotError
        naming the states the group has."""
        for st in self.group_states:
            if st.group == group and st.name == name:
                return dict(st.values)
        have = ", ".join(st.name for st in self.group_states if st.group == group) or "none"
        raise RobotError(
            f"{self.srdf_path}: no <group_state name={name!r} group={group!r}> (its states: {have})"
        )

    @property
    def actuated_joint_names(self) -> tuple[str, ...]:
        """Joints that move and follow no other, in file order (yourdfpy's order: the
        order of a whole-robot configuration)."""
        return tuple(j.name for j in self.joints.values() if j.type != "fixed" and not j.mimic)

    def link_poses(self, cfg: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """World (= root) pose (4, 4) of every link for a whole-robot configuration
        ``cfg`` in the order of :attr:`actuated_joint_names` (None: all zero)."""
        values = np.zeros(len(self.actuated_joint_names)) if cfg is None else cfg
        return _link_poses(self, tuple(float(v) for v in values))

    def link_poses_many(self, cfgs: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`link_poses` of many configurations at once: cfgs (n, dof) in the order
        of :attr:`actuated_joint_names` -> {link: (n, 4, 4)} (the same products)."""
        cfgs = np.atleast_2d(np.asarray(cfgs, dtype=float))
        index = {name: k for k, name in enumerate(self.actuated_joint_names)}
        by_parent: dict[str, list[Joint]] = {}
        for j in self.joints.values():
            by_parent.setdefault(j.parent, []).append(j)
        poses = {self.root: np.broadcast_to(np.eye(4), (len(cfgs), 4, 4))}
        stack = [self.root]
        while stack:
            link = stack.pop()
            for j in by_parent.get(link, ()):
                q = cfgs[:, index[j.name]] if j.name in index else np.zeros(len(cfgs))
                poses[j.child] = poses[link] @ j.origin @ _motions(j, q)
                stack.append(j.child)
        return poses

    def moving_joints(self, link: str) -> tuple[str, ...]:
        """The actuated joints between the root and ``link``, root first."""
        parent = {j.child: j for j in self.joints.values()}
        out = []
        while link in parent:
            j = parent[link]
            if j.type != "fixed" and not j.mimic:
                out.append(j.name)
            link = j.parent
        return tuple(reversed(out))

    def collision_checked(self, a: str, b: str) -> bool:
        """True if collisions between links ``a`` and ``b`` must be checked."""
        return a != b and frozenset((a, b)) not in self.disabled_pairs

    def visual_urdf(self) -> yourdfpy.URDF:
        """The same file loaded with its visual and collision meshes by yourdfpy, for
        drawing it in the browser (mesh paths resolve against the URDF's folder)."""
        import logging

        import yourdfpy

        # yourdfpy logs what it cannot load instead of raising; this file was read once
        # already, so its messages would only repeat what load_robot_model checked.
        logger = logging.getLogger("yourdfpy")
        old = logger.level
        logger.setLevel(logging.CRITICAL)
        try:
            return yourdfpy.URDF.load(
                self.urdf_path, build_collision_scene_graph=True, load_collision_meshes=True
            )
        finally:
            logger.setLevel(old)


def default_urdf_path() -> str:
    """Absolute path of the built-in URDF (package data ``app.robot``)."""
    try:
        res = importlib.resources.files("app.robot") / URDF_NAME
        if res.is_file():
            return str(res)
    except ModuleNotFoundError:
        # Running from a source checkout that is not installed: app.robot only exists
        # through the package-dir mapping in pyproject.toml, so use the repo folder.
        pass
    return str(Path(__file__).resolve().parents[2] / "robot" / URDF_NAME)


def load_robot_model(urdf_path: str | Path | None = None) -> RobotModel:
    """Read a URDF (None = the built-in one) once per process; raises RobotError.

    The error is one line naming the file: missing, unreadable or not a URDF.
    """
    path = str(Path(urdf_path).resolve()) if urdf_path is not None else default_urdf_path()
    return _load(path)


@functools.lru_cache(maxsize=8)
def _load(path: str) -> RobotModel:
    if not Path(path).is_file():
        raise RobotError(f"{path}: URDF file not found")
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        first = (str(exc).splitlines() or [""])[0]  # the message must stay one line
        raise RobotError(f"{path}: cannot parse URDF ({type(exc).__name__}: {first})") from exc
    if root.tag != "robot":
        raise RobotError(
            f"{path}: cannot parse URDF (the root element is <{root.tag}>, not <robot>)"
        )
    links = tuple(str(el.get("name")) for el in root.findall("link"))
    if len(set(links)) != len(links) or None in [el.get("name") for el in root.findall("link")]:
        raise RobotError(f"{path}: cannot parse URDF (links must have distinct names)")
    joints = {}
    for el in root.findall("joint"):
        j = _joint(el, path)
        for end in (j.parent, j.child):
            if end not in links:
                raise RobotError(
                    f"{path}: joint {j.name} refers to link {end!r}, which is not defined"
                )
        joints[j.name] = j
    children = {j.child for j in joints.values()}
    roots = [name for name in links if name not in children]
    if len(roots) != 1 or len(children) != len(joints):
        raise RobotError(f"{path}: cannot parse URDF (the links do not form one tree)")
    collision = {el.get("name", ""): _primitives(el, path) for el in root.findall("link")}
    visuals = {
        str(el.get("name")): tuple(
            str(m.get("filename")) for m in el.iterfind("visual/geometry/mesh") if m.get("filename")
        )
        for el in root.findall("link")
    }
    srdf = Path(path).with_suffix(".srdf")
    srdf_path = str(srdf) if srdf.is_file() else None
    disabled: dict[frozenset[str], str] = {}
    groups: dict[str, PlanningGroup] = {}
    states: tuple[GroupState, ...] = ()
    if srdf_path is not None:
        ends = {j.name: JointLink(j.parent, j.child) for j in joints.values()}
        srdf_doc = read_srdf(srdf_path, set(links), ends)
        disabled, groups, states = srdf_doc.disabled_pairs, srdf_doc.groups, srdf_doc.group_states
    return RobotModel(
        path, str(root.get("name", "")), joints, links, roots[0], collision, srdf_path, disabled,
        groups, states, {k: v for k, v in visuals.items() if v},
    )  # fmt: skip


def _floats(text: str | None, n: int, default: tuple[float, ...], where: str) -> np.ndarray:
    if text is None:
        if not default:
            raise RobotError(f"{where}: missing")
        return np.array(default, dtype=float)
    try:
        v = np.array([float(s) for s in text.split()], dtype=float)
    except ValueError:
        raise RobotError(f"{where}: {text!r} is not {n} numbers") from None
    if len(v) != n or not np.isfinite(v).all():
        raise RobotError(f"{where}: {text!r} is not {n} finite numbers")
    return v


def _origin(el: ET.Element | None, where: str) -> np.ndarray:
    T = np.eye(4)
    if el is None:
        return T
    T[:3, 3] = _floats(el.get("xyz"), 3, (0.0, 0.0, 0.0), f"{where} origin xyz")
    T[:3, :3] = rpy_rotation(*_floats(el.get("rpy"), 3, (0.0, 0.0, 0.0), f"{where} origin rpy"))
    return T


def rpy_rotation(r: float, p: float, y: float) -> np.ndarray:
    """URDF's fixed-axis roll, pitch, yaw: Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))  # fmt: skip
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    C = 1.0 - c
    return np.array(
        [
            [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
            [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
            [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
        ]
    )


def _motions(joint: Joint, q: np.ndarray) -> np.ndarray:
    """(n, 4, 4) :meth:`Joint.motion` at each value of q (n,)."""
    T = np.broadcast_to(np.eye(4), (len(q), 4, 4)).copy()
    if joint.type in ("revolute", "continuous"):
        x, y, z = joint.axis
        c, s = np.cos(q), np.sin(q)
        C = 1.0 - c
        T[:, 0, 0], T[:, 0, 1], T[:, 0, 2] = c + x * x * C, x * y * C - z * s, x * z * C + y * s
        T[:, 1, 0], T[:, 1, 1], T[:, 1, 2] = y * x * C + z * s, c + y * y * C, y * z * C - x * s
        T[:, 2, 0], T[:, 2, 1], T[:, 2, 2] = z * x * C - y * s, z * y * C + x * s, c + z * z * C
    elif joint.type == "prismatic":
        T[:, :3, 3] = joint.axis[None, :] * q[:, None]
    return T


def _joint(el: ET.Element, path: str) -> Joint:
    name = el.get("name")
    jtype = el.get("type")
    where = f"{path}: joint {name}"
    if not name or jtype not in JOINT_TYPES:
        raise RobotError(
            f"{where}: needs a name and a type ({', '.join(JOINT_TYPES)}), got {jtype!r}"
        )
    parent, child = el.find("parent"), el.find("child")
    if parent is None or child is None or not parent.get("link") or not child.get("link"):
        raise RobotError(f"{where}: needs <parent link=...> and <child link=...>")
    axis_el = el.find("axis")
    axis_text = axis_el.get("xyz") if axis_el is not None else None
    axis = _floats(axis_text, 3, (1.0, 0.0, 0.0), f"{where} axis")
    norm = float(np.linalg.norm(axis))
    if norm == 0.0 and jtype in ("revolute", "continuous", "prismatic"):
        raise RobotError(f"{where}: the axis is zero")
    lim = el.find("limit")
    limit = None
    if lim is not None:

        def num(key: str) -> float | None:
            v = lim.get(key)
            if v is None:
                return None
            try:
                return float(v)
            except ValueError:
                raise RobotError(f"{where}: limit {key}={v!r} is not a number") from None

        limit = JointLimit(num("lower"), num("upper"), num("velocity"), num("effort"))
    return Joint(
        name, jtype, str(parent.get("link")), str(child.get("link")), _origin(el.find("origin"), where),
        axis / norm if norm else axis, limit, el.find("mimic") is not None,
    )  # fmt: skip


@functools.lru_cache(maxsize=32)
def _link_poses(model: RobotModel, cfg: tuple[float, ...]) -> dict[str, np.ndarray]:
    values = dict(zip(model.actuated_joint_names, cfg, strict=True))
    by_parent: dict[str, list[Joint]] = {}
    for j in model.joints.values():
        by_parent.setdefault(j.parent, []).append(j)
    poses = {model.root: np.eye(4)}
    stack = [model.root]
    while stack:
        link = stack.pop()
        for j in by_parent.get(link, ()):
            poses[j.child] = poses[link] @ j.origin @ j.motion(values.get(j.name, 0.0))
            stack.append(j.child)
    return poses


def _primitives(link: ET.Element, path: str) -> tuple[CollisionPrimitive, ...]:
    out = []
    lname = str(link.get("name"))
    for k, col in enumerate(link.findall("collision")):
        where = f"{path}: link {lname} collision {k}"
        T = _origin(col.find("origin"), where)
        name = col.get("name") or f"{lname}#{k}"
        g = col.find("geometry")
        size: tuple[float, ...]
        if g is None:
            continue
        if (e := g.find("sphere")) is not None:
            kind, size = "sphere", (float(_floats(e.get("radius"), 1, (), where)[0]),)
        elif (e := g.find("cylinder")) is not None:
            r = _floats(e.get("radius"), 1, (), where)[0]
            length = _floats(e.get("length"), 1, (), where)[0]
            kind, size = "cylinder", (float(r), float(length))
        elif (e := g.find("box")) is not None:
            kind, size = "box", tuple(float(v) for v in _floats(e.get("size"), 3, (), where))
        else:
            continue  # meshes are drawn, not checked: see the README's safety model
        out.append(CollisionPrimitive(lname, name, kind, size, T))  # type: ignore[arg-type]
    return tuple(out)
