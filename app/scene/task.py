"""The ``task:`` key of a scene: steps from ``start`` through goals, each maybe ending in
a pick or a place of the payload. Parsing and the step sequence's rules only; planning
a task is :mod:`app.planning.task`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from app.errors import SceneError
from app.scene.grid import Grid

ACTIONS = ("pick", "place")
STEP_KEYS = ("goal", "then")


@dataclass(frozen=True)
class TaskStep:
    """Move the cup to ``goal_xz_m``, then maybe pick or place the part there."""

    goal_xz_m: tuple[float, float]
    """Where the cup face goes, metres (x, z) in the plane; for a pick, where the part's
    top face lies; for a place, where it is put."""
    then: Literal["pick", "place"] | None = None


def parse_task(doc: object, grid: Grid, has_payload: bool) -> tuple[TaskStep, ...]:
    """The ``task:`` list (``()`` when absent); raises SceneError naming the key."""
    if doc is None:
        return ()
    if not isinstance(doc, list) or not doc:
        raise SceneError("task", "must be a non-empty list of steps {goal: [x, z], then: ...}")
    steps = []
    (x0, x1), (z0, z1) = grid.x_range, grid.z_range
    for k, s in enumerate(doc):
        w = f"task[{k}]"
        if not isinstance(s, dict):
            raise SceneError(w, "must be a mapping {goal: [x, z], then: pick | place}")
        for key in s:
            if key not in STEP_KEYS:
                raise SceneError(f"{w}.{key}", f"unknown key; valid keys: {', '.join(STEP_KEYS)}")
        g = s.get("goal")
        if (
            not isinstance(g, list)
            or len(g) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in g)
        ):
            raise SceneError(f"{w}.goal", f"must be a list of 2 numbers [x, z], got {g!r}")
        xz = (float(g[0]), float(g[1]))
        if not (x0 <= xz[0] <= x1 and z0 <= xz[1] <= z1):
            raise SceneError(
                f"{w}.goal",
                f"({xz[0]:g}, {xz[1]:g}) m is outside the plane x [{x0:g}, {x1:g}], z [{z0:g}, {z1:g}]",
            )
        then = s.get("then")
        if then is not None and then not in ACTIONS:
            raise SceneError(f"{w}.then", f"must be pick, place or absent, got {then!r}")
        if then is not None and not has_payload:
            raise SceneError(f"{w}.then", f"a {then} needs a payload: give payload: {{box: ...}}")
        steps.append(TaskStep(xz, then))
    held = initially_held(tuple(steps), True)
    for k, st in enumerate(steps):
        if st.then == "pick" and held:
            raise SceneError(f"task[{k}].then", "pick while the part is held; place it first")
        if st.then == "place" and not held:
            raise SceneError(f"task[{k}].then", "place while the cup is empty; pick first")
        if st.then is not None:
            held = st.then == "pick"
    last_place = None
    for k, st in enumerate(steps):
        if st.then == "place":
            last_place = st.goal_xz_m
        elif st.then == "pick" and last_place is not None and st.goal_xz_m != last_place:
            raise SceneError(
                f"task[{k}].goal",
                f"the part lies where it was placed, {list(last_place)}: pick it there",
            )
    return tuple(steps)


def initially_held(steps: tuple[TaskStep, ...], held: bool) -> bool:
    """Whether the part is in the cup at the start: not when the first action is a pick,
    yes when it is a place, else ``held`` (the payload's own ``held``)."""
    first = next((s.then for s in steps if s.then is not None), None)
    return held if first is None else first == "place"


def task_to_list(steps: tuple[TaskStep, ...]) -> list[dict[str, object]]:
    """The scene-file form of a task."""
    out: list[dict[str, object]] = []
    for s in steps:
        d: dict[str, object] = {"goal": list(s.goal_xz_m)}
        if s.then is not None:
            d["then"] = s.then
        out.append(d)
    return out
