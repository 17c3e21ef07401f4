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
from typing import Any

import numpy as np
from numba.cpython.unsafe.numbers import leading_zeros, trailing_zeros

from app.errors import NoPathError
from app.jit import kernel

SQRT2 = math.sqrt(2.0)
"""The length of a diagonal step, in cells (8-neighbour search and path costs)."""
# numba's count-leading/trailing-zeros intrinsics (LLVM ctlz / cttz); Any because mypy
# reads an intrinsic's call signature as its typing-time one
_clz: Any = leading_zeros
_ctz: Any = trailing_zeros


@dataclass(frozen=True)
class SearchResult:
    path: np.ndarray
    """(k, 2) int64 cells, start first, goal last."""
    cost: float
    """Sum of entering costs along the path (start excluded), float64."""
    expansions: int
    """Nodes popped from the open list and expanded (the paper's "search steps")."""
    duration_s: float
    """Wall time of the compiled search (its pass that lays out the cost array included;
    input checks and result packing excluded)."""
    expanded: np.ndarray
    """(nx, nz) bool: the cells expanded (closed) by this search."""


# Memory layout and open list (what makes the kernel fast):
#
# - The grid is padded with a border of blocked cells and its row stride W is a power of
#   two >= nz + 1, so a neighbour is p +- 1 or p +- W with no bounds check, and a node's
#   row and column are a shift and a mask, not a division.
# - Entering cost and g of a cell sit side by side in one float64 array (``cg[2p]``,
#   ``cg[2p + 1]``): a relaxation touches one cache line, not two.
# - A blocked cell has cost inf and g -inf, and a closed node's g is set to -inf, so the
#   one test ``g(u) + c < g(v)`` rejects blocked, closed and non-improving neighbours
#   alike, in both directions (A* enters v at c(v); the cost-to-go search leaves u at
#   c(u)). A diagonal step adds ``(c_a - c_a) + (c_b - c_b)`` for its two corner cells:
#   0 when both are free, NaN when one is blocked, and a NaN ``g`` fails the test, so
#   corner cutting costs no branch.
# - The open list is ordered by (f, key) with key = tie << 32 | p: lowest f, then the
#   node nearer the goal (fewer expansions on plateaus of equal f), then the lower node
#   index. That is a total order, so ties are deterministic and the expansion order does
#   not depend on how the queue is built. The key is a uint64 (a float64 key would round
#   the node index away once the 8-neighbour tie, 1024 x the octile distance, passed
#   2**21).
# - With a consistent heuristic the popped f never decreases, so the open list is a
#   radix heap over the float64 bit pattern of f (for f >= 0 the bits order like the
#   value): bucket b > 0 holds entries whose f differs from the last popped f ("last")
#   first in bit b - 1, as linked lists in a pool with a free list. A push is O(1); when
#   nothing is left at or below last, the lowest non-empty bucket is split around its
#   minimum, the new last. A binary heap pays a hard-to-predict branch per level on
#   every pop; the radix heap moves an entry a few times, each move a shift and a store
#   (1000² box: 117 -> 81 ns per expansion).
# - Entries with f == last (plateaus: uniform costs, G = C / Dmin's few values) sit in a
#   binary heap of bare uint64 keys, one compare per level; entries below last, which
#   rounding (g + h summed in another order) or an inflated heuristic (heuristic_weight
#   > 1) can produce, in a binary heap on (f, key) that is emptied first. So the pop
#   order is exactly a binary heap's on (f, key) whatever the input; only the speed
#   relies on monotone f.
# - Each node is pushed at most once per free neighbour, so the queue arrays are
#   allocated at that bound once (untouched pages cost nothing) and never grow.
# - Every index is uint64: numba then emits no negative-index wraparound checks. Mixing
#   int64 and uint64 in numba gives float64, hence the explicit constants.


@kernel(inline=True)
def _before(fa, ka, fb, kb):
    """(fa, ka) < (fb, kb), lexicographically."""
    return fa < fb or (fa == fb and ka < kb)


@kernel
def _heap_pop(heap, size):
    """Remove the root of a heap of (f, key) pairs that now holds ``size`` entries (the
    last one moves)."""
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
        if c2 < n2 and _before(heap[c2], heap[c2 + one], heap[child], heap[child + one]):
            child = c2
        fc = heap[child]
        kc = heap[child + one]
        if _before(fc, kc, f, key):
            heap[pos] = fc
            heap[pos + one] = kc
            pos = child
        else:
            break
    heap[pos] = f
    heap[pos + one] = key


@kernel
def _heap_push(heap, pos, f, key):
    """Insert (f, key) at entry ``pos`` (the new last entry) and restore heap order."""
    one = np.uint64(1)
    two = np.uint64(2)
    zero = np.uint64(0)
    while pos > zero:
        par = (pos - one) >> one
        fp = heap[two * par]
        kp = heap[two * par + one]
        if _before(f, key, fp, kp):
            heap[two * pos] = fp
            heap[two * pos + one] = kp
            pos = par
        else:
            break
    heap[two * pos] = f
    heap[two * pos + one] = key


@kernel
def _key_heap_pop(heap, size):
    """Remove the root of a heap of keys (f all equal) that now holds ``size`` entries."""
    one = np.uint64(1)
    key = heap[size]
    pos = np.uint64(0)
    while True:
        child = pos + pos + one
        if child >= size:
            break
        kc = heap[child]
        c2 = child + one
        if c2 < size and heap[c2] < kc:
            child = c2
            kc = heap[c2]
        if kc < key:
            heap[pos] = kc
            pos = child
        else:
            break
    heap[pos] = key


@kernel
def _key_heap_push(heap, pos, key):
    """Insert ``key`` at entry ``pos`` (the new last entry) of a heap of keys."""
    one = np.uint64(1)
    zero = np.uint64(0)
    while pos > zero:
        par = (pos - one) >> one
        kp = heap[par]
        if key < kp:
            heap[pos] = kp
            pos = par
        else:
            break
    heap[pos] = key


@kernel(inline=True)
def _follow(link, shift, a, b, nmax, out):
    """Write the cells of the chain a, link[a], ..., b (padded node indices) into
    ``out`` as (i, j) pairs; returns the number of cells, or 0 if there are more than
    ``nmax``."""
    mask = (np.int64(1) << shift) - 1
    p = np.int64(a)
    k = 0
    while True:
        if k == nmax:
            return 0
        out[2 * k] = (p >> shift) - 1
        out[2 * k + 1] = p & mask
        k += 1
        if p == b:
            return k
        p = np.int64(link[p])


@kernel
def _solve(
    costs,
    shift,
    si,
    sj,
    ti,
    tj,
    conn8,
    reverse,
    eps,
    cg,
    link,
    heap,
    below,
    pool,
    nxt,
    ws,
    closed,
    togo,
    path,
):
    """Layout pass, then A* from (si, sj) to (ti, tj), or with ``reverse`` Dijkstra from
    (si, sj) over reversed edges to every cell (ti, tj unused).

    Work arrays, all allocated by the caller (numba allocates nothing here: each array
    constructor it types adds a tenth of a second to a cold compile): ``cg`` float64,
    2 slots per padded cell; ``link`` uint32 per padded cell, filled with each node's
    parent (A*) or successor towards the root (reverse); ``heap`` uint64, 1 slot per
    queue entry (the keys that tie with last), ``below`` and ``pool`` uint64, 2 slots
    per queue entry, and ``nxt`` uint32, 1 per queue entry; ``ws`` uint64, 154
    slots (bucket heads and minima, neighbour tables).

    Outputs: ``closed`` (padded,) bool, False on entry, True where A* expanded;
    ``togo`` (nx, nz) float64, inf on entry, the cost-to-go where reverse settled;
    ``path`` int64, 2 slots per cell, the A* path from goal to start as (i, j) pairs.
    Returns (status, cost, count, k): status 0 = done, 1 = a cost is NaN or negative,
    2 = the goal is unreachable; cost of the A* path, count = nodes expanded (A*) or
    settled (reverse), k = cells on the A* path.
    """
    nx, nz = costs.shape
    zero = np.uint64(0)
    one = np.uint64(1)
    two = np.uint64(2)
    inf = np.inf
    sh = np.uint64(shift)
    W = one << sh
    mask = W - one
    n = (np.uint64(nx) + two) << sh

    # --- layout: padded (cost, g), and hmin = the smallest cost of a free cell other
    # than start and goal (any path to the goal enters at least d such cells but the
    # last); one pass
    for p in range(W):
        cg[2 * p] = inf
        cg[2 * p + 1] = -inf
    for p in range((nx + 1) * W, (nx + 2) * W):
        cg[2 * p] = inf
        cg[2 * p + 1] = -inf
    bad = False
    hmin = inf
    for i in range(nx):
        base = (i + 1) * W
        if i in (si, ti):
            for j in range(nz):
                c = costs[i, j]
                if c < hmin and not ((i == si and j == sj) or (i == ti and j == tj)):
                    hmin = c
        else:  # a branch-free loop for every other row
            for j in range(nz):
                hmin = min(hmin, costs[i, j])
        for j in range(nz):
            c = costs[i, j]
            bad |= not (c >= 0.0)
            cg[2 * (base + j)] = c
            cg[2 * (base + j) + 1] = inf if c < inf else -inf
        # of the padding only column nz (right of the last cell) and column W - 1 (left
        # of column 0, one row down) are ever read
        for p in (base + nz, base + W - 1):
            cg[2 * p] = inf
            cg[2 * p + 1] = -inf
    if bad:
        return 1, inf, 0, 0
    if reverse or hmin == inf:
        hmin = 0.0
    # a goal cheaper than hmin (empirical G = 0): lowering h by one step of the
    # difference keeps the last edge consistent. The start may be cheaper too, but
    # g(start) = 0 is final at once, so edges into it never matter.
    slack = 0.0 if reverse else max(0.0, hmin - costs[ti, tj])
    if conn8:
        slack *= 1.4142135623730951

    # --- the open list (layout notes above): bucket heads ws[0:65] and minima
    # ws[65:130]; then the neighbour tables: offset, and the two corner cells of a
    # diagonal step (the node itself for an orthogonal one), orthogonal first
    nil = np.uint32(0xFFFFFFFF)
    full = np.uint64(0xFFFFFFFFFFFFFFFF)
    c64 = np.uint64(64)
    s32 = np.uint64(32)
    low = np.uint64(0xFFFFFFFF)
    for q in range(65):
        ws[q] = nil
        ws[65 + q] = full
    nonempty = zero  # bit b set = bucket b is not empty
    free = nil
    top = np.uint32(0)
    nnb = 8 if conn8 else 4
    ws[130] = W
    ws[131] = zero - W
    ws[132] = one
    ws[133] = zero - one
    for k in range(4):
        a = W if k < 2 else zero - W
        b = one if k % 2 == 0 else zero - one
        ws[134 + k] = a + b
        ws[142 + k] = a
        ws[150 + k] = b
    for k in range(4):
        ws[138 + k] = zero
        ws[146 + k] = zero

    root = (np.uint64(si) + one) * W + np.uint64(sj)
    goal = (np.uint64(ti) + one) * W + np.uint64(tj) if not reverse else n
    pgi = goal >> sh
    gj = goal & mask
    cg[two * root + one] = 0.0
    heap[0] = root  # f(root) = 0 = last: the only entry needs no true f
    size = one
    nbelow = zero
    last = zero
    count = 0
    while True:
        if nbelow > zero:
            u = below[1] & low
            nbelow -= one
            if nbelow > zero:
                _heap_pop(below, nbelow)
        else:
            if size == zero:
                if nonempty == zero:
                    break
                # split the lowest non-empty bucket around its minimum, the new "last"
                b = np.uint64(_ctz(nonempty))
                nonempty &= ~(one << b)
                last = ws[65 + b]
                ws[65 + b] = full
                s = ws[b]
                ws[b] = nil
                while s != nil:
                    following = nxt[s]
                    fb = pool[two * s]
                    if fb == last:
                        _key_heap_push(heap, size, pool[two * s + one])
                        size += one
                        nxt[s] = free
                        free = s
                    else:
                        b2 = c64 - np.uint64(_clz(fb ^ last))
                        nxt[s] = ws[b2]
                        ws[b2] = s
                        ws[65 + b2] = min(ws[65 + b2], fb)
                        nonempty |= one << b2
                    s = following
            u = heap[0] & low
            size -= one
            if size > zero:
                _key_heap_pop(heap, size)
        gu = cg[two * u + one]
        if gu == -inf:
            continue  # a stale entry of a node already closed
        cg[two * u + one] = -inf
        count += 1
        if reverse:
            togo[(u >> sh) - one, u & mask] = gu
        else:
            closed[u] = True
            if u == goal:
                k = _follow(link, shift, goal, root, path.shape[0] // 2, path)
                return 0, gu, count, k
        cu = cg[two * u]
        for k in range(nnb):
            v = u + ws[130 + k]
            if k < 4:
                c = cu if reverse else cg[two * v]
                ng = gu + c
            else:
                za = cg[two * (u + ws[138 + k])]
                zb = cg[two * (u + ws[146 + k])]
                corner = (za - za) + (zb - zb)
                if corner != 0.0:
                    # a cut corner (NaN): ng is NaN whatever v holds, and v may lie
                    # outside the padded grid (up-left of row 0, column 0), so read u
                    v = u
                c = cu if reverse else cg[two * v]
                ng = gu + (c * 1.4142135623730951 + corner)
            # false for a blocked v (ng = inf or g = -inf), a closed v (g = -inf), a
            # cut corner (ng = NaN), or no improvement
            if ng < cg[two * v + one]:
                cg[two * v + one] = ng
                link[v] = np.uint32(u)
                if reverse:
                    fv = ng
                    tie = zero
                else:
                    vi = v >> sh
                    vj = v & mask
                    di = vi - pgi if vi > pgi else pgi - vi
                    dj = vj - gj if vj > gj else gj - vj
                    if conn8:
                        lo = min(di, dj)
                        d = float(max(di, dj) - lo) + 1.4142135623730951 * float(lo)
                        tie = np.uint64(d * 1024.0)
                    else:
                        tie = di + dj
                        d = float(tie)
                    h = hmin * d - slack
                    fv = ng + eps * (h if h > 0.0 else 0.0)
                fb = np.float64(fv).view(np.uint64)
                key = (tie << s32) | v
                if fb == last:
                    _key_heap_push(heap, size, key)
                    size += one
                elif fb < last:
                    _heap_push(below, nbelow, fb, key)
                    nbelow += one
                else:
                    if free != nil:
                        s = free
                        free = nxt[s]
                    else:
                        s = top
                        top += np.uint32(1)
                    b2 = c64 - np.uint64(_clz(fb ^ last))
                    pool[two * s] = fb
                    pool[two * s + one] = key
                    nxt[s] = ws[b2]
                    ws[b2] = s
                    ws[65 + b2] = min(ws[65 + b2], fb)
                    nonempty |= one << b2
    return (0 if reverse else 2), inf, count, 0


class _Scratch(threading.local):
    """Per-thread work arrays, reused across searches: a fresh 16 MB array per search at
    1000x1000 costs ~4 ms of page faults alone (a quarter of the search at 100x100)."""

    cg: np.ndarray = np.empty(0)
    parent: np.ndarray = np.empty(0, dtype=np.uint32)
    heap: np.ndarray = np.empty(0, dtype=np.uint64)
    below: np.ndarray = np.empty(0, dtype=np.uint64)
    pool: np.ndarray = np.empty(0, dtype=np.uint64)
    nxt: np.ndarray = np.empty(0, dtype=np.uint32)
    path: np.ndarray = np.empty(0, dtype=np.int64)
    ws: np.ndarray = np.empty(154, dtype=np.uint64)
    last: tuple[tuple[int, int, bool], _Work] | None = None


_scratch = _Scratch()


@dataclass(frozen=True)
class _Work:
    """The work arrays of one search (see :func:`_solve`)."""

    shift: int
    cg: np.ndarray
    parent: np.ndarray
    heap: np.ndarray
    below: np.ndarray
    pool: np.ndarray
    nxt: np.ndarray
    ws: np.ndarray
    path: np.ndarray


def _buffers(nx: int, nz: int, conn8: bool) -> _Work:
    """This thread's work arrays, grown to an (nx, nz) grid (the views of the last shape
    are kept: building them is a third of a small search's Python overhead)."""
    sc = _scratch
    if sc.last is not None and sc.last[0] == (nx, nz, conn8):
        return sc.last[1]
    shift = _shift_for(nz)
    n = (nx + 2) << shift
    if sc.cg.shape[0] < 2 * n:
        sc.cg = np.empty(2 * n)
        sc.parent = np.empty(n, dtype=np.uint32)
    # each node is pushed at most once per free neighbour, the root once more
    m = (8 if conn8 else 4) * nx * nz + 1
    if sc.nxt.shape[0] < m:
        # separate arrays, each used from its start: a 4- and an 8-neighbour search then
        # share the same (cached) memory
        sc.heap = np.empty(m, dtype=np.uint64)
        sc.below = np.empty(2 * m, dtype=np.uint64)
        sc.pool = np.empty(2 * m, dtype=np.uint64)
        sc.nxt = np.empty(m, dtype=np.uint32)
    path = _path_buffer(nx * nz)
    w = _Work(
        shift,
        sc.cg,
        sc.parent,
        sc.heap[:m],
        sc.below[: 2 * m],
        sc.pool[: 2 * m],
        sc.nxt[:m],
        sc.ws,
        path,
    )
    sc.last = ((nx, nz, conn8), w)
    return w


def _path_buffer(cells: int) -> np.ndarray:
    """This thread's int64 buffer for a path of up to ``cells`` cells, as (i, j) pairs."""
    sc = _scratch
    if sc.path.shape[0] < 2 * cells:
        sc.path = np.empty(2 * cells, dtype=np.int64)
    return sc.path[: 2 * cells]


_BAD_COSTS = "costs must be >= 0 or inf (blocked); found NaN or a negative value"
_NO_CLOSED = np.zeros(0, dtype=np.bool_)
_NO_TOGO = np.empty((0, 0))
_NO_PATH = np.empty(0, dtype=np.int64)


def _shift_for(nz: int) -> int:
    """log2 of the padded row stride: the smallest power of two >= nz + 1."""
    return max(1, int(nz).bit_length())


def _check(
    costs: np.ndarray, cells: dict[str, tuple[int, int]], connectivity: int
) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Validate the input (except NaN / negative costs, which the layout pass finds)."""
    costs = np.ascontiguousarray(costs, dtype=np.float64).view()
    # one kernel specialisation: numba types a read-only array (the planner's cached
    # costs are) apart from a writable one and would compile the whole search twice
    costs.flags.writeable = False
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
    w = _buffers(nx, nz, conn8)
    closed = np.zeros((nx + 2) << w.shift, dtype=np.bool_)
    t0 = time.perf_counter()
    status, cost, expansions, k = _solve(
        costs,
        w.shift,
        s[0],
        s[1],
        t[0],
        t[1],
        conn8,
        False,
        float(heuristic_weight),
        w.cg,
        w.parent,
        w.heap,
        w.below,
        w.pool,
        w.nxt,
        w.ws,
        closed,
        _NO_TOGO,
        w.path,
    )
    duration = time.perf_counter() - t0
    if status == 1:
        raise ValueError(_BAD_COSTS)
    if status == 2:
        raise NoPathError(
            f"no path from {s} to {t}: the goal is walled off ({expansions} cells reachable from the start)"
        )
    path = w.path[: 2 * k].reshape(k, 2)[::-1].copy()
    expanded = closed.reshape(nx + 2, -1)[1 : nx + 1, :nz]
    return SearchResult(path, float(cost), int(expansions), duration, expanded)


@kernel
def _descend(succ, shift, start, goal, out):
    """The cells from start to goal along ``succ`` into ``out`` (see :func:`_follow`)."""
    return _follow(succ, shift, start, goal, out.shape[0] // 2, out)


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
    w = _buffers(nx, nz, conn8)
    succ = np.empty((nx + 2) << w.shift, dtype=np.uint32)
    togo = np.full((nx, nz), np.inf)
    t0 = time.perf_counter()
    status, _, settled, _ = _solve(
        costs,
        w.shift,
        t[0],
        t[1],
        -1,
        -1,
        conn8,
        True,
        1.0,
        w.cg,
        succ,
        w.heap,
        w.below,
        w.pool,
        w.nxt,
        w.ws,
        _NO_CLOSED,
        togo,
        _NO_PATH,
    )
    duration = time.perf_counter() - t0
    if status == 1:
        raise ValueError(_BAD_COSTS)
    return CostToGo(
        t, connectivity, togo, succ, shift=w.shift, settled=int(settled), duration_s=duration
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
    out = _path_buffer(nx * nz)
    k = _descend(ctg.successor, ctg.shift, ps, pt, out)
    return out[: 2 * k].reshape(k, 2).copy()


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
    steps = np.where(diag, steps * SQRT2, steps)
    return float(np.cumsum(steps)[-1])


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels so the first real search is fast.

    There are two: one for A* and the cost-to-go search in both connectivities (the mode
    and the connectivity are run-time flags, not specialisations), and the tree walk.
    """
    astar(np.ones((3, 3)), (0, 0), (2, 2))
    descend(cost_to_go(np.ones((3, 3)), (2, 2)), (0, 0))
