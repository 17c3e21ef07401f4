"""Weld seams: the nozzle's path at the standoff and the torch angle (yourdfpy's FK),
its timing at the weld speed, refusals naming the seam and the sample, and the gun
allowed near the seam's two parts (coal, brute force) while everything else keeps the
margin."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import coal
import numpy as np
import pytest
import yourdfpy
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from test_trajectory import _coal_shape

from app.errors import SeamError
from app.motion.arm import arm_of, load_robot
from app.motion.weld import SAMPLE_STEP_M, weld_path
from app.planning.seam import gun_link, plan_seam
from app.scene.shapes import RectShape
from app.scene.weld import Seam

MARGIN_M = 0.005
ACCEL = 2.0
# A bottom plate and a workpiece on it; the seams run along the part's front foot.
BOTTOM = ("bottom", (0.35, 0.10, 1.05, 0.19), (-0.30, 0.30))
PART = ("workpiece", (0.70, 0.19, 0.80, 0.23), (-0.05, 0.05))
BETWEEN = ("workpiece", "bottom")


def _rail_seam(**kw) -> Seam:
    """Along the rail, in the corner of the part's front face and the bottom."""
    args = dict(torch_angle_deg=45.0, between=BETWEEN) | kw
    return Seam("front edge", (0.70, -0.05, 0.19), (0.70, 0.05, 0.19), **args)


def _plane_seam(**kw) -> Seam:
    """In the plane y = 0, along the bottom up to the part's front face."""
    args = dict(torch_angle_deg=30.0, between=BETWEEN) | kw
    return Seam("foot", (0.60, 0.0, 0.19), (0.70, 0.0, 0.19), **args)


@pytest.fixture(scope="module")
def weld():
    """The weld arm, the carry arm parked."""
    return arm_of(load_robot().model, "weld_arm")


@pytest.fixture(scope="module")
def urdf(weld):
    return yourdfpy.URDF.load(weld.urdf_path, load_meshes=False)


def _scene(*extra):
    obstacles = [BOTTOM, PART, *extra]
    return [RectShape(r, d) for _, r, d in obstacles], [n for n, _, _ in obstacles]


def _tool_poses(urdf, path) -> np.ndarray:
    """(n, 4, 4) yourdfpy's world pose of the gun's tool frame at every sample."""
    arm = path.arm
    out = []
    for q in path.positions:
        urdf.update_cfg(dict(zip(arm.urdf_joint_order, arm.full_cfg(q), strict=True)))
        out.append(urdf.get_transform(arm.link_names[4], "base_link"))
    return np.array(out)


def _check_on_seam(urdf, path) -> None:
    """Every weld sample: the nozzle's end the standoff back from a point of the seam
    along the gun's +z (1e-6 m), the gun at the torch angle, samples <= 1 mm apart."""
    seam = path.seam
    lo, hi = path.weld_span
    T = _tool_poses(urdf, path)
    a, b = np.array(seam.from_xyz_m), np.array(seam.to_xyz_m)
    u = (b - a) / np.linalg.norm(b - a)
    aimed = T[lo : hi + 1, :3, 3] + seam.standoff_m * T[lo : hi + 1, :3, 2]
    along = (aimed - a) @ u
    off = aimed - a - along[:, None] * u
    assert np.abs(off).max() <= 1e-6
    assert along.min() >= -1e-6 and along.max() <= np.linalg.norm(b - a) + 1e-6
    assert abs(along[0]) <= 1e-6 and abs(along[-1] - np.linalg.norm(b - a)) <= 1e-6
    # the gun's +z: in the plane (no y), turned by the torch angle from straight down
    np.testing.assert_allclose(T[:, 1, 2], 0.0, atol=1e-9)
    angle = np.arctan2(T[:, 0, 2], -T[:, 2, 2])
    np.testing.assert_allclose(angle, math.radians(seam.torch_angle_deg), atol=1e-9)
    steps = np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1)
    assert steps.max() <= SAMPLE_STEP_M + 1e-9
    # approach and retreat: straight along the gun's axis
    for s0, s1 in (path.spans[0], path.spans[2]):
        d = np.diff(T[s0 : s1 + 1, :3, 3], axis=0)
        cross = np.cross(d, T[s0, :3, 2])
        assert np.abs(cross).max() <= 1e-9


@pytest.mark.parametrize("make", [_rail_seam, _plane_seam])
def test_the_nozzle_follows_the_seam_at_the_standoff_and_the_torch_angle(weld, urdf, make):
    """yourdfpy's FK of every weld sample puts the nozzle's end 15 mm back from the seam
    along the gun, at the torch angle, samples <= 1 mm apart; the rail seam moves the
    rail joint alone."""
    path = weld_path(weld, make(), ACCEL)
    _check_on_seam(urdf, path)
    lo, hi = path.weld_span
    if make is _rail_seam:
        moved = np.ptp(path.positions[lo : hi + 1], axis=0)
        assert moved[0] == pytest.approx(0.10) and np.all(moved[1:] == 0.0)


@settings(max_examples=15, deadline=None)
@given(
    x0=st.floats(0.45, 0.75),
    z0=st.floats(0.15, 0.45),
    dx=st.floats(-0.1, 0.1),
    dz=st.floats(-0.1, 0.1),
    angle=st.floats(-45.0, 45.0),
    standoff=st.floats(0.0, 0.03),
)
def test_any_plane_seam_is_followed_or_refused_naming_it(
    weld, urdf, x0, z0, dx, dz, angle, standoff
):
    """A random seam in a plane: either refused (naming the seam and a sample) or
    followed exactly, as yourdfpy sees it."""
    if math.hypot(dx, dz) < 1e-3:
        dx = 0.01
    seam = Seam("s", (x0, 0.1, z0), (x0 + dx, 0.1, z0 + dz), angle, 0.01, standoff)
    try:
        path = weld_path(weld, seam, ACCEL)
    except SeamError as e:
        assert re.match(r"seam 's': (approach|weld|retreat) sample \d+ of \d+, nozzle at", str(e))
        return
    _check_on_seam(urdf, path)


@pytest.mark.parametrize("make", [_rail_seam, _plane_seam])
def test_the_weld_moves_at_the_weld_speed_between_its_ramps(weld, urdf, make):
    """Finite differences of the aimed point over time give the weld speed wherever the
    ramps at the ends are over; every joint stays within its velocity and acceleration
    limits; each phase starts and ends at rest."""
    seam = make(speed_mps=0.02)
    path = weld_path(weld, seam, ACCEL)
    lo, hi = path.weld_span
    T = _tool_poses(urdf, path)[lo : hi + 1]
    aimed = T[:, :3, 3] + seam.standoff_m * T[:, :3, 2]
    t = path.times_s[lo : hi + 1]
    speed = np.linalg.norm(np.diff(aimed, axis=0), axis=1) / np.diff(t)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(aimed, axis=0), axis=1))])
    ramp = 0.001 + 1e-9  # the ramps' length (the accelerations need no longer ones here)
    cruise = (s[:-1] >= ramp) & (s[1:] <= s[-1] - ramp)
    assert cruise.sum() >= len(speed) - 2 * math.ceil(ramp / SAMPLE_STEP_M) - 2
    np.testing.assert_allclose(speed[cruise], 0.02, rtol=1e-6)
    assert speed.max() <= 0.02 * (1 + 1e-6)
    assert np.all(np.diff(path.times_s) > 0)
    assert np.all(np.abs(path.velocities) <= path.arm.velocity + 1e-12)
    assert np.all(np.abs(path.accelerations) <= ACCEL + 1e-12)
    # the joints' own finite differences stay within the velocity limits too
    rate = np.abs(np.diff(path.positions, axis=0)) / np.diff(path.times_s)[:, None]
    assert np.all(rate <= path.arm.velocity * (1 + 1e-9))
    for a, b in path.spans:
        assert np.all(path.velocities[[a, b]] == 0.0)


def test_a_seam_out_of_reach_is_refused_naming_it_and_the_first_sample_beyond(weld):
    """A seam running away from the arm is refused at the first weld sample whose wrist
    lies beyond the two links' reach (geometry, not the IK), with that sample's place."""
    seam = Seam("far end", (0.60, 0.0, 0.19), (1.00, 0.0, 0.19), 0.0, 0.01, 0.015)
    with pytest.raises(SeamError) as e:
        weld_path(weld, seam, ACCEL)
    m = re.match(
        r"seam 'far end': weld sample (\d+) of (\d+), nozzle at \(([-\d.]+), ([-\d.]+), "
        r"([-\d.]+)\) m: elbow (up|down): out of reach$",
        str(e.value),
    )
    assert m, str(e.value)
    k, n = int(m.group(1)), int(m.group(2))
    assert n == 401
    # the wrist axis 0.16 m up the gun from the nozzle (straight down): its distance
    # from the shoulder passes the reach between sample k - 1 and sample k
    reach = weld.upper_arm_m + weld.forearm_m
    x = 0.60 + (np.array([k - 2, k - 1]) * 0.001)
    wrist = np.stack([x, np.full(2, 0.19 + 0.015 + 0.16)], axis=1)
    d = np.linalg.norm(wrist - weld.shoulder_xz_m, axis=1)
    assert d[0] <= reach < d[1]
    assert float(m.group(3)) == pytest.approx(x[1], abs=1e-3)


def test_a_weld_speed_a_joint_cannot_follow_is_refused_naming_the_joint(weld):
    """At 2 m/s the elbow would exceed its limit: refused naming it, its rate and limit."""
    seam = _plane_seam(speed_mps=2.0)
    with pytest.raises(SeamError) as e:
        weld_path(weld, seam, ACCEL)
    m = re.match(
        r"seam 'foot': weld sample \d+ of 101, nozzle at .* m: elbow (?:up|down): at the weld speed 2 m/s "
        r"(weld_\w+) would move at ([\d.]+) rad/s, over its limit ([\d.]+) rad/s$",
        str(e.value),
    )
    assert m, str(e.value)
    j = weld.joint_names.index(m.group(1))
    assert float(m.group(2)) > float(m.group(3)) == weld.velocity[j]
    slow = weld_path(weld, _plane_seam(), ACCEL)  # the same line at 10 mm/s
    lo, hi = slow.weld_span
    rate = np.abs(np.diff(slow.positions[lo : hi + 1, j])) / 0.001 * 2.0
    assert rate.max() > weld.velocity[j]


def test_a_seam_that_leaves_the_plane_is_refused(weld):
    with pytest.raises(SeamError, match=r"seam 'skew': .* neither along the rail"):
        weld_path(weld, Seam("skew", (0.6, 0.0, 0.2), (0.7, 0.1, 0.2)), ACCEL)


def test_a_seam_through_an_obstacle_is_refused_naming_it_and_how_deep(weld):
    """A clamp across the seam: the gun runs into it; the refusal names the clamp."""
    shapes, names = _scene(("clamp", (0.64, 0.19, 0.66, 0.40), (-0.30, 0.30)))
    with pytest.raises(SeamError) as e:
        plan_seam(weld, _plane_seam(), shapes, names, MARGIN_M, ACCEL)
    assert re.match(
        r"seam 'foot': (approach|weld|retreat) sample \d+ of \d+, nozzle at .* m: "
        r"elbow (up|down): weld_\w+ and 'clamp' overlap by [\d.]+ mm \(3-D check, t = [\d.]+ s\)$",
        str(e.value),
    ), str(e.value)


@pytest.mark.parametrize("make", [_rail_seam, _plane_seam])
def test_the_gun_may_come_near_the_seam_s_parts_but_never_touch_them(weld, make):
    """Standoff 0 puts the nozzle into the corner: refused, naming the part it cuts;
    the default 15 mm passes, closer to the parts than the margin, the rest kept at it."""
    shapes, names = _scene()
    with pytest.raises(SeamError) as e:
        plan_seam(weld, make(standoff_m=0.0), shapes, names, MARGIN_M, ACCEL)
    assert re.search(
        r": weld_tip cuts [\d.]+ mm into '(workpiece|bottom)' \(it may come near", str(e.value)
    )
    plan = plan_seam(weld, make(), shapes, names, MARGIN_M, ACCEL)
    cert = plan.certificate
    assert cert.ok and 0.0 < cert.near_min_m < MARGIN_M
    assert cert.near_pair[0] == gun_link(weld) == "weld_tip"
    assert cert.min_clearance_m >= MARGIN_M


def _replay(weld, path, obstacles, between, gun) -> tuple[float, float]:
    """(closest allowed-near distance, closest other distance) of every sample of a weld
    motion, brute force: yourdfpy's FK of the whole robot, coal on every URDF collision
    primitive, every pair the SRDF does not disable and every primitive against every
    obstacle box (the static robot parts too)."""
    u = yourdfpy.URDF.load(weld.urdf_path, load_meshes=False)
    srdf = weld.urdf_path.rsplit(".", 1)[0] + ".srdf"
    off = {
        frozenset((e.get("link1"), e.get("link2")))
        for e in ET.parse(srdf).getroot().iter("disable_collisions")
    }
    prims = [
        (name, c.origin if c.origin is not None else np.eye(4), _coal_shape(c.geometry))
        for name, link in u.link_map.items()
        for c in link.collisions
    ]
    solids = []
    for name, (x0, z0, x1, z1), (y0, y1) in obstacles:
        lo, hi = np.array([x0, y0, z0]), np.array([x1, y1, z1])
        T = np.eye(4)
        T[:3, 3] = (lo + hi) / 2
        solids.append((name, coal.Box(*(hi - lo)), T))
    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    req.gjk_tolerance = 1e-12
    tf = lambda T: coal.Transform3s(T[:3, :3], T[:3, 3])  # noqa: E731
    near = other = math.inf
    for q in path.positions:
        u.update_cfg(dict(zip(weld.urdf_joint_order, path.arm.full_cfg(q), strict=True)))
        placed = [(ln, s, u.get_transform(ln, "base_link") @ T0) for ln, T0, s in prims]
        for i, (la, sa, ta) in enumerate(placed):
            for lb, sb, tb in placed[i + 1 :]:
                if la != lb and frozenset((la, lb)) not in off:
                    d = coal.distance(sa, tf(ta), sb, tf(tb), req, coal.DistanceResult())
                    other = min(other, d)
            for on, ob, oT in solids:
                d = coal.distance(sa, tf(ta), ob, tf(oT), req, coal.DistanceResult())
                if la == gun and on in between:
                    near = min(near, d)
                else:
                    other = min(other, d)
    return near, other


@pytest.mark.parametrize("make", [_rail_seam, _plane_seam])
def test_a_certified_weld_replays_clear_from_its_samples_brute_force(weld, make):
    """Every sample of a certified weld motion, checked pair by pair with yourdfpy and
    coal: the gun against the seam's two parts above 0, everything else at the margin;
    the certificate's figures are no larger than the brute-force ones."""
    shapes, names = _scene()
    plan = plan_seam(weld, make(), shapes, names, MARGIN_M, ACCEL)
    near, other = _replay(weld, plan.path, [BOTTOM, PART], BETWEEN, "weld_tip")
    assert near > 0.0 and other >= MARGIN_M - 1e-9
    assert near < MARGIN_M  # the allowance is what lets this seam be welded
    assert plan.certificate.near_min_m <= near + 1e-9
    assert plan.certificate.min_clearance_m <= other + 1e-9


@settings(max_examples=20, deadline=None)
@given(
    u=st.lists(st.floats(0.0, 1.0), min_size=4, max_size=4),
    step=st.lists(st.floats(-0.05, 0.05), min_size=4, max_size=4),
    angle=st.floats(-1.0, 1.0),
    held=st.booleans(),
)
def test_no_point_of_the_gun_strays_between_two_samples_beyond_the_bound(
    weld, urdf, u, step, angle, held
):
    """Linear in joint space between two configurations (the gun's angle held, or not),
    every corner of the gun's primitives (yourdfpy's FK, 50 points along the step) at
    fraction f lies within f C + e of where it started and (1 - f) C + e of where it
    ends: the bound that keeps the gun off the seam's parts between samples (to 1e-9 m,
    the FK cross-check's tolerance: yourdfpy's FK is noisier than that far below)."""
    from app.motion.certify import Certifier

    arm = weld.with_tool_angle(angle)  # rad
    q0 = arm.lower + np.array(u) * (arm.upper - arm.lower)
    q1 = np.clip(q0 + np.array(step), arm.lower, arm.upper)
    if held:  # the wrist makes up for the shoulder and elbow: the gun's angle is kept
        q1[3] = q0[3] - (q1[1] - q0[1]) - (q1[2] - q0[2])
    C, e = (float(v[0]) for v in Certifier(arm, 0.0)._tool_travel(np.stack([q0, q1])))
    # steps of 0.1 mm and more (the weld's are ~1 mm): far below, yourdfpy's FK of
    # nearby configurations is not linear to 1e-9 m
    assume(C >= 1e-4)
    corners = []
    for c in urdf.link_map["weld_tip"].collisions:
        g = c.geometry.cylinder
        T0 = c.origin if c.origin is not None else np.eye(4)
        for a in np.linspace(0, 2 * math.pi, 8, endpoint=False):
            for z in (-g.length / 2, g.length / 2):
                corners.append(T0 @ [g.radius * math.cos(a), g.radius * math.sin(a), z, 1.0])
    P = np.array(corners).T
    pts = []
    for f in np.linspace(0.0, 1.0, 50):
        q = q0 + f * (q1 - q0)
        urdf.update_cfg(dict(zip(arm.urdf_joint_order, arm.full_cfg(q), strict=True)))
        pts.append((urdf.get_transform("weld_tip", "base_link") @ P)[:3])
    for f, p in zip(np.linspace(0.0, 1.0, 50), pts, strict=True):
        assert np.linalg.norm(p - pts[0], axis=0).max() <= f * C + e + 1e-9
        assert np.linalg.norm(p - pts[-1], axis=0).max() <= (1 - f) * C + e + 1e-9


def test_the_approach_starts_and_the_retreat_ends_with_the_margin_kept(weld):
    """Where the planner's moves before and after meet the weld motion, the gun keeps
    the margin from the seam's parts too: a 1 mm approach is refused, 30 mm pass."""
    shapes, names = _scene()
    with pytest.raises(SeamError) as e:
        plan_seam(weld, _rail_seam(), shapes, names, 0.01, ACCEL, approach_m=0.001)
    assert re.match(
        r"seam 'front edge': approach sample 1 of 2, nozzle at .* m: elbow up: the gun is [\d.]+ mm "
        r"from '(workpiece|bottom)' here, within the margin \(10 mm\)",
        str(e.value),
    ), str(e.value)
    plan = plan_seam(weld, _rail_seam(), shapes, names, 0.01, ACCEL)
    assert plan.certificate.near_clearance_m[[0, -1]].min() >= 0.01
    assert plan.certificate.near_min_m < 0.01


def test_a_weld_certificate_exports_the_allowed_near_distance_apart(weld):
    """The exported certificate of a weld motion carries the gun's distance to the
    seam's parts in its own block; the margin figure is the other pairs'."""
    import json

    from app.motion.weld import approach_start, retreat_end
    from app.planning.export import certificate_to_dict

    shapes, names = _scene()
    plan = plan_seam(weld, _plane_seam(), shapes, names, MARGIN_M, ACCEL)
    doc = json.loads(json.dumps(certificate_to_dict(plan.certificate)))
    near = doc["allowed_near"]
    assert near["closest"]["link"] == "weld_tip" and near["closest"]["other"] in BETWEEN
    assert 0.0 < near["bound_m"] <= near["min_distance_m"] < MARGIN_M <= doc["min_clearance_m"]
    np.testing.assert_allclose(plan.path.tip_xyz_m[0], approach_start(plan.path.seam), atol=1e-12)
    np.testing.assert_allclose(plan.path.tip_xyz_m[-1], retreat_end(plan.path.seam), atol=1e-12)


@settings(max_examples=6, deadline=None)
@given(
    angle=st.floats(0.0, 60.0),
    standoff=st.floats(0.0, 0.03),
    rail=st.booleans(),
)
def test_any_certified_weld_replays_clear_and_any_refusal_names_the_seam(
    weld, angle, standoff, rail
):
    """A random torch angle and standoff on either seam: certified, and then clear by the
    brute-force replay (the gun above 0 from the seam's parts, the rest at the margin),
    or refused with one line naming the seam and a sample."""
    shapes, names = _scene()
    make = _rail_seam if rail else _plane_seam
    seam = make(torch_angle_deg=angle, standoff_m=standoff)
    try:
        plan = plan_seam(weld, seam, shapes, names, MARGIN_M, ACCEL)
    except SeamError as e:
        assert re.match(rf"seam {seam.name!r}: (approach|weld|retreat) sample \d+ of \d+, ", str(e))
        assert "\n" not in str(e)
        return
    near, other = _replay(weld, plan.path, [BOTTOM, PART], BETWEEN, "weld_tip")
    assert near > 0.0 and other >= MARGIN_M - 1e-9


def test_a_rail_seam_faster_than_the_rail_joint_is_refused_naming_it(weld):
    """Along the rail the weld speed is the rail joint's own: above its URDF limit the
    seam is refused naming weld_rail; at the limit it passes, at that speed between
    its ramps; too fast to ramp up and down within 0.1 m, it is refused saying so."""
    limit = float(weld.velocity[0])
    with pytest.raises(SeamError) as e:
        weld_path(weld, _rail_seam(speed_mps=limit * 1.2), ACCEL)
    assert re.search(
        rf"weld sample \d+ of 101, .*: at the weld speed {limit * 1.2:g} m/s weld_rail would "
        rf"move at {limit * 1.2:.3g} m/s, over its limit {limit:g} m/s$",
        str(e.value),
    ), str(e.value)
    path = weld_path(weld, _rail_seam(speed_mps=limit), ACCEL * 10)
    lo, hi = path.weld_span
    assert np.abs(path.velocities[lo : hi + 1, 0]).max() == pytest.approx(limit)
    assert np.all(np.abs(path.accelerations) <= ACCEL * 10 + 1e-12)
    with pytest.raises(SeamError, match=r"weld sample 1 of 101, .* too short to reach the weld"):
        weld_path(weld, _rail_seam(speed_mps=limit), ACCEL)


def test_a_scene_s_seams_plan_from_its_weld_keys(weld):
    """Seams as a scene file gives them (the job's default torch angle, a seam's own,
    the default speed and standoff) plan among the scene's obstacles at its margin."""
    from app.planning.seam import plan_step_seam
    from app.scene import parse_scene

    doc = {
        "name": "seams",
        "plane": {"origin": [0.05, 0.10], "size": [1.0, 0.9], "rail": 0.0},
        "grid": [20, 20],
        "obstacles": [{"name": n, "rect": list(r), "depth": list(d)} for n, r, d in (BOTTOM, PART)],
        "start": [0.15, 0.40],
        "goal": [0.60, 0.40],
        "weld": {
            "torch_angle_deg": 45,
            "seams": [
                {"name": "front edge", "from": [0.70, -0.05, 0.19], "to": [0.70, 0.05, 0.19],
                 "between": list(BETWEEN)},
                {"from": [0.60, 0.0, 0.19], "to": [0.70, 0.0, 0.19], "torch_angle_deg": 30,
                 "between": list(BETWEEN)},
            ],
        },
    }  # fmt: skip
    scene = parse_scene(doc)
    for seam, kind in zip(scene.weld.seams, ("rail", "plane"), strict=True):
        plan = plan_step_seam(scene, weld, seam)
        assert seam.kind == kind and plan.certificate.ok
        assert plan.certificate.margin_m == scene.search.arm_margin_m
        assert plan.path.arm.tool_angle_rad == pytest.approx(math.radians(seam.torch_angle_deg))
    assert [s.name for s in scene.weld.seams] == ["front edge", "seam 2"]


def test_a_rail_seam_past_the_rail_s_end_is_refused_at_the_first_sample_beyond(weld):
    """Along the rail towards its upper limit: refused at the first weld sample whose
    plane lies beyond it (the URDF's limit, from the sample's y), naming weld_rail."""
    upper = float(weld.upper[0])
    seam = Seam("long", (0.60, 1.30, 0.19), (0.60, 1.50, 0.19), 0.0, 0.01, 0.015)
    with pytest.raises(SeamError) as e:
        weld_path(weld, seam, ACCEL)
    m = re.match(
        r"seam 'long': weld sample (\d+) of 201, nozzle at \(0\.600, ([\d.]+), 0\.205\) m: "
        rf"elbow (up|down): weld_rail would be ([\d.]+), outside its limits \[-0\.200, {upper:.3f}\]$",
        str(e.value),
    )
    assert m, str(e.value)
    k = int(m.group(1))
    y = 1.30 + (np.array([k - 2, k - 1])) * 0.001  # samples k - 1 and k
    rail = y - weld.plane_y_offset_m  # rail_sign +1 on this robot
    assert rail[0] <= upper + 1e-12 < rail[1]
    assert float(m.group(4)) == pytest.approx(rail[1], abs=1e-3)
