"""Scene files into scenes: :func:`load_scene` is the one call that turns a file (and
``key.path=value`` overrides) into a validated :class:`~app.scene.model.Scene`.
Reading the file itself and the built-in scenes are :mod:`app.scene.library`.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from app.errors import SceneError
from app.scene.library import default_scene_path, read_scene_document
from app.scene.model import Scene
from app.scene.parse import parse_scene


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
