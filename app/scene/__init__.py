"""Scene files: YAML -> validated, frozen :class:`Scene`.

This is the only module that reads scene files. Every problem found in a document is
a :class:`~app.errors.SceneError` whose message starts with the key path
(``obstacles[2].weight: must be a finite number > 0, got -2``), so the CLI and the
browser can show it in one line. The schema is documented in the README.
"""

from __future__ import annotations

import copy
import difflib
import importlib.resources
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from app.errors import SceneError
from app.scene.grid import Grid
from app.scene.shapes import (
    MeshShape,
    PolygonShape,
    RectShape,
    Shape,
    footprint,
    polygon_problem,
    rasterize,
    read_mesh,
)

METHODS = ("paper", "uniform", "empirical")
COMBINES = ("max", "sum")
WEIGHTINGS = ("divide", "multiply")
CONNECTIVITIES = (4, 8)
# A 2000 x 2000 grid already needs ~1 GB across cost field, distance fields, search
# arrays and the arm feasibility map; beyond it a laptop starts swapping.
MAX_CELLS = 4_000_000
MAX_SCENE_BYTES = 1_000_000
DEFAULT_SCENE = "product_box.yaml"
DEFAULT_RINGS = (8.0, 4.0, 2.0)


@dataclass(frozen=True)
class Obstacle:
    """One obstacle r of the paper: a named shape with a weight."""

    name: str
    """Shown in the UI and used as the key of the weight in exports."""
    shape: Shape
    """A rectangle, polygon or mesh (see :mod:`app.scene.shapes`), metres, world frame."""
    weight: float = 1.0
    """omega_r of equation (2), > 0."""


@dataclass(frozen=True)
class Endpoint:
    """A start or goal, given either in metres or as a cell (exactly one is set)."""

    xz_m: tuple[float, float] | None = None
    cell: tuple[int, int] | None = None

    def cell_in(self, grid: Grid) -> tuple[int, int]:
        """The grid cell of this endpoint (raises ValueError when outside the grid)."""
        if self.cell is not None:
            i, j = self.cell
            if not (0 <= i < grid.shape[0] and 0 <= j < grid.shape[1]):
                raise ValueError(
                    f"cell {self.cell} is outside the {grid.shape[0]}x{grid.shape[1]} grid"
                )
            return (i, j)
        assert self.xz_m is not None
        return grid.cell_of(self.xz_m)

    def yaml_key(self, kind: str) -> str:
        """The scene key it was written with: ``start`` / ``goal`` or ``*_cell``."""
        return kind if self.xz_m is not None else f"{kind}_cell"

    def to_yaml(self) -> list[float] | list[int]:
        return list(self.cell) if self.cell is not None else list(self.xz_m or ())


@dataclass(frozen=True)
class CostSpec:
    """How G(i, j) is built (paper section 4.1 and the three experiments of 4.2)."""

    method: Literal["paper", "uniform", "empirical"] = "paper"
    C: float | None = None
    """The adjustment parameter of equation (2); None = auto (smallest C with min G = 1)."""
    combine: Literal["max", "sum"] = "max"
    """max: G = C / min_r(w_r Dmin_r) (equation 2 for the nearest-weighted obstacle); sum."""
    rings: tuple[float, ...] | None = DEFAULT_RINGS
    """Empirical G at distance 1, 2, ... from the nearest obstacle; 1 beyond."""
    empirical_grid: tuple[tuple[float, ...], ...] | None = None
    """Empirical G written as seen: nz rows of nx values, first row = top (highest z)."""
    weighting: Literal["divide", "multiply"] = "divide"
    """How omega_r enters the paper's G. divide: C / (w_r Dmin_r), equation (2), where a
    larger weight makes the obstacle's cells cheaper; multiply: C w_r / Dmin_r, the
    paper's words ("set according to the possibility of collision"): larger keeps away."""


@dataclass(frozen=True)
class SearchSpec:
    connectivity: Literal[4, 8] = 4
    heuristic_weight: float = 1.0
    """epsilon >= 1; the path cost is at most epsilon times the optimum."""
    arm_constraints: bool = True
    """True: search only cells where the whole arm fits; False: the paper's setting."""
    arm_margin_m: float = 0.005
    """Whole-arm clearance a cell needs to count as feasible, metres. Checking only cell
    centres at 0 m lets the swept motion between two neighbours graze a wall; 5 mm keeps
    it clear at every resolution of the built-in scenes."""


@dataclass(frozen=True)
class TrajectorySpec:
    smoothing: bool = True
    """Shortcut the grid staircase where the whole-arm clearance allows it."""
    max_acceleration: float = 2.0
    """Acceleration limit of every carry joint, rad/s^2 (m/s^2 for the rail)."""


@dataclass(frozen=True)
class Scene:
    """A validated scene. Build it with :func:`load_scene` or :func:`parse_scene`."""

    name: str
    origin_m: tuple[float, float]
    """(x, z) of the lower-left corner of cell (0, 0), metres."""
    size_m: tuple[float, float]
    """(width along x, height along z) of the planning plane, metres."""
    plane_y_m: float
    """y of the working plane along the rail (the carry arm's rail position), metres."""
    shape: tuple[int, int]
    """(nx, nz): cells along x (index i) and along z (index j)."""
    obstacles: tuple[Obstacle, ...]
    start: Endpoint
    goal: Endpoint
    cost: CostSpec = field(default_factory=CostSpec)
    search: SearchSpec = field(default_factory=SearchSpec)
    trajectory: TrajectorySpec = field(default_factory=TrajectorySpec)
    source: str = "<scene>"
    """Where the scene came from, for messages only."""

    @property
    def grid(self) -> Grid:
        return Grid(self.origin_m, self.size_m, self.shape)

    @property
    def base_dir(self) -> Path:
        """The folder mesh paths are relative to: the scene file's (else the cwd)."""
        return base_dir_of(self.source)

    @property
    def weights(self) -> np.ndarray:
        """(q,) float64 omega_r."""
        return np.array([o.weight for o in self.obstacles], dtype=np.float64)


# --------------------------------------------------------------------------- loading


def base_dir_of(source: str) -> Path:
    """The folder a scene's mesh paths are relative to: its file's, else the cwd."""
    p = Path(source)
    return p.resolve().parent if p.is_file() or p.suffix in (".yaml", ".yml") else Path.cwd()


def builtin_scenes() -> dict[str, str]:
    """Name (file stem) -> path of every scene shipped with the package."""
    root = importlib.resources.files("app.scenes")
    out = {}
    for entry in sorted(root.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".yaml"):
            out[entry.name[: -len(".yaml")]] = str(entry)
    return out


def scene_summary(path: str | Path) -> str:
    """The one-line description of a scene file: its first comment line ("" if none)."""
    try:
        with open(path, encoding="utf-8") as f:
            first = f.readline(1000)
    except OSError:
        return ""
    return first[1:].strip() if first.startswith("#") else ""


def scene_search(path: str | Path) -> SearchSpec:
    """A scene file's ``search`` keys, validated, without reading its mesh files (the
    scene list needs no trimesh)."""
    return _parse_search(read_scene_document(path))


def builtin_scene_path(name: str) -> str | None:
    """The path of a built-in scene given by name (``product_box``, ``product-box`` or
    ``product_box.yaml``), or None when there is no such built-in scene."""
    key = name.removesuffix(".yaml").replace("-", "_")
    return builtin_scenes().get(key)


def default_scene_path() -> str:
    return str(importlib.resources.files("app.scenes").joinpath(DEFAULT_SCENE))


def read_scene_document(path: str | Path | None = None) -> dict[str, Any]:
    """Read a scene file into a plain mapping (not yet validated)."""
    p = Path(default_scene_path() if path is None else path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise SceneError("", f"scene file {str(p)!r} does not exist") from None
    except OSError as e:
        raise SceneError("", f"scene file {str(p)!r} cannot be read: {e.strerror}") from None
    return parse_scene_text(data, source=str(p))


def parse_scene_text(data: bytes | str, source: str = "<scene>") -> dict[str, Any]:
    """YAML text -> mapping, with safe_load only and a size limit."""
    if len(data) > MAX_SCENE_BYTES:
        raise SceneError(
            "", f"{source}: scene file is {len(data)} bytes, at most {MAX_SCENE_BYTES}"
        )
    try:
        doc = yaml.safe_load(data)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or "invalid YAML"
        raise SceneError("", f"{source}: not valid YAML{where}: {problem}") from None
    if doc is None:
        raise SceneError(
            "", f"{source}: the scene file is empty; expected a mapping with keys {_TOP}"
        )
    if not isinstance(doc, dict):
        raise SceneError("", f"{source}: a scene must be a YAML mapping, got {_tname(doc)}")
    return doc


def load_scene(path: str | Path | None = None, overrides: Sequence[str] = ()) -> Scene:
    """Load, override (``key.path=value``), and validate a scene file.

    ``path=None`` loads the built-in default scene (``scenes/product_box.yaml``).
    """
    doc = read_scene_document(path)
    source = str(path) if path is not None else default_scene_path()
    doc = apply_overrides(doc, overrides)
    return parse_scene(doc, source=source)


# ------------------------------------------------------------------------ overrides

_PATH_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def _split_key_path(key: str) -> list[str | int]:
    parts: list[str | int] = []
    pos = 0
    for chunk in key.split("."):
        if not chunk:
            raise SceneError(key, "empty component in key path (use e.g. obstacles[1].weight)")
        pos = 0
        while pos < len(chunk):
            m = _PATH_TOKEN.match(chunk, pos)
            if m is None:
                raise SceneError(key, "malformed key path (use e.g. obstacles[1].weight)")
            parts.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
            pos = m.end()
    return parts


def apply_overrides(doc: Mapping[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """Return a copy of ``doc`` with each ``key.path=value`` applied (value is YAML).

    Indices are 0-based as in the file: ``obstacles[0]`` is the first obstacle.
    """
    out: dict[str, Any] = copy.deepcopy(dict(doc))
    for item in overrides:
        if "=" not in item:
            raise SceneError(item, "an override must look like key.path=value, e.g. grid=[40,40]")
        key, _, text = item.partition("=")
        key = key.strip()
        parts = _split_key_path(key)
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            raise SceneError(key, f"value {text!r} is not valid YAML") from None
        node: Any = out
        for depth, part in enumerate(parts[:-1]):
            here = _fmt_path(parts[: depth + 1])
            nxt = parts[depth + 1]
            if isinstance(part, int):
                if not isinstance(node, list) or part >= len(node):
                    n = len(node) if isinstance(node, list) else 0
                    raise SceneError(here, f"index out of range: the list has {n} entries")
                if not isinstance(node[part], (dict, list)):
                    node[part] = {} if isinstance(nxt, str) else []
                node = node[part]
            else:
                if not isinstance(node, dict):
                    raise SceneError(here, "cannot index into a non-mapping")
                if not isinstance(node.get(part), (dict, list)):
                    node[part] = {}
                node = node[part]
        last = parts[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or last >= len(node):
                n = len(node) if isinstance(node, list) else 0
                raise SceneError(_fmt_path(parts), f"index out of range: the list has {n} entries")
            node[last] = value
        else:
            if not isinstance(node, dict):
                raise SceneError(_fmt_path(parts), "cannot set a key on a non-mapping")
            node[last] = value
    return out


def _fmt_path(parts: Sequence[str | int]) -> str:
    s = ""
    for p in parts:
        s += f"[{p}]" if isinstance(p, int) else (f".{p}" if s else p)
    return s


# ----------------------------------------------------------------------- validation

_TOP = (
    "name",
    "plane",
    "grid",
    "obstacles",
    "start",
    "start_cell",
    "goal",
    "goal_cell",
    "cost",
    "search",
    "trajectory",
)
_PLANE = ("origin", "size", "rail")
_OBST = ("name", "rect", "polygon", "mesh", "depth", "scale", "pose", "weight")
_SHAPES = ("rect", "polygon", "mesh")
_POSE = ("xyz", "rpy")
_COST = ("method", "C", "combine", "weighting", "empirical")
_EMP = ("rings", "grid")
_SEARCH = ("connectivity", "heuristic_weight", "arm_constraints", "arm_margin")
_TRAJ = ("smoothing", "max_acceleration")


def _tname(v: object) -> str:
    if v is None:
        return "null"
    return {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "text",
        list: "a list",
        dict: "a mapping",
    }.get(type(v), type(v).__name__)


def _show(v: object) -> str:
    s = repr(v) if isinstance(v, str) else str(v)
    return s if len(s) <= 40 else s[:37] + "..."


def _check_keys(m: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    for k in m:
        if k not in allowed:
            # a key can be any YAML scalar, even text with a newline: keep the message one line
            name = k if isinstance(k, str) and k.isidentifier() else repr(k)
            key = f"{where}.{name}" if where else name
            close = difflib.get_close_matches(str(k), allowed, n=1, cutoff=0.6)
            hint = (
                f"; did you mean {close[0]!r}?" if close else f"; valid keys: {', '.join(allowed)}"
            )
            raise SceneError(key, f"unknown key{hint}")


def _mapping(v: object, where: str) -> Mapping[str, Any]:
    if not isinstance(v, dict):
        raise SceneError(where, f"must be a mapping, got {_tname(v)}")
    return v


def _number(
    v: object, where: str, *, positive: bool = False, minimum: float | None = None
) -> float:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if positive and (not ok or v <= 0):  # type: ignore[operator]
        raise SceneError(where, f"must be a finite number > 0, got {_show(v)}")
    if minimum is not None and (not ok or v < minimum):  # type: ignore[operator]
        raise SceneError(where, f"must be a finite number >= {minimum:g}, got {_show(v)}")
    if not ok:
        raise SceneError(where, f"must be a finite number, got {_show(v)}")
    return float(v)  # type: ignore[arg-type]


def _pair(v: object, where: str, what: str = "[x, z]") -> tuple[float, float]:
    if not isinstance(v, list) or len(v) != 2:
        raise SceneError(where, f"must be a list of 2 numbers {what}, got {_show(v)}")
    return (_number(v[0], f"{where}[0]"), _number(v[1], f"{where}[1]"))


def _int(v: object, where: str, lo: int) -> int:
    if not isinstance(v, int) or isinstance(v, bool):
        raise SceneError(where, f"must be an integer >= {lo}, got {_show(v)}")
    if v < lo:
        raise SceneError(where, f"must be an integer >= {lo}, got {v}")
    return v


def _bool(v: object, where: str) -> bool:
    if not isinstance(v, bool):
        raise SceneError(where, f"must be true or false, got {_show(v)}")
    return v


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
        raise SceneError("", f"{source}: a scene must be a YAML mapping, got {_tname(doc)}")
    _check_keys(doc, _TOP, "")
    name = doc.get("name", Path(source).stem if source != "<scene>" else "scene")
    if not isinstance(name, str) or not name.strip():
        raise SceneError("name", f"must be non-empty text, got {_show(name)}")
    origin, size, plane_y = _parse_plane(doc)
    grid = _parse_grid(doc, origin, size)
    obstacles = _parse_obstacles(doc, grid, base_dir_of(source), mesh_roots)
    start, goal = (_endpoint(doc, key, grid) for key in ("start", "goal"))
    return Scene(
        name, origin, size, plane_y, grid.shape, obstacles, start, goal,
        _parse_cost(doc, grid.shape), _parse_search(doc), _parse_trajectory(doc), source,
    )  # fmt: skip


def _parse_plane(doc: Mapping[str, Any]) -> tuple[tuple[float, float], tuple[float, float], float]:
    """(origin, size, y) of the working plane."""
    if "plane" not in doc:
        raise SceneError("plane", "missing; give origin: [x, z], size: [width, height], rail: y")
    plane = _mapping(doc["plane"], "plane")
    _check_keys(plane, _PLANE, "plane")
    if "origin" not in plane or "size" not in plane:
        raise SceneError("plane", "needs origin: [x, z] and size: [width, height] in metres")
    origin = _pair(plane["origin"], "plane.origin")
    size = _pair(plane["size"], "plane.size", "[width, height]")
    for k in (0, 1):
        if size[k] <= 0:
            raise SceneError(
                f"plane.size[{k}]", f"must be a finite number > 0, got {_show(size[k])}"
            )
    return origin, size, _number(plane.get("rail", 0.0), "plane.rail")


def _parse_grid(
    doc: Mapping[str, Any], origin: tuple[float, float], size: tuple[float, float]
) -> Grid:
    if "grid" not in doc:
        raise SceneError("grid", "missing; give [nx, nz], e.g. [20, 20]")
    g = doc["grid"]
    if not isinstance(g, list) or len(g) != 2:
        raise SceneError("grid", f"must be a list of 2 integers [nx, nz], got {_show(g)}")
    shape = (_int(g[0], "grid[0]", 2), _int(g[1], "grid[1]", 2))
    if shape[0] * shape[1] > MAX_CELLS:
        raise SceneError(
            "grid",
            f"{shape[0]}x{shape[1]} = {shape[0] * shape[1]:,} cells is too large to plan in memory; "
            f"at most {MAX_CELLS:,} cells (e.g. 2000x2000)",
        )
    return Grid(origin, size, shape)


def _parse_obstacles(
    doc: Mapping[str, Any], grid: Grid, base_dir: Path, mesh_roots: Sequence[Path] | None
) -> tuple[Obstacle, ...]:
    obs_doc = doc.get("obstacles")
    if not isinstance(obs_doc, list) or not obs_doc:
        raise SceneError(
            "obstacles", f"must be a non-empty list of obstacles, got {_show(obs_doc)}"
        )
    obstacles: list[Obstacle] = []
    seen: dict[str, int] = {}
    for r, o in enumerate(obs_doc):
        obstacle = _parse_obstacle(o, r, grid, base_dir, mesh_roots)
        if obstacle.name in seen:
            raise SceneError(
                f"obstacles[{r}].name",
                f"duplicate name {obstacle.name!r} (also obstacles[{seen[obstacle.name]}])",
            )
        seen[obstacle.name] = r
        obstacles.append(obstacle)
    return tuple(obstacles)


def _parse_obstacle(
    o: object, r: int, grid: Grid, base_dir: Path, mesh_roots: Sequence[Path] | None
) -> Obstacle:
    w = f"obstacles[{r}]"
    om = _mapping(o, w)
    _check_keys(om, _OBST, w)
    oname = om.get("name", f"obstacle {r + 1}")
    if not isinstance(oname, str) or not oname.strip():
        raise SceneError(f"{w}.name", f"must be non-empty text, got {_show(oname)}")
    kinds = [k for k in _SHAPES if k in om]
    if len(kinds) != 1:
        what = "missing" if not kinds else f"has {' and '.join(kinds)}"
        raise SceneError(
            w,
            f"{what}; give exactly one shape: rect: [xmin, zmin, xmax, zmax], "
            "polygon: [[x, z], ...] or mesh: FILE",
        )
    kind = kinds[0]
    for key in ("scale", "pose"):
        if key in om and kind != "mesh":
            raise SceneError(f"{w}.{key}", f"only a mesh obstacle has {key}; this one is a {kind}")
    shape: Shape
    if kind == "mesh":
        if om.get("depth") is not None:
            raise SceneError(f"{w}.depth", "a mesh's extent along the rail comes from the mesh")
        shape = _parse_mesh(om, w, grid, base_dir, mesh_roots)
    else:
        depth = None
        if om.get("depth") is not None:
            d = _pair(om["depth"], f"{w}.depth", "[ymin, ymax]")
            if not d[0] < d[1]:
                raise SceneError(f"{w}.depth", f"needs ymin < ymax, got {_show(list(d))}")
            depth = d
        shape = (
            _parse_rect(om["rect"], w, depth)
            if kind == "rect"
            else _parse_polygon(om["polygon"], w, depth)
        )
        # Which cells it blocks depends on the arm's slab (the planner knows it); that
        # it meets the plane at all does not.
        if not rasterize(grid, (footprint(shape, (-math.inf, math.inf)),))[0].any():
            raise SceneError(
                f"{w}.{kind}",
                f"lies entirely outside the plane x [{grid.x_range[0]:g}, {grid.x_range[1]:g}], "
                f"z [{grid.z_range[0]:g}, {grid.z_range[1]:g}]",
            )
    weight = _number(om.get("weight", Obstacle.weight), f"{w}.weight", positive=True)
    return Obstacle(oname, shape, weight)


def _parse_rect(rect: object, w: str, depth: tuple[float, float] | None) -> RectShape:
    if not isinstance(rect, list) or len(rect) != 4:
        raise SceneError(f"{w}.rect", f"must be [xmin, zmin, xmax, zmax], got {_show(rect)}")
    rv = tuple(_number(v, f"{w}.rect[{k}]") for k, v in enumerate(rect))
    if not (rv[0] < rv[2] and rv[1] < rv[3]):
        raise SceneError(f"{w}.rect", f"needs xmin < xmax and zmin < zmax, got {_show(list(rv))}")
    return RectShape(rv, depth)  # type: ignore[arg-type]


def _parse_polygon(poly: object, w: str, depth: tuple[float, float] | None) -> PolygonShape:
    if not isinstance(poly, list) or len(poly) < 3:
        raise SceneError(
            f"{w}.polygon", f"must be a list of at least 3 [x, z] points, got {_show(poly)}"
        )
    pts = tuple(_pair(v, f"{w}.polygon[{k}]") for k, v in enumerate(poly))
    problem = polygon_problem(np.array(pts))
    if problem:
        raise SceneError(f"{w}.polygon", problem)
    return PolygonShape(pts, depth)


def _parse_mesh(
    om: Mapping[str, Any], w: str, grid: Grid, base_dir: Path, mesh_roots: Sequence[Path] | None
) -> MeshShape:
    ref = om["mesh"]
    if not isinstance(ref, str) or not ref.strip():
        raise SceneError(
            f"{w}.mesh", f"must be a file name (relative to the scene file), got {_show(ref)}"
        )
    path = (base_dir / ref).resolve()
    if mesh_roots is not None and not any(
        path.is_relative_to(Path(root).resolve()) for root in mesh_roots
    ):
        raise SceneError(
            f"{w}.mesh", f"{ref!r} is outside the scene's folder; keep meshes beside the scene"
        )
    scale = _number(om.get("scale", MeshShape.scale), f"{w}.scale", positive=True)
    pose = _mapping(om.get("pose", {}), f"{w}.pose")
    _check_keys(pose, _POSE, f"{w}.pose")
    xyz = _triple(pose.get("xyz", [0.0, 0.0, 0.0]), f"{w}.pose.xyz")
    rpy = _triple(pose.get("rpy", [0.0, 0.0, 0.0]), f"{w}.pose.rpy")
    try:
        shape = read_mesh(str(path), scale, xyz, rpy)
    except ValueError as e:
        raise SceneError(f"{w}.mesh", str(e)) from None
    v = shape.vertices_m
    lo, hi = v.min(axis=0), v.max(axis=0)
    span = float((hi - lo).max())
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


def _triple(v: object, where: str) -> tuple[float, float, float]:
    if not isinstance(v, list) or len(v) != 3:
        raise SceneError(where, f"must be a list of 3 numbers, got {_show(v)}")
    return (
        _number(v[0], f"{where}[0]"),
        _number(v[1], f"{where}[1]"),
        _number(v[2], f"{where}[2]"),
    )


def _parse_cost(doc: Mapping[str, Any], shape: tuple[int, int]) -> CostSpec:
    cdoc = _mapping(doc.get("cost", {}), "cost")
    _check_keys(cdoc, _COST, "cost")
    method = cdoc.get("method", CostSpec.method)
    if method not in METHODS:
        raise SceneError("cost.method", f"must be one of {', '.join(METHODS)}, got {_show(method)}")
    cval = cdoc.get("C", "auto")
    if cval == "auto":
        C = None
    elif (
        isinstance(cval, (int, float))
        and not isinstance(cval, bool)
        and math.isfinite(cval)
        and cval > 0
    ):
        C = float(cval)
    else:
        raise SceneError("cost.C", f"must be 'auto' or a finite number > 0, got {_show(cval)}")
    combine = cdoc.get("combine", CostSpec.combine)
    if combine not in COMBINES:
        raise SceneError(
            "cost.combine", f"must be one of {', '.join(COMBINES)}, got {_show(combine)}"
        )
    weighting = cdoc.get("weighting", CostSpec.weighting)
    if weighting not in WEIGHTINGS:
        raise SceneError(
            "cost.weighting", f"must be one of {', '.join(WEIGHTINGS)}, got {_show(weighting)}"
        )
    rings, egrid = _parse_empirical(cdoc.get("empirical"), shape)
    return CostSpec(method, C, combine, rings, egrid, weighting)


def _parse_empirical(
    edoc_: object, shape: tuple[int, int]
) -> tuple[tuple[float, ...] | None, tuple[tuple[float, ...], ...] | None]:
    """(rings, grid) of cost.empirical: the default rings when it is absent."""
    if edoc_ is None:
        return CostSpec.rings, None
    edoc = _mapping(edoc_, "cost.empirical")
    _check_keys(edoc, _EMP, "cost.empirical")
    if "rings" in edoc and "grid" in edoc:
        raise SceneError("cost.empirical", "give either rings or grid, not both")
    if "rings" in edoc:
        rv = edoc["rings"]
        if not isinstance(rv, list) or not rv:
            raise SceneError(
                "cost.empirical.rings", f"must be a non-empty list of numbers > 0, got {_show(rv)}"
            )
        rings = tuple(
            _number(v, f"cost.empirical.rings[{k}]", positive=True) for k, v in enumerate(rv)
        )
        return rings, None
    if "grid" not in edoc:
        return CostSpec.rings, None
    rows = edoc["grid"]
    nx, nz = shape
    if not isinstance(rows, list) or len(rows) != nz:
        n = len(rows) if isinstance(rows, list) else _tname(rows)
        raise SceneError(
            "cost.empirical.grid", f"must have nz = {nz} rows of nx = {nx} numbers, got {n} rows"
        )
    for k, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != nx:
            n = len(row) if isinstance(row, list) else _tname(row)
            raise SceneError(f"cost.empirical.grid[{k}]", f"must have nx = {nx} numbers, got {n}")
    egrid = tuple(
        tuple(_number(v, f"cost.empirical.grid[{k}][{c}]", minimum=0.0) for c, v in enumerate(row))
        for k, row in enumerate(rows)
    )
    return None, egrid


def _parse_search(doc: Mapping[str, Any]) -> SearchSpec:
    sdoc = _mapping(doc.get("search", {}), "search")
    _check_keys(sdoc, _SEARCH, "search")
    conn = sdoc.get("connectivity", SearchSpec.connectivity)
    if conn not in CONNECTIVITIES or isinstance(conn, bool):
        raise SceneError("search.connectivity", f"must be 4 or 8, got {_show(conn)}")
    return SearchSpec(
        connectivity=conn,
        heuristic_weight=_number(
            sdoc.get("heuristic_weight", SearchSpec.heuristic_weight),
            "search.heuristic_weight",
            minimum=1.0,
        ),
        arm_constraints=_bool(
            sdoc.get("arm_constraints", SearchSpec.arm_constraints), "search.arm_constraints"
        ),
        arm_margin_m=_number(
            sdoc.get("arm_margin", SearchSpec.arm_margin_m), "search.arm_margin", minimum=0.0
        ),
    )


def _parse_trajectory(doc: Mapping[str, Any]) -> TrajectorySpec:
    tdoc = _mapping(doc.get("trajectory", {}), "trajectory")
    _check_keys(tdoc, _TRAJ, "trajectory")
    return TrajectorySpec(
        smoothing=_bool(tdoc.get("smoothing", TrajectorySpec.smoothing), "trajectory.smoothing"),
        max_acceleration=_number(
            tdoc.get("max_acceleration", TrajectorySpec.max_acceleration),
            "trajectory.max_acceleration",
            positive=True,
        ),
    )


def _endpoint(doc: Mapping[str, Any], key: str, grid: Grid) -> Endpoint:
    ck = f"{key}_cell"
    if key in doc and ck in doc:
        raise SceneError(key, f"give either {key}: [x, z] or {ck}: [i, j], not both")
    if ck in doc:
        v = doc[ck]
        if not isinstance(v, list) or len(v) != 2:
            raise SceneError(ck, f"must be a list of 2 integers [i, j], got {_show(v)}")
        i = _int(v[0], f"{ck}[0]", 0)
        j = _int(v[1], f"{ck}[1]", 0)
        if i >= grid.shape[0] or j >= grid.shape[1]:
            raise SceneError(
                ck, f"cell ({i}, {j}) is outside the {grid.shape[0]}x{grid.shape[1]} grid"
            )
        return Endpoint(cell=(i, j))
    elif key in doc:
        xz = _pair(doc[key], key)
        (x0, x1), (z0, z1) = grid.x_range, grid.z_range
        if not (x0 <= xz[0] <= x1 and z0 <= xz[1] <= z1):
            raise SceneError(
                key,
                f"({xz[0]:g}, {xz[1]:g}) m is outside the plane x [{x0:g}, {x1:g}], z [{z0:g}, {z1:g}]",
            )
        return Endpoint(xz_m=xz)
    raise SceneError(key, f"missing; give {key}: [x, z] in metres or {ck}: [i, j]")


# ------------------------------------------------------------------------- dumping


def scene_to_dict(scene: Scene, mesh_dir: Path | None = None) -> dict[str, Any]:
    """The YAML mapping of a scene; ``parse_scene(scene_to_dict(s))`` rebuilds ``s``.

    Mesh files are written relative to ``mesh_dir`` (default: the scene's own folder)
    when they lie inside it, else as absolute paths.
    """
    cost: dict[str, Any] = {
        "method": scene.cost.method,
        "C": "auto" if scene.cost.C is None else scene.cost.C,
        "combine": scene.cost.combine,
        "weighting": scene.cost.weighting,
    }
    if scene.cost.empirical_grid is not None:
        cost["empirical"] = {"grid": [list(r) for r in scene.cost.empirical_grid]}
    elif scene.cost.rings is not None:
        cost["empirical"] = {"rings": list(scene.cost.rings)}
    base = scene.base_dir if mesh_dir is None else mesh_dir
    doc: dict[str, Any] = {
        "name": scene.name,
        "plane": {
            "origin": list(scene.origin_m),
            "size": list(scene.size_m),
            "rail": scene.plane_y_m,
        },
        "grid": list(scene.shape),
        "obstacles": [
            {"name": o.name, **shape_to_dict(o.shape, base), "weight": o.weight}
            for o in scene.obstacles
        ],
    }
    for key, ep in (("start", scene.start), ("goal", scene.goal)):
        doc[key if ep.xz_m is not None else f"{key}_cell"] = ep.to_yaml()
    doc["cost"] = cost
    doc["search"] = {
        "connectivity": scene.search.connectivity,
        "heuristic_weight": scene.search.heuristic_weight,
        "arm_constraints": scene.search.arm_constraints,
        "arm_margin": scene.search.arm_margin_m,
    }
    doc["trajectory"] = {
        "smoothing": scene.trajectory.smoothing,
        "max_acceleration": scene.trajectory.max_acceleration,
    }
    return doc


def shape_to_dict(shape: Shape, mesh_dir: Path) -> dict[str, Any]:
    """The scene-file keys of one shape (``rect`` / ``polygon`` / ``mesh`` ...)."""
    if isinstance(shape, MeshShape):
        path = Path(shape.source)
        ref = str(path.relative_to(mesh_dir)) if path.is_relative_to(mesh_dir) else str(path)
        out: dict[str, Any] = {"mesh": ref}
        if shape.scale != 1.0:
            out["scale"] = shape.scale
        if any(shape.xyz_m) or any(shape.rpy_rad):
            out["pose"] = {"xyz": list(shape.xyz_m), "rpy": list(shape.rpy_rad)}
        return out
    out = (
        {"rect": list(shape.rect_m)}
        if isinstance(shape, RectShape)
        else {"polygon": [list(v) for v in shape.vertices_m]}
    )
    if shape.depth_m is not None:
        out["depth"] = list(shape.depth_m)
    return out


def dump_scene(scene: Scene, mesh_dir: Path | None = None) -> str:
    """Scene -> YAML text (block style, key order as in the README)."""
    return yaml.safe_dump(scene_to_dict(scene, mesh_dir), sort_keys=False, default_flow_style=None)
