"""The upload room: a mesh file from the browser becomes mesh obstacles of the scene.

The Editor folder's *Load mesh* button sends a file. The server caps the transfer at
:data:`MAX_UPLOAD_BYTES` (:func:`app.ui.security.limit_uploads` refuses a larger one at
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
from app.scene.shapes import MeshShape, footprint, read_mesh

if TYPE_CHECKING:
    import viser

    from app.ui.app import NarrowspaceApp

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


class Upload:
    """The Load mesh button's work, and the folder the uploaded parts live in."""

    def __init__(self, app: NarrowspaceApp) -> None:
        self.app = app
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
            if isinstance(o.shape, MeshShape) and o.shape.source != "inline":
                roots.add(Path(o.shape.source).resolve().parent)
        self._scene_roots = tuple(sorted(roots))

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
        """The server refused a transfer (:func:`app.ui.security.limit_uploads`): say so.
        Runs on viser's event loop, so it only queues a notification."""
        self.app.notify(client, "Upload refused", f"{_shown(filename)}: {why}")

    def accept(self, filename: str, content: bytes, client: viser.ClientHandle | None) -> bool:
        """An uploaded file: add its parts as obstacles, or say why not. Heavy work
        (reading, sectioning) happens before the app's lock is taken."""
        app = self.app
        title = "Mesh not loaded"
        shown = _shown(filename)
        suffix = Path(re.split(r"[\\/]", filename)[-1]).suffix.lower()
        if len(content) > MAX_UPLOAD_BYTES:
            app.notify(
                client, title, f"{shown} is {len(content):,} bytes, at most {MAX_UPLOAD_BYTES:,}"
            )
            return False
        if suffix not in MESH_SUFFIXES:
            app.notify(client, title, f"{shown} is not a mesh file ({', '.join(MESH_SUFFIXES)})")
            return False
        if self._folder_bytes() + len(content) > MAX_FOLDER_BYTES:
            app.notify(
                client,
                title,
                f"the app holds {MAX_FOLDER_BYTES:,} bytes of uploads already; restart it to upload more",
            )
            return False
        try:
            new, notes = self._obstacles(filename, content, suffix)
        except NarrowspaceError as e:
            app.notify(client, title, f"{shown}: {e}")
            return False
        with app._lock:
            if not app.edit(lambda d: d["obstacles"].extend(copy.deepcopy(new)), client):
                return False
            first = len(app.scene.obstacles) - len(new)
            app.editor.select(first, client)
        parts = f"{len(new)} part{'s' if len(new) != 1 else ''}"
        app.notify(
            client,
            "Mesh loaded",
            f"{shown}: {parts} added as obstacles ({', '.join(o['name'] for o in new)})"
            + "".join(f"; {n}" for n in notes),
            "blue",
        )
        return True

    def _obstacles(
        self, filename: str, content: bytes, suffix: str
    ) -> tuple[list[dict[str, Any]], list[str]]:
        """The obstacle entries of an uploaded file's parts that meet the plane and the
        arm's slab, and notes: the unit read, a placement, the parts left out. A file
        none of whose parts meets the plane where the file has them (a CAD part at its
        own origin) is placed in the working area as a whole (the handle moves it from
        there). Raises NarrowspaceError."""
        import trimesh

        from app.tools.cad_parts import guess_scale, place_front, reach_m, read_parts, units_note

        app = self.app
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
        arm = app.planner.robot
        scale = guess_scale(parts, reach_m(arm))
        with app._lock:
            scene, doc = app.scene, copy.deepcopy(app.doc)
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
        slab = app.planner.slab(scene)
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
            app.planner.geometry(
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
        slab = self.app.planner.slab(scene)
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
