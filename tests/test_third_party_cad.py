"""Two CAD files from a public repository (tests/data/third_party/README.md): each is
imported and planned with the whole arm, and Load mesh takes it in seconds."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from app import cli
from app.planning.planner import Planner
from app.scene import load_scene
from app.scene.shapes import convex_pieces_of

FILES = Path(__file__).resolve().parent / "data" / "third_party"
NAMES = ("raspberry_cover.stl", "y-motor-holder.stl")


@pytest.mark.parametrize("name", NAMES)
def test_a_third_party_part_imports_and_plans_with_the_whole_arm(tmp_path, capsys, name):
    out = tmp_path / "s.yaml"
    assert cli.main(["import", str(FILES / name), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "read as millimetres" in text and "placed in front of the arm" in text
    doc = yaml.safe_load(out.read_text())
    assert doc["search"]["arm_constraints"] is True
    t0 = time.perf_counter()
    p = Planner().plan(load_scene(out))
    assert p.trajectory is not None and p.path_length_m < 1.0
    assert time.perf_counter() - t0 < 30  # sectioning took 80 s before the edge table


def test_merging_convex_pieces_keeps_the_area_and_is_fast():
    """A square plate with 30 round holes: its pieces cover it exactly, in well under a
    second (trying every pair after each merge took minutes at this size)."""
    import shapely

    holes = [
        shapely.Point(0.1 + 0.16 * (k % 6), 0.1 + 0.16 * (k // 6)).buffer(0.03, 6).exterior.coords
        for k in range(30)
    ]
    plate = shapely.Polygon([(0, 0), (1, 0), (1, 1), (0, 1)], holes=holes)
    t0 = time.perf_counter()
    pieces = convex_pieces_of(plate)
    assert time.perf_counter() - t0 < 2.0
    area = sum(shapely.Polygon(q).area for q in pieces)
    assert area == pytest.approx(plate.area, rel=1e-9)
    assert all(
        shapely.Polygon(q).convex_hull.area == pytest.approx(shapely.Polygon(q).area)
        for q in pieces
    )
    assert len(pieces) < 0.6 * len(shapely.constrained_delaunay_triangles(plate).geoms)
    assert np.isfinite(area)
