"""Weighted A* on a grid of entering costs, compiled with numba.

``astar(costs, start, goal)`` finds a cheapest 4- (or 8-) neighbour path where entering
cell m costs ``costs[m]`` (times sqrt 2 for a diagonal step), ``inf`` = blocked. A
path's cost is the sum over the cells entered after the start: start excluded, goal
included (the paper's G summed along the path).

Optimality for every cost method: the Manhattan (octile) heuristic is scaled by the
smallest cost of any cell other than start and goal, and lowered near the goal when the
goal itself is cheaper (the empirical method sets G = 0 there). That keeps it admissible
and consistent on every edge that can improve a g value, so a node is final when popped.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numba as nb
import numpy as np

from app.errors import NoPathError

_SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True)
class SearchResult:
    path: np.ndarray
    """(k, 2) int64 cells, start first, goal last."""
    cost: float
    """Sum of entering costs along the path (start excluded), float64."""
    expansions: int
    """Nodes popped from the open list and expanded (the paper's "search steps")."""
    duration_s: float
    """Wall time of the search itself."""
    expanded: np.ndarray
    """(nx, nz) bool: the cells expanded (closed) by this search."""


# Heap entries are stored interleaved in one float64 array, 4 slots each:
# (f, h, seq, node). Ordering by (f, h, seq): lowest f, then the node nearer the goal
# (fewer expansions on plateaus of equal f), then first pushed, which makes ties
# deterministic. seq and node are integers < 2**53, exact in float64.
_SLOTS = 4


@nb.njit(cache=True, inline="always")
def _less(heap, a, b):
    ia = a * _SLOTS
    ib = b * _SLOTS
    if heap[ia] != heap[ib]:
        return heap[ia] < heap[ib]
    if heap[ia + 1] != heap[ib + 1]:
        return heap[ia + 1] < heap[ib + 1]
    return heap[ia + 2] < heap[ib + 2]


@nb.njit(cache=True, inline="always")
def _swap(heap, a, b):
    ia = a * _SLOTS
    ib = b * _SLOTS
    for k in range(_SLOTS):
        t = heap[ia + k]
        heap[ia + k] = heap[ib + k]
        heap[ib + k] = t


@nb.njit(cache=True)
def _heuristic(i, j, gi, gj, conn8, hmin, slack):
    di = abs(i - gi)
    dj = abs(j - gj)
    if conn8:
        lo = min(di, dj)
        d = (max(di, dj) - lo) + 1.4142135623730951 * lo
    else:
        d = float(di + dj)
    h = hmin * d - slack
    return h if h > 0.0 else 0.0


@nb.njit(cache=True)
def _astar_kernel(costs, si, sj, gi, gj, conn8, eps, hmin, slack):
    """Returns (found, cost, expansions, parent (N,) int64, closed (N,) bool)."""
    nx, nz = costs.shape
    n = nx * nz
    flat = costs.ravel()
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    cap = 1024
    heap = np.empty(cap * _SLOTS, dtype=np.float64)
    size = 0
    seq = 0
    start = si * nz + sj
    goal = gi * nz + gj
    g[start] = 0.0
    h0 = _heuristic(si, sj, gi, gj, conn8, hmin, slack)
    heap[0] = eps * h0
    heap[1] = h0
    heap[2] = 0.0
    heap[3] = float(start)
    size = 1
    seq = 1
    nnb = 8 if conn8 else 4
    dis = np.array([1, -1, 0, 0, 1, 1, -1, -1], dtype=np.int64)
    djs = np.array([0, 0, 1, -1, 1, -1, 1, -1], dtype=np.int64)
    expansions = 0
    while size > 0:
        # pop
        u = np.int64(heap[3])
        size -= 1
        if size > 0:
            for k in range(_SLOTS):
                heap[k] = heap[size * _SLOTS + k]
            pos = 0
            while True:
                left = 2 * pos + 1
                if left >= size:
                    break
                best = left
                right = left + 1
                if right < size and _less(heap, right, left):
                    best = right
                if _less(heap, best, pos):
                    _swap(heap, best, pos)
                    pos = best
                else:
                    break
        if closed[u]:
            continue
        closed[u] = True
        expansions += 1
        if u == goal:
            return True, g[goal], expansions, parent, closed
        ui = u // nz
        uj = u - ui * nz
        gu = g[u]
        for k in range(nnb):
            vi = ui + dis[k]
            vj = uj + djs[k]
            if vi < 0 or vi >= nx or vj < 0 or vj >= nz:
                continue
            v = vi * nz + vj
            c = flat[v]
            if c == np.inf or closed[v]:
                continue
            if k >= 4:
                # no corner cutting: both orthogonal neighbours must be free
                if flat[ui * nz + vj] == np.inf or flat[vi * nz + uj] == np.inf:
                    continue
                c = c * 1.4142135623730951
            ng = gu + c
            if ng < g[v]:
                g[v] = ng
                parent[v] = u
                h = _heuristic(vi, vj, gi, gj, conn8, hmin, slack)
                if size == cap:
                    bigger = np.empty(2 * cap * _SLOTS, dtype=np.float64)
                    bigger[: cap * _SLOTS] = heap
                    heap = bigger
                    cap *= 2
                base = size * _SLOTS
                heap[base] = ng + eps * h
                heap[base + 1] = h
                heap[base + 2] = float(seq)
                heap[base + 3] = float(v)
                seq += 1
                pos = size
                size += 1
                while pos > 0:
                    par = (pos - 1) // 2
                    if _less(heap, pos, par):
                        _swap(heap, pos, par)
                        pos = par
                    else:
                        break
    return False, np.inf, expansions, parent, closed


def heuristic_scale(
    costs: np.ndarray, start: tuple[int, int], goal: tuple[int, int], conn8: bool
) -> tuple[float, float]:
    """(hmin, slack) for an admissible, consistent heuristic h = max(0, hmin*d - slack).

    hmin is the smallest cost of a free cell other than start and goal: any path to the
    goal enters at least d such cells but the last (the goal). When the goal is cheaper
    than hmin (empirical G = 0 there), lowering h by one step of the difference keeps the
    last edge consistent. The start may be cheaper too, but g(start) = 0 is final at
    once, so edges into it never matter.
    """
    free = np.isfinite(costs)
    saved = costs[start], costs[goal]
    free[start] = False
    free[goal] = False
    hmin = float(costs[free].min()) if free.any() else 0.0
    step = _SQRT2 if conn8 else 1.0
    slack = step * max(0.0, hmin - float(saved[1]))
    return hmin, slack


def astar(
    costs: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    connectivity: int = 4,
    heuristic_weight: float = 1.0,
) -> SearchResult:
    """Weighted A* from ``start`` to ``goal`` on an (nx, nz) array of entering costs.

    ``costs``: float64, ``inf`` = blocked, finite values >= 0 (0 is allowed: the
    empirical method's start and goal). ``heuristic_weight`` epsilon >= 1 gives a path
    whose cost is at most epsilon times the optimum. Raises NoPathError when the goal
    cannot be reached, ValueError on malformed input.
    """
    costs = np.ascontiguousarray(costs, dtype=np.float64)
    if costs.ndim != 2:
        raise ValueError(f"costs must be a 2-D array, got shape {costs.shape}")
    if np.isnan(costs).any() or (costs < 0).any():
        raise ValueError("costs must be >= 0 or inf (blocked); found NaN or a negative value")
    if connectivity not in (4, 8):
        raise ValueError(f"connectivity must be 4 or 8, got {connectivity}")
    if not (math.isfinite(heuristic_weight) and heuristic_weight >= 1.0):
        raise ValueError(f"heuristic_weight must be a finite number >= 1, got {heuristic_weight}")
    nx, nz = costs.shape
    s = (int(start[0]), int(start[1]))
    t = (int(goal[0]), int(goal[1]))
    for name, c in (("start", s), ("goal", t)):
        if not (0 <= c[0] < nx and 0 <= c[1] < nz):
            raise ValueError(f"{name} {c} is outside the {nx}x{nz} grid")
        if not np.isfinite(costs[c]):
            raise NoPathError(f"{name} cell {c} is blocked")
    conn8 = connectivity == 8
    hmin, slack = heuristic_scale(costs, s, t, conn8)
    t0 = time.perf_counter()
    found, cost, expansions, parent, closed = _astar_kernel(
        costs, s[0], s[1], t[0], t[1], conn8, float(heuristic_weight), hmin, slack
    )
    duration = time.perf_counter() - t0
    if not found:
        raise NoPathError(
            f"no path from {s} to {t}: the goal is walled off ({expansions} cells reachable from the start)"
        )
    path = _walk_back(parent, s[0] * nz + s[1], t[0] * nz + t[1], nz)
    return SearchResult(path, float(cost), int(expansions), duration, closed.reshape(nx, nz))


def _walk_back(parent: np.ndarray, start: int, goal: int, nz: int) -> np.ndarray:
    nodes = [goal]
    while nodes[-1] != start:
        nodes.append(int(parent[nodes[-1]]))
    flat = np.array(nodes[::-1], dtype=np.int64)
    return np.stack([flat // nz, flat % nz], axis=1)


def path_cost(costs: np.ndarray, path: np.ndarray) -> float:
    """The cost of a given path under the same rules as :func:`astar` (for checks)."""
    total = 0.0
    for a, b in zip(path[:-1], path[1:], strict=True):
        step = _SQRT2 if abs(int(a[0]) - int(b[0])) + abs(int(a[1]) - int(b[1])) == 2 else 1.0
        total += step * float(costs[int(b[0]), int(b[1])])
    return total


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernel so the first real search is fast."""
    astar(np.ones((3, 3)), (0, 0), (2, 2))
    astar(np.ones((3, 3)), (0, 0), (2, 2), connectivity=8)
