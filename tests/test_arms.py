"""Either arm through the Planner: the moving group, its tool angle and the other arm's
held pose reach every cache, and the other arm is an obstacle where it is held."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from app.errors import RobotError
from app.motion.kinematics import fk
from app.planning.planner import Planner
from app.scene import Endpoint, load_scene
from app.scene.moving import MovingArm

WELD_30 = MovingArm("weld_arm", math.radians(30.0))


@pytest.fixture(scope="module")
def box():
    """The product box with a start and goal in front of it, where both arms reach."""
    sc = load_scene("scenes/product_box.yaml")
    return dataclasses.replace(sc, start=Endpoint((0.15, 0.40)), goal=Endpoint((0.25, 0.35)))


def _same_plan(a, b) -> None:
    assert np.array_equal(a.feasible, b.feasible)
    assert np.array_equal(a.search.path, b.search.path)
    assert np.array_equal(a.trajectory.positions, b.trajectory.positions)
    assert a.certificate.min_clearance_m == b.certificate.min_clearance_m
    assert a.certificate.pair == b.certificate.pair


def test_an_arm_or_tool_angle_change_never_reuses_a_stale_cache(box) -> None:
    """One planner asked carry, weld at 30 deg, weld at 0 deg, weld with the carry arm
    held elsewhere, then carry again gives each time what a fresh planner gives."""
    shared = Planner()
    carry_q = (("carry_rail", -0.55), ("carry_shoulder", 1.2), ("carry_elbow", 2.6))
    asks = [
        MovingArm(),
        WELD_30,
        MovingArm("weld_arm", 0.0),
        dataclasses.replace(WELD_30, others_q=carry_q),
        MovingArm(),
    ]
    seen = []
    carry_goal = load_scene("scenes/product_box.yaml").goal  # inside the box: carry only
    for m in asks:
        sc = dataclasses.replace(box, moving=m)
        if m.group == "":
            sc = dataclasses.replace(sc, goal=carry_goal)
        got = shared.plan(sc)
        want = Planner().plan(sc)
        _same_plan(got, want)
        assert got.trajectory.joint_names[0] == shared.arm(sc).joint_names[0]
        seen.append(got)
    # the asks really differ: the weld arm's own joints, another feasibility map
    assert seen[0].trajectory.joint_names != seen[1].trajectory.joint_names
    assert not np.array_equal(seen[1].feasible, seen[2].feasible)
    assert not np.array_equal(seen[1].trajectory.positions, seen[2].trajectory.positions)


def test_the_weld_arm_holds_its_gun_at_the_torch_angle_along_its_motion(box) -> None:
    """Every sample of a weld-arm motion planned at 30 deg has weld_tip's +z turned 30
    deg from straight down towards +x (yourdfpy-independent FK of the URDF chain)."""
    pl = Planner()
    sc = dataclasses.replace(box, moving=WELD_30)
    p = pl.plan(sc)
    arm = pl.arm(sc)
    assert p.certificate is not None and p.certificate.ok
    T = fk(arm, p.trajectory.positions)[arm.link_names[4]]
    z = T[:, :3, 2]
    angle = np.degrees(np.arctan2(z[:, 0], -z[:, 2]))
    assert np.allclose(angle, 30.0, atol=1e-6)
    assert np.allclose(T[:, 1, 3], sc.plane_y_m)


def test_the_held_arm_is_an_obstacle_where_it_is_held(box) -> None:
    """The collision model's and the certifier's static parts put the carry arm's links
    where others_q holds them, not at a hard-coded park."""
    pl = Planner()
    held = (("carry_rail", -0.45), ("carry_shoulder", 0.9), ("carry_elbow", 2.0))
    sc = dataclasses.replace(box, moving=dataclasses.replace(WELD_30, others_q=held))
    arm = pl.arm(sc)
    carry = pl.robot
    q = np.array([-0.45, 0.9, 2.0, arm.parked_q["carry_wrist"]])
    want = fk(carry, q)
    forearm = carry.link_names[2]
    model = pl.collision_model(sc)
    idx = [i for i, o in enumerate(model.owner) if o == forearm]
    assert idx and all(model.frame[i] == -1 for i in idx)
    # the forearm's static elements lie around its held pose's origin
    verts = np.concatenate(
        [model.verts[model.start[i] : model.start[i] + model.count[i]] for i in idx]
    )
    origin = want[forearm][[0, 2], 3]
    assert np.min(np.linalg.norm(verts - origin, axis=1)) < 0.2
    cert = pl.certifier(sc)
    posed = [
        (cert._static_pose[i], p.T_link) for i, p in enumerate(cert.parts) if p.link == forearm
    ]
    assert posed and all(np.allclose(T, want[forearm] @ T_link) for T, T_link in posed)
    # ... and the parked pose is somewhere else
    parked = fk(carry, np.array([-0.55, 1.5707963267948966, 2.792526803190927, 0.0]))
    assert not np.allclose(parked[forearm], want[forearm])


def test_an_unknown_group_or_held_joint_is_refused_naming_it(box) -> None:
    pl = Planner()
    with pytest.raises(RobotError, match="no planning group.*valid: carry, weld"):
        pl.plan(dataclasses.replace(box, moving=MovingArm("paint_arm")))
    with pytest.raises(RobotError, match="weld_rail"):
        pl.plan(
            dataclasses.replace(box, moving=MovingArm("weld_arm", others_q=(("weld_rail", 0.1),)))
        )
