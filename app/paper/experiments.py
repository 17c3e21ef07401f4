"""The paper's experiments, reproduced: Table 1 and Figure 8 (section 4.2).

Both run in the paper's setting: the end-effector cell path only
(``search.arm_constraints: false``), 4-neighbour A*, the default scene's start and goal.
"""

from __future__ import annotations

import csv
import dataclasses
import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from app.planning.planner import Planner
from app.scene import Scene

TABLE1_METHODS = ("uniform", "empirical", "paper")
LABELS = {
    "uniform": "A* without collision avoidance (G = 1)",
    "empirical": "A* with empirical G",
    "paper": "A* with mathematical G(i, j)",
}
# Table 1 of the paper: duration (s), number of steps.
PAPER_TABLE1 = {"uniform": (0.270679, 106), "empirical": (0.270876, 191), "paper": (0.277456, 76)}
FIGURE8_SIZES = tuple(range(10, 41, 2))

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class Table1Row:
    method: str
    duration_s: float
    """Median wall time of the search alone over the repeats."""
    expansions: int
    """Nodes expanded: our reading of the paper's "number of steps"."""
    path_cells: int
    path_length_m: float
    path_cost: float
    min_clearance_cells: float
    """Smallest Manhattan distance (cells) from a path cell to the nearest obstacle."""
    mean_clearance_cells: float
    """Mean of that distance over the path's cells: how far the path keeps off overall."""


@dataclass(frozen=True)
class Figure8Point:
    size: int
    method: str
    expansions: int
    path_cells: int


def paper_setting(scene: Scene, method: str, size: int | None = None) -> Scene:
    """The scene as the paper plans it: given method, 4-neighbour, no arm constraints."""
    search = dataclasses.replace(
        scene.search, arm_constraints=False, connectivity=4, heuristic_weight=1.0
    )
    shape = scene.shape if size is None else (size, size)
    return dataclasses.replace(
        scene,
        shape=shape,
        search=search,
        cost=dataclasses.replace(scene.cost, method=method),  # type: ignore[arg-type]
    )


def table1(
    scene: Scene,
    repeats: int = 21,
    progress: Progress | None = None,
    planner: Planner | None = None,
) -> list[Table1Row]:
    planner = planner or Planner()
    rows = []
    total = len(TABLE1_METHODS) * repeats
    for m, method in enumerate(TABLE1_METHODS):
        s = paper_setting(scene, method)
        times = []
        p = None
        for k in range(repeats):
            p = planner.plan(s, with_trajectory=False)
            times.append(p.search.duration_s)
            if progress:
                progress(m * repeats + k + 1, total)
        assert p is not None
        rows.append(
            Table1Row(
                method,
                statistics.median(times),
                p.expansions,
                len(p.path_cells),
                p.path_length_m,
                p.path_cost,
                p.min_clearance_cells,
                float(p.geometry.dmin_nearest[p.path_cells[:, 0], p.path_cells[:, 1]].mean()),
            )
        )
    return rows


def figure8(
    scene: Scene,
    sizes: Sequence[int] = FIGURE8_SIZES,
    methods: Sequence[str] = ("empirical", "paper"),
    progress: Progress | None = None,
    planner: Planner | None = None,
) -> list[Figure8Point]:
    planner = planner or Planner()
    out = []
    total = len(sizes) * len(methods)
    for k, size in enumerate(sizes):
        for m, method in enumerate(methods):
            p = planner.plan(paper_setting(scene, method, size), with_trajectory=False)
            out.append(Figure8Point(size, method, p.expansions, len(p.path_cells)))
            if progress:
                progress(k * len(methods) + m + 1, total)
    return out


def table1_markdown(rows: Sequence[Table1Row]) -> str:
    lines = [
        "| Method | Duration (ms, median) | Expansions (ours) | Steps (paper) | Path cells | "
        "Path length (m) | Path cost | Min / mean clearance (cells) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {LABELS[r.method]} | {r.duration_s * 1e3:.3f} | {r.expansions} | {PAPER_TABLE1[r.method][1]} | "
            f"{r.path_cells} | {r.path_length_m:.3f} | {r.path_cost:.2f} | "
            f"{r.min_clearance_cells:g} / {r.mean_clearance_cells:.2f} |"
        )
    return "\n".join(lines) + "\n"


def write_outputs(
    out_dir: str | Path, rows: Sequence[Table1Row], points: Sequence[Figure8Point]
) -> list[Path]:
    """Write table1.md, table1.csv, figure8.csv and figure8.png; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "table1.md", out / "table1.csv", out / "figure8.csv", out / "figure8.png"]
    paths[0].write_text(table1_markdown(rows))
    with paths[1].open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            [fl.name for fl in dataclasses.fields(Table1Row)] + ["paper_steps", "paper_duration_s"]
        )
        for r in rows:
            w.writerow(
                [*dataclasses.astuple(r), PAPER_TABLE1[r.method][1], PAPER_TABLE1[r.method][0]]
            )
    with paths[2].open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([fl.name for fl in dataclasses.fields(Figure8Point)])
        for pt in points:
            w.writerow(dataclasses.astuple(pt))
    _plot_figure8(points, paths[3])
    return paths


def _plot_figure8(points: Sequence[Figure8Point], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")  # files only; never open a window
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    for method, style in (("empirical", "s--"), ("paper", "o-"), ("uniform", "^:")):
        pts = [p for p in points if p.method == method]
        if pts:
            ax.plot([p.size for p in pts], [p.expansions for p in pts], style, label=LABELS[method])
    ax.set_xlabel("grid size n (n x n cells)")
    ax.set_ylabel("expansions (search steps)")
    ax.set_title("Figure 8 reproduced: steps vs size of the space")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
