"""The upload room: a mesh file from the browser becomes mesh obstacles of the scene.

The Editor folder's *Load mesh* button sends a file. The server caps the transfer at
:data:`MAX_UPLOAD_BYTES` (:func:`app.ui.inbound.limit_uploads` refuses a larger one at
its first message, before a byte of it is buffered) and this room checks the size again.
The file is written to a private temporary folder (``tempfile.mkdtemp``: mode 0700, made
at the first upload, removed when the app stops) under a name the server chooses: the
uploaded name gives the obstacles their names and its extension the format, and nothing
a client sends becomes a path. The file is split into parts as ``narrowspace import``
does (:func:`app.tools.cad_import.read_parts`: glTF / GLB nodes and OBJ objects by their
names, a single mesh by its connected components; millimetres guessed by
:func:`app.tools.cad_import.guess_scale`), each part is written there as an STL file and added
as a mesh obstacle with weight 1, where the file places it (the robot's base frame).
Parts that miss the working plane or the carry arm's slab along the rail are left out,
with a note. Nothing changes, and a notification says why, for a file that is too big,
not a mesh, has too many triangles, or of which no part meets the plane; the edit
itself goes through the app's edit path, which may refuse it too (a part over the
start, say).

The Payload folder's *Load part* takes a file the same way (:meth:`Upload.accept_part`):
the same checks, the same folder; its pieces become one solid, the part the cup holds.

The mesh files a scene may name are confined (``parse_scene``'s ``mesh_roots``) to the
folders of the scene file and of the meshes it named when loaded, and this room's
folder.
"""

from __future__ import annotations

import contextlib
import copy
import itertools
import logging
import re
import shutil
import tempfile
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from app.errors import NarrowspaceError, SceneError
from app.scene import Scene, parse_scene
from app.scene.payload import DEFAULT_NAME
from app.scene.shapes import footprint, read_mesh
from app.ui.context import Room
from app.ui.kinds import mesh_file

if TYPE_CHECKING:
    import viser

    from app.ui.context import Context

logger = logging.getLogger(__name__)

MAX_UPLOAD_BYTES = 5_000_000
"""Largest file the Load mesh button takes (a CAD export of a product box is a few
hundred kilobytes)."""
MAX_UPLOAD_TRIANGLES = 20_000
"""Most triangles an uploaded file may have: sectioning a mesh over the slab takes
about a second at this size and grows quickly beyond it, and the app waits for it."""
MAX_FOLDER_BYTES = 20 * MAX_UPLOAD_BYTES
"""What the upload folder may hold over the app's lifetime (uploads are kept while the
app runs, for undo and export)."""
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off", ".glb")
"""File types taken (self-contained formats trimesh reads; a .gltf names other files)."""


def upload_hint() -> str:
    """The Load mesh button's hint: what it takes and the limits."""
    return (
        f"a mesh file ({', '.join(s[1:] for s in MESH_SUFFIXES)}) of at most "
        f"{MAX_UPLOAD_BYTES / 1e6:g} MB and {MAX_UPLOAD_TRIANGLES:,} triangles, in metres or "
        "millimetres, in the robot's base frame: each part becomes an obstacle"
    )


def obstacle_name(upload_name: str, part: str, parts: int, taken: set[str]) -> str:
    """A name for a part not yet used in the scene: the file's stem, with the part's name
    when the file has several parts ("box lid", "box part 2"), "(2)" on a clash."""
    stem = re.split(r"[\\/]", upload_name)[-1]
    stem = stem.rsplit(".", 1)[0] if "." in stem else stem
    stem = re.sub(r"[^\w .()+-]+", " ", stem).strip()[:40] or "mesh"
    base = stem if parts == 1 else f"{stem} {part}".strip()
    name, k = base, 2
    while name in taken:
        name, k = f"{base} ({k})", k + 1
    taken.add(name)
    return name


def part_hint() -> str:
    """The Load part button's hint: the same files and limits as Load mesh."""
    return (
        f"the held part as a mesh file ({', '.join(s[1:] for s in MESH_SUFFIXES)}) of at most "
        f"{MAX_UPLOAD_BYTES / 1e6:g} MB and {MAX_UPLOAD_TRIANGLES:,} triangles, in metres or "
        "millimetres: held by its top face, centred under the cup"
    )


class Upload(Room):
    """The Load mesh button's work, and the folder the uploaded parts live in (the
    button itself is the Editor folder's)."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self._folder: Path | None = None
        self._count = itertools.count(1)
        self._lock = threading.Lock()
        """Guards the folder's creation and the file numbers (uploads may overlap)."""
        self._scene_roots: tuple[Path, ...] = ()
        self._uploaded_as: dict[str, str] = {}
        """Part file written here -> how the user knows it ("'box.stl', part 2")."""

    # ----------------------------------------------------------------- confinement

    def note_scene(self, scene: Scene) -> None:
        """A scene was loaded (from the built-in list or the command line): the folders
        its mesh files may lie in are its own and those of the meshes it names now."""
        roots = {scene.base_dir}
        for o in scene.obstacles:
            source = mesh_file(o.shape)
            if source is not None:
                roots.add(Path(source).resolve().parent)
        self._scene_roots = tuple(sorted(roots))

    def reset(self) -> None:
        self.note_scene(self.ctx.scene)

    def mesh_roots(self) -> tuple[Path, ...]:
        """Where the mesh files of an edited scene may lie."""
        return self._scene_roots + ((self._folder,) if self._folder is not None else ())

    # ---------------------------------------------------------------------- files

    def _new_path(self, suffix: str) -> Path:
        with self._lock:
            if self._folder is None:
                self._folder = Path(tempfile.mkdtemp(prefix="narrowspace-upload-")).resolve()
            return self._folder / f"upload-{next(self._count)}{suffix}"

    def _part_path(self, upload_name: str, part: str, parts: int) -> Path:
        """Where a part of an upload is written: a folder of its own, named as the user
        knows it (``bracket.stl``, ``bracket_lid.stl``), so that the scene zip keeps
        the names."""
        stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(re.split(r"[\\/]", upload_name)[-1]).stem)
        stem = stem.strip("._")[:40] or "mesh"
        if parts > 1:
            stem = f"{stem}_{re.sub(r'[^A-Za-z0-9_.-]+', '_', part).strip('._')[:40]}"
        folder = self._new_path("")
        folder.mkdir()
        return folder / f"{stem}.stl"

    def _folder_bytes(self) -> int:
        if self._folder is None:
            return 0
        return sum(p.stat().st_size for p in self._folder.rglob("*") if p.is_file())

    def shown_name(self, source: str) -> str | None:
        """What to call a mesh file in the panel: an uploaded part by the file it came
        from (the server's own file name means nothing to the user), else None."""
        return self._uploaded_as.get(source)

    def stop(self) -> None:
        """Remove the upload folder (the app is stopping)."""
        with self._lock:
            folder, self._folder = self._folder, None
        if folder is not None:
            shutil.rmtree(folder, ignore_errors=True)

    # --------------------------------------------------------------------- upload

    def refused(self, client: viser.ClientHandle | None, filename: str, why: str) -> None:
        """The server refused a transfer (:func:`app.ui.inbound.limit_uploads`): say so.
        Runs on viser's event loop, so it only queues a notification."""
        self.ctx.notify(client, "Upload refused", f"{_shown(filename)}: {why}")

    def accept(self, filename: str, content: bytes, client: viser.ClientHandle | None) -> bool:
        """An uploaded file: add its parts as obstacles, or say why not. Heavy work
        (reading, sectioning) happens before the app's lock is taken."""
        ctx = self.ctx
        title = "Mesh not loaded"
        shown = _shown(filename)
        suffix = self._screened(filename, content, client, title)
        if suffix is None:
            return False
        try:
            new, notes = self._obstacles(filename, content, suffix)
        except NarrowspaceError as e:
            ctx.notify(client, title, f"{shown}: {e}")
            return False
        with ctx.lock:
            if not ctx.edit(lambda d: d["obstacles"].extend(copy.deepcopy(new)), client):
                return False
            first = len(ctx.scene.obstacles) - len(new)
            ctx.select(first, client)
        parts = f"{len(new)} part{'s' if len(new) != 1 else ''}"
        ctx.notify(
            client,
            "Mesh loaded",
            f"{shown}: {parts} added as obstacles ({', '.join(o['name'] for o in new)})"
            + "".join(f"; {n}" for n in notes),
            "blue",
        )
        return True

    def _screened(
        self, filename: str, content: bytes, client: viser.ClientHandle | None, title: str
    ) -> str | None:
        """The file's suffix when its size, type and the folder's room allow it, else
        None after a notification saying which limit it breaks."""
        shown = _shown(filename)
        suffix = Path(re.split(r"[\\/]", filename)[-1]).suffix.lower()
        why = None
        if len(content) > MAX_UPLOAD_BYTES:
            why = f"{shown} is {len(content):,} bytes, at most {MAX_UPLOAD_BYTES:,}"
        elif suffix not in MESH_SUFFIXES:
            why = f"{shown} is not a mesh file ({', '.join(MESH_SUFFIXES)})"
        elif self._folder_bytes() + len(content) > MAX_FOLDER_BYTES:
            why = f"the app holds {MAX_FOLDER_BYTES:,} bytes of uploads already; restart it to upload more"
        if why is not None:
            self.ctx.notify(client, title, why)
            return None
        return suffix

    def _read(self, filename: str, content: bytes, suffix: str) -> list[Any]:
        """The parts of an uploaded file, written to the folder under the server's own
        name first; raises NarrowspaceError (naming it as uploaded) or for too many
        triangles."""
        from app.tools.cad_parts import read_parts

        path = self._new_path(suffix)
        path.write_bytes(content)
        try:
            parts = read_parts(path)
        except NarrowspaceError as e:
            # Its message names the file by the server's path: name it as uploaded.
            raise NarrowspaceError(str(e).replace(f"{path}: ", "")) from None
        triangles = sum(len(q.faces) for q in parts)
        if triangles > MAX_UPLOAD_TRIANGLES:
            raise NarrowspaceError(f"has {triangles:,} triangles, at most {MAX_UPLOAD_TRIANGLES:,}")
        return parts

    def accept_part(self, filename: str, content: bytes, client: viser.ClientHandle | None) -> bool:
        """The Payload folder's *Load part*: the file (its parts joined into one solid,
        millimetres guessed as for Load mesh) becomes the part the cup holds, or a
        notification says why not. The edit path refuses a part larger than the plane
        (``payload.mesh``), one that collides at the start, and so on."""
        ctx = self.ctx
        title = "Part not loaded"
        shown = _shown(filename)
        suffix = self._screened(filename, content, client, title)
        if suffix is None:
            return False
        try:
            entry, note = self._part_entry(filename, content, suffix)
        except NarrowspaceError as e:
            ctx.notify(client, title, f"{shown}: {e}")
            return False

        def mutate(d: dict[str, Any]) -> None:
            pd = d.get("payload")
            old: dict[str, Any] = pd if isinstance(pd, dict) else {}
            name = old.get("name", DEFAULT_NAME)
            d["payload"] = {"name": name, **entry, "held": old.get("held", True)}

        with ctx.lock:
            if not ctx.edit(mutate, client):
                return False
            payload = ctx.scene.payload
        words = payload.words() if payload is not None else "the part"
        ctx.notify(client, "Part loaded", f"{shown}: {words}, under the cup; {note}", "blue")
        return True

    def _part_entry(self, filename: str, content: bytes, suffix: str) -> tuple[dict[str, Any], str]:
        """The ``payload:`` keys of an uploaded part and a note on its unit. The part is
        held by its top: turned over (roll 180°, the cup frame's z points down) and moved
        so that its bounding box's top face lies on the cup face, centred on the axis."""
        import trimesh

        from app.tools.cad_parts import guess_scale, reach_m, units_note

        parts = self._read(filename, content, suffix)
        arm = self.ctx.planner.robot
        scale = guess_scale(parts, reach_m(arm))
        joined = trimesh.util.concatenate(
            [trimesh.Trimesh(q.vertices, q.faces, process=False) for q in parts]
        )
        part_path = self._part_path(filename, "", 1)
        joined.export(part_path)
        self._uploaded_as[str(part_path)] = f"the upload {_shown(filename)}"
        v = np.concatenate([np.asarray(q.vertices, dtype=np.float64) for q in parts]) * scale
        lo, hi = v.min(axis=0), v.max(axis=0)
        xyz = [-(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[2]]
        entry: dict[str, Any] = {
            "mesh": str(part_path),
            "scale": scale,
            "pose": {"xyz": [round(float(c), 9) for c in xyz], "rpy": [float(np.pi), 0.0, 0.0]},
        }
        return entry, units_note(parts, scale, reach_m(arm), "payload.scale: {}")

    def _obstacles(
        self, filename: str, content: bytes, suffix: str
    ) -> tuple[list[dict[str, Any]], list[str]]:
        """The obstacle entries of an uploaded file's parts that meet the plane and the
        arm's slab, and notes: the unit read, a placement, the parts left out. A file
        none of whose parts meets the plane where the file has them (a CAD part at its
        own origin) is placed in the working area as a whole (the handle moves it from
        there). Raises NarrowspaceError."""
        import trimesh

        from app.tools.cad_parts import guess_scale, place_front, reach_m, units_note

        ctx = self.ctx
        parts = self._read(filename, content, suffix)
        arm = ctx.planner.robot
        scale = guess_scale(parts, reach_m(arm))
        with ctx.lock:
            scene, doc = ctx.scene, copy.deepcopy(ctx.doc)
        files = []
        for q in parts:
            part_path = self._part_path(filename, q.name, len(parts))
            trimesh.Trimesh(q.vertices, q.faces, process=False).export(part_path)
            files.append(part_path)
        notes = [units_note(parts, scale, reach_m(arm), "scale: {} in the exported scene")]
        new, outside, off_slab = self._entries(filename, parts, files, scale, scene, None)
        if not new:
            v = np.concatenate([q.vertices for q in parts]) * scale
            placement, placed = place_front(v, arm, scene.plane_y_m)
            placement = _onto_plane(placement, v, scene)
            new, outside, off_slab = self._entries(filename, parts, files, scale, scene, placement)
            if new:
                notes.append(f"placed in the working area (moved {_mm(placement.moved_m)})")
        slab = ctx.planner.slab(scene)
        if outside:
            notes.append(f"{len(outside)} part(s) lie outside the working plane and were left out")
        if off_slab:
            notes.append(
                f"{len(off_slab)} part(s) miss the carry arm's slab y [{slab[0]:.3f}, "
                f"{slab[1]:.3f}] m and were left out"
            )
        if not new:
            (x0, x1), (z0, z1) = scene.grid.x_range, scene.grid.z_range
            unit = "millimetres" if scale != 1.0 else "metres"
            raise NarrowspaceError(
                f"no part (read in {unit}) meets the working plane x [{x0:g}, {x1:g}], "
                f"z [{z0:g}, {z1:g}] m within the arm's slab y [{slab[0]:.3f}, {slab[1]:.3f}] m"
            )
        # Section the new parts now, outside the app's lock: the edit then finds the
        # geometry in the planner's cache (its key ignores names and weights).
        doc["obstacles"] = [*doc.get("obstacles", []), *new]
        with contextlib.suppress(SceneError):
            ctx.planner.geometry(
                parse_scene(doc, source=scene.source, mesh_roots=self.mesh_roots())
            )
        return new, notes

    def _entries(
        self,
        filename: str,
        parts: list[Any],
        files: list[Path],
        scale: float,
        scene: Scene,
        placement: Any,
    ) -> tuple[list[dict[str, Any]], list[str], list[str]]:
        """(entries of the parts that meet the plane within the slab, names of those
        outside the plane, names of those off the slab), posed by ``placement``."""
        slab = self.ctx.planner.slab(scene)
        (x0, x1), (z0, z1) = scene.grid.x_range, scene.grid.z_range
        taken = {o.name for o in scene.obstacles}
        pose = (
            {}
            if placement is None
            else {"xyz": [round(c, 6) for c in placement.xyz_m], "rpy": [0.0, 0.0, 0.0]}
        )
        new: list[dict[str, Any]] = []
        outside: list[str] = []
        off_slab: list[str] = []
        for q, part_path in zip(parts, files, strict=True):
            try:
                xyz = (0.0, 0.0, 0.0) if placement is None else tuple(pose["xyz"])
                shape = read_mesh(str(part_path), scale, xyz)  # type: ignore[arg-type]
            except ValueError as e:
                raise NarrowspaceError(f"part {q.name!r}: {e}") from None
            lo, hi = shape.vertices_m.min(axis=0), shape.vertices_m.max(axis=0)
            if hi[0] <= x0 or lo[0] >= x1 or hi[2] <= z0 or lo[2] >= z1:
                outside.append(q.name)
            elif hi[1] < slab[0] or lo[1] > slab[1] or footprint(shape, slab).empty:
                off_slab.append(q.name)  # (its box may reach the slab, its faces not)
            else:
                entry: dict[str, Any] = {
                    "name": obstacle_name(filename, q.name, len(parts), taken),
                    "mesh": str(part_path),
                    "weight": 1.0,
                }
                part = f", {q.name}" if len(parts) > 1 else ""
                self._uploaded_as[str(part_path)] = f"the upload {_shown(filename)}{part}"
                if scale != 1.0:
                    entry["scale"] = scale
                if pose:
                    entry["pose"] = copy.deepcopy(pose)
                new.append(entry)
        return new, outside, off_slab


def _onto_plane(placement: Any, vertices_m: np.ndarray, scene: Scene) -> Any:
    """The placement moved further, if needed, so that the parts' x-z box lies inside
    the scene's plane (a plane that is not where the built-in box stands)."""
    from app.tools.cad_parts import Placement

    v = placement.apply(vertices_m)
    lo, hi = v.min(axis=0), v.max(axis=0)
    shift = np.zeros(3)
    for k, (a, b) in ((0, scene.grid.x_range), (2, scene.grid.z_range)):
        if lo[k] < a or hi[k] - lo[k] > b - a:
            shift[k] = a - lo[k]  # wider than the plane: from its near edge
        elif hi[k] > b:
            shift[k] = b - hi[k]
    x, y, z = (float(c) for c in np.asarray(placement.xyz_m) + shift)
    before = (vertices_m.min(axis=0) + vertices_m.max(axis=0)) / 2
    after = (lo + hi) / 2 + shift
    return Placement((x, y, z), placement.rpy_rad, float(np.linalg.norm(after - before)))


def _mm(d_m: float) -> str:
    return f"{d_m * 1000:,.0f} mm"


def _shown(filename: str) -> str:
    """An uploaded file's name as shown in a message (quoted, at most 60 characters)."""
    name = re.split(r"[\\/]", filename)[-1]
    return repr(name if len(name) <= 60 else name[:57] + "...")
