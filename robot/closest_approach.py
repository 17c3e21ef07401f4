"""How close two links can come within the joint limits: the search behind the SRDF's
"Never" entries and the distances its header states.

A link pair's distance depends only on the joints that move one link and not the
other (a joint that moves both carries them together): for a pair of one arm that is
one to four joints, few enough to search densely. :func:`closest_approach` evaluates
the pair on a grid over those joints (limits included, GRID_POINTS configurations),
then runs a bounded local optimiser from the closest grid points and the closest random
samples; the answer is the smallest distance any of it evaluated, with the
configuration where it was found. MoveIt's Setup Assistant stops at "not seen colliding
in the sample", which misses thin contact regions; a sampled minimum alone overstates
how far apart a pair stays (the samples rarely sit at the joint limits where the
closest approach of a folded arm usually is).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from app.robot.self_collision import (
    RobotShapes,
    capsule_bound,
    link_poses,
    pair_distances,
    prim_distance,
    prim_world,
)
from scipy.optimize import minimize

GRID_POINTS = 20_000
"""Configurations of the dense grid per pair (per joint: GRID_POINTS ** (1 / joints))."""
N_STARTS = 12
"""Local optimisations per pair: from the closest grid points and random samples."""
MAX_EVALS = 600
"""Distance evaluations per local optimisation."""


@dataclass(frozen=True)
class Approach:
    """The closest a link pair was found to come."""

    pair: tuple[str, str]
    distance_m: float
    """Smallest signed distance found (negative = depth)."""
    q: np.ndarray
    """(dof,) whole-robot configuration where it was found."""
    joints: tuple[str, ...]
    """The joints searched: those that move one link of the pair and not the other."""


def pose_joints(shapes: RobotShapes, pair: tuple[str, str]) -> tuple[int, ...]:
    """Indices (into joint_names) of the joints that change the pair's relative pose."""
    a, b = (set(shapes.chain_joints[link]) for link in pair)
    return tuple(sorted(a ^ b))


def distance_at(shapes: RobotShapes, pair: tuple[str, str], q: np.ndarray) -> np.ndarray:
    """(n,) exact signed distance of the pair at configurations q (n, dof)."""
    poses = link_poses(shapes, np.atleast_2d(q))
    return pair_distances(shapes, poses, [pair], np.inf)[:, 0]


def grid(shapes: RobotShapes, idx: tuple[int, ...], q_ref: np.ndarray, n: int) -> np.ndarray:
    """(m, dof) configurations: q_ref with the joints idx on an even grid of about n
    points over their limits (the limits included)."""
    per = max(2, int(np.floor(n ** (1.0 / len(idx)) + 1e-9)))
    axes = [np.linspace(shapes.lower[k], shapes.upper[k], per) for k in idx]
    mesh = np.meshgrid(*axes, indexing="ij")
    Q = np.tile(q_ref, (mesh[0].size, 1))
    for k, m in zip(idx, mesh, strict=True):
        Q[:, k] = m.ravel()
    return Q


def closest_exact(
    shapes: RobotShapes, pair: tuple[str, str], Q: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray]:
    """(indices, distances) of the k configurations of Q (n, dof) where the pair is
    closest, exactly: coal runs in ascending order of the capsule bound until the bound
    passes the k-th smallest distance found (the bound never exceeds the distance)."""
    poses = link_poses(shapes, Q)
    prims = [(pa, pb) for pa in shapes.prims[pair[0]] for pb in shapes.prims[pair[1]]]
    frames = [(prim_world(shapes, poses, pa), prim_world(shapes, poses, pb)) for pa, pb in prims]
    bound = np.min(
        [capsule_bound(pa, Ta, pb, Tb) for (pa, pb), (Ta, Tb) in zip(prims, frames, strict=True)],
        axis=0,
    )
    found: list[tuple[float, int]] = []
    for i in np.argsort(bound, kind="stable"):
        if len(found) >= k and bound[i] >= found[k - 1][0]:
            break
        d = min(
            prim_distance(pa, Ta[i], pb, Tb[i])
            for (pa, pb), (Ta, Tb) in zip(prims, frames, strict=True)
        )
        found = sorted([*found, (d, int(i))])
    best = found[:k]
    return np.array([i for _, i in best], dtype=int), np.array([d for d, _ in best])


def closest_approach(
    shapes: RobotShapes,
    pair: tuple[str, str],
    samples: np.ndarray,
    grid_points: int = GRID_POINTS,
    n_starts: int = N_STARTS,
    max_evals: int = MAX_EVALS,
) -> Approach:
    """The closest approach of ``pair`` within the joint limits (see the module text);
    ``samples`` (n, dof) are random whole-robot configurations to start from too."""
    idx = pose_joints(shapes, pair)
    names = tuple(shapes.joint_names[k] for k in idx)
    q_ref = samples[0].astype(float).copy()
    if not idx:
        return Approach(pair, float(distance_at(shapes, pair, q_ref)[0]), q_ref, names)
    Q = grid(shapes, idx, q_ref, grid_points)
    gi, gd = closest_exact(shapes, pair, Q, n_starts)
    si, sd = closest_exact(shapes, pair, samples, max(1, n_starts // 3))
    starts = [Q[i] for i in gi] + [samples[i] for i in si]
    best_d = float(min(gd.min(), sd.min()))
    best_q = (Q[gi[0]] if gd.min() <= sd.min() else samples[si[0]]).copy()
    lo, hi = shapes.lower[list(idx)], shapes.upper[list(idx)]
    for q0 in starts:
        q = q0.astype(float).copy()

        def f(x: np.ndarray, q: np.ndarray = q) -> float:
            nonlocal best_d, best_q
            q[list(idx)] = np.clip(x, lo, hi)
            v = float(distance_at(shapes, pair, q)[0])
            if v < best_d:
                best_d, best_q = v, q.copy()
            return v

        # scipy's bounded Powell may return a point worse than one it evaluated (seen with
        # the start on a bound), so the best evaluation is kept in f.
        minimize(
            f,
            q0[list(idx)],
            method="Powell",
            bounds=list(zip(lo, hi, strict=True)),
            options={"maxfev": max_evals, "xtol": 1e-6, "ftol": 1e-10},
        )
    return Approach(pair, best_d, best_q, names)
