"""Rail moves: the slide is exact, dense and clear in 3-D (replayed by brute force with
yourdfpy and coal, every pair at every sample), the carriage intervals are where coal
says, and every refusal names the arm, the rail position and what it would meet."""

from __future__ import annotations

import dataclasses
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import coal
import numpy as np
import pytest
import yourdfpy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_trajectory import _coal_shape, _obstacle_solids

from app.errors import RailError
from app.motion.kinematics import arm_of, ik_one
from app.motion.slide import carriage_gaps, plane_of_rail, slide_motion
from app.planning.planner import Planner
from app.planning.rail import (
    check_rail_move,
    no_transfer,
    plan_rail_move,
    replace_plane,
    slide,
    transfer_poses,
)
from app.scene import Obstacle, builtin_scenes, load_scene
from app.scene.shapes import RectShape

DENSITY_M = 0.005
"""docs/safety.md: no point of the arm moves more than 5 mm between checked samples."""

_PLANNER = Planner()
_CARRY = _PLANNER.robot
_WELD = arm_of(_CARRY.model, "weld_arm")
_BOX = load_scene(builtin_scenes()["product_box"])
_WELD_PARK = _CARRY.parked_q["weld_rail"]
"""The weld arm's park rail (0.8 m in the SRDF; the refusal texts below say so)."""
_WELD_PLANE = plane_of_rail(_WELD, _WELD_PARK)


@pytest.fixture(scope="module")
def in_box():
    """The carry arm at the product box's goal, inside the box (rail 0)."""
    return _PLANNER.plan(_BOX).trajectory.positions[-1]


class _Replay:
    """The robot as an outside checker sees it: the URDF read by yourdfpy, the SRDF's
    disabled pairs, coal on every collision primitive; no bound, no pruning."""

    def __init__(self, urdf_path: str) -> None:
        self.u = yourdfpy.URDF.load(urdf_path, load_meshes=False)
        srdf = Path(urdf_path).with_suffix(".srdf")
        self.disabled = {
            frozenset((el.get("link1"), el.get("link2")))
            for el in ET.parse(srdf).getroot().iter("disable_collisions")
        }
        self.prims = [
            (name, col.origin if col.origin is not None else np.eye(4), _coal_shape(col.geometry))
            for name, link in self.u.link_map.items()
            for col in link.collisions
        ]
        self.req = coal.DistanceRequest()
        self.req.enable_signed_distance = True
        self.req.gjk_tolerance = 1e-12

    def min_distance(
        self, cfg: dict[str, float], obstacles, only: tuple[str, str] | None = None
    ) -> tuple[float, str]:
        """(smallest signed distance, its pair) at one whole-robot configuration."""
        self.u.update_cfg(np.array([cfg[n] for n in self.u.actuated_joint_names]))
        placed = []
        for link, T0, shape in self.prims:
            T = self.u.get_transform(link) @ T0
            placed.append((link, shape, coal.Transform3s(T[:3, :3], T[:3, 3])))
        best = (math.inf, "")
        for i, (la, sa, ta) in enumerate(placed):
            for lb, sb, tb in placed[i + 1 :]:
                if la == lb or frozenset((la, lb)) in self.disabled:
                    continue
                if only is not None and {la, lb} != set(only):
                    continue
                d = coal.distance(sa, ta, sb, tb, self.req, coal.DistanceResult())
                if d < best[0]:
                    best = (d, f"{la} vs {lb}")
            for name, ob, oT in obstacles:
                to = coal.Transform3s(oT[:3, :3], oT[:3, 3])
                d = coal.distance(sa, ta, ob, to, self.req, coal.DistanceResult())
                if d < best[0]:
                    best = (d, f"{la} vs '{name}'")
        return best


_REPLAY = _Replay(_CARRY.urdf_path)


def _cfg(arm, q: np.ndarray) -> dict[str, float]:
    return dict(arm.parked_q) | dict(zip(arm.joint_names, map(float, q), strict=True))


def _replay_samples(arm, q: np.ndarray, scene) -> tuple[float, str]:
    """The slide's samples alone, checked as dense as docs/safety.md says: the rail is
    the only joint that moves, by at most 5 mm a step; every pair at every sample."""
    assert np.all(q[:, 1:] == q[0, 1:]), "only the rail may move in a slide"
    assert np.abs(np.diff(q[:, 0])).max(initial=0.0) <= DENSITY_M + 1e-12
    obstacles = _obstacle_solids(scene)
    return min(_REPLAY.min_distance(_cfg(arm, qi), obstacles) for qi in q)


def _side_wall(x0: float = 0.05) -> Obstacle:
    """A wall across the whole plane at y in [0.35, 0.40] (from x = x0): the box's end."""
    return Obstacle("side wall", RectShape((x0, 0.1, 1.1, 1.0), (0.35, 0.40)), 1.0)


@settings(max_examples=40, deadline=None)
@given(
    r0=st.floats(-0.6, 0.6),
    r1=st.floats(-0.6, 0.6),
    acc=st.floats(0.2, 5.0),
)
def test_the_rail_trapezoid_is_time_optimal_exact_and_dense(r0, r1, acc):
    """Rest to rest within the URDF velocity and the acceleration limit, samples at most
    5 mm apart, velocities the exact derivative of the positions, and as short as a
    bang-coast-bang profile can be."""
    q0 = np.array([r0, 1.0, -2.0, 0.5])
    prof, t, q, qd, qdd = slide_motion(_CARRY, q0, r1, acc)
    v = float(_CARRY.velocity[0])
    assert q[0, 0] == r0 and q[-1, 0] == r1 and qd[0, 0] == 0 and qd[-1, 0] == 0
    assert np.all(np.abs(qd[:, 0]) <= v * (1 + 1e-12))
    assert np.all(np.abs(qdd[:, 0]) <= acc * (1 + 1e-12))
    assert np.abs(np.diff(q[:, 0])).max(initial=0.0) <= DENSITY_M + 1e-12
    assert np.all(np.diff(t) > 0) and np.all(np.diff(t) <= 0.02 * (1 + 1e-9))
    d = abs(r1 - r0)
    best = 2 * math.sqrt(d / acc) if d <= v * v / acc else d / v + v / acc
    assert prof.duration_s == pytest.approx(best, rel=1e-12, abs=1e-12)
    # positions are the integral of the velocities: the trapezoid rule is exact where the
    # velocity is linear, off by at most a dt^2 / 4 on a step over one of its two kinks
    if len(t) > 1:
        step = np.diff(t)
        integral = np.concatenate([[r0], r0 + np.cumsum(0.5 * (qd[1:, 0] + qd[:-1, 0]) * step)])
        assert np.abs(integral - q[:, 0]).max() <= acc * step.max() ** 2 / 2 + 1e-12


@pytest.mark.parametrize("clearance", [0.0, 0.005])
@pytest.mark.parametrize("group", ["carry_arm", "weld_arm"])
def test_the_carriage_interval_is_where_coal_says_they_come_within_the_clearance(group, clearance):
    """At the interval's ends, a micrometre outside, the two carriages keep the
    clearance in coal on the URDF (all of their shapes); a micrometre inside, and in
    its middle, they do not."""
    arm = arm_of(_CARRY.model, group)
    (gap,) = carriage_gaps(arm, clearance)
    carriages = (gap.carriage, gap.other)

    def d(rail: float) -> float:
        q = np.array([rail, 0.0, 0.0, 0.0])
        return _REPLAY.min_distance(_cfg(arm, q), [], only=carriages)[0]

    def close(x: float) -> bool:
        return x <= 0 or (clearance > 0 and x < clearance - 1e-9)

    for outside in (gap.lo_m - 1e-6, gap.hi_m + 1e-6):
        assert not close(d(outside)), outside
    for inside in (gap.lo_m + 1e-6, gap.hi_m - 1e-6, 0.5 * (gap.lo_m + gap.hi_m)):
        assert close(d(inside)), inside


def test_the_docs_state_the_carriage_clearance_the_urdf_gives():
    """docs/safety.md states where the carriages touch (from the URDF's shapes) and the
    clearance kept between them."""
    (touch,) = carriage_gaps(_CARRY, 0.0)
    (kept,) = carriage_gaps(_CARRY, _BOX.search.arm_margin_m)
    text = (Path(__file__).parents[1] / "docs" / "safety.md").read_text()
    width = (touch.hi_m - touch.lo_m) / 2
    assert f"{width * 1000:.0f} mm" in text
    assert f"{(kept.hi_m - kept.lo_m) / 2 * 1000:.0f} mm" in text


def test_a_carry_rail_move_replays_clear_from_its_samples_alone(in_box):
    """Through the Planner: the approach ends at the transfer pose, the slide starts
    there and ends at the new rail, and its samples replay clear by the margin."""
    move = plan_rail_move(_PLANNER, _BOX, _CARRY, in_box, -0.55)
    a, s = move.approach.trajectory, move.slide.trajectory
    assert np.array_equal(a.positions[0], in_box)
    assert np.array_equal(a.positions[-1], s.positions[0])
    assert s.positions[-1, 0] == -0.55 and s.branch == a.branch == move.transfer.branch
    assert move.slide.certificate.ok
    d, pair = _replay_samples(_CARRY, s.positions, _BOX)
    assert d >= _BOX.search.arm_margin_m - 1e-9, pair
    assert d == pytest.approx(move.slide.certificate.min_clearance_m, abs=1e-6), pair


@pytest.mark.parametrize("angle_deg", [0.0, 30.0])
def test_a_weld_slide_into_the_box_replays_clear_from_its_samples_alone(angle_deg):
    """The weld arm, its gun at a torch angle, slides from its park rail into the box
    from the first transfer pose: certified, and clear replayed by brute force."""
    weld = _WELD.with_tool_angle(math.radians(angle_deg))
    here = replace_plane(_BOX, _WELD_PLANE)
    first = transfer_poses(weld, here, _WELD_PARK, 0.0)[0]
    s = slide(weld, here, first.q, 0.0)
    assert s.certificate.ok and s.trajectory.positions[-1, 0] == 0.0
    d, pair = _replay_samples(weld, s.trajectory.positions, _BOX)
    assert d >= _BOX.search.arm_margin_m - 1e-9, pair
    assert s.trajectory.min_clearance_m == pytest.approx(d, abs=1e-6), pair


def test_a_slide_into_a_box_wall_is_refused_naming_the_wall(in_box):
    """The weld arm with its gun inside the inner front side's section, slid into the
    box; the carry arm inside the box slid through its end wall."""
    q = ik_one(_WELD, (0.525, 0.4), _WELD_PLANE, "up")
    with pytest.raises(RailError) as e:
        slide(_WELD, replace_plane(_BOX, _WELD_PLANE), q, 0.0)
    msg = str(e.value)
    assert re.match(
        r"rail move of weld_arm from 0\.80 to 0\.00 m: weld_\w+ would be [\d.]+ mm inside "
        r"'inner front side' at rail 0\.\d\d m",
        msg,
    ), msg
    assert e.value.rail_m is not None and 0.0 <= e.value.rail_m <= _WELD_PARK
    walled = dataclasses.replace(_BOX, obstacles=_BOX.obstacles + (_side_wall(),))
    with pytest.raises(RailError, match=r"carry_arm from 0\.00 to 0\.50 m: carry_\w+ would be "):
        slide(_CARRY, walled, in_box, 0.5)
    with pytest.raises(RailError, match="'side wall'"):
        slide(_CARRY, walled, in_box, 0.5)
    # and where no pose of the plane can slide past it, the move says so
    with pytest.raises(RailError, match=r"no cell of the plane .* inside 'side wall'"):
        plan_rail_move(_PLANNER, walled, _CARRY, in_box, 0.5)


def test_a_slide_that_would_bring_the_carriages_together_is_refused_naming_both(in_box):
    """With the weld arm held at 0.50 m, the carry carriage may not end within the
    margin of it, nor pass it; both refusals name both carriages and the clearance."""
    near = dataclasses.replace(_CARRY, parked_q=_CARRY.parked_q | {"weld_rail": 0.5})
    with pytest.raises(RailError) as e:
        slide(near, _BOX, in_box, 0.45)
    assert re.search(
        r"carry_carriage would come within 5 mm of weld_carriage at rail 0\.40 m", str(e.value)
    ), e.value
    assert "carry_rail outside (0.395, 0.605) m while weld_rail is 0.50 m" in str(e.value)
    held = dataclasses.replace(_CARRY, parked_q=_CARRY.parked_q | {"weld_rail": 0.3})
    with pytest.raises(RailError, match="carry_carriage would pass weld_carriage at rail 0.20"):
        plan_rail_move(_PLANNER, _BOX, held, in_box, 0.55)
    # just short of the interval is allowed (and certified: the carriages 5 mm apart)
    s = slide(near, _BOX, in_box, 0.39)
    assert s.certificate.ok


@pytest.mark.parametrize(
    ("group", "rail_from", "rail_to"), [("carry_arm", 0.0, -0.55), ("weld_arm", _WELD_PARK, 0.0)]
)
def test_the_transfer_pose_found_is_clear_in_3d_along_the_whole_slide(group, rail_from, rail_to):
    """The first candidates, held at 5 mm steps of the rail from one end to the other,
    with the box's end wall added beyond the box: every pair keeps the margin."""
    arm = arm_of(_CARRY.model, group)
    scene = replace_plane(
        dataclasses.replace(_BOX, obstacles=_BOX.obstacles + (_side_wall(0.3),)),
        plane_of_rail(arm, rail_from),
    )
    cands = transfer_poses(arm, scene, rail_from, rail_to)
    assert cands
    n = math.ceil(abs(rail_to - rail_from) / DENSITY_M)
    obstacles = _obstacle_solids(scene)
    for cand in cands[:2]:
        rails = np.linspace(rail_from, rail_to, n + 1)
        for r in rails:
            d, pair = _REPLAY.min_distance(_cfg(arm, np.r_[r, cand.q[1:]]), obstacles)
            assert d >= scene.search.arm_margin_m - 1e-9, (cand.cell, r, pair, d)
            # the in-plane bound the pose was chosen by holds at every rail position
            assert d >= cand.clearance_bound_m - 1e-9, (cand.cell, r, pair, d)


_CARRIAGES = ("carry_carriage", "weld_carriage")
_REASONS = (
    r"must stay within \[-?\d\.\d\d, -?\d\.\d\d\] m",
    r"(carry|weld)_carriage would (come within 5 mm of|pass) (weld|carry)_carriage at rail "
    r"-?\d\.\d\d m",
    r"would (be [\d.]+ mm inside|touch|come within [\d.]+ mm of) \S.* at rail -?\d\.\d\d m",
    r"no cell of the plane holds",
    r"no transfer pose of the \d+ nearest the fold",
)


@settings(
    max_examples=15,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(
    group=st.sampled_from(["carry_arm", "weld_arm"]),
    rail_to=st.floats(-0.9, 1.6),
    held=st.floats(0.0, 1.0),
)
def test_any_rail_target_is_refused_with_a_named_reason_or_certified_clear(
    in_box, group, rail_to, held
):
    """The carry arm in the box (through the Planner), or the weld arm at its park rail
    (its first transfer pose, straight to the slide and the Certifier), the other arm
    held anywhere on its rail: a move to any rail target is either refused with one line
    that names the arm and why (and coal agrees where it says the carriages meet), or
    every sample of the slide keeps the margin in 3-D, the carriages apart by it."""
    margin = _BOX.search.arm_margin_m
    base = _CARRY if group == "carry_arm" else _WELD
    other = _WELD if group == "carry_arm" else _CARRY
    lo, hi = float(other.lower[0]), float(other.upper[0])  # held inside its own limits
    arm = dataclasses.replace(
        base, parked_q=base.parked_q | {other.joint_names[0]: lo + held * (hi - lo)}
    )
    r0 = 0.0 if group == "carry_arm" else _WELD_PARK
    try:
        if group == "carry_arm":
            q0 = in_box
            s = plan_rail_move(_PLANNER, _BOX, arm, q0, rail_to).slide
        else:
            here = replace_plane(_BOX, _WELD_PLANE)
            check_rail_move(arm, r0, rail_to, margin)
            cands = transfer_poses(arm, here, r0, rail_to)
            if not cands:
                raise no_transfer(arm, here, r0, rail_to)
            q0 = cands[0].q
            s = slide(arm, here, q0, rail_to)
    except RailError as e:
        msg = str(e)
        assert msg.startswith(f"rail move of {group} from {r0:.2f} to {rail_to:.2f} m: "), msg
        assert "\n" not in msg and any(re.search(r, msg) for r in _REASONS), msg
        if "must stay within" in msg:
            assert not arm.lower[0] <= rail_to <= arm.upper[0]
        elif "_carriage at rail" in msg:  # the carriages do come that close there
            d, _ = _REPLAY.min_distance(
                _cfg(arm, np.array([e.rail_m, 0.0, 0.0, 0.0])), [], only=_CARRIAGES
            )
            assert d < margin + 1e-6, (e.rail_m, d)
        return
    assert s.certificate.ok and s.certificate.min_clearance_m >= margin - 1e-9
    q = s.trajectory.positions
    assert q[-1, 0] == rail_to and np.abs(np.diff(q[:, 0])).max(initial=0) <= DENSITY_M + 1e-12
    for qi in q[:: max(1, len(q) // 10)]:
        d, pair = _REPLAY.min_distance(_cfg(arm, qi), [], only=_CARRIAGES)
        assert d >= margin - 1e-9, (qi[0], d)


def test_the_slide_benchmark_runs(tmp_path):
    """benchmarks/bench_slide.py end to end on one scene, once (no timing asserted)."""
    import json
    import sys

    sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
    try:
        import bench_slide
    finally:
        sys.path.pop(0)
    out = tmp_path / "s.json"
    assert bench_slide.main(["--scenes", "product_box", "--repeats", "1", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["arm"] for r in rows] == ["carry_arm", "weld_arm"]
    assert all(r["min_clearance_mm"] >= 5.0 and r["certify_ms"] > 0 for r in rows)


def test_transfer_poses_are_ordered_nearest_the_fold_and_deterministic():
    """Best first: the tool position of the SRDF park pose is the target, ties by elbow
    up first, then cell order; the same question gives the same answer."""
    from app.motion.kinematics import cup_xyz

    park = _CARRY.model.group_state("carry_arm", "park")
    q = np.array([0.0, *(park[n] for n in _CARRY.joint_names[1:])])
    fold = cup_xyz(_CARRY, q)[[0, 2]]
    a = transfer_poses(_CARRY, _BOX, 0.0, -0.55)
    b = transfer_poses(_CARRY, _BOX, 0.0, -0.55)
    assert [(c.cell, c.branch) for c in a] == [(c.cell, c.branch) for c in b]
    keys = [(float(np.linalg.norm(np.array(c.xz_m) - fold)), c.branch != "up", c.cell) for c in a]
    assert keys == sorted(keys)
    assert all(c.clearance_bound_m >= _BOX.search.arm_margin_m for c in a)
