"""``narrowspace import``: a multi-part CAD file becomes a scene that plans at once.

One obstacle per part (glTF/GLB nodes and OBJ objects by their names, a single mesh by
its connected components, "part 1", ...), each written as an STL beside the scene in
the file's own units with the scene's ``scale``. The working plane is fitted around
the parts with room in front of them for the start; start and goal are picked from
the plane's free cells (the start in front of the parts, the goal inside them, both as
far from the parts as the cells allow) so that the scene plans with the carry arm.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.errors import NarrowspaceError, SceneError, UsageError

FRONT_ROOM_M = 0.30
"""Free room in front of the parts (towards the robot, -x) for the start."""
BORDER_M = 0.03
"""Room around the parts on the other sides, so that they lie inside the plane."""
GRID = (40, 40)
"""Cells of the scene written: fine enough to see a chamfer, quick to plan."""


@dataclass(frozen=True)
class Part:
    name: str
    vertices: np.ndarray
    """(n, 3) in the file's units, posed as the file places the part."""
    faces: np.ndarray


def read_parts(path: str | Path) -> list[Part]:
    """The parts of a mesh file (raises NarrowspaceError naming the file)."""
    import trimesh

    p = Path(path)
    if not p.is_file():
        raise NarrowspaceError(f"{p}: no such mesh file")
    try:
        loaded = trimesh.load(str(p))  # process: merge the vertices an STL repeats
    except Exception as e:  # any loader failure means the file is not a mesh we can use
        first = (str(e).splitlines() or [type(e).__name__])[0]
        raise NarrowspaceError(f"{p}: cannot be read as a mesh ({first})") from None
    parts: list[Part] = []
    if isinstance(loaded, trimesh.Scene):
        for node in loaded.graph.nodes_geometry:
            T, geom = loaded.graph[node]
            mesh = loaded.geometry[geom]
            if isinstance(mesh, trimesh.Trimesh) and len(mesh.faces):
                v = trimesh.transform_points(mesh.vertices, T)
                parts.append(Part(str(node), v, np.asarray(mesh.faces)))
        parts.sort(key=lambda q: q.name)
    elif isinstance(loaded, trimesh.Trimesh) and len(loaded.faces):
        for k, comp in enumerate(loaded.split(only_watertight=False)):
            parts.append(Part(f"part {k + 1}", np.asarray(comp.vertices), np.asarray(comp.faces)))
    if not parts:
        raise NarrowspaceError(f"{p}: has no triangles")
    return parts


def guess_scale(parts: list[Part]) -> float:
    """1 for parts that span metres, 0.001 for millimetres (a box 20 units across or
    more is not a product box in metres)."""
    span = max(float(np.ptp(np.concatenate([q.vertices for q in parts]), axis=0).max()), 1e-12)
    return 0.001 if span > 20.0 else 1.0


def import_mesh(
    mesh_path: str | Path,
    out: str | Path,
    *,
    rail: float | None = None,
    scale: float | None = None,
) -> tuple[Path, list[str]]:
    """Write ``out`` (a scene YAML) and its parts (``<stem>_parts/*.stl`` beside it)
    from a mesh file; returns (the scene path, notes for the user). The scene is
    planned once before it is written: start and goal are cells the arm reaches."""
    import trimesh
    import yaml

    from app.planning.planner import Planner
    from app.scene import parse_scene

    if scale is not None and not (math.isfinite(scale) and scale > 0):
        raise UsageError("--scale", f"must be a finite number > 0, got {scale:g}")
    parts = read_parts(mesh_path)
    notes = []
    if scale is None:
        scale = guess_scale(parts)
        if scale != 1.0:
            notes.append("the parts span more than 20 units: read as millimetres (--scale 0.001)")
    allv = np.concatenate([q.vertices for q in parts]) * scale
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    y = float((lo[1] + hi[1]) / 2) if rail is None else float(rail)
    out = Path(out)
    part_dir = out.parent / f"{out.stem}_parts"
    part_dir.mkdir(parents=True, exist_ok=True)
    obstacles = []
    used: set[str] = set()
    for q in parts:
        stem = _file_stem(q.name, used)
        trimesh.Trimesh(q.vertices, q.faces, process=False).export(part_dir / f"{stem}.stl")
        obstacles.append(
            {"name": q.name, "mesh": f"{part_dir.name}/{stem}.stl", "scale": scale, "weight": 1.0}
        )
    origin = [float(lo[0] - FRONT_ROOM_M), float(lo[2] - BORDER_M)]
    size = [float(hi[0] - lo[0] + FRONT_ROOM_M + BORDER_M), float(hi[2] - lo[2] + 2 * BORDER_M)]
    doc: dict[str, Any] = {
        "name": Path(mesh_path).stem.replace("_", " "),
        "plane": {"origin": origin, "size": size, "rail": y},
        "grid": list(GRID),
        "obstacles": obstacles,
        "cost": {"method": "paper", "C": "auto", "combine": "max"},
        "search": {"connectivity": 4, "heuristic_weight": 1.0, "arm_constraints": True},
    }
    # Obstacles that miss the slab would be refused: they cannot matter, leave them out.
    planner = Planner()
    doc["start"], doc["goal"] = origin, origin  # placeholders for the first parse
    scene = parse_scene(doc, source=str(out))
    geom = planner.geometry(scene)
    kept = [o for o, fp in zip(obstacles, geom.footprints, strict=True) if not fp.empty]
    if len(kept) < len(obstacles):
        notes.append(
            f"{len(obstacles) - len(kept)} part(s) miss the arm's slab at y = {y:g} m and "
            "were left out"
        )
    if not kept:
        raise NarrowspaceError(
            f"{mesh_path}: no part meets the carry arm's slab at y = {y:g} m; pass --rail"
        )
    doc["obstacles"] = kept
    start, goal, arm = _endpoints(doc, out, planner, notes)
    doc["start"], doc["goal"] = start, goal
    doc["search"]["arm_constraints"] = arm
    out.write_text(
        _header(mesh_path) + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)
    )
    return out, notes


def _file_stem(name: str, used: set[str]) -> str:
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_.") or "part"
    base, k = stem, 2
    while stem in used:
        stem, k = f"{base}_{k}", k + 1
    used.add(stem)
    return stem


def _endpoints(
    doc: dict[str, Any], out: Path, planner: Any, notes: list[str]
) -> tuple[list[float], list[float], bool]:
    """(start, goal, arm constraints): the best-ranked pair of free cells that plans
    with the arm; else the best pair planned end-effector only (and a note why)."""
    from app.errors import NoPathError
    from app.scene import parse_scene

    scene = parse_scene(doc, source=str(out))
    geom = planner.geometry(scene)
    g = geom.grid
    free = ~geom.occupied
    clearance = geom.dmin_nearest
    centres = g.centres()
    (bx0, _, bz0), (bx1, _, bz1) = _bounds(geom)
    inside = (
        (centres[..., 0] > bx0)
        & (centres[..., 0] < bx1)
        & (centres[..., 1] > bz0)
        & (centres[..., 1] < bz1)
    )
    front = centres[..., 0] < bx0
    starts = _ranked(free & front, clearance)[:6]
    goals = _ranked(free & inside & _reachable(free, starts[:1]), clearance)[:6]
    if not starts or not goals:
        raise NarrowspaceError("the parts leave no free cell in front of them or inside them")
    last = ""
    for arm in (True, False):
        for s in starts:
            for t in goals:
                doc["start"], doc["goal"] = _xz(centres, s), _xz(centres, t)
                doc["search"]["arm_constraints"] = arm
                try:
                    planner.plan(parse_scene(doc, source=str(out)))
                    if not arm:
                        notes.append(
                            f"the carry arm reaches no tried start and goal ({last}); "
                            "planned for the end effector only"
                        )
                    return doc["start"], doc["goal"], arm
                except (SceneError, NoPathError) as e:
                    last = str(e)
    raise NarrowspaceError(f"no start and goal among the free cells plan: {last}")


def _bounds(geom: Any) -> tuple[np.ndarray, np.ndarray]:
    boxes = np.array([fp.bounds_m for fp in geom.footprints if not fp.empty])
    lo = np.array([boxes[:, 0].min(), 0.0, boxes[:, 1].min()])
    hi = np.array([boxes[:, 2].max(), 0.0, boxes[:, 3].max()])
    return lo, hi


def _ranked(mask: np.ndarray, clearance: np.ndarray) -> list[tuple[int, int]]:
    """Cells of mask, the farthest from every obstacle first."""
    cells = np.argwhere(mask)
    order = np.argsort(-clearance[mask], kind="stable")
    return [(int(cells[k][0]), int(cells[k][1])) for k in order]


def _reachable(free: np.ndarray, seeds: list[tuple[int, int]]) -> np.ndarray:
    from scipy import ndimage

    labels, _ = ndimage.label(free)
    keep = np.zeros_like(free)
    for s in seeds:
        keep |= labels == labels[s]
    return keep


def _xz(centres: np.ndarray, cell: tuple[int, int]) -> list[float]:
    return [round(float(centres[cell][0]), 6), round(float(centres[cell][1]), 6)]


def _header(mesh_path: str | Path) -> str:
    return (
        f"# Made by `narrowspace import {Path(mesh_path).name}`: one obstacle per part, the\n"
        "# plane fitted around the parts, start and goal picked from its free cells.\n"
        "# Edit freely; `narrowspace plan` and `narrowspace serve` read it as it is.\n"
    )
