"""Write the robot's visual meshes (robot/meshes/*.stl) with trimesh.

Dimensions come from robot/narrowspace_robot.urdf (joint origins and collision radii),
so the URDF stays the one source of truth: edit the URDF, then rerun

    /work/venv/bin/python robot/make_meshes.py
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
URDF = HERE / "narrowspace_robot.urdf"
OUT = HERE / "meshes"


def _floats(s: str) -> np.ndarray:
    return np.array([float(v) for v in s.split()])


def _joint_xyz(root: ET.Element, name: str) -> np.ndarray:
    j = root.find(f"joint[@name='{name}']")
    assert j is not None, name
    o = j.find("origin")
    return _floats(o.get("xyz", "0 0 0")) if o is not None else np.zeros(3)


def _collision_radius(root: ET.Element, link: str, tag: str = "cylinder") -> float:
    lk = root.find(f"link[@name='{link}']")
    assert lk is not None, link
    g = lk.find(f"collision/geometry/{tag}")
    assert g is not None, (link, tag)
    return float(g.get("radius"))


def _bar(length: float, radius: float, joint_radius: float) -> trimesh.Trimesh:
    """A link along +x from 0 to length: a tube with round joint housings at both ends."""
    tube = trimesh.creation.cylinder(radius=radius * 0.85, height=length, sections=32)
    tube.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0]))
    tube.apply_translation([length / 2, 0, 0])
    parts = [tube]
    for x in (0.0, length):
        hub = trimesh.creation.cylinder(radius=joint_radius, height=2.2 * radius, sections=32)
        # Hubs are cylinders along y, the joint axis.
        hub.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0]))
        hub.apply_translation([x, 0, 0])
        parts.append(hub)
    return trimesh.util.concatenate(parts)


def _cyl_between(p0: np.ndarray, p1: np.ndarray, radius: float) -> trimesh.Trimesh:
    d = np.asarray(p1, float) - np.asarray(p0, float)
    length = float(np.linalg.norm(d))
    c = trimesh.creation.cylinder(radius=radius, height=length, sections=24)
    T = trimesh.geometry.align_vectors([0, 0, 1], d / length)
    c.apply_transform(T)
    c.apply_translation((np.asarray(p0) + np.asarray(p1)) / 2)
    return c


def main() -> None:
    root = ET.parse(URDF).getroot()
    OUT.mkdir(exist_ok=True)
    rail_xyz = _joint_xyz(root, "carry_rail")
    meshes: dict[str, trimesh.Trimesh] = {}

    # Base: the rail beam along y at the shoulder axis, on two legs outside the box depth.
    beam_r = _collision_radius(root, "base_link")
    beam_len = float(root.find("link[@name='base_link']/collision/geometry/cylinder").get("length"))
    y_lo, y_hi = 0.3 - beam_len / 2, 0.3 + beam_len / 2
    parts = [
        _cyl_between([rail_xyz[0], y_lo, rail_xyz[2]], [rail_xyz[0], y_hi, rail_xyz[2]], beam_r)
    ]
    for y in (y_lo + 0.05, y_hi - 0.05):
        leg = trimesh.creation.box(extents=[0.08, 0.08, rail_xyz[2] + 0.4])
        leg.apply_translation([rail_xyz[0] - 0.12, y, (rail_xyz[2] - 0.4) / 2])
        arm_ = trimesh.creation.box(extents=[0.16, 0.06, 0.06])
        arm_.apply_translation([rail_xyz[0] - 0.06, y, rail_xyz[2]])
        parts += [leg, arm_]
    meshes["base"] = trimesh.util.concatenate(parts)

    # Carriage: a collar around the beam.
    collar = trimesh.creation.annulus(r_min=beam_r * 1.02, r_max=0.07, height=0.10, sections=48)
    collar.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0]))
    meshes["carriage"] = collar

    for arm in ("carry", "weld"):
        L1 = _joint_xyz(root, f"{arm}_elbow")[0]
        L2 = _joint_xyz(root, f"{arm}_wrist")[0]
        r1 = _collision_radius(root, f"{arm}_upper_arm")
        r2 = _collision_radius(root, f"{arm}_forearm")
        meshes[f"{arm}_upper_arm"] = _bar(L1, r1, r1 * 1.25)
        meshes[f"{arm}_forearm"] = _bar(L2, r2, r2 * 1.25)

    # Carry tool: a slanted shaft from the wrist axis to the top of the cup.
    cup = _joint_xyz(root, "carry_cup_joint")
    r3 = _collision_radius(root, "carry_wrist_link")
    cup_h = 2 * _collision_radius(root, "carry_cup")
    top = cup + np.array([0, 0, cup_h])
    meshes["carry_tool"] = trimesh.util.concatenate(
        [_cyl_between([0, 0, 0], top, r3 * 0.9), trimesh.creation.icosphere(2, r3 * 1.3)]
    )
    # Suction cup in its own frame (+z points down, out of the cup): a bellows of
    # stacked frustums, face at z = 0, body towards -z (up in the world).
    cup_len = float(root.find("link[@name='carry_cup']/collision/geometry/cylinder").get("length"))
    cup_r = cup_len / 2 + cup_h / 2
    rings = []
    for k, (r, h) in enumerate([(cup_r, 0.3), (cup_r * 0.7, 0.3), (cup_r * 0.45, 0.4)]):
        z0 = -cup_h * (0.0 if k == 0 else (0.3 if k == 1 else 0.6))
        c = trimesh.creation.cylinder(radius=r, height=cup_h * h, sections=32)
        c.apply_translation([0, 0, z0 - cup_h * h / 2])
        rings.append(c)
    meshes["suction_cup"] = trimesh.util.concatenate(rings)

    # Weld gun: a body and a bent nozzle.
    body = trimesh.creation.cylinder(radius=0.025, height=0.12, sections=24)
    body.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0]))
    body.apply_translation([0.06, 0, 0])
    nozzle = _cyl_between([0.12, 0, 0], [0.16, 0, -0.03], 0.008)
    meshes["weld_gun"] = trimesh.util.concatenate([body, nozzle])

    for name, m in meshes.items():
        m.export(OUT / f"{name}.stl")


if __name__ == "__main__":
    main()
