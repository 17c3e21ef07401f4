"""The Export room: the current trajectory as JSON, or the scene as YAML, downloaded.

The trajectory file has the format of ``narrowspace plan --json``; the scene file plans
to the same path when loaded again. A scene with mesh obstacles is a .zip instead: the
YAML at its top and every mesh file it names (the held part's too) in ``meshes/``, named relative to the YAML,
so that it loads and plans the same on another machine.
"""

from __future__ import annotations

import io
import json
import re
import zipfile
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING

import viser
import yaml

from app.errors import NarrowspaceError
from app.scene import Scene, dump_scene, scene_to_dict
from app.ui.context import Room
from app.ui.controls import ORDER_EXPORT
from app.ui.kinds import mesh_file

if TYPE_CHECKING:
    from app.ui.context import Context


MESH_FOLDER = "meshes"
"""The folder of a scene zip that holds its mesh files."""


def scene_zip(scene: Scene, stem: str) -> bytes:
    """A zip of the scene's YAML (``<stem>.yaml``) and its mesh files (``meshes/``), the
    YAML naming them relative to itself. Raises NarrowspaceError when a mesh file
    cannot be read any more."""
    doc = scene_to_dict(scene)
    names: dict[str, str] = {}
    files: dict[str, bytes] = {}
    for entry, o in zip(doc["obstacles"], scene.obstacles, strict=True):
        source = mesh_file(o.shape)
        if source is None:
            continue
        if source not in names:
            base = re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(source).name).strip("._") or "mesh"
            arc, k = f"{MESH_FOLDER}/{base}", 2
            while arc in files:
                arc, k = f"{MESH_FOLDER}/{Path(base).stem}_{k}{Path(base).suffix}", k + 1
            try:
                files[arc] = Path(source).read_bytes()
            except OSError as e:
                raise NarrowspaceError(
                    f"the mesh of obstacle {o.name!r} cannot be read any more: {e.strerror}"
                ) from None
            names[source] = arc
        entry["mesh"] = names[source]
    if scene.payload is not None and scene.payload.mesh is not None:
        source = scene.payload.mesh.source
        if source not in names:
            try:
                data = Path(source).read_bytes()
            except OSError as e:
                raise NarrowspaceError(
                    f"the mesh of the part {scene.payload.name!r} cannot be read any more: "
                    f"{e.strerror}"
                ) from None
            base = re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(source).name).strip("._") or "part"
            arc = f"{MESH_FOLDER}/part_{base}"
            files[arc] = data
            names[source] = arc
        doc["payload"]["mesh"] = names[source]
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr(f"{stem}.yaml", yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
        for arc, data in files.items():
            z.writestr(arc, data)
    return out.getvalue()


def download_name(scene_name: str, what: str, ext: str, when: datetime | None = None) -> str:
    """``<scene>_<what>_<YYYYmmdd-HHMMSS>.<ext>``: downloads of different scenes and
    times do not overwrite each other (or collect as "trajectory (3).json")."""
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", scene_name).strip("._") or "scene"
    stamp = (when or datetime.now()).strftime("%Y%m%d-%H%M%S")
    return f"{stem}_{what}_{stamp}.{ext}"


@dataclass
class ExportHandles:
    """The Export folder."""

    export_traj: viser.GuiButtonHandle
    export_scene: viser.GuiButtonHandle


class Export(Room):
    """The Export folder's two buttons."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self.handles: ExportHandles | None = None

    def build(self, gui: viser.GuiApi) -> None:
        with gui.add_folder("Export", order=ORDER_EXPORT):
            h = self.handles = ExportHandles(
                gui.add_button("Export trajectory", icon=viser.Icon.DOWNLOAD),
                gui.add_button("Export scene", icon=viser.Icon.DOWNLOAD),
            )
        h.export_traj.on_click(lambda e: self.download(e.client, "trajectory"))
        h.export_scene.on_click(lambda e: self.download(e.client, "scene"))

    def file(self, what: str) -> tuple[str, bytes]:
        """(filename, content) of the trajectory JSON (``what="trajectory"``) or the
        scene (``what="scene"``): YAML, or a zip of the YAML and its meshes.

        Raises NarrowspaceError when there is nothing to export.
        """
        ctx = self.ctx
        with ctx.lock:
            if what == "scene":
                scene = ctx.scene
                part_mesh = scene.payload is not None and scene.payload.mesh is not None
                if part_mesh or any(mesh_file(o.shape) for o in scene.obstacles):
                    name = download_name(ctx.scene_name, "scene", "zip")
                    return name, scene_zip(scene, name.removesuffix(".zip"))
                return download_name(ctx.scene_name, "scene", "yaml"), dump_scene(scene).encode()
            out = ctx.outcome
            if out is None or out.plan is None:
                raise NarrowspaceError(
                    "no plan to export" + (f": {out.error}" if out and out.error else "")
                )
            from app.planning.export import plan_document, task_document

            # What has not been checked in 3-D yet is checked now (tens of ms), never
            # exported unchecked; a motion the check refuses raises NoPathError. A task
            # was certified step by step as it was planned.
            p = ctx.planner.certify(out.plan)
            if p.task is not None and p.task.segments:  # a job: one segment per motion
                from app.planning.job_export import job_document

                doc = job_document(p.task, ctx.planner.robot)
            elif p.task is not None:
                doc = task_document(p.task, ctx.planner.robot)
            else:
                doc = plan_document(p, ctx.planner.robot)
            name = download_name(ctx.scene_name, "trajectory", "json")
            return name, json.dumps(doc, indent=2).encode()

    def download(self, client: viser.ClientHandle | None, what: str) -> None:
        """A button click: send the file to the tab that clicked, or say why not (the
        bytes of :meth:`file`, what the app's ``export_bytes`` returns too)."""
        try:
            name, data = self.file(what)
        except NarrowspaceError as e:
            self.ctx.notify(client, "Nothing to export", str(e))
            return
        if client is not None:
            client.send_file_download(name, data, save_immediately=True)
