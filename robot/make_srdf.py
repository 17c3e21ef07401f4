"""Write robot/narrowspace_robot.srdf: the link pairs whose self-collision check can be
skipped, in MoveIt's SRDF format, beside the planning groups and named poses it keeps.

The method is MoveIt Setup Assistant's (``compute_default_collisions.cpp`` in
``moveit_setup_srdf_plugins``), made stricter where its answer is a guess:

1. **Adjacent**: links joined by a joint (fixed joints included, as in MoveIt), and,
   as in MoveIt, the neighbours of a link without collision geometry count as joined
   to each other. MoveIt has no rule that merges links across fixed joints, and none is
   used here: ``carry_cup`` is adjacent to ``carry_wrist_link`` only, not to the forearm.
2. **Always**: MoveIt disables pairs in collision in more than 95 % of random samples.
   Here such a pair is a modelling error (two parts that overlap whatever the joints
   do), so the script fails instead of writing it down.
3. **Default**: MoveIt also disables pairs in contact at the zero configuration. That
   step is left out on purpose: both carriages sit at rail 0 there, and their contact is
   exactly what must stay checked.
4. **Never**: a pair never in contact in any of N random configurations (all actuated
   joints uniform within their URDF limits, fixed seed) is disabled only if, in
   addition, its closest approach within the joint limits (a dense grid over the joints
   that move it, then a local optimiser: robot/closest_approach.py) is at least
   THRESHOLD_M, and a branch-and-bound over those joints proves that no configuration
   within the limits brings it closer than THRESHOLD_M (robot/never_proof.py). MoveIt
   stops at "not seen colliding in the sample"; here a pair that cannot be proved apart
   stays checked. The header states the closest approach found, rounded down.
5. **The two arms**: a pair with one link on each rail is never disabled, whatever
   the distances (MoveIt has no such rule): the arms share the rail, their relative
   pose spans two joints the planner sets independently, and checking a pair that
   cannot touch costs one bounding-capsule test.

The header also names the pairs of one arm that the side-by-side layout (see the URDF)
keeps apart: their primitives lie in planes y = const at least THRESHOLD_M apart
whatever the joints do, a proof beside the search's, which the script cross-checks.

The robot is read with the app's reader (app/motion/robot.py), from the URDF and the
SRDF beside it; the SRDF's groups and group states are written back as they are (edit
them in the SRDF), everything else is rewritten.

    python robot/make_srdf.py            # writes robot/narrowspace_robot.srdf
    python robot/make_srdf.py --check    # fails if the file is not what it would write
    python robot/make_srdf.py --urdf other.urdf   # writes other.srdf
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

from app.robot.closest_approach import GRID_POINTS, N_STARTS, closest_approach
from app.robot.never_proof import prove_apart
from app.robot.self_collision import (
    RobotShapes,
    adjacent_pairs,
    all_pairs,
    link_poses,
    load_shapes,
    pair_distances,
    rail,
    sample_configurations,
)
from app.robot.side_by_side import SideBySide, side_by_side

from app.errors import RobotError
from app.motion.robot import default_urdf_path

SEED = 0
N_SAMPLES = 10_000
"""MoveIt Setup Assistant's default number of random configurations."""
THRESHOLD_M = 0.010
"""A pair is "Never" only if its closest approach is at least this."""
ALWAYS_FRACTION = 0.95
"""MoveIt's "always in collision" fraction (here: a modelling error)."""


@dataclass(frozen=True)
class PairStats:
    """What the sample and the closest-approach search found for one link pair."""

    pair: tuple[str, str]
    contact_fraction: float
    """Share of samples with signed distance <= 0."""
    closest_m: float
    """The closest approach found: the search's for a pair in contact in no sample,
    else the sample's deepest contact (negative)."""
    two_arms: bool
    """One link on each rail: kept checked whatever the distances."""
    proved_apart: bool
    """A proof that no configuration within the limits brings the pair within the
    threshold (only tried for a pair of one arm found no closer than it)."""


def stated_mm(d_m: float) -> float:
    """A closest approach as the header states it: mm rounded down to 0.1 mm, so the
    pair never comes closer than the figure written."""
    return math.floor(round(d_m * 1e4, 6)) / 10


def compute(
    shapes: RobotShapes, n: int = N_SAMPLES, seed: int = SEED, threshold_m: float = THRESHOLD_M
) -> tuple[set[tuple[str, str]], dict[tuple[str, str], PairStats]]:
    """(adjacent pairs, statistics of every other pair). Raises RuntimeError if a
    non-adjacent pair is in contact in more than ALWAYS_FRACTION of the samples."""
    adjacent = adjacent_pairs(shapes)
    others = [p for p in all_pairs(shapes) if p not in adjacent]
    q = sample_configurations(shapes, n, seed)
    d = pair_distances(shapes, link_poses(shapes, q), others, threshold_m)
    contact = (d <= 0.0).mean(axis=0)
    always = [(p, c) for p, c in zip(others, contact, strict=True) if c > ALWAYS_FRACTION]
    if always:
        raise RuntimeError(
            "pairs in contact in almost every configuration (fix the geometry, do not "
            "disable them): " + ", ".join(f"{a}/{b} {c:.0%}" for (a, b), c in always)
        )
    stats = {}
    for k, pair in enumerate(others):
        # Below the threshold the sample's distances are exact (capsule bounds above).
        closest = float(d[:, k].min())
        if contact[k] == 0.0:
            closest = closest_approach(shapes, pair, q).distance_m
        rails = {rail(shapes, link) for link in pair}
        two_arms = None not in rails and len(rails) == 2
        proved = False
        if not two_arms and contact[k] == 0.0 and closest >= threshold_m:
            proof = prove_apart(shapes, pair, threshold_m, q[0])
            proved = proof.proved
            if not proved:
                print(f"make_srdf: {pair[0]} / {pair[1]} stays checked: not proved "
                      f"{threshold_m * 1000:g} mm apart ({proof.reason})", file=sys.stderr)  # fmt: skip
        stats[pair] = PairStats(pair, float(contact[k]), closest, two_arms, proved)
    return adjacent, stats


def never_pairs(
    stats: dict[tuple[str, str], PairStats], threshold_m: float = THRESHOLD_M
) -> set[tuple[str, str]]:
    """Pairs of one arm (or an arm and the base) in contact in no sample whose closest
    approach is at least the threshold, proved."""
    return {
        p
        for p, s in stats.items()
        if not s.two_arms
        and s.contact_fraction == 0.0
        and s.closest_m >= threshold_m
        and s.proved_apart
    }


def check_side_by_side(
    beside: list[SideBySide],
    stats: dict[tuple[str, str], PairStats],
    threshold_m: float = THRESHOLD_M,
) -> None:
    """Raises RuntimeError unless every non-adjacent side-by-side pair came out Never
    with no distance found below its gap along y (two answers to one question)."""
    never = never_pairs(stats, threshold_m)
    for b in beside:
        if b.pair not in stats:
            continue
        s = stats[b.pair]
        if b.pair not in never or s.closest_m < b.gap_y_m - 1e-9:
            raise RuntimeError(
                f"{b.pair[0]}/{b.pair[1]}: {b.gap_y_m * 1000:.1f} mm apart along y, yet "
                f"{s.closest_m * 1000:.1f} mm apart in some configuration"
            )


def srdf_text(
    shapes: RobotShapes,
    adjacent: set[tuple[str, str]],
    stats: dict[tuple[str, str], PairStats],
    beside: list[SideBySide],
    n: int = N_SAMPLES,
    seed: int = SEED,
    threshold_m: float = THRESHOLD_M,
) -> str:
    """The SRDF document (deterministic: no dates, distances rounded down to 0.1 mm)."""
    model = shapes.model
    never = never_pairs(stats, threshold_m)
    mm = f"{threshold_m * 1000:g} mm"
    dof = len(shapes.joint_names)
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f"<!-- Made by `python robot/make_srdf.py` from {Path(model.urdf_path).name}: rerun",
        "     it after a geometry change, do not edit the collision entries or this text by",
        "     hand. The groups and group states are kept as written here (edit them in this",
        "     file): the planning groups, each a chain to its tool link, and named poses (park:",
        "     where an arm waits while the other works; rest: the pose the carry arm waits",
        "     nearest to, clear of the scene, when it has nothing to play).",
        "",
        f"     MoveIt Setup Assistant's method on {n} random configurations (seed {seed})",
        f"     of all {dof} actuated joints, uniform within their URDF limits, with coal",
        "     signed distances between the URDF collision primitives.",
        "       Adjacent: joined by a joint (MoveIt's rule; no merging across fixed joints).",
        f"       Never: in contact in no sample, and no closer than {mm} anywhere within",
        "         the limits. A pair's distance depends only on the joints that move one",
        f"         link and not the other: a grid of {GRID_POINTS} configurations over those",
        "         joints (limits included), then a bounded local optimiser from the",
        f"         {N_STARTS} closest grid points and the closest samples, found the closest",
        "         approach stated (rounded down to 0.1 mm); and a branch-and-bound over",
        f"         the same joints proves that no configuration comes within {mm} (a",
        "         joint turning by dq moves a point by at most its distance from the axis",
        "         times dq). A pair that cannot be proved apart stays checked.",
        "       A pair with one link on each rail is never disabled: the arms share the rail.",
        '     No pair is "Always" (the script fails on one) or "Default" (not used: both',
        "     carriages share rail 0 there, a contact that must stay checked).",
        "",
        "     Side by side: each forearm turns in a plane beside its upper arm's, which the",
        "     wrist link and the tool share (see the URDF). These pairs of one arm lie in",
        f"     planes at least {mm} apart along y whatever the joints do (gap shown), so",
        "     they cannot touch. In line (every primitive moved to y = 0) the Never ones",
        "     touched in the samples shown; of an adjacent pair only the housing of their",
        "     joint spans both planes.",
    ]
    for sb in beside:
        if sb.in_line_contact_fraction is None:
            what = "Adjacent"
            if sb.housings:
                what += f", {' and '.join(sb.housings)} aside"
        else:
            in_line = round(sb.in_line_contact_fraction * n)
            what = f"{'Never' if sb.pair in never else 'checked'}, in line {in_line}/{n} in contact"
        lines.append(f"       {sb.pair[0]} / {sb.pair[1]}: {sb.gap_y_m * 1000:.1f} mm ({what})")
    sections = [
        (
            ["Never: closest approach within the joint limits."],
            sorted(never),
        ),
        (
            [
                "Checked within one arm or against the base: samples in contact, closest",
                "distance found (negative = depth).",
            ],
            sorted(p for p, s in stats.items() if p not in never and not s.two_arms),
        ),
        (
            ["Checked between the two arms: samples in contact, closest distance found."],
            sorted(p for p, s in stats.items() if p not in never and s.two_arms),
        ),
    ]
    for title, pairs in sections:
        lines += ["", *(f"     {t}" for t in title)]
        for la, lb in pairs:
            st = stats[(la, lb)]
            hits = "" if (la, lb) in never else f"{round(st.contact_fraction * n)}/{n}, "
            lines.append(f"       {la} / {lb}: {hits}{stated_mm(st.closest_m):.1f} mm")
    lines += ["-->", f'<robot name="{model.name}">']
    lines += _groups_xml(shapes)
    disabled = [(p, "Adjacent") for p in adjacent] + [(p, "Never") for p in never]
    for (a, b), reason in sorted(disabled):
        lines.append(f'  <disable_collisions link1="{a}" link2="{b}" reason="{reason}"/>')
    lines += ["</robot>", ""]
    return "\n".join(lines)


def _groups_xml(shapes: RobotShapes) -> list[str]:
    """The model's planning groups and group states, as SRDF elements."""
    model = shapes.model
    lines = []
    for g in model.groups.values():
        if g.tool_link != g.tip_link:
            raise RuntimeError(
                f"group {g.name}: an <end_effector> sets its tool link, which this script "
                "does not write; end the chain at the tool link instead"
            )
        lines += [
            f'  <group name="{g.name}">',
            f'    <chain base_link="{g.base_link}" tip_link="{g.tip_link}"/>',
            "  </group>",
        ]
    for st in model.group_states:
        lines.append(f'  <group_state name="{st.name}" group="{st.group}">')
        lines += [f'    <joint name="{j}" value="{v!r}"/>' for j, v in st.values]
        lines.append("  </group_state>")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--urdf", type=Path, default=Path(default_urdf_path()),
                    help="robot URDF (default: the built-in one)")  # fmt: skip
    ap.add_argument("--out", type=Path, help="SRDF to write (default: the URDF's, .srdf)")
    ap.add_argument("--check", action="store_true", help="compare with the file, write nothing")
    args = ap.parse_args(argv)
    out = args.out or args.urdf.with_suffix(".srdf")
    try:
        shapes = load_shapes(args.urdf)
        adjacent, stats = compute(shapes)
        beside = side_by_side(shapes, sample_configurations(shapes, N_SAMPLES, SEED), THRESHOLD_M)
        check_side_by_side(beside, stats)
        text = srdf_text(shapes, adjacent, stats, beside)
    except (RuntimeError, RobotError, ValueError) as exc:
        print(f"make_srdf: {exc}", file=sys.stderr)
        return 2
    never = never_pairs(stats)
    print(f"{len(adjacent)} Adjacent, {len(never)} Never, {len(stats) - len(never)} checked")
    for p, s in sorted(stats.items()):
        if p not in never:
            print(f"  checked {p[0]} / {p[1]}: {s.contact_fraction:.1%} in contact, "
                  f"closest {s.closest_m * 1000:.1f} mm")  # fmt: skip
    if args.check:
        same = out.is_file() and out.read_text() == text
        print(f"{out}: {'up to date' if same else 'differs from what the script writes'}")
        return 0 if same else 1
    out.write_text(text)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
