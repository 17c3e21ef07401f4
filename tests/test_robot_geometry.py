"""The robot description tells the truth: the side-by-side layout it claims, primitives
whose 3-D distances the in-plane model gets right (or errs safe on), every drawn vertex
inside the checked geometry, and an SRDF that only skips pairs that are joined or
cannot come within its threshold."""

from __future__ import annotations

import itertools
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yourdfpy
from app.robot import make_meshes, make_srdf
from app.robot import self_collision as sc
from app.robot.side_by_side import side_by_side
from shapely.geometry import Point, Polygon

from app.motion.kinematics import fk, load_robot
from app.motion.robot import CollisionPrimitive, default_urdf_path, load_robot_model

CARRY_MOVING = (
    "carry_carriage",
    "carry_upper_arm",
    "carry_forearm",
    "carry_wrist_link",
    "carry_cup",
)
INSIDE_TOL_M = 1e-9
FRESH_SEED = 20_251_216
"""Not make_srdf.SEED: the check must not see the configurations the SRDF was made from."""
FRESH_N = 2_000


@pytest.fixture(scope="module")
def model():
    return sc.load_shapes()


@pytest.fixture(scope="module")
def urdf():
    """The same URDF read by yourdfpy: the geometry rules below are checked on another
    reader's view of the file than the generators'."""
    return yourdfpy.URDF.load(default_urdf_path(), load_meshes=False)


@pytest.fixture(scope="module")
def disabled():
    """{(link1, link2) sorted: reason} of the SRDF's disable_collisions entries."""
    return {sc.key(*sorted(p)): reason for p, reason in load_robot_model().disabled_pairs.items()}


@pytest.fixture(scope="module")
def fresh_poses(model):
    """(n, L, 4, 4) link poses of a fresh random sample."""
    q = sc.sample_configurations(model, FRESH_N, FRESH_SEED)
    return sc.link_poses(model, q)


@pytest.fixture(scope="module")
def fresh(model, fresh_poses):
    """Signed distance of every non-adjacent link pair on the fresh sample:
    (pairs, (n, P)). Adjacent pairs are left out: they overlap by design at their
    joint (see the elbow test for what else they may not do)."""
    adjacent = sc.adjacent_pairs(model)
    pairs = [p for p in sc.all_pairs(model) if p not in adjacent]
    return pairs, sc.pair_distances(model, fresh_poses, pairs, make_srdf.THRESHOLD_M)


def _collisions(model, urdf):
    for link, prims in model.prims.items():
        for p, col in zip(prims, urdf.link_map[link].collisions, strict=True):
            assert p.name == col.name, (link, p.name)
            yield link, p, col


# ---------------------------------------------------------------- primitive rules


def test_every_link_with_a_drawing_has_collision_primitives_only(urdf):
    """URDF box, cylinder or sphere only (no collision meshes), and every drawn link
    has collision geometry."""
    for name, link in urdf.link_map.items():
        if link.visuals:
            assert link.collisions, name
        for col in link.collisions:
            g = col.geometry
            assert g.mesh is None, (name, col.name)
            assert sum(x is not None for x in (g.box, g.cylinder, g.sphere)) == 1, (name, col.name)


def test_primitives_turn_about_y_only(model, urdf):
    """Each origin rotates about the link's y axis only (a cylinder may instead lie
    along y); any y offset is allowed (the housings span two planes)."""
    for link, _p, col in _collisions(model, urdf):
        T = col.origin if col.origin is not None else np.eye(4)
        R = T[:3, :3]
        about_y = abs(R[1, 1] - 1.0) < 1e-12
        along_y = col.geometry.cylinder is not None and abs(abs(R[1, 2]) - 1.0) < 1e-12
        assert about_y or along_y, (link, col.name, R)


def test_primitives_stay_symmetric_about_a_plane_y_const_in_every_configuration(model, urdf):
    """In the world frame, at random configurations: a cylinder's axis is along or
    across world y, a box has an edge along world y. So each primitive is symmetric
    about a plane y = const of its own, and its section by that plane is its shadow
    on the x-z plane (what the distance test below builds on)."""
    q = sc.sample_configurations(model, 50, 3)
    poses = sc.link_poses(model, q)
    y = np.array([0.0, 1.0, 0.0])
    for link, p, col in _collisions(model, urdf):
        R = (poses[:, model.links.index(link)] @ p.T_link_prim)[:, :3, :3]
        if col.geometry.cylinder is not None:
            c = np.abs(R[:, :, 2] @ y)
            assert np.all((c < 1e-9) | (c > 1 - 1e-9)), (link, col.name)
        elif col.geometry.box is not None:
            assert np.all(np.abs(R[:, 1, :]).max(axis=1) > 1 - 1e-9), (link, col.name)


def _y_span(model, poses, link, name):
    """(n,) lowest and highest world y of one primitive."""
    p = next(p for p in model.prims[link] if p.name == name)
    return sc.y_extent(p, poses[:, model.links.index(link)] @ p.T_link_prim)


@pytest.mark.parametrize(
    ("arm", "tool", "root"),
    [("carry", "carry_cup", "tool_shaft"), ("weld", "weld_tip", "gun_body")],
)
def test_side_by_side_layout(model, urdf, arm, tool, root):
    """The upper arm, the wrist link and the tool lie in the plane of the rail
    position, the forearm in the plane d beside it (elbow origin y = d, wrist origin
    y = -d, no other joint offsets y), and the elbow housing and the wrist hub each
    span from the far side of one plane's member to the far side of the other's (the
    hub: from the tool's root, which starts inside it, to the forearm)."""
    jm = urdf.joint_map
    d = jm[f"{arm}_elbow"].origin[1, 3]
    assert d > 0 and jm[f"{arm}_wrist"].origin[1, 3] == -d
    for j in jm.values():
        if j.name.startswith(arm) and j.name not in (f"{arm}_elbow", f"{arm}_wrist"):
            assert j.origin is None or j.origin[1, 3] == 0.0, j.name
    q = sc.sample_configurations(model, 50, 4)
    poses = sc.link_poses(model, q)
    plane = q[:, model.joint_names.index(f"{arm}_rail")]
    centre = {
        (link, p.name): (poses[:, model.links.index(link)] @ p.T_link_prim)[:, 1, 3] - plane
        for link in (f"{arm}_upper_arm", f"{arm}_forearm", tool)
        for p in model.prims[link]
    }
    np.testing.assert_allclose(centre[(f"{arm}_upper_arm", "tube")], 0.0, atol=1e-12)
    np.testing.assert_allclose(centre[(f"{arm}_forearm", "tube")], d, atol=1e-12)
    for p in model.prims[tool]:
        np.testing.assert_allclose(centre[(tool, p.name)], 0.0, atol=1e-12, err_msg=p.name)
    upper = _y_span(model, poses, f"{arm}_upper_arm", "tube")
    fore = _y_span(model, poses, f"{arm}_forearm", "tube")
    shaft = _y_span(model, poses, tool, root)
    for link, name, lo, hi in [
        (f"{arm}_upper_arm", "elbow_housing", upper[0], fore[1]),
        (f"{arm}_wrist_link", "wrist_hub", shaft[0], fore[1]),
    ]:
        h_lo, h_hi = _y_span(model, poses, link, name)
        assert np.all(h_lo <= lo + 1e-12) and np.all(h_hi >= hi - 1e-12), (link, name)


def test_the_cup_works_in_the_plane_of_the_rail_position():
    """The joint offsets along y cancel: the cup face is at world y = rail."""
    arm = load_robot()
    assert arm.plane_y_offset_m == pytest.approx(0.0, abs=1e-15)
    q = np.array([0.37, 1.2, -2.0, 0.4])
    assert fk(arm, q)["carry_cup"][1, 3] == pytest.approx(0.37, abs=1e-12)


def test_each_forearm_clears_what_shares_the_upper_arms_plane_by_the_threshold(model):
    """Along y, whatever the joints do: the forearm tube clears its upper arm's tube
    (the joint's elbow housing aside) and its tool by at least make_srdf's threshold,
    so nothing of one plane reaches into the other but the housings."""
    q = sc.sample_configurations(model, 50, 6)
    beside = {b.pair: b for b in side_by_side(model, q, make_srdf.THRESHOLD_M)}
    assert set(beside) == {
        ("carry_cup", "carry_forearm"),
        ("carry_forearm", "carry_upper_arm"),
        ("weld_forearm", "weld_tip"),
        ("weld_forearm", "weld_upper_arm"),
    }
    for b in beside.values():
        assert b.gap_y_m >= make_srdf.THRESHOLD_M - 1e-9, b
    assert beside[("carry_forearm", "carry_upper_arm")].housings == ("elbow_housing",)
    assert beside[("carry_cup", "carry_forearm")].housings == ()


def test_nothing_reaches_below_the_cup_face(model, urdf):
    """In the cup frame (+z points down, out of the face) no primitive has a point with
    z > 0: the face is the cup's lowest point."""
    for p, col in zip(model.prims["carry_cup"], urdf.link_map["carry_cup"].collisions, strict=True):
        T, g = p.T_link_prim, col.geometry
        if g.sphere is not None:
            low = T[2, 3] + g.sphere.radius
        elif g.cylinder is not None:
            a = abs(T[2, 2])
            low = T[2, 3] + a * g.cylinder.length / 2 + g.cylinder.radius * np.sqrt(1 - a * a)
        else:
            low = T[2, 3] + np.abs(T[2, :3]) @ (np.asarray(g.box.size) / 2)
        assert low <= 1e-12, (p.name, low)


# ---------------------------------------------------------------- drawing inside geometry


def _inside(p_prim: np.ndarray, col) -> np.ndarray:
    g = col.geometry
    if g.sphere is not None:
        return np.linalg.norm(p_prim, axis=1) <= g.sphere.radius + INSIDE_TOL_M
    if g.cylinder is not None:
        radial = np.hypot(p_prim[:, 0], p_prim[:, 1]) <= g.cylinder.radius + INSIDE_TOL_M
        return radial & (np.abs(p_prim[:, 2]) <= g.cylinder.length / 2 + INSIDE_TOL_M)
    return np.all(np.abs(p_prim) <= np.asarray(g.box.size) / 2 + INSIDE_TOL_M, axis=1)


def test_every_visual_component_lies_inside_one_collision_primitive(urdf):
    """Each connected piece of each visual mesh (as loaded from its file, vertices
    merged) has all its vertices inside a single collision primitive of its own link,
    in the link frame: a convex primitive then holds the whole piece."""
    folder = Path(default_urdf_path()).parent
    n_visuals = 0
    for name, link in urdf.link_map.items():
        for vis in link.visuals:
            mesh = trimesh.load(folder / vis.geometry.mesh.filename, force="mesh")
            assert isinstance(mesh, trimesh.Trimesh)
            T_vis = vis.origin if vis.origin is not None else np.eye(4)
            # Pieces joined by a shared vertex count as one (stricter than by edges).
            labels = trimesh.graph.connected_component_labels(
                mesh.edges, node_count=len(mesh.vertices)
            )
            n_visuals += 1
            for label in np.unique(labels):
                v = trimesh.transform_points(mesh.vertices[labels == label], T_vis)
                homes = [
                    col.name
                    for col in link.collisions
                    if _inside(trimesh.transform_points(v, np.linalg.inv(col.origin)), col).all()
                ]
                assert homes, f"{name}: a piece of {vis.geometry.mesh.filename} sticks out"
    assert n_visuals == 12


def test_meshes_on_disk_are_what_make_meshes_draws_from_the_urdf():
    """The committed meshes match the URDF's current primitives (rerun make_meshes)."""
    model = load_robot_model()
    out = Path(default_urdf_path()).parent / "meshes"
    for stem, want in make_meshes.build_meshes(model).items():
        got = trimesh.load(out / f"{stem}.stl", force="mesh")
        assert isinstance(got, trimesh.Trimesh)
        lo, hi = np.sort(got.vertices, axis=0), np.sort(want.vertices, axis=0)
        assert got.bounds == pytest.approx(want.bounds, abs=1e-6), stem
        assert len(got.faces) == len(want.faces), stem
        assert np.abs(lo[[0, -1]] - hi[[0, -1]]).max() < 1e-6, stem


# ---------------------------------------------------------------- exactness in the plane


def _section(T: np.ndarray, col):
    """Cross-section of a primitive (world frame T) by the plane through its centre."""
    g = col.geometry
    c = T[[0, 2], 3]
    if g.sphere is not None:
        return Point(c).buffer(g.sphere.radius, quad_segs=256)
    if g.cylinder is not None:
        ax = T[[0, 2], 2]
        if np.linalg.norm(ax) < 1e-9:  # along y: a disc
            return Point(c).buffer(g.cylinder.radius, quad_segs=256)
        half = (ax / np.linalg.norm(ax) * g.cylinder.length / 2, g.cylinder.radius)
        u = ax / np.linalg.norm(ax)
        n = np.array([-u[1], u[0]]) * half[1]
        return Polygon([c - half[0] - n, c + half[0] - n, c + half[0] + n, c - half[0] + n])
    # A box with an edge along y: its other two edges span the section.
    R = T[:3, :3]
    k_y = int(np.argmax(np.abs(R[1, :])))
    e = [R[[0, 2], k] * g.box.size[k] / 2 for k in range(3) if k != k_y]
    return Polygon([c - e[0] - e[1], c + e[0] - e[1], c + e[0] + e[1], c - e[0] + e[1]])


def _is_y_prism(T: np.ndarray, col) -> bool:
    """A box (an edge along y) or a cylinder along y: the same section at every y."""
    g = col.geometry
    return g.box is not None or (g.cylinder is not None and abs(abs(T[1, 2]) - 1) < 1e-9)


def test_3d_distances_follow_from_the_primitives_sections(model, urdf):
    """Between any two primitives of the carry arm and the base, coal's 3-D distance is
    the distance of their sections where they share a plane (overlap included); where
    their planes differ it is at least both the sections' distance and the gap along
    y, and exactly their hypotenuse for two prisms along y (housings, hubs, the beam,
    the carriage). So the in-plane model is exact or errs on the safe side.

    The tolerance is the polygonal circles': a 1024-gon lies up to 0.33 micrometres
    inside the collar's circle (r 70 mm)."""
    links = ("base_link", *CARRY_MOVING)
    q = sc.sample_configurations(model, 30, 5)
    poses = sc.link_poses(model, q)
    n_shared = n_apart = 0
    for la, lb in itertools.combinations(links, 2):
        cols = [dict(_collisions_of(model, urdf, link)) for link in (la, lb)]
        for pa, pb in itertools.product(model.prims[la], model.prims[lb]):
            ca, cb = cols[0][pa.name], cols[1][pb.name]
            for i in range(len(q)):
                Ta = poses[i, model.links.index(la)] @ pa.T_link_prim
                Tb = poses[i, model.links.index(lb)] @ pb.T_link_prim
                d3 = sc.prim_distance(pa, Ta, pb, Tb)
                sa, sb = _section(Ta, ca), _section(Tb, cb)
                d2 = 0.0 if sa.intersects(sb) else sa.distance(sb)
                (lo_a, hi_a), (lo_b, hi_b) = (
                    sc.y_extent(pa, Ta[None]), sc.y_extent(pb, Tb[None])
                )  # fmt: skip
                gap = float(max(lo_a[0] - hi_b[0], lo_b[0] - hi_a[0]))
                where = (la, pa.name, lb, pb.name, i)
                if abs(Ta[1, 3] - Tb[1, 3]) < 1e-12:
                    n_shared += 1
                    if d2 == 0.0:
                        assert d3 < 1e-6, where
                    else:
                        assert d3 == pytest.approx(d2, abs=1e-6), where
                    continue
                n_apart += 1
                # Moving either primitive along y by the overlap separates them, so a
                # depth never exceeds it (EPA is good to 1e-6).
                assert d3 >= gap - 1e-6, where
                if d2 > 0.0:
                    assert d3 >= d2 - 1e-6, where
                if _is_y_prism(Ta, ca) and _is_y_prism(Tb, cb):
                    if max(d2, gap) > 0:
                        want = np.hypot(d2, max(gap, 0.0))
                        assert d3 == pytest.approx(want, abs=1e-6), where
                    else:
                        assert d3 < 1e-6, where
    assert n_shared > 300 and n_apart > 300


def _collisions_of(model, urdf, link):
    for p, col in zip(model.prims[link], urdf.link_map[link].collisions, strict=True):
        yield p.name, col


# ---------------------------------------------------------------- the SRDF


def test_srdf_parses_and_names_only_links_of_the_urdf(urdf):
    root = ET.parse(Path(default_urdf_path()).with_suffix(".srdf")).getroot()
    assert root.tag == "robot" and root.get("name") == urdf.robot.name
    links = set(urdf.link_map)
    for e in root.iter("disable_collisions"):
        assert {e.get("link1"), e.get("link2")} <= links, e.attrib
        assert e.get("link1") != e.get("link2")
        assert e.get("reason") in ("Adjacent", "Never"), e.attrib
    for chain in root.iter("chain"):
        assert {chain.get("base_link"), chain.get("tip_link")} <= links


def test_srdf_disables_exactly_the_adjacent_pairs_as_adjacent(model, urdf, disabled):
    adjacent = sc.adjacent_pairs(model)
    assert len(adjacent) == 10
    assert {p for p, r in disabled.items() if r == "Adjacent"} == adjacent
    for joint in urdf.joint_map.values():
        assert sc.key(joint.parent, joint.child) in disabled, joint.name


def test_srdf_never_pairs_stay_clear_of_the_threshold_on_a_fresh_sample(fresh, disabled):
    """No pair the SRDF calls Never comes within THRESHOLD_M on configurations it was
    not made from."""
    pairs, d = fresh
    never = [k for k, p in enumerate(pairs) if disabled.get(p) == "Never"]
    assert len(never) >= 5
    closest = d[:, never].min(axis=0)
    assert np.all(closest >= make_srdf.THRESHOLD_M), dict(
        zip([pairs[k] for k in never], closest, strict=True)
    )


def test_no_pair_but_joined_ones_is_in_contact_at_every_sampled_configuration(fresh):
    """Outside Adjacent, no pair overlaps in (nearly) every configuration, i.e. no
    permanent overlap like the old shoulder sphere on the beam's axis."""
    pairs, d = fresh
    assert len(pairs) == 45
    always = {p: f for p, f in zip(pairs, (d <= 0).mean(axis=0), strict=True) if f == 1.0}
    assert not always
    assert (d <= 0).mean(axis=0).max() <= make_srdf.ALWAYS_FRACTION


SHARE_THE_TOOLS_PLANE = [
    ("carry_cup", "carry_upper_arm"),
    ("carry_carriage", "carry_cup"),
    ("base_link", "carry_cup"),
    ("weld_tip", "weld_upper_arm"),
    ("weld_carriage", "weld_tip"),
    ("base_link", "weld_tip"),
]
"""Tool links against the links in their plane (upper arm, shoulder housing, beam)."""


def test_the_tools_stay_checked_against_the_links_that_share_their_plane(disabled, fresh):
    """The cup and the weld gun fold into their upper arm, carriage and the rail beam
    in tight folds: never skipped, and in contact on some fresh configurations."""
    pairs, d = fresh
    for pair in SHARE_THE_TOOLS_PLANE:
        assert pair not in disabled, pair
        assert (d[:, pairs.index(pair)] <= 0).any(), pair


def test_tool_and_forearm_are_never_and_clear_by_their_gap_on_a_fresh_sample(disabled, fresh):
    """The layout makes tool vs forearm impossible: Never, and no fresh configuration
    brings them closer than their gap along y (17.5 mm cup, 15 mm weld gun)."""
    pairs, d = fresh
    for pair, gap_m in [
        (("carry_cup", "carry_forearm"), 0.0175),
        (("weld_forearm", "weld_tip"), 0.015),
    ]:
        assert disabled.get(pair) == "Never", pair
        assert d[:, pairs.index(pair)].min() >= gap_m - 1e-9, pair


def test_upper_arm_and_forearm_meet_only_in_the_elbow_housing(model, fresh_poses):
    """The Adjacent entry hides nothing but the joint: the two tubes stay the threshold
    apart on every fresh configuration, while the housing holds the forearm's root."""
    for arm in ("carry", "weld"):
        upper, fore = f"{arm}_upper_arm", f"{arm}_forearm"
        prims = {p.name: p for p in model.prims[upper]}
        tube_f = model.prims[fore][0]
        T_f = fresh_poses[:, model.links.index(fore)] @ tube_f.T_link_prim

        def dist(name, upper=upper, prims=prims, tube_f=tube_f, T_f=T_f):
            p = prims[name]
            T = fresh_poses[:, model.links.index(upper)] @ p.T_link_prim
            return sc.prim_distances(p, T, tube_f, T_f, np.inf)

        assert dist("tube").min() >= make_srdf.THRESHOLD_M - 1e-9, arm
        assert dist("elbow_housing").max() < 0.0, arm


def test_wrist_links_are_only_a_hub_about_the_wrist_axis(model, urdf):
    """The wrist links, adjacent to the forearms, hold nothing but a hub about the
    wrist axis, so skipping them hides no wrist angle."""
    for link in ("carry_wrist_link", "weld_wrist_link"):
        for p, col in zip(model.prims[link], urdf.link_map[link].collisions, strict=True):
            assert np.allclose(p.T_link_prim[[0, 2], 3], 0.0), (link, p.name)
            along_y = (
                col.geometry.cylinder is not None and abs(abs(p.T_link_prim[1, 2]) - 1) < 1e-12
            )
            assert col.geometry.sphere is not None or along_y, (link, p.name)


def test_the_two_arms_on_the_shared_rail_stay_checked(model, disabled, fresh):
    """No pair with one link on each rail is disabled, and their carriages touch."""
    carry = [link for link in model.links if link.startswith("carry")]
    weld = [link for link in model.links if link.startswith("weld")]
    for pair in (sc.key(a, b) for a in carry for b in weld):
        assert pair not in disabled, pair
    pairs, d = fresh
    assert (d[:, pairs.index(("carry_carriage", "weld_carriage"))] <= 0).any()


def test_upper_arms_cannot_reach_the_rail_beam_within_the_shoulder_limits(model, disabled):
    """A sweep over the whole shoulder range keeps each upper arm more than the
    threshold from base_link (the rail beam), so the Never entry is a fact."""
    for arm in ("carry", "weld"):
        pair = ("base_link", f"{arm}_upper_arm")
        assert disabled.get(pair) == "Never"
        k = model.joint_names.index(f"{arm}_shoulder")
        q = np.zeros((400, len(model.joint_names)))
        q[:, k] = np.linspace(model.lower[k], model.upper[k], 400)
        d = sc.pair_distances(model, sc.link_poses(model, q), [pair], np.inf)
        assert d.min() >= make_srdf.THRESHOLD_M, (arm, d.min())


def test_the_weld_park_pose_and_the_carry_fk_agree_with_yourdfpy(model, urdf):
    """make_srdf places links with the app's whole-robot FK; that agrees with yourdfpy
    and with app.motion.kinematics.fk, and the parked weld arm (the SRDF's park state)
    clears the carry arm at the rail middle."""
    arm = load_robot()
    q_carry = np.array([0.0, 1.2, -2.0, 0.4])
    q = np.zeros(len(model.joint_names))
    for n, v in [*zip(arm.joint_names, q_carry, strict=True), *arm.parked_q.items()]:
        q[model.joint_names.index(n)] = v
    np.testing.assert_array_equal(q, arm.full_cfg(q_carry))
    poses = sc.link_poses(model, q)[0]
    urdf.update_cfg(q)
    for name in model.links:
        np.testing.assert_allclose(
            poses[model.links.index(name)], urdf.get_transform(name), atol=1e-12
        )
    for name, T in fk(arm, q_carry).items():
        np.testing.assert_allclose(poses[model.links.index(name)], T, atol=1e-12)
    carry = [link for link in model.links if link.startswith("carry")]
    weld = [link for link in model.links if link.startswith("weld")]
    pairs = [sc.key(a, b) for a in carry for b in weld]
    d = sc.pair_distances(model, poses[None], pairs, np.inf)
    assert d.min() > 0.5


# A barely overlapping shaft/forearm pair met while bisecting towards contact, on which
# python-fcl 0.7.0.11's penetration solver aborted the process ("The origin is outside
# of the polytope"). coal answers it with the right sign on either side of contact.
_T_SHAFT = np.array([
    [0.83751259073279904488, -3.1471440920653224309e-17, -0.54641802712212494963,
     1.5403632611902504657],
    [-9.1027279702655675829e-17, -1, -8.1924551732390121805e-17, 8.1797980613065051376e-18],
    [-0.54641802712212472759, 1.1835179015543622925e-16, -0.83751259073279904488,
     -0.12796754287793321581],
    [0, 0, 0, 1],
])  # fmt: skip
_T_FOREARM = np.array([
    [-0.47942553860420300538, 0, 0.87758256189037275874, 1.2357062405756329415],
    [0, 1, 0, 0],
    [-0.87758256189037275874, 0, -0.47942553860420294987, 0.15769122699975912649],
    [0, 0, 0, 1],
])  # fmt: skip


def test_signed_distance_is_right_on_the_touching_case_that_aborted_python_fcl():
    """At contact the depth is ~0, 10 um further in it is -10 um, 10 um out +10 um."""

    def prim(r, length):
        return sc.primitive(CollisionPrimitive("l", "c", "cylinder", (r, length), np.eye(4)))

    shaft, forearm = prim(0.012, 0.16789710999999998831), prim(0.02, 0.825)
    for shift_m in (0.0, 1e-5, -1e-5):
        T = _T_FOREARM.copy()
        T[:3, 3] += shift_m * T[:3, 0]  # along the forearm, into the shaft for shift > 0
        d = sc.prim_distance(shaft, _T_SHAFT, forearm, T)
        assert d == pytest.approx(-shift_m, abs=1e-7), shift_m
