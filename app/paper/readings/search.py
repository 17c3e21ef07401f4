"""A* with every reading as a plain argument (compiled); its ``exact`` reading is
``app.planning.search.astar``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.errors import NoPathError
from app.jit import kernel
from app.paper.readings.readings import _TIES, EXACT, Reading, Steps
from app.planning.cost import COST_METHODS
from app.planning.search import SQRT2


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


@kernel
def _less(hf, a, b):
    """Row a of the (cap, 3) key array sorts before row b: (f, k1, k2) lexicographic."""
    if hf[a, 0] != hf[b, 0]:
        return hf[a, 0] < hf[b, 0]
    if hf[a, 1] != hf[b, 1]:
        return hf[a, 1] < hf[b, 1]
    return hf[a, 2] < hf[b, 2]


@kernel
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


@kernel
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


@kernel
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
    if mode == "C-all" or (mode == "C" and COST_METHODS[method].uses_C):
        if C is None:
            raise ValueError(f"reading {reading.name} needs the formula's C")
        return float(C), 0.0
    # A goal cheaper than hmin (the empirical G = 0) would make the last step
    # inconsistent; lowering h by one step of the difference keeps it consistent.
    step = SQRT2 if reading.connectivity == 8 else 1.0
    return hmin, step * max(0.0, hmin - goal_cost)


def path_cost(costs: np.ndarray, path: np.ndarray) -> float:
    """Sum of G over the cells entered after the start, diagonals times sqrt 2, summed
    in path order (as the search accumulates it, to the last bit)."""
    if len(path) < 2:
        return 0.0
    diag = np.abs(np.diff(path, axis=0)).sum(axis=1) == 2
    steps = costs[path[1:, 0], path[1:, 1]]
    return float(np.cumsum(np.where(diag, steps * SQRT2, steps))[-1])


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
