"""Rasterization and metre <-> cell conversion (the scene contract)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.grid import Grid, rasterize

G = Grid((0.05, 0.10), (1.00, 0.90), (20, 20))  # dx = 0.05, dz = 0.045


def brute_mask(grid: Grid, rect) -> np.ndarray:
    """A cell is an obstacle cell iff its square overlaps the rectangle with positive area."""
    out = np.zeros(grid.shape, dtype=bool)
    for i in range(grid.shape[0]):
        for j in range(grid.shape[1]):
            cx0 = grid.origin_m[0] + i * grid.dx
            cz0 = grid.origin_m[1] + j * grid.dz
            ox = min(cx0 + grid.dx, rect[2]) - max(cx0, rect[0])
            oz = min(cz0 + grid.dz, rect[3]) - max(cz0, rect[1])
            out[i, j] = ox > 1e-12 and oz > 1e-12
    return out


def test_edge_on_cell_boundary_does_not_claim_the_neighbour():
    """A rectangle whose edges lie exactly on cell boundaries covers exactly those cells."""
    m = rasterize(G, np.array([[0.35, 0.19, 0.40, 0.28]]))[0]
    assert m.sum() == 2 and m[6, 2] and m[6, 3]


def test_touching_only_at_an_edge_or_corner_is_free():
    m = rasterize(G, np.array([[0.30, 0.10, 0.35, 0.145]]))[0]
    assert np.argwhere(m).tolist() == [[5, 0]]


def test_thin_rectangle_inside_one_cell_claims_it():
    m = rasterize(G, np.array([[0.361, 0.2, 0.362, 0.21]]))[0]
    assert np.argwhere(m).tolist() == [[6, 2]]


def test_partly_outside_is_clipped_and_fully_outside_is_empty():
    m = rasterize(G, np.array([[-1.0, -1.0, 0.10, 0.145], [2.0, 2.0, 3.0, 3.0]]))
    assert np.argwhere(m[0]).tolist() == [[0, 0]]
    assert not m[1].any()


@given(st.floats(0.0, 1.1), st.floats(0.0, 1.1), st.floats(0.001, 0.6), st.floats(0.001, 0.6))
def test_rasterize_matches_brute_force_overlap(x, z, w, h):
    rect = (x, z, x + w, z + h)
    np.testing.assert_array_equal(rasterize(G, np.array([rect]))[0], brute_mask(G, rect))


def test_cell_of_contains_the_point_and_far_edges_map_to_last_cells():
    assert G.cell_of((0.15, 0.40)) == (2, 6)
    assert G.cell_of((0.05, 0.10)) == (0, 0)
    assert G.cell_of((1.05, 1.00)) == (19, 19)
    with pytest.raises(ValueError, match="outside the plane"):
        G.cell_of((1.06, 0.5))


@given(st.integers(0, 19), st.integers(0, 19))
def test_cell_centre_round_trips(i, j):
    xz = G.centres_of(np.array([i, j]))
    assert G.cell_of((float(xz[0]), float(xz[1]))) == (i, j)


def test_huge_coordinates_are_clipped_not_overflowed():
    """A rectangle reaching 1e306 m past the plane still rasterizes (to the plane's edge)."""
    m = rasterize(G, np.array([[0.95, -8.09e306, 1e306, 0.2]]))[0]
    assert np.argwhere(m).tolist() == [[18, 0], [18, 1], [18, 2], [19, 0], [19, 1], [19, 2]]
