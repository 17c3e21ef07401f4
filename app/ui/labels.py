"""The obstacle labels: laid out per tab, for that tab's camera, so they never overlap.

Labels are billboards of a fixed pixel size; the boxes they name are close together
(the two front sides stand 0.1 m apart), so from most viewpoints two labels anchored on
their boxes cover each other. Each tab therefore gets its own labels, and every camera
message from that tab moves them: a label whose screen box would overlap an earlier one
slides up (or down) along the screen's vertical by whole label heights, at its anchor's
depth, until it is clear. :func:`spread_labels` is that layout, a pure function of the
camera.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from app.ui.context import Room
from app.ui.kinds import anchor_of

if TYPE_CHECKING:
    import viser

    from app.scene import Scene
    from app.ui.context import Context

logger = logging.getLogger(__name__)

EM_PX = 12.0
"""Height of a screen-sized label's em in CSS pixels (viser 1.1.1's LabelRenderer, at
font_screen_scale 1, whatever the viewport)."""
CHAR_EM = 0.5
"""Average width of one character of the label font, in ems, a little generous (in a
1400 x 900 Chromium screenshot "outer front side" is 83 px wide, 5.2 px a character)."""
BOX_EM = (1.0, 1.5)
"""(extra width, height) of a label's background box in ems (the same screenshot: 15 px
high)."""
GAP_PX = 3.0


@dataclass(frozen=True)
class Camera:
    """A pinhole camera as the browser reports it (three.js: vertical field of view)."""

    position: np.ndarray
    """(3,) world position, metres."""
    look_at: np.ndarray
    """(3,) world point at the centre of the view."""
    up: np.ndarray
    """(3,) world up direction."""
    fov_rad: float
    """Vertical field of view."""
    width_px: float
    height_px: float

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit (forward, right, screen-up) vectors."""
        fwd = self.look_at - self.position
        fwd = fwd / np.linalg.norm(fwd)
        right = np.cross(fwd, self.up)
        n = np.linalg.norm(right)
        right = right / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])
        return fwd, right, np.cross(right, fwd)

    def project(self, p: np.ndarray) -> tuple[float, float, float]:
        """(u, v, depth): pixel column, pixel row (down), distance along the view."""
        fwd, right, up = self.frame()
        rel = np.asarray(p, dtype=np.float64) - self.position
        depth = float(rel @ fwd)
        f = (self.height_px / 2) / math.tan(self.fov_rad / 2)
        d = max(depth, 1e-6)
        return (
            self.width_px / 2 + f * float(rel @ right) / d,
            self.height_px / 2 - f * float(rel @ up) / d,
            depth,
        )


def label_box(u: float, v: float, text: str) -> tuple[float, float, float, float]:
    """(left, top, right, bottom) pixels of a label anchored bottom-centre at (u, v)."""
    w = EM_PX * (CHAR_EM * len(text) + BOX_EM[0])
    h = EM_PX * BOX_EM[1]
    return (u - w / 2, v - h, u + w / 2, v)


def _overlap(a: Sequence[float], b: Sequence[float]) -> bool:
    return (
        a[0] < b[2] + GAP_PX
        and b[0] < a[2] + GAP_PX
        and a[1] < b[3] + GAP_PX
        and b[1] < a[3] + GAP_PX
    )


def spread_labels(
    anchors: np.ndarray, texts: Sequence[str], camera: Camera
) -> tuple[np.ndarray, list[tuple[float, float, float, float]]]:
    """World positions for labels anchored (bottom-centre) at ``anchors`` (n, 3) so that
    their screen boxes do not overlap for ``camera``; and those boxes (pixels).

    Labels are placed in the given order. Each takes the first free slot of 0, 1 up,
    1 down, 2 up, 2 down, ... label heights from its anchor along the screen's vertical;
    labels behind the camera stay where they are.
    """
    _, _, up = camera.frame()
    t = math.tan(camera.fov_rad / 2)
    step = EM_PX * BOX_EM[1] + GAP_PX
    out = np.array(anchors, dtype=np.float64).reshape(-1, 3)
    boxes: list[tuple[float, float, float, float]] = []
    for k, (p, text) in enumerate(zip(out.copy(), texts, strict=True)):
        u, v, depth = camera.project(p)
        if depth <= 0:
            boxes.append((u, v, u, v))
            continue
        metres_per_px = 2 * depth * t / camera.height_px
        for n in range(0, 41):
            shift = (n + 1) // 2 * (1 if n % 2 else -1) * step  # 0, -1, +1, -2, +2 ... (px, down)
            box = label_box(u, v + shift, text)
            if not any(_overlap(box, b) for b in boxes):
                break
        boxes.append(box)
        out[k] = p - shift * metres_per_px * up
    return out, boxes


def anchors_of(scene: Scene) -> tuple[list[int], np.ndarray]:
    """(obstacle indices, (n, 3) anchors): every obstacle's label anchor, the top centre
    of its near face (:func:`app.ui.kinds.anchor_of`)."""
    rows = list(range(len(scene.obstacles)))
    pts = [anchor_of(o.shape, scene.plane_y_m) for o in scene.obstacles]
    return rows, np.array(pts, dtype=np.float64).reshape(-1, 3)


def camera_of(client: viser.ClientHandle) -> Camera | None:
    """The tab's camera, or None before the tab reported one."""
    cam = client.camera
    try:
        return Camera(
            np.asarray(cam.position, dtype=np.float64),
            np.asarray(cam.look_at, dtype=np.float64),
            np.asarray(cam.up_direction, dtype=np.float64),
            float(cam.fov),
            float(cam.image_width),
            float(cam.image_height),
        )
    except AssertionError:  # viser 1.1.1: no camera message from this tab yet
        return None


class Labels(Room):
    """Every tab's obstacle labels, re-laid out on each of its camera messages."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self._nodes: dict[int, list[Any]] = {}
        """Client id -> that tab's label handles, in the order of anchors_of."""
        self._lock = threading.Lock()
        """Guards _nodes: camera callbacks run on viser's thread pool, many at once."""

    def attach(self, client: viser.ClientHandle) -> None:
        """A new tab: its labels, and a layout on each of its camera messages."""
        self._build(client)
        client.camera.on_update(lambda cam: self.layout(client))
        self.layout(client)

    def detach(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._nodes.pop(client.client_id, None)

    def after_edit(self, before: Scene) -> None:
        now = self.ctx.scene.obstacles
        if [(o.name, o.shape) for o in before.obstacles] != [(o.name, o.shape) for o in now]:
            self.rebuild()

    def reset(self) -> None:
        self.rebuild()

    def rebuild(self) -> None:
        """The scene changed: new labels in every tab."""
        for client in list(self.ctx.server.get_clients().values()):
            self._build(client)
            self.layout(client)

    def _build(self, client: viser.ClientHandle) -> None:
        scene = self.ctx.scene
        rows, anchors = anchors_of(scene)
        with self._lock:
            for node in self._nodes.pop(client.client_id, []):
                with contextlib.suppress(Exception):  # the tab is gone
                    node.remove()
            nodes = []
            for k, r in enumerate(rows):
                with contextlib.suppress(Exception):
                    nodes.append(
                        client.scene.add_label(
                            f"/obstacle_labels/{r}",
                            scene.obstacles[r].name,
                            position=tuple(anchors[k]),
                            anchor="bottom-center",
                        )
                    )
            self._nodes[client.client_id] = nodes

    def layout(self, client: viser.ClientHandle) -> None:
        """Move this tab's labels so that none overlaps another on its screen."""
        cam = camera_of(client)
        if cam is None or cam.height_px <= 0:
            return
        rows, anchors = anchors_of(self.ctx.scene)
        with self._lock:
            nodes = self._nodes.get(client.client_id, [])
            if len(nodes) != len(rows):
                return  # being rebuilt
            texts = [self.ctx.scene.obstacles[r].name for r in rows]
            positions, _ = spread_labels(anchors, texts, cam)
            for node, p in zip(nodes, positions, strict=True):
                if not np.allclose(node.position, p, atol=1e-5):
                    with contextlib.suppress(Exception):  # the tab is gone
                        node.position = tuple(float(c) for c in p)
