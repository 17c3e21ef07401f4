"""Fuzzing scene documents: only a valid plan or a typed error ever comes out."""

from __future__ import annotations

import copy
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.errors import NarrowspaceError, NoPathError, SceneError
from app.planning.planner import Planner
from app.scene import parse_scene, read_scene_document

BASE = read_scene_document()
PLANNER = Planner()

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.sampled_from(["auto", "paper", "uniform", "empirical", "max", "sum", 4, 8, 20, 0.5]),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=12,
)


def paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += paths(v, (*prefix, i))
    return out


ALL_PATHS = paths(BASE)


@st.composite
def mutated_documents(draw) -> Any:
    doc = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 4))):
        path = draw(st.sampled_from(ALL_PATHS))
        node = doc
        try:
            for p in path[:-1]:
                node = node[p]
            action = draw(st.sampled_from(["replace", "delete", "add"]))
            if action == "replace":
                node[path[-1]] = draw(values)
            elif action == "delete":
                del node[path[-1]]
            elif isinstance(node, dict):
                node[draw(st.text(max_size=6))] = draw(values)
        except (KeyError, IndexError, TypeError):
            pass  # an earlier mutation changed the shape: fine, keep fuzzing
    return doc


def check(doc: Any) -> None:
    try:
        scene = parse_scene(doc)
    except SceneError as e:
        assert str(e) and "\n" not in str(e)
        return
    if scene.shape[0] * scene.shape[1] > 10_000:
        return  # valid, but too slow to plan thousands of times here
    try:
        p = PLANNER.plan(scene, with_trajectory=False)
    except (SceneError, NoPathError):
        return
    except NarrowspaceError:
        return
    assert p.path_cells.shape[1] == 2


@settings(max_examples=2500, deadline=None, suppress_health_check=list(HealthCheck))
@given(mutated_documents())
def test_mutated_scene_documents_give_plans_or_typed_errors(doc):
    check(doc)


@settings(max_examples=500, deadline=None, suppress_health_check=list(HealthCheck))
@given(values)
def test_arbitrary_documents_give_typed_errors(doc):
    check(doc)
