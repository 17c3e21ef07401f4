"""The app's one palette: every colour drawn in 3-D and in the panel's legend."""

from __future__ import annotations

import numpy as np

# One palette for everything drawn, chosen so that no two kinds of thing share a hue and
# each stays apart for colour-blind viewers too: the robot keeps its URDF colours (carry
# arm orange, weld arm blue, frame grey); the heat map is white to blue; obstacles take
# muted, mid-light tones (Paul Tol's "muted" and "light" schemes without orange, blue,
# green, yellow and purple); the paths are dark and saturated (black grid path, magenta
# executed path, a dashed purple pinned path), so they read on every cell colour,
# including the grey stripes of arm-infeasible cells. The GUI legend uses the same names.
OBSTACLE_COLOURS: tuple[tuple[int, int, int], ...] = (
    (68, 170, 153),  # teal
    (153, 153, 51),  # olive
    (150, 140, 180),  # lavender grey
    (221, 204, 119),  # sand
    (140, 120, 100),  # grey brown
    (136, 204, 238),  # pale cyan
    (136, 34, 85),  # wine
    (90, 100, 110),  # slate
)
START_COLOUR = (0, 158, 115)
GOAL_COLOUR = (250, 210, 20)
PATH_COLOUR = (20, 20, 20)
"""The grid path (the cells whose metrics the paper reports)."""
CUP_PATH_COLOUR = (205, 20, 150)
"""The cup's executed path (the smoothed, timed trajectory), drawn thin over the cell path."""
PINNED_COLOUR = (110, 40, 170)
"""The pinned plan's grid path, drawn dashed."""
MARK_COLOUR = (240, 120, 0)
"""The path cell picked under the Result chart (orange: the closest pair has the red)."""
EXPANDED_COLOUR = (80, 80, 80)
CLOSEST_COLOUR = (230, 30, 30)
"""The 3-D check's closest pair during playback (the red of every warning here)."""
SLAB_COLOUR = (120, 120, 120)
"""The wire box of the arm's slab along the rail."""
INFEASIBLE_COLOUR = np.array([205, 205, 205], dtype=np.float64)


def obstacle_colour(r: int) -> tuple[int, int, int]:
    return OBSTACLE_COLOURS[r % len(OBSTACLE_COLOURS)]


def hex_colour(rgb: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)
