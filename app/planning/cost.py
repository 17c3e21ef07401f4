"""Cost fields G(i, j): the price of entering a cell (paper section 4).

Three methods, one per experiment of section 4.2:

- ``uniform``   Experiment 1: G = 1 on every free cell.
- ``empirical`` Experiment 2: hand-set G (rings around obstacles, or a whole grid),
                with G = 0 at the start and the goal as the paper does.
- ``paper``     Experiment 3, equation (2): G = C / (omega_r * Dmin_r), combined over
                the obstacles by ``max`` (the nearest-weighted obstacle decides) or ``sum``.
                ``weighting="multiply"`` reads omega_r the other way round,
                G = C * omega_r / Dmin_r (see :func:`paper_cost`).

Obstacle cells are ``inf`` in every field. Cells that only the arm rules out are not
marked here: that is the planner's ``blocked`` mask.

:data:`COST_METHODS` is the one table of the methods: how each builds its field from a
scene's cost spec and what the planner's caches ask of it. A new method is one
function here, one entry in the table and its name in ``app.scene.METHODS`` (and in
the ``Literal`` of ``CostSpec.method`` beside it).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from app.jit import kernel
from app.scene import COMBINES, METHODS, WEIGHTINGS, CostSpec


@dataclass(frozen=True)
class CostField:
    G: np.ndarray
    """(nx, nz) float64 entering cost; inf on obstacle cells."""
    C_used: float | None
    """The C of equation (2) that was applied (auto or given); None for other methods."""


def taxicab_distance(mask: np.ndarray) -> np.ndarray:
    """(nx, nz) bool obstacle mask -> (nx, nz) float64 Dmin: the Manhattan distance in
    cells from each cell to the nearest True cell (equation 1); 0 on the mask.

    A mask with no True cell gives inf everywhere.
    """
    mask = np.asarray(mask, dtype=bool)
    out = np.empty(mask.shape, dtype=np.float64)
    _l1_transform(mask, out)
    return out


def _l1_transform(mask: np.ndarray, out: np.ndarray) -> None:
    """out = the exact L1 distance from each cell to the nearest True cell (inf if none).

    The L1 distance to a set separates by axis: min over (a, b) of |i - a| + |j - b| is
    min over a of (|i - a| + the 1-D distance along row a). Each 1-D transform is a
    forward and a backward running minimum with +1 per step (:func:`_l1_kernel`). The
    distance to a set is a pure geometric quantity: other obstacles do not shadow it.
    Every value is a whole number (or inf), so the order of the minima cannot change it.
    """
    _l1_kernel(np.ascontiguousarray(mask, dtype=np.bool_), out)


@kernel
def _l1_kernel(mask, out):
    """:func:`_l1_transform` into ``out`` (nx, nz) float64: along each row, then down
    and up the columns a row at a time (contiguous inner loops)."""
    nx, nz = mask.shape
    for i in range(nx):
        d = np.inf
        for j in range(nz):
            d = 0.0 if mask[i, j] else d + 1.0
            out[i, j] = d
        d = np.inf
        for j in range(nz - 1, -1, -1):
            d = min(out[i, j], d + 1.0)
            out[i, j] = d
    for i in range(1, nx):
        for j in range(nz):
            out[i, j] = min(out[i, j], out[i - 1, j] + 1.0)
    for i in range(nx - 2, -1, -1):
        for j in range(nz):
            out[i, j] = min(out[i, j], out[i + 1, j] + 1.0)


def distance_fields(masks: np.ndarray) -> np.ndarray:
    """(q, nx, nz) bool -> (q, nx, nz) float64 Dmin_r for every obstacle r."""
    masks = np.asarray(masks, dtype=bool)
    out = np.empty(masks.shape, dtype=np.float64)
    for r, m in enumerate(masks):
        _l1_transform(m, out[r])
    return out


def paper_cost(
    dmin: np.ndarray | Sequence[np.ndarray],
    weights: Sequence[float] | np.ndarray,
    occupied: np.ndarray,
    C: float | None = None,
    combine: str = "max",
    weighting: str = "divide",
) -> CostField:
    """Equation (2). ``dmin`` (q, nx, nz) or q arrays (nx, nz), ``weights`` (q,),
    ``occupied`` (nx, nz) bool.

    ``weighting="divide"`` is the paper's formula, G_r = C / (omega_r * Dmin_r): a larger
    omega_r makes the cells near obstacle r *cheaper*, so the path may pass closer. The
    paper also says omega_r is "set according to the possibility of collision", which
    reads as "larger = keep further away"; ``weighting="multiply"``,
    G_r = C * omega_r / Dmin_r, is that reading. ``combine`` takes the max or the sum of
    G_r over the obstacles.

    ``C=None`` picks the smallest C for which the minimum G over free cells is exactly 1
    (the paper: "C is used to adjust the G value bigger than 1"), for either weighting.
    With no obstacle on the grid every free cell costs 1 (``C_used`` is the C given).
    """
    w = np.asarray(weights, dtype=np.float64).reshape(-1, 1, 1)
    free = ~np.asarray(occupied, dtype=bool)
    if weighting not in WEIGHTINGS:
        raise ValueError(f"weighting must be one of {', '.join(WEIGHTINGS)}, got {weighting!r}")
    with np.errstate(divide="ignore"):
        # per-obstacle term without C: 1 / (w_r D_r) or w_r / D_r
        if combine == "max":
            # max_r 1 / (w_r D_r) = 1 / min_r (w_r D_r); max_r w_r / D_r = 1 / min_r (D_r / w_r)
            shape_ = _min_scaled(dmin, w[:, 0, 0], weighting == "divide", free.shape)
            np.divide(1.0, shape_, out=shape_)
        elif combine == "sum":
            d = np.asarray(dmin, dtype=np.float64).reshape(len(dmin), *free.shape)
            shape_ = (1.0 / (w * d) if weighting == "divide" else w / d).sum(axis=0)
        else:
            raise ValueError(f"combine must be one of {', '.join(COMBINES)}, got {combine!r}")
    if not any(np.isfinite(d).any() for d in dmin):
        # No obstacle cell on the grid (no section reaches the plane): there is no
        # distance to weigh, and C / inf would make every cell free of cost (or NaN for
        # C = auto). Every free cell costs 1, as in Experiment 1.
        return CostField(np.where(free, 1.0, np.inf), C)
    if C is None:
        lo = float(np.min(shape_, where=free, initial=np.inf)) if free.any() else 1.0
        C = float(1.0 / lo)
    # G = C * shape on free cells, in place: at 1000 x 1000 every temporary is 8 MB
    G = np.multiply(shape_, C, out=shape_ if combine == "max" else None)
    G[~free] = np.inf
    return CostField(G, float(C))


def _min_scaled(
    dmin: np.ndarray | Sequence[np.ndarray], w: np.ndarray, divide: bool, shape: tuple[int, ...]
) -> np.ndarray:
    """min_r (w_r D_r) (``divide``) or min_r (D_r / w_r), obstacle by obstacle into one
    (nx, nz) array (min is exact, so the order of the obstacles cannot change it)."""
    out = np.empty(shape, dtype=np.float64)
    tmp = np.empty_like(out)
    for r in range(len(dmin)):
        dst = out if r == 0 else tmp
        if divide:
            np.multiply(w[r], dmin[r], out=dst)
        else:
            np.divide(dmin[r], w[r], out=dst)
        if r:
            np.minimum(out, tmp, out=out)
    if len(dmin) == 0:
        out.fill(np.inf)
    return out


def uniform_cost(occupied: np.ndarray) -> CostField:
    """Experiment 1: G = 1 on free cells."""
    return CostField(np.where(np.asarray(occupied, dtype=bool), np.inf, 1.0), None)


def empirical_cost(
    dmin_nearest: np.ndarray,
    occupied: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    rings: Sequence[float] | None = None,
    grid_rows_top_first: Sequence[Sequence[float]] | None = None,
    zero_endpoints: bool = True,
) -> CostField:
    """Experiment 2: hand-set G.

    ``rings[k]`` is G at Manhattan distance k + 1 from the nearest obstacle, 1 beyond;
    or ``grid_rows_top_first``: nz rows of nx numbers, first row = highest z, as a person
    writes the paper's figure 6. G = 0 at start and goal as in the paper, unless
    ``zero_endpoints`` is False (the start and goal then keep their ring or grid value).
    """
    occ = np.asarray(occupied, dtype=bool)
    if grid_rows_top_first is not None:
        rows = np.asarray(grid_rows_top_first, dtype=np.float64)
        G = rows[::-1].T.copy()  # rows[0] is the top: j = nz - 1
        if G.shape != occ.shape:
            raise ValueError(f"empirical grid has shape {G.shape}, the grid is {occ.shape}")
    else:
        table = np.asarray(list(rings or ()) + [1.0], dtype=np.float64)
        d = np.where(np.isfinite(dmin_nearest), dmin_nearest, len(table)).astype(np.int64)
        G = table[np.clip(d - 1, 0, len(table) - 1)]
    G = np.where(occ, np.inf, G)
    if zero_endpoints:
        G[start] = 0.0
        G[goal] = 0.0
    return CostField(G, None)


# ------------------------------------------------------------------------ the methods


class Distances(Protocol):
    """What a method builds its field from (a planner's Geometry is one)."""

    @property
    def occupied(self) -> np.ndarray:
        """(nx, nz) bool, any obstacle."""
        ...

    @property
    def dmin(self) -> np.ndarray | tuple[np.ndarray, ...]:
        """Dmin_r in cells, (nx, nz) float64 per obstacle r: a (q, nx, nz) array or a
        tuple of q arrays."""
        ...

    @property
    def dmin_nearest(self) -> np.ndarray:
        """(nx, nz) float64 min_r Dmin_r."""
        ...


Ends = tuple[tuple[int, int], tuple[int, int]]
"""(start cell, goal cell)."""


@dataclass(frozen=True)
class CostMethod:
    """One way to build G, with what the planner's caches ask of it."""

    uses_endpoints: bool
    """G depends on the start and goal (the empirical G = 0 there): a field cached for
    other endpoints, or a goal-rooted cost-to-go followed from another start, is not
    this method's field."""
    uses_C: bool
    """G is equation (2): scaled by C (``CostField.C_used`` is set) and shaped by the
    weights, ``combine`` and ``weighting``."""
    build: Callable[[CostSpec, np.ndarray, Distances, Ends | None], CostField]
    """(cost spec, weights (q,), distances, (start, goal)) -> the field; ends None gives
    the field without its endpoint terms (the same field when not uses_endpoints)."""


def _uniform(spec: CostSpec, weights: np.ndarray, d: Distances, ends: Ends | None) -> CostField:
    return uniform_cost(d.occupied)


def _empirical(spec: CostSpec, weights: np.ndarray, d: Distances, ends: Ends | None) -> CostField:
    # without ends no cell is zeroed, so the cells passed are never read
    start, goal = ends or ((0, 0), (0, 0))
    return empirical_cost(
        d.dmin_nearest, d.occupied, start, goal, spec.rings, spec.empirical_grid,
        zero_endpoints=ends is not None,
    )  # fmt: skip


def _paper(spec: CostSpec, weights: np.ndarray, d: Distances, ends: Ends | None) -> CostField:
    return paper_cost(d.dmin, weights, d.occupied, spec.C, spec.combine, spec.weighting)


COST_METHODS: dict[str, CostMethod] = {
    "paper": CostMethod(uses_endpoints=False, uses_C=True, build=_paper),  # Experiment 3
    "uniform": CostMethod(uses_endpoints=False, uses_C=False, build=_uniform),  # Experiment 1
    "empirical": CostMethod(uses_endpoints=True, uses_C=False, build=_empirical),  # Experiment 2
}
"""Every cost method by the name a scene's ``cost.method`` gives."""
# The scene layer validates cost.method without importing planning: its list of names
# and this table must agree.
assert tuple(COST_METHODS) == METHODS, (tuple(COST_METHODS), METHODS)
