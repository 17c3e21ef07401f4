"""``rect: [xmin, zmin, xmax, zmax]``: an axis-aligned rectangle, a box in 3-D."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.errors import SceneError
from app.scene import checks
from app.scene.shapes.kind import BoxSolid, Prism, Solid


@dataclass(frozen=True)
class RectShape(Prism):
    """``rect: [xmin, zmin, xmax, zmax]`` with an optional ``depth: [ymin, ymax]``."""

    kind = "rect"
    yaml_keys = ("rect", "depth")
    hint = "rect: [xmin, zmin, xmax, zmax]"

    rect_m: tuple[float, float, float, float]
    depth_m: tuple[float, float] | None = None
    """Extent along the rail, metres; None = unbounded (blocks at every plane)."""

    @classmethod
    def _parse_outline(
        cls, value: object, where: str, depth: tuple[float, float] | None
    ) -> RectShape:
        if not isinstance(value, list) or len(value) != 4:
            raise SceneError(where, f"must be [xmin, zmin, xmax, zmax], got {checks.show(value)}")
        rv = tuple(checks.number(v, f"{where}[{k}]") for k, v in enumerate(value))
        if not (rv[0] < rv[2] and rv[1] < rv[3]):
            raise SceneError(
                where, f"needs xmin < xmax and zmin < zmax, got {checks.show(list(rv))}"
            )
        return RectShape(rv, depth)  # type: ignore[arg-type]

    def _outline_yaml(self) -> Any:
        return list(self.rect_m)

    @classmethod
    def move_entry(
        cls, entry: dict[str, Any], dx_m: float, dz_m: float, snap: Callable[[float], float]
    ) -> None:
        x0, z0, x1, z1 = (float(v) for v in entry["rect"])
        entry["rect"] = [snap(x0 + dx_m), snap(z0 + dz_m), snap(x1 + dx_m), snap(z1 + dz_m)]

    def xz_bounds(self) -> tuple[float, float, float, float]:
        return self.rect_m

    def _pieces(self) -> tuple[tuple[np.ndarray, bool], ...]:
        xmin, zmin, xmax, zmax = self.rect_m
        piece = np.array([[xmin, zmin], [xmax, zmin], [xmax, zmax], [xmin, zmax]], dtype=float)
        return ((piece, True),)

    def solids(self) -> tuple[Solid, ...]:
        xmin, zmin, xmax, zmax = self.rect_m
        y0, y1 = self.y_range()
        return (BoxSolid(np.array([xmin, y0, zmin]), np.array([xmax, y1, zmax])),)
