"""COST_METHODS is the one table of the cost methods: it covers the scene's methods, and
the properties the planner's caches trust are true of what each method builds."""

from __future__ import annotations

import dataclasses
import typing

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from app.planning.cost import COST_METHODS, distance_fields
from app.planning.keys import _field_key
from app.scene import METHODS, CostSpec, Endpoint, load_scene


def test_the_table_covers_exactly_the_scenes_methods():
    assert tuple(COST_METHODS) == METHODS
    assert typing.get_args(typing.get_type_hints(CostSpec)["method"]) == METHODS


@dataclasses.dataclass(frozen=True)
class _D:
    occupied: np.ndarray
    dmin: np.ndarray
    dmin_nearest: np.ndarray


@st.composite
def fields(draw):
    nx, nz = draw(st.integers(3, 9)), draw(st.integers(3, 9))
    q = draw(st.integers(1, 3))
    masks = np.zeros((q, nx, nz), dtype=bool)
    for r in range(q):
        i, j = draw(st.integers(0, nx - 1)), draw(st.integers(0, nz - 1))
        masks[r, i, j] = True
    dmin = distance_fields(masks)
    d = _D(masks.any(axis=0), dmin, dmin.min(axis=0))
    free = np.argwhere(~d.occupied)
    picks = draw(st.lists(st.integers(0, len(free) - 1), min_size=4, max_size=4))
    a, b, c, e = (tuple(int(v) for v in free[k]) for k in picks)
    weights = np.array(draw(st.lists(st.floats(0.2, 5.0), min_size=q, max_size=q)))
    return d, weights, ((a, b), (c, e))


@settings(max_examples=80, deadline=None)
@given(fields(), st.sampled_from(("max", "sum")), st.sampled_from(("divide", "multiply")))
def test_a_field_depends_on_the_endpoints_only_when_its_method_says_so(problem, combine, w):
    d, weights, (ends1, ends2) = problem
    spec = CostSpec(combine=combine, weighting=w)
    for name, m in COST_METHODS.items():
        s = dataclasses.replace(spec, method=name)  # type: ignore[arg-type]
        g1 = m.build(s, weights, d, ends1).G
        g2 = m.build(s, weights, d, ends2).G
        bare = m.build(s, weights, d, None).G
        assert np.isinf(g1[d.occupied]).all() and np.isfinite(g1[~d.occupied]).all()
        if m.uses_endpoints:
            if set(ends1) != set(ends2):
                assert not np.array_equal(g1, g2), name
            assert not np.array_equal(g1, bare), name
        else:
            assert np.array_equal(g1, g2) and np.array_equal(g1, bare), name


@settings(max_examples=80, deadline=None)
@given(fields())
def test_only_a_method_that_uses_c_reports_one_and_reads_the_weights(problem):
    d, weights, (ends, _) = problem
    heavier = weights.copy()
    heavier[0] *= 3.0
    for name, m in COST_METHODS.items():
        spec = CostSpec(method=name, C=2.0)  # type: ignore[arg-type]
        f = m.build(spec, weights, d, ends)
        assert (f.C_used is not None) == m.uses_C, name
        if not m.uses_C:
            assert np.array_equal(f.G, m.build(spec, heavier, d, ends).G), name


def test_the_cost_field_cache_key_holds_the_endpoints_only_when_the_method_uses_them():
    s = load_scene()
    moved = dataclasses.replace(s, start=Endpoint(cell=(1, 1)))
    for name, m in COST_METHODS.items():
        a = dataclasses.replace(s, cost=dataclasses.replace(s.cost, method=name))
        b = dataclasses.replace(moved, cost=a.cost)
        assert (_field_key(a) != _field_key(b)) == m.uses_endpoints, name
