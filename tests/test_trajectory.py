"""Cell path -> timed trajectory; export round trips; every shipped scene's export
replayed from the file alone (URDF + SRDF + other joints) through yourdfpy and coal."""

from __future__ import annotations

import json
import math
import os
import xml.etree.ElementTree as ET
from collections import deque

import coal
import numpy as np
import pytest
import yourdfpy
from test_collision import load_scene, rect_model, scene_grid

from app.errors import ExportError, IkError
from app.motion.collision import feasibility_map
from app.motion.kinematics import BRANCHES
from app.motion.trajectory import build_trajectory
from app.planning.export import (
    FORMAT,
    load_trajectory,
    plan_document,
    resolve_robot_file,
    write_csv,
    write_json,
)
from app.scene import TrajectorySpec


def bfs_path(free, s, g):
    """Shortest 4-connected cell path (list of (i, j)) through ``free``."""
    prev = {s: None}
    dq = deque([s])
    while dq:
        c = dq.popleft()
        if c == g:
            break
        i, j = c
        for n in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            inside = 0 <= n[0] < free.shape[0] and 0 <= n[1] < free.shape[1]
            if inside and free[n] and n not in prev:
                prev[n] = c
                dq.append(n)
    out = [g]
    while prev[out[-1]] is not None:
        out.append(prev[out[-1]])
    return out[::-1]


@pytest.fixture(scope="module")
def model(arm):
    return rect_model(arm, [o["rect"] for o in load_scene()["obstacles"]])


@pytest.fixture(scope="module", params=["bfs", "astar"])
def scene_path(arm, model, request):
    """The default scene's start-goal path as cup positions (k, 2): a shortest BFS path
    over the feasibility map (hugs the walls) and the planner's weighted A* path."""
    if request.param == "astar":
        from app.planning.planner import plan
        from app.scene import load_scene as load

        return np.asarray(plan(load()).path_xz_m)
    doc = load_scene()
    centres, occ, s, g = scene_grid(doc)
    fm = feasibility_map(model, centres, 0.005)
    b = next(b for b in range(2) if fm.feasible_branch[b][s] and fm.feasible_branch[b][g])
    cells = bfs_path(fm.feasible_branch[b] & ~occ, s, g)
    return np.array([centres[c] for c in cells])


@pytest.fixture(scope="module")
def traj(model, scene_path):
    return build_trajectory(model, scene_path)


def test_trajectory_follows_the_path_level_and_inside_the_limits(arm, traj, scene_path):
    """Through yourdfpy's own FK: the cup is level and faces down, stays on the cup
    polyline, starts and ends where the path does; the joints stay inside the limits."""
    u = yourdfpy.URDF.load(arm.urdf_path, load_meshes=False)
    poly = traj.waypoints_xz_m
    assert np.all(traj.positions >= arm.lower) and np.all(traj.positions <= arm.upper)
    for q in traj.positions[:: max(1, len(traj.positions) // 150)]:
        u.update_cfg(arm.full_cfg(q))
        T = u.get_transform("carry_cup")
        np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-9)
        assert abs(T[1, 3]) < 1e-12
        d = min(_point_seg(T[[0, 2], 3], a, b) for a, b in zip(poly[:-1], poly[1:], strict=True))
        assert d < 1e-3, d
    assert traj.min_clearance_m > 0
    np.testing.assert_allclose(traj.cup_xyz_m[0, [0, 2]], scene_path[0], atol=1e-9)
    np.testing.assert_allclose(traj.cup_xyz_m[-1, [0, 2]], scene_path[-1], atol=1e-9)


def _point_seg(p, a, b):
    d = b - a
    t = np.clip((p - a) @ d / max(d @ d, 1e-300), 0, 1)
    return float(np.linalg.norm(p - a - t * d))


def test_samples_every_20_ms_at_rest_and_every_one_within_the_limits(arm, traj):
    """Samples every 20 ms, the last step shorter; at rest at both ends; every sample's
    velocity and acceleration within the limits exactly (no tolerance)."""
    t = traj.times_s
    steps = np.diff(t)
    np.testing.assert_allclose(steps[:-1], 0.02, rtol=0, atol=1e-12)
    assert 0 < steps[-1] <= 0.02 + 1e-12
    assert traj.duration_s == t[-1]
    assert np.all(traj.velocities[0] == 0) and np.all(traj.velocities[-1] == 0)
    assert np.all(np.abs(traj.velocities) <= arm.velocity)
    assert np.all(np.abs(traj.accelerations) <= TrajectorySpec.max_acceleration)
    # Finite differences agree with the reported derivatives (they describe one motion).
    fd_v = np.diff(traj.positions, axis=0) / steps[:, None]
    mid_v = 0.5 * (traj.velocities[1:] + traj.velocities[:-1])
    assert np.abs(fd_v - mid_v).max() < 0.05 * arm.velocity.max()
    assert traj.branch in BRANCHES


def test_the_ends_are_at_rest_with_the_time_optimal_acceleration_as_documented(arm, traj):
    """v = 0 at both ends but not a = 0: the time-optimal profile accelerates at up to
    the limit from the first instant, and the export says so rather than writing a
    zero that the motion does not have (the step a controller sees is at most the
    acceleration limit; the export format's documentation says how to soften it)."""
    a0, a1 = np.abs(traj.accelerations[0]), np.abs(traj.accelerations[-1])
    limit = TrajectorySpec.max_acceleration
    assert a0.max() > 0.1 * limit and a1.max() > 0.1 * limit
    assert a0.max() <= limit and a1.max() <= limit
    # the first step moves as the first sample's acceleration says (x = a t^2 / 2)
    dt = traj.times_s[1]
    moved = traj.positions[1] - traj.positions[0]
    np.testing.assert_allclose(moved, 0.5 * traj.accelerations[0] * dt**2, atol=2e-5)


def test_smoothing_keeps_clearance_and_shortens(model, scene_path):
    raw = build_trajectory(model, scene_path, smoothing=False)
    sm = build_trajectory(model, scene_path, smoothing=True)
    assert not raw.smoothed
    assert sm.min_clearance_m >= raw.min_clearance_m - 1e-12
    if sm.smoothed:
        assert len(sm.waypoints_xz_m) < len(scene_path)
        assert sm.duration_s <= raw.duration_s + 1e-9


def _greedy_reference(model, p, branch, thr):
    """String pulling written plainly: from each kept vertex the farthest later vertex
    whose whole segment keeps ``thr`` (every candidate checked from its first sample)."""
    from app.motion.collision import segment_clearance

    keep, i = [0], 0
    while i < len(p) - 1:
        j_ok = i + 1
        for j in range(len(p) - 1, i + 1, -1):
            if segment_clearance(model, p[i], p[j], branch, thr) >= thr:
                j_ok = j
                break
        keep.append(j_ok)
        i = j_ok
    return keep


@pytest.mark.parametrize("extra_m", [-np.inf, -0.01, 0.0, 0.004, 0.012, 0.03])
def test_shortcuts_are_the_plain_greedy_ones_at_any_threshold(model, scene_path, extra_m):
    """The shortcut kernel (which decides each vertex's own sample once for all its
    candidates) keeps exactly the vertices of the plain greedy loop, thresholds above and
    below the path's own clearance included (a vertex then fails its own sample)."""
    from app.motion.trajectory import _dedupe, _shortcut_indices, choose_branch

    p = _dedupe(np.asarray(scene_path, dtype=float))
    branch, c_raw = choose_branch(model, p)
    thr = -np.inf if extra_m == -np.inf else c_raw + extra_m
    got = _shortcut_indices(model, p, branch, thr).tolist()
    assert got == _greedy_reference(model, p, branch, thr)


def test_single_cell_path_is_at_rest(arm):
    free = rect_model(arm, [])
    traj = build_trajectory(free, np.array([[0.6, 0.5]]))
    assert traj.duration_s == 0 and traj.positions.shape == (1, 4)
    assert np.all(traj.velocities == 0) and np.all(traj.accelerations == 0)
    two_same = build_trajectory(free, np.array([[0.6, 0.5], [0.6, 0.5]]))
    assert two_same.duration_s == 0


def test_unreachable_path_raises(arm):
    with pytest.raises(IkError, match="out of reach"):
        build_trajectory(rect_model(arm, []), np.array([[0.6, 0.5], [4.0, 0.5]]))


# --------------------------------------------------------------------------- export


@pytest.fixture(scope="module")
def planned():
    from app.planning.planner import Planner
    from app.scene import load_scene as load

    planner = Planner()
    p = planner.plan(load())
    assert p.certificate is not None and p.certificate.ok
    return planner, p


def _doc(planned):
    planner, p = planned
    return plan_document(p, planner.robot)


def test_json_round_trip(planned, tmp_path):
    doc = _doc(planned)
    t = planned[1].trajectory
    assert doc["format"] == FORMAT == "narrowspace.trajectory/2"
    assert doc["joint_names"] == ["carry_rail", "carry_shoulder", "carry_elbow", "carry_wrist"]
    assert set(doc["points"][0]) == {"positions", "velocities", "accelerations", "time_from_start"}
    assert doc["urdf"] == "robot/narrowspace_robot.urdf"
    assert doc["srdf"] == "robot/narrowspace_robot.srdf"
    assert set(doc["other_joints"]) == {"weld_rail", "weld_shoulder", "weld_elbow", "weld_wrist"}
    assert doc["certificate"]["ok"] is True and doc["certificate"]["max_cup_step_m"] == 0.005
    closest = doc["certificate"]["closest"]
    names = {o.name for o in planned[1].scene.obstacles}
    assert closest["link"].startswith("carry_")
    assert (closest["other"] in names) == (closest["other_kind"] == "obstacle")
    p = tmp_path / "t.json"
    write_json(p, doc)
    back = load_trajectory(p)
    assert back == json.loads(json.dumps(doc))
    times = [
        pt["time_from_start"]["sec"] + 1e-9 * pt["time_from_start"]["nanosec"]
        for pt in back["points"]
    ]
    np.testing.assert_allclose(times, t.times_s, atol=1e-9)
    np.testing.assert_allclose(back["end_effector_path"], t.cup_xyz_m)


def test_an_uncertified_plan_is_not_exported(planned):
    import dataclasses

    planner, p = planned
    with pytest.raises(ExportError, match="not been checked in 3-D"):
        plan_document(dataclasses.replace(p, certificate=None), planner.robot)


def test_load_rejects_bad_fields(planned, tmp_path):
    doc = _doc(planned)
    cases = {
        "format": lambda d: d.update(format="narrowspace.trajectory/1"),
        "points[1].velocities": lambda d: d["points"][1].update(velocities=[0.0]),
        "points[0].time_from_start.nanosec": lambda d: d["points"][0]["time_from_start"].update(
            nanosec=-1
        ),
        "end_effector_path": lambda d: d["end_effector_path"].pop(),
        "plan": lambda d: d.update(plan=3),
        "other_joints.weld_rail": lambda d: d["other_joints"].update(weld_rail="x"),
        "certificate": lambda d: d["certificate"].update(ok=False),
    }
    for field, mutate in cases.items():
        d = json.loads(json.dumps(doc))
        mutate(d)
        p = tmp_path / "bad.json"
        p.write_text(json.dumps(d))
        with pytest.raises(ExportError, match=field.replace("[", r"\[").replace("]", r"\]")):
            load_trajectory(p)
    (tmp_path / "junk.json").write_text("{not json")
    with pytest.raises(ExportError, match="not valid JSON"):
        load_trajectory(tmp_path / "junk.json")


def test_csv_has_one_row_per_sample(planned, tmp_path):
    t = planned[1].trajectory
    p = tmp_path / "t.csv"
    write_csv(p, t)
    rows = p.read_text().strip().splitlines()
    assert len(rows) == len(t.times_s) + 1
    assert rows[0].startswith("time_s,carry_rail_pos")
    np.testing.assert_allclose(np.loadtxt(p, delimiter=",", skiprows=1)[:, 0], t.times_s)


def test_atomic_write_leaves_no_partial_file(planned, tmp_path, monkeypatch):
    """A failure in the middle of writing keeps the old file and leaves no temp file."""
    p = tmp_path / "t.json"
    p.write_text("old")

    def boom(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(ExportError, match="No space left"):
        write_json(p, _doc(planned))
    with pytest.raises(ExportError):
        write_csv(tmp_path / "t.csv", planned[1].trajectory)
    monkeypatch.undo()
    assert p.read_text() == "old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["t.json"]


def test_unwritable_path_raises_export_error(planned, tmp_path):
    with pytest.raises(ExportError):
        write_json(tmp_path / "missing_dir" / "t.json", _doc(planned))
    with pytest.raises(ExportError):
        write_csv(tmp_path / "missing_dir" / "t.csv", planned[1].trajectory)


# ------------------------------------------------- replay from the file alone (coal)


def _shipped_arm_scenes() -> list[str]:
    """The shipped scenes the arm plans, but the jobs (their motions are replayed with
    the part and both arms by tests/test_job.py)."""
    from app.planning.job_steps import is_job
    from app.scene import builtin_scenes
    from app.scene import load_scene as load

    return sorted(
        n
        for n, p in builtin_scenes().items()
        if load(p).search.arm_constraints and not is_job(load(p))
    )


def robot_of_export(doc: dict) -> tuple[yourdfpy.URDF, set[frozenset], list[tuple]]:
    """The robot an exported file names, read from the file alone: yourdfpy's URDF (no
    meshes), the SRDF's disabled link pairs, and every collision primitive as (link,
    origin 4x4, coal shape)."""
    u = yourdfpy.URDF.load(str(resolve_robot_file(doc["urdf"])), load_meshes=False)
    disabled: set[frozenset] = set()
    if doc.get("srdf"):
        for el in ET.parse(resolve_robot_file(doc["srdf"])).getroot().iter("disable_collisions"):
            disabled.add(frozenset((el.get("link1"), el.get("link2"))))
    prims = [
        (name, col.origin if col.origin is not None else np.eye(4), _coal_shape(col.geometry))
        for name, link in u.link_map.items()
        for col in link.collisions
    ]
    return u, disabled, prims


def _coal_shape(g):
    if g.sphere is not None:
        return coal.Sphere(g.sphere.radius)
    if g.cylinder is not None:
        return coal.Cylinder(g.cylinder.radius, g.cylinder.length)
    return coal.Box(*g.box.size)


def replay_distances(
    doc: dict, obstacles: list[tuple[str, object, np.ndarray]]
) -> tuple[float, str]:
    """(minimum 3-D signed distance, its pair) of an exported motion, from the file alone:
    the URDF and SRDF it names, its other joints, its points (linear in joint space
    between them, sampled by docs/safety.md's rule: <= 5 mm of cup travel, <= 1 degree of a
    joint), yourdfpy's FK, coal on the URDF primitives; obstacles as (name, coal
    shape, world pose 4x4)."""
    from app.motion.collision import densify
    from app.motion.kinematics import load_robot

    urdf_path = resolve_robot_file(doc["urdf"])
    u, disabled, prims = robot_of_export(doc)
    names = u.actuated_joint_names
    q = np.array([pt["positions"] for pt in doc["points"]])
    dense, _ = densify(load_robot(str(urdf_path)), q)
    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    req.gjk_tolerance = 1e-12
    best = (math.inf, "")
    for qd in dense:
        cfg = dict(doc["other_joints"]) | dict(zip(doc["joint_names"], qd, strict=True))
        u.update_cfg(np.array([cfg[n] for n in names]))
        placed = []
        for link, T0, shape in prims:
            T = u.get_transform(link) @ T0
            placed.append((link, shape, coal.Transform3s(T[:3, :3], T[:3, 3])))
        for i, (la, sa, ta) in enumerate(placed):
            for lb, sb, tb in placed[i + 1 :]:
                if la == lb or frozenset((la, lb)) in disabled:
                    continue
                d = coal.distance(sa, ta, sb, tb, req, coal.DistanceResult())
                if d < best[0]:
                    best = (d, f"{la} vs {lb}")
            for on, ob, oT in obstacles:
                to = coal.Transform3s(oT[:3, :3], oT[:3, 3])
                d = coal.distance(sa, ta, ob, to, req, coal.DistanceResult())
                if d < best[0]:
                    best = (d, f"{la} vs '{on}'")
    return best


def _obstacle_solids(scene) -> list[tuple[str, object, np.ndarray]]:
    """The scene's obstacles as coal solids: boxes for rectangles (depth or unbounded),
    the convex hull of each mesh part (the shipped CAD parts are convex)."""
    from app.scene.shapes import MeshShape

    out = []
    for o in scene.obstacles:
        T = np.eye(4)
        if isinstance(o.shape, MeshShape):
            pts = coal.StdVec_Vec3s()
            for v in o.shape.vertices_m:
                pts.append(np.asarray(v, dtype=float))
            out.append((o.name, coal.ConvexBase.convexHull(pts, False, ""), T))
            continue
        r, dpt = o.shape.rect_m, o.shape.depth_m or (-1e3, 1e3)
        lo, hi = np.array([r[0], dpt[0], r[1]]), np.array([r[2], dpt[1], r[3]])
        T[:3, 3] = (lo + hi) / 2
        out.append((o.name, coal.Box(*(hi - lo)), T))
    return out


@pytest.mark.parametrize("name", _shipped_arm_scenes())
def test_every_shipped_scene_s_export_replays_clear_from_the_file_alone(name, tmp_path):
    """Plan a shipped scene, export it, read the file back and replay it as an outside
    user would (the URDF and SRDF it names, its other joints, yourdfpy's FK, coal): every
    pair the SRDF does not disable, and every obstacle, keeps the scene's margin; the
    joints stay inside the URDF limits and the cup stays level on the exported path."""
    from app.planning.planner import Planner
    from app.scene import builtin_scenes
    from app.scene import load_scene as load

    scene = load(builtin_scenes()[name])
    planner = Planner()
    out = tmp_path / "t.json"
    write_json(out, plan_document(planner.plan(scene), planner.robot))
    doc = load_trajectory(out)
    u = yourdfpy.URDF.load(str(resolve_robot_file(doc["urdf"])), load_meshes=False)
    q = np.array([pt["positions"] for pt in doc["points"]])
    lim = [u.joint_map[n].limit for n in doc["joint_names"]]
    assert np.all(q >= [lm.lower for lm in lim]) and np.all(q <= [lm.upper for lm in lim])
    for qi, cup in zip(
        q[:: max(1, len(q) // 40)], doc["end_effector_path"][:: max(1, len(q) // 40)], strict=True
    ):
        cfg = dict(doc["other_joints"]) | dict(zip(doc["joint_names"], qi, strict=True))
        u.update_cfg(np.array([cfg[n] for n in u.actuated_joint_names]))
        T = u.get_transform("carry_cup")
        np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-9)
        np.testing.assert_allclose(T[:3, 3], cup, atol=1e-9)
    d, pair = replay_distances(doc, _obstacle_solids(scene))
    assert d >= scene.search.arm_margin_m - 1e-9, (name, pair, d)
    assert doc["certificate"]["min_clearance_m"] == pytest.approx(d, abs=1e-6), pair


@pytest.mark.parametrize("name", ["ceiling", "it's", 'say "hi"', "carry_cup"])
def test_certificate_closest_pair_names_an_obstacle_as_written(name):
    """Obstacle owners are quoted in the certificate (a link and an obstacle may share a
    name); the export unquotes them and says which kind the other part is."""
    from app.planning.export import _closest_of

    assert _closest_of(("carry_cup", repr(name))) == {
        "link": "carry_cup", "other": name, "other_kind": "obstacle"
    }  # fmt: skip
    assert _closest_of(("carry_cup", "carry_upper_arm"))["other_kind"] == "link"
