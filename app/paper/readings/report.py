"""The study's tables, CSVs and figure."""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Iterable, Sequence
from pathlib import Path

from app.paper.experiments import LABELS, PAPER_TABLE1, TABLE1_METHODS
from app.paper.readings.readings import CROSSOVER_SIZE, Reading
from app.paper.readings.study import Figure8Row, Study, SweepRow, TableRow, Verdict, table1_factor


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
        "*Within × of the paper*: the largest factor between a method's step count here and"
        " the paper's Table 1 count, over the three methods (max of ours / paper and"
        " paper / ours; 1.00 = the paper's own counts, 2.00 = some method off by half or"
        " double). *What differs from exact* names the aspects of the reading that are not"
        " those of `exact` (the textbook A* of `app.planning.search.astar`): the heuristic"
        " (`min-G`: Manhattan distance times the smallest G; `C`: times the formula's C,"
        " as the reading `h-C` does; `C-all`: times C for all three fields; `unscaled`: the"
        " distance alone), epsilon (weighted A*, f = g + ε h), g"
        " (`accumulated` sum of G, or `entered`: the entered cell's G alone), ties (order"
        " among equal f), reopen (closed cells reopened when g improves), lazy (stale"
        " entries expanded) and steps (what a step counts: `expanded`, `generated` or"
        " `pops`); `app/paper/readings/readings.py` defines each.",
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
        # every panel labelled and with its x ticks (sharex hides them above the last row)
        ax.set_xlabel("grid size n (n x n cells)", fontsize=9 if single else 7)
        ax.set_ylabel("steps", fontsize=9 if single else 7)
        ax.tick_params(labelbottom=True, labelsize=8 if single else 6)
        if single:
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
