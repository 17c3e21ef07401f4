"""The paper's experiments: Table 1 and Figure 8 in the paper's setting."""

from __future__ import annotations

from app.paper.experiments import figure8, paper_setting, table1
from app.scene import load_scene


def test_table1_has_the_three_methods_and_honest_counts():
    scene = load_scene()
    rows = table1(scene, repeats=3)
    assert [r.method for r in rows] == ["uniform", "empirical", "paper"]
    by = {r.method: r for r in rows}
    # uniform G = 1: the path cost is the number of cells entered
    assert by["uniform"].path_cost == by["uniform"].path_cells - 1
    # the obstacle-aware methods keep at least as far from the obstacles as uniform G
    assert by["paper"].min_clearance_cells >= by["uniform"].min_clearance_cells
    assert by["empirical"].min_clearance_cells >= by["uniform"].min_clearance_cells
    for r in rows:
        assert r.expansions >= r.path_cells and r.duration_s > 0


def test_figure8_sizes_rescale_the_same_scene_in_metres():
    scene = load_scene()
    pts = figure8(scene, sizes=(10, 16), methods=("empirical", "paper"))
    assert [(p.size, p.method) for p in pts] == [
        (10, "empirical"),
        (10, "paper"),
        (16, "empirical"),
        (16, "paper"),
    ]
    assert pts[2].path_cells > pts[0].path_cells  # finer grid, more cells along the same route


def test_paper_setting_turns_arm_constraints_off_and_uses_4_neighbours():
    s = paper_setting(load_scene(), "uniform", 12)
    assert s.shape == (12, 12) and not s.search.arm_constraints and s.search.connectivity == 4
    assert s.cost.method == "uniform"
