"""The robot's identity is read from its description: planning groups, tool links and
named poses come from the SRDF (MoveIt's elements), joint and link names from the URDF,
and every problem with them is one line naming the element."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from app.errors import RobotError
from app.motion.kinematics import arm_of, fk, load_robot
from app.motion.robot import default_urdf_path, load_robot_model

URDF = Path(default_urdf_path())


def _copy(tmp_path: Path, srdf_edit=None, urdf_edit=None, name: str = "r") -> str:
    """A copy of the built-in URDF and SRDF (each edited by a str -> str function)."""
    urdf, srdf = URDF.read_text(), URDF.with_suffix(".srdf").read_text()
    p = tmp_path / f"{name}.urdf"
    p.write_text(urdf_edit(urdf) if urdf_edit else urdf)
    p.with_suffix(".srdf").write_text(srdf_edit(srdf) if srdf_edit else srdf)
    shutil.copytree(URDF.parent / "meshes", tmp_path / "meshes", dirs_exist_ok=True)
    return str(p)


def test_the_groups_are_the_srdfs_chains_in_chain_order():
    """Each <chain> becomes its path through the URDF tree, base first, fixed joints
    included; the tool link is the chain's tip."""
    model = load_robot_model()
    srdf = ET.parse(model.srdf_path).getroot()
    chains = {g.get("name"): g.find("chain") for g in srdf.iter("group")}
    assert set(model.groups) == set(chains) and model.groups
    parent = {j.child: j for j in model.joints.values()}
    for name, g in model.groups.items():
        c = chains[name]
        assert (g.base_link, g.tip_link, g.tool_link) == (
            c.get("base_link"), c.get("tip_link"), c.get("tip_link")
        )  # fmt: skip
        walked, link = [], g.tip_link
        while link != g.base_link:
            walked.append(parent[link].name)
            link = parent[link].parent
        assert g.joints == tuple(reversed(walked))


def test_the_carry_arm_is_built_from_its_group_and_the_others_park():
    """The arm's joints and links are its group's; full_cfg puts every other group at
    its SRDF park state, read from the file."""
    arm = load_robot()
    model = arm.model
    group = model.groups["carry_arm"]
    moving = [n for n in group.joints if model.joints[n].type != "fixed"]
    assert arm.joint_names == tuple(moving)
    assert arm.link_names == (*(model.joints[n].child for n in moving), group.tool_link)
    srdf = ET.parse(model.srdf_path).getroot()
    park = {
        j.get("name"): float(j.get("value"))
        for st in srdf.iter("group_state")
        if st.get("name") == "park" and st.get("group") != "carry_arm"
        for j in st.iter("joint")
    }
    assert park and arm.parked_q == park
    cfg = dict(zip(arm.urdf_joint_order, arm.full_cfg(np.array([0.1, 0.2, 0.3, 0.4])), strict=True))
    assert {n: cfg[n] for n in park} == park


def test_joint_names_flow_from_the_description(tmp_path):
    """Renamed joints and tool link in both files: the arm carries the new names."""

    def rename(text: str) -> str:
        return (
            text.replace('"carry_elbow"', '"carry_knee"')
            .replace('"carry_cup"', '"carry_gripper"')
            .replace('"carry_cup_joint"', '"carry_gripper_joint"')
        )

    arm = load_robot(_copy(tmp_path, rename, rename))
    assert arm.joint_names[2] == "carry_knee" and arm.link_names[-1] == "carry_gripper"
    q = np.array([0.2, 1.0, -1.5, 0.3])
    assert "carry_gripper" in fk(arm, q)
    np.testing.assert_allclose(fk(arm, q)["carry_gripper"], fk(load_robot(), q)["carry_cup"])


def test_an_end_effector_names_the_tool_link(tmp_path):
    """MoveIt's <end_effector parent_link parent_group> overrides the chain's tip."""
    add = '  <end_effector name="cup" parent_link="carry_cup" group="carry_arm" parent_group="carry_arm"/>\n</robot>'
    p = _copy(tmp_path, lambda s: s.replace("</robot>", add))
    assert load_robot_model(p).groups["carry_arm"].tool_link == "carry_cup"


def test_the_weld_arm_is_the_same_kind_of_arm(tmp_path):
    """arm_of reads any group of that shape: the weld arm has its own joints and tool,
    the carry arm waits at its park state, and its FK is the robot's. Without a park
    state for the carry arm the weld arm is refused, naming what is missing."""
    weld = arm_of(load_robot_model(), "weld_arm")
    assert weld.group == "weld_arm" and weld.link_names[-1] == "weld_tip"
    assert set(weld.parked_q) == {"carry_rail", "carry_shoulder", "carry_elbow", "carry_wrist"}
    rng = np.random.default_rng(7)
    for q in rng.uniform(weld.lower, weld.upper, size=(10, 4)):
        whole = weld.model.link_poses(weld.full_cfg(q))
        for link, T in fk(weld, q).items():
            np.testing.assert_allclose(T, whole[link], atol=1e-12)

    def unpark(s: str) -> str:
        start = s.index('  <group_state name="park" group="carry_arm">')
        return s[:start] + s[s.index("</group_state>", start) + len("</group_state>\n") :]

    with pytest.raises(RobotError, match="no <group_state name='park' group='carry_arm'>"):
        arm_of(load_robot_model(_copy(tmp_path, unpark)), "weld_arm")


@pytest.mark.parametrize(
    ("edit", "words"),
    [
        (lambda s: s.replace('tip_link="carry_cup"', 'tip_link="carry_hand"'),
         "group carry_arm: chain names unknown link 'carry_hand'"),
        (lambda s: s.replace('base_link="base_link" tip_link="carry_cup"',
                             'base_link="weld_carriage" tip_link="carry_cup"'),
         "group carry_arm: link 'carry_cup' does not descend from 'weld_carriage'"),
        (lambda s: s.replace('name="weld_elbow" value="-2.6"', 'name="weld_elbow" value="-9"'),
         "group_state park of weld_arm: joint weld_elbow value -9 is outside [-2.9, 2.9]"),
        (lambda s: s.replace('name="weld_elbow" value="-2.6"', 'name="carry_elbow" value="0"'),
         "joint 'carry_elbow' is not a joint of weld_arm"),
        (lambda s: s.replace('name="weld_elbow" value="-2.6"', 'name="weld_elbow" value="x"'),
         "joint weld_elbow value='x' is not a number"),
        (lambda s: s.replace('group="weld_arm"', 'group="weld_arms"'),
         "group_state 'park' needs a name and a group"),
        (lambda s: s.replace('<group_state name="park"', '<group_state name="waiting"'),
         "no <group_state name='park' group='weld_arm'> (its states: waiting)"),
        (lambda s: s.replace('<group name="carry_arm">', '<group name="carry">')
                    .replace('group="carry_arm"', 'group="carry"'),
         "no <group name='carry_arm'> (groups: carry, weld_arm)"),
    ],
)  # fmt: skip
def test_srdf_problems_are_one_line_naming_the_element(tmp_path, edit, words):
    with pytest.raises(RobotError) as info:
        load_robot(_copy(tmp_path, edit))
    msg = str(info.value)
    assert words in msg and "\n" not in msg, msg


def test_make_srdf_writes_the_groups_and_states_back_as_the_file_has_them():
    """The generator keeps the SRDF's groups and named poses: what it would write for
    them is in the file verbatim (so --check stays true after an edit to either)."""
    from app.robot import make_srdf
    from app.robot.self_collision import load_shapes

    shapes = load_shapes()
    written = make_srdf._groups_xml(shapes)
    text = Path(shapes.model.srdf_path).read_text()
    assert "\n".join(written) in text
    assert any("group_state" in line for line in written)


def test_the_generators_refuse_a_missing_urdf_in_one_line(tmp_path, capsys):
    from app.robot import make_srdf

    assert make_srdf.main(["--urdf", str(tmp_path / "none.urdf"), "--check"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("make_srdf: ") and "URDF file not found" in err and "\n" not in err


def test_make_meshes_with_urdf_writes_the_committed_meshes(tmp_path):
    """``make_meshes.py --urdf`` on a copy writes, beside it, the very files committed
    (its reader is the app's; which link draws a mesh is the URDF's visual)."""
    from app.robot import make_meshes

    p = tmp_path / "copy.urdf"
    shutil.copy(URDF, p)
    make_meshes.main(["--urdf", str(p)])
    committed = sorted((URDF.parent / "meshes").glob("*.stl"))
    assert [f.name for f in committed] == sorted(
        f.name for f in (tmp_path / "meshes").glob("*.stl")
    )
    for f in committed:
        assert (tmp_path / "meshes" / f.name).read_bytes() == f.read_bytes(), f.name
