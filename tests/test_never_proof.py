"""The proof behind the SRDF's "Never" entries is sound: it proves every Never pair
apart by the threshold, never proves a distance a brute-force sweep beats, and its
bound on how fast a joint moves a link holds on random motions."""

from __future__ import annotations

import numpy as np
import pytest
from app.robot import make_srdf
from app.robot import self_collision as sc
from app.robot.closest_approach import pose_joints
from app.robot.never_proof import prove_apart, speed_bounds

from app.motion.robot import load_robot_model


@pytest.fixture(scope="module")
def shapes():
    return sc.load_shapes()


def _q_ref(shapes):
    return sc.sample_configurations(shapes, 1, 11)[0]


def test_every_never_pair_is_proved_apart_by_the_threshold(shapes):
    never = [tuple(sorted(p)) for p, r in load_robot_model().disabled_pairs.items() if r == "Never"]
    assert len(never) >= 5
    for pair in never:
        proof = prove_apart(shapes, pair, make_srdf.THRESHOLD_M, _q_ref(shapes))
        assert proof.proved, (pair, proof.reason)


def _sweep(shapes, pair, n):
    """Brute force: the smallest distance on an n-per-joint grid of the joints that
    move the pair (exact below 0.1 m, which both pairs come within)."""
    idx = pose_joints(shapes, pair)
    axes = np.meshgrid(*[np.linspace(shapes.lower[k], shapes.upper[k], n) for k in idx])
    Q = np.tile(_q_ref(shapes), (axes[0].size, 1))
    for k, a in zip(idx, axes, strict=True):
        Q[:, k] = a.ravel()
    d = float(sc.pair_distances(shapes, sc.link_poses(shapes, Q), [pair], 0.1).min())
    assert d < 0.1
    return d


@pytest.mark.parametrize(
    ("pair", "n"),
    [(("carry_cup", "carry_forearm"), 20_001), (("carry_carriage", "carry_forearm"), 301)],
)
def test_the_proof_never_claims_what_a_sweep_beats(shapes, pair, n):
    """Around the pair's brute-force minimum d: nothing above d is proved (a
    configuration at d exists), and 0.3 mm below d is."""
    d = _sweep(shapes, pair, n)
    for target in (d + 1e-4, d + 3e-4, d + 0.01):
        proof = prove_apart(shapes, pair, target, _q_ref(shapes))
        assert not proof.proved and "mm apart at" in proof.reason, (target, proof)
    assert prove_apart(shapes, pair, d - 3e-4, _q_ref(shapes)).proved


def test_no_joint_moves_a_link_faster_than_its_bound(shapes):
    """For random configurations and small steps of one joint, every bounding-capsule
    end of the link it moves travels at most R dq."""
    rng = np.random.default_rng(5)
    adjacent = sc.adjacent_pairs(shapes)
    pairs = [p for p in sc.all_pairs(shapes) if p not in adjacent and pose_joints(shapes, p)]
    for pair in pairs:
        idx = pose_joints(shapes, pair)
        R = speed_bounds(shapes, pair, idx)
        q = sc.sample_configurations(shapes, 40, int(rng.integers(1 << 30)))
        for k, r in zip(idx, R, strict=True):
            dq = rng.uniform(-0.05, 0.05, size=len(q))
            q2 = q.copy()
            q2[:, k] = np.clip(q[:, k] + dq, shapes.lower[k], shapes.upper[k])
            step = np.abs(q2[:, k] - q[:, k])
            link = next(lk for lk in pair if k in shapes.chain_joints[lk])
            P1, P2 = sc.link_poses(shapes, q), sc.link_poses(shapes, q2)
            for p in shapes.prims[link]:
                T1, T2 = sc.prim_world(shapes, P1, p), sc.prim_world(shapes, P2, p)
                for e in p.seg_m:
                    moved = np.linalg.norm(
                        T2[:, :3, :3] @ e + T2[:, :3, 3] - T1[:, :3, :3] @ e - T1[:, :3, 3], axis=1
                    )
                    assert np.all(moved <= r * step + 1e-12), (pair, shapes.joint_names[k], p.name)
