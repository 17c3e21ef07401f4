"""Scene files: reading them (size-limited safe YAML), the built-in scenes, overrides.

:func:`load_scene` is the one call that turns a file (and ``key.path=value``
overrides) into a validated :class:`~app.scene.model.Scene`.
"""

from __future__ import annotations

import copy
import importlib.resources
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from app.errors import SceneError
from app.scene import checks
from app.scene.model import DEFAULT_SCENE, MAX_SCENE_BYTES, Scene, SearchSpec
from app.scene.parse import TOP_KEYS, parse_scene, parse_search


def builtin_scenes() -> dict[str, str]:
    """Name (file stem) -> path of every scene shipped with the package."""
    root = importlib.resources.files("app.scenes")
    out = {}
    for entry in sorted(root.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".yaml"):
            out[entry.name[: -len(".yaml")]] = str(entry)
    return out


def scene_summary(path: str | Path) -> str:
    """The one-line description of a scene file: its first comment line ("" if none)."""
    try:
        with open(path, encoding="utf-8") as f:
            first = f.readline(1000)
    except OSError:
        return ""
    return first[1:].strip() if first.startswith("#") else ""


def scene_search(path: str | Path) -> SearchSpec:
    """A scene file's ``search`` keys, validated, without reading its mesh files (the
    scene list needs no trimesh)."""
    return parse_search(read_scene_document(path))


def builtin_scene_path(name: str) -> str | None:
    """The path of a built-in scene given by name (``product_box``, ``product-box`` or
    ``product_box.yaml``), or None when there is no such built-in scene."""
    key = name.removesuffix(".yaml").replace("-", "_")
    return builtin_scenes().get(key)


def default_scene_path() -> str:
    return str(importlib.resources.files("app.scenes").joinpath(DEFAULT_SCENE))


def read_scene_document(path: str | Path | None = None) -> dict[str, Any]:
    """Read a scene file into a plain mapping (not yet validated)."""
    p = Path(default_scene_path() if path is None else path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise SceneError("", f"scene file {str(p)!r} does not exist") from None
    except OSError as e:
        raise SceneError("", f"scene file {str(p)!r} cannot be read: {e.strerror}") from None
    return parse_scene_text(data, source=str(p))


def parse_scene_text(data: bytes | str, source: str = "<scene>") -> dict[str, Any]:
    """YAML text -> mapping, with safe_load only and a size limit."""
    if len(data) > MAX_SCENE_BYTES:
        raise SceneError(
            "", f"{source}: scene file is {len(data)} bytes, at most {MAX_SCENE_BYTES}"
        )
    try:
        doc = yaml.safe_load(data)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or "invalid YAML"
        raise SceneError("", f"{source}: not valid YAML{where}: {problem}") from None
    if doc is None:
        raise SceneError(
            "", f"{source}: the scene file is empty; expected a mapping with keys {TOP_KEYS}"
        )
    if not isinstance(doc, dict):
        raise SceneError(
            "", f"{source}: a scene must be a YAML mapping, got {checks.type_name(doc)}"
        )
    return doc


def load_scene(path: str | Path | None = None, overrides: Sequence[str] = ()) -> Scene:
    """Load, override (``key.path=value``), and validate a scene file.

    ``path=None`` loads the built-in default scene (``scenes/product_box.yaml``).
    """
    doc = read_scene_document(path)
    source = str(path) if path is not None else default_scene_path()
    doc = apply_overrides(doc, overrides)
    return parse_scene(doc, source=source)


# ------------------------------------------------------------------------ overrides

_PATH_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def _split_key_path(key: str) -> list[str | int]:
    parts: list[str | int] = []
    pos = 0
    for chunk in key.split("."):
        if not chunk:
            raise SceneError(key, "empty component in key path (use e.g. obstacles[1].weight)")
        pos = 0
        while pos < len(chunk):
            m = _PATH_TOKEN.match(chunk, pos)
            if m is None:
                raise SceneError(key, "malformed key path (use e.g. obstacles[1].weight)")
            parts.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
            pos = m.end()
    return parts


def apply_overrides(doc: Mapping[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """Return a copy of ``doc`` with each ``key.path=value`` applied (value is YAML).

    Indices are 0-based as in the file: ``obstacles[0]`` is the first obstacle.
    """
    out: dict[str, Any] = copy.deepcopy(dict(doc))
    for item in overrides:
        if "=" not in item:
            raise SceneError(item, "an override must look like key.path=value, e.g. grid=[40,40]")
        key, _, text = item.partition("=")
        key = key.strip()
        parts = _split_key_path(key)
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            raise SceneError(key, f"value {text!r} is not valid YAML") from None
        node: Any = out
        for depth, part in enumerate(parts[:-1]):
            here = _fmt_path(parts[: depth + 1])
            nxt = parts[depth + 1]
            if isinstance(part, int):
                if not isinstance(node, list) or part >= len(node):
                    n = len(node) if isinstance(node, list) else 0
                    raise SceneError(here, f"index out of range: the list has {n} entries")
                if not isinstance(node[part], (dict, list)):
                    node[part] = {} if isinstance(nxt, str) else []
                node = node[part]
            else:
                if not isinstance(node, dict):
                    raise SceneError(here, "cannot index into a non-mapping")
                if not isinstance(node.get(part), (dict, list)):
                    node[part] = {}
                node = node[part]
        last = parts[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or last >= len(node):
                n = len(node) if isinstance(node, list) else 0
                raise SceneError(_fmt_path(parts), f"index out of range: the list has {n} entries")
            node[last] = value
        else:
            if not isinstance(node, dict):
                raise SceneError(_fmt_path(parts), "cannot set a key on a non-mapping")
            node[last] = value
    return out


def _fmt_path(parts: Sequence[str | int]) -> str:
    s = ""
    for p in parts:
        s += f"[{p}]" if isinstance(p, int) else (f".{p}" if s else p)
    return s
