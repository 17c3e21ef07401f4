"""The in-plane collision model: exact against coal, a sound bound everywhere, and the
feasibility map and swept checks built on it."""

from __future__ import annotations

import math
from collections import deque
from pathlib import Path

import numpy as np
import pytest
import shapely
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from app.motion.certify import Certifier
from app.motion.collision import (
    MAX_CUP_STEP_M,
    MAX_JOINT_STEP_RAD,
    PAIR_SELF,
    _poly_sd,
    clearance,
    closest,
    collision_model,
    densify,
    distance_words,
    elements_world,
    feasibility_map,
    in_collision,
    segment_clearance,
    swept_clearance,
)
from app.motion.kinematics import cup_xyz, fk, ik, ik_one
from app.scene.shapes import RectShape, footprint

SCENES = Path(__file__).resolve().parent.parent / "scenes"
EVERYWHERE = (-math.inf, math.inf)


def load_scene(name: str = "product_box.yaml") -> dict:
    return yaml.safe_load((SCENES / name).read_text())


def rect_model(arm, rects, plane_y=0.0, depth=None):
    shapes = [RectShape(tuple(r), depth) for r in rects]
    fps = [footprint(s, EVERYWHERE) for s in shapes]
    return collision_model(arm, plane_y, fps, [f"r{k}" for k in range(len(shapes))])


def scene_model(arm, doc: dict | None = None):
    doc = doc or load_scene()
    return rect_model(arm, [o["rect"] for o in doc["obstacles"]], doc["plane"]["rail"])


def scene_grid(doc: dict, n: tuple[int, int] | None = None):
    """Cell centres (nx, nz, 2), obstacle cells (conservative raster), start/goal cells."""
    (x0, z0), (wx, wz) = doc["plane"]["origin"], doc["plane"]["size"]
    nx, nz = n if n is not None else doc["grid"]
    dx, dz = wx / nx, wz / nz
    xs = x0 + dx * np.arange(nx)
    zs = z0 + dz * np.arange(nz)
    rects = np.array([o["rect"] for o in doc["obstacles"]], dtype=float)
    occ = np.zeros((nx, nz), dtype=bool)
    for r in rects:
        ox = (np.minimum(xs + dx, r[2]) - np.maximum(xs, r[0])) > 1e-12
        oz = (np.minimum(zs + dz, r[3]) - np.maximum(zs, r[1])) > 1e-12
        occ |= ox[:, None] & oz[None, :]
    centres = np.stack(np.meshgrid(xs + dx / 2, zs + dz / 2, indexing="ij"), axis=-1)

    def cell(p):
        return (min(int((p[0] - x0) / dx), nx - 1), min(int((p[1] - z0) / dz), nz - 1))

    return centres, occ, cell(doc["start"]), cell(doc["goal"])


def bfs(free: np.ndarray, s: tuple[int, int], g: tuple[int, int]) -> bool:
    seen = np.zeros_like(free)
    seen[s] = True
    dq = deque([s])
    while dq:
        i, j = dq.popleft()
        if (i, j) == g:
            return True
        for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if 0 <= a < free.shape[0] and 0 <= b < free.shape[1] and free[a, b] and not seen[a, b]:
                seen[a, b] = True
                dq.append((a, b))
    return False


# ---------------------------------------------------------------- convex distances


@st.composite
def convex_cores(draw):
    """A point, a segment or a convex polygon (hull of random points), CCW."""
    k = draw(st.sampled_from([1, 2, 5]))
    c = np.array([draw(st.floats(-1, 1)), draw(st.floats(-1, 1))])
    pts = c + np.array(
        draw(
            st.lists(st.tuples(st.floats(-0.4, 0.4), st.floats(-0.4, 0.4)), min_size=k, max_size=k)
        )
    )
    if k >= 3:
        hull = shapely.MultiPoint(pts).convex_hull
        if hull.geom_type == "Polygon" and hull.area >= 1e-6:
            return np.asarray(shapely.geometry.polygon.orient(hull, 1.0).exterior.coords)[:-1]
        pts, k = pts[:2], 2  # a degenerate hull: a segment
    if k == 2 and np.linalg.norm(pts[1] - pts[0]) < 1e-6:
        # shapely has no zero-length segments (one 5e-324 long is inf away from all)
        return pts[:1]
    return pts


def _shape_of(core: np.ndarray):
    if len(core) == 1:
        return shapely.Point(core[0])
    if len(core) == 2:
        return shapely.LineString(core)
    return shapely.Polygon(core)


@settings(max_examples=400, deadline=None)
@given(convex_cores(), convex_cores())
def test_convex_core_distance_matches_shapely(a, b):
    """Apart: the kernel's distance is shapely's exact distance; meeting: it is <= 0."""
    w = np.ascontiguousarray(np.concatenate([a, b]), dtype=float)
    got = _poly_sd(w, 0, len(a), len(a), len(b))
    sa, sb = _shape_of(a), _shape_of(b)
    if sa.intersects(sb):
        assert got <= 1e-12
    else:
        assert got == pytest.approx(sa.distance(sb), abs=1e-12)


def test_convex_core_distance_hand_values():
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])

    def sd(core):
        w = np.concatenate([sq, core]).astype(float)
        return _poly_sd(w, 0, 4, 4, len(core))

    assert sd(np.array([[2.0, 0.5]])) == pytest.approx(1.0)  # a point to the right
    assert sd(np.array([[2.0, 2.0]])) == pytest.approx(math.sqrt(2.0))  # off a corner
    assert sd(np.array([[-1.0, 2.0], [3.0, 2.0]])) == pytest.approx(1.0)  # passes over
    assert sd(np.array([[-1.0, 0.5], [3.0, 0.5]])) == pytest.approx(-0.5)  # through it
    assert sd(np.array([[0.5, 0.9]])) == pytest.approx(-0.1)  # inside, 0.1 from the top


# ------------------------------------------------------------------ against coal


def _coal_pairs(arm, model, certifier, q):
    """{model pair index: coal distance} for every pair of the model at q (4,): the
    minimum over the URDF primitives (or obstacle pieces) the two elements stand for."""
    poses = fk(arm, q[None])
    pose = {
        i: poses[certifier.parts[i].link][0] @ certifier.parts[i].T_link for i in certifier.moving
    }
    parts: dict[tuple[str, str], int] = {
        (p.owner.strip("'"), p.name): i for i, p in enumerate(certifier.parts)
    }
    out = {}
    for k, (a, b) in enumerate(model.pairs):
        ia = [parts[(model.owner[a], n)] for n in model.part[a].split("+")]
        ib = [parts[(model.owner[b], n)] for n in model.part[b].split("+")]
        out[k] = min(certifier._distance(i, pose[i], j, pose.get(j))[0] for i in ia for j in ib)
    return out


def test_coal_and_the_in_plane_model_agree_on_random_configurations(arm):
    """On random configurations (both branches, inside the limits): for every checked
    pair of links (link vs link, link vs obstacle), the in-plane model's distance equals
    coal's to 1e-6 m where both apply (apart, same plane or an obstacle spanning it), and
    wherever the model says apart, coal never says touching."""
    doc = load_scene()
    rects = [o["rect"] for o in doc["obstacles"]]
    shapes = [
        RectShape(tuple(r), tuple(o["depth"])) for r, o in zip(rects, doc["obstacles"], strict=True)
    ]
    fps = [footprint(s, EVERYWHERE) for s in shapes]
    names = [o["name"] for o in doc["obstacles"]]
    model = collision_model(arm, 0.0, fps, names)
    cert = Certifier(arm, 0.0, shapes, names)
    rng = np.random.default_rng(7)
    checked = exact_checked = 0
    for _ in range(300):
        q = rng.uniform(arm.lower, arm.upper)
        q[0] = 0.0
        dist = np.empty(len(model.pairs))
        from app.motion.collision import _closest, elements_world

        wv, wc = elements_world(model, q)
        _closest(wv, wc, model.start, model.count, model.radius, model.y_lo, model.y_hi,
                 np.full_like(model.reach, 1e9), model.pairs, -np.inf, dist)  # fmt: skip
        ref = _coal_pairs(arm, model, cert, q)
        for k, d_coal in ref.items():
            a, b = model.pairs[k]
            checked += 1
            if dist[k] > 0:
                assert d_coal > 0, (model.describe(k), dist[k], d_coal)
                assert d_coal >= dist[k] - 1e-6, (model.describe(k), dist[k], d_coal)
            same_plane = max(model.y_lo[a], model.y_lo[b]) <= min(model.y_hi[a], model.y_hi[b])
            if model.exact[a] and model.exact[b] and same_plane and dist[k] > 0 and d_coal > 0:
                exact_checked += 1
                assert dist[k] == pytest.approx(d_coal, abs=1e-6), model.describe(k)
    assert exact_checked > 1000 and checked > exact_checked


def test_the_cup_folded_onto_the_upper_arm_is_a_self_collision(arm):
    """The forearm lies beside the upper arm and the tool comes back into the upper
    arm's plane: with the elbow folded tight the cup meets the upper arm (or the
    shoulder housing), and both the model and coal say so."""
    model = rect_model(arm, [])
    rng = np.random.default_rng(3)
    best = None
    for _ in range(4000):
        q = rng.uniform(arm.lower, arm.upper)
        q[0] = 0.0
        c = closest(model, q)
        if (
            c.pair >= 0
            and model.pair_kind[c.pair] == PAIR_SELF
            and (best is None or c.distance_m < best[0])
        ):
            best = (c.distance_m, c.pair, q.copy())
    assert best is not None and best[0] < 0
    assert "carry_cup" in model.describe(best[1])
    coal_d = min(_coal_pairs(arm, model, Certifier(arm, 0.0), best[2]).values())
    assert coal_d < 0


# ------------------------------------------------------------------ queries


def test_clearance_touching_and_just_clear(arm):
    """A floor under the cup: touching gives 0, 1 cm below gives +0.01 m."""
    q = ik_one(arm, (0.7, 0.5), 0.0, "up")
    cup_z = float(cup_xyz(arm, q)[2])
    assert cup_z == pytest.approx(0.5, abs=1e-12)
    touch = rect_model(arm, [[0.6, cup_z - 1.0, 0.8, cup_z]])
    clear = rect_model(arm, [[0.6, cup_z - 1.0, 0.8, cup_z - 0.01]])
    cut = rect_model(arm, [[0.6, cup_z - 1.0, 0.8, cup_z + 0.004]])
    assert float(clearance(touch, q)) == pytest.approx(0.0, abs=1e-12)
    assert float(clearance(clear, q)) == pytest.approx(0.01, abs=1e-12)
    assert float(clearance(cut, q)) < 0
    assert in_collision(cut, q)
    assert in_collision(clear, q, margin_m=0.02)
    assert not in_collision(clear, q)


def test_an_obstacle_beside_the_slab_is_apart_by_its_gap(arm):
    """A block beside the arm's slab (its depth 0.2 m past the plane): the clearance is
    at least the gap along the rail, and an in-plane overlap is no overlap in 3-D."""
    q = ik_one(arm, (0.7, 0.5), 0.0, "up")
    z = float(cup_xyz(arm, q)[2])
    model = rect_model(arm, [[0.6, z - 0.3, 0.8, z + 0.1]], depth=(0.3, 0.6))
    d = closest(model, q)
    assert d.distance_m >= 0.3 - 0.1  # the slab is at most 0.1 m wide
    assert not in_collision(model, q)


def test_clearance_vectorized(arm):
    model = rect_model(arm, [[0.0, 0.0, 0.1, 0.1]])
    q = np.stack([ik_one(arm, (0.6, 0.5), 0.0, "up")] * 6).reshape(2, 3, 4)
    c = clearance(model, q)
    assert c.shape == (2, 3) and np.all(c == c[0, 0])


def test_distance_words_are_true_for_both_signs(arm):
    q = ik_one(arm, (0.7, 0.5), 0.0, "up")
    z = float(cup_xyz(arm, q)[2])
    for top, word in (
        (z - 0.0029, "is 2.9 mm from 'r0' (needs >= 5 mm)"),
        (z + 0.025, "overlaps 'r0' by"),
    ):
        model = rect_model(arm, [[0.6, z - 1.0, 0.8, top]])
        c = closest(model, q)
        assert word in distance_words(model, c.pair, c.distance_m, 0.005)


def _map_oracle(model, centres, margin):
    """Brute force: IK per cell, then the exact minimum over every pair."""
    sol = ik(model.arm, centres, model.plane_y_m)
    exact = np.full(sol.valid.shape, np.nan)
    exact[sol.valid] = clearance(model, sol.q[sol.valid])
    return sol, exact


def _assert_map_decides_like_oracle(fm, sol, exact, margin, skip):
    """The map's feasibility is the oracle's, bit for bit, and its bounds are sound:
    at least the margin and <= the exact clearance on clear cells, below the margin
    and >= it on the others."""
    np.testing.assert_array_equal(fm.ik_reason, sol.reason)
    np.testing.assert_array_equal(fm.q[sol.valid], sol.q[sol.valid])
    checked = sol.valid & ~skip[None]
    want = checked & (exact >= margin if margin > 0 else exact > 1e-9)
    np.testing.assert_array_equal(fm.feasible_branch, want)
    np.testing.assert_array_equal(fm.feasible, want.any(axis=0))
    cb = fm.clearance_bound_m
    assert np.isnan(cb[~checked]).all()
    cap = margin if margin > 0 else 1e-9
    clear = checked & want
    assert (cb[clear] >= cap).all() and (cb[clear] <= exact[clear]).all()
    blocked = checked & ~want
    assert (cb[blocked] < max(cap, np.nextafter(1e-9, 1))).all()
    assert (cb[blocked] >= exact[blocked]).all()


def test_feasibility_map_matches_per_cell_queries(arm):
    """The map decides every cell as scalar IK and a per-configuration query do, and
    explains a cell with the exact closest pair."""
    doc = load_scene()
    centres, occ, _, _ = scene_grid(doc, (12, 10))
    model = scene_model(arm, doc)
    fm = feasibility_map(model, centres, 0.005, skip=occ)
    sol, exact = _map_oracle(model, centres, 0.005)
    _assert_map_decides_like_oracle(fm, sol, exact, 0.005, occ)
    for i in range(centres.shape[0]):
        for j in range(centres.shape[1]):
            for b, br in enumerate(("up", "down")):
                try:
                    q = ik_one(arm, centres[i, j], 0.0, br)
                except Exception:
                    assert not fm.ik_valid[b, i, j]
                    continue
                np.testing.assert_allclose(fm.q[b, i, j], q)
                c = closest(model, q)
                words = distance_words(model, c.pair, c.distance_m, 0.005)
                assert f"elbow {br}: {words}" in fm.explain((i, j))


@settings(max_examples=25, deadline=None)
@given(
    n=st.tuples(st.integers(2, 90), st.integers(2, 90)),
    margin=st.sampled_from([0.0, 0.001, 0.005, 0.03, 0.1]),
    jitter=st.lists(st.floats(-0.04, 0.04), min_size=20, max_size=20),
    rail=st.floats(-0.1, 0.1),
    skip_seed=st.integers(0, 3),
)
def test_feasibility_map_is_the_brute_force_map_on_random_boxes(
    arm, n, margin, jitter, rail, skip_seed
):
    """On random boxes (each wall moved up to 4 cm), rail positions, grid sizes (the
    threaded path from 4096 cells), margins and skipped cells, the map's feasibility
    equals the brute-force per-cell map exactly and every bound it keeps is sound."""
    rects = [
        [v + dj for v, dj in zip(o["rect"], jitter[4 * k : 4 * k + 4], strict=True)]
        for k, o in enumerate(load_scene()["obstacles"])
    ]
    rects = [[min(r[0], r[2]), min(r[1], r[3]), max(r[0], r[2]), max(r[1], r[3])] for r in rects]
    model = rect_model(arm, rects, rail)
    doc = load_scene()
    centres, _, _, _ = scene_grid(doc, n)
    rng = np.random.default_rng(skip_seed)
    skip = rng.random(n) < 0.2 * skip_seed
    fm = feasibility_map(model, centres, margin, skip=skip)
    sol, exact = _map_oracle(model, centres, margin)
    _assert_map_decides_like_oracle(fm, sol, exact, margin, skip)


def test_margin_shrinks_feasible_set(arm):
    doc = load_scene()
    centres, _, _, _ = scene_grid(doc)
    model = scene_model(arm, doc)
    a = feasibility_map(model, centres, 0.0)
    b = feasibility_map(model, centres, 0.02)
    assert b.feasible.sum() < a.feasible.sum()
    assert np.all(b.feasible <= a.feasible)


@pytest.mark.parametrize("n", [None, (40, 40), (100, 100)])
def test_default_scene_start_goal_feasible_and_corridor_exists(arm, n):
    """Start and goal of product_box.yaml are feasible and one elbow branch connects
    them through feasible free cells (4-connected BFS)."""
    doc = load_scene()
    centres, occ, s, g = scene_grid(doc, n)
    fm = feasibility_map(scene_model(arm, doc), centres, 0.005)
    assert fm.feasible[s] and fm.feasible[g]
    assert any(bfs(fm.feasible_branch[b] & ~occ, s, g) for b in range(2))


def test_densify_bounds_steps(arm):
    q0 = ik_one(arm, (0.15, 0.40), 0.0, "up")
    q1 = ik_one(arm, (0.60, 0.70), 0.0, "up")
    qd, param = densify(arm, np.stack([q0, q1]))
    assert np.all(np.abs(np.diff(qd[:, 1:], axis=0)) <= MAX_JOINT_STEP_RAD + 1e-12)
    cup = cup_xyz(arm, qd)
    assert np.linalg.norm(np.diff(cup, axis=0), axis=1).max() <= MAX_CUP_STEP_M + 1e-12
    assert param[0] == 0 and param[-1] == 1
    np.testing.assert_allclose(qd[-1], q1)


@settings(max_examples=30, deadline=None)
@given(
    q=st.lists(st.tuples(*[st.floats(-3.0, 3.0)] * 3), min_size=2, max_size=4),
    part=st.none() | st.tuples(*[st.floats(0.01, 0.6)] * 3),
)
def test_densify_moves_no_point_of_the_arm_more_than_5_mm(arm, q, part):
    """Between two densified samples no point of any carry-arm collision element (core
    and radius, in the plane), nor of a held part of any size, moves more than 5 mm:
    its core moves most at a vertex, and a point of its disc at most radius * the
    frame's rotation more. This is what makes a clearance c at the samples hold as
    c - 2.5 mm between them."""
    from app.motion.collision import collision_model
    from app.scene.payload import Payload

    model = rect_model(arm, [[5.0, 5.0, 5.1, 5.1]])
    if part is not None:
        fp = footprint(RectShape((5.0, 5.0, 5.1, 5.1)), (-1.0, 1.0))
        model = collision_model(arm, 0.0, [fp], ["far"], Payload(box_m=part))
    path = np.array([[0.0, *row] for row in q])
    qd, _ = densify(arm, path, model.attached_far_m)
    moving = model.frame >= 0
    prev = None
    for qs in qd:
        wv, _ = elements_world(model, qs)
        if prev is not None:
            turn = np.cumsum(np.abs(qs[1:] - prev[1][1:]))  # frame 1, 2, 3 rotation bound
            for e in np.flatnonzero(moving):
                s, n = model.start[e], model.count[e]
                step = np.linalg.norm(wv[s : s + n] - prev[0][s : s + n], axis=1).max()
                f = model.frame[e]
                spin = turn[f - 1] if f >= 1 else 0.0
                assert step + model.radius[e] * spin <= MAX_CUP_STEP_M + 1e-12, model.owner[e]
        prev = (wv, qs)


def test_swept_clearance_finds_the_minimum_between_waypoints(arm):
    """A thin post between two waypoints is hit by the sweep though both ends are clear."""
    q0 = ik_one(arm, (0.15, 0.70), 0.0, "up")
    q1 = ik_one(arm, (0.25, 0.70), 0.0, "up")
    model = rect_model(arm, [[0.199, 0.60, 0.201, 0.705]])
    assert np.all(clearance(model, np.stack([q0, q1])) > 0)
    sw = swept_clearance(model, np.stack([q0, q1]))
    assert sw.min_clearance_m < 0
    assert 0 < sw.at_param < 1
    assert sw.n_checks >= 20
    exact = clearance(model, densify(arm, np.stack([q0, q1]))[0]).min()
    assert sw.min_clearance_m == exact


@settings(max_examples=25, deadline=None)
@given(
    st.floats(0.12, 0.30),
    st.floats(0.25, 0.75),
    st.floats(0.12, 0.30),
    st.floats(0.25, 0.75),
    st.sampled_from(["up", "down"]),
)
def test_segment_clearance_is_the_minimum_over_its_dense_samples(arm, x0, z0, x1, z1, branch):
    """The straight cup segment query equals the minimum clearance of the level-cup IK
    of its points sampled far finer than its 5 mm / 1 degree rule (up to that rule's
    resolution), and its early exit returns a value below the threshold."""
    model = rect_model(arm, [load_scene()["obstacles"][0]["rect"]])
    a, b = np.array([x0, z0]), np.array([x1, z1])
    t = np.linspace(0.0, 1.0, 2001)[:, None]
    sol = ik(arm, a + t * (b - a), 0.0)
    k = ("up", "down").index(branch)
    got = segment_clearance(model, a, b, branch)
    if not sol.valid[k].all():
        assert got == -np.inf
        return
    fine = clearance(model, sol.q[k]).min()
    # Both sample the same curve: the fine one every 0.25 mm or less, the query every 5 mm.
    assert got >= fine - 1e-3
    assert got <= fine + 2e-3  # 5 mm of cup travel between samples, Lipschitz in motion
    stopped = segment_clearance(model, a, b, branch, threshold_m=got + 1e-3)
    assert stopped < got + 1e-3
