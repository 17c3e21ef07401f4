"""A scene zip (what the browser's Export scene gives for a scene with meshes) opened
for ``narrowspace plan`` and ``serve``: unpacked into a private temporary folder, the
scene YAML's path returned.

The zip holds one scene YAML at its top and the mesh files it names relative to itself
(``meshes/...``). Only plain relative member names are taken (no ``..``, no absolute
path, no link), and the sizes are capped before a byte is written, so that a zip from
elsewhere cannot write outside its folder or fill the disk. The folder is removed when
the process exits.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
import zipfile
from pathlib import Path, PurePosixPath

from app.errors import SceneError

MAX_ZIP_BYTES = 200_000_000
"""Most bytes a scene zip may unpack to (its meshes are at most 50 MB each)."""
MAX_ZIP_MEMBERS = 1000
"""Most files a scene zip may hold."""
_YAML = (".yaml", ".yml")


def is_scene_zip(path: str | Path) -> bool:
    """True for a file that is a zip archive (by its bytes, whatever its name)."""
    p = Path(path)
    return p.is_file() and zipfile.is_zipfile(p)


def unpack_scene_zip(path: str | Path) -> Path:
    """Unpack a scene zip; the path of its scene YAML. Raises SceneError naming what is
    wrong with the zip (no scene in it, two scenes, a member outside its folder, too
    large)."""
    p = Path(path)
    try:
        with zipfile.ZipFile(p) as z:
            infos = [i for i in z.infolist() if not i.is_dir()]
            _check_members(p, infos)
            scenes = [i for i in infos if PurePosixPath(i.filename).suffix.lower() in _YAML
                      and len(PurePosixPath(i.filename).parts) == 1]  # fmt: skip
            if len(scenes) != 1:
                names = ", ".join(i.filename for i in scenes) or "none"
                raise SceneError(
                    "", f"{p}: a scene zip holds one scene YAML at its top, this one {names}"
                )
            folder = Path(tempfile.mkdtemp(prefix="narrowspace-zip-"))
            atexit.register(shutil.rmtree, folder, ignore_errors=True)
            for info in infos:
                target = folder.joinpath(*PurePosixPath(info.filename).parts)
                target.parent.mkdir(parents=True, exist_ok=True)
                with z.open(info) as src, open(target, "wb") as dst:
                    _copy_capped(src, dst, info.file_size, p, info.filename)
    except zipfile.BadZipFile as e:
        raise SceneError("", f"{p}: not a readable zip ({e})") from None
    except OSError as e:
        raise SceneError("", f"{p}: cannot be unpacked: {e.strerror or e}") from None
    return folder / scenes[0].filename


def _check_members(p: Path, infos: list[zipfile.ZipInfo]) -> None:
    if len(infos) > MAX_ZIP_MEMBERS:
        raise SceneError("", f"{p}: holds {len(infos):,} files, at most {MAX_ZIP_MEMBERS:,}")
    total = sum(i.file_size for i in infos)
    if total > MAX_ZIP_BYTES:
        raise SceneError("", f"{p}: unpacks to {total:,} bytes, at most {MAX_ZIP_BYTES:,}")
    for i in infos:
        name = PurePosixPath(i.filename.replace("\\", "/"))
        link = (i.external_attr >> 16) & 0o170000 == 0o120000
        if name.is_absolute() or ".." in name.parts or ":" in i.filename or link:
            raise SceneError(
                "", f"{p}: member {i.filename!r} is not a plain path inside the zip; refused"
            )


def _copy_capped(src, dst, declared: int, p: Path, name: str) -> None:
    """Copy at most the size the zip declares for the member (a lying header stops)."""
    left = declared
    while chunk := src.read(1 << 20):
        left -= len(chunk)
        if left < 0:
            raise SceneError("", f"{p}: member {name!r} is larger than the zip says; refused")
        dst.write(chunk)
