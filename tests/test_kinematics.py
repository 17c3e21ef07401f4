"""Carry-arm kinematics: URDF loading, FK against yourdfpy, closed-form IK."""

from __future__ import annotations

import logging
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yourdfpy
from hypothesis import given, settings
from hypothesis import strategies as st

from app.errors import IkError, RobotError
from app.motion.kinematics import (
    BRANCHES,
    IK_OUT_OF_REACH,
    cup_xyz,
    fk,
    fk_planar,
    ik,
    ik_one,
    load_robot,
)
from app.motion.robot import default_urdf_path

PLANE_X = (0.05, 1.05)
PLANE_Z = (0.10, 1.00)


@pytest.fixture(scope="module")
def urdf(arm):
    return yourdfpy.URDF.load(arm.urdf_path, load_meshes=False)


def test_urdf_loads_with_meshes_and_no_warnings(arm, caplog):
    """The built-in URDF loads in yourdfpy (meshes too) without any warning."""
    path = default_urdf_path()
    with caplog.at_level(logging.DEBUG):
        u = yourdfpy.URDF.load(path)
    bad = [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert not bad, [r.getMessage() for r in bad]
    assert set(arm.joint_names) | set(arm.parked_q) <= set(u.actuated_joint_names)
    # Every visual mesh was found (a dropped mesh leaves an empty scene geometry).
    assert len(u.scene.geometry) >= 10
    for j in u.actuated_joint_names:
        lim = u.joint_map[j].limit
        assert lim.lower < lim.upper and lim.velocity > 0 and lim.effort > 0


def test_default_path_is_repo_robot_folder():
    assert Path(default_urdf_path()).name == "narrowspace_robot.urdf"
    assert Path(default_urdf_path()).is_file()


def test_fk_matches_yourdfpy_on_random_configurations(arm, urdf):
    """Our vectorized FK equals yourdfpy's to 1e-9 for every carry link."""
    rng = np.random.default_rng(1)
    qs = rng.uniform(arm.lower, arm.upper, size=(50, 4))
    ours = fk(arm, qs)
    for i, q in enumerate(qs):
        urdf.update_cfg(arm.full_cfg(q))
        for name in arm.link_names:
            np.testing.assert_allclose(ours[name][i], urdf.get_transform(name), atol=1e-9)
    # Planar FK agrees with the 3-D one.
    pl = fk_planar(arm, qs)
    np.testing.assert_allclose(pl[:, 3, :2], ours["carry_cup"][:, [0, 2], 3], atol=1e-12)
    np.testing.assert_allclose(cup_xyz(arm, qs), ours["carry_cup"][:, :3, 3], atol=1e-12)


def test_the_robot_description_reads_the_urdf_as_yourdfpy_does(arm, urdf):
    """Our reader (no mesh library) and yourdfpy agree: the actuated joints in the same
    order, every joint's limits, and every link's pose for random whole-robot
    configurations (the weld arm moving too)."""
    model = arm.model
    assert model.actuated_joint_names == tuple(urdf.actuated_joint_names)
    for name, j in model.joints.items():
        y = urdf.joint_map[name]
        assert (j.type, j.parent, j.child) == (y.type, y.parent, y.child)
        np.testing.assert_allclose(j.origin, y.origin if y.origin is not None else np.eye(4))
        if j.limit is not None:
            assert (j.limit.lower, j.limit.upper, j.limit.velocity) == (
                y.limit.lower,
                y.limit.upper,
                y.limit.velocity,
            )
    rng = np.random.default_rng(2)
    lo = np.array([model.joints[n].limit.lower for n in model.actuated_joint_names])
    hi = np.array([model.joints[n].limit.upper for n in model.actuated_joint_names])
    cfgs = rng.uniform(lo, hi, size=(20, len(lo)))
    many = model.link_poses_many(cfgs)
    for i, cfg in enumerate(cfgs):
        urdf.update_cfg(cfg)
        ours = model.link_poses(cfg)
        for link in model.links:
            np.testing.assert_allclose(ours[link], urdf.get_transform(link), atol=1e-12)
            np.testing.assert_array_equal(many[link][i], ours[link])


def test_limits_come_from_urdf(arm, urdf):
    for k, name in enumerate(arm.joint_names):
        lim = urdf.joint_map[name].limit
        assert arm.lower[k] == lim.lower and arm.upper[k] == lim.upper
        assert arm.velocity[k] == lim.velocity and arm.effort[k] == lim.effort


def test_whole_planning_plane_reachable_with_cup_level(arm):
    """Every point of the default scene's plane (edges included) has an IK solution."""
    xs = np.linspace(*PLANE_X, 41)
    zs = np.linspace(*PLANE_Z, 41)
    grid = np.stack(np.meshgrid(xs, zs, indexing="ij"), axis=-1)
    sol = ik(arm, grid, 0.0)
    assert sol.valid.any(axis=0).all()


@settings(max_examples=200, deadline=None)
@given(
    x=st.floats(*PLANE_X),
    z=st.floats(*PLANE_Z),
    rail=st.floats(-0.5, 0.5),
    branch=st.sampled_from(BRANCHES),
)
def test_ik_round_trip(arm, x, z, rail, branch):
    """IK then FK returns the cup position, with the cup facing straight down."""
    sol = ik(arm, np.array([x, z]), rail)
    b = BRANCHES.index(branch)
    if not sol.valid[b]:
        return
    q = sol.q[b]
    assert np.all(q >= arm.lower - 1e-12) and np.all(q <= arm.upper + 1e-12)
    T = fk(arm, q)["carry_cup"]
    np.testing.assert_allclose(T[:3, 3], [x, rail, z], atol=1e-9)
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, -1.0], atol=1e-9)
    # The branch is what its name says: elbow above / below the shoulder-wrist line.
    pl = fk_planar(arm, q)
    s, e, w = pl[0, :2], pl[1, :2], pl[2, :2]
    cross = (w - s)[0] * (e - s)[1] - (w - s)[1] * (e - s)[0]
    assert cross >= -1e-12 if branch == "up" else cross <= 1e-12


def test_ik_grid_is_vectorized(arm):
    grid = np.zeros((7, 5, 2)) + [0.6, 0.5]
    sol = ik(arm, grid, 0.0)
    assert sol.q.shape == (2, 7, 5, 4) and sol.valid.shape == (2, 7, 5)


def test_unreachable_point_raises_with_reason(arm):
    far = (5.0, 0.5)
    with pytest.raises(IkError, match="out of reach"):
        ik_one(arm, far, 0.0)
    assert ik(arm, np.array(far), 0.0).reason[0] == IK_OUT_OF_REACH


def test_joint_limit_reason(arm, tmp_path):
    """A tightened wrist limit makes a reachable point fail with 'wrist joint limit'."""
    q = ik_one(arm, (0.6, 0.5), 0.0, "up")
    src = Path(arm.urdf_path).read_text()
    lo = f'lower="{arm.lower[3]:.4f}" upper="{arm.upper[3]:.4f}" velocity="3.0"'
    assert lo in src
    w = q[3]
    new = f'lower="{w + 0.1:.4f}" upper="{w + 0.2:.4f}" velocity="3.0"'
    p = tmp_path / "robot.urdf"
    p.write_text(src.replace(lo, new, 1))  # the carry wrist (the weld wrist comes later)
    shutil.copy(Path(arm.urdf_path).with_suffix(".srdf"), p.with_suffix(".srdf"))
    arm2 = load_robot(str(p))
    with pytest.raises(IkError, match="wrist joint limit"):
        ik_one(arm2, (0.6, 0.5), 0.0, "up")
    # Rail outside its limits.
    with pytest.raises(IkError, match="rail joint limit"):
        ik_one(arm, (0.6, 0.5), 5.0, "up")


def test_missing_file_raises_robot_error(tmp_path):
    with pytest.raises(RobotError, match="not found"):
        load_robot(str(tmp_path / "nope.urdf"))


def test_broken_and_incomplete_urdf_raise_robot_error(arm, tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(RobotError, match="bad.urdf"):
        load_robot(str(bad))
    src = Path(arm.urdf_path).read_text()
    p = tmp_path / "prismatic_elbow.urdf"
    p.write_text(
        src.replace('name="carry_elbow" type="revolute"', 'name="carry_elbow" type="prismatic"')
    )
    with pytest.raises(
        RobotError,
        match="no SRDF beside it .prismatic_elbow.srdf. to define <group name='carry_arm'>",
    ):
        load_robot(str(p))  # the arm is a group of the SRDF, and there is none beside it
    p2 = p.with_name("prismatic_elbow_2.urdf")  # a new path: a file is read once per process
    shutil.copy(p, p2)
    shutil.copy(Path(arm.urdf_path).with_suffix(".srdf"), p2.with_suffix(".srdf"))
    with pytest.raises(RobotError, match="carry_elbow must be revolute"):
        load_robot(str(p2))


def test_loads_from_copy_elsewhere(arm, tmp_path):
    """A URDF copied elsewhere (with its meshes) loads and gives the same arm."""
    d = tmp_path / "r"
    shutil.copytree(Path(arm.urdf_path).parent, d, ignore=shutil.ignore_patterns("*.py"))
    arm2 = load_robot(str(d / "narrowspace_robot.urdf"))
    assert math.isclose(arm2.upper_arm_m, arm.upper_arm_m)
    np.testing.assert_allclose(arm2.cup_offset_xz_m, arm.cup_offset_xz_m)


def test_renders_in_viser_urdf(arm, caplog):
    """The URDF (meshes included) loads into viser's ViserUrdf and takes a configuration."""
    import viser
    from viser.extras import ViserUrdf

    server = viser.ViserServer(host="127.0.0.1", port=18765, verbose=False)
    try:
        with caplog.at_level(logging.WARNING):
            u = yourdfpy.URDF.load(arm.urdf_path)
            vis = ViserUrdf(server, u, root_node_name="/robot")
            vis.update_cfg(arm.full_cfg(ik_one(arm, (0.8, 0.25), 0.0, "up")))
        assert not [r for r in caplog.records if r.levelno >= logging.WARNING]
        assert len(vis.get_actuated_joint_names()) == 8
    finally:
        server.stop()


@settings(max_examples=60, deadline=None)
@given(
    group=st.sampled_from(["carry_arm", "weld_arm"]),
    angle=st.floats(-1.3, 1.3),
    u=st.lists(st.floats(0.0, 1.0), min_size=4, max_size=4),
)
def test_ik_holds_any_tool_angle_against_yourdfpy(group, angle, u):
    """Either arm's closed-form IK, with its tool held at a random angle, puts the tool
    frame where it was asked with its +z turned that far from straight down towards +x,
    as yourdfpy's FK of the whole robot sees it."""
    from app.motion.arm import arm_of

    base = load_robot()
    held = arm_of(base.model, group).with_tool_angle(angle)
    q = held.lower + np.array(u) * (held.upper - held.lower)
    target = fk(held, q)[held.link_names[4]][:3, 3]
    sol = ik(held, target[[0, 2]], float(target[1]))
    model = _urdf_cache(held.urdf_path)
    for b in range(2):
        if not sol.valid[b]:
            continue
        model.update_cfg(dict(zip(held.urdf_joint_order, held.full_cfg(sol.q[b]), strict=True)))
        T = model.get_transform(held.link_names[4], "base_link")
        np.testing.assert_allclose(T[:3, 3], target, atol=1e-9)
        assert math.isclose(math.atan2(T[0, 2], -T[2, 2]), angle, abs_tol=1e-9)


_URDFS: dict[str, yourdfpy.URDF] = {}


def _urdf_cache(path: str) -> yourdfpy.URDF:
    if path not in _URDFS:
        _URDFS[path] = yourdfpy.URDF.load(path, load_meshes=False)
    return _URDFS[path]
