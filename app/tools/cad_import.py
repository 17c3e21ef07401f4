"""``narrowspace import``: a multi-part CAD file becomes a scene that plans at once.

One obstacle per part (:func:`app.tools.cad_parts.read_parts`: nodes and OBJ objects by
their names, a single mesh by its connected pieces), each written as an STL beside the
scene in the file's own units and frame, with the scene's ``scale`` and ``pose``
placing it. The unit is read from the robot's scale (``--scale`` overrides it); the
placement is the file's own when the parts lie where the arm works, else (or with
``--place front``) in front of the shoulder, or exactly ``--at X Y Z`` / ``--rpy``. The
working plane is fitted around the parts with room in front of them for the start, in
square cells; start and goal are picked from the plane's free cells (the start in front
of the parts, the goal inside them, both as far from the parts as the cells allow) so
that the scene plans with the carry arm.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from app.errors import NarrowspaceError, SceneError, UsageError
from app.tools.cad_parts import (
    Part,
    Placement,
    guess_scale,
    in_working_area,
    place_front,
    reach_m,
    read_parts,
    units_note,
)

__all__ = ["Part", "guess_scale", "import_mesh", "read_parts"]

FRONT_ROOM_M = 0.30
"""Free room in front of the parts (towards the robot, -x) for the start."""
BORDER_M = 0.03
"""Room around the parts on the other sides, so that they lie inside the plane."""
CELL_M = 0.025
"""Side of the scene's square cells: fine enough to see a chamfer, quick to plan."""
MIN_CELL_M = 0.004
"""Finest cell used for small parts (which get 10 cells across when 2.5 cm is too
coarse to leave a free cell between them)."""
PLACES = ("auto", "file", "front")
"""``--place``: as the file has them when that is where the arm works (auto), always as
the file has them, or always in front of the arm."""


def import_mesh(
    mesh_path: str | Path,
    out: str | Path,
    *,
    rail: float | None = None,
    scale: float | None = None,
    at: tuple[float, float, float] | None = None,
    rpy_deg: tuple[float, float, float] | None = None,
    place: str = "auto",
) -> tuple[Path, list[str]]:
    """Write ``out`` (a scene YAML) and its parts (``<stem>_parts/*.stl`` beside it)
    from a mesh file; returns (the scene path, notes for the user). ``at`` (file
    units) puts the file's origin there, after turning it by ``rpy_deg`` (degrees,
    URDF roll-pitch-yaw); ``place`` is one of :data:`PLACES`. The scene is planned once
    before it is written: start and goal are cells the arm reaches."""
    import trimesh
    import yaml

    from app.planning.planner import Planner
    from app.scene import parse_scene

    if scale is not None and not (math.isfinite(scale) and scale > 0):
        raise UsageError("--scale", f"must be a finite number > 0, got {scale:g}")
    if place not in PLACES:
        raise UsageError("--place", f"must be one of {', '.join(PLACES)}, got {place!r}")
    for flag, v in (("--at", at), ("--rpy", rpy_deg), ("--rail", None if rail is None else [rail])):
        if v is not None and not all(math.isfinite(c) for c in v):
            raise UsageError(flag, f"must be finite numbers, got {' '.join(f'{c:g}' for c in v)}")
    if at is not None and place == "front":
        raise UsageError("--at", "gives the placement itself; leave out --place front")
    planner = Planner()
    arm = planner.robot
    parts = read_parts(mesh_path)
    reach = reach_m(arm)
    notes = []
    if scale is None:
        scale = guess_scale(parts, reach)
    notes.append(units_note(parts, scale, reach, "--scale {}"))
    placement, placed_notes = _placement(parts, scale, arm, rail, at, rpy_deg, place)
    notes += placed_notes
    allv = placement.apply(np.concatenate([q.vertices for q in parts]) * scale)
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    y = float((lo[1] + hi[1]) / 2) if rail is None else float(rail)
    out = Path(out)
    part_dir = out.parent / f"{out.stem}_parts"
    part_dir.mkdir(parents=True, exist_ok=True)
    obstacles = []
    used: set[str] = set()
    pose = _pose(placement)
    for q in parts:
        stem = _file_stem(q.name, used)
        trimesh.Trimesh(q.vertices, q.faces, process=False).export(part_dir / f"{stem}.stl")
        entry: dict[str, Any] = {
            "name": q.name, "mesh": f"{part_dir.name}/{stem}.stl", "scale": scale,
        }  # fmt: skip
        if pose:
            entry["pose"] = pose
        entry["weight"] = 1.0
        obstacles.append(entry)
    origin, size, grid = _plane(lo, hi)
    doc: dict[str, Any] = {
        "name": Path(mesh_path).stem.replace("_", " "),
        "plane": {"origin": origin, "size": size, "rail": y},
        "grid": grid,
        "obstacles": obstacles,
        "cost": {"method": "paper", "C": "auto", "combine": "max"},
        "search": {"connectivity": 4, "heuristic_weight": 1.0, "arm_constraints": True},
    }
    # Obstacles that miss the slab would be refused: they cannot matter, leave them out.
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
    start, goal, arm_on = _endpoints(doc, out, planner, notes)
    doc["start"], doc["goal"] = start, goal
    doc["search"]["arm_constraints"] = arm_on
    out.write_text(
        _header(mesh_path) + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)
    )
    return out, notes


def _placement(
    parts: list[Part],
    scale: float,
    arm: Any,
    rail: float | None,
    at: tuple[float, float, float] | None,
    rpy_deg: tuple[float, float, float] | None,
    place: str,
) -> tuple[Placement, list[str]]:
    """Where the parts go (see :func:`import_mesh`), and notes saying so."""
    v = np.concatenate([q.vertices for q in parts]) * scale
    rpy = tuple(math.radians(a) for a in (rpy_deg or (0.0, 0.0, 0.0)))
    centre = (v.min(axis=0) + v.max(axis=0)) / 2
    if at is not None:
        xyz = tuple(float(c) * scale for c in at)
        p = Placement(xyz, rpy, 0.0)  # type: ignore[arg-type]
        turned = p.apply(v)
        moved = float(np.linalg.norm((turned.min(axis=0) + turned.max(axis=0)) / 2 - centre))
        return Placement(p.xyz_m, p.rpy_rad, moved), []
    own = Placement((0.0, 0.0, 0.0), rpy, 0.0)  # type: ignore[arg-type]
    if place == "file" or (place == "auto" and in_working_area(own.apply(v), arm)):
        return own, []
    y = 0.0 if rail is None else float(rail)
    placement, notes = place_front(v, arm, y, rpy)
    if place == "auto":
        notes[0] += (
            " (the file's own frame puts them where the arm does not work; --place file keeps it)"
        )
    return placement, notes


def _pose(p: Placement) -> dict[str, list[float]]:
    """The scene's ``pose`` of a placement (empty: the file's own frame)."""
    out = {}
    if any(p.xyz_m):
        out["xyz"] = [round(c, 6) for c in p.xyz_m]
    if any(p.rpy_rad):
        out["rpy"] = [round(a, 9) for a in p.rpy_rad]
    return out


def _plane(lo: np.ndarray, hi: np.ndarray) -> tuple[list[float], list[float], list[int]]:
    """(origin, size, grid) of a plane around parts spanning lo..hi (metres) in square
    cells: room in front for the start, a border elsewhere; 2.5 cm cells, finer for
    small parts, coarser when the grid limit needs it."""
    from app.scene import MAX_CELLS

    w = float(hi[0] - lo[0] + FRONT_ROOM_M + BORDER_M)
    h = float(hi[2] - lo[2] + 2 * BORDER_M)
    span = float(max(hi[0] - lo[0], hi[2] - lo[2]))
    cell = min(CELL_M, max(span / 10, MIN_CELL_M))
    cell = max(cell, math.sqrt(w * h / MAX_CELLS))
    nx, nz = max(2, math.ceil(w / cell - 1e-9)), max(2, math.ceil(h / cell - 1e-9))
    while nx * nz > MAX_CELLS:  # rounding up may pass the limit by a row
        cell *= 1.01
        nx, nz = max(2, math.ceil(w / cell)), max(2, math.ceil(h / cell))
    origin = [round(float(lo[0] - FRONT_ROOM_M), 6), round(float(lo[2] - BORDER_M), 6)]
    return origin, [round(nx * cell, 9), round(nz * cell, 9)], [nx, nz]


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
    reachable = _reachable(free, starts[:1])
    # inside the parts first (a box's floor); then beside or over them (a solid part)
    goals = (
        _ranked(free & inside & reachable, clearance)[:6]
        + _ranked(free & ~inside & ~front & reachable, clearance)[:6]
    )
    if not starts or not goals:
        raise NarrowspaceError("the parts leave no free cell in front of them or around them")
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
