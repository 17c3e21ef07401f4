"""The held part: the ``payload:`` key of a scene, and where the part is in the world.

The part hangs from the suction cup: with no offset its top face lies on the cup face,
centred on the cup axis, and it extends along the cup frame's +z (down when the cup is
level). It moves rigidly with ``carry_cup``. A box is given by its size along x, along
the rail (y) and below the cup face (z); a mesh by a file (scaled, then posed in the
cup frame) relative to the scene file. Every problem is a SceneError naming the key.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.errors import SceneError
from app.scene.grid import Grid
from app.scene.shapes import MeshShape, RectShape, Shape, pose_mesh, read_mesh

KEYS = ("name", "box", "mesh", "scale", "pose", "offset", "held")
DEFAULT_NAME = "workpiece"
RELEASE_TOL_M = 1e-6
"""The cup may sink this far into the part it touches (rounding of a pose): the copy of
the part the cup is checked against lies the margin plus this below the part."""


@dataclass(frozen=True)
class Payload:
    """The part the suction cup holds (or held, or will pick)."""

    name: str = DEFAULT_NAME
    """Shown in the UI, named in messages; a placed part is an obstacle of this name."""
    box_m: tuple[float, float, float] | None = (0.10, 0.10, 0.04)
    """Size along the cup frame's x, y (the rail) and z (below the cup face), metres;
    None for a mesh part."""
    mesh: MeshShape | None = None
    """A mesh part, its vertices in the cup frame (scale and pose applied, offset not)."""
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Where the box's top-face centre (a mesh's origin) lies in the cup frame, metres."""
    held: bool = True
    """Held during a plain start -> goal move (a task decides per step)."""

    def size_m(self) -> tuple[float, float, float]:
        """(x, y, z) extent of the part, metres (a mesh's bounding box)."""
        if self.box_m is not None:
            return self.box_m
        assert self.mesh is not None
        v = self.mesh.vertices_m
        return tuple(float(s) for s in v.max(axis=0) - v.min(axis=0))  # type: ignore[return-value]

    def words(self) -> str:
        """'the workpiece (0.10 × 0.10 × 0.04 m)': what messages call it."""
        sx, sy, sz = self.size_m()
        return f"the {self.name} ({sx:.2f} × {sy:.2f} × {sz:.2f} m)"

    def T_cup_part(self) -> np.ndarray:
        """(4, 4) pose of the part's own frame in the cup frame: the box's centre (a
        mesh: its origin, shifted by the offset)."""
        T = np.eye(4)
        T[:3, 3] = self.offset_m
        if self.box_m is not None:
            T[2, 3] += self.box_m[2] / 2
        return T

    def vertices_cup_m(self) -> np.ndarray:
        """(n, 3) the part's vertices in the cup frame (a box: its 8 corners)."""
        if self.box_m is not None:
            h = np.asarray(self.box_m) / 2
            c = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
            return c * h + self.T_cup_part()[:3, 3]
        assert self.mesh is not None
        return np.asarray(self.mesh.vertices_m, dtype=float) + np.asarray(self.offset_m)


def placed_shape(payload: Payload, T_world_cup: np.ndarray, drop_m: float = 0.0) -> Shape:
    """The part as an obstacle where the cup at ``T_world_cup`` (4, 4, level) left it,
    moved ``drop_m`` down (world -z): a ``rect`` x ``depth`` box for a box part (exact:
    the level cup's axes are the world's), else the posed mesh."""
    T = np.asarray(T_world_cup, dtype=float).copy()
    T[2, 3] -= drop_m
    if payload.box_m is not None:
        v = payload.vertices_cup_m() @ T[:3, :3].T + T[:3, 3]
        lo, hi = v.min(axis=0), v.max(axis=0)
        return RectShape(
            (float(lo[0]), float(lo[2]), float(hi[0]), float(hi[2])), (float(lo[1]), float(hi[1]))
        )
    assert payload.mesh is not None
    v = payload.vertices_cup_m() @ T[:3, :3].T + T[:3, 3]
    return pose_mesh(v, payload.mesh.faces, payload.mesh.source)


# ------------------------------------------------------------------------- parsing


def parse_payload(
    doc: object, grid: Grid, base_dir: Path, mesh_roots: Sequence[Path] | None
) -> Payload | None:
    """The ``payload:`` mapping (None when absent); raises SceneError naming the key."""
    if doc is None:
        return None
    if not isinstance(doc, dict):
        raise SceneError("payload", f"must be a mapping (name, box or mesh, ...), got {doc!r}")
    for k in doc:
        if k not in KEYS:
            raise SceneError(f"payload.{k}", f"unknown key; valid keys: {', '.join(KEYS)}")
    name = doc.get("name", DEFAULT_NAME)
    if not isinstance(name, str) or not name.strip():
        raise SceneError("payload.name", f"must be non-empty text, got {name!r}")
    if ("box" in doc) == ("mesh" in doc):
        raise SceneError("payload", "give exactly one of box: [x, y, z] (metres) or mesh: FILE")
    held = doc.get("held", True)
    if not isinstance(held, bool):
        raise SceneError("payload.held", f"must be true or false, got {held!r}")
    offset = _numbers(doc.get("offset", [0.0, 0.0, 0.0]), "payload.offset", 3)
    box: tuple[float, float, float] | None = None
    mesh: MeshShape | None = None
    if "box" in doc:
        for key in ("scale", "pose"):
            if key in doc:
                raise SceneError(f"payload.{key}", "only a mesh part has " + key)
        bx, by, bz = _numbers(doc["box"], "payload.box", 3, positive=True)
        box = (bx, by, bz)
        size = list(box)
    else:
        mesh = _parse_mesh(doc, base_dir, mesh_roots)
        v = mesh.vertices_m
        size = [float(s) for s in v.max(axis=0) - v.min(axis=0)]
    (w, h) = grid.size_m
    if size[0] > w or size[2] > h:
        raise SceneError(
            "payload.box" if box is not None else "payload.mesh",
            f"{size[0]:g} × {size[2]:g} m (x × z) is larger than the plane ({w:g} × {h:g} m)",
        )
    return Payload(name.strip(), box, mesh, offset, held)  # type: ignore[arg-type]


def _numbers(v: object, where: str, n: int, positive: bool = False) -> tuple[float, ...]:
    what = "sizes > 0" if positive else "numbers"
    if not isinstance(v, list) or len(v) != n:
        raise SceneError(where, f"must be a list of {n} finite {what}, got {v!r}")
    out = []
    for k, x in enumerate(v):
        ok = isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
        if not ok or (positive and x <= 0):
            raise SceneError(f"{where}[{k}]", f"must be a finite {what[:-1]}, got {x!r}")
        out.append(float(x))
    return tuple(out)


def _parse_mesh(
    doc: Mapping[str, Any], base_dir: Path, mesh_roots: Sequence[Path] | None
) -> MeshShape:
    ref = doc["mesh"]
    if not isinstance(ref, str) or not ref.strip():
        raise SceneError(
            "payload.mesh", f"must be a file name (relative to the scene), got {ref!r}"
        )
    path = (base_dir / ref).resolve()
    if mesh_roots is not None and not any(
        path.is_relative_to(Path(r).resolve()) for r in mesh_roots
    ):
        raise SceneError("payload.mesh", f"{ref!r} is outside the scene's folder")
    scale = doc.get("scale", 1.0)
    if not (isinstance(scale, (int, float)) and not isinstance(scale, bool)) or not (
        math.isfinite(scale) and scale > 0
    ):
        raise SceneError("payload.scale", f"must be a finite number > 0, got {scale!r}")
    pose = doc.get("pose", {})
    if not isinstance(pose, dict) or any(k not in ("xyz", "rpy") for k in pose):
        raise SceneError("payload.pose", "must be a mapping with xyz: [x, y, z], rpy: [r, p, y]")
    xyz = _numbers(pose.get("xyz", [0.0, 0.0, 0.0]), "payload.pose.xyz", 3)
    rpy = _numbers(pose.get("rpy", [0.0, 0.0, 0.0]), "payload.pose.rpy", 3)
    try:
        return read_mesh(str(path), float(scale), xyz, rpy)  # type: ignore[arg-type]
    except ValueError as e:
        raise SceneError("payload.mesh", str(e)) from None


def payload_to_dict(payload: Payload, mesh_dir: Path) -> dict[str, Any]:
    """The scene-file keys of a payload (``parse_payload`` of it rebuilds it)."""
    out: dict[str, Any] = {"name": payload.name}
    if payload.box_m is not None:
        out["box"] = list(payload.box_m)
    else:
        assert payload.mesh is not None
        m = payload.mesh
        p = Path(m.source)
        out["mesh"] = str(p.relative_to(mesh_dir)) if p.is_relative_to(mesh_dir) else str(p)
        if m.scale != 1.0:
            out["scale"] = m.scale
        if any(m.xyz_m) or any(m.rpy_rad):
            out["pose"] = {"xyz": list(m.xyz_m), "rpy": list(m.rpy_rad)}
    if any(payload.offset_m):
        out["offset"] = list(payload.offset_m)
    out["held"] = payload.held
    return out


def lowered(shape: Shape, drop_m: float) -> Shape:
    """A copy of an obstacle moved ``drop_m`` down (world -z): what the cup is checked
    against where it may touch the part (it then keeps the margin from the copy, so it
    sinks at most RELEASE_TOL_M into the part itself)."""
    if isinstance(shape, RectShape):
        x0, z0, x1, z1 = shape.rect_m
        return RectShape((x0, z0 - drop_m, x1, z1 - drop_m), shape.depth_m)
    if isinstance(shape, MeshShape):
        v = np.asarray(shape.vertices_m, dtype=float) - np.array([0.0, 0.0, drop_m])
        return pose_mesh(v, shape.faces, shape.source)
    raise TypeError(f"a part is a box or a mesh, not {type(shape).__name__}")


def held_part(payload: Payload | None) -> Payload | None:
    """The part in the cup during a motion (None: the cup is empty)."""
    return payload if payload is not None and payload.held else None


def touch_copy(
    shapes_by_name: Mapping[str, Shape], name: str | None, margin_m: float
) -> tuple[str, Shape] | None:
    """(name, lowered copy) of the obstacle the cup may touch (see :func:`lowered`)."""
    if name is None:
        return None
    return name, lowered(shapes_by_name[name], margin_m + RELEASE_TOL_M)
