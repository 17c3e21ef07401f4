"""Which reading of the paper reproduces its Table 1 and Figure 8?

The paper (section 4.2) reports "number of steps" of A* for three entering costs G
(uniform, empirical, its formula) but states neither its heuristic, nor how it breaks
ties, nor what a "step" is. This module runs Table 1 and Figure 8 under a small, named
set of :class:`Reading` s, each an exact, documented variant of the search or of what is
counted, and says for each whether the paper's two claims hold:

- Table 1's order: the formula takes fewer steps than uniform G, which takes fewer than
  the empirical G (76 < 106 < 191 in the paper);
- Figure 8's crossover: the formula takes more steps than the empirical G at 10 x 10 and
  12 x 12 and fewer from 14 x 14 on.

It then repeats both verdicts on seeded, jittered variants of the product box (wall
thickness, gap height, start and goal cells) to say how robust each one is.

Build, then solve: :func:`method_fields` builds the three cost fields of a scene at one
size, :func:`search` runs one reading on one field, :func:`run_study` puts them
together, and :func:`write_study` writes the tables and figures.

The search (:func:`search`) is its own implementation, not ``app.planning.search.astar``: it
carries every variant as a plain argument. Its ``exact`` reading reproduces
``app.planning.search.astar`` (expansions, path, cost) exactly; the tests hold it to that.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numba as nb
import numpy as np

from app.errors import NoPathError, SceneError
from app.paper.experiments import FIGURE8_SIZES, LABELS, PAPER_TABLE1, TABLE1_METHODS
from app.planning import cost as costmod
from app.scene import Endpoint, Scene
from app.scene.grid import Grid
from app.scene.shapes import RectShape, footprint, rasterize

Heuristic = Literal["min-G", "unscaled", "C", "C-all"]
GMode = Literal["accumulated", "entered"]
Ties = Literal["goal-distance", "high-g", "low-g", "fifo", "lifo", "cell"]
Steps = Literal["expanded", "generated", "pops"]

_SQRT2 = math.sqrt(2.0)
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
# shows move it most: neighbours, the empirical zero, ties. References are in the
# README's study section.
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


# --------------------------------------------------------------------------- search


@dataclass(frozen=True)
class SearchOutcome:
    """One search under one reading."""

    path: np.ndarray
    """(k, 2) int64 cells, start first, goal last."""
    cost: float
    """Sum of G along the path (start excluded, diagonals times sqrt 2), whatever g the
    reading used to search: the path's true cost under the method's field."""
    expanded: int
    """Cells expanded (popped and not stale), goal included; re-expansions count again."""
    generated: int
    """Entries pushed onto the open list, start included."""
    pops: int
    """Pops of the open list, stale duplicates and the goal included."""

    def steps(self, kind: Steps) -> int:
        return {"expanded": self.expanded, "generated": self.generated, "pops": self.pops}[kind]


@nb.njit(cache=True)
def _less(hf, a, b):
    """Row a of the (cap, 3) key array sorts before row b: (f, k1, k2) lexicographic."""
    if hf[a, 0] != hf[b, 0]:
        return hf[a, 0] < hf[b, 0]
    if hf[a, 1] != hf[b, 1]:
        return hf[a, 1] < hf[b, 1]
    return hf[a, 2] < hf[b, 2]


@nb.njit(cache=True)
def _swap(hf, hn, hg, a, b):
    for k in range(3):
        t = hf[a, k]
        hf[a, k] = hf[b, k]
        hf[b, k] = t
    tn = hn[a]
    hn[a] = hn[b]
    hn[b] = tn
    tg = hg[a]
    hg[a] = hg[b]
    hg[b] = tg


@nb.njit(cache=True)
def _push(hf, hn, hg, size, counter, v, ng, W, gi, gj, conn8, eps, hk, slack, tie):
    """Write entry ``size`` (node v, g = ng) and sift it up; the caller checks the
    capacity and counts. Keys by ``tie``, in the order of ``_TIES``."""
    di = abs(v // W - gi)
    dj = abs(v % W - gj)
    if conn8:
        lo = min(di, dj)
        d = float(max(di, dj) - lo) + 1.4142135623730951 * float(lo)
        # app.planning.search.astar's integer tie key for octile distances
        td = float(np.int64(d * 1024.0))
    else:
        d = float(di + dj)
        td = d
    h = hk * d - slack
    if h < 0.0:
        h = 0.0
    s = size
    hf[s, 0] = ng + eps * h
    if tie == 0:  # goal-distance: nearer the goal, then the lower cell
        hf[s, 1] = td
        hf[s, 2] = float(v)
    elif tie == 1:  # high-g, then first pushed
        hf[s, 1] = -ng
        hf[s, 2] = float(counter)
    elif tie == 2:  # low-g, then first pushed
        hf[s, 1] = ng
        hf[s, 2] = float(counter)
    elif tie == 3:  # fifo
        hf[s, 1] = float(counter)
        hf[s, 2] = 0.0
    elif tie == 4:  # lifo
        hf[s, 1] = -float(counter)
        hf[s, 2] = 0.0
    else:  # cell: the padded index orders cells as (i, j) tuples do
        hf[s, 1] = float(v)
        hf[s, 2] = 0.0
    hn[s] = v
    hg[s] = ng
    while s > 0:
        p = (s - 1) >> 1
        if _less(hf, s, p):
            _swap(hf, hn, hg, s, p)
            s = p
        else:
            break


# _kernel's status codes
_FOUND, _NO_PATH, _HEAP_FULL = 0, 1, 2


@nb.njit(cache=True)
def _kernel(
    cost, W, start, goal, conn8, eps, hk, slack, entered, tie, reopen, lazy, parent, hf, hn, hg
):
    """Best-first search on a padded (border = inf) flat cost array with row stride W.

    f = g + eps * max(0, hk * d - slack), d the Manhattan (octile) distance to the
    goal; g accumulated, or the entered cell's G alone when ``entered``. A popped entry
    is stale when its cell is closed or was pushed again with a smaller g. The heap
    (``hf`` keys, ``hn`` nodes, ``hg`` g values) is the caller's. Returns (status,
    expanded, generated, pops); fills ``parent``.
    """
    n = cost.shape[0]
    cap = hn.shape[0]
    g = np.full(n, np.inf)
    closed = np.zeros(n, dtype=np.bool_)
    gi = goal // W
    gj = goal % W
    g[start] = 0.0
    _push(hf, hn, hg, 0, 0, start, 0.0, W, gi, gj, conn8, eps, hk, slack, tie)
    size = 1
    generated = 1
    expanded = 0
    pops = 0
    orth = (W, -W, 1, -1)  # the neighbour order of app.planning.search.astar
    diag = ((W, 1), (W, -1), (-W, 1), (-W, -1))
    while size > 0:
        u = hn[0]
        ug = hg[0]
        pops += 1
        size -= 1
        if size > 0:
            _swap(hf, hn, hg, 0, size)
            s = 0
            while True:
                c = 2 * s + 1
                if c >= size:
                    break
                if c + 1 < size and _less(hf, c + 1, c):
                    c += 1
                if _less(hf, c, s):
                    _swap(hf, hn, hg, c, s)
                    s = c
                else:
                    break
        if lazy:
            # closed: ever expanded (never reset); only such a cell's entries go stale.
            if closed[u] and ug > g[u]:
                continue
            gu = ug
        else:
            if closed[u] or ug != g[u]:
                continue
            gu = g[u]
        closed[u] = True
        expanded += 1
        if u == goal:
            return _FOUND, expanded, generated, pops
        for k in range(8 if conn8 else 4):
            if k < 4:
                v = u + orth[k]
                step = cost[v]
            else:
                a, b = diag[k - 4]
                # no corner cutting: both orthogonal neighbours must be free
                if cost[u + a] == np.inf or cost[u + b] == np.inf:
                    continue
                v = u + a + b
                step = cost[v] * 1.4142135623730951
            if step == np.inf or (closed[v] and not reopen):
                continue
            ng = step if entered else gu + step
            if ng < g[v]:
                if size == cap:
                    return _HEAP_FULL, expanded, generated, pops
                g[v] = ng
                parent[v] = u
                if not lazy:
                    closed[v] = False
                _push(hf, hn, hg, size, generated, v, ng, W, gi, gj, conn8, eps, hk, slack, tie)
                size += 1
                generated += 1
    return _NO_PATH, expanded, generated, pops


def _min_cost(costs: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> float:
    """The smallest G of a free cell other than start and goal (0 if there is none)."""
    free = np.isfinite(costs)
    free[start] = False
    free[goal] = False
    return float(costs[free].min()) if free.any() else 0.0


def heuristic_params(
    reading: Reading,
    method: str,
    C: float | None,
    hmin: float,
    goal_cost: float,
) -> tuple[float, float]:
    """(k, slack) of the reading's h = max(0, k * distance - slack), given the field's
    smallest G off start and goal (``hmin``) and the goal's G."""
    mode = reading.heuristic
    if mode == "unscaled":
        return 1.0, 0.0
    if mode == "C-all" or (mode == "C" and method == "paper"):
        if C is None:
            raise ValueError(f"reading {reading.name} needs the formula's C")
        return float(C), 0.0
    # A goal cheaper than hmin (the empirical G = 0) would make the last step
    # inconsistent; lowering h by one step of the difference keeps it consistent.
    step = _SQRT2 if reading.connectivity == 8 else 1.0
    return hmin, step * max(0.0, hmin - goal_cost)


def path_cost(costs: np.ndarray, path: np.ndarray) -> float:
    """Sum of G over the cells entered after the start, diagonals times sqrt 2, summed
    in path order (as the search accumulates it, to the last bit)."""
    if len(path) < 2:
        return 0.0
    diag = np.abs(np.diff(path, axis=0)).sum(axis=1) == 2
    steps = costs[path[1:, 0], path[1:, 1]]
    return float(np.cumsum(np.where(diag, steps * _SQRT2, steps))[-1])


@dataclass(frozen=True)
class _Prepared:
    """One cost field laid out for the kernel: padded with a blocked border."""

    costs: np.ndarray
    """(nx, nz) float64 as given."""
    pad: np.ndarray
    """((nx + 2) * (nz + 2),) float64, row stride ``W``."""
    W: int
    start: tuple[int, int]
    goal: tuple[int, int]
    hmin: float
    """Smallest G of a free cell other than start and goal."""

    @property
    def ps(self) -> int:
        return (self.start[0] + 1) * self.W + self.start[1] + 1

    @property
    def pt(self) -> int:
        return (self.goal[0] + 1) * self.W + self.goal[1] + 1


def _prepare(costs: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> _Prepared:
    costs = np.ascontiguousarray(costs, dtype=np.float64)
    if costs.ndim != 2:
        raise ValueError(f"costs must be a 2-D array, got shape {costs.shape}")
    if np.isnan(costs).any() or (costs < 0).any():
        raise ValueError("costs must be >= 0 or inf (blocked)")
    nx, nz = costs.shape
    s, t = (int(start[0]), int(start[1])), (int(goal[0]), int(goal[1]))
    for name, c in (("start", s), ("goal", t)):
        if not (0 <= c[0] < nx and 0 <= c[1] < nz):
            raise ValueError(f"{name} {c} is outside the {nx}x{nz} grid")
        if not np.isfinite(costs[c]):
            raise NoPathError(f"{name} cell {c} is blocked")
    W = nz + 2
    pad = np.full((nx + 2, W), np.inf)
    pad[1:-1, 1:-1] = costs
    return _Prepared(costs, pad.ravel(), W, s, t, _min_cost(costs, s, t))


def _run(
    prep: _Prepared,
    reading: Reading,
    method: str,
    C: float | None,
    want_path: bool,
    cap: int | None = None,
) -> tuple[np.ndarray | None, int, int, int]:
    """(path or None, expanded, generated, pops) of one reading on a prepared field.
    ``cap``: the first heap capacity to try (tests use a tiny one)."""
    hk, slack = heuristic_params(reading, method, C, prep.hmin, float(prep.costs[prep.goal]))
    parent = np.empty(prep.pad.size, dtype=np.int64)
    ps, pt, W = prep.ps, prep.pt, prep.W
    # Without reopening each cell is pushed at most once per neighbour, plus the start;
    # reopening has no such bound, so a full heap reruns the search with twice the room.
    if cap is None:
        cap = (8 if reading.connectivity == 8 else 4) * prep.pad.size + 1
    while True:
        hf, hn, hg = np.empty((cap, 3)), np.empty(cap, dtype=np.int64), np.empty(cap)
        status, expanded, generated, pops = _kernel(
            prep.pad, W, ps, pt, reading.connectivity == 8, float(reading.epsilon), hk, slack,
            reading.g == "entered", _TIES.index(reading.ties), reading.reopen, reading.lazy,
            parent, hf, hn, hg,
        )  # fmt: skip
        if status != _HEAP_FULL:
            break
        cap *= 2
    if status == _NO_PATH:
        raise NoPathError(f"no path from {prep.start} to {prep.goal} under reading {reading.name}")
    path = None
    if want_path:
        cells = [pt]
        while cells[-1] != ps:
            cells.append(int(parent[cells[-1]]))
            if len(cells) > prep.costs.size:
                raise RuntimeError(f"reading {reading.name}: the parent links form a cycle")
        flat = np.array(cells[::-1], dtype=np.int64)
        path = np.stack([flat // W - 1, flat % W - 1], axis=1)
    return path, int(expanded), int(generated), int(pops)


def search(
    costs: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    reading: Reading = EXACT,
    method: str = "paper",
    C: float | None = None,
) -> SearchOutcome:
    """Run one reading on an (nx, nz) array of entering costs (inf = blocked).

    ``method`` and ``C`` matter only to the ``C`` / ``C-all`` heuristics. Raises
    NoPathError when the goal cannot be reached, ValueError on malformed input.
    """
    prep = _prepare(costs, start, goal)
    path, expanded, generated, pops = _run(prep, reading, method, C, True)
    assert path is not None
    return SearchOutcome(path, path_cost(prep.costs, path), expanded, generated, pops)


# --------------------------------------------------------------------------- fields


@dataclass(frozen=True)
class Fields:
    """The paper-setting cost fields of one scene at one grid size (no arm constraints:
    obstacle cells are the only blocked cells, as in ``narrowspace experiments``)."""

    shape: tuple[int, int]
    """(nx, nz) cells."""
    start: tuple[int, int]
    """(i, j) cell of the start."""
    goal: tuple[int, int]
    """(i, j) cell of the goal."""
    uniform: np.ndarray
    """(nx, nz) float64 G = 1, inf on obstacles (Experiment 1)."""
    empirical: np.ndarray
    """(nx, nz) float64 hand-set G with G = 0 at start and goal (Experiment 2)."""
    empirical_no_zero: np.ndarray
    """The same without the zeros: start and goal keep their ring value."""
    paper: np.ndarray
    """(nx, nz) float64 G = C / (w_r * Dmin_r), equation (2) (Experiment 3)."""
    C: float
    """The C of equation (2) applied to ``paper``."""
    dmin_nearest: np.ndarray
    """(nx, nz) float64 Manhattan distance in cells to the nearest obstacle."""

    def costs(self, method: str, reading: Reading) -> np.ndarray:
        if method == "uniform":
            return self.uniform
        if method == "empirical":
            return self.empirical if reading.empirical_zero else self.empirical_no_zero
        return self.paper


def obstacle_masks(grid: Grid, scene: Scene) -> np.ndarray:
    """(q, nx, nz) obstacle cells as the paper sees them: the planning plane only (the
    study is of the search; every obstacle blocks, whatever its extent along the rail)."""
    unbounded = (-math.inf, math.inf)
    return rasterize(grid, tuple(footprint(o.shape, unbounded) for o in scene.obstacles))


def method_fields(scene: Scene, size: int | None = None) -> Fields:
    """The three methods' fields of ``scene`` at n x n cells (default: its own grid),
    the same arrays ``narrowspace experiments`` searches. Raises SceneError when the
    start or goal is outside the plane or inside an obstacle at this size."""
    shape = scene.shape if size is None else (size, size)
    grid = Grid(scene.origin_m, scene.size_m, shape)
    masks = obstacle_masks(grid, scene)
    occupied = np.asarray(masks.any(axis=0))
    dmin = costmod.distance_fields(masks)
    nearest = dmin.min(axis=0)
    cells = []
    for key, ep in (("start", scene.start), ("goal", scene.goal)):
        try:
            c = ep.cell_in(grid)
        except ValueError as e:
            raise SceneError(key, str(e)) from None
        if occupied[c]:
            raise SceneError(key, f"cell {c} is inside an obstacle at {shape[0]}x{shape[1]}")
        cells.append(c)
    s, t = cells
    spec = scene.cost
    try:
        emp = [
            costmod.empirical_cost(
                nearest, occupied, s, t, spec.rings, spec.empirical_grid, zero_endpoints=z
            ).G
            for z in (True, False)
        ]
    except ValueError as e:
        raise SceneError("cost.empirical.grid", str(e)) from None
    paper = costmod.paper_cost(dmin, scene.weights, occupied, spec.C, spec.combine)
    assert paper.C_used is not None
    return Fields(
        shape, s, t, costmod.uniform_cost(occupied).G, emp[0], emp[1], paper.G,
        paper.C_used, nearest,
    )  # fmt: skip


# --------------------------------------------------------------------------- jitter

JITTER_LATTICE = (20, 20)
"""The paper's grid (Figure 4): jittered boxes are laid out on it, in cells."""


@dataclass(frozen=True)
class BoxLayout:
    """The product box of Figures 2-4 on the 20 x 20 lattice, in cells (i along x, j
    along z, 0-based). Obstacles in the scene's order: outer front side, inner front
    side, back side, ceiling, bottom."""

    bottom_rows: int
    """The bottom fills rows 0 .. bottom_rows - 1, from the outer front side's column on."""
    ceiling_row: int
    """The ceiling fills rows ceiling_row .. 19, from one column before the outer front side."""
    outer_col: int
    """First column of the outer front side."""
    outer_cols: int
    """Thickness of the outer front side, columns."""
    front_gap_cols: int
    """Free columns between the outer and the inner front side."""
    inner_cols: int
    """Thickness of the inner front side, columns."""
    back_cols: int
    """Thickness of the back side, which fills the last columns up to the ceiling."""
    top_gap_rows: int
    """Free rows between the outer front side's top and the ceiling: the gap the cup
    passes through."""
    inner_lower_rows: int
    """How many rows lower the inner front side's top is than the outer's."""
    start: tuple[int, int]
    """In front of the box: a column clear of the outer front side, above the bottom's
    level and below the outer front side's top."""
    goal: tuple[int, int]
    """Inside the box, a column clear of the inner front and the back side, 0-2 rows
    above the bottom."""

    def cells(self) -> tuple[tuple[int, int, int, int], ...]:
        """Inclusive (i_lo, j_lo, i_hi, j_hi) of each obstacle, in the scene's order."""
        nx, nz = JITTER_LATTICE
        b, c0, o0 = self.bottom_rows, self.ceiling_row, self.outer_col
        jo = c0 - 1 - self.top_gap_rows
        i0 = o0 + self.outer_cols + self.front_gap_cols
        return (
            (o0, b, o0 + self.outer_cols - 1, jo),
            (i0, b, i0 + self.inner_cols - 1, jo - self.inner_lower_rows),
            (nx - self.back_cols, b, nx - 1, c0),
            (o0 - 1, c0, nx - 1, nz - 1),
            (o0, 0, nx - 1, b - 1),
        )


# The ranges jittered, inclusive; each contains SHIPPED_LAYOUT's value (the built-in
# product box). The paper's figures show the shape, not the sizes: walls one or two
# cells thick, a gap under the ceiling a few cells high, S in front of the box and D
# low inside it.
JITTER_RANGES: dict[str, tuple[int, int]] = {
    "bottom_rows": (1, 3),
    "ceiling_row": (15, 17),
    "outer_col": (5, 7),
    "outer_cols": (1, 2),
    "front_gap_cols": (1, 3),
    "inner_cols": (1, 2),
    "back_cols": (1, 2),
    "top_gap_rows": (2, 6),
    "inner_lower_rows": (0, 2),
}
SHIPPED_LAYOUT = BoxLayout(2, 16, 6, 1, 2, 1, 1, 4, 1, (2, 6), (15, 3))
"""scenes/product_box.yaml on the 20 x 20 lattice."""


def _endpoint_ranges(
    layout: BoxLayout,
) -> tuple[tuple[int, int], tuple[int, int], tuple[int, int], tuple[int, int]]:
    """Inclusive (start i, start j, goal i, goal j) ranges of a layout (may be empty)."""
    outer, inner, back, _, _ = layout.cells()
    b = layout.bottom_rows
    return (1, outer[0] - 2), (b + 1, outer[3] - 1), (inner[2] + 2, back[0] - 2), (b, b + 2)


def box_scene(scene: Scene, layout: BoxLayout, name: str | None = None) -> Scene:
    """``scene`` (plane, obstacle names and weights, cost spec) with its five
    obstacles, start and goal laid out as ``layout`` on the 20 x 20 lattice, in metres
    (cell edges and centres): it rasterizes to exactly ``layout`` at 20 x 20. The
    shipped scene's rectangles are not all on lattice edges, so it and
    ``box_scene(scene, SHIPPED_LAYOUT)`` agree at 20 x 20 but not at every size."""
    if len(scene.obstacles) != 5:
        raise SceneError(
            "--jitter",
            f"jitters the product box's five obstacles; {scene.name!r} has {len(scene.obstacles)}",
        )
    lat = Grid(scene.origin_m, scene.size_m, JITTER_LATTICE)
    x0, z0 = lat.origin_m
    obstacles = tuple(
        dataclasses.replace(
            ob,
            shape=RectShape(
                (
                    x0 + lo_i * lat.dx,
                    z0 + lo_j * lat.dz,
                    x0 + (hi_i + 1) * lat.dx,
                    z0 + (hi_j + 1) * lat.dz,
                ),
                getattr(ob.shape, "depth_m", None),
            ),  # fmt: skip
        )
        for ob, (lo_i, lo_j, hi_i, hi_j) in zip(scene.obstacles, layout.cells(), strict=True)
    )
    start, goal = lat.centres_of(np.array([layout.start, layout.goal]))
    return dataclasses.replace(
        scene,
        name=name or scene.name,
        obstacles=obstacles,
        start=Endpoint(xz_m=(float(start[0]), float(start[1]))),
        goal=Endpoint(xz_m=(float(goal[0]), float(goal[1]))),
    )


def jittered_scenes(
    scene: Scene, n: int, seed: int = 0, sizes: Sequence[int] = FIGURE8_SIZES
) -> list[Scene]:
    """``n`` seeded variants of the product box: every :class:`BoxLayout` field drawn
    uniformly from ``JITTER_RANGES``, then the start and the goal uniformly from where
    the layout allows them (see :class:`BoxLayout`). A draw is kept only if start and
    goal are free and connected at the scene's own grid and at every size in
    ``sizes``. ``scene`` supplies the plane, the obstacles' names and weights and the
    cost spec (:func:`box_scene`). Raises SceneError when ``scene`` is not a
    five-obstacle box."""
    from scipy import ndimage

    box_scene(scene, SHIPPED_LAYOUT)  # fail fast on a scene that is not a box
    rng = np.random.default_rng(seed)
    check = sorted({scene.shape, *((s, s) for s in sizes)})
    out: list[Scene] = []
    for _ in range(1000 * max(n, 1)):
        if len(out) == n:
            break
        drawn = {k: int(rng.integers(lo, hi + 1)) for k, (lo, hi) in JITTER_RANGES.items()}
        layout = BoxLayout(**drawn, start=(0, 0), goal=(0, 0))
        ranges = _endpoint_ranges(layout)
        if any(lo > hi for lo, hi in ranges):
            continue
        si, sj, gi, gj = (int(rng.integers(lo, hi + 1)) for lo, hi in ranges)
        layout = dataclasses.replace(layout, start=(si, sj), goal=(gi, gj))
        cand = box_scene(scene, layout, f"{scene.name} (jittered {len(out)})")
        if all(_connected(cand, shape, ndimage) for shape in check):
            out.append(cand)
    if len(out) < n:
        raise SceneError("--jitter", f"found only {len(out)} valid jittered scenes of {n}")
    return out


def _connected(scene: Scene, shape: tuple[int, int], ndimage: Any) -> bool:
    """Start and goal free, and in one 4-connected free region, at ``shape``."""
    grid = Grid(scene.origin_m, scene.size_m, shape)
    occupied = np.asarray(obstacle_masks(grid, scene).any(axis=0))
    s, t = scene.start.cell_in(grid), scene.goal.cell_in(grid)
    if occupied[s] or occupied[t]:
        return False
    labels, _ = ndimage.label(~occupied)
    return bool(labels[s] == labels[t])


# --------------------------------------------------------------------------- study


@dataclass(frozen=True)
class TableRow:
    """Table 1 under one reading, one method, on the study's scene."""

    reading: str
    method: str
    steps: int
    """The reading's "number of steps" (one of the three counts below)."""
    expanded: int
    """Cells expanded, goal included (see :class:`SearchOutcome`)."""
    generated: int
    """Open-list pushes, start included."""
    pops: int
    """Open-list pops, stale duplicates included."""
    path_cells: int
    """Cells on the path, start and goal included."""
    path_cost: float
    """Sum of the method's G along the path found."""
    optimal_cost: float
    """The cheapest path's cost on the same field and connectivity (exact A*)."""
    min_clearance_cells: float
    """Smallest Manhattan distance (cells) from a path cell to the nearest obstacle."""
    mean_clearance_cells: float
    """Mean of that distance over the path's cells."""


@dataclass(frozen=True)
class Figure8Row:
    """One point of Figure 8 under one reading."""

    reading: str
    size: int
    """n of the n x n grid."""
    method: str
    """``empirical`` or ``paper`` (the formula), as in the paper's Figure 8."""
    steps: int
    """The reading's "number of steps"."""


@dataclass(frozen=True)
class Verdict:
    """Whether one reading reproduces the paper's two claims, and how robustly."""

    reading: str
    table1_order: bool
    """formula < uniform < empirical steps on the study's scene (Table 1's order)."""
    table1_factor: float
    """Largest ratio between a step count and the paper's (>= 1, either direction)."""
    figure8_crossover: bool
    """formula > empirical below 14 x 14 and < from 14 x 14 on, at every size studied."""
    figure8_sizes_agreeing: int
    """Sizes at which formula vs empirical is ordered as in Figure 8."""
    figure8_sizes: int
    jitter_scenes: int
    """Jittered scenes studied (0: none)."""
    jitter_table1_fraction: float
    """Fraction of them where Table 1's order holds (nan when none)."""
    jitter_figure8_fraction: float
    """Fraction of them where Figure 8's crossover holds (nan when none)."""

    def line(self, steps: dict[str, int]) -> str:
        """The one-line verdict."""
        u, e, p = steps["uniform"], steps["empirical"], steps["paper"]
        text = (
            f"{self.reading}: Table 1 order {'yes' if self.table1_order else 'no'}"
            f" (formula {p}, uniform {u}, empirical {e}; within x{self.table1_factor:.2f}"
            f" of the paper's); Figure 8 crossover {'yes' if self.figure8_crossover else 'no'}"
            f" ({self.figure8_sizes_agreeing}/{self.figure8_sizes} sizes)"
        )
        if self.jitter_scenes:
            text += (
                f"; jittered scenes: order {self.jitter_table1_fraction:.0%},"
                f" crossover {self.jitter_figure8_fraction:.0%} of {self.jitter_scenes}"
            )
        return text


@dataclass(frozen=True)
class SweepRow:
    """One combination of every aspect, on the study's scene (no jitter)."""

    reading: Reading
    steps: tuple[int, int, int]
    """(uniform, empirical, formula) steps at the scene's own grid."""
    table1_order: bool
    figure8_sizes_agreeing: int


@dataclass(frozen=True)
class Study:
    """Everything :func:`run_study` found, ready for :func:`write_study`."""

    readings: tuple[Reading, ...]
    table: tuple[TableRow, ...]
    """Table 1: one row per reading and method, on the study's scene."""
    figure8: tuple[Figure8Row, ...]
    """Figure 8: one row per reading, size and method, on the study's scene."""
    verdicts: tuple[Verdict, ...]
    """One per reading, in the order of ``readings``."""
    sweep: tuple[SweepRow, ...]
    """Every combination of the aspects (empty unless asked for)."""
    sizes: tuple[int, ...]
    """The Figure 8 grid sizes n."""
    jitter: int
    """Jittered scenes studied."""
    seed: int
    """Their seed."""
    duration_s: float
    """Wall time of :func:`run_study`."""

    def steps(self, reading: str) -> dict[str, int]:
        return {r.method: r.steps for r in self.table if r.reading == reading}


def table1_order(steps: dict[str, int]) -> bool:
    """Table 1's order of the paper: formula < uniform < empirical."""
    return steps["paper"] < steps["uniform"] < steps["empirical"]


def table1_factor(steps: dict[str, int]) -> float:
    """max over the methods of max(ours / paper, paper / ours): 1 = the paper's counts."""
    return max(
        math.exp(abs(math.log(max(steps[m], 1) / PAPER_TABLE1[m][1]))) for m in TABLE1_METHODS
    )


def figure8_agreement(points: Sequence[tuple[int, int, int]]) -> int:
    """Sizes ordered as in Figure 8, from (size, empirical steps, formula steps): the
    formula takes more steps below ``CROSSOVER_SIZE``, fewer from it on."""
    return sum((p > e) if n < CROSSOVER_SIZE else (p < e) for n, e, p in points)


def combinations() -> tuple[Reading, ...]:
    """Every valid combination of the aspects the named readings vary one at a time:
    4 heuristics x 4 epsilons x 2 g x 6 tie rules x reopening x 2 connectivities x the
    empirical zero x 3 step counts, less the invalid g-entered with reopening: 3,456."""
    heuristics: tuple[Heuristic, ...] = ("min-G", "unscaled", "C", "C-all")
    gs: tuple[GMode, ...] = ("accumulated", "entered")
    counts: tuple[Steps, ...] = ("expanded", "generated", "pops")
    out = []
    for h, eps, g, ties, reopen, conn, zero, steps in itertools.product(
        heuristics, (1.0, 1.5, 2.0, 5.0), gs, _TIES, (False, True), (4, 8), (True, False), counts
    ):
        if g == "entered" and reopen:
            continue
        name = (
            f"{h}/eps{eps:g}/{g}/{ties}/{'reopen' if reopen else 'closed'}/{conn}n/"
            f"{'zero' if zero else 'no-zero'}/{steps}"
        )
        out.append(
            Reading(
                name,
                name,
                heuristic=h,
                epsilon=eps,
                g=g,
                ties=ties,
                reopen=reopen,
                steps=steps,
                connectivity=conn,
                empirical_zero=zero,
            )  # fmt: skip
        )
    return tuple(out)


class _Searcher:
    """Searches of one field set, memoised: readings that differ only in what they
    count (or in an aspect that cannot change this search) share one search."""

    def __init__(self, fields: Fields) -> None:
        self.fields = fields
        self._prep: dict[int, _Prepared] = {}
        self._memo: dict[tuple[object, ...], tuple[int, int, int]] = {}

    def _prepared(self, costs: np.ndarray) -> _Prepared:
        prep = self._prep.get(id(costs))
        if prep is None:
            prep = self._prep[id(costs)] = _prepare(costs, self.fields.start, self.fields.goal)
        return prep

    def outcome(self, reading: Reading, method: str) -> SearchOutcome:
        """The full outcome (path and cost included)."""
        f = self.fields
        return search(f.costs(method, reading), f.start, f.goal, reading, method, f.C)

    def steps(self, reading: Reading, method: str) -> int:
        """The reading's step count only: no path is reconstructed."""
        key = (
            method, reading.heuristic if (reading.heuristic != "C" or method == "paper") else "min-G",
            reading.epsilon, reading.g, reading.ties, reading.reopen, reading.lazy,
            reading.connectivity,
            reading.empirical_zero if method == "empirical" else True,
        )  # fmt: skip
        counts = self._memo.get(key)
        if counts is None:
            f = self.fields
            prep = self._prepared(f.costs(method, reading))
            counts = _run(prep, reading, method, f.C, False)[1:]
            self._memo[key] = counts
        return dict(zip(("expanded", "generated", "pops"), counts, strict=True))[reading.steps]


def run_study(
    scene: Scene,
    readings: Sequence[Reading] = READINGS,
    sizes: Sequence[int] = FIGURE8_SIZES,
    jitter: int = 100,
    seed: int = 0,
    sweep: bool = False,
    progress: Progress | None = None,
) -> Study:
    """Table 1 and Figure 8 under every reading, on ``scene`` and on ``jitter`` seeded
    variants of it (:func:`jittered_scenes`), with a verdict per reading; with
    ``sweep``, also every combination of the aspects (:func:`combinations`) on
    ``scene`` alone. ``progress(done, total)`` is called after each grid."""
    t0 = time.perf_counter()
    readings = tuple(readings)
    sizes = tuple(sizes)
    jittered = jittered_scenes(scene, jitter, seed, sizes) if jitter else []
    combos = combinations() if sweep else ()
    total = (1 + len(sizes)) * (1 + len(jittered) + (1 if sweep else 0))
    done = 0

    def tick() -> None:
        nonlocal done
        done += 1
        if progress:
            progress(done, total)

    def one_scene(
        sc: Scene, rs: Sequence[Reading]
    ) -> tuple[_Searcher, list[dict[str, int]], list[list[tuple[int, int]]]]:
        """(searcher at the scene's grid, Table 1 steps per reading, Figure 8
        (empirical, formula) steps per size per reading)."""
        at = _Searcher(method_fields(sc))
        t1 = [{m: at.steps(r, m) for m in TABLE1_METHODS} for r in rs]
        tick()
        f8 = []
        for n in sizes:
            sn = _Searcher(method_fields(sc, n))
            f8.append([(sn.steps(r, "empirical"), sn.steps(r, "paper")) for r in rs])
            tick()
        return at, t1, f8

    at, table, fig8 = one_scene(scene, readings)
    fields = at.fields
    rows = []
    for r in readings:
        exact = dataclasses.replace(
            EXACT, connectivity=r.connectivity, empirical_zero=r.empirical_zero
        )
        for m in TABLE1_METHODS:
            o = at.outcome(r, m)
            d = fields.dmin_nearest[o.path[:, 0], o.path[:, 1]]
            rows.append(
                TableRow(
                    r.name,
                    m,
                    o.steps(r.steps),
                    o.expanded,
                    o.generated,
                    o.pops,
                    len(o.path),
                    o.cost,
                    at.outcome(exact, m).cost,
                    float(d.min()),
                    float(d.mean()),
                )  # fmt: skip
            )
    f8rows = [
        Figure8Row(r.name, n, m, v)
        for n, per in zip(sizes, fig8, strict=True)
        for r, (e, p) in zip(readings, per, strict=True)
        for m, v in (("empirical", e), ("paper", p))
    ]

    def verdicts_of(
        t1: list[dict[str, int]], f8: list[list[tuple[int, int]]]
    ) -> list[tuple[dict[str, int], int]]:
        """(Table 1 steps, Figure 8 sizes agreeing) per reading."""
        return [
            (t1[k], figure8_agreement([(n, *per[k]) for n, per in zip(sizes, f8, strict=True)]))
            for k in range(len(t1))
        ]

    order_hits = np.zeros(len(readings), dtype=int)
    cross_hits = np.zeros(len(readings), dtype=int)
    for sc in jittered:
        _, t1, f8 = one_scene(sc, readings)
        for k, (steps, agree) in enumerate(verdicts_of(t1, f8)):
            order_hits[k] += table1_order(steps)
            cross_hits[k] += agree == len(sizes)
    nj = len(jittered)
    verdicts = []
    for k, (r, (steps, agree)) in enumerate(zip(readings, verdicts_of(table, fig8), strict=True)):
        verdicts.append(
            Verdict(
                r.name,
                table1_order(steps),
                table1_factor(steps),
                agree == len(sizes),
                agree,
                len(sizes),
                nj,
                order_hits[k] / nj if nj else math.nan,
                cross_hits[k] / nj if nj else math.nan,
            )  # fmt: skip
        )
    sweep_rows: list[SweepRow] = []
    if sweep:
        _, t1, f8 = one_scene(scene, combos)
        for r, (steps, agree) in zip(combos, verdicts_of(t1, f8), strict=True):
            sweep_rows.append(
                SweepRow(r, tuple(steps[m] for m in TABLE1_METHODS), table1_order(steps), agree)  # type: ignore[arg-type]
            )
    return Study(
        readings, tuple(rows), tuple(f8rows), tuple(verdicts), tuple(sweep_rows), sizes, nj,
        seed, time.perf_counter() - t0,
    )  # fmt: skip


# --------------------------------------------------------------------------- outputs


def _u_e_f(values: dict[str, object], fmt: str = "{}") -> str:
    return " / ".join(fmt.format(values[m]) for m in TABLE1_METHODS)


def study_markdown(study: Study, command: str = "") -> str:
    """The study as Markdown: verdicts, paths, one line per reading, the sweep."""
    by = {(r.reading, r.method): r for r in study.table}
    lines = [
        "# Table 1 and Figure 8 under readings of the paper",
        "",
        f"Figure 8 sizes: {', '.join(map(str, study.sizes))}. "
        f"Jittered scenes: {study.jitter} (seed {study.seed}). "
        f"Study computed in {study.duration_s:.1f} s."
        + (f" Command: `{command}`." if command else ""),
        "",
        "Steps are listed uniform / empirical / formula. Table 1's order is formula < uniform"
        " < empirical; Figure 8's crossover is formula > empirical at sizes below"
        f" {CROSSOVER_SIZE} and formula < empirical from {CROSSOVER_SIZE} on, at every size.",
        "",
        "| Reading | What differs from exact | Steps | Within × of the paper | Table 1 order |"
        " Figure 8 sizes agreeing | Jittered: Table 1 order | Jittered: Figure 8 crossover |",
        "|---|---|---:|---:|:-:|---:|---:|---:|",
        "| *paper* | *its Table 1 and Figure 8* | "
        + _u_e_f({m: PAPER_TABLE1[m][1] for m in TABLE1_METHODS})
        + " | 1.00 | yes | all | | |",
    ]
    summaries = {r.name: r.summary for r in study.readings}
    for v in study.verdicts:
        steps = study.steps(v.reading)
        jit = (
            (f"{v.jitter_table1_fraction:.0%}", f"{v.jitter_figure8_fraction:.0%}")
            if v.jitter_scenes
            else ("–", "–")
        )
        lines.append(
            f"| {v.reading} | {summaries[v.reading]} | {_u_e_f(steps)} | {v.table1_factor:.2f} |"  # type: ignore[arg-type]
            f" {'**yes**' if v.table1_order else 'no'} |"
            f" {v.figure8_sizes_agreeing}/{v.figure8_sizes} | {jit[0]} | {jit[1]} |"
        )
    lines += [
        "",
        "Reading x method (uniform / empirical / formula): steps, the path's cost (Σ G"
        " along the path found; optimum = exact A* on the same field) and its clearance"
        " (Manhattan distance in cells to the nearest obstacle):",
        "",
        "| Reading | Steps | Path cost | Cost / optimum | Min clearance | Mean clearance |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for r in study.readings:
        rows = {m: by[(r.name, m)] for m in TABLE1_METHODS}
        lines.append(
            f"| {r.name} | {_u_e_f({m: rows[m].steps for m in TABLE1_METHODS})} |"
            f" {_u_e_f({m: rows[m].path_cost for m in TABLE1_METHODS}, '{:.2f}')} |"
            f" {_u_e_f({m: rows[m].path_cost / rows[m].optimal_cost for m in TABLE1_METHODS}, '{:.3f}')} |"
            f" {_u_e_f({m: rows[m].min_clearance_cells for m in TABLE1_METHODS}, '{:g}')} |"
            f" {_u_e_f({m: rows[m].mean_clearance_cells for m in TABLE1_METHODS}, '{:.2f}')} |"
        )
    lines += ["", "One line per reading:", ""]
    lines += [f"- {v.line(study.steps(v.reading))}" for v in study.verdicts]
    if study.sweep:
        lines += ["", sweep_summary(study), ""]
    return "\n".join(lines) + "\n"


def sweep_summary(study: Study) -> str:
    """One paragraph on every combination of the aspects (the sweep)."""
    sw = study.sweep
    n = len(study.sizes)
    order = sum(r.table1_order for r in sw)
    cross = sum(r.figure8_sizes_agreeing == n for r in sw)
    both = sum(r.table1_order and r.figure8_sizes_agreeing == n for r in sw)
    best = max(r.figure8_sizes_agreeing for r in sw)
    best_both = max((r.figure8_sizes_agreeing for r in sw if r.table1_order), default=0)

    def closest(rows: Sequence[SweepRow]) -> str:
        r = min(rows, key=lambda r: table1_factor(dict(zip(TABLE1_METHODS, r.steps, strict=True))))
        f = table1_factor(dict(zip(TABLE1_METHODS, r.steps, strict=True)))
        return f"{r.reading.name} ({' / '.join(map(str, r.steps))}, within x{f:.2f})"

    return (
        f"Every combination of the aspects ({len(sw):,} readings, scene above, no jitter):"
        f" {order:,} ({order / len(sw):.0%}) reproduce Table 1's order, {cross:,} Figure 8's"
        f" crossover, {both:,} both. The best Figure 8 agreement is {best}/{n} sizes"
        f" ({best_both}/{n} among those with Table 1's order). Closest to the paper's"
        f" counts: {closest(sw)}; keeping the paper's empirical G = 0:"
        f" {closest([r for r in sw if r.reading.empirical_zero])}."
    )


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in name)


def write_study(out_dir: str | Path, study: Study, command: str = "") -> list[Path]:
    """Write readings.md, the CSVs, figure8_readings.png (every reading) and
    figure8_<reading>.png for each reading that reproduces Table 1's order."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "readings.md"]
    paths[0].write_text(study_markdown(study, command))

    def table(name: str, header: Sequence[str], rows: Iterable[Sequence[object]]) -> None:
        p = out / name
        with p.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows(rows)
        paths.append(p)

    table(
        "readings_table1.csv",
        [f.name for f in dataclasses.fields(TableRow)] + ["paper_steps"],
        [[*dataclasses.astuple(r), PAPER_TABLE1[r.method][1]] for r in study.table],
    )
    table(
        "readings_figure8.csv",
        [f.name for f in dataclasses.fields(Figure8Row)],
        [dataclasses.astuple(r) for r in study.figure8],
    )
    aspects = [f.name for f in dataclasses.fields(Reading)]
    by_name = {r.name: r for r in study.readings}
    table(
        "readings_verdicts.csv",
        [f.name for f in dataclasses.fields(Verdict)] + aspects[1:],
        [
            [*dataclasses.astuple(v), *dataclasses.astuple(by_name[v.reading])[1:]]
            for v in study.verdicts
        ],
    )
    if study.sweep:
        table(
            "readings_sweep.csv",
            aspects[2:]
            + ["uniform_steps", "empirical_steps", "paper_steps"]
            + ["table1_order", "figure8_sizes_agreeing"],
            [
                [*dataclasses.astuple(r.reading)[2:], *r.steps, r.table1_order]
                + [r.figure8_sizes_agreeing]
                for r in study.sweep
            ],
        )
    paths.append(out / "figure8_readings.png")
    _plot(study, [r.name for r in study.readings], paths[-1])
    for v in study.verdicts:
        if v.table1_order:
            paths.append(out / f"figure8_{_slug(v.reading)}.png")
            _plot(study, [v.reading], paths[-1])
    return paths


def _plot(study: Study, names: Sequence[str], path: Path) -> None:
    """Figure 8 (empirical and formula steps vs grid size) for each named reading:
    one panel each, the crossover size marked."""
    import matplotlib

    matplotlib.use("Agg")  # files only; never open a window
    import matplotlib.pyplot as plt

    verdicts = {v.reading: v for v in study.verdicts}
    cols = min(len(names), 5)
    rows = math.ceil(len(names) / cols)
    single = len(names) == 1
    fig, axes = plt.subplots(
        rows, cols, figsize=(6.4, 4.0) if single else (3.2 * cols, 2.5 * rows), dpi=120,
        squeeze=False, sharex=True,
    )  # fmt: skip
    for ax, name in zip(axes.flat, names, strict=False):
        for method, style in (("empirical", "s--"), ("paper", "o-")):
            pts = [p for p in study.figure8 if p.reading == name and p.method == method]
            ax.plot(
                [p.size for p in pts], [p.steps for p in pts], style, ms=3,
                label=LABELS[method],
            )  # fmt: skip
        ax.axvline(CROSSOVER_SIZE - 1, color="grey", ls=":", lw=1)
        v = verdicts[name]
        ax.set_title(
            f"{name}: {v.figure8_sizes_agreeing}/{v.figure8_sizes} sizes as in Figure 8",
            fontsize=10 if single else 8,
        )
        ax.grid(alpha=0.3)
        if single:
            ax.set_xlabel("grid size n (n x n cells)")
            ax.set_ylabel("steps")
            ax.legend(fontsize=8)
    for ax in list(axes.flat)[len(names) :]:
        ax.set_visible(False)
    if single:
        fig.tight_layout()
    else:
        handles, labels = axes.flat[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="upper right", ncol=2, fontsize=9)
        fig.suptitle(
            "Figure 8 under each reading: steps vs grid size n (dotted: the crossover)",
            x=0.01, ha="left",
        )  # fmt: skip
        fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path)
    plt.close(fig)
