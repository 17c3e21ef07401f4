"""Metre <-> cell conversion (the scene contract)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.scene.grid import Grid

G = Grid((0.05, 0.10), (1.00, 0.90), (20, 20))  # dx = 0.05, dz = 0.045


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


@given(
    st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
    st.tuples(st.floats(0.01, 5), st.floats(0.01, 5)),
    st.tuples(st.integers(1, 40), st.integers(1, 40)),
)
def test_centres_are_centres_of_every_cell_bit_for_bit(origin, size, shape):
    """The broadcast grid of centres holds exactly what centres_of gives each cell."""
    g = Grid(origin, size, shape)
    ii, jj = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
    assert np.array_equal(g.centres(), g.centres_of(np.stack([ii, jj], axis=-1)))
