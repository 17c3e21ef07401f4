"""Scene files as documents: the built-in scenes, reading a file (size-limited safe
YAML) and what the scene list shows of each, with no numerical import (``narrowspace
scenes`` lists them in a few tenths of a second). Validating a whole scene is
:mod:`app.scene.files`.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path
from typing import Any

import yaml

from app.errors import SceneError
from app.scene import checks
from app.scene.fields import read_section
from app.scene.settings import SearchSpec

MAX_SCENE_BYTES = 1_000_000
DEFAULT_SCENE = "product_box.yaml"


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
    """A scene file's ``search`` keys, validated, without reading its mesh files or
    importing numpy (the scene list needs neither)."""
    return read_section(read_scene_document(path), "search", SearchSpec)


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
        from app.scene.parse import TOP_KEYS  # the whole model: only for this message

        raise SceneError(
            "", f"{source}: the scene file is empty; expected a mapping with keys {TOP_KEYS}"
        )
    if not isinstance(doc, dict):
        raise SceneError(
            "", f"{source}: a scene must be a YAML mapping, got {checks.type_name(doc)}"
        )
    return doc
