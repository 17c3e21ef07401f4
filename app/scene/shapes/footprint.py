"""Footprints: an obstacle as the planner sees it, and their cells on the grid.

Every kind of shape turns into a :class:`Footprint` (the convex pieces of its section
in the working plane over the carry arm's slab); rasterization, the cost field, the
in-plane collision model and the drawing take footprints only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.scene.grid import EDGE_TOL, Grid


@dataclass(frozen=True, eq=False)
class Footprint:
    """An obstacle as the planner and the collision checks see it."""

    pieces: tuple[np.ndarray, ...]
    """Convex polygons (k, 2) [x, z] in metres, counter-clockwise, whose union is the
    obstacle's section over the slab; empty when the obstacle misses the slab."""
    y_range_m: tuple[float, float]
    """Extent along the rail of what the pieces stand for, metres."""
    axis_aligned: tuple[bool, ...]
    """Per piece: it is an axis-aligned rectangle (rasterized by the rectangle rule)."""

    @property
    def empty(self) -> bool:
        return not self.pieces

    @property
    def bounds_m(self) -> tuple[float, float, float, float] | None:
        """(xmin, zmin, xmax, zmax) of the pieces, or None when empty."""
        if not self.pieces:
            return None
        v = np.concatenate(self.pieces)
        return (
            float(v[:, 0].min()),
            float(v[:, 1].min()),
            float(v[:, 0].max()),
            float(v[:, 1].max()),
        )


def rasterize(grid: Grid, footprints: tuple[Footprint, ...]) -> np.ndarray:
    """(q, nx, nz) bool: cell (i, j) belongs to obstacle r when its square overlaps the
    footprint with positive area (touching along an edge or at a corner does not count;
    edges are compared with a 1e-9-cell tolerance, as :meth:`Grid.cell_range`)."""
    masks = np.zeros((len(footprints), *grid.shape), dtype=bool)
    for r, fp in enumerate(footprints):
        for piece, aligned in zip(fp.pieces, fp.axis_aligned, strict=True):
            if aligned:
                i_lo, j_lo, i_hi, j_hi = grid.cell_range(
                    (piece[0, 0], piece[0, 1], piece[2, 0], piece[2, 1])
                )
                if i_lo <= i_hi and j_lo <= j_hi:
                    masks[r, i_lo : i_hi + 1, j_lo : j_hi + 1] = True
            else:
                _raster_convex(grid, piece, masks[r])
    return masks


def _raster_convex(grid: Grid, piece: np.ndarray, out: np.ndarray) -> None:
    """Mark the cells whose square overlaps the convex polygon (k, 2) with positive area.

    In cell units (u, w): column i's square spans [i + tol, i + 1 - tol] once shrunk by
    the edge tolerance. The polygon meets that strip with positive area iff its u range
    overlaps the strip's interior; the section is convex, so its w range (from the
    vertices inside the strip and the edges' crossings of the strip's sides) decides
    the rows exactly as the rectangle rule does.
    """
    import shapely

    nx, nz = grid.shape
    (x0, z0), dx, dz = grid.origin_m, grid.dx, grid.dz
    # Clip to one cell beyond the plane first, as Grid.cell_range does: huge coordinates
    # cannot overflow, and what lies inside the plane is the same.
    (xa, xb), (za, zb) = grid.x_range, grid.z_range
    clipped = shapely.clip_by_rect(shapely.Polygon(piece), xa - dx, za - dz, xb + dx, zb + dz)
    if clipped.is_empty or clipped.area <= 0.0 or clipped.geom_type != "Polygon":
        return
    v = np.asarray(clipped.exterior.coords)[:-1]
    u = (v[:, 0] - x0) / dx
    w = (v[:, 1] - z0) / dz
    tol = EDGE_TOL
    i_lo = max(math.floor(float(u.min()) + tol), 0)
    i_hi = min(math.ceil(float(u.max()) - tol) - 1, nx - 1)
    if i_lo > i_hi:
        return
    ua, wa = u, w
    ub, wb = np.roll(u, -1), np.roll(w, -1)
    for i in range(i_lo, i_hi + 1):
        a, b = i + tol, i + 1 - tol
        if not (float(u.min()) < b and float(u.max()) > a):
            continue
        ws = list(w[(u >= a) & (u <= b)])
        for s in (a, b):
            cross = (np.minimum(ua, ub) <= s) & (np.maximum(ua, ub) >= s) & (ua != ub)
            if cross.any():
                t = (s - ua[cross]) / (ub[cross] - ua[cross])
                ws.extend(wa[cross] + t * (wb[cross] - wa[cross]))
        if not ws:
            continue
        j_lo = max(math.floor(min(ws) + tol), 0)
        j_hi = min(math.ceil(max(ws) - tol) - 1, nz - 1)
        if j_lo <= j_hi:
            out[i, j_lo : j_hi + 1] = True
