"""Undo and redo over the scene document (app.ui.history), without a server."""

from __future__ import annotations

import copy

from hypothesis import given
from hypothesis import strategies as st

from app.ui.history import History, changed_paths


def doc(**over):
    d = {
        "grid": [20, 20],
        "obstacles": [
            {"name": "a", "rect": [0.1, 0.1, 0.2, 0.2], "weight": 1.0},
            {"name": "b", "rect": [0.5, 0.1, 0.6, 0.2], "weight": 2.0},
        ],
        "cost": {"C": "auto"},
    }
    for k, v in over.items():
        d[k] = v
    return d


def with_weight(d, r, w):
    d = copy.deepcopy(d)
    d["obstacles"][r]["weight"] = w
    return d


def with_rect(d, r, rect):
    d = copy.deepcopy(d)
    d["obstacles"][r]["rect"] = rect
    return d


def test_changed_paths_name_the_leaves_that_differ():
    """Leaves by key path; a list that changed length is one leaf."""
    a = doc()
    assert changed_paths(a, a) == set()
    assert changed_paths(a, with_weight(a, 1, 3.0)) == {"obstacles[1].weight"}
    moved = with_rect(a, 0, [0.2, 0.1, 0.3, 0.2])
    assert changed_paths(a, moved) == {"obstacles[0].rect[0]", "obstacles[0].rect[2]"}
    fewer = copy.deepcopy(a)
    fewer["obstacles"].pop()
    assert changed_paths(a, fewer) == {"obstacles"}
    assert changed_paths({"C": 1}, {"C": 1.0}) == {"C"}  # 1 and 1.0 are different YAML


def test_undo_then_redo_walks_the_documents_back_and_forth():
    h = History()
    d0 = doc()
    d1 = with_rect(d0, 0, [0.2, 0.1, 0.3, 0.2])
    d2 = with_rect(d1, 1, [0.5, 0.3, 0.6, 0.4])
    h.record(d0, d1)
    h.record(d1, d2)
    assert h.undo_target() == d1
    h.undone(d2)
    assert h.undo_target() == d0
    h.undone(d1)
    assert not h.can_undo and h.undo_target() is None
    assert h.redo_target() == d1
    h.redone(d0)
    assert h.redo_target() == d2
    h.redone(d1)
    assert not h.can_redo and h.undo_target() == d1


def test_a_new_change_after_an_undo_drops_the_redo_steps():
    h = History()
    d0 = doc()
    d1 = with_rect(d0, 0, [0.2, 0.1, 0.3, 0.2])
    h.record(d0, d1)
    h.undone(d1)
    assert h.can_redo
    h.record(d0, with_weight(d0, 0, 5.0))
    assert not h.can_redo


def test_consecutive_changes_of_one_value_are_one_step():
    """A slider drag or a typed number (1, 1.5, 1.55) undoes at once; a change of
    another value, or of the same value after an undo, starts a new step."""
    h = History()
    d0 = doc()
    steps = [with_weight(d0, 0, w) for w in (1.5, 1.55, 3.0)]
    prev = d0
    for d in steps:
        h.record(prev, d)
        prev = d
    assert h.undo_target() == d0
    d4 = with_weight(prev, 1, 7.0)
    h.record(prev, d4)
    assert h.undo_target() == prev  # the other weight is a step of its own
    # Moves change two leaves: each drag is a step, even of the same obstacle.
    m1 = with_rect(d4, 0, [0.2, 0.1, 0.3, 0.2])
    m2 = with_rect(m1, 0, [0.3, 0.1, 0.4, 0.2])
    h.record(d4, m1)
    h.record(m1, m2)
    assert h.undo_target() == m1


def test_a_change_after_an_undo_and_redo_of_the_same_value_is_a_step_of_its_own():
    """Redo restores a step; the next change of the same value does not merge into it
    (undoing that change must come back to the redone document)."""
    h = History()
    d0 = doc()
    d1 = with_weight(d0, 0, 2.0)
    h.record(d0, d1)
    h.undone(d1)
    h.redone(d0)  # at d1 again
    d2 = with_weight(d1, 0, 5.0)
    h.record(d1, d2)
    assert h.undo_target() == d1


def test_the_history_keeps_its_depth():
    h = History(depth=3)
    d = doc()
    for k in range(6):
        nxt = with_rect(d, 0, [0.1 + k, 0.1, 0.2 + k, 0.2])
        h.record(d, nxt)
        d = nxt
    n = 0
    while h.can_undo:
        h.undone(h.undo_target())
        n += 1
    assert n == 3


def test_recorded_documents_are_copies():
    """Editing a document after recording it does not change the history."""
    h = History()
    d0 = doc()
    d1 = with_rect(d0, 0, [0.2, 0.1, 0.3, 0.2])
    h.record(d0, d1)
    d0["obstacles"][0]["rect"][0] = 99.0
    assert h.undo_target()["obstacles"][0]["rect"][0] == 0.1


@given(st.lists(st.tuples(st.integers(0, 1), st.floats(0.1, 9.0)), min_size=1, max_size=12))
def test_undoing_every_step_gives_the_first_document_and_redoing_every_step_the_last(edits):
    h = History()
    first = d = doc()
    for r, w in edits:
        nxt = with_rect(d, r, [w, 0.1, w + 0.1, 0.2])
        h.record(d, nxt)
        d = nxt
    last = d
    while h.can_undo:
        target = h.undo_target()
        h.undone(d)
        d = target
    assert d == first
    while h.can_redo:
        target = h.redo_target()
        h.redone(d)
        d = target
    assert d == last


def test_add_then_delete_are_two_steps_and_undo_brings_the_obstacle_back():
    """Add rectangle, Delete, Undo: the rectangle is back (the two list changes are not
    merged as one value typed twice)."""
    from app.ui.history import History

    base = {"obstacles": [{"name": "a", "rect": [0, 0, 1, 1]}]}
    added = {"obstacles": [*base["obstacles"], {"name": "b", "rect": [2, 2, 3, 3]}]}
    h = History()
    h.record(base, added)
    h.record(added, base)  # deleted again
    assert h.undo_target() == added
    h.undone(base)
    assert h.undo_target() == base


def test_a_typed_number_is_still_one_step():
    from app.ui.history import History

    docs = [{"grid": [20, 20], "w": v} for v in (1, 2, 25)]
    h = History()
    h.record(docs[0], docs[1])
    h.record(docs[1], docs[2])
    assert h.undo_target() == docs[0]
