"""The job: both arms planned in order, every segment certified, and every segment of
every shipped job replayed clear from the exported file alone (yourdfpy FK + coal, both
arms and both carriages, the held or lying part), the gun allowed near a seam's two
parts while it welds and nowhere else."""

from __future__ import annotations

import dataclasses
import math

import coal
import numpy as np
import pytest
import yourdfpy
from test_trajectory import _obstacle_solids, robot_of_export

from app.cli import main
from app.errors import NarrowspaceError, SceneError
from app.motion.collision import densify
from app.motion.kinematics import arm_of, load_robot
from app.planning.export import load_trajectory, resolve_robot_file
from app.planning.job import plan_job
from app.planning.job_steps import is_job
from app.planning.planner import Planner
from app.scene import builtin_scenes, load_scene
from app.scene.payload import RELEASE_TOL_M

JOBS = sorted(n for n, p in builtin_scenes().items() if is_job(load_scene(p)))
TF = lambda T: coal.Transform3s(T[:3, :3], T[:3, 3])  # noqa: E731


def _request() -> coal.DistanceRequest:
    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    req.gjk_tolerance = 1e-12
    return req


def _moving_links(u: yourdfpy.URDF, joints: list[str]) -> set[str]:
    """Every link below one of ``joints`` in the URDF tree."""
    children: dict[str, list[str]] = {}
    for j in u.joint_map.values():
        children.setdefault(j.parent, []).append(j.child)
    out: set[str] = set()
    todo = [u.joint_map[j].child for j in joints]
    while todo:
        link = todo.pop()
        if link not in out:
            out.add(link)
            todo += children.get(link, [])
    return out


def replay_job(doc: dict, obstacles: list) -> dict[str, tuple[float, str]]:
    """Per segment kind, the (minimum 3-D signed distance, its pair) over every segment
    of a job file, from the file alone: the URDF and SRDF it names, each segment's own
    joints and other joints, its points densified (<= 5 mm of any point's travel,
    <= 1 degree of a joint, linear in joints), yourdfpy's FK, coal on the URDF's
    primitives (both arms, both carriages), the part held on the carry arm's tool link or
    lying where the segment says. The gun's distance to a weld's ``between`` parts is
    reported apart (key ``near``); the cup's to the part it may touch counts only when
    it overlaps."""
    u, disabled, prims = robot_of_export(doc)
    pay = doc.get("payload")
    part = T_tool_part = None
    if pay is not None:
        T_tool_part = np.eye(4)
        T_tool_part[:3, 3] = np.array(pay["offset"]) + [0.0, 0.0, pay["box"][2] / 2]
        part = coal.Box(*pay["box"])
    model = load_robot(str(resolve_robot_file(doc["urdf"]))).model
    req = _request()
    best: dict[str, tuple[float, str]] = {}

    def keep(kind: str, d: float, what: str) -> None:
        if d < best.get(kind, (math.inf, ""))[0]:
            best[kind] = (d, what)

    for seg in doc["segments"]:
        solids = list(obstacles)
        lies = seg["part_lies"]
        if lies is not None:
            lo, hi = (np.array(v) for v in lies["box_world"])
            T = np.eye(4)
            T[:3, 3] = (lo + hi) / 2
            solids.append((lies["name"], coal.Box(*(hi - lo)), T))
        near = set(seg["seam"]["between"]) if "seam" in seg else set()
        gun = seg["tool_link"]
        moving = _moving_links(u, seg["joint_names"])
        far = float(np.linalg.norm(pay["box"])) + 0.2 if seg["payload_held"] else 0.0
        arm = arm_of(model, seg["arm"])
        q = np.array([pt["positions"] for pt in seg["points"]])
        for s, qd in enumerate(densify(arm, q, far)[0]):
            cfg = dict(seg["other_joints"]) | dict(zip(seg["joint_names"], qd, strict=True))
            u.update_cfg(np.array([cfg[n] for n in u.actuated_joint_names]))
            placed = [(ln, sh, u.get_transform(ln) @ T0) for ln, T0, sh in prims]
            if seg["payload_held"]:
                placed.append((pay["name"], part, u.get_transform(pay["link"]) @ T_tool_part))
                moving = moving | {pay["name"]}
            for i, (la, sa, ta) in enumerate(placed):
                for lb, sb, tb in placed[i + 1 :]:
                    if la == lb or frozenset((la, lb)) in disabled:
                        continue
                    if s and la not in moving and lb not in moving:
                        continue  # neither moves in this segment: checked at its first sample
                    if pay is not None and pay["name"] in (la, lb) and pay["link"] in (la, lb):
                        continue  # the part hangs from the cup
                    d = coal.distance(sa, TF(ta), sb, TF(tb), req, coal.DistanceResult())
                    keep(seg["kind"], d, f"{la} vs {lb}")
                if s and la not in moving:
                    continue
                for on, ob, oT in solids:
                    d = coal.distance(sa, TF(ta), ob, TF(oT), req, coal.DistanceResult())
                    cup = (pay or {}).get("link")
                    if (
                        lies is not None
                        and on == lies["name"]
                        and la == cup
                        and lies["cup_may_touch"]
                    ):
                        assert d >= -RELEASE_TOL_M - 1e-9, (la, on, d)
                        continue
                    if la == gun and on in near:
                        keep("near", d, f"{la} vs '{on}'")
                        continue
                    keep(seg["kind"], d, f"{la} vs '{on}'")
    return best


@pytest.fixture(scope="module")
def weld_job_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("job") / "weld_job.json"
    assert main(["plan", "weld_job", "--json", str(out)]) == 0
    return out


def test_there_is_a_shipped_job():
    assert "weld_job" in JOBS


@pytest.mark.parametrize("name", JOBS)
def test_every_segment_of_every_shipped_job_replays_clear_from_the_file_alone(name, tmp_path):
    """Every motion of the job, replayed by an outside checker from the file alone,
    keeps the scene's margin from everything, both arms and both carriages included;
    while welding, the gun comes no closer than touching to the seam's two parts."""
    out = tmp_path / "job.json"
    assert main(["plan", name, "--json", str(out)]) == 0
    doc = load_trajectory(out)
    scene = load_scene(builtin_scenes()[name])
    best = replay_job(doc, _obstacle_solids(scene))
    margin = scene.search.arm_margin_m
    for kind, (d, pair) in best.items():
        if kind == "near":
            assert d > 0.0, (pair, d)
        else:
            assert d >= margin - 1e-9, (kind, pair, d)
    # the file's certificates say the same: every segment certified with the margin
    assert all(s["certificate"]["ok"] for s in doc["segments"])
    assert min(s["certificate"]["min_clearance_m"] for s in doc["segments"]) >= margin - 1e-9


def test_the_weld_job_s_segments_join_and_name_their_arm_and_seam(weld_job_file, capsys):
    """Each segment starts where the arm's last one ended; the arm that does not move
    holds its joints as they were; the weld segments carry their seam as the scene gave
    it; the top level is one JointTrajectory of all eight joints."""
    doc = load_trajectory(weld_job_file)
    scene = load_scene(builtin_scenes()["weld_job"])
    segs = doc["segments"]
    assert {s["arm"] for s in segs} == {"carry_arm", "weld_arm"}
    last: dict[str, list[float]] = {}
    held: dict[str, float] = {}
    for s in segs:
        first = dict(zip(s["joint_names"], s["points"][0]["positions"], strict=True))
        for n, v in first.items():
            if n in held:
                assert v == pytest.approx(held[n], abs=1e-9), (s["kind"], n)
        for n, v in s["other_joints"].items():
            if n in held:
                assert v == pytest.approx(held[n], abs=1e-9), (s["kind"], n)
        held.update(dict(zip(s["joint_names"], s["points"][-1]["positions"], strict=True)))
        held.update({n: v for n, v in s["other_joints"].items() if n not in held})
        last[s["arm"]] = s["points"][-1]["positions"]
    welds = [s for s in segs if s["kind"] == "weld"]
    assert [w["seam"]["name"] for w in welds] == [m.name for m in scene.weld.seams]
    for w, m in zip(welds, scene.weld.seams, strict=True):
        assert w["seam"]["from"] == list(m.from_xyz_m) and w["seam"]["to"] == list(m.to_xyz_m)
        assert w["seam"]["between"] == list(m.between)
        assert w["seam"]["torch_angle_deg"] == m.torch_angle_deg
        assert w["tool_angle_deg"] == pytest.approx(m.torch_angle_deg)
    assert len(doc["joint_names"]) == 8
    total = sum(s["duration_s"] for s in segs)
    t_end = doc["points"][-1]["time_from_start"]
    assert t_end["sec"] + t_end["nanosec"] * 1e-9 == pytest.approx(total, abs=1e-6)
    # both arms end at their park states
    for g in ("carry_arm", "weld_arm"):
        park = load_robot().model.group_state(g, "park")
        arm = arm_of(load_robot().model, g)
        np.testing.assert_allclose(last[g], [park[n] for n in arm.joint_names], atol=1e-9)


def test_the_cli_prints_a_line_per_segment_with_its_arm_and_time(capsys):
    assert main(["plan", "weld_job"]) == 0
    out = capsys.readouterr().out
    lines = [ln for ln in out.splitlines() if " s  step " in ln]
    task = plan_job(Planner(), load_scene(builtin_scenes()["weld_job"]))
    assert len(lines) == len(task.segments)
    for ln, seg in zip(lines, task.segments, strict=True):
        assert seg.group.removesuffix("_arm") in ln.split()
        assert f"{seg.duration_s:5.2f} s" in ln


def test_a_torch_angle_change_never_reuses_a_stale_cache():
    """One planner, the job at -30, -20 then -30 degrees again, gives at each angle what
    a fresh planner gives (every segment's joints, its certificate)."""
    base = load_scene(builtin_scenes()["weld_job"])
    shared = Planner()
    got = []
    for angle in (-30.0, -20.0, -30.0):
        sc = dataclasses.replace(base, weld=base.weld.with_torch_angle_deg(angle))
        try:
            a = plan_job(shared, sc)
        except NarrowspaceError as e:  # the same refusal from a fresh planner
            with pytest.raises(type(e), match="^" + __import__("re").escape(str(e)) + "$"):
                plan_job(Planner(), sc)
            got.append(None)
            continue
        b = plan_job(Planner(), sc)
        assert len(a.segments) == len(b.segments)
        for x, y in zip(a.segments, b.segments, strict=True):
            assert x.kind == y.kind and x.group == y.group
            np.testing.assert_array_equal(x.positions, y.positions)
            assert x.certificate.min_clearance_m == y.certificate.min_clearance_m
        got.append(a)
    assert got[0] is not None and got[2] is not None
    weld = [s for s in got[0].segments if s.group == "weld_arm" and s.kind == "move"]
    assert weld and all(s.certificate.ok for s in weld)  # weld-arm in-plane moves certified


def test_a_job_step_naming_what_the_robot_lacks_is_refused_naming_the_step():
    base = load_scene(builtin_scenes()["weld_job"])
    step = dataclasses.replace(base.task[1], goal_state="nowhere")
    sc = dataclasses.replace(base, task=(base.task[0], step, *base.task[2:]))
    with pytest.raises(SceneError, match=r"^task\[1\]\.goal: .*nowhere"):
        plan_job(Planner(), sc)
    step = dataclasses.replace(base.task[2], arm="paint")
    sc = dataclasses.replace(base, task=(*base.task[:2], step, *base.task[3:]))
    with pytest.raises(NarrowspaceError, match=r"task\[2\].*paint.*valid: carry, weld"):
        plan_job(Planner(), sc)
