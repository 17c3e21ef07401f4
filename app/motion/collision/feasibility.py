"""The arm feasibility map: per cell, IK validity and whole-robot clearance for both elbow
branches, decided with Lipschitz bounds instead of measured cell by cell."""

from __future__ import annotations

import functools
import math
import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from app.jit import kernel
from app.motion.collision.kernels import _pair_d, _pair_lb, _place
from app.motion.collision.model import (
    PAIR_OBSTACLE,
    TOUCH_TOL_M,
    CollisionModel,
    clear_enough,
    closest,
)
from app.motion.kinematics import (
    BRANCHES,
    IK_OK,
    IK_REASONS,
    _ik_cell,
    ik_params,
)


@dataclass(frozen=True)
class FeasibilityMap:
    """Per-cell IK validity and whole-robot clearance for both elbow branches."""

    branches: tuple[str, ...]
    """("up", "down"): index of the first axis of the per-branch arrays."""
    q: np.ndarray
    """(2, nx, nz, 4) joint solution per branch (NaN where out of reach)."""
    ik_valid: np.ndarray
    """(2, nx, nz) bool: reachable with the cup level and inside all joint limits."""
    ik_reason: np.ndarray
    """(2, nx, nz) int8 IK reason code (see app.motion.kinematics.IK_REASONS)."""
    clearance_bound_m: np.ndarray
    """(2, nx, nz) what decided each cell, in metres: at least the margin, a proven
    lower bound of the whole-robot clearance (the cell is clear); below it, a proven
    upper bound (it is not); NaN where IK is invalid or the cell was skipped. The exact
    clearance of a cell is one :func:`closest` away."""
    feasible_branch: np.ndarray
    """(2, nx, nz) bool: IK valid and clear enough (see :func:`clear_enough`)."""
    feasible: np.ndarray
    """(nx, nz) bool: some branch is feasible."""
    margin_m: float
    """Clearance the map required."""
    model: CollisionModel
    """What was checked (the closest pairs index its pairs)."""

    def explain(self, cell: tuple[int, int]) -> str:
        """Why a cell is (in)feasible, both branches in one line (the one explanation
        the CLI's errors and the browser's notifications show)."""
        i, j = cell
        parts = []
        for b, name in enumerate(self.branches):
            code = int(self.ik_reason[b, i, j])
            if code != IK_OK:
                parts.append(f"elbow {name}: {IK_REASONS[code]}")
                continue
            # Exact here: the map holds a bound above the margin and nothing on skipped cells.
            c = closest(self.model, self.q[b, i, j])
            words = distance_words(self.model, c.pair, c.distance_m, self.margin_m)
            parts.append(f"elbow {name}: {words}")
        return "; ".join(parts)


def distance_words(model: CollisionModel, pair: int, d: float, margin_m: float) -> str:
    """'carry_cup is 2.9 mm from 'bottom' (needs >= 5 mm)', 'carry_forearm overlaps
    'ceiling' by 25.0 mm', ...: which link, what it meets, how far, true for any sign."""
    if pair < 0:
        return "nothing to hit"
    a, b = (int(v) for v in model.pairs[pair])
    other = repr(model.owner[b]) if model.pair_kind[pair] == PAIR_OBSTACLE else model.owner[b]
    held = model.payload
    if held is not None and model.owner[a] == held.name:
        if d < -TOUCH_TOL_M:
            how = f"would be {-d * 1000:.0f} mm inside {other} there"
        elif d <= TOUCH_TOL_M:
            how = f"would touch {other} there"
        else:
            how = f"would be {d * 1000:.1f} mm from {other} there"
        need = (
            f" (needs >= {margin_m * 1000:g} mm)"
            if margin_m > 0 and d >= -TOUCH_TOL_M and d < margin_m
            else ""
        )
        return f"{held.words()} {how}{need}"
    if d <= TOUCH_TOL_M:
        how = f"overlaps {other} by {-d * 1000:.1f} mm" if d < -TOUCH_TOL_M else f"touches {other}"
    else:
        how = f"is {d * 1000:.1f} mm from {other}"
    need = f" (needs >= {margin_m * 1000:g} mm)" if margin_m > 0 and d < margin_m else ""
    return f"{model.owner[a]} {how}{need}"


def feasibility_map(
    model: CollisionModel,
    cell_centres_xz: np.ndarray,
    margin_m: float = 0.0,
    skip: np.ndarray | None = None,
) -> FeasibilityMap:
    """IK validity and whole-robot clearance of every cell centre, both branches.

    cell_centres_xz: (nx, nz, 2) cup positions in metres. ``skip`` (nx, nz) bool marks
    cells nobody needs checked (the planner passes its obstacle cells, which it blocks
    anyway): their IK is solved, their clearance is NaN and they are not feasible.

    The map decides each cell, it does not measure it: ``clearance_bound_m`` holds a
    proven lower bound at least the margin (clear) or a proven upper bound below it
    (not clear), from one evaluation of the pairs that can decide or, along a column,
    from the previous evaluation and how far the joints moved since (see
    :func:`_map_columns`). Feasibility is exactly that of the exact clearance; the
    exact value of a cell is one :func:`closest` away (:meth:`FeasibilityMap.explain`).
    """
    cc = np.asarray(cell_centres_xz, dtype=float)
    if cc.ndim != 3 or cc.shape[-1] != 2:
        raise ValueError(f"cell_centres_xz must have shape (nx, nz, 2), got {cc.shape}")
    nx, nz = cc.shape[:2]
    sk = np.zeros((nx, nz), dtype=np.bool_) if skip is None else np.asarray(skip, dtype=np.bool_)
    if sk.shape != (nx, nz):
        raise ValueError(f"skip must have shape {(nx, nz)}, got {sk.shape}")
    arm = model.arm
    cap = _cap_of(margin_m)
    q = np.empty((2, nx, nz, 4))
    reason = np.empty((2, nx, nz), dtype=np.int8)
    cl = np.empty((2, nx, nz))
    args = (
        np.ascontiguousarray(cc), sk, cap, MAP_SLACK_M, ik_params(arm, model.plane_y_m),
        arm.lower, arm.upper, _pair_levers(model), *model.kernel_args, q, reason, cl, True,
    )  # fmt: skip
    _in_column_chunks(nx, nz, lambda lo, hi: _map_columns(lo, hi, *args))
    return _the_map(model, q, reason, cl, margin_m)


def _cap_of(margin_m: float) -> float:
    """The clearance a cell needs (a touch is never clear)."""
    return float(margin_m) if margin_m > 0.0 else math.nextafter(TOUCH_TOL_M, math.inf)


def obstacle_elements(
    model: CollisionModel, pieces_per_obstacle: Sequence[int]
) -> list[np.ndarray]:
    """The element indices of each obstacle's pieces (the model lists them obstacle by
    obstacle, piece by piece, after the robot's elements)."""
    elems = np.unique(model.pairs[model.pair_kind == PAIR_OBSTACLE, 1])
    if len(elems) != sum(pieces_per_obstacle):
        raise ValueError("the model's obstacle elements are not the footprints' pieces")
    ends = np.cumsum([0, *pieces_per_obstacle])
    return [elems[lo:hi] for lo, hi in zip(ends, ends[1:], strict=False)]


def update_feasibility_map(
    old: FeasibilityMap,
    model: CollisionModel,
    cell_centres_xz: np.ndarray,
    skip: np.ndarray,
    old_skip: np.ndarray,
    old_moved: np.ndarray,
    new_moved: np.ndarray,
) -> FeasibilityMap:
    """The map :func:`feasibility_map` makes for ``model`` (same cells, ``old``'s
    margin), from ``old``: the map of the same arm and plane among obstacles that differ
    from this model's only in some elements, ``old_moved`` in ``old.model`` and
    ``new_moved`` here (the pieces of the obstacles that moved). ``skip``, ``old_skip``:
    the two maps' skip masks. The IK of every cell is ``old``'s.

    The moved pieces' pairs alone are decided over the map, before and after (the same
    column kernel, a few pairs instead of all). A clear cell stays clear iff the new
    pieces are clear, its bound the smaller of the two; a blocked cell whose old pieces
    were clear had an unmoved witness and stays blocked; one whose new pieces block it
    is blocked by them. Only the rest, blocked before by what moved away, and the cells
    whose skip changed, are decided again against every pair. Feasibility is exactly
    the full map's; the bounds are as valid, not the same numbers.
    """
    cc = np.ascontiguousarray(cell_centres_xz, dtype=float)
    nx, nz = cc.shape[:2]
    margin_m = old.margin_m
    cap = _cap_of(margin_m)
    valid = old.ik_reason == IK_OK
    live = valid & ~skip[None]
    cl_new = _decide(model, _pairs_of(model, new_moved), cc, skip, cap, old)
    was_clear = clear_enough(old.clearance_bound_m, margin_m)
    new_clear = clear_enough(cl_new, margin_m)
    cl = np.where(
        was_clear,
        np.where(new_clear, np.minimum(old.clearance_bound_m, cl_new), cl_new),
        np.where(new_clear, old.clearance_bound_m, cl_new),
    )
    # blocked before, clear of the new pieces: blocked still if the old pieces were clear
    ask = live & ~was_clear & new_clear
    ask_cells = ask.any(axis=0) & ~old_skip
    cl_old = _decide(old.model, _pairs_of(old.model, old_moved), cc, ~ask_cells, cap, old)
    redo = (ask & ~clear_enough(cl_old, margin_m)).any(axis=0) | (skip != old_skip)
    if redo.any():
        cl_redo = _decide(model, np.arange(len(model.pairs)), cc, skip | ~redo, cap, old)
        cl = np.where(redo[None], cl_redo, cl)
    cl = np.where(live, cl, np.nan)
    return _the_map(model, old.q, old.ik_reason, cl, margin_m)


def _pairs_of(model: CollisionModel, elements: np.ndarray) -> np.ndarray:
    """The indices of the model's pairs against any of these elements."""
    return np.flatnonzero(np.isin(model.pairs[:, 1], elements))


def _decide(
    model: CollisionModel,
    pairs: np.ndarray,
    cc: np.ndarray,
    skip: np.ndarray,
    cap: float,
    ik: FeasibilityMap,
) -> np.ndarray:
    """(2, nx, nz) bounds deciding the clearance over the given pairs only (NaN where
    skipped or the IK failed), with the IK of ``ik``."""
    nx, nz = cc.shape[:2]
    q, reason = ik.q, ik.ik_reason  # read only: the kernel solves no IK here
    cl = np.full((2, nx, nz), np.inf)
    if len(pairs) == 0 or skip.all():
        return np.where((reason == IK_OK) & ~skip[None], cl, np.nan)
    arm = model.arm
    lever = np.ascontiguousarray(_levers_of(model)[pairs])
    kargs = (*model.kernel_args[:-1], np.ascontiguousarray(model.pairs[pairs]))
    args = (
        cc, skip, cap, MAP_SLACK_M, ik_params(arm, model.plane_y_m), arm.lower, arm.upper,
        lever, *kargs, q, reason, cl, False,
    )  # fmt: skip
    _in_column_chunks(nx, nz, lambda lo, hi: _map_columns(lo, hi, *args))
    return cl


def _the_map(
    model: CollisionModel, q: np.ndarray, reason: np.ndarray, cl: np.ndarray, margin_m: float
) -> FeasibilityMap:
    valid = reason == IK_OK
    feas_b = valid & clear_enough(cl, margin_m)
    return FeasibilityMap(
        branches=BRANCHES,
        q=q,
        ik_valid=valid,
        ik_reason=reason,
        clearance_bound_m=cl,
        feasible_branch=feas_b,
        feasible=np.asarray(feas_b.any(axis=0)),
        margin_m=float(margin_m),
        model=model,
    )


_THREAD_MIN_CELLS = 4_096
"""Maps with fewer cells run in the calling thread (threads cost more than they give)."""


_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()


def _workers() -> ThreadPoolExecutor:
    """The map's threads, started once per process: a drag decides the map three times,
    and starting two threads each time cost more than the work on a busy machine."""
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(
                max_workers=min(os.cpu_count() or 1, 8), thread_name_prefix="feasibility"
            )
        return _pool


def _in_column_chunks(nx: int, nz: int, run: Callable[[int, int], object]) -> None:
    """run(lo, hi) over column ranges covering 0..nx, on a few threads for big maps (the
    kernel releases the GIL). More chunks than threads even out the work: obstacle
    columns are cheap and columns near the walls are dear."""
    workers = min(os.cpu_count() or 1, 8)
    if nx * nz < _THREAD_MIN_CELLS or workers < 2 or nx < 2:
        run(0, nx)
        return
    chunks = min(nx, 4 * workers)
    bounds = [nx * c // chunks for c in range(chunks + 1)]
    pool = _workers()
    for f in [pool.submit(run, lo, hi) for lo, hi in zip(bounds, bounds[1:], strict=False)]:
        f.result()


@functools.lru_cache(maxsize=8)
def _levers_of(model: CollisionModel) -> np.ndarray:
    """:func:`_pair_levers`, once per model (a drag updates the map from the last one)."""
    return _pair_levers(model)


def _pair_levers(model: CollisionModel) -> np.ndarray:
    """(P, 3): moving joint k by dq changes pair p's distance by at most
    lever[p, k] * |dq| (shoulder, elbow, wrist).

    Joint k's axis passes through the origin of carry frame k (see ``_frames``); a point
    of frame f >= k is at most the links between them plus its own distance from
    frame f's origin away from it, and a rotation moves it at most that times |dq|.
    Distance is 1-Lipschitz in the motion of either element, and a motion both
    elements share (joints up to the lower element's frame) does not change it.
    """
    ch = model.chain
    link = (0.0, math.hypot(ch[6], ch[7]), math.hypot(ch[9], ch[10]))
    out = np.zeros((len(model.pairs), 3))
    far_of: dict[int, float] = {}  # an element's reach, once (it is in many pairs)
    for p, (a, o) in enumerate(model.pairs):
        fa, fo = int(model.frame[a]), int(model.frame[o])
        e, f, lo = (a, fa, fo) if fa >= fo else (o, fo, fa)
        far = far_of.get(int(e))
        if far is None:
            s, n = model.start[e], model.count[e]
            far = far_of[int(e)] = float(np.hypot(*model.verts[s : s + n].T).max())
        for k in range(max(lo, 0) + 1, f + 1):  # the joints that move e against the other
            out[p, k - 1] = sum(link[k:f]) + far
    return out


MAP_SLACK_M = 0.02
"""Where the feasibility map evaluates a clear cell it evaluates every pair closer than
the margin plus this, so that the next cells along the column, whose joints moved less
than this allows to matter, need no evaluation at all."""


@kernel(nogil=True)
def _map_columns(
    i0, i1, cc, skip, cap, slack, ikp, lower, upper, lever, chain, frame, start, count,
    verts, radius, y_lo, y_hi, centre, reach, pairs, q_out, reason_out, cl_out, solve_ik,
):  # fmt: skip
    """Columns i0..i1-1 of :func:`feasibility_map` into q_out, reason_out and cl_out,
    cells visited in a serpentine so that consecutive cells are neighbours. Without
    ``solve_ik`` q_out and reason_out already hold the IK of every cell (an update).

    A pair's distance at q is within sum_k lever[p, k] |q_k - r_k| of its distance at r
    (:func:`_pair_levers`), either way. So, per elbow branch, with D that sum for the
    largest levers:

    * after a cell r found clear, every pair at least cap + S away (S >= 0), a cell
      with D <= S is clear too, with lower bound cap + S - D, unevaluated;
    * after a cell r found not clear by a pair at distance d < cap (the witness), a
      cell with d + D(witness) < cap is not clear, with upper bound d + D, unevaluated;
    * an evaluation tries the witness first and stops at the first pair closer than
      cap; it skips a pair whose lower bound (from its last exact distance or circle
      bound, less its levers' motion since; or its circle bound here) is at least
      cap + slack, and evaluates the others exactly.
    """
    P = pairs.shape[0]
    ref_d = np.full((2, P), -np.inf)  # no bound yet
    ref_q = np.zeros((2, P, 3))
    wv = np.empty(verts.shape)
    wc = np.empty(centre.shape)
    far = np.zeros(3)
    for p in range(P):
        for k in range(3):
            far[k] = max(far[k], lever[p, k])
    hi = cap + slack
    nz = cc.shape[1]
    # per branch: 1 clear at r with slack s; 0 not clear by pair w at distance dw
    state = np.full(2, -1)
    s = np.zeros(2)
    w = np.zeros(2, dtype=np.int64)
    dw = np.zeros(2)
    r = np.zeros((2, 3))
    for i in range(i0, i1):
        for jj in range(nz):
            j = jj if (i - i0) % 2 == 0 else nz - 1 - jj
            if solve_ik:
                c0, c1 = _ik_cell(
                    cc[i, j, 0], cc[i, j, 1], ikp, lower, upper, q_out[0, i, j], q_out[1, i, j]
                )
                reason_out[0, i, j], reason_out[1, i, j] = c0, c1
            else:
                c0, c1 = reason_out[0, i, j], reason_out[1, i, j]
            cl_out[0, i, j] = cl_out[1, i, j] = np.nan
            if skip[i, j]:
                continue
            for b in range(2):
                if (c0 if b == 0 else c1) != IK_OK:
                    continue
                qc = q_out[b, i, j]
                d1, d2, d3 = abs(qc[1] - r[b, 0]), abs(qc[2] - r[b, 1]), abs(qc[3] - r[b, 2])
                if state[b] == 1:
                    v = s[b] - (far[0] * d1 + far[1] * d2 + far[2] * d3)
                    v -= 1e-12 * (1.0 + abs(v))  # rounding in the bound
                    if v >= 0.0:
                        cl_out[b, i, j] = cap + v
                        continue
                elif state[b] == 0:
                    x = w[b]
                    v = dw[b] + lever[x, 0] * d1 + lever[x, 1] * d2 + lever[x, 2] * d3
                    v += 1e-12 * (1.0 + abs(v))
                    if v < cap:
                        cl_out[b, i, j] = v
                        continue
                _place(qc, chain, frame, start, count, verts, centre, wv, wc)
                hit, low = -1, np.inf
                if state[b] == 0:
                    x = w[b]
                    d = _pair_d(pairs[x, 0], pairs[x, 1], wv, start, count, radius, y_lo, y_hi)
                    ref_d[b, x] = d
                    ref_q[b, x, 0], ref_q[b, x, 1], ref_q[b, x, 2] = qc[1], qc[2], qc[3]
                    if d < cap:
                        hit, low = x, d
                if hit < 0:
                    for p in range(P):
                        bound = ref_d[b, p] - (
                            lever[p, 0] * abs(qc[1] - ref_q[b, p, 0])
                            + lever[p, 1] * abs(qc[2] - ref_q[b, p, 1])
                            + lever[p, 2] * abs(qc[3] - ref_q[b, p, 2])
                        )
                        bound -= 1e-12 * (1.0 + abs(bound))
                        if bound < hi:
                            lb = _pair_lb(pairs[p, 0], pairs[p, 1], wc, reach, y_lo, y_hi)
                            if lb > bound:
                                bound = lb
                            if bound < hi:
                                bound = _pair_d(
                                    pairs[p, 0], pairs[p, 1], wv, start, count, radius, y_lo,
                                    y_hi,
                                )  # fmt: skip
                            ref_d[b, p] = bound
                            ref_q[b, p, 0], ref_q[b, p, 1], ref_q[b, p, 2] = qc[1], qc[2], qc[3]
                        low = min(low, bound)
                        if bound < cap:
                            hit = p
                            break
                r[b, 0], r[b, 1], r[b, 2] = qc[1], qc[2], qc[3]
                cl_out[b, i, j] = low
                if hit >= 0:
                    state[b], w[b], dw[b] = 0, hit, low
                else:
                    state[b], s[b] = 1, low - cap
