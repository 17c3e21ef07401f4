"""``polygon: [[x, z], ...]``: a simple polygon in the plane, a prism in 3-D."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.errors import SceneError
from app.scene import checks
from app.scene.shapes.kind import Prism
from app.scene.shapes.pieces import convex_pieces, polygon_problem


@dataclass(frozen=True)
class PolygonShape(Prism):
    """``polygon: [[x, z], ...]`` (a simple polygon) with an optional ``depth``."""

    kind = "polygon"
    yaml_keys = ("polygon", "depth")
    hint = "polygon: [[x, z], ...]"

    vertices_m: tuple[tuple[float, float], ...]
    """Vertices in the working plane as written (either orientation, not closed)."""
    depth_m: tuple[float, float] | None = None

    @classmethod
    def _parse_outline(
        cls, value: object, where: str, depth: tuple[float, float] | None
    ) -> PolygonShape:
        if not isinstance(value, list) or len(value) < 3:
            raise SceneError(
                where, f"must be a list of at least 3 [x, z] points, got {checks.show(value)}"
            )
        pts = tuple(checks.pair(v, f"{where}[{k}]") for k, v in enumerate(value))
        problem = polygon_problem(np.array(pts))
        if problem:
            raise SceneError(where, problem)
        return PolygonShape(pts, depth)

    def _outline_yaml(self) -> Any:
        return [list(v) for v in self.vertices_m]

    @classmethod
    def move_entry(
        cls, entry: dict[str, Any], dx_m: float, dz_m: float, snap: Callable[[float], float]
    ) -> None:
        entry["polygon"] = [
            [snap(float(x) + dx_m), snap(float(z) + dz_m)] for x, z in entry["polygon"]
        ]

    def xz_bounds(self) -> tuple[float, float, float, float]:
        v = np.asarray(self.vertices_m, dtype=np.float64)
        return (
            float(v[:, 0].min()),
            float(v[:, 1].min()),
            float(v[:, 0].max()),
            float(v[:, 1].max()),
        )

    def _pieces(self) -> tuple[tuple[np.ndarray, bool], ...]:
        return tuple((p, False) for p in convex_pieces(np.asarray(self.vertices_m, dtype=float)))
