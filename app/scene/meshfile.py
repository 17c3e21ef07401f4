"""Is a file what its extension says? A cheap look at a mesh file's first bytes.

trimesh reads many wrong files as an empty mesh (a PNG renamed ``.stl`` loads as a
binary STL with no triangles), so "has no triangles" would name the wrong problem.
This looks at the bytes each format must start with (or, for a binary STL, the length
its header announces) before the file is parsed.
"""

from __future__ import annotations

import struct
from pathlib import Path

FORMATS = {".stl": "STL", ".obj": "OBJ", ".ply": "PLY", ".off": "OFF", ".glb": "GLB"}
"""The self-contained mesh formats the app and ``narrowspace import`` take."""

_KNOWN_OTHER = (
    (b"\x89PNG", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"GIF8", "a GIF image"),
    (b"%PDF", "a PDF document"),
    (b"PK\x03\x04", "a zip archive"),
    (b"\x1f\x8b", "a gzip archive"),
    (b"{", "JSON text"),
)


def format_problem(path: str | Path) -> str | None:
    """None when the file's first bytes fit its extension's format (or the extension is
    not one of :data:`FORMATS`, or the file is empty); else what is wrong, e.g. "is not
    an STL file (it looks like a PNG image)"."""
    p = Path(path)
    kind = FORMATS.get(p.suffix.lower())
    if kind is None:
        return None
    with open(p, "rb") as f:
        head = f.read(512)
    size = p.stat().st_size
    if not head.strip() or _fits(kind, head, size):
        return None  # an empty file is the parser's "has no triangles"
    what = next((name for magic, name in _KNOWN_OTHER if head.startswith(magic)), None)
    article = "a" if kind in ("PLY", "GLB") else "an"
    return f"is not {article} {kind} file" + (f" (it looks like {what})" if what else "")


def _fits(kind: str, head: bytes, size: int) -> bool:
    text = head.lstrip()
    if kind == "STL":
        if text[:5].lower() == b"solid" and size < 84:
            return True  # a short ASCII STL
        if size >= 84:
            # binary: 80-byte header, triangle count, 50 bytes a triangle (some exporters
            # pad the end); an ASCII STL starts with "solid"
            (n,) = struct.unpack("<I", head[80:84]) if len(head) >= 84 else (0,)
            if n > 0 and 84 + 50 * n <= size <= 84 + 50 * n + 512:
                return True
        return text[:5].lower() == b"solid"
    if kind == "GLB":
        return head[:4] == b"glTF"
    if kind == "PLY":
        return text[:3].lower() == b"ply"
    if kind == "OFF":
        first = text.split(b"\n", 1)[0].strip().upper()
        return first.endswith(b"OFF") or first[:1].isdigit()
    # OBJ is text: statements such as v, vn, f, o, g, mtllib, or comments
    if b"\x00" in head:
        return False
    try:
        lines = head.decode("utf-8", errors="strict").splitlines()
    except UnicodeDecodeError:
        lines = head.decode("latin-1").splitlines()
    words = [ln.split(None, 1)[0] for ln in lines[:-1] if ln.strip()]
    known = {"v", "vt", "vn", "vp", "f", "l", "p", "o", "g", "s", "usemtl", "mtllib"}
    return bool(words) and all(w.startswith("#") or w in known for w in words[:20])
