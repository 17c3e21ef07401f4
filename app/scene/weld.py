"""The ``weld:`` key of a scene: the seams the weld gun follows and the torch angle it is
held at. Parsing and the seams' own rules only; planning a seam is the planning wing's.

A seam either runs along the rail (its ends differ only in y: the rail joint alone welds
it) or lies in one x-z plane (same y: a straight line of the nozzle in that arm plane);
any other seam is refused naming it, as is a seam joining names the scene does not have.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass, field, replace
from typing import Any, Literal

from app.errors import SceneError
from app.scene import checks
from app.scene.fields import key, read_fields, yaml_fields, yaml_keys
from app.scene.grid import Grid

SEAM_TOL_M = 1e-9
"""Two seam ends whose x and z (or y) differ by less than this are on one line along the
rail (in one plane): decimal metres in a file compare as written."""
MAX_TORCH_ANGLE_DEG = 90.0
"""Beyond +-90 degrees from straight down the gun would point upwards, out of the box."""


def torch_angle(v: object, where: str) -> float:
    """A torch angle: degrees from straight down, turned towards +x, within +-90."""
    a = checks.number(v, where)
    if abs(a) > MAX_TORCH_ANGLE_DEG:
        raise SceneError(
            where,
            f"must be a finite number in [-90, 90] (degrees from straight down, towards +x), "
            f"got {checks.show(v)}",
        )
    return a


def _names(v: object, where: str) -> tuple[str, str]:
    if not isinstance(v, list) or len(v) != 2:
        raise SceneError(
            where,
            "must be a list of 2 names [part, part] (obstacles or the payload), "
            f"got {checks.show(v)}",
        )
    a, b = (checks.text(n, f"{where}[{k}]").strip() for k, n in enumerate(v))
    if a == b:
        raise SceneError(where, f"a seam joins two different parts, got {a!r} twice")
    return (a, b)


@dataclass(frozen=True)
class Seam:
    """One weld seam: a straight line from ``from_xyz_m`` to ``to_xyz_m``."""

    name: str = field(metadata=key("name", checks.text))
    """Unique among the seams; a task step's ``weld:`` names it (default ``seam 1``, ...)."""
    from_xyz_m: tuple[float, float, float] = field(metadata=key("from", checks.triple))
    """Where the weld starts, world frame, metres."""
    to_xyz_m: tuple[float, float, float] = field(metadata=key("to", checks.triple))
    """Where it ends, world frame, metres."""
    torch_angle_deg: float = field(default=0.0, metadata=key("torch_angle_deg", torch_angle))
    """The gun's +z from straight down, towards +x, degrees (default: the job's
    ``weld.torch_angle_deg``; a seam whose angle equals it follows it)."""
    speed_mps: float = field(default=0.01, metadata=key("speed_mps", checks.positive))
    """Speed of the nozzle along the seam, m/s."""
    standoff_m: float = field(default=0.015, metadata=key("standoff", checks.positive))
    """``weld_tip`` is held this far back from the seam along the gun's +z, metres."""
    between: tuple[str, str] = field(default=("", ""), metadata=key("between", _names))
    """The two parts the seam joins: obstacle names or the payload's name (the placed
    part); the gun may come closer than the margin to these two while welding."""

    @property
    def kind(self) -> Literal["rail", "plane"]:
        """``rail``: only y changes (welded by the rail joint alone); ``plane``: both ends
        at one y (a straight nozzle line in that x-z plane)."""
        return "plane" if abs(self.to_xyz_m[1] - self.from_xyz_m[1]) <= SEAM_TOL_M else "rail"

    @property
    def length_m(self) -> float:
        return math.dist(self.from_xyz_m, self.to_xyz_m)


@dataclass(frozen=True)
class Weld:
    """The job's welding: its default torch angle and its seams (none: no welding)."""

    torch_angle_deg: float = field(default=0.0, metadata=key("torch_angle_deg", torch_angle))
    """Default for every seam and for the weld arm's moves: degrees from straight down,
    towards +x (0: the gun straight down)."""
    seams: tuple[Seam, ...] = field(default=(), metadata=key("seams"))

    def seam(self, name: str) -> Seam:
        """The seam of that name (KeyError if there is none)."""
        for s in self.seams:
            if s.name == name:
                return s
        raise KeyError(name)

    def with_torch_angle_deg(self, angle_deg: float) -> Weld:
        """This job at another default angle: the seams that followed the default follow it."""
        old = self.torch_angle_deg
        return Weld(
            angle_deg,
            tuple(
                replace(s, torch_angle_deg=angle_deg) if s.torch_angle_deg == old else s
                for s in self.seams
            ),
        )


SEAM_KEYS = yaml_keys(Seam)
WELD_KEYS = yaml_keys(Weld)


def parse_weld(doc: object, grid: Grid, part_names: Collection[str]) -> Weld:
    """The ``weld:`` mapping (``Weld()`` when absent); ``part_names``: the obstacles' and
    the payload's names a seam may join. Raises SceneError naming the key."""
    if doc is None:
        return Weld()
    m = checks.mapping(doc, "weld")
    checks.check_keys(m, WELD_KEYS, "weld")
    angle = read_fields(Weld, m, "weld").get("torch_angle_deg", 0.0)
    raw = m.get("seams", [])
    if not isinstance(raw, list):
        raise SceneError(
            "weld.seams",
            f"must be a list of seams {{from, to, between}}, got {checks.type_name(raw)}",
        )
    seams: list[Seam] = []
    seen: dict[str, int] = {}
    for k, s in enumerate(raw):
        seam = _parse_seam(s, f"weld.seams[{k}]", k, angle, grid, part_names)
        if seam.name in seen:
            raise SceneError(
                f"weld.seams[{k}].name",
                f"duplicate seam name {seam.name!r} (also weld.seams[{seen[seam.name]}])",
            )
        seen[seam.name] = k
        seams.append(seam)
    return Weld(angle, tuple(seams))


def _parse_seam(
    doc: object, w: str, k: int, angle: float, grid: Grid, part_names: Collection[str]
) -> Seam:
    m = checks.mapping(doc, w)
    checks.check_keys(m, SEAM_KEYS, w)
    for need in ("from", "to", "between"):
        if need not in m:
            raise SceneError(
                f"{w}.{need}", "missing; a seam needs from: [x, y, z], to: [x, y, z] (metres) "
                "and between: [part, part]",
            )  # fmt: skip
    values: dict[str, Any] = {"name": f"seam {k + 1}", "torch_angle_deg": angle}
    values.update(read_fields(Seam, m, w))
    values["name"] = values["name"].strip()
    seam = Seam(**values)
    a, b = seam.from_xyz_m, seam.to_xyz_m
    along_rail = abs(a[0] - b[0]) <= SEAM_TOL_M and abs(a[2] - b[2]) <= SEAM_TOL_M
    in_plane = abs(a[1] - b[1]) <= SEAM_TOL_M
    if along_rail and in_plane:
        raise SceneError(f"{w}.to", f"a seam must have a length; from and to are both {list(a)}")
    if not (along_rail or in_plane):
        raise SceneError(
            f"{w}.to",
            "a seam must run along the rail (only y changes) or lie in one x-z plane "
            f"(same y); got from {list(a)} to {list(b)}",
        )
    (x0, x1), (z0, z1) = grid.x_range, grid.z_range
    for end, p in (("from", a), ("to", b)):
        if not (x0 <= p[0] <= x1 and z0 <= p[2] <= z1):
            raise SceneError(
                f"{w}.{end}",
                f"(x, z) = ({p[0]:g}, {p[2]:g}) m is outside the plane x [{x0:g}, {x1:g}], "
                f"z [{z0:g}, {z1:g}]",
            )
    for j, n in enumerate(seam.between):
        if n not in part_names:
            valid = ", ".join(repr(p) for p in part_names) or "none"
            raise SceneError(
                f"{w}.between[{j}]",
                f"no obstacle or payload is named {n!r}; the scene's parts: {valid}",
            )
    return seam


def weld_to_dict(weld: Weld) -> dict[str, Any]:
    """The scene-file form of ``weld`` (``parse_weld`` of it rebuilds it): a seam's angle
    only where it differs from the job's."""
    seams = []
    for s in weld.seams:
        d: dict[str, Any] = {}
        for f in yaml_fields(Seam):
            if f.name == "torch_angle_deg" and s.torch_angle_deg == weld.torch_angle_deg:
                continue
            d[f.metadata["yaml"]] = f.metadata["dump"](getattr(s, f.name))
        seams.append(d)
    out: dict[str, Any] = {"torch_angle_deg": weld.torch_angle_deg}
    if seams:
        out["seams"] = seams
    return out
