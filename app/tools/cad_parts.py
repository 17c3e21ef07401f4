"""A CAD file's parts, their unit and where they go: what ``narrowspace import`` and the
browser's Load mesh both do with a file before it becomes obstacles.

- **Parts by name.** glTF / GLB nodes and OBJ objects (``o``) or groups (``g``) are one
  part each, by their names, touching or not; only a single unnamed mesh (an STL, a
  PLY, an OBJ without objects) is split into its connected pieces, "part 1", ...
- **The unit from the robot's scale.** A file has no unit. Read in metres, parts wider
  than twice the carry arm's reach cannot be a box this robot works in: they are read
  as millimetres; anything else as metres. Either way the note says the size read and
  how to override it.
- **Placement.** CAD parts are drawn at their own origin, usually far from where the arm
  works. :func:`place_front` moves them in front of the shoulder, inside the reach, where
  the built-in product box stands; :func:`in_working_area` says whether they are there
  already.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from app.errors import NarrowspaceError
from app.scene.meshfile import format_problem
from app.scene.shapes import rpy_matrix

if TYPE_CHECKING:
    from app.motion.kinematics import Arm

WORK_FRONT = 0.175
"""Where placed parts begin in front of the shoulder, as a fraction of the arm's reach
(0.31 m for the built-in robot: where the product box's front side stands)."""
WORK_FLOOR = 0.11
"""Where placed parts' bottom sits above the shoulder, as a fraction of the reach (0.20 m
for the built-in robot: the product box's bottom)."""
METRES_UP_TO = 2.0
"""Parts up to this many reaches across (in file units) are read as metres."""
_UNNAMED = re.compile(r"^(geometry_\d+|mesh_?\d*|part_?\d*|)$", re.IGNORECASE)
"""Names trimesh (or an exporter) gives a mesh that had none."""


@dataclass(frozen=True)
class Part:
    name: str
    vertices: np.ndarray
    """(n, 3) in the file's units, posed as the file places the part."""
    faces: np.ndarray


@dataclass(frozen=True)
class Placement:
    """A rigid pose for every part of a file (applied after the unit scale)."""

    xyz_m: tuple[float, float, float]
    """Translation, metres (the file's origin goes here)."""
    rpy_rad: tuple[float, float, float]
    """URDF roll-pitch-yaw about fixed x, y, z, radians (about the file's origin)."""
    moved_m: float
    """How far the parts' centre moved from where the file has it, metres."""

    def apply(self, vertices_m: np.ndarray) -> np.ndarray:
        """(n, 3) metres in the file's frame -> (n, 3) metres in the robot's base frame."""
        return vertices_m @ rpy_matrix(self.rpy_rad).T + np.asarray(self.xyz_m)


def read_parts(path: str | Path) -> list[Part]:
    """The parts of a mesh file (raises NarrowspaceError naming the file)."""
    import trimesh

    p = Path(path)
    if not p.is_file():
        raise NarrowspaceError(f"{p}: no such mesh file")
    problem = format_problem(p)
    if problem:
        raise NarrowspaceError(f"{p}: {problem}")
    suffix = p.suffix.lower()
    # OBJ: one geometry per object and group, not merged by material (trimesh's default
    # merges every object of one material into one mesh)
    kw: dict[str, Any] = {"split_objects": True, "split_groups": True, "group_material": False}
    try:
        loaded = trimesh.load_scene(str(p), **(kw if suffix == ".obj" else {}))
    except Exception as e:  # any loader failure means the file is not a mesh we can use
        first = (str(e).splitlines() or [type(e).__name__])[0]
        raise NarrowspaceError(f"{p}: cannot be read as a mesh ({first})") from None
    named: list[tuple[str, np.ndarray, np.ndarray]] = []
    for node in loaded.graph.nodes_geometry:
        T, geom = loaded.graph[node]
        mesh = loaded.geometry[geom]
        if isinstance(mesh, trimesh.Trimesh) and len(mesh.faces):
            v = trimesh.transform_points(mesh.vertices, T)
            name = "" if _unnamed(str(node), p, suffix) else str(node)
            named.append((name, v, np.asarray(mesh.faces)))
    if not named:
        raise NarrowspaceError(f"{p}: has no triangles")
    if len(named) == 1 and not named[0][0]:
        # a single unnamed mesh: its connected pieces are the parts
        whole = trimesh.Trimesh(named[0][1], named[0][2])  # merges repeated vertices
        comps = whole.split(only_watertight=False)
        if len(comps) == 1:  # one body: the file's name is its name
            return [Part(p.stem.replace("_", " "), named[0][1], named[0][2])]
        return [
            Part(f"part {k + 1}", np.asarray(c.vertices), np.asarray(c.faces))
            for k, c in enumerate(comps)
        ]
    parts = [Part(n, v, f) for n, v, f in named if n]
    parts.sort(key=lambda q: q.name)
    unnamed = [
        Part(f"part {k + 1}", v, f) for k, (n, v, f) in enumerate(x for x in named if not x[0])
    ]
    return parts + unnamed


def _unnamed(node: str, path: Path, suffix: str) -> bool:
    if suffix in (".stl", ".ply", ".off"):
        return True  # these formats name no parts (an ASCII STL's "solid x" is one body)
    return node in (path.name, path.stem) or bool(_UNNAMED.match(node))


def span_units(parts: list[Part]) -> float:
    """The largest extent of all the parts together, in the file's units."""
    allv = np.concatenate([q.vertices for q in parts])
    return max(float(np.ptp(allv, axis=0).max()), 1e-12)


def reach_m(arm: Arm) -> float:
    """Shoulder to wrist at full stretch, metres."""
    return float(arm.upper_arm_m + arm.forearm_m)


def guess_scale(parts: list[Part], reach: float) -> float:
    """Metres per file unit: 0.001 when the parts, read in metres, would be wider than
    :data:`METRES_UP_TO` reaches of the arm (no box this robot works in), else 1."""
    return 0.001 if span_units(parts) > METRES_UP_TO * reach else 1.0


def units_note(parts: list[Part], scale: float, reach: float, override: str) -> str:
    """What size the parts were read as, and how to read them otherwise (``override``
    is how, with ``{}`` for the scale: ``"--scale {}"``)."""
    span = span_units(parts)
    size = f"{span * scale * 1000:.4g} mm" if span * scale < 1 else f"{span * scale:.4g} m"
    if scale == 0.001:
        return (
            f"read as millimetres: the parts span {size} (as metres, {span:.4g} m, they "
            f"would dwarf the arm's {reach:.2f} m reach; to read metres: {override.format(1)})"
        )
    if scale == 1.0:
        return (
            f"read as metres: the parts span {size} (to read millimetres: {override.format(0.001)})"
        )
    return f"read at {override.format(f'{scale:g}')}: the parts span {size}"


def in_working_area(vertices_m: np.ndarray, arm: Arm) -> bool:
    """True when posed parts (n, 3) metres lie where the carry arm works: in front of
    the shoulder, within reach, at a rail position the rail can travel to."""
    from app.motion.kinematics import rail_for_plane

    lo, hi = vertices_m.min(axis=0), vertices_m.max(axis=0)
    sx, sz = (float(c) for c in arm.shoulder_xz_m)
    corners = np.array([[x, z] for x in (lo[0], hi[0]) for z in (lo[2], hi[2])])
    far = float(np.hypot(corners[:, 0] - sx, corners[:, 1] - sz).max())
    rail = rail_for_plane(arm, float((lo[1] + hi[1]) / 2))
    return bool(lo[0] > sx and far <= reach_m(arm) and arm.lower[0] <= rail <= arm.upper[0])


def place_front(
    vertices_m: np.ndarray, arm: Arm, rail_y_m: float, rpy_rad=(0.0, 0.0, 0.0)
) -> tuple[Placement, list[str]]:
    """The placement that puts parts (n, 3) metres in the file's frame where the arm
    works: their near side :data:`WORK_FRONT` reaches in front of the shoulder, their
    bottom :data:`WORK_FLOOR` reaches above it, their middle on the plane at
    ``rail_y_m``; and notes (how far they moved; what lies beyond the reach)."""
    R = rpy_matrix(rpy_rad)
    turned = vertices_m @ R.T
    lo, hi = turned.min(axis=0), turned.max(axis=0)
    reach = reach_m(arm)
    sx, sz = (float(c) for c in arm.shoulder_xz_m)
    xyz = np.array(
        [
            sx + WORK_FRONT * reach - lo[0],
            rail_y_m - (lo[1] + hi[1]) / 2,
            sz + WORK_FLOOR * reach - lo[2],
        ]
    )
    before = (vertices_m.min(axis=0) + vertices_m.max(axis=0)) / 2
    after = (lo + hi) / 2 + xyz
    moved = float(np.linalg.norm(after - before))
    placement = Placement(tuple(float(c) for c in xyz), tuple(float(a) for a in rpy_rad), moved)  # type: ignore[arg-type]
    notes = [
        f"placed in front of the arm: moved {_length(moved)} to x [{lo[0] + xyz[0]:.3f}, "
        f"{hi[0] + xyz[0]:.3f}] z [{lo[2] + xyz[2]:.3f}, {hi[2] + xyz[2]:.3f}] m, "
        f"centred on the plane y = {rail_y_m:g} m"
    ]
    far = math.hypot(hi[0] + xyz[0] - sx, hi[2] + xyz[2] - sz)
    if far > reach:
        notes.append(
            f"the parts' far corner is {far:.2f} m from the shoulder, beyond the arm's "
            f"{reach:.2f} m reach"
        )
    return placement, notes


def _length(d_m: float) -> str:
    return f"{d_m * 1000:.0f} mm" if d_m < 1 else f"{d_m:.2f} m"
