"""Meshes uploaded from the browser (app.ui.upload, app.ui.security.limit_uploads): good
files become obstacles, bad ones change nothing, the size cap holds against a client that
lies, and nothing a client names becomes a path.

Uploads come through the upload room directly or through a scripted websocket speaking
viser 1.1.1's file-transfer protocol (tests/scripted_client.py); only 127.0.0.1 is used.
"""

from __future__ import annotations

import asyncio
import io
import uuid
import zipfile
from pathlib import Path
from typing import Any

import pytest
import trimesh
import viser
import viser._messages as vm
from scripted_client import ScriptedClient, connected_tab, until

from app.scene import parse_scene, read_scene_document
from app.ui.app import NarrowspaceApp
from app.ui.security import (
    MAX_UPLOADS_IN_FLIGHT,
    UPLOAD_PART_BYTES,
    ViserInternalsChanged,
    harden,
    limit_uploads,
)
from app.ui.upload import MAX_UPLOAD_BYTES, MAX_UPLOAD_TRIANGLES, obstacle_name, upload_hint

CAD_GLB = Path(__file__).resolve().parents[1] / "scenes" / "cad_box" / "cad_box.glb"


@pytest.fixture
def app(box_app: NarrowspaceApp) -> NarrowspaceApp:
    return box_app


def boxes_stl(*centres_mm: tuple[float, float, float], size=(50.0, 200.0, 100.0)) -> bytes:
    """One binary STL of boxes (millimetres, so that it reads as a CAD export)."""
    parts = []
    for c in centres_mm:
        b = trimesh.creation.box(extents=size)
        b.apply_translation(c)
        parts.append(b)
    return trimesh.util.concatenate(parts).export(file_type="stl")


TWO_BOXES = boxes_stl((100.0, 0.0, 950.0), (250.0, 0.0, 950.0))
"""Two boxes in the plane's top left corner, clear of the start, the goal and the arm."""


def unchanged(app: NarrowspaceApp, doc: dict[str, Any]) -> bool:
    return app.doc == doc and not app.editor.history.can_undo


# ------------------------------------------------------------------- good files


def test_an_stl_in_millimetres_becomes_one_mesh_obstacle_per_part(app, tmp_path):
    """Two boxes in one STL: two obstacles named after the file, weight 1, read as
    millimetres, the first selected; it plans, and the scene exports as a zip that
    plans the same path elsewhere."""
    n = len(app.scene.obstacles)
    assert app.upload.accept("two boxes.stl", TWO_BOXES, None)
    names = [o.name for o in app.scene.obstacles[n:]]
    assert names == ["two boxes part 1", "two boxes part 2"]
    entries = app.doc["obstacles"][n:]
    assert all(e["weight"] == 1.0 and e["scale"] == 0.001 for e in entries)
    folder = app.upload.mesh_roots()[-1]
    assert all(Path(e["mesh"]).parent.parent == folder for e in entries)
    assert app.editor.selected == n
    # The panel names the part by the file it came from, not by the server's file.
    assert "mesh from the upload 'two boxes.stl', part 1" in app.handles.editor.info.content
    assert [s.label for s in app.handles.weights.weights][n:] == names
    title, body = app.notifications[-1]
    assert title == "Mesh loaded" and "2 parts added" in body and "millimetres" in body
    assert app.wait_idle(30) and app.outcome.plan is not None
    lo, _, hi, _ = app.footprints(app.scene)[n].bounds_m
    assert (lo, hi) == pytest.approx((0.075, 0.125))
    name, data = app.export_bytes("scene")
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        assert sorted(n for n in z.namelist() if n.startswith("meshes/")) == [
            "meshes/two_boxes_part_1.stl",
            "meshes/two_boxes_part_2.stl",
        ]  # fmt: skip  (the upload's name, not the server's)
        z.extractall(tmp_path)
    saved = tmp_path / (name.removesuffix(".zip") + ".yaml")
    again = parse_scene(read_scene_document(saved), source=str(saved), mesh_roots=[tmp_path])
    assert app._plan(again).path_cells.tolist() == app.outcome.plan.path_cells.tolist()
    assert app.editor.undo() and len(app.scene.obstacles) == n  # one step for the upload


def test_a_glb_keeps_its_part_names(app):
    """The shipped CAD box as one GLB: its five nodes become five obstacles by name."""
    n = len(app.scene.obstacles)
    assert app.upload.accept("cad_box.glb", CAD_GLB.read_bytes(), None)
    assert [o.name for o in app.scene.obstacles[n:]] == [
        "cad_box back_side",
        "cad_box bottom",
        "cad_box inner_front_side",
        "cad_box lid",
        "cad_box outer_front_side",
    ]
    assert app.wait_idle(30)


def test_names_of_parts_are_unique_and_come_from_the_file_name_only():
    taken = {"box", "box (2)"}
    assert obstacle_name("C:\\work\\box.stl", "part 1", 1, taken) == "box (3)"
    assert obstacle_name("../../etc/passwd.stl", "part 1", 1, taken) == "passwd"
    assert obstacle_name("lid.glb", "chamfer", 2, taken) == "lid chamfer"
    assert obstacle_name("<script>.obj", "part 1", 1, taken) == "script"


def test_the_uploaded_name_never_becomes_a_path(app, tmp_path, monkeypatch):
    """A name that climbs out of every folder: the file lands in the upload folder under
    a name the server chose; nothing is written where the name points."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a" / "b").mkdir(parents=True)
    monkeypatch.chdir(tmp_path / "a" / "b")
    assert app.upload.accept("../../escaped.stl", TWO_BOXES, None)
    assert not (tmp_path / "escaped.stl").exists()
    assert list(tmp_path.rglob("*.stl")) == []
    folder = app.upload.mesh_roots()[-1]
    assert all(p.name.startswith("upload-") for p in folder.iterdir())
    assert folder.stat().st_mode & 0o077 == 0  # private: tempfile.mkdtemp


def test_the_upload_folder_is_removed_when_the_app_stops(free_port):
    a = NarrowspaceApp(None, "127.0.0.1", free_port(), autoplay=False).start()
    try:
        assert a.wait_idle(60)
        assert a.upload.accept("box.stl", TWO_BOXES, None)
        folder = a.upload.mesh_roots()[-1]
        assert folder.is_dir() and any(folder.iterdir())
    finally:
        a.stop()
    assert not folder.exists()


# -------------------------------------------------------------------- bad files


def far_box() -> bytes:
    return boxes_stl((5000.0, 0.0, 5000.0))


def off_slab_box() -> bytes:
    return boxes_stl((100.0, 2000.0, 950.0))


def many_triangles() -> bytes:
    s = trimesh.creation.icosphere(subdivisions=5, radius=0.05)  # 20,480 triangles
    s.apply_translation((0.15, 0.0, 0.9))
    return s.export(file_type="stl")


@pytest.mark.parametrize(
    ("filename", "content", "says"),
    [
        ("notes.stl", b"solid nothing\nthis is not a mesh\n" * 10, "has no triangles"),
        ("junk.glb", b"\x00\x01 not a glTF \xff" * 50, "is not a GLB file"),
        ("photo.stl", b"\x89PNG\r\n\x1a\n" + bytes(300), "is not an STL file (it looks like a PNG"),
        ("notes.txt", TWO_BOXES, "is not a mesh file (.stl, .obj, .ply, .off, .glb)"),
        ("ball.stl", many_triangles(), f"has 20,480 triangles, at most {MAX_UPLOAD_TRIANGLES:,}"),
        ("huge.stl", b"\0" * (MAX_UPLOAD_BYTES + 1), f"at most {MAX_UPLOAD_BYTES:,}"),
    ],
)
def test_a_bad_file_is_a_notification_and_nothing_changes(app, filename, content, says):
    doc = app.doc
    assert not app.upload.accept(filename, content, None)
    title, body = app.notifications[-1]
    assert title == "Mesh not loaded" and says in body, body
    assert repr(filename) in body
    assert "narrowspace-upload-" not in body  # the server's folder is not shown
    assert unchanged(app, doc)


@pytest.mark.parametrize(
    ("filename", "content", "moved_mm"),
    [("far.stl", far_box(), "6,701"), ("high.stl", off_slab_box(), "2,172")],
)
def test_a_file_that_misses_the_plane_is_placed_in_the_working_area(
    app, filename, content, moved_mm
):
    """A part far from the plane (or beside the arm's slab) is loaded where the arm works,
    in front of the shoulder on the plane, with a note saying how far it moved; it has a
    pose, so its handle moves it from there."""
    n = len(app.scene.obstacles)
    assert app.upload.accept(filename, content, None)
    title, body = app.notifications[-1]
    assert title == "Mesh loaded" and f"placed in the working area (moved {moved_mm} mm)" in body
    assert "read as millimetres" in body
    (entry,) = app.doc["obstacles"][n:]
    assert "xyz" in entry["pose"]
    lo, _, hi, _ = app.footprints(app.scene)[n].bounds_m
    (x0, x1), _ = app.scene.grid.x_range, app.scene.grid.z_range
    assert x0 <= lo < hi <= x1 and lo > app.planner.robot.shoulder_xz_m[0]


def test_a_part_over_the_goal_is_refused_by_the_edit_path(app):
    doc = app.doc
    goal = app.scene.goal.xz_m
    content = boxes_stl((goal[0] * 1000, 0.0, goal[1] * 1000), size=(60.0, 200.0, 60.0))
    assert not app.upload.accept("on goal.stl", content, None)
    title, body = app.notifications[-1]
    assert title == "Change refused" and body.startswith("goal: cell (15, 3) is inside obstacle")
    assert unchanged(app, doc)


def test_the_button_states_the_limits():
    hint = upload_hint()
    assert f"{MAX_UPLOAD_BYTES / 1e6:g} MB" in hint and f"{MAX_UPLOAD_TRIANGLES:,}" in hint


# ---------------------------------------------------------------- the transfer


async def send_file(
    c: ScriptedClient,
    button: str,
    name: str,
    content: bytes,
    declared: int | None = None,
    parts: list[bytes] | None = None,
) -> str:
    """What the browser sends for an upload (512 KiB parts), or a lie about it."""
    tid = str(uuid.uuid4())
    if parts is None:
        parts = [
            content[i : i + UPLOAD_PART_BYTES] for i in range(0, len(content), UPLOAD_PART_BYTES)
        ]
    size = len(content) if declared is None else declared
    await c.send(vm.FileTransferStartUpload(button, tid, name, "model/stl", len(parts), size))
    for k, part in enumerate(parts):
        await c.send(vm.FileTransferPart(button, tid, k, part))
    return tid


def _ours(message: dict[str, Any], tid: str) -> bool:
    """An acknowledgement or a notification removal of transfer ``tid``."""
    return tid in (message.get("transfer_uuid"), message.get("uuid", "").removeprefix("upload-"))


def button_of(app: NarrowspaceApp) -> str:
    return str(app.handles.editor.upload._impl.uuid)


def transfers(app: NarrowspaceApp) -> dict[str, Any]:
    return app.server.gui._current_file_upload_states


def test_a_file_sent_as_the_browser_sends_it_is_loaded(app, problems):
    n = len(app.scene.obstacles)
    box = boxes_stl((100.0, 0.0, 950.0))
    cad = CAD_GLB.read_bytes()

    async def scenario() -> None:
        c = await connected_tab(app)
        try:
            await send_file(c, button_of(app), "box.stl", box)
            await until(lambda: len(app.scene.obstacles) == n + 1, 20, "the part")
            await c.wait_for(
                lambda: any(t == "Mesh loaded" for t, _ in c.notifications), 10, "note"
            )
            # Several parts of one file (a GLB split into 4 parts of the protocol).
            k = -(-len(cad) // 4)
            chunks = [cad[i : i + k] for i in range(0, len(cad), k)]
            await send_file(c, button_of(app), "cad_box.glb", cad, parts=chunks)
            await until(lambda: len(app.scene.obstacles) == n + 6, 20, "the GLB's parts")
            await c.wait_for(
                lambda: sum(t == "Mesh loaded" for t, _ in c.notifications) == 2, 10, "note"
            )
        finally:
            await c.close()

    asyncio.run(scenario())
    assert transfers(app) == {}
    assert problems.all() == []


def test_a_transfer_declared_too_big_is_refused_before_a_byte_is_kept(app, problems):
    """The tab is told why; its button gets every byte acknowledged (so it works again)
    and its progress notification is removed; parts sent anyway are dropped."""
    doc = app.doc

    async def scenario() -> None:
        c = await connected_tab(app)
        try:
            size = MAX_UPLOAD_BYTES + 1
            tid = str(uuid.uuid4())
            parts = -(-size // UPLOAD_PART_BYTES)
            await c.send(
                vm.FileTransferStartUpload(button_of(app), tid, "big.stl", "", parts, size)
            )
            await c.wait_for(
                lambda: any(t == "Upload refused" for t, _ in c.notifications), 10, "refusal"
            )
            body = next(b for t, b in c.notifications if t == "Upload refused")
            assert (
                body
                == f"'big.stl': the file is {size:,} bytes; at most {MAX_UPLOAD_BYTES:,} bytes can be uploaded"
            )
            # (viser also sends every tab the acknowledgements of other transfers)
            await c.wait_for(
                lambda: len([m for m in c.transfer if _ours(m, tid)]) >= 2, 10, "the release"
            )
            ack, removal = [m for m in c.transfer if _ours(m, tid)][:2]
            assert ack["type"] == "FileTransferPartAck" and ack["transfer_uuid"] == tid
            assert ack["transferred_bytes"] == ack["total_bytes"] == size
            assert removal == {"type": "RemoveNotificationMessage", "uuid": f"upload-{tid}"}
            assert transfers(app) == {}
            await c.send(vm.FileTransferPart(button_of(app), tid, 0, b"\0" * UPLOAD_PART_BYTES))
            await c.ping_s()  # the part has been handled
            assert transfers(app) == {}
        finally:
            await c.close()

    asyncio.run(scenario())
    assert unchanged(app, doc)
    assert len(problems.records) == 1  # the server's log says so too, once
    assert problems.records[0].getMessage().startswith("Refused upload of 'big.stl' from client")


def test_a_client_that_sends_more_than_it_declared_is_dropped_at_that_part(app, problems):
    doc = app.doc

    async def scenario() -> None:
        c = await connected_tab(app)
        try:
            tid = await send_file(
                c, button_of(app), "liar.stl", b"", declared=1000, parts=[b"x" * 600, b"x" * 600]
            )
            await c.wait_for(
                lambda: any(t == "Upload refused" for t, _ in c.notifications), 10, "drop"
            )
            body = next(b for t, b in c.notifications if t == "Upload refused")
            assert body == "'liar.stl': its parts add up to more than the 1,000 bytes it declared"
            assert tid not in transfers(app)
        finally:
            await c.close()

    asyncio.run(scenario())
    assert unchanged(app, doc)
    assert (
        len(problems.records) == 1
        and "Dropped upload of 'liar.stl'" in problems.records[0].getMessage()
    )


def test_transfers_in_flight_are_capped_and_a_lie_about_parts_is_refused(app, problems):
    async def scenario() -> None:
        c = await connected_tab(app)
        try:
            b = button_of(app)
            started = [str(uuid.uuid4()) for _ in range(MAX_UPLOADS_IN_FLIGHT)]
            for tid in started:  # started, never finished
                await c.send(vm.FileTransferStartUpload(b, tid, "slow.stl", "", 2, 1000))
            await c.send(vm.FileTransferStartUpload(b, str(uuid.uuid4()), "third.stl", "", 1, 10))
            await c.wait_for(lambda: len(c.notifications) >= 1, 10, "refusal")
            assert c.notifications[-1] == (
                "Upload refused",
                "'third.stl': other uploads are still in progress; try again once they are done",
            )
            assert set(transfers(app)) == set(started)
            for tid in started:  # finish them with junk: "not a mesh", nothing kept
                await c.send(vm.FileTransferPart(b, tid, 0, b"x" * 500))
                await c.send(vm.FileTransferPart(b, tid, 1, b"x" * 500))
            await until(lambda: transfers(app) == {}, 10, "the transfers done")
            await c.send(
                vm.FileTransferStartUpload(b, str(uuid.uuid4()), "many.stl", "", 10_000, 10_000)
            )
            many = (
                "Upload refused",
                "'many.stl': the transfer declares 10000 parts for 10,000 bytes",
            )
            await c.wait_for(lambda: many in c.notifications, 20, "refusal")
        finally:
            await c.close()

    asyncio.run(scenario())
    assert transfers(app) == {}
    kinds = sorted(r.getMessage().split(" from ")[0] for r in problems.records)
    assert kinds == ["Refused upload of 'many.stl'", "Refused upload of 'third.stl'"]


def test_limit_uploads_fails_closed_when_viser_moves_its_upload_handlers(free_port):
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        harden(server)
        ws = server._websock_server
        ws._incoming_handlers.pop(vm.FileTransferPart)
        with pytest.raises(ViserInternalsChanged, match="FileTransferPart"):
            limit_uploads(server, 100, lambda *a: None)
    finally:
        server.stop()
