"""Obstacle shapes: rectangles, polygons and CAD meshes, each a kind with its behaviour.

A scene writes each obstacle as one shape (:class:`RectShape`, :class:`PolygonShape`,
:class:`MeshShape`). Each kind knows its scene-file keys, its extent along the rail, its
section over the carry arm's slab (the y range the arm's collision geometry occupies)
as a :class:`Footprint` of convex pieces, its 3-D solid and how the editor moves it
(the contract is :class:`~app.scene.shapes.kind.ShapeKind`). Rasterization, the cost
field, the in-plane collision model, the 3-D certificate and the drawing take
footprints and solids; nothing downstream asks which kind of shape it was.

A new kind is one module here deriving from ``ShapeKind`` plus one entry in
:data:`SHAPE_KINDS` and :data:`Shape`, and its ``ShapeUi`` in ``app.ui.kinds.KINDS`` for
the browser app.

Coordinates: the working plane is world x-z; y runs along the rail. Polygons are
``[x, z]`` in metres; meshes are posed in the world frame (the robot's base frame).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from app.scene.shapes.footprint import Footprint, rasterize
from app.scene.shapes.kind import (
    Y_UNBOUNDED_M,
    BoxSolid,
    ConvexSolid,
    MeshSolid,
    ShapeContext,
    ShapeKind,
    Solid,
)
from app.scene.shapes.mesh import (
    MAX_MESH_BYTES,
    MeshShape,
    _read_mesh,
    pose_mesh,
    read_mesh,
    rpy_matrix,
)
from app.scene.shapes.pieces import convex_pieces, convex_pieces_of, polygon_problem
from app.scene.shapes.polygon import PolygonShape
from app.scene.shapes.rect import RectShape
from app.scene.shapes.sections import mesh_section

Shape = RectShape | PolygonShape | MeshShape

SHAPE_KINDS: dict[str, type[Shape]] = {k.kind: k for k in (RectShape, PolygonShape, MeshShape)}
"""Every kind by the scene-file key that names it, in the order messages list them."""


def kind_of_entry(entry: Mapping[str, Any]) -> type[Shape] | None:
    """The kind of an obstacle's document entry (by its kind key), or None."""
    return next((k for name, k in SHAPE_KINDS.items() if name in entry), None)


def y_range(shape: Shape) -> tuple[float, float]:
    """The shape's own extent along the rail (metres): :meth:`ShapeKind.y_range`."""
    return shape.y_range()


def footprint(shape: Shape, slab_m: tuple[float, float]) -> Footprint:
    """The section of a shape over the slab: :meth:`ShapeKind.footprint`."""
    return shape.footprint(slab_m)


__all__ = [
    "MAX_MESH_BYTES",
    "SHAPE_KINDS",
    "Y_UNBOUNDED_M",
    "BoxSolid",
    "ConvexSolid",
    "Footprint",
    "MeshShape",
    "MeshSolid",
    "PolygonShape",
    "RectShape",
    "Shape",
    "ShapeContext",
    "ShapeKind",
    "Solid",
    "_read_mesh",
    "convex_pieces",
    "convex_pieces_of",
    "footprint",
    "kind_of_entry",
    "mesh_section",
    "polygon_problem",
    "pose_mesh",
    "rasterize",
    "read_mesh",
    "rpy_matrix",
    "y_range",
]
