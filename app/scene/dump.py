"""Scene -> the YAML mapping (and text) that parses back to it, field by field."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import yaml

from app.scene.fields import yaml_fields
from app.scene.model import CostSpec, Endpoint, Obstacle, Scene
from app.scene.payload import Payload, payload_to_dict
from app.scene.shapes import Shape
from app.scene.task import task_to_list
from app.scene.weld import Weld, weld_to_dict


def scene_to_dict(scene: Scene, mesh_dir: Path | None = None) -> dict[str, Any]:
    """The YAML mapping of a scene; ``parse_scene(scene_to_dict(s))`` rebuilds ``s``.

    Mesh files are written relative to ``mesh_dir`` (default: the scene's own folder)
    when they lie inside it, else as absolute paths.
    """
    base = scene.base_dir if mesh_dir is None else mesh_dir
    doc: dict[str, Any] = {}
    for f in yaml_fields(Scene):
        name, value = f.metadata["yaml"], getattr(scene, f.name)
        if value is None or value == ():  # no payload, no task: the key is left out
            continue
        if isinstance(value, Weld):
            if value != Weld():  # no welding: the key is left out
                doc[name] = weld_to_dict(value)
        elif isinstance(value, Payload):
            doc[name] = payload_to_dict(value, base)
        elif f.name == "task":
            doc[name] = task_to_list(value)
        elif isinstance(value, Endpoint):
            doc[value.yaml_key(name)] = value.to_yaml()
        elif isinstance(value, tuple) and all(isinstance(o, Obstacle) for o in value):
            doc[name] = [obstacle_to_dict(o, base) for o in value]
        elif dataclasses.is_dataclass(value):
            doc[name] = fields_to_dict(value)
        else:
            _put(doc, name, f.metadata["dump"](value))
    return doc


def fields_to_dict(spec: object) -> dict[str, Any]:
    """The keys of a section (cost, search, trajectory): its plain fields in order, then
    the empirical key of a cost spec."""
    out: dict[str, Any] = {}
    for f in yaml_fields(type(spec)):
        if f.metadata["check"] is not None:
            out[f.metadata["yaml"]] = f.metadata["dump"](getattr(spec, f.name))
    if isinstance(spec, CostSpec):
        # one key for two fields: a grid, if given, replaces the rings
        if spec.empirical_grid is not None:
            out["empirical"] = {"grid": [list(r) for r in spec.empirical_grid]}
        elif spec.rings is not None:
            out["empirical"] = {"rings": list(spec.rings)}
    return out


def obstacle_to_dict(o: Obstacle, mesh_dir: Path) -> dict[str, Any]:
    """One obstacle's entry: its name, its shape's keys, its weight."""
    out: dict[str, Any] = {}
    for f in yaml_fields(Obstacle):
        value = getattr(o, f.name)
        if f.metadata["yaml"]:
            out[f.metadata["yaml"]] = f.metadata["dump"](value)
        else:  # the shape, in its kind's own keys
            out.update(shape_to_dict(value, mesh_dir))
    return out


def shape_to_dict(shape: Shape, mesh_dir: Path) -> dict[str, Any]:
    """The scene-file keys of one shape (``rect`` / ``polygon`` / ``mesh`` ...)."""
    return shape.to_yaml(mesh_dir)


def _put(doc: dict[str, Any], path: str, value: Any) -> None:
    """doc[a][b] = value for the dotted key ``a.b``."""
    *heads, last = path.split(".")
    for h in heads:
        doc = doc.setdefault(h, {})
    doc[last] = value


def dump_scene(scene: Scene, mesh_dir: Path | None = None) -> str:
    """Scene -> YAML text (block style, key order as in the README)."""
    return yaml.safe_dump(scene_to_dict(scene, mesh_dir), sort_keys=False, default_flow_style=None)
