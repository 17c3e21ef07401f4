"""What every kind of obstacle shape knows: the contract a new kind implements.

A kind is one frozen dataclass deriving from :class:`ShapeKind` (as mink's tasks derive
from ``Task``): its scene-file keys and how it reads and writes them, its extent along
the rail, its section over the arm's slab (a :class:`Footprint`), its extent in the
working plane, its 3-D solid for the certificate and how the editor moves it. Nothing
outside :mod:`app.scene.shapes` asks which kind a shape is.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from app.errors import SceneError
from app.scene import checks
from app.scene.grid import Grid
from app.scene.shapes.footprint import Footprint, rasterize

Y_UNBOUNDED_M = 1.0e3
"""Half-length along the rail of an obstacle written without ``depth``: it extends
across any plane the rail can reach (a solid this long is what the 3-D check uses)."""
UNBOUNDED_Y_M = (-Y_UNBOUNDED_M, Y_UNBOUNDED_M)


@dataclass(frozen=True)
class ShapeContext:
    """What reading a shape's keys needs besides the keys."""

    grid: Grid
    """The planning plane (a shape lying wholly outside it is an error)."""
    base_dir: Path
    """The folder mesh files are relative to."""
    mesh_roots: Sequence[Path] | None = None
    """Folders mesh files must lie in; None = anywhere."""


# The 3-D solids an obstacle is made of, as plain arrays: the certificate turns each
# into its collision object (coal is not imported by the scene layer).


@dataclass(frozen=True, eq=False)
class BoxSolid:
    """An axis-aligned box, world metres."""

    lo_m: np.ndarray
    """(3,) the low corner (x, y, z)."""
    hi_m: np.ndarray
    """(3,) the high corner."""


@dataclass(frozen=True, eq=False)
class ConvexSolid:
    """The convex hull of its vertices."""

    vertices_m: np.ndarray
    """(n, 3) world metres."""


@dataclass(frozen=True, eq=False)
class MeshSolid:
    """A triangle surface (closed or not) in the world frame."""

    vertices_m: np.ndarray
    """(n, 3) world metres."""
    faces: np.ndarray
    """(f, 3) int64 triangles."""


Solid = BoxSolid | ConvexSolid | MeshSolid


class ShapeKind:
    """The behaviour every obstacle shape has (subclasses are frozen dataclasses)."""

    kind: ClassVar[str]
    """The scene-file key that names the kind (``rect``, ``polygon``, ``mesh``)."""
    yaml_keys: ClassVar[tuple[str, ...]]
    """Every key an obstacle entry of this kind may have besides name and weight, the
    kind's own key first."""
    hint: ClassVar[str]
    """How the kind is written, for messages (``rect: [xmin, zmin, xmax, zmax]``)."""
    must_meet_slab: ClassVar[bool] = False
    """An obstacle that misses the carry arm's slab is a mistake (a mesh posed where
    the arm never works), not an obstacle with a depth chosen elsewhere."""

    # ------------------------------------------------------------------ scene file

    @classmethod
    def parse(cls, entry: Mapping[str, Any], where: str, ctx: ShapeContext) -> ShapeKind:
        """The shape of an obstacle entry (``where``: its key path); raises SceneError."""
        raise NotImplementedError

    @classmethod
    def foreign_key(cls, key: str, value: object, owners: Sequence[str]) -> str | None:
        """Why an entry of this kind may not have ``key`` (a key of the kinds
        ``owners``), or None when its value says nothing (is left as it is)."""
        return f"only a {' or '.join(owners)} obstacle has {key}; this one is a {cls.kind}"

    def to_yaml(self, mesh_dir: Path) -> dict[str, Any]:
        """The entry's keys of this shape (files written relative to ``mesh_dir``)."""
        raise NotImplementedError

    @classmethod
    def move_entry(
        cls, entry: dict[str, Any], dx_m: float, dz_m: float, snap: Callable[[float], float]
    ) -> None:
        """Move an obstacle entry of this kind by (dx, dz) in the plane, in place, in
        its own keys; ``snap`` rounds each coordinate written."""
        raise NotImplementedError

    def source_files(self) -> tuple[str, ...]:
        """The files the shape was read from (what an export must carry along)."""
        return ()

    # ------------------------------------------------------------------- geometry

    def y_range(self, unbounded_m: tuple[float, float] = UNBOUNDED_Y_M) -> tuple[float, float]:
        """The shape's own extent along the rail, metres; a shape written without a
        depth spans ``unbounded_m`` (default: the whole rail; the drawing passes a
        short span about the plane)."""
        raise NotImplementedError

    def xz_bounds(self) -> tuple[float, float, float, float]:
        """(xmin, zmin, xmax, zmax) of the whole shape in the plane's axes, metres."""
        raise NotImplementedError

    def footprint(self, slab_m: tuple[float, float]) -> Footprint:
        """The section over the slab y in [slab_m[0], slab_m[1]] (closed): empty when
        the shape's extent along the rail misses the slab."""
        lo, hi = slab_m
        ylo, yhi = self.y_range()
        if yhi < lo or ylo > hi:
            return Footprint((), (ylo, yhi), ())
        return self._section(slab_m)

    def _section(self, slab_m: tuple[float, float]) -> Footprint:
        """The footprint of a shape that meets the slab."""
        raise NotImplementedError

    def solids(self) -> tuple[Solid, ...]:
        """The 3-D solid the certificate checks, as parts whose union it is."""
        raise NotImplementedError


class Prism(ShapeKind):
    """A shape drawn in the working plane and extruded along the rail over its
    ``depth: [ymin, ymax]`` (none: the whole rail)."""

    depth_m: tuple[float, float] | None

    @classmethod
    def parse(cls, entry: Mapping[str, Any], where: str, ctx: ShapeContext) -> ShapeKind:
        depth = None
        if entry.get("depth") is not None:
            d = checks.pair(entry["depth"], f"{where}.depth", "[ymin, ymax]")
            if not d[0] < d[1]:
                raise SceneError(f"{where}.depth", f"needs ymin < ymax, got {checks.show(list(d))}")
            depth = d
        shape = cls._parse_outline(entry[cls.kind], f"{where}.{cls.kind}", depth)
        # Which cells it blocks depends on the arm's slab (the planner knows it); that
        # it meets the plane at all does not.
        grid = ctx.grid
        if not rasterize(grid, (shape.footprint((-np.inf, np.inf)),))[0].any():
            raise SceneError(
                f"{where}.{cls.kind}",
                f"lies entirely outside the plane x [{grid.x_range[0]:g}, {grid.x_range[1]:g}], "
                f"z [{grid.z_range[0]:g}, {grid.z_range[1]:g}]",
            )
        return shape

    @classmethod
    def _parse_outline(cls, value: object, where: str, depth: tuple[float, float] | None) -> Prism:
        """The shape from the value of its own key (``where``: that key's path)."""
        raise NotImplementedError

    def _outline_yaml(self) -> Any:
        """The value of the kind's own key."""
        raise NotImplementedError

    def to_yaml(self, mesh_dir: Path) -> dict[str, Any]:
        out: dict[str, Any] = {self.kind: self._outline_yaml()}
        if self.depth_m is not None:
            out["depth"] = list(self.depth_m)
        return out

    def y_range(self, unbounded_m: tuple[float, float] = UNBOUNDED_Y_M) -> tuple[float, float]:
        return unbounded_m if self.depth_m is None else self.depth_m

    def _pieces(self) -> tuple[tuple[np.ndarray, bool], ...]:
        """The outline's convex pieces (k, 2) [x, z], each with whether it is an
        axis-aligned rectangle."""
        raise NotImplementedError

    def _section(self, slab_m: tuple[float, float]) -> Footprint:
        # A prism's section is its outline wherever its depth meets the slab.
        pieces = self._pieces()
        return Footprint(tuple(p for p, _ in pieces), self.y_range(), tuple(a for _, a in pieces))

    def solids(self) -> tuple[Solid, ...]:
        y0, y1 = self.y_range()
        return tuple(ConvexSolid(prism_vertices(p, y0, y1)) for p, _ in self._pieces())


def prism_vertices(piece: np.ndarray, y0: float, y1: float) -> np.ndarray:
    """(2k, 3) vertices of the prism piece (k, 2) [x, z] x [y0, y1]."""
    k = len(piece)
    lo = np.column_stack([piece[:, 0], np.full(k, y0), piece[:, 1]])
    hi = np.column_stack([piece[:, 0], np.full(k, y1), piece[:, 1]])
    return np.concatenate([lo, hi])
