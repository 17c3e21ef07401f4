"""plan --bag: the rosbag2 read back with rosbags holds every point of the JSON export,
one JointTrajectory per segment, and the URDF; a bag that cannot be made leaves nothing."""

from __future__ import annotations

import json

import numpy as np
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from app.cli import main
from app.planning.bag import DESCRIPTION_TOPIC, TRAJECTORY_TOPIC
from app.planning.export import resolve_robot_file


def _read(path):
    ts = get_typestore(Stores.ROS2_HUMBLE)
    out: dict[str, list] = {}
    with Reader(path) as r:
        for conn, _t, raw in r.messages():
            out.setdefault(conn.topic, []).append(ts.deserialize_cdr(raw, conn.msgtype))
    return out


def _same_points(msg, doc, seg):
    assert list(msg.joint_names) == doc["joint_names"]
    assert len(msg.points) == len(seg["points"])
    for m, p in zip(msg.points, seg["points"], strict=True):
        for key in ("positions", "velocities", "accelerations"):
            np.testing.assert_array_equal(getattr(m, key), np.array(p[key]))
        t = p["time_from_start"]
        assert (m.time_from_start.sec, m.time_from_start.nanosec) == (t["sec"], t["nanosec"])


def test_a_task_s_bag_holds_every_point_of_the_json(tmp_path):
    bag, js = tmp_path / "bag", tmp_path / "t.json"
    assert main(["plan", "carry_workpiece", "--bag", str(bag), "--json", str(js)]) == 0
    doc = json.loads(js.read_text())
    msgs = _read(bag)
    assert len(msgs[TRAJECTORY_TOPIC]) == len(doc["segments"]) == 3
    for msg, seg in zip(msgs[TRAJECTORY_TOPIC], doc["segments"], strict=True):
        _same_points(msg, doc, seg)
    urdf = resolve_robot_file(doc["urdf"]).read_text(encoding="utf-8")
    assert [m.data for m in msgs[DESCRIPTION_TOPIC]] == [urdf]


def test_a_plain_move_s_bag_is_one_trajectory(tmp_path):
    bag, js = tmp_path / "bag", tmp_path / "t.json"
    assert main(["plan", "--bag", str(bag), "--json", str(js)]) == 0
    doc = json.loads(js.read_text())
    (msg,) = _read(bag)[TRAJECTORY_TOPIC]
    _same_points(msg, doc, {"points": doc["points"]})


def test_an_existing_bag_folder_is_refused_and_nothing_is_written(tmp_path, capsys):
    bag, js = tmp_path / "bag", tmp_path / "t.json"
    bag.mkdir()
    assert main(["plan", "--bag", str(bag), "--json", str(js)]) == 2
    assert "--bag" in capsys.readouterr().err
    assert not js.exists() and list(bag.iterdir()) == []
