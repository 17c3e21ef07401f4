"""The heat map of a cost field: its colour scale, its image and its PNG (no viser)."""

from __future__ import annotations

import functools
import math
import struct
import zlib
from dataclasses import dataclass

import numpy as np

from app.ui.palette import INFEASIBLE_COLOUR, obstacle_colour

HEAT_RAMP = ("PuBu", 0.05, 0.85)
"""matplotlib colormap and the part of it the heat map uses (white-ish to dark blue)."""
MAX_DISPLAY_CELLS = 200
"""Heat maps above this many cells per side are shown downsampled."""
TARGET_IMAGE_PX = 480
"""Small grids are upscaled (nearest) to about this size so PNG cells stay sharp."""
PLANE_ALPHA = 0.72
"""Opacity of the heat map (the working plane): the carry arm's forearm runs a few cm
behind it (+y), and an opaque plane cut the arm in two and hid the closest pair."""


@functools.lru_cache(maxsize=8)
def _stripes(h: int, w: int, width: int) -> np.ndarray:
    """(h, w) bool diagonal stripes, ``width`` pixels wide (cached: sizes repeat)."""
    out = ((np.arange(h)[:, None] + np.arange(w)[None, :]) // width) % 2 == 0
    out.setflags(write=False)
    return out


def display_step(shape: tuple[int, ...]) -> int:
    """Stride that brings a grid down to at most MAX_DISPLAY_CELLS per side."""
    return max(1, math.ceil(max(shape) / MAX_DISPLAY_CELLS))


def block_any(mask: np.ndarray, step: int) -> np.ndarray:
    """(nx, nz) bool -> (ceil(nx / step), ceil(nz / step)): True where any cell of the
    step x step block is (so a sparse set such as the expanded cells stays visible)."""
    if step == 1:
        return np.asarray(mask, dtype=bool)
    nx, nz = mask.shape
    bx, bz = -(-nx // step), -(-nz // step)
    pad = np.zeros((bx * step, bz * step), dtype=bool)
    pad[:nx, :nz] = mask
    return np.asarray(pad.reshape(bx, step, bz, step).any(axis=(1, 3)))


@dataclass(frozen=True)
class HeatScale:
    """The heat map's colour scale for one cost field: log G from ``lo_G`` to ``hi_G``."""

    lo_G: float
    """Smallest positive finite G of the field (the light end of the ramp); 1 if none."""
    hi_G: float
    """Largest finite G (the dark end); equal to ``lo_G`` for a flat field."""
    has_zero: bool
    """Some free cell has G = 0 (the empirical method's start and goal): drawn at the
    light end, since log 0 has no place on the scale."""

    @classmethod
    def of(cls, G: np.ndarray) -> HeatScale:
        """The scale of a cost field G (nx, nz); inf (obstacle) cells are left out."""
        G = np.asarray(G, dtype=np.float64)
        positive = np.isfinite(G) & (G > 0)
        if not positive.any():
            return cls(1.0, 1.0, bool((G == 0).any()))
        lo = float(np.min(G, where=positive, initial=np.inf))
        hi = float(np.max(G, where=positive, initial=-np.inf))
        return cls(lo, hi, bool((G == 0).any()))

    @property
    def flat(self) -> bool:
        return self.hi_G <= self.lo_G * (1 + 1e-12)

    def position(self, G: np.ndarray) -> np.ndarray:
        """Where each G sits on the ramp, in [0, 1]: 0 at ``lo_G`` (and for G = 0), 1 at
        ``hi_G``, log-spaced. NaN-free for every G >= 0; inf maps to 1."""
        G = np.asarray(G, dtype=np.float64)
        if self.flat:
            return np.zeros(G.shape)
        safe = np.clip(np.nan_to_num(G, nan=self.lo_G, posinf=self.hi_G), self.lo_G, self.hi_G)
        t = np.log(safe / self.lo_G) / math.log(self.hi_G / self.lo_G)
        return np.asarray(np.clip(t, 0.0, 1.0))

    def ticks(self, n: int = 3) -> list[float]:
        """``n`` log-spaced values from ``lo_G`` to ``hi_G`` for the colour bar's labels."""
        if self.flat:
            return [self.lo_G]
        return [float(v) for v in np.geomspace(self.lo_G, self.hi_G, n)]


def ramp_rgb(t: np.ndarray) -> np.ndarray:
    """Ramp positions t in [0, 1] (any shape) -> RGB in 0..255 float, shape t.shape + (3,)."""
    from matplotlib import colormaps

    name, a, b = HEAT_RAMP
    return np.asarray(colormaps[name](a + (b - a) * np.asarray(t))[..., :3] * 255.0)


def heat_image(
    G: np.ndarray,
    masks: np.ndarray,
    feasible: np.ndarray | None,
    *,
    show_cost: bool = True,
    show_infeasible: bool = True,
    grid_lines: bool = False,
    alpha: float | None = None,
) -> np.ndarray:
    """RGB image (H, W, 3) uint8 of a cost field, first row = lowest z; with ``alpha``
    RGBA (H, W, 4) of that constant opacity (made per cell, before upscaling).

    G: (nx, nz) cost (inf on obstacles, any value >= 0 elsewhere); masks: (q, nx, nz)
    per obstacle; feasible: (nx, nz) bool or None. Free cells: G on the white-to-blue
    ramp of :class:`HeatScale` (log-scaled; G = 0 at the light end); obstacle cells: the
    obstacle's colour; arm-infeasible free cells: light grey stripes.
    Grids finer than MAX_DISPLAY_CELLS per side are sampled every ``display_step``
    cells *before* colouring (the browser needs no more, and colouring 1e6 cells costs
    tens of milliseconds); the colour scale still spans the whole grid's G.
    """
    step = display_step(G.shape)
    G_full = np.asarray(G)
    G = G_full[::step, ::step]
    masks = np.asarray(masks)[:, ::step, ::step]
    nx, nz = G.shape
    occupied = masks.any(axis=0)
    free = ~occupied & np.isfinite(G)
    rgb = np.full((nx, nz, 3), 250.0)
    if show_cost and free.any():
        # The scale spans every free cell of the full grid, not only the sampled ones.
        t = HeatScale.of(G_full).position(G[free])
        rgb[free] = ramp_rgb(t)
    for r in range(masks.shape[0]):
        rgb[masks[r]] = np.array(obstacle_colour(r), dtype=np.float64) * 0.85
    infeasible = np.zeros((nx, nz), dtype=bool)
    if show_infeasible and feasible is not None:
        infeasible = ~np.asarray(feasible)[::step, ::step] & ~occupied
        rgb[infeasible] = INFEASIBLE_COLOUR
    # (x, z) -> image (row = z, column = x). viser 1.1.1 draws image row 0 at the
    # local -y edge once the plane is rotated into world x-z (seen in a screenshot).
    cells = np.transpose(rgb, (1, 0, 2)).astype(np.uint8)
    if alpha is not None:
        cells = np.concatenate([cells, np.full(cells.shape[:2] + (1,), round(alpha * 255))], -1)
        cells = cells.astype(np.uint8)
    stripes_on = np.ascontiguousarray(infeasible.T)
    sz, sx, ch = cells.shape
    k = max(1, TARGET_IMAGE_PX // max(sx, sz))
    # nearest upscale (sz*k, sx*k, ch), one copy
    img = np.broadcast_to(cells[:, None, :, None, :], (sz, k, sx, k, ch)).reshape(
        sz * k, sx * k, ch
    )
    if stripes_on.any():
        big = np.broadcast_to(stripes_on[:, None, :, None], (sz, k, sx, k)).reshape(sz * k, sx * k)
        img[big & _stripes(sz * k, sx * k, max(2, k // 3)), :3] = (INFEASIBLE_COLOUR * 0.75).astype(
            np.uint8
        )
    if grid_lines and k >= 4:
        img[::k] = (img[::k] * 0.8).astype(np.uint8)
        img[:, ::k] = (img[:, ::k] * 0.8).astype(np.uint8)
    return img


def with_alpha(rgb: np.ndarray, alpha: float = PLANE_ALPHA) -> np.ndarray:
    """(H, W, 3) uint8 -> (H, W, 4) with a constant opacity (viser draws images with a
    transparent material: what lies behind the plane shows through)."""
    out = np.empty(rgb.shape[:2] + (4,), dtype=np.uint8)
    out[..., :3] = rgb
    out[..., 3] = round(alpha * 255)
    return out


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png_bytes(rgba: np.ndarray, level: int = 1) -> bytes:
    """(H, W, 4) uint8 -> a lossless PNG, every row "Up"-filtered, zlib ``level``.

    The heat map is upscaled with whole rows repeated, so Up-filtered rows are mostly
    zeros: at 480 x 480 this takes ~4 ms where viser's encoder (PIL, level 6, adaptive
    filters) took ~35 ms of every publish, for a file about 1.7x as large (~15 kB)."""
    img = np.ascontiguousarray(rgba, dtype=np.uint8)
    h, w, c = img.shape
    assert c == 4, f"png_bytes takes (H, W, 4) RGBA, got {img.shape}"
    rows = img.reshape(h, w * 4)
    raw = np.empty((h, 1 + w * 4), dtype=np.uint8)
    raw[:, 0] = 2  # filter type Up (the first row's "up" is zeros: it stays itself)
    raw[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=raw[1:, 1:])  # modulo 256, as PNG defines Up
    header = struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0)  # 8 bit RGBA, no interlace
    return (
        b"\x89PNG\r\n\x1a\n"
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", zlib.compress(raw.tobytes(), level))
        + _chunk(b"IEND", b"")
    )
