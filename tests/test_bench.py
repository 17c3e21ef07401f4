"""Smoke of the benchmarks: they run end to end on tiny grids (no timing asserts)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

from app.tools.bench import box_problem, main, random_problem, run

ROOT = Path(__file__).resolve().parents[1]


def test_bench_runs_every_installed_peer_and_all_costs_agree(tmp_path):
    out = tmp_path / "bench.json"
    rows = run(sizes=[12], repeats=1, out_json=str(out), progress=False)
    doc = json.loads(out.read_text())
    assert doc["rows"] == rows and "machine" in doc
    ours = {r["grid"]: r for r in rows if r["method"] == "narrowspace"}
    assert set(ours) == {"box", "random"} and all(r["expansions"] > 0 for r in ours.values())
    eight = [r for r in rows if r["method"] == "narrowspace 8-nbr"]
    assert {r["grid"] for r in eight} == {"box", "random"}
    assert all(r["connectivity"] == 8 and r["ns_per_expansion"] > 0 for r in eight)
    for r in rows:
        if r["median_ms"] is not None and r["connectivity"] == 4:
            assert abs(r["cost"] - ours[r["grid"]]["cost"]) <= 1e-6 * ours[r["grid"]]["cost"]
    for peer, module in (("pyastar2d", "pyastar2d"), ("networkx", "networkx")):
        ran = any(r["method"] == peer for r in rows)
        noted = any(peer in n for n in doc["notes"])
        assert ran != noted and ran == (importlib.util.find_spec(module) is not None)


def test_bench_main_takes_an_argv_list(tmp_path):
    argv = ["--sizes", "8", "--repeats", "1", "--methods", "narrowspace", "--no-progress"]
    assert main([*argv, "--json", str(tmp_path / "b.json")]) == 0


def test_problems_are_connected_and_scaled():
    for p in (box_problem(16), random_problem(16)):
        assert p.costs.shape == (16, 16) and p.costs[p.start] < float("inf")
        assert min(p.costs[p.costs < float("inf")]) == 1.0


def test_replan_benchmark_runs(tmp_path):
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import bench_replan
    finally:
        sys.path.pop(0)
    out = tmp_path / "r.json"
    assert (
        bench_replan.main(
            [
                "--sizes",
                "20",
                "--repeats",
                "1",
                "--json",
                str(out),
                "--no-trajectory",
                "--new-sizes",
                "30",
            ]
        )  # fmt: skip
        == 0
    )
    doc = json.loads(out.read_text())
    (row,) = doc["replan"]
    assert row["n"] == 20 and row["start_only_reuse_ms"] >= 0
    (new,) = doc["new_size"]
    assert new["n"] == 30 and new["map_ms"] > 0 and new["brute_over_map"] > 0


def test_workpiece_benchmark_runs(tmp_path):
    """The held part's benchmark runs end to end at the paper's grid (no timing asserts)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import bench_workpiece
    finally:
        sys.path.pop(0)
    out = tmp_path / "w.json"
    assert bench_workpiece.main(["--sizes", "20", "--repeats", "1", "--json", str(out)]) == 0
    (row,) = json.loads(out.read_text())["rows"]
    assert row["n"] == 20 and row["task_warm_ms"] > 0 and row["map_with_ms"] > 0
