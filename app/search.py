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
import threading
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


# Memory layout (what makes the kernel fast; see /work/shared/PERF-NOTES.md):
#
# - The grid is padded with a border of blocked cells and its row stride W is a power of
#   two >= nz + 1, so a neighbour is p +- 1 or p +- W with no bounds check, and a node's
#   row and column are a shift and a mask, not a division.
# - Entering cost and g of a cell sit side by side in one float64 array (``cg[2p]``,
#   ``cg[2p + 1]``): a relaxation touches one cache line, not two.
# - A closed node's g is set to -inf, and a blocked cell's cost is inf, so the one test
#   ``g(u) + c(v) < g(v)`` rejects blocked, closed and non-improving neighbours alike.
# - The open list is a binary heap of 2 float64 slots per entry, (f, key) with
#   key = tie * 2**32 + p. Ordering by (f, key) means lowest f, then the node nearer the
#   goal (fewer expansions on plateaus of equal f), then the lower node index: a total
#   order, so ties are deterministic. key < 2**53 is exact in float64. Each node is
#   pushed at most once per neighbour, so the heap is allocated at that bound once
#   (untouched pages cost nothing) and never grows.
# - Every index is uint64: numba then emits no negative-index wraparound checks. Mixing
#   int64 and uint64 in numba gives float64, hence the explicit constants.
_TWO32 = 4294967296.0


@nb.njit(cache=True, inline="always")
def _sift_down(heap, size):
    """Remove the root of a heap that now holds ``size`` entries (the last one moves)."""
    one = np.uint64(1)
    two = np.uint64(2)
    f = heap[two * size]
    key = heap[two * size + one]
    pos = np.uint64(0)
    n2 = two * size
    while True:
        child = two * pos + two
        if child >= n2:
            break
        c2 = child + two
        if c2 < n2:
            fa = heap[c2]
            fb = heap[child]
            if fa < fb or (fa == fb and heap[c2 + one] < heap[child + one]):
                child = c2
        fc = heap[child]
        kc = heap[child + one]
        if fc < f or (fc == f and kc < key):
            heap[pos] = fc
            heap[pos + one] = kc
            pos = child
        else:
            break
    heap[pos] = f
    heap[pos + one] = key


@nb.njit(cache=True, inline="always")
def _sift_up(heap, pos, f, key):
    """Insert (f, key) at entry ``pos`` (the new last entry) and restore heap order."""
    one = np.uint64(1)
    two = np.uint64(2)
    zero = np.uint64(0)
    while pos > zero:
        par = (pos - one) >> one
        fp = heap[two * par]
        if f < fp or (f == fp and key < heap[two * par + one]):
            heap[two * pos] = fp
            heap[two * pos + one] = heap[two * par + one]
            pos = par
        else:
            break
    heap[two * pos] = f
    heap[two * pos + one] = key


@nb.njit(cache=True)
def _layout(costs, shift, si, sj, gi, gj, cg, gblk):
    """Write (nx, nz) costs into ``cg`` as the padded interleaved (cost, g) array: g = inf
    on free cells, ``gblk`` on blocked and border cells.

    Returns (bad, hmin): True if a cost is NaN or negative, and the smallest cost of a
    free cell other than the start and the goal (0 if there is none). One pass.
    """
    nx, nz = costs.shape
    W = np.int64(1) << shift
    inf = np.inf
    for p in range(W):
        cg[2 * p] = inf
        cg[2 * p + 1] = gblk
    for p in range((nx + 1) * W, (nx + 2) * W):
        cg[2 * p] = inf
        cg[2 * p + 1] = gblk
    bad = False
    m = inf
    for i in range(nx):
        base = (i + 1) * W
        for j in range(nz):
            c = costs[i, j]
            if not (c >= 0.0):
                bad = True
            if c < m and not ((i == si and j == sj) or (i == gi and j == gj)):
                m = c
            cg[2 * (base + j)] = c
            cg[2 * (base + j) + 1] = inf if c < inf else gblk
        for p in range(base + nz, base + W):
            cg[2 * p] = inf
            cg[2 * p + 1] = gblk
    return bad, (m if m < inf else 0.0)


class _Scratch(threading.local):
    """Per-thread work arrays, reused across searches: a fresh 16 MB array per search at
    1000x1000 costs ~4 ms of page faults alone (a quarter of the search at 100x100)."""

    cg: np.ndarray = np.empty(0)
    parent: np.ndarray = np.empty(0, dtype=np.uint32)
    heap: np.ndarray = np.empty(0)


_scratch = _Scratch()


def _buffers(n: int, nnb: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cg, parent, heap) work arrays for n padded cells and nnb neighbours per cell."""
    sc = _scratch
    if sc.cg.shape[0] < 2 * n:
        sc.cg = np.empty(2 * n)
        sc.parent = np.empty(n, dtype=np.uint32)
    # each node is pushed at most once per neighbour; untouched pages cost nothing
    if sc.heap.shape[0] < 2 * (nnb * n + 1):
        sc.heap = np.empty(2 * (nnb * n + 1))
    return sc.cg, sc.parent, sc.heap


@nb.njit(cache=True, inline="always")
def _h(v, sh, mask, pgi, gj, conn8, hmin, slack):
    """(h, tie) of padded node v: h = max(0, hmin * Manhattan (octile) distance - slack),
    tie an integer increasing with that distance."""
    vi = v >> sh
    vj = v & mask
    di = np.int64(vi - pgi if vi > pgi else pgi - vi)
    dj = np.int64(vj - gj if vj > gj else gj - vj)
    if conn8:
        lo = min(di, dj)
        d = float(max(di, dj) - lo) + 1.4142135623730951 * float(lo)
        tie = np.int64(d * 1024.0)
    else:
        tie = di + dj
        d = float(tie)
    h = hmin * d - slack
    return (h if h > 0.0 else 0.0), tie


@nb.njit(cache=True)
def _astar_kernel(cg, parent, heap, closed, shift, start, goal, conn8, eps, hmin, slack):
    """A* on the padded layout. Returns (found, cost, expansions); fills ``parent`` and
    ``closed`` (padded, bool)."""
    zero = np.uint64(0)
    one = np.uint64(1)
    two = np.uint64(2)
    sh = np.uint64(shift)
    W = one << sh
    mask = W - one
    low = np.uint64(0xFFFFFFFF)
    start = np.uint64(start)
    goal = np.uint64(goal)
    pgi = goal >> sh
    gj = goal & mask
    inf = np.inf
    cg[two * start + one] = 0.0
    h0, t0 = _h(start, sh, mask, pgi, gj, conn8, hmin, slack)
    heap[0] = eps * h0
    heap[1] = float(t0) * _TWO32 + float(np.int64(start))
    size = one
    orth = (W, zero - W, one, zero - one)
    diag = ((W, one), (W, zero - one), (zero - W, one), (zero - W, zero - one))
    expansions = 0
    while size > zero:
        u = np.uint64(np.int64(heap[1])) & low
        size -= one
        if size > zero:
            _sift_down(heap, size)
        gu = cg[two * u + one]
        if gu == -inf:
            continue  # a stale entry of a node already closed
        cg[two * u + one] = -inf
        closed[u] = True
        expansions += 1
        if u == goal:
            return True, gu, expansions
        for a in orth:
            v = u + a
            ng = gu + cg[two * v]
            # false for a blocked v (ng = inf), a closed v (g = -inf), or no improvement
            if ng < cg[two * v + one]:
                cg[two * v + one] = ng
                parent[v] = np.uint32(u)
                h, tie = _h(v, sh, mask, pgi, gj, conn8, hmin, slack)
                _sift_up(heap, size, ng + eps * h, float(tie) * _TWO32 + float(np.int64(v)))
                size += one
        if conn8:
            for a, b in diag:
                # no corner cutting: both orthogonal neighbours must be free
                if cg[two * (u + a)] == inf or cg[two * (u + b)] == inf:
                    continue
                v = u + a + b
                ng = gu + cg[two * v] * 1.4142135623730951
                if ng < cg[two * v + one]:
                    cg[two * v + one] = ng
                    parent[v] = np.uint32(u)
                    h, tie = _h(v, sh, mask, pgi, gj, conn8, hmin, slack)
                    _sift_up(heap, size, ng + eps * h, float(tie) * _TWO32 + float(np.int64(v)))
                    size += one
    return False, inf, expansions


@nb.njit(cache=True)
def _walk_back(parent, shift, start, goal):
    """(k, 2) int64 cells from start to goal along ``parent`` (padded node indices)."""
    mask = (np.int64(1) << shift) - 1
    k = 1
    p = np.int64(goal)
    while p != start:
        p = np.int64(parent[p])
        k += 1
    path = np.empty((k, 2), dtype=np.int64)
    p = np.int64(goal)
    for m in range(k - 1, -1, -1):
        path[m, 0] = (p >> shift) - 1
        path[m, 1] = p & mask
        if m > 0:
            p = np.int64(parent[p])
    return path


def _shift_for(nz: int) -> int:
    """log2 of the padded row stride: the smallest power of two >= nz + 1."""
    return max(1, int(nz).bit_length())


def heuristic_scale(
    costs: np.ndarray, start: tuple[int, int], goal: tuple[int, int], conn8: bool
) -> tuple[float, float]:
    """(hmin, slack) for an admissible, consistent heuristic h = max(0, hmin*d - slack).

    hmin is the smallest cost of a free cell other than start and goal: any path to the
    goal enters at least d such cells but the last (the goal). When the goal is cheaper
    than hmin (empirical G = 0 there), lowering h by one step of the difference keeps the
    last edge consistent. The start may be cheaper too, but g(start) = 0 is final at
    once, so edges into it never matter. (:func:`astar` computes the same in its
    compiled layout pass; this is the readable reference.)
    """
    free = np.isfinite(costs)
    saved = costs[start], costs[goal]
    free[start] = False
    free[goal] = False
    hmin = float(costs[free].min()) if free.any() else 0.0
    return hmin, _slack(hmin, float(saved[1]), conn8)


def _slack(hmin: float, goal_cost: float, conn8: bool) -> float:
    return (_SQRT2 if conn8 else 1.0) * max(0.0, hmin - goal_cost)


def _check(
    costs: np.ndarray, cells: dict[str, tuple[int, int]], connectivity: int
) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Validate the input (except NaN / negative costs, which the layout pass finds)."""
    costs = np.ascontiguousarray(costs, dtype=np.float64)
    if costs.ndim != 2:
        raise ValueError(f"costs must be a 2-D array, got shape {costs.shape}")
    if connectivity not in (4, 8):
        raise ValueError(f"connectivity must be 4 or 8, got {connectivity}")
    nx, nz = costs.shape
    if (nx + 2) << _shift_for(nz) >= 2**31:
        raise ValueError(f"a {nx}x{nz} grid is too large for the search (int32 node indices)")
    out = []
    for name, cell in cells.items():
        c = (int(cell[0]), int(cell[1]))
        if not (0 <= c[0] < nx and 0 <= c[1] < nz):
            raise ValueError(f"{name} {c} is outside the {nx}x{nz} grid")
        if not costs[c] < np.inf:  # also catches NaN; the layout pass reports it below
            if np.isnan(costs[c]):
                raise ValueError(
                    "costs must be >= 0 or inf (blocked); found NaN or a negative value"
                )
            raise NoPathError(f"{name} cell {c} is blocked")
        out.append(c)
    return costs, out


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
    if not (math.isfinite(heuristic_weight) and heuristic_weight >= 1.0):
        raise ValueError(f"heuristic_weight must be a finite number >= 1, got {heuristic_weight}")
    costs, (s, t) = _check(costs, {"start": start, "goal": goal}, connectivity)
    nx, nz = costs.shape
    conn8 = connectivity == 8
    shift = _shift_for(nz)
    n = (nx + 2) << shift
    cg, parent, heap = _buffers(n, 8 if conn8 else 4)
    bad, hmin = _layout(costs, shift, s[0], s[1], t[0], t[1], cg, np.inf)
    if bad:
        raise ValueError("costs must be >= 0 or inf (blocked); found NaN or a negative value")
    slack = _slack(hmin, float(costs[t]), conn8)
    ps = ((s[0] + 1) << shift) + s[1]
    pt = ((t[0] + 1) << shift) + t[1]
    closed = np.zeros(n, dtype=np.bool_)
    t0 = time.perf_counter()
    found, cost, expansions = _astar_kernel(
        cg, parent, heap, closed, shift, ps, pt, conn8, float(heuristic_weight), hmin, slack
    )
    duration = time.perf_counter() - t0
    if not found:
        raise NoPathError(
            f"no path from {s} to {t}: the goal is walled off ({expansions} cells reachable from the start)"
        )
    path = _walk_back(parent, shift, ps, pt)
    expanded = closed.reshape(nx + 2, -1)[1 : nx + 1, :nz]
    return SearchResult(path, float(cost), int(expansions), duration, expanded)


@nb.njit(cache=True)
def _ctg_kernel(cg, succ, heap, shift, goal, conn8):
    """Dijkstra from ``goal`` over reversed edges on the padded layout (g = -inf on
    blocked cells, so the one test ``d(u) + c(u) < g(v)`` rejects them too). Fills g
    with the exact cost-to-go and ``succ`` with each cell's next cell towards the goal.
    Returns the number of cells settled."""
    zero = np.uint64(0)
    one = np.uint64(1)
    two = np.uint64(2)
    sh = np.uint64(shift)
    W = one << sh
    low = np.uint64(0xFFFFFFFF)
    goal = np.uint64(goal)
    cg[two * goal + one] = 0.0
    heap[0] = 0.0
    heap[1] = float(np.int64(goal))
    size = one
    orth = (W, zero - W, one, zero - one)
    diag = ((W, one), (W, zero - one), (zero - W, one), (zero - W, zero - one))
    settled = 0
    while size > zero:
        du = heap[0]
        u = np.uint64(np.int64(heap[1])) & low
        size -= one
        if size > zero:
            _sift_down(heap, size)
        if du > cg[two * u + one]:
            continue  # stale: u was settled with a smaller distance
        settled += 1
        # entering u from a neighbour v costs c(u) (times sqrt 2 on a diagonal)
        nd = du + cg[two * u]
        for a in orth:
            v = u + a
            if nd < cg[two * v + one]:
                cg[two * v + one] = nd
                succ[v] = np.uint32(u)
                _sift_up(heap, size, nd, float(np.int64(v)))
                size += one
        if conn8:
            ndd = du + cg[two * u] * 1.4142135623730951
            for a, b in diag:
                if cg[two * (u + a)] == np.inf or cg[two * (u + b)] == np.inf:
                    continue
                v = u + a + b
                if ndd < cg[two * v + one]:
                    cg[two * v + one] = ndd
                    succ[v] = np.uint32(u)
                    _sift_up(heap, size, ndd, float(np.int64(v)))
                    size += one
    return settled


@nb.njit(cache=True)
def _unpad_g(cg, nx, nz, shift):
    """(nx, nz) float64 g from the padded layout, inf where g is -inf (blocked)."""
    W = np.int64(1) << shift
    out = np.empty((nx, nz))
    for i in range(nx):
        base = (i + 1) * W
        for j in range(nz):
            g = cg[2 * (base + j) + 1]
            out[i, j] = g if g > -np.inf else np.inf
    return out


@nb.njit(cache=True)
def _descend(succ, shift, start, goal, nmax):
    """(k, 2) cells from start to goal along ``succ``; (0, 2) if longer than nmax."""
    mask = (np.int64(1) << shift) - 1
    k = 1
    p = np.int64(start)
    while p != goal:
        p = np.int64(succ[p])
        k += 1
        if k > nmax:
            return np.empty((0, 2), dtype=np.int64)
    path = np.empty((k, 2), dtype=np.int64)
    p = np.int64(start)
    for m in range(k):
        path[m, 0] = (p >> shift) - 1
        path[m, 1] = p & mask
        if m < k - 1:
            p = np.int64(succ[p])
    return path


@dataclass(frozen=True)
class CostToGo:
    """Exact cost-to-go of every cell for one goal, cost array and connectivity."""

    goal: tuple[int, int]
    connectivity: int
    cost: np.ndarray
    """(nx, nz) float64: cheapest cost from each cell to the goal under :func:`astar`'s
    rules (the cell itself excluded, the goal included); inf if blocked or cut off."""
    successor: np.ndarray
    """(padded cells,) uint32: each reached cell's next cell towards the goal, as a
    padded node index ``(i + 1) << shift | j`` (read it through :func:`descend`)."""
    shift: int
    """log2 of the padded row stride of ``successor``."""
    settled: int
    """Cells whose cost-to-go was settled (= reachable free cells)."""
    duration_s: float
    """Wall time of the reverse Dijkstra."""


def cost_to_go(costs: np.ndarray, goal: tuple[int, int], connectivity: int = 4) -> CostToGo:
    """One reverse Dijkstra from ``goal``: the exact optimal cost from every cell.

    Afterwards every start query for the same goal, costs and connectivity is a walk
    down the tree (:func:`descend`) in O(path length), and ``.cost[start]`` is the
    optimal path cost (summed from the goal backwards: equal to :func:`astar`'s cost up
    to float64 rounding of a differently ordered sum). Raises NoPathError if the goal
    is blocked, ValueError on malformed input.
    """
    costs, (t,) = _check(costs, {"goal": goal}, connectivity)
    nx, nz = costs.shape
    conn8 = connectivity == 8
    shift = _shift_for(nz)
    n = (nx + 2) << shift
    cg = np.empty(2 * n)
    succ = np.empty(n, dtype=np.uint32)
    heap = _buffers(n, 8 if conn8 else 4)[2]
    bad, _ = _layout(costs, shift, -1, -1, -1, -1, cg, -np.inf)
    if bad:
        raise ValueError("costs must be >= 0 or inf (blocked); found NaN or a negative value")
    pt = ((t[0] + 1) << shift) + t[1]
    t0 = time.perf_counter()
    settled = _ctg_kernel(cg, succ, heap, shift, pt, conn8)
    duration = time.perf_counter() - t0
    return CostToGo(
        t, connectivity, _unpad_g(cg, nx, nz, shift), succ, shift, int(settled), duration
    )


def descend(ctg: CostToGo, start: tuple[int, int]) -> np.ndarray:
    """(k, 2) int64 cells of an optimal path from ``start`` to ``ctg.goal``, start first,
    by following the cost-to-go tree: O(path length). Its cost is ``ctg.cost[start]``.

    Raises NoPathError if the start is blocked or cannot reach the goal.
    """
    nx, nz = ctg.cost.shape
    s = (int(start[0]), int(start[1]))
    if not (0 <= s[0] < nx and 0 <= s[1] < nz):
        raise ValueError(f"start {s} is outside the {nx}x{nz} grid")
    if not np.isfinite(ctg.cost[s]):
        raise NoPathError(f"no path from {s} to {ctg.goal}: the start is blocked or walled off")
    ps = ((s[0] + 1) << ctg.shift) + s[1]
    pt = ((ctg.goal[0] + 1) << ctg.shift) + ctg.goal[1]
    return _descend(ctg.successor, ctg.shift, ps, pt, nx * nz)


def path_cost(costs: np.ndarray, path: np.ndarray) -> float:
    """The cost of a given path under the same rules as :func:`astar`.

    Summed in path order (``cumsum`` is sequential, unlike ``sum``), so it equals the
    cost A* accumulates along the same path to the last bit.
    """
    path = np.asarray(path, dtype=np.int64).reshape(-1, 2)
    if len(path) < 2:
        return 0.0
    diag = np.abs(np.diff(path, axis=0)).sum(axis=1) == 2
    steps = np.asarray(costs, dtype=np.float64)[path[1:, 0], path[1:, 1]]
    steps = np.where(diag, steps * _SQRT2, steps)
    return float(np.cumsum(steps)[-1])


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels so the first real search is fast."""
    for conn in (4, 8):
        astar(np.ones((3, 3)), (0, 0), (2, 2), connectivity=conn)
        descend(cost_to_go(np.ones((3, 3)), (2, 2), connectivity=conn), (0, 0))
