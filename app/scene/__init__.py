"""Scenes: the planning problem as a validated, frozen :class:`Scene`.

The wing's modules, lowest first: :mod:`~app.scene.grid` (metres <-> cells),
:mod:`~app.scene.shapes` (obstacle kinds and their footprints),
:mod:`~app.scene.checks` (value checks), :mod:`~app.scene.fields` (a field declares its
scene-file key), the sections :mod:`~app.scene.payload`, :mod:`~app.scene.weld` (seams)
and :mod:`~app.scene.task` (steps), :mod:`~app.scene.model` (the Scene and its plain
sections), :mod:`~app.scene.parse` (mapping -> Scene),
:mod:`~app.scene.files` (files, built-in scenes, overrides) and :mod:`~app.scene.dump`
(Scene -> YAML). Callers import from here. The schema is documented in docs/scene-format.md.
"""

from __future__ import annotations

from app.scene.dump import dump_scene, scene_to_dict, shape_to_dict
from app.scene.files import (
    apply_overrides,
    builtin_scene_path,
    builtin_scenes,
    default_scene_path,
    load_scene,
    parse_scene_text,
    read_scene_document,
    scene_search,
    scene_summary,
)
from app.scene.model import (
    COMBINES,
    CONNECTIVITIES,
    DEFAULT_RINGS,
    DEFAULT_SCENE,
    MAX_CELLS,
    MAX_SCENE_BYTES,
    METHODS,
    WEIGHTINGS,
    CostSpec,
    Endpoint,
    Obstacle,
    Scene,
    SearchSpec,
    TrajectorySpec,
    base_dir_of,
)
from app.scene.parse import parse_scene
from app.scene.task import TaskStep
from app.scene.weld import Seam, Weld

__all__ = [
    "COMBINES",
    "CONNECTIVITIES",
    "DEFAULT_RINGS",
    "DEFAULT_SCENE",
    "MAX_CELLS",
    "MAX_SCENE_BYTES",
    "METHODS",
    "WEIGHTINGS",
    "CostSpec",
    "Endpoint",
    "Obstacle",
    "Scene",
    "SearchSpec",
    "Seam",
    "TaskStep",
    "TrajectorySpec",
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
