"""Cost fields against a brute-force evaluation of the paper's equations (1) and (2)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from app.planning.cost import empirical_cost, paper_cost, taxicab_distance, uniform_cost


def brute_dmin(mask: np.ndarray) -> np.ndarray:
    """Equation (1): min over obstacle cells of |i - a| + |j - b|, by enumeration."""
    cells = np.argwhere(mask)
    out = np.zeros(mask.shape)
    for i, j in itertools.product(range(mask.shape[0]), range(mask.shape[1])):
        out[i, j] = np.min(np.abs(cells[:, 0] - i) + np.abs(cells[:, 1] - j))
    return out


masks_strategy = (
    st.integers(1, 4)
    .flatmap(
        lambda q: hnp.arrays(bool, st.tuples(st.just(q), st.integers(2, 9), st.integers(2, 9)))
    )
    .filter(lambda m: all(mm.any() for mm in m) and not m.any(axis=0).all())
)


@given(masks_strategy, st.data())
def test_paper_cost_matches_brute_force_formula(masks, data):
    """Both weightings: divide C / (w_r D_r) (equation 2) and multiply C w_r / D_r."""
    q = len(masks)
    weights = data.draw(st.lists(st.floats(0.1, 10.0), min_size=q, max_size=q))
    C = data.draw(st.one_of(st.none(), st.floats(0.01, 100.0)))
    combine = data.draw(st.sampled_from(["max", "sum"]))
    weighting = data.draw(st.sampled_from(["divide", "multiply"]))
    dmin = np.stack([taxicab_distance(m) for m in masks])
    for r in range(q):
        np.testing.assert_array_equal(dmin[r], brute_dmin(masks[r]))
    occ = masks.any(axis=0)
    field = paper_cost(dmin, weights, occ, C, combine, weighting)
    # brute force, cell by cell
    terms = {}
    for i, j in itertools.product(range(occ.shape[0]), range(occ.shape[1])):
        if occ[i, j]:
            continue
        if weighting == "divide":
            t = [1.0 / (weights[r] * dmin[r, i, j]) for r in range(q)]
        else:
            t = [weights[r] / dmin[r, i, j] for r in range(q)]
        terms[i, j] = max(t) if combine == "max" else sum(t)
    C_expect = 1.0 / min(terms.values()) if C is None else C
    assert field.C_used == pytest.approx(C_expect, rel=1e-12)
    for (i, j), t in terms.items():
        assert field.G[i, j] == pytest.approx(C_expect * t, rel=1e-12)
    assert np.isinf(field.G[occ]).all()
    if C is None:
        assert field.G[~occ].min() == pytest.approx(1.0, rel=1e-12)


@given(masks_strategy, st.data())
def test_paper_cost_is_bit_for_bit_the_stacked_formula(masks, data):
    """The obstacle-by-obstacle minimum gives exactly the numbers of the stacked
    arrays' formula, 1 / min_r (w_r D_r) or 1 / min_r (D_r / w_r), times C: the
    pinned plans cannot move."""
    q = len(masks)
    weights = np.array(data.draw(st.lists(st.floats(0.1, 10.0), min_size=q, max_size=q)))
    C = data.draw(st.one_of(st.none(), st.floats(0.01, 100.0)))
    weighting = data.draw(st.sampled_from(["divide", "multiply"]))
    dmin = np.stack([taxicab_distance(m) for m in masks])
    occ = masks.any(axis=0)
    field = paper_cost(dmin, weights, occ, C, "max", weighting)
    w = weights.reshape(-1, 1, 1)
    with np.errstate(divide="ignore"):
        shape_ = 1.0 / ((w * dmin) if weighting == "divide" else (dmin / w)).min(axis=0)
    C_expect = float(1.0 / shape_[~occ].min()) if C is None else C
    assert field.C_used == C_expect
    np.testing.assert_array_equal(field.G, np.where(~occ, C_expect * shape_, np.inf))


def test_auto_C_max_is_the_largest_weighted_distance():
    mask = np.zeros((1, 5, 1), dtype=bool)
    mask[0, 0, 0] = True
    field = paper_cost(np.stack([taxicab_distance(mask[0])]), [2.0], mask[0])
    assert field.C_used == 8.0  # furthest cell at distance 4, weight 2
    np.testing.assert_allclose(field.G[1:, 0], [4.0, 2.0, 8 / 6, 1.0])


def test_weightings_move_the_cost_opposite_ways():
    """A larger weight makes its obstacle's neighbours cheaper under divide (equation 2)
    and dearer under multiply, relative to another obstacle's."""
    masks = np.zeros((2, 9, 1), dtype=bool)
    masks[0, 0, 0] = masks[1, 8, 0] = True
    dmin = np.stack([taxicab_distance(m[:, :1]) for m in masks])
    occ = masks.any(axis=0)
    for weighting, sign in (("divide", -1), ("multiply", 1)):
        lo = paper_cost(dmin, [1.0, 1.0], occ, 1.0, "max", weighting).G[1, 0]
        hi = paper_cost(dmin, [4.0, 1.0], occ, 1.0, "max", weighting).G[1, 0]
        assert np.sign(hi - lo) == sign, weighting


def test_unknown_weighting_is_a_value_error():
    occ = np.zeros((3, 1), dtype=bool)
    occ[0, 0] = True
    with pytest.raises(ValueError, match="weighting"):
        paper_cost(taxicab_distance(occ)[None], [1.0], occ, weighting="both")


def test_uniform_is_one_on_free_cells():
    occ = np.array([[True, False], [False, False]])
    G = uniform_cost(occ).G
    assert np.isinf(G[0, 0]) and (G[~occ] == 1.0).all()


def test_empirical_rings_and_zero_at_start_and_goal():
    occ = np.zeros((6, 1), dtype=bool)
    occ[0, 0] = True
    field = empirical_cost(taxicab_distance(occ), occ, (5, 0), (4, 0), rings=[8, 4, 2])
    np.testing.assert_array_equal(field.G[:, 0], [np.inf, 8, 4, 2, 0, 0])


def test_empirical_grid_is_written_top_row_first():
    occ = np.zeros((3, 2), dtype=bool)
    rows = [[1, 2, 3], [4, 5, 6]]  # top row (j = 1) first
    G = empirical_cost(np.ones((3, 2)), occ, (0, 0), (2, 1), grid_rows_top_first=rows).G
    assert G[1, 1] == 2 and G[1, 0] == 5 and G[0, 0] == 0 and G[2, 1] == 0


def test_distance_fields_match_scipy_on_large_random_masks():
    """The separable L1 transform equals scipy's taxicab chamfer transform (and an
    obstacle without cells is infinitely far)."""
    from scipy import ndimage

    from app.planning.cost import distance_fields

    rng = np.random.default_rng(4)
    masks = rng.random((3, 157, 93)) < np.array([0.0005, 0.01, 0.2])[:, None, None]
    masks[0] = False
    got = distance_fields(masks)
    assert np.isinf(got[0]).all()
    for r in (1, 2):
        want = ndimage.distance_transform_cdt(~masks[r], metric="taxicab")
        np.testing.assert_array_equal(got[r], want)


@pytest.mark.parametrize(("weighting", "sign"), [("divide", -1), ("multiply", 1)])
def test_path_moves_with_the_weight_as_its_weighting_says(weighting, sign):
    """Outer front side's weight 0.1 -> 10 in the default box (end-effector only): under
    divide (equation 2) the path comes closer to it (4 cells -> 1), under multiply it
    keeps further away."""
    from app.planning.planner import Planner
    from app.scene import load_scene

    planner = Planner()
    gaps = []
    for w in (0.1, 1.0, 5.0, 10.0):
        scene = load_scene(
            None,
            [
                f"obstacles[0].weight={w}",
                f"cost.weighting={weighting}",
                "search.arm_constraints=false",
            ],
        )
        p = planner.plan(scene, with_trajectory=False)
        gaps.append(float(p.geometry.dmin[0][p.path_cells[:, 0], p.path_cells[:, 1]].min()))
    steps = np.sign(np.diff(gaps))
    assert set(steps) <= {0.0, float(sign)}, gaps
    assert np.sign(gaps[-1] - gaps[0]) == sign, gaps
    if weighting == "divide":
        assert (gaps[0], gaps[-1]) == (4.0, 1.0)


@given(
    st.integers(1, 9).flatmap(
        lambda nx: st.integers(1, 9).flatmap(
            lambda nz: st.lists(st.booleans(), min_size=nx * nz, max_size=nx * nz).map(
                lambda v: np.array(v).reshape(nx, nz)
            )
        )
    )
)
def test_taxicab_distance_is_the_brute_force_minimum(mask):
    """Dmin of equation (1): min over mask cells of |i - a| + |j - b|; inf without any."""
    cells = np.argwhere(mask)
    ii, jj = np.indices(mask.shape)
    want = np.full(mask.shape, np.inf)
    for a, b in cells:
        want = np.minimum(want, np.abs(ii - a) + np.abs(jj - b))
    assert np.array_equal(taxicab_distance(mask), want)
