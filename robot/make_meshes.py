"""Write the robot's visual meshes (robot/meshes/*.stl) with trimesh.

Every mesh is drawn from the collision primitives of its link in
robot/narrowspace_robot.urdf, so the URDF stays the one source of truth and the drawn
robot is the checked one: each primitive is drawn as itself, 0.1 mm inside its
surface, except two that get a shape of their own inside the primitive (the carriage
collar is a ring around the rail beam, the suction cup a bellows). The URDF is read
with the app's reader (app/motion/robot.py); which link a mesh belongs to is the
URDF's visual. Edit the URDF, then rerun

    python robot/make_meshes.py                  # the built-in robot
    python robot/make_meshes.py --urdf other.urdf  # writes the meshes its visuals name
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import trimesh

from app.motion.robot import CollisionPrimitive, RobotModel, default_urdf_path, load_robot_model

INSET_M = 1e-4
"""Every drawn surface lies this far inside its collision primitive: STL stores float32
vertices (rounding up to ~1e-7 m at 2 m), which must not poke out of the primitive."""
COLLAR_CLEARANCE_M = 2e-3
"""Radial gap between the drawn collar ring and the rail beam it slides on."""

PARTS: dict[str, tuple[str, ...]] = {
    "carry_tool": ("tool_shaft",),
    "suction_cup": ("cup_body",),
}
"""Mesh file stem -> the collision primitives it draws, for a link with more than one
visual mesh (the URDF says which link a mesh belongs to; any other mesh draws all of
its link's primitives)."""
COLLAR, BEAM, BELLOWS = "collar", "rail_beam", "cup_body"
"""Primitives drawn as a shape of their own: a carriage's collar is a ring around the
root link's rail beam, the cup body a bellows."""


def _drawn(p: CollisionPrimitive) -> trimesh.Trimesh:
    """The primitive itself, INSET_M inside its surface, in the link frame."""
    if p.kind == "box":
        m = trimesh.creation.box(extents=np.asarray(p.size) - 2 * INSET_M)
    elif p.kind == "cylinder":
        r, length = p.size
        m = trimesh.creation.cylinder(
            radius=r - INSET_M, height=length - 2 * INSET_M, sections=_sections(r)
        )
    else:
        m = trimesh.creation.icosphere(subdivisions=3, radius=p.size[0] - INSET_M)
    m.apply_transform(p.T_link_shape)
    return m


def _sections(radius: float) -> int:
    # Round enough to look round at the viewer's usual distance; the beam is the biggest.
    return 48 if radius >= 0.035 else 32


def _collar(p: CollisionPrimitive, beam_radius: float) -> trimesh.Trimesh:
    """The carriage collar: a ring around the rail beam, inside the collar cylinder."""
    r, length = p.size
    m = trimesh.creation.annulus(
        r_min=beam_radius + COLLAR_CLEARANCE_M,
        r_max=r - INSET_M,
        height=length - 2 * INSET_M,
        sections=48,
    )
    m.apply_transform(p.T_link_shape)
    return m


def _bellows(p: CollisionPrimitive) -> trimesh.Trimesh:
    """The suction cup: a lip and two narrower folds stacked from the face (the
    cylinder's +z end, which is the cup frame's z = 0) up to the shaft."""
    r, length = p.size
    h = length - 2 * INSET_M
    z = 0.5 * length - INSET_M  # the face end of the stack
    rings = []
    for frac_r, frac_h in ((1.0, 0.3), (0.7, 0.3), (0.45, 0.4)):
        c = trimesh.creation.cylinder(radius=(r - INSET_M) * frac_r, height=h * frac_h, sections=32)
        c.apply_translation([0.0, 0.0, z - 0.5 * h * frac_h])
        z -= h * frac_h
        rings.append(c)
    m = trimesh.util.concatenate(rings)
    assert isinstance(m, trimesh.Trimesh)
    m.apply_transform(p.T_link_shape)
    return m


def mesh_links(model: RobotModel) -> dict[str, list[str]]:
    """Mesh file stem -> the links whose visuals draw it, in URDF order."""
    out: dict[str, list[str]] = {}
    for link, files in model.visual_meshes.items():
        for f in files:
            out.setdefault(Path(f).stem, []).append(link)
    return out


def build_meshes(model: RobotModel) -> dict[str, trimesh.Trimesh]:
    """Mesh file stem -> mesh in its link's frame, for every mesh the URDF draws."""
    beam = {p.name: p for p in model.collision[model.root]}[BEAM]
    meshes = {}
    for stem, links in mesh_links(model).items():
        # Links that share a mesh file (the two carriages) only fit it if their
        # primitives are the same.
        first = model.collision[links[0]]
        for other in links[1:]:
            prims = model.collision[other]
            assert [(p.name, p.kind) for p in prims] == [(p.name, p.kind) for p in first], stem
            assert all(
                np.allclose(a.T_link_shape, b.T_link_shape) and np.allclose(a.size, b.size)
                for a, b in zip(first, prims, strict=True)
            ), stem
        names = PARTS.get(stem)
        prims = [p for p in first if names is None or p.name in names]
        assert prims, (stem, links[0], names)
        parts = []
        for p in prims:
            if p.name == COLLAR:
                parts.append(_collar(p, float(beam.size[0])))
            elif p.name == BELLOWS:
                parts.append(_bellows(p))
            else:
                parts.append(_drawn(p))
        mesh = trimesh.util.concatenate(parts)
        assert isinstance(mesh, trimesh.Trimesh)
        meshes[stem] = mesh
    return meshes


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--urdf", type=Path, default=Path(default_urdf_path()),
                    help="robot URDF (default: the built-in one)")  # fmt: skip
    args = ap.parse_args(argv)
    model = load_robot_model(args.urdf)
    folder = Path(model.urdf_path).parent
    files = {Path(f).stem: folder / f for fs in model.visual_meshes.values() for f in fs}
    unknown = set(PARTS) - set(files)
    assert not unknown, f"PARTS names meshes the URDF does not draw: {sorted(unknown)}"
    for stem, mesh in build_meshes(model).items():
        files[stem].parent.mkdir(parents=True, exist_ok=True)
        mesh.export(files[stem])
    # Meshes of an older layout would ship unused.
    for out in {f.parent for f in files.values()}:
        for old in out.glob("*.stl"):
            if old not in files.values():
                old.unlink()


if __name__ == "__main__":
    main()
