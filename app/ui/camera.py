"""The camera: the default pose of a new tab and the Scene folder's presets."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from app.scene import Scene

CAMERA_FOV_RAD = math.radians(30.0)
"""Vertical field of view of the default camera: narrow, so the boxes' depth hides
little of the plane."""


def camera_pose(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Default camera (position, look_at): in front of the working plane (at -y), a
    little to the right and above, so the rail along y does not run into the lens.

    The distance fits the plane into the vertical field of view with some margin.
    """
    (x0, x1), (z0, z1) = scene.grid.x_range, scene.grid.z_range
    cx, cz = (x0 + x1) / 2, (z0 + z1) / 2
    span = max(x1 - x0, (z1 - z0) * 1.4) * 1.25
    dist = 0.5 * span / math.tan(CAMERA_FOV_RAD / 2) + 0.35
    look_at = np.array([cx, scene.plane_y_m, cz])
    direction = np.array([0.3, -1.0, 0.3])
    position = look_at + dist * direction / np.linalg.norm(direction)
    return position, look_at


def robot_bounds(model: Any, cfg: np.ndarray | None) -> np.ndarray | None:
    """(2, 3) world box around every collision primitive of the robot posed at ``cfg``
    (the drawn configuration: both arms, the weld arm parked where it is drawn); None
    for a robot without collision geometry."""
    try:
        world = model.link_poses(cfg)
    except Exception:  # a configuration of another robot's joints: no box
        return None
    pts = []
    for link, prims in model.collision.items():
        for prim in prims:
            T = world[link] @ prim.T_link_shape
            if prim.kind == "sphere":
                r = prim.size[0]
            elif prim.kind == "cylinder":
                r = math.hypot(prim.size[0], prim.size[1] / 2)
            else:
                r = 0.5 * math.sqrt(sum(v * v for v in prim.size))
            pts += [T[:3, 3] - r, T[:3, 3] + r]
    if not pts:
        return None
    p = np.asarray(pts)
    return np.stack([p.min(axis=0), p.max(axis=0)])


CAMERA_VIEWS = ("Face the plane", "From the front", "Whole robot")
"""The camera presets of the Scene folder."""
_VIEW_ASPECT = 1.4
"""Width / height the presets frame for (the canvas beside the control panel)."""
_PANEL_SHIFT = 0.12
"""The control panel floats over about the right quarter of the canvas: presets aim
this fraction of the visible width right of what they frame, to centre it in the rest."""


def _fit_distance(half_w: float, half_h: float) -> float:
    """Camera distance that fits a half-width x half-height box into the field of view."""
    t = math.tan(CAMERA_FOV_RAD / 2)
    return max(half_h / t, half_w / (t * _VIEW_ASPECT))


def camera_view(
    name: str, scene: Scene, robot_bounds: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(position, look_at) of a camera preset (up is +z).

    "Face the plane": straight at the working plane from -y, the plane filling the view.
    "From the front": from the box's open front (-x, where the cup comes in), a little
    from the camera's side and above, so the front walls and the gap under the ceiling
    show in depth. "Whole robot": the robot's bounds (2, 3) and the box, all in view.
    """
    (x0, x1), (z0, z1) = scene.grid.x_range, scene.grid.z_range
    y = scene.plane_y_m
    centre = np.array([(x0 + x1) / 2, y, (z0 + z1) / 2])
    t = math.tan(CAMERA_FOV_RAD / 2)
    if name == "Face the plane":
        d = _fit_distance((x1 - x0) / 2, (z1 - z0) / 2) * 1.22
        aim = centre + np.array([_PANEL_SHIFT * 2 * d * t * _VIEW_ASPECT, 0.0, 0.0])
        return aim + np.array([0.0, -d, 0.0]), aim
    if name == "From the front":
        direction = np.array([-1.0, -0.55, 0.45])
        d = _fit_distance((x1 - x0) / 2, (z1 - z0) / 2) * 1.35
        return centre + d * direction / np.linalg.norm(direction), centre
    if name == "Whole robot":
        pts = [np.array([[x0, y - 0.3, z0], [x1, y + 0.3, z1]])]
        if robot_bounds is not None:
            pts.append(np.asarray(robot_bounds, dtype=np.float64).reshape(2, 3))
        lo = np.min([p.min(axis=0) for p in pts], axis=0)
        hi = np.max([p.max(axis=0) for p in pts], axis=0)
        mid = (lo + hi) / 2
        radius = float(np.linalg.norm(hi - lo)) / 2
        direction = np.array([0.55, -1.0, 0.45])
        d = radius / math.sin(CAMERA_FOV_RAD / 2) * 1.02
        return mid + d * direction / np.linalg.norm(direction), mid
    raise ValueError(f"unknown camera view {name!r}; one of {', '.join(CAMERA_VIEWS)}")
