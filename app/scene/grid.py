"""The planning grid: metres <-> cells (rasterizing obstacles is :mod:`app.scene.shapes`).

Cell (i, j) covers [x0 + i dx, x0 + (i+1) dx] x [z0 + j dz, z0 + (j+1) dz]; arrays are
indexed ``[i, j]`` with shape (nx, nz): i along x, j along z.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Scene coordinates are written in decimal metres (0.35, 0.19, ...) that are not exact
# in binary; without a tolerance an edge lying exactly on a cell boundary would
# rasterize one cell too many, or a start at 0.15 would fall into the cell below.
EDGE_TOL = 1e-9


@dataclass(frozen=True)
class Grid:
    origin_m: tuple[float, float]
    """(x, z) of the lower-left corner of cell (0, 0), metres."""
    size_m: tuple[float, float]
    """(width along x, height along z), metres."""
    shape: tuple[int, int]
    """(nx, nz)."""

    @property
    def dx(self) -> float:
        return self.size_m[0] / self.shape[0]

    @property
    def dz(self) -> float:
        return self.size_m[1] / self.shape[1]

    @property
    def x_range(self) -> tuple[float, float]:
        return (self.origin_m[0], self.origin_m[0] + self.size_m[0])

    @property
    def z_range(self) -> tuple[float, float]:
        return (self.origin_m[1], self.origin_m[1] + self.size_m[1])

    def contains(self, xz_m: tuple[float, float]) -> bool:
        (x0, x1), (z0, z1) = self.x_range, self.z_range
        return x0 <= xz_m[0] <= x1 and z0 <= xz_m[1] <= z1

    def cell_of(self, xz_m: tuple[float, float]) -> tuple[int, int]:
        """The cell containing a point (a point on a shared edge goes to the higher cell;
        the plane's far edges belong to the last cells). Raises ValueError outside."""
        if not self.contains(xz_m):
            (x0, x1), (z0, z1) = self.x_range, self.z_range
            raise ValueError(
                f"({xz_m[0]:g}, {xz_m[1]:g}) m is outside the plane x [{x0:g}, {x1:g}], z [{z0:g}, {z1:g}]"
            )
        i = math.floor((xz_m[0] - self.origin_m[0]) / self.dx + EDGE_TOL)
        j = math.floor((xz_m[1] - self.origin_m[1]) / self.dz + EDGE_TOL)
        return (min(max(i, 0), self.shape[0] - 1), min(max(j, 0), self.shape[1] - 1))

    def centres_of(self, cells: np.ndarray) -> np.ndarray:
        """(k, 2) int cells -> (k, 2) float64 cell centres (x, z) in metres."""
        cells = np.asarray(cells)
        out = np.empty(cells.shape, dtype=np.float64)
        out[..., 0] = self.origin_m[0] + (cells[..., 0] + 0.5) * self.dx
        out[..., 1] = self.origin_m[1] + (cells[..., 1] + 0.5) * self.dz
        return out

    def centres(self) -> np.ndarray:
        """(nx, nz, 2) float64: the centre (x, z) of every cell, metres (the values of
        :meth:`centres_of` for every cell, broadcast from one row and one column: a
        1000 x 1000 grid's index arrays cost 8x more than the result)."""
        nx, nz = self.shape
        out = np.empty((nx, nz, 2), dtype=np.float64)
        out[..., 0] = (self.origin_m[0] + (np.arange(nx) + 0.5) * self.dx)[:, None]
        out[..., 1] = (self.origin_m[1] + (np.arange(nz) + 0.5) * self.dz)[None, :]
        return out

    def cell_range(
        self, rect_m: tuple[float, float, float, float] | np.ndarray
    ) -> tuple[int, int, int, int]:
        """Inclusive (i_lo, j_lo, i_hi, j_hi) of the cells a rectangle overlaps with positive
        area, clipped to the grid; i_lo > i_hi (or j_lo > j_hi) when it overlaps none."""
        xmin, zmin, xmax, zmax = (float(v) for v in rect_m)
        x0, z0 = self.origin_m
        # Clip to one cell beyond the plane first: the result is the same, and a huge
        # coordinate (1e306 m is a valid float) cannot overflow the division to inf.
        (xa, xb), (za, zb) = self.x_range, self.z_range
        xmin, xmax = (min(max(v, xa - self.dx), xb + self.dx) for v in (xmin, xmax))
        zmin, zmax = (min(max(v, za - self.dz), zb + self.dz) for v in (zmin, zmax))
        i_lo = math.floor((xmin - x0) / self.dx + EDGE_TOL)
        i_hi = math.ceil((xmax - x0) / self.dx - EDGE_TOL) - 1
        j_lo = math.floor((zmin - z0) / self.dz + EDGE_TOL)
        j_hi = math.ceil((zmax - z0) / self.dz - EDGE_TOL) - 1
        return (
            max(i_lo, 0),
            max(j_lo, 0),
            min(i_hi, self.shape[0] - 1),
            min(j_hi, self.shape[1] - 1),
        )
