"""The Payload and Task folders on the server (app.ui.carry, app.ui.upload.accept_part):
*Load part* makes an uploaded mesh the held part (same caps as Load mesh, refusals
named, undo / redo, the plan holds it, the scene zip carries it), and any step of a task
can be removed."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trimesh
import yaml

from app.scene import parse_scene
from app.ui.app import NarrowspaceApp
from app.ui.upload import MAX_UPLOAD_BYTES, MAX_UPLOAD_TRIANGLES


@pytest.fixture
def app(box_app: NarrowspaceApp) -> NarrowspaceApp:
    return box_app


def box_stl(size_mm: tuple[float, float, float], at_mm=(300.0, 40.0, 500.0)) -> bytes:
    """A box in millimetres somewhere off the cup (Load part moves it under the cup)."""
    b = trimesh.creation.box(extents=size_mm)
    b.apply_translation(at_mm)
    return b.export(file_type="stl")


def unchanged(app: NarrowspaceApp, doc: dict[str, Any]) -> bool:
    return app.doc == doc and not app.editor.history.can_undo


def test_a_part_loaded_hangs_under_the_cup_the_plan_holds_it_and_undo_takes_it_back(app):
    doc0 = app.doc
    assert app.scene.payload is None
    assert app.upload.accept_part("block.stl", box_stl((60.0, 50.0, 30.0)), None)
    title, body = app.notifications[-1]
    assert title == "Part loaded", body
    assert "'block.stl'" in body and "0.06 × 0.05 × 0.03 m" in body, body
    assert "millimetres" in body
    p = app.scene.payload
    assert p is not None and p.mesh is not None and p.box_m is None and p.held
    np.testing.assert_allclose(p.size_m(), (0.06, 0.05, 0.03), atol=1e-9)
    v = p.vertices_cup_m()
    # Held by its top: the top face on the cup face, centred on the cup axis.
    np.testing.assert_allclose(v.min(axis=0), (-0.03, -0.025, 0.0), atol=1e-9)
    np.testing.assert_allclose(v.max(axis=0), (0.03, 0.025, 0.03), atol=1e-9)
    # The uploaded file lives in the app's private folder, not where the client said.
    assert Path(p.mesh.source).parent.parent == app.upload._folder
    assert app.carry.part.content.startswith("**workpiece**: the mesh block.stl")
    assert app.wait_idle(120)
    out = app.outcome
    assert out is not None and out.plan is not None, out and out.error
    assert out.scene.payload is not None and out.scene.payload.mesh is not None
    assert out.plan.scene.payload == p  # the plan was made with the part in the cup
    assert app.editor.undo(None)
    assert app.doc == doc0 and app.scene.payload is None
    assert app.editor.redo(None)
    assert app.scene.payload is not None and app.scene.payload.mesh is not None
    # A size typed makes it a box again.
    assert app.carry._set_size(2, "0.02", None)
    assert app.scene.payload.mesh is None and app.scene.payload.box_m[2] == 0.02
    assert app.wait_idle(120)


@pytest.mark.parametrize(
    ("filename", "content", "title", "says"),
    [
        ("notes.txt", box_stl((60.0, 50.0, 30.0)), "Part not loaded", "is not a mesh file"),
        ("notes.stl", b"solid nothing\nthis is not a mesh\n" * 10, "Part not loaded", "has no"),
        ("huge.stl", b"\0" * (MAX_UPLOAD_BYTES + 1), "Part not loaded", f"{MAX_UPLOAD_BYTES:,}"),
        (
            "ball.stl",
            trimesh.creation.icosphere(subdivisions=5, radius=0.05).export(file_type="stl"),
            "Part not loaded",
            f"has 20,480 triangles, at most {MAX_UPLOAD_TRIANGLES:,}",
        ),
        # 3 m wide (read as millimetres): wider than the plane, refused by the edit path.
        ("slab.stl", box_stl((3000.0, 50.0, 30.0)), "Change refused", "payload.mesh"),
    ],
)
def test_a_bad_part_is_named_and_nothing_changes(app, filename, content, title, says):
    doc = app.doc
    assert not app.upload.accept_part(filename, content, None)
    got, body = app.notifications[-1]
    assert got == title and says in body, (got, body)
    if title != "Change refused":
        assert repr(filename) in body
    assert "narrowspace-upload-" not in body
    assert unchanged(app, doc)


def test_the_scene_zip_carries_the_part_and_loads_the_same(app, tmp_path):
    assert app.upload.accept_part("my part.stl", box_stl((40.0, 40.0, 20.0)), None)
    name, data = app.export.file("scene")
    assert name.endswith(".zip")
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        z.extractall(tmp_path)
        (yml,) = [n for n in z.namelist() if n.endswith(".yaml")]
    doc = yaml.safe_load((tmp_path / yml).read_text())
    assert (
        doc["payload"]["mesh"].startswith("meshes/")
        and (tmp_path / doc["payload"]["mesh"]).is_file()
    )
    again = parse_scene(doc, source=str(tmp_path / yml))
    assert again.payload is not None and again.payload.mesh is not None
    np.testing.assert_allclose(again.payload.vertices_cup_m(), app.scene.payload.vertices_cup_m())


def test_any_step_of_the_task_can_be_removed(app):
    assert app.switch_scene("carry_workpiece")
    assert app.wait_idle(120)
    steps = [dict(s) for s in app.doc["task"]]
    assert len(steps) == 3
    assert app.carry.add_step("0.15, 0.45", "-", None)
    assert tuple(app.carry.step.options) == ("-", "1", "2", "3", "4")
    # the old retreat (step 3), from the middle: the new step is the last now
    assert app.carry.remove_step(2, None)
    assert app.doc["task"] == [*steps[:2], {"goal": [0.15, 0.45]}]
    assert tuple(app.carry.step.options) == ("-", "1", "2", "3")
    assert app.wait_idle(120)
    assert app.outcome.plan is not None and len(app.outcome.plan.task.steps) == 3
    assert not app.carry.remove_step(7, None)
    assert app.notifications[-1] == ("No step removed", "task: has steps 1 to 3, not 8")
    assert app.editor.undo(None)
    assert len(app.doc["task"]) == 4
