"""The named readings of the paper's unstated details (heuristic, ties, what a step is)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

from app.errors import SceneError

Heuristic = Literal["min-G", "unscaled", "C", "C-all"]
GMode = Literal["accumulated", "entered"]
Ties = Literal["goal-distance", "high-g", "low-g", "fifo", "lifo", "cell"]
Steps = Literal["expanded", "generated", "pops"]

_TIES: tuple[Ties, ...] = ("goal-distance", "high-g", "low-g", "fifo", "lifo", "cell")
# Figure 8 of the paper: the formula takes more steps than the empirical G below this
# size, fewer from it on.
CROSSOVER_SIZE = 14

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class Reading:
    """One way to read the paper's unstated details: a variant of the search or of
    what is counted as a "step". Every field left at its default is the ``exact``
    reading, which is ``app.planning.search.astar`` in the paper's setting."""

    name: str
    """Short identifier, used in tables, file names and ``--readings NAME,...``."""
    summary: str
    """One line: what differs from ``exact``, and which common code does it this way."""
    heuristic: Heuristic = "min-G"
    """h = k * Manhattan (octile with 8 neighbours) distance to the goal, with k:
    ``min-G`` the smallest G of a cell other than start and goal, lowered by one step
    near a goal cheaper than that (admissible and consistent for every method; what
    ``app.planning.search.astar`` does); ``unscaled`` k = 1; ``C`` k = the formula's C for the
    formula's field (the other two methods keep ``min-G``, having no C); ``C-all``
    k = the formula's C for all three fields."""
    epsilon: float = 1.0
    """Weighted A*: f = g + epsilon * h. Dimensionless, >= 1."""
    g: GMode = "accumulated"
    """``accumulated``: g(v) = g(u) + G(v) (A*). ``entered``: g(v) = G(v), the entered
    cell's G alone, a common slip that turns A* into a best-first search on G + h."""
    ties: Ties = "goal-distance"
    """Order among open entries of equal f: ``goal-distance`` nearer the goal, then the
    lower cell (``app.planning.search.astar``); ``high-g`` / ``low-g`` larger / smaller g first,
    then first pushed; ``fifo`` first pushed (a heap entry counter); ``lifo`` last
    pushed; ``cell`` the lower cell (i, j) (a heap of (f, cell) tuples)."""
    reopen: bool = False
    """True: a closed cell whose g improves goes back on the open list and is expanded
    again (implementations without a closed check). Only matters when h is not
    consistent: epsilon > 1, the ``C`` heuristics, or ``unscaled`` on a field with a G
    below 1 (the empirical zeros)."""
    lazy: bool = False
    """True: a popped entry is expanded, with its own g, unless its cell was already
    expanded with a smaller g; a cell pushed twice before its first expansion can then
    be expanded from its older entry first (when float rounding makes both entries'
    f equal and FIFO ties pop the older), and again from the newer one. networkx's
    astar_path checks staleness only for explored nodes, so it does this. False: an
    entry whose g is no longer the cell's best is skipped."""
    steps: Steps = "expanded"
    """What a "step" is: ``expanded`` cells taken off the open list and expanded, goal
    included; ``generated`` entries pushed onto the open list, start included;
    ``pops`` every pop of the open list, stale duplicates included."""
    connectivity: int = 4
    """4 (the paper's "four-neighbor search") or 8 neighbours (no corner cutting)."""
    empirical_zero: bool = True
    """The paper's G = 0 at start and goal for the empirical method; False keeps their
    ring value."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.epsilon) and self.epsilon >= 1.0):
            raise ValueError(f"reading {self.name}: epsilon must be >= 1, got {self.epsilon}")
        if self.connectivity not in (4, 8):
            raise ValueError(f"reading {self.name}: connectivity must be 4 or 8")
        if self.ties not in _TIES:
            raise ValueError(f"reading {self.name}: unknown ties {self.ties!r}")
        if self.lazy and not self.reopen:
            raise ValueError(
                f"reading {self.name}: lazy needs reopen (an expanded cell may be expanded again)"
            )
        if self.g == "entered" and self.reopen:
            # A smaller G alone is not a shorter path: reopening on it can re-parent a
            # cell to one of its own descendants, and the parent links form a cycle.
            raise ValueError(f"reading {self.name}: g 'entered' cannot reopen cells")


EXACT = Reading("exact", "app.planning.search.astar in the paper's setting (the baseline)")

# The named set. Each reading varies one aspect of EXACT, except: ``networkx`` and
# ``redblob``, two common implementations as their code stands (heuristic, ties,
# reopening and the natural step counter together, exact to their published code on a
# grid of entering costs); and the last three, which combine h-C (the one aspect that
# gives Table 1's order on its own) with the aspects the full sweep (:func:`combinations`)
# shows move it most: neighbours, the empirical zero, ties. References are in
# docs/paper.md.
READINGS: tuple[Reading, ...] = (
    EXACT,
    Reading(
        "h-unscaled",
        "h = Manhattan distance, unscaled (pyastar2d, Red Blob Games)",
        heuristic="unscaled",
    ),
    Reading("h-C", "h = C * Manhattan for the formula (h in the formula's units)", heuristic="C"),
    Reading(
        "h-C-all", "h = C * Manhattan for all three methods (one h for all)", heuristic="C-all"
    ),
    Reading("eps-1.5", "weighted A*, f = g + 1.5 h", epsilon=1.5),
    Reading("eps-2", "weighted A*, f = g + 2 h", epsilon=2.0),
    Reading("eps-5", "weighted A*, f = g + 5 h", epsilon=5.0),
    Reading("g-entered", "g = G of the entered cell alone, not accumulated", g="entered"),
    Reading("ties-high-g", "ties toward the larger g (deeper node)", ties="high-g"),
    Reading("ties-low-g", "ties toward the smaller g", ties="low-g"),
    Reading("ties-fifo", "ties first-in first-out (networkx's heap counter)", ties="fifo"),
    Reading("ties-lifo", "ties last-in first-out", ties="lifo"),
    Reading("steps-generated", "steps = open-list pushes (nodes generated)", steps="generated"),
    Reading("steps-pops", "steps = open-list pops, stale duplicates included", steps="pops"),
    Reading("8-neighbour", "8 neighbours with octile h (the paper says 4)", connectivity=8),
    Reading(
        "empirical-no-zero",
        "empirical G keeps its ring value at start and goal (no G = 0)",
        empirical_zero=False,
    ),
    Reading(
        "networkx",
        "networkx astar_path: unscaled h, FIFO ties, reopens, counts expansions",
        heuristic="unscaled",
        ties="fifo",
        reopen=True,
        lazy=True,
    ),
    Reading(
        "redblob",
        "Red Blob Games: unscaled h, ties by cell tuple, no closed set, counts loop pops",
        heuristic="unscaled",
        ties="cell",
        reopen=True,
        steps="pops",
    ),
    Reading("h-C+8-neighbour", "h-C with 8 neighbours", heuristic="C", connectivity=8),
    Reading(
        "h-C+8-neighbour+no-zero",
        "h-C with 8 neighbours, empirical G without its zeros at start and goal",
        heuristic="C",
        connectivity=8,
        empirical_zero=False,
    ),
    Reading("h-C+ties-fifo", "h-C with networkx's FIFO ties", heuristic="C", ties="fifo"),
)


def reading_by_name(names: Sequence[str]) -> tuple[Reading, ...]:
    """The named readings, in the order given. Raises SceneError on an unknown name."""
    known = {r.name: r for r in READINGS}
    out = []
    for n in names:
        if n not in known:
            raise SceneError("--readings", f"unknown reading {n!r}; valid: all, {', '.join(known)}")
        out.append(known[n])
    return tuple(out)
