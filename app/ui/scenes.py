"""The Scene room: which scene is loaded, the tab's title and the camera presets."""

from __future__ import annotations

import html
import json
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import viser

from app.ui.camera import CAMERA_FOV_RAD, CAMERA_VIEWS, camera_pose, camera_view
from app.ui.context import Room
from app.ui.controls import ORDER_SCENE, on_value, set_value

if TYPE_CHECKING:
    from app.ui.context import Context


def page_title(scene_name: str) -> str:
    return f"narrowspace: {scene_name}"


def title_html(scene_name: str) -> str:
    """An invisible element that sets the tab's title to :func:`page_title`.

    viser 1.1.1 serves an index.html titled "Viser" and has no API for the title; an
    HTML element's inline handler runs in the page (an image that cannot load fires
    onerror at once), and runs again whenever this content changes.
    """
    js = f"document.title={json.dumps(page_title(scene_name))}"
    return f'<img src="data:," alt="" style="display:none" onerror="{html.escape(js, quote=True)}">'


@dataclass
class SceneHandles:
    """The Scene folder."""

    title: viser.GuiHtmlHandle
    """Sets the browser tab's title (:func:`title_html`)."""
    scene: viser.GuiDropdownHandle[str]
    camera: viser.GuiButtonGroupHandle
    """Camera presets (scene_view.CAMERA_VIEWS), for the tab that clicks."""


def build_scene_folder(gui: viser.GuiApi, scene_names: list[str], scene_name: str) -> SceneHandles:
    with gui.add_folder("Scene", order=ORDER_SCENE):
        return SceneHandles(
            title=gui.add_html(title_html(scene_name)),
            scene=gui.add_dropdown("Scene", scene_names, initial_value=scene_name),
            camera=gui.add_button_group(
                "Camera",
                CAMERA_VIEWS,
                hint="face the working plane; look in from the box's open front; see the "
                "whole robot and its rail",
            ),
        )


class Scenes(Room):
    """The Scene folder: switch scenes, set the camera."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self.handles: SceneHandles | None = None

    def build(self, gui: viser.GuiApi) -> None:
        ctx = self.ctx
        self.set_initial_camera()
        h = self.handles = build_scene_folder(gui, ctx.scene_names, ctx.scene_name)

        def switch(v: object, client: viser.ClientHandle | None) -> None:
            if not ctx.switch_scene(str(v), client):
                with ctx.quiet():
                    set_value(h.scene, ctx.scene_name)

        on_value(ctx, h.scene, switch)
        h.camera.on_click(lambda e: self.set_camera(str(e.target.value), e.client))

    def reset(self) -> None:
        """Another scene: its title, and every tab's camera at its default pose."""
        assert self.handles is not None
        self.handles.title.content = title_html(self.ctx.scene_name)
        self.set_initial_camera()
        position, look_at = camera_pose(self.ctx.scene)
        for c in self.ctx.server.get_clients().values():
            c.camera.position = position
            c.camera.look_at = look_at

    def sync(self) -> None:
        if self.handles is not None:
            set_value(self.handles.scene, self.ctx.scene_name)

    def set_initial_camera(self) -> None:
        """The camera a new tab opens with."""
        position, look_at = camera_pose(self.ctx.scene)
        cam = self.ctx.server.initial_camera
        cam.position = position
        cam.look_at = look_at
        cam.up = (0.0, 0.0, 1.0)
        cam.fov = CAMERA_FOV_RAD

    def camera_preset(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(position, look_at) of a camera preset for the current scene."""
        return camera_view(name, self.ctx.scene, self.ctx.robot_bounds_m)

    def set_camera(self, name: str, client: viser.ClientHandle | None) -> None:
        """A camera preset button: move that tab's camera (every tab when None)."""
        server = self.ctx.server
        position, look_at = self.camera_preset(name)
        clients = [client] if client is not None else list(server.get_clients().values())
        for c in clients:
            with server.atomic():
                c.camera.up_direction = (0.0, 0.0, 1.0)
                c.camera.position = position  # position first: its setter moves look_at
                c.camera.look_at = look_at
