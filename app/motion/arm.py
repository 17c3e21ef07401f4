"""An arm of the robot: one SRDF planning group read as a planar arm.

An arm is a planning group (:mod:`app.motion.srdf`) whose chain is a prismatic rail
joint (along world y) followed by three revolute joints (shoulder, elbow, wrist) whose
axes are parallel to the rail, then the tool link fixed to the wrist link; so the arm
moves in the x-z plane at y = rail position. :func:`arm_of` reads one such group into
a :class:`Arm` (``carry_arm``, the group the planner moves, through
:func:`load_robot`): joint names, link offsets, joint axes, limits and where the other
groups park all come from the URDF and its SRDF; nothing here repeats a dimension or a
name of the robot. Its kinematics are :mod:`app.motion.kinematics`.

Planar convention used internally: a pose in the working plane is (x, z, theta) with
theta measured counter-clockwise from +x towards +z. A rotation ``Ry(beta)`` about
world +y turns +x towards -z, i.e. it is a planar rotation by ``-beta``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from app.errors import RobotError
from app.motion.robot import Joint, RobotModel, load_robot_model

CARRY_GROUP = "carry_arm"
"""The SRDF planning group the planner moves (the paper's carry arm)."""
PARK_STATE = "park"
"""The SRDF group state where a group waits while another group moves."""

AXIS_TOL = 1e-9
"""How close to y (or to the x-z plane) a unit axis must be to count as exactly there."""


@dataclass(frozen=True, eq=False)
class Arm:
    """One arm (a planning group) as read from the robot description; the planner's is
    the carry arm. All lengths in metres, angles in rad."""

    model: RobotModel
    """The whole robot description this arm was read from (collision geometry, SRDF)."""
    urdf_path: str
    """The URDF this was read from (absolute path)."""
    group: str
    """The SRDF planning group this arm is."""
    joint_names: tuple[str, ...]
    """(4,) rail, shoulder, elbow, wrist, in chain order."""
    link_names: tuple[str, ...]
    """(5,) child links of the 4 joints, then the tool link (the cup)."""
    lower: np.ndarray
    """(4,) lower position limits (m for the rail, rad for the others)."""
    upper: np.ndarray
    """(4,) upper position limits."""
    velocity: np.ndarray
    """(4,) velocity limits (m/s, rad/s)."""
    effort: np.ndarray
    """(4,) effort limits (N, N m)."""
    T_base_rail0: np.ndarray
    """(4, 4) rail joint frame in the base (= world) frame at zero rail travel."""
    rail_axis: np.ndarray
    """(3,) unit rail axis in the rail joint frame."""
    T_joint_origins: np.ndarray
    """(4, 4, 4) origin transform of shoulder, elbow, wrist, cup joint (parent -> child)."""
    rot_axes: np.ndarray
    """(3, 3) unit axes of shoulder, elbow, wrist in their joint frames."""
    axis_sign: np.ndarray
    """(3,) +1 if a revolute joint turns its link counter-clockwise in the x-z plane."""
    origin_xz_m: np.ndarray
    """(4, 2) planar translation of the shoulder, elbow, wrist, cup joint origins."""
    origin_theta_rad: np.ndarray
    """(4,) planar rotation of those joint origins."""
    plane_y_offset_m: float
    """World y of the working plane at zero rail travel."""
    rail_sign: float
    """World-y direction of positive rail travel (+1 or -1)."""
    shoulder_xz_m: np.ndarray
    """(2,) shoulder axis position in the world x-z plane (does not move with the rail)."""
    upper_arm_m: float
    """Shoulder-to-elbow distance."""
    forearm_m: float
    """Elbow-to-wrist distance."""
    cup_offset_xz_m: np.ndarray
    """(2,) wrist-axis-to-tool-origin vector in the world plane with the tool held at
    ``tool_angle_rad`` (the cup level for the carry arm)."""
    theta_wrist_level_rad: float
    """Planar angle of the wrist link frame at which the tool is held at
    ``tool_angle_rad`` (for the carry arm at 0: the cup faces straight down)."""
    urdf_joint_order: tuple[str, ...]
    """Actuated joint names in yourdfpy's order (for full-robot configurations)."""
    parked_q: dict[str, float]
    """Joint -> value for the joints of every other planning group while this arm moves:
    each at its SRDF ``park`` state (the weld arm's, for the carry arm)."""
    theta_wrist_down_rad: float = 0.0
    """Planar angle of the wrist link frame at which the tool's +z points straight down
    (world -z): ``theta_wrist_level_rad`` at tool angle 0."""
    tool_angle_rad: float = 0.0
    """The angle the tool is held at in the plane: its +z turned counter-clockwise (from
    straight down towards +x) by this much. IK, the feasibility map and every sweep hold
    the tool at it; 0 is the carry arm's level cup."""

    def with_tool_angle(self, angle_rad: float) -> Arm:
        """This arm with its tool held at ``angle_rad`` from straight down (see
        ``tool_angle_rad``): the wrist angle and the tool offset the closed-form IK
        holds fixed turn with it."""
        theta = self.theta_wrist_down_rad + float(angle_rad)
        return replace(
            self,
            tool_angle_rad=float(angle_rad),
            theta_wrist_level_rad=theta,
            cup_offset_xz_m=_rot(theta) @ self.origin_xz_m[3],
        )

    def full_cfg(self, q_carry: np.ndarray) -> np.ndarray:
        """(len(urdf_joint_order),) whole-robot configuration: this arm's joints from
        ``q_carry`` (4,), the other groups parked, any other joint at 0."""
        q_carry = np.asarray(q_carry, dtype=float).reshape(4)
        values = dict(zip(self.joint_names, q_carry, strict=True))
        values.update(self.parked_q)
        return np.array([values.get(n, 0.0) for n in self.urdf_joint_order])


CarryArm = Arm
"""The class's name before either arm was planned: code written against it still
imports it (remove once nothing does)."""


def planar_pose(T: np.ndarray) -> tuple[float, float, float]:
    """(x, z, theta) of a transform that rotates only about y (theta counter-clockwise
    from +x towards +z): Ry(beta) = [[c, 0, s], [0, 1, 0], [-s, 0, c]] is a planar
    rotation by -beta."""
    return float(T[0, 3]), float(T[2, 3]), -math.atan2(T[0, 2], T[0, 0])


def _planar(T: np.ndarray, where: str, path: str) -> tuple[np.ndarray, float]:
    """:func:`planar_pose` of a URDF transform, refusing one that leaves the x-z plane."""
    if abs(T[1, 1] - 1.0) > 1e-9:
        raise RobotError(f"{path}: {where} rotates out of the x-z plane (only y rotations allowed)")
    x, z, theta = planar_pose(T)
    return np.array([x, z]), theta


def load_robot(urdf_path: str | None = None) -> Arm:
    """Read the carry arm from a URDF and its SRDF (None = the built-in one).

    Raises RobotError (one line naming the file) if a file is missing or broken, the
    SRDF has no ``carry_arm`` group, or its chain is not a rail along y followed by three
    revolute joints about y and a fixed tool link.
    """
    return carry_arm(load_robot_model(urdf_path))


def carry_arm(model: RobotModel) -> Arm:
    """The carry arm of a robot description (see :func:`load_robot`)."""
    return arm_of(model, CARRY_GROUP)


def arm_of(model: RobotModel, group: str) -> Arm:
    """The arm of planning group ``group`` of a robot description; raises RobotError
    naming what is wrong (see :func:`load_robot`)."""
    path = model.urdf_path
    g = model.group(group)
    chain = _arm_chain(model, group, path)
    rail, *revs, tool_joint = chain
    tool = tool_joint.child
    lower, upper, vel, eff = _limits(chain[:4], path)

    # Rail joint frame in the base frame: the base-to-parent transform times the origin.
    T_base_parent = model.link_poses()[rail.parent]
    T_rail0 = T_base_parent @ rail.origin
    rail_axis = np.asarray(rail.axis, dtype=float)
    rail_axis = rail_axis / np.linalg.norm(rail_axis)
    rail_world = T_rail0[:3, :3] @ rail_axis
    if abs(abs(rail_world[1]) - 1.0) > AXIS_TOL:
        raise RobotError(f"{path}: {rail.name} axis is not along world y")

    T_origins = np.stack([j.origin for j in chain[1:]])
    axes = np.stack([np.asarray(j.axis, dtype=float) / np.linalg.norm(j.axis) for j in revs])
    signs = []
    for j, a in zip(revs, axes, strict=True):
        if abs(abs(a[1]) - 1.0) > AXIS_TOL:
            raise RobotError(f"{path}: {j.name} axis is not parallel to the rail (y)")
        # Rotation by q about (0, a_y, 0) is Ry(a_y q), a planar rotation by -a_y q.
        signs.append(-float(np.sign(a[1])))

    xz0, th0 = _planar(T_rail0, f"{rail.name} origin", path)
    origin_xz, origin_th = [], []
    for j, T in zip(chain[1:4], T_origins[:3], strict=True):
        xz, th = _planar(T, f"{j.name} origin", path)
        origin_xz.append(xz)
        origin_th.append(th)
    # The tool frame may be flipped (the cup faces down); only its offset is planar.
    origin_xz.append(T_origins[3][[0, 2], 3])
    origin_th.append(0.0)
    origin_xz_a = np.array(origin_xz)
    origin_th_a = np.array(origin_th)
    # The rail frame's own planar pose is folded into the shoulder origin.
    shoulder_xz = xz0 + _rot(th0) @ origin_xz_a[0]
    y_offset = float(T_rail0[1, 3] + sum(T[1, 3] for T in T_origins))

    # Tool frame orientation relative to the wrist frame decides which wrist angle is
    # "level": the tool's approach axis (its +z) must point along world -z.
    v = T_origins[3][:3, 2]
    if abs(v[1]) > 1e-9:
        raise RobotError(f"{path}: {tool} z axis is not in the x-z plane")
    theta_level = -math.pi / 2 - math.atan2(v[2], v[0])
    cup_offset = _rot(theta_level) @ origin_xz_a[3]

    parked: dict[str, float] = {}
    for other in model.groups.values():
        if other.name != g.name and not set(other.joints) & set(g.joints):
            for name, v in model.group_state(other.name, PARK_STATE).items():
                # The parked arm is posed there in every check: it must be a pose it can take.
                lim = model.joints[name].limit
                lo = lim.lower if lim is not None and lim.lower is not None else -math.inf
                hi = lim.upper if lim is not None and lim.upper is not None else math.inf
                if not lo <= v <= hi:
                    raise RobotError(
                        f"{model.srdf_path}: group_state {PARK_STATE} of {other.name}: joint "
                        f"{name} value {v:g} is outside [{lo:g}, {hi:g}]"
                    )
                parked[name] = v

    return Arm(
        model=model,
        urdf_path=path,
        group=g.name,
        joint_names=tuple(j.name for j in (rail, *revs)),
        link_names=(*(j.child for j in (rail, *revs)), tool),
        lower=np.array(lower),
        upper=np.array(upper),
        velocity=np.array(vel),
        effort=np.array(eff),
        T_base_rail0=T_rail0,
        rail_axis=rail_axis,
        T_joint_origins=T_origins,
        rot_axes=axes,
        axis_sign=np.array(signs),
        origin_xz_m=origin_xz_a,
        origin_theta_rad=origin_th_a + np.array([th0, 0.0, 0.0, 0.0]),
        plane_y_offset_m=y_offset,
        rail_sign=float(np.sign(rail_world[1])),
        shoulder_xz_m=shoulder_xz,
        upper_arm_m=float(np.linalg.norm(origin_xz_a[1])),
        forearm_m=float(np.linalg.norm(origin_xz_a[2])),
        cup_offset_xz_m=cup_offset,
        theta_wrist_level_rad=theta_level,
        theta_wrist_down_rad=theta_level,
        urdf_joint_order=model.actuated_joint_names,
        parked_q=parked,
    )


def _arm_chain(model: RobotModel, group: str, path: str) -> list[Joint]:
    """The group's joints rail, shoulder, elbow, wrist, tool: fixed joints before the
    rail (folded into the rail's frame), then exactly these five; raises RobotError
    naming what is wrong."""
    joints = [model.joints[n] for n in model.group(group).joints]
    lead = 0
    while lead < len(joints) and joints[lead].type == "fixed":
        lead += 1
    chain = joints[lead:]
    want = "a prismatic rail, three revolute joints and a fixed tool joint"
    if len(chain) != 5:
        names = ", ".join(j.name for j in chain)
        raise RobotError(f"{path}: group {group} must be {want}, has {names}")
    rail, *revs, tool = chain
    if model.moving_joints(rail.parent):
        # The rail's frame is taken at the zero configuration: it must not move.
        raise RobotError(f"{path}: group {group} starts below a moving joint ({rail.parent})")
    if rail.type != "prismatic":
        raise RobotError(f"{path}: {rail.name} must be prismatic, is {rail.type}")
    for j in revs:
        if j.type not in ("revolute", "continuous"):
            raise RobotError(f"{path}: {j.name} must be revolute, is {j.type}")
    if tool.type != "fixed":
        raise RobotError(f"{path}: {tool.name} must be fixed (the tool on the wrist link)")
    return chain


def _limits(joints: list, path: str) -> tuple[list[float], list[float], list[float], list[float]]:
    """(lower, upper, velocity, effort) of each joint; raises RobotError if one lacks them."""
    lower, upper, vel, eff = [], [], [], []
    for j in joints:
        lim = j.limit
        if lim is None or lim.lower is None or lim.upper is None or not lim.velocity:
            raise RobotError(f"{path}: {j.name} lacks position/velocity limits")
        if not lim.lower < lim.upper:
            raise RobotError(f"{path}: {j.name} has lower limit >= upper limit")
        lower.append(float(lim.lower))
        upper.append(float(lim.upper))
        vel.append(float(lim.velocity))
        eff.append(float(lim.effort or 0.0))
    return lower, upper, vel, eff


def _rot(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])
