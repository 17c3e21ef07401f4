"""The safety claim, as a property: on random boxes, planes, starts and goals, every
exported trajectory keeps every pair outside the SRDF apart by the margin in 3-D
(replayed from the file alone), no drawn mesh of the robot enters an obstacle, and no
sample exceeds a joint limit."""

from __future__ import annotations

import numpy as np
import pytest
import yourdfpy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_trajectory import _obstacle_solids, replay_distances

from app.errors import NoPathError, SceneError
from app.planning.export import load_trajectory, plan_document, resolve_robot_file, write_json
from app.planning.planner import Planner
from app.scene import TrajectorySpec, builtin_scenes, parse_scene, read_scene_document

_PLANNER = Planner()


def _feasible_cells(doc: dict) -> np.ndarray:
    """(k, 2) free cells of a scene the whole arm reaches clear of everything."""
    scene = parse_scene(doc)
    geom = _PLANNER.geometry(scene)
    fm = _PLANNER.feasibility(scene)
    return np.argwhere(fm.feasible & ~geom.occupied)


@st.composite
def scenes(draw):
    """Two families. A product box with its walls moved and resized within a few
    centimetres, on a short or a tall working plane, at another rail position. Or open
    space behind the robot, where the elbow-down branch is the only way to some cells.
    Start and goal are drawn from the cells the whole arm reaches."""
    doc = read_scene_document(builtin_scenes()["product_box"])
    if draw(st.booleans()):
        dx = draw(st.floats(-0.03, 0.03))
        obs = doc["obstacles"]
        for o in obs[:3]:
            o["rect"][0] += dx
            o["rect"][2] += dx
        obs[3]["rect"][1] += draw(st.floats(-0.04, 0.04))  # the gap under the ceiling
        if draw(st.booleans()):  # a tall plane
            doc["plane"]["size"] = [1.00, 1.25]
            obs[3]["rect"][3] = 1.35
        doc["plane"]["rail"] = draw(st.floats(-0.1, 0.1))
        doc["grid"] = [draw(st.sampled_from([16, 20, 24, 30]))] * 2
    else:
        doc["obstacles"] = [
            {"name": "floor", "rect": [-1.0, -0.45, 0.25, -0.4], "depth": [-0.3, 0.3]}
        ]
        doc["plane"] = {"origin": [-1.0, -0.45], "size": [1.25, 1.55], "rail": 0.0}
        doc["grid"] = [25, 31]
    doc["cost"]["method"] = draw(st.sampled_from(["paper", "uniform", "empirical"]))
    doc["search"]["connectivity"] = draw(st.sampled_from([4, 8]))
    doc["start"], doc["goal"] = [0.0, 0.0], [0.0, 0.0]
    doc["start"] = doc["goal"] = [doc["plane"]["origin"][0], doc["plane"]["origin"][1]]
    cells = _feasible_cells(doc)
    if len(cells) < 2:
        return doc
    g = parse_scene(doc).grid
    s_, t_ = (cells[draw(st.integers(0, len(cells) - 1))] for _ in range(2))
    doc["start"], doc["goal"] = (list(map(float, g.centres_of(np.array([c]))[0])) for c in (s_, t_))
    return doc


def _visual_vertices(u: yourdfpy.URDF) -> list[tuple[str, np.ndarray]]:
    """(link, (n, 3) world vertices) of every visual mesh at the URDF's configuration."""
    out = []
    for name, link in u.link_map.items():
        for vis in link.visuals:
            if vis.geometry.mesh is None:
                continue
            mesh = u.scene.geometry.get(vis.geometry.mesh.filename)
            if mesh is None:
                continue
            T = u.get_transform(name) @ (vis.origin if vis.origin is not None else np.eye(4))
            out.append((name, mesh.vertices @ T[:3, :3].T + T[:3, 3]))
    return out


@pytest.fixture(scope="module")
def visual_urdf():
    return _PLANNER.robot.model.visual_urdf()


@settings(
    max_examples=20,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(doc=scenes())
def test_every_exported_motion_is_clear_in_3d_and_inside_the_limits(doc, tmp_path, visual_urdf):
    try:
        scene = parse_scene(doc)
        p = _PLANNER.plan(scene)
    except (SceneError, NoPathError):
        return  # refused: nothing is exported, which is the safe answer
    assert p.trajectory is not None and p.certificate is not None and p.certificate.ok
    out = tmp_path / "t.json"
    write_json(out, plan_document(p, _PLANNER.robot))
    f = load_trajectory(out)
    margin = scene.search.arm_margin_m
    # every pair outside the SRDF, and every obstacle, from the file alone
    d, pair = replay_distances(f, _obstacle_solids(scene))
    assert d >= margin - 1e-9, (pair, d)
    # every sample inside the URDF's limits
    q = np.array([pt["positions"] for pt in f["points"]])
    v = np.array([pt["velocities"] for pt in f["points"]])
    a = np.array([pt["accelerations"] for pt in f["points"]])
    arm = _PLANNER.robot
    assert np.all(q >= arm.lower) and np.all(q <= arm.upper)
    assert np.all(np.abs(v) <= arm.velocity)
    assert np.all(np.abs(a) <= TrajectorySpec.max_acceleration)
    # no drawn mesh vertex inside an obstacle (a sample of the motion)
    u = yourdfpy.URDF.load(str(resolve_robot_file(f["urdf"])))
    boxes_ = [
        (np.array([o.shape.rect_m[0], o.shape.depth_m[0], o.shape.rect_m[1]]),
         np.array([o.shape.rect_m[2], o.shape.depth_m[1], o.shape.rect_m[3]]))
        for o in scene.obstacles
    ]  # fmt: skip
    for qi in q[:: max(1, len(q) // 12)]:
        cfg = dict(f["other_joints"]) | dict(zip(f["joint_names"], qi, strict=True))
        u.update_cfg(np.array([cfg[n] for n in u.actuated_joint_names]))
        for link, verts in _visual_vertices(u):
            for lo, hi in boxes_:
                inside = np.all((verts > lo) & (verts < hi), axis=1)
                assert not inside.any(), (link, verts[inside][:1])
