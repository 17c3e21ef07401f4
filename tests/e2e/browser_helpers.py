"""Helpers of the browser tests: Chromium launch flags, waiting, selectors, projection.

Never ``playwright install``: the tests use /usr/bin/chromium (apt package ``chromium``)
and skip, saying so, only when it is missing.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
VIEWPORT = {"width": 1100, "height": 760}
SHOTS = Path(os.environ.get("NARROWSPACE_E2E_SHOTS", "/tmp/narrowspace-e2e"))


def wait_for(cond: Callable[[], Any], timeout: float = 15.0, what: str = "condition") -> Any:
    """Poll ``cond`` until it returns something truthy; fail with ``what`` on timeout."""
    deadline = time.monotonic() + timeout
    while True:
        v = cond()
        if v:
            return v
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(0.05)


def gui_row(page: Any, label: str) -> Any:
    """The GUI row whose label is exactly ``label`` (viser 1.1.1 / Mantine markup)."""
    return page.locator("div.mantine-Flex-root").filter(
        has=page.locator(f"label:text-is('{label}')")
    )


def shot(page: Any, name: str) -> np.ndarray:
    """Screenshot the page to SHOTS/name.png and return it as an (H, W, 3) array."""
    from PIL import Image

    SHOTS.mkdir(parents=True, exist_ok=True)
    path = SHOTS / f"{name}.png"
    page.screenshot(path=str(path))
    return np.asarray(Image.open(path).convert("RGB"))


def project(
    point: np.ndarray,
    position: np.ndarray,
    look_at: np.ndarray,
    up: np.ndarray,
    fov_rad: float,
    size_px: tuple[float, float],
) -> tuple[float, float]:
    """Pixel (u, v) of a world point for a pinhole camera (three.js: vertical fov)."""
    w, h = size_px
    fwd = look_at - position
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    rel = point - position
    depth = float(rel @ fwd)
    f = (h / 2) / np.tan(fov_rad / 2)
    return (w / 2 + f * float(rel @ right) / depth, h / 2 + f * float(rel @ down) / depth)


def aim_camera(app: Any, client: Any, look_at: np.ndarray, offset: np.ndarray) -> None:
    """Put the camera at look_at + offset looking at look_at; wait for the browser echo."""
    position = look_at + offset
    client.camera.up_direction = (0.0, 0.0, 1.0)
    client.camera.position = position  # position first: its setter moves look_at
    client.camera.look_at = look_at
    wait_for(
        lambda: (
            np.allclose(client.camera.position, position, atol=1e-3)
            and np.allclose(client.camera.look_at, look_at, atol=1e-3)
        ),
        10,
        "the browser to echo the camera",
    )
    time.sleep(0.3)  # one more render with the new camera


def orbit(page: Any) -> None:
    """A left-button drag across the canvas, as a user orbits the camera; then a moment
    for the browser to report the new camera."""
    box = page.locator("canvas").first.bounding_box()
    x, y = box["x"] + box["width"] * 0.35, box["y"] + box["height"] * 0.6
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(1, 13):
        page.mouse.move(x + 22 * k, y - 5 * k)
    page.mouse.up()
    time.sleep(1.0)


def labels_overlap(app: Any, client: Any) -> bool:
    """Whether any two obstacle labels of this tab overlap on its screen (the boxes the
    app lays them out with, at the camera the tab last reported)."""
    from app.ui.labels import _overlap, anchors_of, camera_of, label_box

    cam = camera_of(client)
    assert cam is not None, "the tab has reported no camera"
    rows, _ = anchors_of(app.scene)
    nodes = app.labels._nodes[client.client_id]
    boxes = [
        label_box(*cam.project(np.asarray(n.position))[:2], app.scene.obstacles[r].name)
        for n, r in zip(nodes, rows, strict=True)
    ]
    return any(_overlap(a, b) for i, a in enumerate(boxes) for b in boxes[i + 1 :])
