"""The study: Table 1 and Figure 8 under every reading, with verdicts."""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from app.paper.experiments import FIGURE8_SIZES, PAPER_TABLE1, TABLE1_METHODS
from app.paper.readings.boxes import jittered_scenes
from app.paper.readings.fields import Fields, method_fields
from app.paper.readings.readings import (
    _TIES,
    CROSSOVER_SIZE,
    EXACT,
    READINGS,
    GMode,
    Heuristic,
    Progress,
    Reading,
    Steps,
)
from app.paper.readings.search import SearchOutcome, _prepare, _Prepared, _run, search
from app.planning.cost import COST_METHODS
from app.scene import Scene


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
        m = COST_METHODS[method]
        key = (
            method, reading.heuristic if (reading.heuristic != "C" or m.uses_C) else "min-G",
            reading.epsilon, reading.g, reading.ties, reading.reopen, reading.lazy,
            reading.connectivity,
            reading.empirical_zero if m.uses_endpoints else True,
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
