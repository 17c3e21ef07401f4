"""``narrowspace`` command line: serve | plan | experiments | scenes | bench.

Every expected failure (a bad scene, no path, an unwritable output) is one line on
stderr and exit code 2, with no traceback and no output file written.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from app.errors import NarrowspaceError, UsageError

EXIT_USAGE = 2


def _scene_arg(value: str | None) -> str | None:
    """A scene argument is a file path (a scene YAML, or the zip the browser exports for
    a scene with meshes) or the name of a built-in scene (``product_box``, also written
    ``product-box``). Neither: SceneError listing the built-in names."""
    if value is None:
        return None
    from app.errors import SceneError
    from app.scene import builtin_scene_path, builtin_scenes
    from app.scene.archive import is_scene_zip, unpack_scene_zip

    if Path(value).exists():
        return str(unpack_scene_zip(value)) if is_scene_zip(value) else value
    named = builtin_scene_path(value)
    if named is not None:
        return named
    names = ", ".join(builtin_scenes())
    raise SceneError(
        "",
        f"scene file {value!r} does not exist, and no built-in scene has that name "
        f"(built-in scenes: {names})",
    )


def _cmd_plan(args: argparse.Namespace) -> int:
    from rich.console import Console

    from app.planning.cost import COST_METHODS
    from app.planning.planner import Planner
    from app.scene import load_scene

    scene = load_scene(_scene_arg(args.scene), args.set or ())
    if args.bag:
        from app.planning.bag import check_bag_target

        check_bag_target(args.bag)
    planner = Planner(urdf_path=args.urdf)
    _ = planner.robot  # a broken --urdf is one line before anything is compiled
    _kernels_for(scene.shape[0] * scene.shape[1])
    if scene.task:
        from app.cli_job import plan_task_or_job

        return plan_task_or_job(args, scene, planner, _write_all, _plan_task)
    # The 3-D certificate is what an export needs; the summary's in-plane clearance is a
    # lower bound of the 3-D one already (and its check costs an import of coal).
    p = planner.plan(scene, certify=bool(args.json or args.csv or args.bag))
    outputs: list[str] = []
    if args.json or args.csv or args.bag:
        from app.planning import export

        doc = export.plan_document(p, planner.robot)  # refuses what is not certified
        assert p.trajectory is not None
        jobs: list[tuple[str, export.Writer]] = []
        if args.json:
            jobs.append((args.json, export.json_writer(doc)))
        if args.csv:
            jobs.append((args.csv, export.csv_writer(p.trajectory)))
        outputs = _write_all(jobs, doc, args.bag, planner)
    con = Console(highlight=False, soft_wrap=True)
    c = "-" if p.C_used is None else f"{p.C_used:.6g}"
    how = (
        f" (combine {scene.cost.combine}, weighting {scene.cost.weighting}, C {c})"
        if COST_METHODS[scene.cost.method].uses_C
        else ""
    )
    con.print(f"[bold]{scene.name}[/bold]  ({scene.source})")
    con.print(
        f"  method {scene.cost.method}{how}   grid {scene.shape[0]}x{scene.shape[1]}"
        f"   {scene.search.connectivity}-neighbour   epsilon {scene.search.heuristic_weight:g}"
        f"   arm constraints {'on' if scene.search.arm_constraints else 'off'}"
    )
    con.print(f"  start cell {p.start_cell} -> goal cell {p.goal_cell}")
    con.print(
        f"  expansions {p.expansions}   path cells {len(p.path_cells)}   path length {p.path_length_m:.3f} m"
        f"   path cost {p.path_cost:.4g}   min clearance {_cells(p.min_clearance_cells)}"
    )
    if not p.geometry.occupied.any():
        con.print(
            f"  note: no obstacle meets the working plane at y = {scene.plane_y_m:g} m "
            "(within the carry arm's slab): every cell costs 1"
        )
    if p.trajectory is not None:
        t = p.trajectory
        con.print(
            f"  trajectory {t.duration_s:.2f} s, {len(t.times_s)} points, branch {t.branch},"
            f" clearance {t.min_clearance_m * 1000:.2f} mm"
            f" ({planner.collision_model(scene).describe(t.sweep.pair)})"
        )
        if p.certificate is not None:
            cert = p.certificate
            con.print(
                f"  3-D clearance {cert.min_clearance_m * 1000:.2f} mm ({cert.pair[0]} vs "
                f"{cert.pair[1]}, t = {cert.at_time_s:.2f} s; {cert.samples} configurations "
                "checked by coal)"
            )
        for k, off in zip(("start", "goal"), p.endpoint_offsets_m, strict=True):
            if off > 0:
                con.print(
                    f"  the {k} was moved {off * 1000:.1f} mm to its cell's centre (the point itself is not clear)"
                )
    elif p.trajectory_error:
        con.print(f"  no arm trajectory: {p.trajectory_error}")
    con.print(f"  search {p.duration_s * 1e3:.3f} ms   plan {p.plan_time_s * 1e3:.1f} ms")
    for o in outputs:
        con.print(f"  wrote {o}")
    return 0


def _write_all(jobs: list, doc: dict[str, Any], bag: str | None, planner: Any) -> list[str]:
    """Write the files and the bag, all or nothing: the bag is staged under a temporary
    name first and named last."""
    from app.planning import export

    staged = None
    if bag:
        from app.planning.bag import stage_bag

        staged = stage_bag(bag, doc, Path(planner.robot.urdf_path).read_text(encoding="utf-8"))
    try:
        export.write_files(jobs)
    except BaseException:
        if staged is not None:
            from app.planning.bag import discard_bag

            discard_bag(staged)
        raise
    if staged is not None:
        from app.planning.bag import commit_bag

        commit_bag(staged, bag)  # type: ignore[arg-type]
    return [path for path, _ in jobs] + ([bag] if bag else [])


def _plan_task(args: argparse.Namespace, scene: Any, planner: Any) -> int:
    """``plan`` of a scene with a ``task:``: every step planned and certified, a line per
    step, then one document with a segment per step (nothing written when a step fails)."""
    from rich.console import Console

    from app.planning import export
    from app.planning.task import plan_task

    task = plan_task(planner, scene, certify=True)
    outputs: list[str] = []
    if args.json or args.csv or args.bag:
        doc = export.task_document(task, planner.robot)
        jobs: list[tuple[str, export.Writer]] = []
        if args.json:
            jobs.append((args.json, export.json_writer(doc)))
        if args.csv:
            jobs.append((args.csv, export.doc_csv_writer(doc)))
        outputs = _write_all(jobs, doc, args.bag, planner)
    con = Console(highlight=False, soft_wrap=True)
    con.print(f"[bold]{scene.name}[/bold]  ({scene.source})  task of {len(task.steps)} steps")
    for st in task.steps:
        p = st.plan
        t, cert = p.trajectory, p.certificate
        assert t is not None and cert is not None
        goal = scene.task[st.index].goal_xz_m
        load = f"holding the {scene.payload.name}" if st.held and scene.payload else "empty"
        then = f", then {st.then}" if st.then else ""
        con.print(
            f"  step {st.index + 1}: -> ({goal[0]:g}, {goal[1]:g}) {load}{then}: "
            f"{len(p.path_cells)} cells, {t.duration_s:.2f} s, 3-D clearance "
            f"{cert.min_clearance_m * 1000:.2f} mm ({cert.pair[0]} vs {cert.pair[1]})"
        )
    con.print(f"  plan {task.plan_time_s * 1e3:.1f} ms")
    for o in outputs:
        con.print(f"  wrote {o}")
    return 0


def _cells(n: float) -> str:
    """A distance in cells, in words: "1 cell", "3 cells", "- (no obstacle)"."""
    if not math.isfinite(n):
        return "- (no obstacle on the plane)"
    return f"{n:g} cell" if n == 1 else f"{n:g} cells"


def _kernels_for(cells: int) -> None:
    """On the first run on a machine the kernels compile in the background while a
    small grid plans with their Python source; a large grid waits. Either way, say so:
    otherwise the first plan is seconds of silence."""
    from app.tools import kernels

    if kernels.cache_is_warm():
        return
    if cells <= kernels.PYTHON_MAX_CELLS:
        print(
            "narrowspace: first run on this machine: the planner's kernels compile in the "
            "background (cached for later runs); this plan runs them uncompiled ...",
            flush=True,
        )
        kernels.before_plan(cells)
        return
    print(
        "narrowspace: compiling the planner's kernels (first run on this machine; "
        "they are cached for later runs) ...",
        flush=True,
    )
    t0 = time.perf_counter()
    kernels.before_plan(cells)
    print(f"narrowspace: compiled in {time.perf_counter() - t0:.1f} s", flush=True)


def _parse_sizes(text: str) -> list[int]:
    try:
        if ":" in text:
            parts = [int(v) for v in text.split(":")]
            lo, hi = parts[0], parts[1]
            step = parts[2] if len(parts) > 2 else 2
            sizes = list(range(lo, hi + 1, step))
        else:
            sizes = [int(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(
            "--sizes", f"must be LO:HI[:STEP] or a comma list of integers, got {text!r}"
        ) from None
    if not sizes or min(sizes) < 2:
        raise UsageError("--sizes", f"needs grid sizes >= 2, got {text!r}")
    return sizes


def _cmd_experiments(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import Progress

    from app.paper import experiments as ex
    from app.planning.planner import Planner
    from app.scene import load_scene

    sizes = _parse_sizes(args.sizes)
    if args.repeats < 1:
        raise UsageError("--repeats", f"must be an integer >= 1, got {args.repeats}")
    scene = load_scene(_scene_arg(args.scene))
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise NarrowspaceError(f"--out: {out} exists and is not a directory")
    if args.readings is not None:
        return _experiments_readings(args, scene, sizes, out)
    for flag, value in (("--jitter", args.jitter), ("--seed", args.seed)):
        if value is not None:
            raise UsageError(flag, "applies to --readings only")
    planner = Planner()
    con = Console(highlight=False, soft_wrap=True)
    with Progress(console=con, transient=True) as bar:
        t1 = bar.add_task("Table 1 ", total=len(ex.TABLE1_METHODS) * args.repeats)
        rows = ex.table1(scene, args.repeats, lambda k, n: bar.update(t1, completed=k), planner)
        t8 = bar.add_task("Figure 8", total=len(sizes) * 2)
        points = ex.figure8(
            scene, sizes, progress=lambda k, n: bar.update(t8, completed=k), planner=planner
        )
    try:
        paths = ex.write_outputs(out, rows, points)
    except OSError as e:
        raise NarrowspaceError(f"--out: cannot write to {out}: {e.strerror}") from None
    print(ex.table1_markdown(rows))
    for p in paths:
        con.print(f"wrote {p}")
    return 0


def _experiments_readings(args: argparse.Namespace, scene: Any, sizes: list[int], out: Path) -> int:
    """``experiments --readings``: the paper's claims under each reading (app.paper.readings)."""
    import time

    from rich.console import Console
    from rich.progress import Progress

    from app.paper import readings as rd

    t0 = time.perf_counter()
    names = args.readings.split(",") if args.readings != "all" else []
    chosen = rd.reading_by_name([n.strip() for n in names]) if names else rd.READINGS
    jitter = 100 if args.jitter is None else args.jitter
    seed = 0 if args.seed is None else args.seed
    if jitter < 0:
        raise UsageError("--jitter", f"must be an integer >= 0, got {jitter}")
    if seed < 0:
        raise UsageError("--seed", f"must be an integer >= 0, got {seed}")
    command = " ".join(
        ["narrowspace experiments", *([args.scene] if args.scene else []), "--readings"]
        + ([args.readings] if names else [])
        + ([] if args.sizes == "10:40:2" else ["--sizes", args.sizes])
        + ([] if args.jitter is None else ["--jitter", str(jitter)])
        + ([] if args.seed is None else ["--seed", str(seed)])
        + ["--out", str(out)]
    )
    con = Console(highlight=False, soft_wrap=True)
    with Progress(console=con, transient=True) as bar:
        task = bar.add_task("Readings", total=None)
        study = rd.run_study(
            scene, chosen, sizes, jitter, seed, sweep=True,
            progress=lambda k, n: bar.update(task, completed=k, total=n),
        )  # fmt: skip
    try:
        paths = rd.write_study(out, study, command)
    except OSError as e:
        raise NarrowspaceError(f"--out: cannot write to {out}: {e.strerror}") from None
    for v in study.verdicts:
        con.print(v.line(study.steps(v.reading)))
    con.print(rd.sweep_summary(study))
    for p in paths:
        con.print(f"wrote {p}")
    con.print(f"study {study.duration_s:.1f} s, command {time.perf_counter() - t0:.1f} s")
    return 0


def _cmd_serve(args: argparse.Namespace) -> int:
    if not 0 <= args.port <= 65535:
        raise UsageError("--port", f"must be an integer from 0 to 65535, got {args.port}")
    from app.scene import load_scene
    from app.ui.serve import serve

    path = _scene_arg(args.scene)
    load_scene(path)  # fail fast, in one line, before the server starts
    serve(
        path,
        host=args.host,
        port=args.port,
        urdf_path=args.urdf,
        allowed_hosts=args.allow_host or (),
    )
    return 0


BENCH_EXTRA = 'pip install "narrowspace[bench]" (from a clone: pip install ".[bench]")'
"""How to install the peers ``narrowspace bench`` compares against (quoted: an unquoted
``[bench]`` is a glob in zsh)."""


def _cmd_bench(args: argparse.Namespace) -> int:
    import importlib.util

    from app.tools.bench import PEERS
    from app.tools.bench import main as bench_main

    missing = sorted(
        {m.module for m in PEERS if m.module and importlib.util.find_spec(m.module) is None}
    )
    if missing:
        print(
            f"narrowspace bench: {', '.join(missing)} not installed, so those peers are "
            f"skipped; to compare against them: {BENCH_EXTRA}",
            file=sys.stderr,
        )
    rest = args.bench_args
    return bench_main(rest[1:] if rest[:1] == ["--"] else rest)


def _cmd_import(args: argparse.Namespace) -> int:
    from rich.console import Console

    from app.tools.cad_import import import_mesh

    out = args.out or f"{Path(args.mesh).stem}.yaml"
    path, notes = import_mesh(
        args.mesh,
        out,
        rail=args.rail,
        scale=args.scale,
        at=None if args.at is None else tuple(args.at),
        rpy_deg=None if args.rpy is None else tuple(args.rpy),
        place=args.place,
    )
    con = Console(highlight=False, soft_wrap=True)
    for n in notes:
        con.print(f"  note: {n}")
    con.print(f"wrote {path} (plan it: narrowspace plan {path}; open it: narrowspace serve {path})")
    return 0


def _cmd_scenes(args: argparse.Namespace) -> int:
    """One line per built-in scene: name, what it shows, how it is planned."""
    from app.scene import builtin_scenes, scene_search, scene_summary

    named = builtin_scenes()
    width = max(len(n) for n in named)
    for name, path in named.items():
        arm = scene_search(path).arm_constraints
        how = "whole arm checked" if arm else "planned end-effector only"
        print(f"{name:<{width}}  {scene_summary(path)} ({how})")
    folder = Path(next(iter(named.values()))).parent
    print(f"(files in {folder}; pass a name or any scene file to plan / serve)")
    return 0


def _scene_and_urdf(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scene",
        nargs="?",
        help="scene YAML file, a scene zip exported by the app, or a built-in scene name "
        "(default: product_box)",
    )
    p.add_argument("--urdf", metavar="PATH", help="robot URDF (default: the built-in one)")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="narrowspace",
        description="Obstacle-weighted A* path planning for a dual-arm robot in a narrow box.",
    )
    sub = ap.add_subparsers(dest="command")

    pp = sub.add_parser(
        "plan", help="plan a scene and print a summary; optionally export the trajectory"
    )
    _scene_and_urdf(pp)
    pp.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a scene key, e.g. obstacles[0].weight=2 or grid=[40,40] (repeatable)",
    )
    pp.add_argument("--json", metavar="OUT", help="write the trajectory as JSON")
    pp.add_argument("--csv", metavar="OUT", help="write the trajectory as CSV")
    pp.add_argument(
        "--bag",
        metavar="DIR",
        help="write the trajectory as a rosbag2 (a JointTrajectory per step, the URDF)",
    )
    pp.set_defaults(func=_cmd_plan)

    pe = sub.add_parser("experiments", help="reproduce the paper's Table 1 and Figure 8")
    pe.add_argument("scene", nargs="?", help="scene (default: product_box)")
    pe.add_argument(
        "--out", default="experiments_out", help="output directory (default: experiments_out)"
    )
    pe.add_argument(
        "--sizes",
        default="10:40:2",
        help="Figure 8 grid sizes, LO:HI[:STEP] or a list (default 10:40:2)",
    )
    pe.add_argument(
        "--repeats", type=int, default=21, help="timing repeats per Table 1 method (default 21)"
    )
    pe.add_argument(
        "--readings",
        nargs="?",
        const="all",
        metavar="NAMES",
        help="instead: Table 1 and Figure 8 under each reading of the paper's unstated "
        "details (all, or a comma list of names), with verdicts",
    )
    pe.add_argument(
        "--jitter", type=int, help="with --readings: jittered product boxes (default 100)"
    )
    pe.add_argument("--seed", type=int, help="with --readings: jitter seed (default 0)")
    pe.set_defaults(func=_cmd_experiments)

    pv = sub.add_parser("serve", help="open the browser app (the default command)")
    _scene_and_urdf(pv)
    pv.add_argument(
        "--host",
        default="127.0.0.1",
        help="interface to listen on (default 127.0.0.1; anything else is reachable from the network)",
    )
    pv.add_argument(
        "--port", type=int, default=8080, help="port (default 8080; a busy port moves up)"
    )
    pv.add_argument(
        "--allow-host",
        action="append",
        metavar="NAME",
        help="a further host name the page may be opened as (e.g. this machine's LAN name "
        "with --host 0.0.0.0); loopback names are always allowed (repeatable)",
    )
    pv.set_defaults(func=_cmd_serve)

    pb = sub.add_parser(
        "bench", help='speed against peer libraries (pip install ".[bench]")', add_help=False
    )
    pb.add_argument("bench_args", nargs=argparse.REMAINDER)
    pb.set_defaults(func=_cmd_bench)

    pi = sub.add_parser("import", help="turn a multi-part CAD mesh into a scene")
    pi.add_argument("mesh", help="mesh file (STL, OBJ, GLB/glTF, PLY, ...): one obstacle per part")
    pi.add_argument(
        "--rail",
        type=float,
        metavar="Y",
        help="y of the working plane (default: the parts' middle)",
    )
    pi.add_argument(
        "--scale",
        type=float,
        metavar="S",
        help="metres per file unit (default: 0.001 when the parts, read as metres, would be "
        "wider than twice the arm's reach, else 1)",
    )
    pi.add_argument(
        "--at",
        type=float,
        nargs=3,
        metavar=("X", "Y", "Z"),
        help="put the file's origin here in the robot's base frame, in the file's units",
    )
    pi.add_argument(
        "--rpy",
        type=float,
        nargs=3,
        metavar=("R", "P", "Y"),
        help="turn the parts about the file's origin first: roll, pitch, yaw in degrees",
    )
    pi.add_argument(
        "--place",
        choices=("auto", "file", "front"),
        default="auto",
        help="front: put the parts in front of the arm, inside its reach; file: where the "
        "file has them; auto (default): file when that is where the arm works, else front",
    )
    pi.add_argument(
        "--out", metavar="SCENE", help="scene file to write (default: MESH's name .yaml)"
    )
    pi.set_defaults(func=_cmd_import)

    ps = sub.add_parser("scenes", help="list the built-in scenes")
    ps.set_defaults(func=_cmd_scenes)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    ap = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0].startswith("-") and argv[0] not in ("-h", "--help")):
        # bare `narrowspace` (or with serve's options: `narrowspace --port 8321`) is serve
        argv = ["serve", *argv]
    if argv[0] == "bench":  # its own flags, parsed by app.tools.bench
        argv = ["bench", "--", *argv[1:]]
    args = ap.parse_args(argv)
    try:
        return int(args.func(args))
    except NarrowspaceError as e:
        print(f"narrowspace: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
