"""The plan as a rosbag2 (``plan --bag DIR``), written with the rosbags library (no ROS
install needed): each segment as a ``trajectory_msgs/msg/JointTrajectory`` on
``/carry_arm_controller/joint_trajectory`` and the URDF as a ``std_msgs/msg/String`` on
``/robot_description``, so ``ros2 bag play`` or Foxglove can replay it.

The bag is made from the export document, field by field (its points are
JointTrajectoryPoints already); message types are ROS 2 Humble's.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any, Literal

import numpy as np

from app.errors import ExportError

TRAJECTORY_TOPIC = "/carry_arm_controller/joint_trajectory"
DESCRIPTION_TOPIC = "/robot_description"
BAG_VERSION: Literal[8] = 8
"""rosbag2 metadata version 8 (Humble and later read it)."""


def check_bag_target(path: str | os.PathLike[str]) -> None:
    """Refuse a destination rosbag2 cannot create (it makes a new folder), before
    anything is planned or written."""
    dest = Path(path)
    if dest.exists():
        raise ExportError(f"--bag: {dest} exists; rosbag2 writes a new folder, give a new name")
    if not dest.parent.resolve().is_dir():
        raise ExportError(f"--bag: the folder {dest.parent} does not exist")


def stage_bag(path: str | os.PathLike[str], doc: dict[str, Any], urdf_text: str) -> Path:
    """Write the bag beside ``path`` under a temporary name and return that folder;
    :func:`commit_bag` gives it its name (so a failed export leaves nothing)."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    check_bag_target(path)
    dest = Path(path)
    # rosbag2 names its file after the folder: stage the folder itself, in a hidden one
    stage = dest.parent / f".{dest.name}.partial-{os.getpid()}"
    stage.mkdir()
    tmp = stage / dest.name
    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    try:
        with Writer(tmp, version=BAG_VERSION) as w:
            desc = w.add_connection(DESCRIPTION_TOPIC, "std_msgs/msg/String", typestore=ts)
            traj = w.add_connection(
                TRAJECTORY_TOPIC, "trajectory_msgs/msg/JointTrajectory", typestore=ts
            )
            w.write(
                desc, 0, ts.serialize_cdr(T["std_msgs/msg/String"](data=urdf_text), desc.msgtype)
            )
            t0_ns = 0
            for seg in segments_of(doc):
                pts = [
                    T["trajectory_msgs/msg/JointTrajectoryPoint"](
                        positions=np.array(p["positions"], dtype=np.float64),
                        velocities=np.array(p["velocities"], dtype=np.float64),
                        accelerations=np.array(p["accelerations"], dtype=np.float64),
                        effort=np.zeros(0, dtype=np.float64),
                        time_from_start=T["builtin_interfaces/msg/Duration"](
                            sec=p["time_from_start"]["sec"],
                            nanosec=p["time_from_start"]["nanosec"],
                        ),
                    )
                    for p in seg["points"]
                ]
                # A controller starts a trajectory at its header stamp (0 = on receipt);
                # the bag's log time spaces the segments as the task does.
                header = T["std_msgs/msg/Header"](
                    stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""
                )
                msg = T["trajectory_msgs/msg/JointTrajectory"](
                    header=header, joint_names=list(doc["joint_names"]), points=pts
                )
                w.write(traj, t0_ns + 1, ts.serialize_cdr(msg, traj.msgtype))
                last = seg["points"][-1]["time_from_start"]
                t0_ns += last["sec"] * 1_000_000_000 + last["nanosec"]
    except Exception as e:
        shutil.rmtree(stage, ignore_errors=True)
        raise ExportError(f"--bag: cannot write {dest}: {e}") from None
    return tmp


def commit_bag(tmp: Path, path: str | os.PathLike[str]) -> None:
    """Give a staged bag its name."""
    os.rename(tmp, path)
    tmp.parent.rmdir()


def discard_bag(tmp: Path) -> None:
    """Remove a staged bag (the export failed)."""
    shutil.rmtree(tmp.parent, ignore_errors=True)


def segments_of(doc: dict[str, Any]) -> list[dict[str, Any]]:
    """The document's segments (a plain move's single one)."""
    return list(doc.get("segments") or [{"points": doc["points"]}])
