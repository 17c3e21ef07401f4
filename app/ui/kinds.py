"""What the browser app does with each kind of obstacle shape, in one table.

:data:`KINDS` maps a shape's kind (its scene-file key, ``shape.kind``) to its
:class:`ShapeUi`: its drawing (:mod:`app.ui.solids` makes the arrays), the Editor's line
about it, its handles in 3-D and its number boxes. What a shape knows itself (its extent
in the plane and along the rail, the files it names, how its entry moves) comes from the
shape (:class:`app.scene.shapes.ShapeKind`). A new kind of shape is one more
:class:`ShapeUi` and one line in :data:`KINDS`; nothing else in the UI asks which kind a
shape is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import numpy as np

from app.scene.shapes import Footprint, MeshShape, PolygonShape, RectShape, Shape, convex_pieces
from app.ui.edits import corner_points
from app.ui.solids import (
    Solid,
    box_edges,
    feature_edges,
    mesh_beyond,
    outline_segments,
    prism,
    prism_edges,
)

S = TypeVar("S")

UNBOUNDED_DRAW_M = 0.2
"""How far either side of the plane an obstacle written without ``depth`` is drawn (it
extends along the whole rail; drawing it so would fill the view)."""


@dataclass(frozen=True)
class ObstacleLook:
    """One obstacle's drawing (see :mod:`app.ui.solids`)."""

    box: Box | None
    """(lo, hi) corners of the box behind the plane (rectangles), or None."""
    solid: Solid | None
    """The triangles behind the plane (polygons, meshes), or None."""
    edges: np.ndarray
    """(k, 2, 3) float32 segments: the obstacle's edges over its whole extent."""
    outline: np.ndarray
    """(m, 2, 3) float32 segments: the footprint's outline at the height given."""


Box = tuple[tuple[float, float, float], tuple[float, float, float]]
Drawn = tuple["Box | None", "Solid | None", np.ndarray]
"""(box, solid, edges) of one shape (see :class:`ObstacleLook`)."""


class ShapeUi(Generic[S]):
    """One kind of shape in the browser app (the defaults suit a prism along the rail
    with an optional ``depth``: rectangles and polygons)."""

    has_rect_boxes = False
    """The Editor shows x min, z min, x max, z max boxes (and corner handles)."""
    has_depth = True
    """The Editor shows the depth along the rail (a mesh's extent is its own)."""

    def depth(self, shape: S) -> tuple[float, float] | None:
        """The ``depth: [ymin, ymax]`` written for the shape (None: unbounded, or a kind
        without one)."""
        return None

    def look(self, shape: S, ymin: float, ymax: float, cut: float) -> Drawn:
        """(box, solid, edges): solid beyond ``cut`` along y, edges over [ymin, ymax]."""
        raise NotImplementedError

    def describe(self, shape: S, mesh_name: str | None) -> str:
        """The Editor's line about the shape: what it is, how it moves."""
        raise NotImplementedError

    def corners(self, shape: S) -> list[tuple[float, float]]:
        """(x, z) of each resize handle (CORNERS order); none for most kinds."""
        return []


class RectUi(ShapeUi[RectShape]):
    has_rect_boxes = True

    def depth(self, shape: RectShape) -> tuple[float, float] | None:
        return shape.depth_m

    def look(self, shape: RectShape, ymin: float, ymax: float, cut: float) -> Drawn:
        xmin, zmin, xmax, zmax = shape.rect_m
        box = ((xmin, cut, zmin), (xmax, ymax, zmax)) if cut < ymax else None
        return box, None, box_edges((xmin, ymin, zmin), (xmax, ymax, zmax))

    def describe(self, shape: RectShape, mesh_name: str | None) -> str:
        x0, z0, x1, z1 = shape.rect_m
        return (
            f"rectangle {x1 - x0:.3f} × {z1 - z0:.3f} m: drag the arrows or square at its "
            "centre to move it, at a corner to resize it"
        )

    def corners(self, shape: RectShape) -> list[tuple[float, float]]:
        return corner_points(shape.rect_m)


class PolygonUi(ShapeUi[PolygonShape]):
    def depth(self, shape: PolygonShape) -> tuple[float, float] | None:
        return shape.depth_m

    def look(self, shape: PolygonShape, ymin: float, ymax: float, cut: float) -> Drawn:
        ring = np.asarray(shape.vertices_m, dtype=np.float64)
        solid = prism(convex_pieces(ring), ring, cut, ymax) if cut < ymax else None
        return None, solid, prism_edges(ring, ymin, ymax)

    def describe(self, shape: PolygonShape, mesh_name: str | None) -> str:
        return f"polygon of {len(shape.vertices_m)} vertices: drag its handle to move it"


class MeshUi(ShapeUi[MeshShape]):
    has_depth = False

    def look(self, shape: MeshShape, ymin: float, ymax: float, cut: float) -> Drawn:
        v = np.asarray(shape.vertices_m, dtype=np.float64)
        f = np.asarray(shape.faces, dtype=np.int64)
        return None, mesh_beyond(v, f, cut), feature_edges(v, f)

    def describe(self, shape: MeshShape, mesh_name: str | None) -> str:
        src = mesh_name or shape.source.replace("\\", "/").rsplit("/", 1)[-1]
        scale = f", scale {shape.scale:g}" if shape.scale != 1.0 else ""
        return f"mesh from {src}{scale}: drag its handle to move it (its pose.xyz)"


KINDS: dict[str, ShapeUi[Any]] = {"rect": RectUi(), "polygon": PolygonUi(), "mesh": MeshUi()}
"""Each shape kind's behaviour in the browser app, by its scene-file key."""


def kind(shape: Shape) -> ShapeUi[Any]:
    """The behaviour of a shape's kind."""
    return KINDS[shape.kind]


def xz_bounds(shape: Shape) -> tuple[float, float, float, float]:
    """(xmin, zmin, xmax, zmax) of a shape in the working plane's axes, metres."""
    return shape.xz_bounds()


def y_extent(shape: Shape, plane_y_m: float) -> tuple[float, float]:
    """The drawn extent along the rail (an unbounded depth is drawn near the plane)."""
    return shape.y_range((plane_y_m - UNBOUNDED_DRAW_M, plane_y_m + UNBOUNDED_DRAW_M))


def mesh_file(shape: Shape) -> str | None:
    """The mesh file a shape was read from (None: none, or an inline mesh)."""
    files = shape.source_files()
    return files[0] if files else None


def look_of(
    shape: Shape, footprint: Footprint | None, plane_y_m: float, y_cut_m: float, outline_y_m: float
) -> ObstacleLook:
    """The drawing of one shape: solid beyond ``y_cut_m`` (the plane, seen from -y),
    edges everywhere, the footprint outlined at ``outline_y_m``."""
    ymin, ymax = y_extent(shape, plane_y_m)
    cut = float(np.clip(y_cut_m, ymin, ymax))
    outline = outline_segments(footprint.pieces if footprint is not None else (), outline_y_m)
    box, solid, edges = kind(shape).look(shape, ymin, ymax, cut)
    return ObstacleLook(box, solid, edges, outline)


def anchor_of(shape: Shape, plane_y_m: float) -> tuple[float, float, float]:
    """Where an obstacle's name is shown: 1 cm above the top centre of its near face
    (the face towards the default camera, at the low end of its drawn depth)."""
    xmin, _, xmax, zmax = xz_bounds(shape)
    return ((xmin + xmax) / 2, y_extent(shape, plane_y_m)[0], zmax + 0.01)


def describe(shape: Shape, mesh_name: str | None = None) -> str:
    """The Editor's line about a shape (``mesh_name``: what to call a mesh's file,
    default its file name)."""
    return kind(shape).describe(shape, mesh_name)
