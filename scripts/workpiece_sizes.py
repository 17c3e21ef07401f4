"""Which square workpieces the carry arm can carry into the paper's box: the table of
docs/workpiece.md. Run: python scripts/workpiece_sizes.py > docs/workpiece-table.md

The product box (scenes/product_box.yaml) at 20 x 20 (the paper's grid) and 40 x 40
cells, the part s x s (along x and the rail) and t thick, held from the start to the
lowest cell centre near x = 0.79 m where it clears the bottom by the margin; planned and
certified in 3-D."""

from __future__ import annotations

import math
import re

from app.errors import NarrowspaceError
from app.planning.planner import Planner
from app.scene import load_scene

SIDES_M = (0.04, 0.08, 0.12, 0.16, 0.20, 0.25, 0.30, 0.40)
THICKNESS_M = (0.02, 0.04, 0.08)
GRIDS = (20, 40)


def goal_xz(n: int, t: float, margin: float = 0.005) -> tuple[float, float]:
    """The cell centre nearest x = 0.79 m, lowest whose part, t thick, clears the
    bottom (z 0.19) by more than the margin (1 mm to spare)."""
    dx, dz = 1.0 / n, 0.90 / n
    i = round((0.79 - 0.05) / dx - 0.5)
    j = math.ceil((0.19 + t + margin + 0.001 - 0.10) / dz - 0.5)
    return 0.05 + (i + 0.5) * dx, 0.10 + (j + 0.5) * dz


def row(planner: Planner, n: int, s: float, t: float) -> str:
    x, z = goal_xz(n, t)
    sets = [f"grid=[{n},{n}]", f"payload.box=[{s},{s},{t}]", f"goal=[{x},{z}]"]
    try:
        p = planner.plan(load_scene(None, sets))
    except NarrowspaceError as e:
        why = re.sub(r" \(\d+ cells reachable from the start\)", "", str(e))
        why = re.sub(r"from \(\d+, \d+\) to \(\d+, \d+\)", "", why).replace("  ", " ")
        return f"| {n}² | {s:.2f} | {t:.2f} | no | {why[:150]} |"
    c = p.certificate
    assert c is not None
    return f"| {n}² | {s:.2f} | {t:.2f} | plans | 3-D clearance {c.min_clearance_m * 1000:.1f} mm ({c.pair[0]} vs {c.pair[1]}) |"


def main() -> None:
    planner = Planner()
    print("| grid | side s (m) | thickness t (m) | carried in? | why / closest pair |")
    print("|---|---|---|---|---|")
    for n in GRIDS:
        for t in THICKNESS_M:
            for s in SIDES_M:
                print(row(planner, n, s, t), flush=True)


if __name__ == "__main__":
    main()
