"""The side-by-side layout's proof: pairs of one arm whose primitives lie in planes
y = const apart whatever the joints do, so they cannot touch.

Each forearm turns in a plane beside its upper arm's, which the wrist link and the tool
share (see the URDF). Every joint of an arm turns about y, so the gap along y between
two of its primitives is the same in every configuration: measured on a sample, it is
checked to be constant, and a pair whose every primitive pair (the housings about the
joint that joins an adjacent pair aside) is at least a threshold apart along y can be
stated safe without any search. robot/make_srdf.py cross-checks it with the search.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import coal
import numpy as np
from app.robot.self_collision import (
    RobotShapes,
    adjacent_pairs,
    all_pairs,
    link_poses,
    prim_distances,
    prim_world,
    rail,
    y_extent,
)


@dataclass(frozen=True)
class SideBySide:
    """A pair of one arm whose primitives lie in planes y = const apart."""

    pair: tuple[str, str]
    gap_y_m: float
    """Smallest gap along y between a primitive of one link and one of the other, the
    same in every configuration (the joints turn about y)."""
    housings: tuple[str, ...]
    """Primitives left out of the gap: the housings about the joint that joins the
    pair (empty unless the pair is adjacent)."""
    in_line_contact_fraction: float | None
    """Share of samples in contact if every primitive were moved to y = 0 (the in-line
    arm); None for an adjacent pair, whose members meet at the joint in line."""


def housings(shapes: RobotShapes, poses: np.ndarray, pair: tuple[str, str]) -> set[str]:
    """Names of the pair's primitives that are cylinders about the y axis of the
    revolute joint joining the pair (none if no such joint joins them)."""
    joint = next(
        (
            j
            for j in shapes.model.joints.values()
            if {j.parent, j.child} == set(pair) and j.type in ("revolute", "continuous")
        ),
        None,
    )
    if joint is None:
        return set()
    axis_xz = poses[:, shapes.links.index(joint.child), [0, 2], 3]
    out = set()
    for link in pair:
        for p in shapes.prims[link]:
            T = prim_world(shapes, poses, p)
            along_y = isinstance(p.shape, coal.Cylinder) and np.all(np.abs(T[:, 1, 2]) > 1 - 1e-12)
            if along_y and np.allclose(T[:, [0, 2], 3], axis_xz, atol=1e-12):
                out.add(p.name)
    return out


def side_by_side(shapes: RobotShapes, q: np.ndarray, threshold_m: float) -> list[SideBySide]:
    """Pairs of one arm (both links on the same rail) whose primitives, the housings of
    a joint joining them aside, lie at least ``threshold_m`` apart along y, measured on
    the configurations q (n, dof). Raises RuntimeError if a gap changes with q (a joint
    that does not turn about y)."""
    poses = link_poses(shapes, q)
    adjacent = adjacent_pairs(shapes)
    out = []
    for pair in all_pairs(shapes):
        r = rail(shapes, pair[0])
        if r is None or r != rail(shapes, pair[1]):
            continue
        skip = housings(shapes, poses, pair) if pair in adjacent else set()
        prims = [[p for p in shapes.prims[link] if p.name not in skip] for link in pair]
        gaps, in_line = [], np.full(len(q), np.inf)
        for pa, pb in itertools.product(*prims):
            Ta, Tb = prim_world(shapes, poses, pa), prim_world(shapes, poses, pb)
            (lo_a, hi_a), (lo_b, hi_b) = y_extent(pa, Ta), y_extent(pb, Tb)
            gap = np.maximum(lo_a - hi_b, lo_b - hi_a)
            # Rounding in the poses moves a y-cylinder's extent by nanometres.
            if np.ptp(gap) > 1e-6:
                raise RuntimeError(f"{pair[0]}/{pa.name} and {pair[1]}/{pb.name}: their "
                                   "gap along y changes with the joints")  # fmt: skip
            gaps.append(float(gap.min()))
            # Every primitive is symmetric about a plane y = const of its own: moved
            # to y = 0 it shows the in-line arm.
            Ta, Tb = Ta.copy(), Tb.copy()
            Ta[:, 1, 3] = Tb[:, 1, 3] = 0.0
            in_line = np.minimum(in_line, prim_distances(pa, Ta, pb, Tb, 0.0))
        # The 1e-9 forgives rounding of an exact gap (0.06 - 0.02 - 0.03 in floats).
        if gaps and min(gaps) >= threshold_m - 1e-9:
            frac = None if pair in adjacent else float((in_line <= 0.0).mean())
            out.append(SideBySide(pair, min(gaps), tuple(sorted(skip)), frac))
    return out
