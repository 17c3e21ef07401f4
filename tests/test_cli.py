"""The command line: summaries, overrides, exit codes and one-line errors."""

from __future__ import annotations

import subprocess
import sys

import pytest

from app.cli import main


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_plan_paper_setting_prints_a_summary(capsys):
    assert main(["plan", "--set", "search.arm_constraints=false", "--set", "grid=[24,24]"]) == 0
    out = capsys.readouterr().out
    assert "product box" in out and "grid 24x24" in out and "expansions" in out
    assert "path length" in out and " m " in out


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (
            ["plan", "--set", "obstacles[2].weight=-2"],
            "obstacles[2].weight: must be a finite number > 0, got -2",
        ),
        (["plan", "--set", "grid=[0,20]"], "grid[0]: must be an integer >= 2"),
        (["plan", "--set", "cost.methd=paper"], "did you mean 'method'"),
        (["plan", "no_such_scene.yaml"], "does not exist"),
        (["plan", "--set", "goal=[0.37,0.3]"], "inside obstacle"),
        (["experiments", "--sizes", "a:b"], "--sizes"),
    ],
)
def test_errors_are_one_line_with_exit_code_2_and_write_nothing(tmp_path, args, words):
    out = tmp_path / "out.json"
    r = run(*args, *(["--json", str(out)] if args[0] == "plan" else []))
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert words in r.stderr
    assert not out.exists()


def test_walled_off_goal_is_no_path_exit_2(tmp_path):
    r = run(
        "plan",
        "--set",
        "search.arm_constraints=false",
        "--set",
        "obstacles[3].rect=[0.3,0.55,1.05,1.0]",
    )
    assert r.returncode == 2 and "no path" in r.stderr and r.stderr.count("\n") == 1


def test_builtin_scene_by_name_and_scenes_listing(capsys):
    """`scenes` gives one line per built-in scene: its name, what it shows and how it is
    planned (the arm-less scenes say so); a name also works with - for _."""
    from app.scene import builtin_scenes, load_scene

    assert main(["scenes"]) == 0
    lines = capsys.readouterr().out.splitlines()
    for name, path in builtin_scenes().items():
        (line,) = [ln for ln in lines if ln.split()[0] == name]
        assert len(line.split()) > 4, line  # a description, not a name alone
        arm = load_scene(path).search.arm_constraints
        assert ("planned end-effector only" in line) == (not arm), line
        assert ("the arm cannot" in line) == (not arm), line
    assert main(["plan", "tight_gap", "--set", "search.arm_constraints=false"]) == 0
    assert "tight gap" in capsys.readouterr().out
    assert main(["plan", "product-box", "--set", "search.arm_constraints=false"]) == 0
    out = capsys.readouterr().out
    assert "product box" in out and "weighting divide" in out


def test_scenes_listing_imports_nothing_numeric():
    """`narrowspace scenes` reads every built-in scene's search block with neither
    numpy nor numba nor the robot loaded (it answers in a few tenths of a second)."""
    code = (
        "import sys\n"
        "from app.cli import main\n"
        "assert main(['scenes']) == 0\n"
        "print(sorted(m for m in ('numpy', 'numba', 'scipy', 'trimesh', 'shapely') "
        "if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.splitlines()[-1] == "[]"


def test_unknown_scene_name_lists_the_builtin_scenes():
    from app.scene import builtin_scenes

    r = run("plan", "nosuchscene")
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "'nosuchscene' does not exist" in r.stderr
    assert all(name in r.stderr for name in builtin_scenes())


def test_bench_without_its_extra_says_how_to_install_it(monkeypatch, capsys):
    """Peers that are missing are named with the quoted extra, before the bench runs."""
    import importlib.util

    import app.tools.bench

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name in ("pyastar2d", "networkx", "skimage") else real(name, *a),
    )
    monkeypatch.setattr(app.tools.bench, "main", lambda argv: 0)
    assert main(["bench", "--sizes", "10"]) == 0
    err = capsys.readouterr().err
    assert 'pip install "narrowspace[bench]"' in err and 'pip install ".[bench]"' in err
    assert "pyastar2d" in err


def test_experiments_command_on_a_small_size_range(tmp_path):
    out = tmp_path / "exp"
    r = run("experiments", "--out", str(out), "--sizes", "10:14:2", "--repeats", "2")
    assert r.returncode == 0, r.stderr
    assert {p.name for p in out.iterdir()} == {
        "table1.md",
        "table1.csv",
        "figure8.csv",
        "figure8.png",
    }
    assert "A* with mathematical G(i, j)" in (out / "table1.md").read_text()
    lines = (out / "figure8.csv").read_text().strip().splitlines()
    assert lines[0] == "size,method,expansions,path_cells" and len(lines) == 1 + 3 * 2
    assert (out / "figure8.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plan_exports_json_and_csv_that_read_back(tmp_path):
    from app.planning.export import load_trajectory

    js, cs = tmp_path / "t.json", tmp_path / "t.csv"
    r = run("plan", "--json", str(js), "--csv", str(cs))
    assert r.returncode == 0, r.stderr
    doc = load_trajectory(js)
    assert doc["format"] == "narrowspace.trajectory/2" and doc["plan"]["method"] == "paper"
    assert doc["certificate"]["ok"] and doc["urdf"] == "robot/narrowspace_robot.urdf"
    assert doc["joint_names"] == ["carry_rail", "carry_shoulder", "carry_elbow", "carry_wrist"]
    rows = cs.read_text().strip().splitlines()
    assert rows[0].startswith("time_s,carry_rail_pos") and len(rows) == len(doc["points"]) + 1
    assert f"wrote {js}" in r.stdout


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--urdf", "/nonexistent/robot.urdf"], "URDF file not found"),
        (["--json", "/nonexistent_dir/t.json"], "cannot write"),
        (["--csv", "/proc/t.csv"], "cannot write"),
    ],
)
def test_broken_urdf_or_unwritable_output_is_one_line_exit_2(args, words):
    r = run("plan", *args)
    assert r.returncode == 2 and words in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_broken_urdf_file_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/></robot")
    r = run("plan", "--urdf", str(bad))
    assert r.returncode == 2 and str(bad) in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_arm_scene_without_trajectory_refuses_export(tmp_path):
    out = tmp_path / "t.json"
    r = run("plan", "tight_gap", "--json", str(out))
    assert r.returncode == 2 and "no trajectory to export" in r.stderr and not out.exists()


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--readings", "exact,nope"], "--readings: unknown reading 'nope'; valid: all, exact"),
        (["--readings", "--jitter", "-1"], "--jitter: must be an integer >= 0, got -1"),
        (["--readings", "--seed", "-3"], "--seed: must be an integer >= 0, got -3"),
        (["--jitter", "5"], "--jitter: applies to --readings only"),
        (["--readings", "--sizes", "1:3"], "--sizes"),
    ],
)
def test_experiments_readings_bad_flags_are_one_line_exit_2_and_write_nothing(
    tmp_path, args, words
):
    out = tmp_path / "r"
    r = run("experiments", *args, "--out", str(out))
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert words in r.stderr
    assert not out.exists()


def test_experiments_readings_writes_the_study_and_prints_a_verdict_per_reading(tmp_path):
    out = tmp_path / "r"
    r = run(
        "experiments", "--readings", "exact,h-C", "--sizes", "10,14", "--jitter", "2",
        "--out", str(out),
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    lines = [line for line in r.stdout.splitlines() if line]  # rich's progress leaves one blank
    assert lines[0].startswith("exact: Table 1 order no (formula 258, uniform 105")
    assert lines[1].startswith("h-C: Table 1 order yes (formula 101, uniform 105")
    assert "jittered scenes" in lines[0] and "Every combination of the aspects" in lines[2]
    assert {p.name for p in out.iterdir()} == {
        "readings.md", "readings_table1.csv", "readings_figure8.csv", "readings_verdicts.csv",
        "readings_sweep.csv", "figure8_readings.png", "figure8_h-C.png",
    }  # fmt: skip
    md = (out / "readings.md").read_text()
    assert "--readings exact,h-C --sizes 10,14 --jitter 2 --out" in md


def test_bare_narrowspace_with_serve_options_is_serve(monkeypatch):
    """`narrowspace --port 8321` runs serve with that port (as `narrowspace` alone does)."""
    from app import cli

    seen: dict = {}
    monkeypatch.setattr(cli, "_cmd_serve", lambda args: seen.update(vars(args)) or 0)
    assert cli.main(["--port", "8321", "--host", "127.0.0.1"]) == 0
    assert seen["port"] == 8321 and seen["command"] == "serve"


def test_bare_narrowspace_with_a_bad_port_is_serves_one_line(capsys):
    assert main(["--port", "70000"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["narrowspace: error: --port: must be an integer from 0 to 65535, got 70000"]
