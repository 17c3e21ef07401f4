"""``mesh: FILE``: a CAD part (any format trimesh reads), scaled, then posed."""

from __future__ import annotations

import functools
import hashlib
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.errors import SceneError
from app.scene import checks
from app.scene.shapes.footprint import Footprint
from app.scene.shapes.kind import UNBOUNDED_Y_M, MeshSolid, ShapeContext, ShapeKind, Solid
from app.scene.shapes.pieces import convex_pieces_of
from app.scene.shapes.sections import mesh_section


@dataclass(frozen=True)
class MeshShape(ShapeKind):
    """``mesh: FILE`` (or an inline ``{vertices, faces}``), scaled, then posed."""

    kind = "mesh"
    yaml_keys = ("mesh", "scale", "pose")
    hint = "mesh: FILE"
    must_meet_slab = True

    source: str
    """The file it was read from (absolute), or ``"inline"``."""
    digest: str
    """SHA-256 of the posed vertices and faces: two shapes with the same digest are the
    same solid (this, not the arrays, is what equality and hashing use)."""
    scale: float = 1.0
    xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    vertices_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), compare=False)
    """(n, 3) world vertices after scale and pose."""
    faces: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int64), compare=False)
    """(f, 3) int64 triangles."""

    # ------------------------------------------------------------------ scene file

    @classmethod
    def parse(cls, entry: Mapping[str, Any], where: str, ctx: ShapeContext) -> MeshShape:
        w = where
        ref = entry["mesh"]
        if not isinstance(ref, str) or not ref.strip():
            raise SceneError(
                f"{w}.mesh",
                f"must be a file name (relative to the scene file), got {checks.show(ref)}",
            )
        path = (ctx.base_dir / ref).resolve()
        if ctx.mesh_roots is not None and not any(
            path.is_relative_to(Path(root).resolve()) for root in ctx.mesh_roots
        ):
            raise SceneError(
                f"{w}.mesh", f"{ref!r} is outside the scene's folder; keep meshes beside the scene"
            )
        scale = checks.number(entry.get("scale", MeshShape.scale), f"{w}.scale", positive=True)
        pose = checks.mapping(entry.get("pose", {}), f"{w}.pose")
        checks.check_keys(pose, _POSE, f"{w}.pose")
        xyz = checks.triple(pose.get("xyz", [0.0, 0.0, 0.0]), f"{w}.pose.xyz")
        rpy = checks.triple(pose.get("rpy", [0.0, 0.0, 0.0]), f"{w}.pose.rpy")
        try:
            shape = read_mesh(str(path), scale, xyz, rpy)
        except ValueError as e:
            raise SceneError(f"{w}.mesh", str(e)) from None
        v = shape.vertices_m
        lo, hi = v.min(axis=0), v.max(axis=0)
        span = float((hi - lo).max())
        grid = ctx.grid
        plane = max(grid.size_m)
        if span > 100 * plane:
            hint = next(
                (
                    f"; did you mean scale: {s:g}?"
                    for s in (0.001, 0.01, 0.0254)
                    if 0.05 * plane <= span * s / scale <= 20 * plane
                ),
                "",
            )
            raise SceneError(
                f"{w}.scale",
                f"makes the mesh {span:.4g} m across, {span / plane:.0f} times the plane{hint}",
            )
        (x0, x1), (z0, z1) = grid.x_range, grid.z_range
        if hi[0] <= x0 or lo[0] >= x1 or hi[2] <= z0 or lo[2] >= z1:
            raise SceneError(
                f"{w}.mesh",
                f"lies entirely outside the plane x [{x0:g}, {x1:g}], z [{z0:g}, {z1:g}] "
                f"(the mesh spans x [{lo[0]:.4g}, {hi[0]:.4g}], z [{lo[2]:.4g}, {hi[2]:.4g}] m)",
            )
        return shape

    @classmethod
    def foreign_key(cls, key: str, value: object, owners: Sequence[str]) -> str | None:
        if key == "depth":
            # written as null it says nothing; a value would contradict the mesh
            return None if value is None else "a mesh's extent along the rail comes from the mesh"
        return super().foreign_key(key, value, owners)

    def to_yaml(self, mesh_dir: Path) -> dict[str, Any]:
        path = Path(self.source)
        ref = str(path.relative_to(mesh_dir)) if path.is_relative_to(mesh_dir) else str(path)
        out: dict[str, Any] = {"mesh": ref}
        if self.scale != 1.0:
            out["scale"] = self.scale
        if any(self.xyz_m) or any(self.rpy_rad):
            out["pose"] = {"xyz": list(self.xyz_m), "rpy": list(self.rpy_rad)}
        return out

    @classmethod
    def move_entry(
        cls, entry: dict[str, Any], dx_m: float, dz_m: float, snap: Callable[[float], float]
    ) -> None:
        pose = entry.get("pose")
        pose = dict(pose) if isinstance(pose, dict) else {}
        x, y, z = (float(v) for v in pose.get("xyz", [0.0, 0.0, 0.0]))
        pose["xyz"] = [snap(x + dx_m), snap(y), snap(z + dz_m)]
        pose.setdefault("rpy", [0.0, 0.0, 0.0])
        entry["pose"] = pose

    def source_files(self) -> tuple[str, ...]:
        return () if self.source == "inline" else (self.source,)

    # ------------------------------------------------------------------- geometry

    def y_range(self, unbounded_m: tuple[float, float] = UNBOUNDED_Y_M) -> tuple[float, float]:
        return float(self.vertices_m[:, 1].min()), float(self.vertices_m[:, 1].max())

    def xz_bounds(self) -> tuple[float, float, float, float]:
        v = np.asarray(self.vertices_m, dtype=np.float64)
        return (
            float(v[:, 0].min()),
            float(v[:, 2].min()),
            float(v[:, 0].max()),
            float(v[:, 2].max()),
        )

    def _section(self, slab_m: tuple[float, float]) -> Footprint:
        """The union of its cross-sections over the slab (the projection of mesh ∩ slab
        onto x-z), exact for a closed mesh; an open one is replaced by the convex hull of
        what lies in the slab (larger, never smaller)."""
        lo, hi = slab_m
        ylo, yhi = self.y_range()
        section = mesh_section(self.vertices_m, self.faces, lo, hi)
        pieces = tuple(p for poly in section for p in convex_pieces_of(poly))
        return Footprint(pieces, (max(ylo, lo), min(yhi, hi)), tuple(False for _ in pieces))

    def solids(self) -> tuple[Solid, ...]:
        return (MeshSolid(np.asarray(self.vertices_m, dtype=float), self.faces),)


_POSE = ("xyz", "rpy")


MAX_MESH_BYTES = 50_000_000
"""Largest mesh file a scene may reference (a CAD part is far smaller)."""


def read_mesh(
    path: str,
    scale: float = 1.0,
    xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> MeshShape:
    """Load a mesh file (any format trimesh reads), scale it, then pose it (URDF
    roll-pitch-yaw about fixed x, y, z). Raises ValueError saying what is wrong."""
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise ValueError(f"{path!r} does not exist") from None
    except OSError as e:
        raise ValueError(f"{path!r} cannot be read ({e.strerror})") from None
    if not p.is_file():
        raise ValueError(f"{path!r} is not a file")
    if st.st_size > MAX_MESH_BYTES:
        raise ValueError(f"{path!r} is {st.st_size:,} bytes, at most {MAX_MESH_BYTES:,}")
    return _read_mesh(str(p.resolve()), st.st_mtime_ns, st.st_size, scale, xyz_m, rpy_rad)


@functools.lru_cache(maxsize=64)
def _read_mesh(
    path: str,
    mtime_ns: int,
    size: int,
    scale: float,
    xyz_m: tuple[float, float, float],
    rpy_rad: tuple[float, float, float],
) -> MeshShape:
    import trimesh

    from app.scene.meshfile import format_problem

    problem = format_problem(path)
    if problem:
        raise ValueError(f"{Path(path).name!r} {problem}")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as e:  # any loader failure means the file is not a mesh we can use
        first = (str(e).splitlines() or [type(e).__name__])[0]
        raise ValueError(f"{Path(path).name!r} cannot be read as a mesh ({first})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{Path(path).name!r} has no triangles")
    return pose_mesh(mesh.vertices, mesh.faces, path, scale, xyz_m, rpy_rad)


def pose_mesh(
    vertices: np.ndarray,
    faces: np.ndarray,
    source: str,
    scale: float = 1.0,
    xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> MeshShape:
    """A :class:`MeshShape` of raw vertices (n, 3) and faces (f, 3): scaled, then posed."""
    v = np.asarray(vertices, dtype=float) * float(scale)
    if not np.isfinite(v).all():
        raise ValueError("has vertices that are not finite numbers")
    v = v @ rpy_matrix(rpy_rad).T + np.asarray(xyz_m, dtype=float)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ValueError("has no triangles")
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError("has a face that refers to a vertex it does not have")
    v.setflags(write=False)
    f.setflags(write=False)
    h = hashlib.sha256(np.ascontiguousarray(v).tobytes() + f.tobytes()).hexdigest()
    return MeshShape(source, h, float(scale), tuple(xyz_m), tuple(rpy_rad), v, f)  # type: ignore[arg-type]


def rpy_matrix(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF's rotation for roll, pitch, yaw: Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
