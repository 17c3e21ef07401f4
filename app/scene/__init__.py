"""Scenes: the planning problem as a validated, frozen :class:`Scene`.

The wing's modules, lowest first: :mod:`~app.scene.grid` (metres <-> cells),
:mod:`~app.scene.shapes` (obstacle kinds and their footprints),
:mod:`~app.scene.checks` (value checks), :mod:`~app.scene.fields` (a field declares its
scene-file key), :mod:`~app.scene.settings` (the plain ``search`` and ``trajectory``
sections), the sections :mod:`~app.scene.payload`, :mod:`~app.scene.weld` (seams) and
:mod:`~app.scene.task` (steps), :mod:`~app.scene.model` (the Scene),
:mod:`~app.scene.parse` (mapping -> Scene), :mod:`~app.scene.library` (scene files as
documents, the built-in scenes), :mod:`~app.scene.files` (files -> scenes, overrides)
and :mod:`~app.scene.dump` (Scene -> YAML). Callers import from here. The schema is
documented in docs/scene-format.md.

The names are imported on first use (PEP 562), so that listing the built-in scenes
(:mod:`~app.scene.library`, :mod:`~app.scene.settings`) loads no numerical module.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from app.scene.dump import (
        dump_scene,
        scene_to_dict,
        shape_to_dict,
    )
    from app.scene.files import (
        apply_overrides,
        load_scene,
    )
    from app.scene.library import (
        DEFAULT_SCENE,
        MAX_SCENE_BYTES,
        builtin_scene_path,
        builtin_scenes,
        default_scene_path,
        parse_scene_text,
        read_scene_document,
        scene_search,
        scene_summary,
    )
    from app.scene.model import (
        COMBINES,
        DEFAULT_RINGS,
        MAX_CELLS,
        METHODS,
        WEIGHTINGS,
        CostSpec,
        Endpoint,
        Obstacle,
        Scene,
        base_dir_of,
    )
    from app.scene.parse import (
        parse_scene,
    )
    from app.scene.settings import (
        CONNECTIVITIES,
        SearchSpec,
        TrajectorySpec,
    )
    from app.scene.task import (
        TaskStep,
    )
    from app.scene.weld import (
        Seam,
        Weld,
    )

_WHERE = {
    "dump_scene": "app.scene.dump",
    "scene_to_dict": "app.scene.dump",
    "shape_to_dict": "app.scene.dump",
    "apply_overrides": "app.scene.files",
    "load_scene": "app.scene.files",
    "DEFAULT_SCENE": "app.scene.library",
    "MAX_SCENE_BYTES": "app.scene.library",
    "builtin_scene_path": "app.scene.library",
    "builtin_scenes": "app.scene.library",
    "default_scene_path": "app.scene.library",
    "parse_scene_text": "app.scene.library",
    "read_scene_document": "app.scene.library",
    "scene_search": "app.scene.library",
    "scene_summary": "app.scene.library",
    "COMBINES": "app.scene.model",
    "CostSpec": "app.scene.model",
    "DEFAULT_RINGS": "app.scene.model",
    "Endpoint": "app.scene.model",
    "MAX_CELLS": "app.scene.model",
    "METHODS": "app.scene.model",
    "Obstacle": "app.scene.model",
    "Scene": "app.scene.model",
    "WEIGHTINGS": "app.scene.model",
    "base_dir_of": "app.scene.model",
    "CONNECTIVITIES": "app.scene.settings",
    "SearchSpec": "app.scene.settings",
    "TrajectorySpec": "app.scene.settings",
    "parse_scene": "app.scene.parse",
    "TaskStep": "app.scene.task",
    "Seam": "app.scene.weld",
    "Weld": "app.scene.weld",
}

__all__ = [
    "COMBINES",
    "CONNECTIVITIES",
    "CostSpec",
    "DEFAULT_RINGS",
    "DEFAULT_SCENE",
    "Endpoint",
    "MAX_CELLS",
    "MAX_SCENE_BYTES",
    "METHODS",
    "Obstacle",
    "Scene",
    "Seam",
    "SearchSpec",
    "TaskStep",
    "TrajectorySpec",
    "WEIGHTINGS",
    "Weld",
    "apply_overrides",
    "base_dir_of",
    "builtin_scene_path",
    "builtin_scenes",
    "default_scene_path",
    "dump_scene",
    "load_scene",
    "parse_scene",
    "parse_scene_text",
    "read_scene_document",
    "scene_search",
    "scene_summary",
    "scene_to_dict",
    "shape_to_dict",
]


def __getattr__(name: str) -> Any:
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module 'app.scene' has no attribute {name!r}")
    value = getattr(importlib.import_module(where), name)
    globals()[name] = value  # the next lookup is a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_WHERE])
