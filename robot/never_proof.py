"""A proof that a link pair stays apart within the joint limits, for the SRDF's "Never".

Sampling and local optimisation (robot/closest_approach.py) find how close a pair
comes; they cannot show that nothing is closer. :func:`prove_apart` can: it covers the
box of the joints that move the pair (one link and not the other) with boxes, and a box
is done when a lower bound of the pair's distance at its centre, minus how far any
point of the pair can move inside the box, is at least the target; other boxes are
halved along their widest joint, until none is left (proved) or a budget runs out
(not proved).

How far a point can move: a revolute joint turning by dq moves every point of the link
it carries by at most r dq, r its distance from the joint's axis; a prismatic joint
moving by dq moves it by dq. Changing one joint at a time from the centre to any point
of the box moves the link's points by at most sum_k R_k w_k (R_k the largest such r
over every configuration, w_k the box's half-width), and the distance between two
point sets changes by no more than the points move. R_k is bounded from the URDF: for
the joint that carries the link (fixed joints aside) exactly, from the bounding
capsules' ends; for a joint further up, by the lengths of the joint offsets between
them plus the link's reach from its own frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from app.robot.closest_approach import pose_joints
from app.robot.self_collision import (
    RobotShapes,
    capsule_bound,
    link_poses,
    prim_distance,
    prim_world,
)

MAX_BOXES = 400_000
"""Boxes a proof may evaluate before it gives up (a pair that can come within the
target, or only just clears it, would need ever smaller boxes)."""
BATCH = 4096
"""Boxes evaluated together (forward kinematics and capsule bounds are vectorized)."""


@dataclass(frozen=True)
class Proof:
    """What :func:`prove_apart` established for one pair."""

    pair: tuple[str, str]
    target_m: float
    proved: bool
    """True: no configuration within the limits brings the pair closer than target_m."""
    boxes: int
    """Boxes evaluated."""
    reason: str
    """Why not proved ("" when proved)."""


def speed_bounds(shapes: RobotShapes, pair: tuple[str, str], idx: tuple[int, ...]) -> np.ndarray:
    """(len(idx),) R_k: metres a point of the pair moves per unit of joint k (see the
    module text)."""
    model = shapes.model
    parent = {j.child: j for j in model.joints.values()}
    out = []
    for k in idx:
        name = shapes.joint_names[k]
        joint = model.joints[name]
        link = next(lk for lk in pair if k in shapes.chain_joints[lk])
        if joint.type == "prismatic":
            out.append(1.0)
            continue
        # The joints from the child of this joint down to the link, and the rigid
        # transform they make when none of them moves.
        path, lk = [], link
        while lk != joint.child:
            path.append(parent[lk])
            lk = parent[lk].parent
        path.reverse()
        ends = [
            (p.T_link_prim[:3, :3] @ e + p.T_link_prim[:3, 3], p.radius_m)
            for p in shapes.prims[link]
            for e in p.seg_m
        ]
        if all(j.type == "fixed" for j in path):
            T = np.eye(4)
            for j in path:
                T = T @ j.origin
            a = joint.axis
            r = 0.0
            for e, rad in ends:
                p = T[:3, :3] @ e + T[:3, 3]
                r = max(r, float(np.linalg.norm(p - (p @ a) * a)) + rad)
            out.append(r)
            continue
        reach = 0.0
        for j in path:
            reach += float(np.linalg.norm(j.origin[:3, 3]))
            if j.type == "prismatic" and j.limit is not None:
                reach += max(abs(j.limit.lower or 0.0), abs(j.limit.upper or 0.0))
        out.append(reach + max(float(np.linalg.norm(e)) + rad for e, rad in ends))
    return np.array(out)


def prove_apart(
    shapes: RobotShapes,
    pair: tuple[str, str],
    target_m: float,
    q_ref: np.ndarray,
    max_boxes: int = MAX_BOXES,
) -> Proof:
    """Prove that ``pair`` comes no closer than ``target_m`` (> 0) anywhere within the
    joint limits (the other joints at q_ref (dof,), which do not change the pair's
    relative pose)."""
    idx = pose_joints(shapes, pair)
    if not idx:
        poses = link_poses(shapes, q_ref[None])
        d = min(
            prim_distance(
                pa, prim_world(shapes, poses, pa)[0], pb, prim_world(shapes, poses, pb)[0]
            )
            for pa in shapes.prims[pair[0]]
            for pb in shapes.prims[pair[1]]
        )
        ok = d >= target_m
        return Proof(pair, target_m, ok, 1, "" if ok else f"{d * 1000:.1f} mm apart")
    R = speed_bounds(shapes, pair, idx)
    cols = list(idx)
    lo = shapes.lower[cols][None].copy()
    hi = shapes.upper[cols][None].copy()
    prims = [(pa, pb) for pa in shapes.prims[pair[0]] for pb in shapes.prims[pair[1]]]
    boxes = 0
    while len(lo):
        blo, bhi, lo, hi = lo[:BATCH], hi[:BATCH], lo[BATCH:], hi[BATCH:]
        boxes += len(blo)
        if boxes > max_boxes:
            return Proof(pair, target_m, False, boxes, f"more than {max_boxes} boxes")
        c, w = (blo + bhi) / 2, (bhi - blo) / 2
        slack = w @ R
        Q = np.tile(q_ref, (len(c), 1))
        Q[:, cols] = c
        poses = link_poses(shapes, Q)
        frames = [
            (prim_world(shapes, poses, pa), prim_world(shapes, poses, pb)) for pa, pb in prims
        ]
        bound = np.min(
            [
                capsule_bound(pa, Ta, pb, Tb)
                for (pa, pb), (Ta, Tb) in zip(prims, frames, strict=True)
            ],
            axis=0,
        )
        todo = []
        for i in np.flatnonzero(bound - slack < target_m):
            d = min(
                prim_distance(pa, Ta[i], pb, Tb[i])
                for (pa, pb), (Ta, Tb) in zip(prims, frames, strict=True)
            )
            if d < target_m:
                q = ", ".join(
                    f"{shapes.joint_names[k]}={v:.4f}" for k, v in zip(idx, c[i], strict=True)
                )
                return Proof(pair, target_m, False, boxes, f"{d * 1000:.2f} mm apart at {q}")
            if d - slack[i] < target_m:
                todo.append(i)
        if todo:
            t = np.array(todo)
            k = np.argmax(w[t] * R, axis=1)
            rows = np.arange(len(t))
            mid = c[t, k]
            lo_a, hi_a = blo[t].copy(), bhi[t].copy()
            hi_a[rows, k] = mid
            lo_b, hi_b = blo[t].copy(), bhi[t].copy()
            lo_b[rows, k] = mid
            lo = np.concatenate([lo, lo_a, lo_b])
            hi = np.concatenate([hi, hi_a, hi_b])
    return Proof(pair, target_m, True, boxes, "")
