"""The SRDF's "Never" pairs come no closer than its header says: an independent
randomized search (its own forward kinematics from yourdfpy's parse of the URDF, coal
shapes made here, samples biased to the joint limits, Nelder-Mead from the closest)
finds no configuration within the joint limits that beats a stated closest approach."""

from __future__ import annotations

import re
from pathlib import Path

import coal
import numpy as np
import pytest
import yourdfpy
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from app.motion.robot import default_urdf_path

SEED = 20_251_218
"""Not the generator's seed, nor any sample it saw."""
N_RANDOM = 1_500
"""Random configurations per pair."""
N_LOCAL = 3
"""Nelder-Mead runs per pair, from the closest random configurations."""
TOL_M = 1e-5
"""What a stated figure may be beaten by: the header rounds down to 0.1 mm, so only the
distance solvers' error (GJK to 1e-6 here, ~1e-7 m) remains."""


@pytest.fixture(scope="module")
def urdf():
    return yourdfpy.URDF.load(default_urdf_path(), load_meshes=False)


def stated_never(srdf_path: Path) -> tuple[dict[tuple[str, str], float], set[tuple[str, str]]]:
    """({pair: stated closest approach in m} from the header, {pairs disabled as Never})."""
    text = srdf_path.read_text()
    block = text.split("Never: closest approach within the joint limits.", 1)[1]
    block = block.split("\n\n", 1)[0]
    stated = {
        (m[1], m[2]): float(m[3]) / 1000
        for m in re.finditer(r"^ +(\S+) / (\S+): (-?[0-9.]+) mm$", block, re.MULTILINE)
    }
    never = {
        tuple(sorted((m[1], m[2])))
        for m in re.finditer(r'link1="(\S+)" link2="(\S+)" reason="Never"', text)
    }
    return stated, never  # type: ignore[return-value]


def _chain(urdf: yourdfpy.URDF, link: str) -> list:
    parent = {j.child: j for j in urdf.joint_map.values()}
    out = []
    while link in parent:
        out.append(parent[link])
        link = parent[link].parent
    return out[::-1]


def poses(urdf: yourdfpy.URDF, link: str, Q: np.ndarray) -> np.ndarray:
    """(n, 4, 4) world pose of ``link`` at configurations Q (n, dof) in yourdfpy's
    joint order, multiplied out here from the joints' origins and axes."""
    names = list(urdf.actuated_joint_names)
    T = np.broadcast_to(np.eye(4), (len(Q), 4, 4)).copy()
    for j in _chain(urdf, link):
        O = j.origin if j.origin is not None else np.eye(4)
        M = np.broadcast_to(np.eye(4), (len(Q), 4, 4)).copy()
        if j.type in ("revolute", "continuous"):
            q = Q[:, names.index(j.name)]
            M[:, :3, :3] = Rotation.from_rotvec(np.outer(q, j.axis)).as_matrix()
        elif j.type == "prismatic":
            M[:, :3, 3] = np.outer(Q[:, names.index(j.name)], j.axis)
        T = T @ O @ M
    return T


def shapes(urdf: yourdfpy.URDF, link: str) -> list[tuple[coal.ShapeBase, np.ndarray]]:
    out = []
    for col in urdf.link_map[link].collisions:
        g = col.geometry
        if g.cylinder is not None:
            s = coal.Cylinder(g.cylinder.radius, g.cylinder.length)
        elif g.box is not None:
            s = coal.Box(*g.box.size)
        else:
            s = coal.Sphere(g.sphere.radius)
        out.append((s, col.origin if col.origin is not None else np.eye(4)))
    return out


class Pair:
    """Exact distance of one link pair over the joints that move either link."""

    def __init__(self, urdf: yourdfpy.URDF, a: str, b: str) -> None:
        self.urdf, self.links = urdf, (a, b)
        names = list(urdf.actuated_joint_names)
        self.idx = sorted(
            {
                names.index(j.name)
                for link in (a, b)
                for j in _chain(urdf, link)
                if j.type != "fixed"
            }
        )
        self.lo = np.array([urdf.joint_map[names[k]].limit.lower for k in self.idx])
        self.hi = np.array([urdf.joint_map[names[k]].limit.upper for k in self.idx])
        self.dof = len(names)
        self.shapes = [shapes(urdf, a), shapes(urdf, b)]
        self.request = coal.DistanceRequest()
        self.request.enable_signed_distance = True

    def distances(self, X: np.ndarray) -> np.ndarray:
        """(n,) signed distance at joint values X (n, len(idx))."""
        Q = np.zeros((len(X), self.dof))
        Q[:, self.idx] = X
        Ta, Tb = (poses(self.urdf, link, Q) for link in self.links)
        out = np.full(len(X), np.inf)
        for i in range(len(X)):
            for sa, Oa in self.shapes[0]:
                A = Ta[i] @ Oa
                for sb, Ob in self.shapes[1]:
                    B = Tb[i] @ Ob
                    d = coal.distance(
                        sa, coal.Transform3s(A[:3, :3], A[:3, 3]),
                        sb, coal.Transform3s(B[:3, :3], B[:3, 3]),
                        self.request, coal.DistanceResult(),
                    )  # fmt: skip
                    out[i] = min(out[i], d)
        return out


def search(pair: Pair, rng: np.random.Generator) -> float:
    """The smallest distance found: random configurations, each joint at a limit with
    probability 1/2 (a folded arm is closest at its limits), then Nelder-Mead."""
    n = len(pair.idx)
    X = rng.uniform(pair.lo, pair.hi, size=(N_RANDOM, n))
    at = rng.integers(0, 4, size=X.shape)
    X = np.where(at == 0, pair.lo, np.where(at == 1, pair.hi, X))
    d = pair.distances(X)
    best = float(d.min())
    for i in np.argsort(d)[:N_LOCAL]:
        res = minimize(
            lambda x: float(pair.distances(np.clip(x, pair.lo, pair.hi)[None])[0]),
            X[i],
            method="Nelder-Mead",
            bounds=list(zip(pair.lo, pair.hi, strict=True)),
            options={"maxfev": 250, "xatol": 1e-6, "fatol": 1e-9},
        )
        best = min(best, float(res.fun))
    return best


def test_this_forward_kinematics_is_yourdfpys(urdf):
    """The search's own FK agrees with yourdfpy's on random configurations."""
    rng = np.random.default_rng(1)
    names = urdf.actuated_joint_names
    lo = np.array([urdf.joint_map[n].limit.lower for n in names])
    hi = np.array([urdf.joint_map[n].limit.upper for n in names])
    Q = rng.uniform(lo, hi, size=(5, len(names)))
    for link in urdf.link_map:
        T = poses(urdf, link, Q)
        for i, q in enumerate(Q):
            urdf.update_cfg(q)
            np.testing.assert_allclose(T[i], urdf.get_transform(link), atol=1e-12)


def test_the_header_states_every_never_pair_once():
    """The header's list and the disable_collisions entries name the same pairs."""
    stated, never = stated_never(Path(default_urdf_path()).with_suffix(".srdf"))
    assert set(stated) == never and len(never) >= 5


@pytest.mark.timeout(120)
def test_no_never_pair_comes_closer_than_stated(urdf):
    """For every Never pair, within the joint limits, an independent randomized search
    (about 2,500 distance evaluations per pair: a few seconds) finds nothing closer
    than the stated closest approach, and comes within 0.5 mm of it (the figure is the
    closest approach, not a loose bound)."""
    stated, _ = stated_never(Path(default_urdf_path()).with_suffix(".srdf"))
    rng = np.random.default_rng(SEED)
    found = {p: search(Pair(urdf, *p), rng) for p in sorted(stated)}
    mm = {p: (round(d * 1000, 2), round(stated[p] * 1000, 1)) for p, d in found.items()}
    beaten = {p: v for p, v in mm.items() if found[p] < stated[p] - TOL_M}
    assert not beaten, f"found (mm) vs stated (mm): {beaten}"
    loose = {p: v for p, v in mm.items() if found[p] > stated[p] + 0.5e-3}
    assert not loose, f"found (mm) vs stated (mm): {loose}"
