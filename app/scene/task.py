"""The ``task:`` key of a scene: steps from ``start`` through goals, each maybe ending in
a pick or a place of the payload, each moving one arm (the carry arm unless ``arm:``
says otherwise), maybe after a rail move, or welding one of the scene's seams. Parsing
and the step sequence's rules only; planning a task is :mod:`app.planning.task`."""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass, field
from typing import Literal

from app.errors import SceneError
from app.scene import checks
from app.scene.fields import key, read_fields, yaml_fields, yaml_keys
from app.scene.grid import Grid

ACTIONS = ("pick", "place")
CARRY = "carry"
"""The arm a step moves unless it says otherwise: the one with the cup (pick, place)."""
WELD = "weld"
"""The arm with the gun, as messages name it. A ``weld:`` step may move any arm but the
carry arm: which groups carry a gun is the robot description's to say, when planned."""
GROUP_SUFFIX = "_arm"
"""``arm: carry_arm`` is ``arm: carry``: the planning group's name, without this suffix."""


def _arm(v: object, where: str) -> str:
    name = checks.text(v, where).strip()
    return name.removesuffix(GROUP_SUFFIX) or name


def _then(v: object, where: str) -> str | None:
    if v is None:  # ``then:`` written empty: no action, as when absent
        return None
    return checks.one_of(ACTIONS, "pick, place or absent")(v, where)  # type: ignore[no-any-return]


@dataclass(frozen=True)
class TaskStep:
    """Move ``arm``'s tool to a goal (a point of the plane or a named state) and maybe
    pick or place the part there, or weld a seam (approach its start, weld, retreat)."""

    goal_xz_m: tuple[float, float] | None = field(default=None, metadata=key("goal"))
    """Where the tool goes, metres (x, z) in the plane; for a pick, where the part's top
    face lies; for a place, where it is put. None: a state goal or a weld step."""
    then: Literal["pick", "place"] | None = field(default=None, metadata=key("then", _then))
    arm: str = field(default=CARRY, metadata=key("arm", _arm))
    """The moving arm: the robot's planning group without ``_arm`` (``carry``, ``weld``),
    checked against the robot description when planned; the other arm holds its pose."""
    rail_m: float | None = field(default=None, metadata=key("rail", checks.number))
    """The moving arm's rail joint value for this step, metres (None: where it is); a
    change is a rail move."""
    goal_state: str | None = field(default=None, metadata=key("goal"))
    """``goal: park``: a group state of the moving arm (SRDF), its rail value and tool
    position; checked against the robot description when planned."""
    weld_seam: str | None = field(default=None, metadata=key("weld"))
    """``weld: <seam>``: the name of one of ``weld.seams``."""


STEP_KEYS = yaml_keys(TaskStep)


def parse_task(
    doc: object, grid: Grid, has_payload: bool, seams: Collection[str] = ()
) -> tuple[TaskStep, ...]:
    """The ``task:`` list (``()`` when absent); ``seams``: the names a ``weld:`` step may
    give. Raises SceneError naming the key."""
    if doc is None:
        return ()
    if not isinstance(doc, list) or not doc:
        raise SceneError("task", "must be a non-empty list of steps {goal: [x, z], then: ...}")
    steps = [_parse_step(s, f"task[{k}]", grid, has_payload, seams) for k, s in enumerate(doc)]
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
            assert last_place is not None
            raise SceneError(
                f"task[{k}].goal",
                f"the part lies where it was placed, {list(last_place)}: pick it there",
            )
    return tuple(steps)


def _parse_step(
    s: object, w: str, grid: Grid, has_payload: bool, seams: Collection[str]
) -> TaskStep:
    if not isinstance(s, dict):
        raise SceneError(w, "must be a mapping {goal: [x, z], then: pick | place}")
    checks.check_keys(s, STEP_KEYS, w)
    plain = read_fields(TaskStep, s, w)
    arm = plain.get("arm", CARRY)
    if "weld" in s:
        seam = checks.text(s["weld"], f"{w}.weld").strip()
        for k in ("goal", "then", "rail"):
            if k in s:
                raise SceneError(
                    f"{w}.{k}",
                    "a weld step has no " + k + " (the seam sets where the gun goes); "
                    "give it its own step",
                )
        if arm == CARRY:
            raise SceneError(
                f"{w}.arm", f"the {CARRY} arm has no gun; a weld step needs arm: {WELD}"
            )
        if seam not in seams:
            valid = ", ".join(repr(n) for n in seams) or "none (give weld.seams)"
            raise SceneError(f"{w}.weld", f"no seam is named {seam!r}; the scene's seams: {valid}")
        return TaskStep(arm=arm, weld_seam=seam)
    if "goal" not in s:
        raise SceneError(
            f"{w}.goal", "missing; give goal: [x, z] (metres), goal: <state name> or weld: <seam>"
        )
    g, then = s["goal"], plain.get("then")
    if then is not None and arm != CARRY:
        raise SceneError(
            f"{w}.then", f"only the {CARRY} arm picks and places (it has the cup), not {arm!r}"
        )
    if then is not None and not has_payload:
        raise SceneError(f"{w}.then", f"a {then} needs a payload: give payload: {{box: ...}}")
    if isinstance(g, str):
        state = checks.text(g, f"{w}.goal").strip()
        if then is not None:
            raise SceneError(f"{w}.then", f"a {then} needs goal: [x, z], not the state {state!r}")
        if "rail" in s:
            raise SceneError(
                f"{w}.rail",
                f"the state {state!r} sets the rail; give rail or goal: <state>, not both",
            )
        return TaskStep(arm=arm, goal_state=state)
    if (
        not isinstance(g, list)
        or len(g) != 2
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in g)
    ):
        raise SceneError(
            f"{w}.goal", f"must be a list of 2 numbers [x, z] or a state name, got {checks.show(g)}"
        )
    xz = checks.pair(g, f"{w}.goal")
    (x0, x1), (z0, z1) = grid.x_range, grid.z_range
    if not (x0 <= xz[0] <= x1 and z0 <= xz[1] <= z1):
        raise SceneError(
            f"{w}.goal",
            f"({xz[0]:g}, {xz[1]:g}) m is outside the plane x [{x0:g}, {x1:g}], z [{z0:g}, {z1:g}]",
        )
    return TaskStep(xz, then, arm, plain.get("rail_m"))


def initially_held(steps: tuple[TaskStep, ...], held: bool) -> bool:
    """Whether the part is in the cup at the start: not when the first action is a pick,
    yes when it is a place, else ``held`` (the payload's own ``held``)."""
    first = next((s.then for s in steps if s.then is not None), None)
    return held if first is None else first == "place"


def task_to_list(steps: tuple[TaskStep, ...]) -> list[dict[str, object]]:
    """The scene-file form of a task: each step's keys in declaration order, the
    defaults (arm carry, no rail, no action) left out."""
    out: list[dict[str, object]] = []
    for s in steps:
        d: dict[str, object] = {}
        for f in yaml_fields(TaskStep):
            value = getattr(s, f.name)
            if value is None or (f.name == "arm" and value == CARRY):
                continue
            d[f.metadata["yaml"]] = f.metadata["dump"](value)
        out.append(d)
    return out
