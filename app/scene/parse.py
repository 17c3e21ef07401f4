"""A scene mapping -> a validated, frozen :class:`~app.scene.model.Scene`.

Every problem found in a document is a :class:`~app.errors.SceneError` whose message
starts with the key path (``obstacles[2].weight: must be a finite number > 0, got -2``),
so the CLI and the browser can show it in one line. The keys come from the model's
field declarations; the cost, search and trajectory sections are read field by field.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from app.errors import SceneError
from app.scene import checks
from app.scene.fields import read_fields, read_section, section_keys, yaml_fields, yaml_keys
from app.scene.grid import Grid
from app.scene.model import (
    CELL_SUFFIX,
    MAX_CELLS,
    CostSpec,
    Endpoint,
    Obstacle,
    Scene,
    base_dir_of,
)
from app.scene.payload import parse_payload
from app.scene.settings import SearchSpec, TrajectorySpec
from app.scene.shapes import SHAPE_KINDS, Shape, ShapeContext
from app.scene.task import parse_task
from app.scene.weld import parse_weld


def _top_keys() -> tuple[str, ...]:
    """The scene's top-level keys; an endpoint may also be written as a cell."""
    hints = typing.get_type_hints(Scene)
    out: list[str] = []
    for f in yaml_fields(Scene):
        head = f.metadata["yaml"].split(".")[0]
        if head not in out:
            out.append(head)
            if hints[f.name] is Endpoint:
                out.append(head + CELL_SUFFIX)
    return tuple(out)


TOP_KEYS = _top_keys()
_PLANE = yaml_keys(Scene, "plane")
# An obstacle: its name, exactly one kind's keys, its weight (the kinds' own keys first,
# as messages list them).
_OBST = (
    "name",
    *SHAPE_KINDS,
    *dict.fromkeys(k for kind in SHAPE_KINDS.values() for k in kind.yaml_keys[1:]),
    "weight",
)
_EMP = yaml_keys(CostSpec, "empirical")


def parse_scene(
    doc: object, source: str = "<scene>", mesh_roots: Sequence[Path] | None = None
) -> Scene:
    """Validate a scene mapping and build a :class:`Scene`; raises SceneError.

    Mesh files are relative to the folder of ``source`` (the current folder when it is
    not a file). ``mesh_roots``: folders mesh files must lie in (the browser app passes
    the scene's folder); None = anywhere.

    What depends on the arm's slab along the rail (which cells an obstacle blocks, so
    whether the start or goal is free) is checked when planning:
    :meth:`app.planning.planner.Planner.check`.
    """
    if not isinstance(doc, dict):
        raise SceneError(
            "", f"{source}: a scene must be a YAML mapping, got {checks.type_name(doc)}"
        )
    checks.check_keys(doc, TOP_KEYS, "")
    name = checks.text(
        doc.get("name", Path(source).stem if source != "<scene>" else "scene"), "name"
    )
    origin, size, plane_y = _parse_plane(doc)
    grid = _parse_grid(doc, origin, size)
    ctx = ShapeContext(grid, base_dir_of(source), mesh_roots)
    obstacles = _parse_obstacles(doc, ctx)
    start, goal = (_endpoint(doc, key, grid) for key in ("start", "goal"))
    payload = parse_payload(doc.get("payload"), grid, ctx.base_dir, mesh_roots)
    if payload is not None and any(o.name == payload.name for o in obstacles):
        raise SceneError("payload.name", f"{payload.name!r} is an obstacle's name already")
    parts = [o.name for o in obstacles] + ([payload.name] if payload is not None else [])
    weld = parse_weld(doc.get("weld"), grid, parts)
    return Scene(
        name, origin, size, plane_y, grid.shape, obstacles, start, goal,
        _parse_cost(doc, grid.shape), read_section(doc, "search", SearchSpec),
        read_section(doc, "trajectory", TrajectorySpec), source,
        payload, weld=weld,
        task=parse_task(doc.get("task"), grid, payload is not None, [s.name for s in weld.seams]),
    )  # fmt: skip


def parse_search(doc: Mapping[str, Any]) -> SearchSpec:
    """Only the ``search`` keys of a scene mapping, validated (no mesh file is read)."""
    return read_section(doc, "search", SearchSpec)


def _parse_plane(doc: Mapping[str, Any]) -> tuple[tuple[float, float], tuple[float, float], float]:
    """(origin, size, y) of the working plane."""
    if "plane" not in doc:
        raise SceneError("plane", "missing; give origin: [x, z], size: [width, height], rail: y")
    plane = checks.mapping(doc["plane"], "plane")
    checks.check_keys(plane, _PLANE, "plane")
    if "origin" not in plane or "size" not in plane:
        raise SceneError("plane", "needs origin: [x, z] and size: [width, height] in metres")
    origin = checks.pair(plane["origin"], "plane.origin")
    size = checks.pair(plane["size"], "plane.size", "[width, height]")
    for k in (0, 1):
        if size[k] <= 0:
            raise SceneError(
                f"plane.size[{k}]", f"must be a finite number > 0, got {checks.show(size[k])}"
            )
    return origin, size, checks.number(plane.get("rail", 0.0), "plane.rail")


def _parse_grid(
    doc: Mapping[str, Any], origin: tuple[float, float], size: tuple[float, float]
) -> Grid:
    if "grid" not in doc:
        raise SceneError("grid", "missing; give [nx, nz], e.g. [20, 20]")
    g = doc["grid"]
    if not isinstance(g, list) or len(g) != 2:
        raise SceneError("grid", f"must be a list of 2 integers [nx, nz], got {checks.show(g)}")
    shape = (checks.integer(g[0], "grid[0]", 2), checks.integer(g[1], "grid[1]", 2))
    if shape[0] * shape[1] > MAX_CELLS:
        raise SceneError(
            "grid",
            f"{shape[0]}x{shape[1]} = {shape[0] * shape[1]:,} cells is too large to plan in memory; "
            f"at most {MAX_CELLS:,} cells (e.g. 2000x2000)",
        )
    return Grid(origin, size, shape)


def _parse_obstacles(doc: Mapping[str, Any], ctx: ShapeContext) -> tuple[Obstacle, ...]:
    obs_doc = doc.get("obstacles")
    if not isinstance(obs_doc, list) or not obs_doc:
        raise SceneError(
            "obstacles", f"must be a non-empty list of obstacles, got {checks.show(obs_doc)}"
        )
    obstacles: list[Obstacle] = []
    seen: dict[str, int] = {}
    for r, o in enumerate(obs_doc):
        obstacle = _parse_obstacle(o, r, ctx)
        if obstacle.name in seen:
            raise SceneError(
                f"obstacles[{r}].name",
                f"duplicate name {obstacle.name!r} (also obstacles[{seen[obstacle.name]}])",
            )
        seen[obstacle.name] = r
        obstacles.append(obstacle)
    return tuple(obstacles)


def _parse_obstacle(o: object, r: int, ctx: ShapeContext) -> Obstacle:
    w = f"obstacles[{r}]"
    om = checks.mapping(o, w)
    checks.check_keys(om, _OBST, w)
    name = checks.text(om.get("name", f"obstacle {r + 1}"), f"{w}.name")
    kinds = [k for k in SHAPE_KINDS if k in om]
    if len(kinds) != 1:
        what = "missing" if not kinds else f"has {' and '.join(kinds)}"
        hints = [k.hint for k in SHAPE_KINDS.values()]
        raise SceneError(
            w,
            f"{what}; give exactly one shape: {', '.join(hints[:-1])} or {hints[-1]}",
        )
    kind = SHAPE_KINDS[kinds[0]]
    for key in _OBST:
        if key in om and key not in kind.yaml_keys and key not in SHAPE_KINDS:
            owners = [k for k, c in SHAPE_KINDS.items() if key in c.yaml_keys]
            if owners:
                problem = kind.foreign_key(key, om[key], owners)
                if problem:
                    raise SceneError(f"{w}.{key}", problem)
    shape: Shape = kind.parse(om, w, ctx)  # type: ignore[assignment]
    return Obstacle(name, shape, **read_fields(Obstacle, om, w))


def _parse_cost(doc: Mapping[str, Any], shape: tuple[int, int]) -> CostSpec:
    cdoc = checks.mapping(doc.get("cost", {}), "cost")
    checks.check_keys(cdoc, section_keys(CostSpec), "cost")
    plain = read_fields(CostSpec, cdoc, "cost")
    rings, egrid = _parse_empirical(cdoc.get("empirical"), shape)
    return CostSpec(**plain, rings=rings, empirical_grid=egrid)


def _parse_empirical(
    edoc_: object, shape: tuple[int, int]
) -> tuple[tuple[float, ...] | None, tuple[tuple[float, ...], ...] | None]:
    """(rings, grid) of cost.empirical: the default rings when it is absent."""
    default = next(f.default for f in dataclasses.fields(CostSpec) if f.name == "rings")
    if edoc_ is None:
        return default, None  # type: ignore[return-value]
    edoc = checks.mapping(edoc_, "cost.empirical")
    checks.check_keys(edoc, _EMP, "cost.empirical")
    if "rings" in edoc and "grid" in edoc:
        raise SceneError("cost.empirical", "give either rings or grid, not both")
    if "rings" in edoc:
        rv = edoc["rings"]
        if not isinstance(rv, list) or not rv:
            raise SceneError(
                "cost.empirical.rings",
                f"must be a non-empty list of numbers > 0, got {checks.show(rv)}",
            )
        rings = tuple(
            checks.number(v, f"cost.empirical.rings[{k}]", positive=True) for k, v in enumerate(rv)
        )
        return rings, None
    if "grid" not in edoc:
        return default, None  # type: ignore[return-value]
    rows = edoc["grid"]
    nx, nz = shape
    if not isinstance(rows, list) or len(rows) != nz:
        n = len(rows) if isinstance(rows, list) else checks.type_name(rows)
        raise SceneError(
            "cost.empirical.grid", f"must have nz = {nz} rows of nx = {nx} numbers, got {n} rows"
        )
    for k, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != nx:
            n = len(row) if isinstance(row, list) else checks.type_name(row)
            raise SceneError(f"cost.empirical.grid[{k}]", f"must have nx = {nx} numbers, got {n}")
    egrid = tuple(
        tuple(
            checks.number(v, f"cost.empirical.grid[{k}][{c}]", minimum=0.0)
            for c, v in enumerate(row)
        )
        for k, row in enumerate(rows)
    )
    return None, egrid


def _endpoint(doc: Mapping[str, Any], key: str, grid: Grid) -> Endpoint:
    ck = f"{key}{CELL_SUFFIX}"
    if key in doc and ck in doc:
        raise SceneError(key, f"give either {key}: [x, z] or {ck}: [i, j], not both")
    if ck in doc:
        v = doc[ck]
        if not isinstance(v, list) or len(v) != 2:
            raise SceneError(ck, f"must be a list of 2 integers [i, j], got {checks.show(v)}")
        i = checks.integer(v[0], f"{ck}[0]", 0)
        j = checks.integer(v[1], f"{ck}[1]", 0)
        if i >= grid.shape[0] or j >= grid.shape[1]:
            raise SceneError(
                ck, f"cell ({i}, {j}) is outside the {grid.shape[0]}x{grid.shape[1]} grid"
            )
        return Endpoint(cell=(i, j))
    elif key in doc:
        xz = checks.pair(doc[key], key)
        (x0, x1), (z0, z1) = grid.x_range, grid.z_range
        if not (x0 <= xz[0] <= x1 and z0 <= xz[1] <= z1):
            raise SceneError(
                key,
                f"({xz[0]:g}, {xz[1]:g}) m is outside the plane x [{x0:g}, {x1:g}], z [{z0:g}, {z1:g}]",
            )
        return Endpoint(xz_m=xz)
    raise SceneError(key, f"missing; give {key}: [x, z] in metres or {ck}: [i, j]")
