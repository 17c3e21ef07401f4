"""What one obstacle contributes to a geometry, kept across the editor's drags.

A drag changes one obstacle: the others' footprints, masks and distance fields are
the same arrays as before (:class:`Parts` caches them by shape), and a mesh moved within
the working plane has the same section moved by the same vector, so its section is
cached in the mesh's own frame (its pose's x and z taken out) and only translated.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass, replace

import numpy as np

from app.planning import cost as costmod
from app.scene import Scene
from app.scene.grid import Grid
from app.scene.shapes import Footprint, MeshShape, Shape, rasterize


@dataclass(frozen=True)
class Part:
    """One obstacle on one grid over one slab."""

    footprint: Footprint
    mask: np.ndarray
    """(nx, nz) bool: its cells (see :func:`rasterize`)."""
    dmin: np.ndarray
    """(nx, nz) float64: Dmin_r of equation (1), cells."""


OWN_FRAME_TOL_M = 1e-12
"""How far a moved mesh's vertices, its x and z taken out, may lie from the cached ones
and still be the same solid (rounding of the translation; a real change is larger)."""


class Parts:
    """Parts by (shape, slab, grid) and mesh sections by their own frame. Thread-safe."""

    def __init__(self, size: int = 16) -> None:
        self._lock = threading.Lock()
        self._parts: OrderedDict[tuple[Shape, tuple[float, float], Grid], Part] = OrderedDict()
        self._sections: OrderedDict[
            tuple[object, ...], tuple[np.ndarray, np.ndarray, Footprint]
        ] = OrderedDict()
        self._size = size

    def part(self, grid: Grid, shape: Shape, slab_m: tuple[float, float], keep: int) -> Part:
        """The obstacle's part; ``keep``: how many parts to hold (a 1000² part is 9 MB)."""
        key = (shape, slab_m, grid)
        with self._lock:
            if key in self._parts:
                self._parts.move_to_end(key)
                return self._parts[key]
        fp = self.footprint(shape, slab_m)
        mask = rasterize(grid, (fp,))
        p = Part(fp, mask[0], costmod.distance_fields(mask)[0])
        for a in (p.mask, p.dmin):
            a.setflags(write=False)  # every geometry with this obstacle holds these arrays
        with self._lock:
            self._parts[key] = p
            while len(self._parts) > max(keep, self._size):
                self._parts.popitem(last=False)
        return p

    def footprint(self, shape: Shape, slab_m: tuple[float, float]) -> Footprint:
        """``shape.footprint(slab_m)``; a mesh's from its section in its own frame."""
        if not isinstance(shape, MeshShape) or len(shape.vertices_m) == 0:
            return shape.footprint(slab_m)
        x, _, z = shape.xyz_m
        local = np.asarray(shape.vertices_m) - np.array([x, 0.0, z])
        key = (shape.source, shape.scale, shape.rpy_rad, shape.xyz_m[1], slab_m, local.shape)
        with self._lock:
            hit = self._sections.get(key)
        same = (
            hit is not None
            and np.array_equal(hit[1], shape.faces)
            and float(np.abs(hit[0] - local).max()) <= OWN_FRAME_TOL_M
        )
        if hit is None or not same:
            own = (
                shape.footprint(slab_m)
                if (x, z) == (0.0, 0.0)
                else _at_origin(shape, local, slab_m)
            )
            hit = (local, shape.faces, own)
            with self._lock:
                self._sections[key] = hit
                while len(self._sections) > self._size:
                    self._sections.popitem(last=False)
        own = hit[2]
        shift = np.array([x, z])
        return Footprint(tuple(p + shift for p in own.pieces), own.y_range_m, own.axis_aligned)

    def geometry_parts(self, scene: Scene, slab_m: tuple[float, float]) -> list[Part]:
        """Every obstacle's part, in the scene's order."""
        keep = 2 * len(scene.obstacles)
        return [self.part(scene.grid, o.shape, slab_m, keep) for o in scene.obstacles]


def _at_origin(shape: MeshShape, local: np.ndarray, slab_m: tuple[float, float]) -> Footprint:
    """The footprint of the mesh with its pose's x and z taken out."""
    local.setflags(write=False)
    return replace(shape, vertices_m=local).footprint(slab_m)


MAX_MOVED_FOR_UPDATE = 2
"""A feasibility map is updated, not remade, when at most this many obstacles changed."""
UPDATE_MIN_CELLS = 64 * 64
"""... and the grid has at least this many cells: below, the whole map costs a few
milliseconds, less than the update's three passes and their bookkeeping."""


def moved_obstacles(old: Scene, new: Scene) -> list[int] | None:
    """The obstacles that differ between two feasibility keys, or None when anything
    else does (the grid, the plane, the margin, the number of obstacles)."""
    if len(old.obstacles) != len(new.obstacles):
        return None
    if replace(new, obstacles=old.obstacles) != old:
        return None
    return [r for r, (a, b) in enumerate(zip(old.obstacles, new.obstacles, strict=True)) if a != b]
