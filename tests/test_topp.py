"""The compiled time parameterisation (app.motion.topp) against toppra, its oracle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from app.motion.kinematics import load_robot
from app.motion.topp import Spline, time_parameterize


def _toppra_duration(q: np.ndarray, vlim: np.ndarray, alim: np.ndarray) -> float:
    """toppra 0.6 on the same path and grid, with the same limit check and stretch."""
    toppra = pytest.importorskip("toppra")
    import toppra.algorithm as ta
    import toppra.constraint as constraint

    seg = np.linalg.norm(np.diff(q, axis=0), axis=1)
    ss = np.concatenate([[0.0], np.cumsum(seg)])
    ss /= ss[-1]
    path = toppra.SplineInterpolator(ss, q)
    n_grid = int(min(2000, max(100, 4 * len(q))))
    inst = ta.TOPPRA(
        [
            constraint.JointVelocityConstraint(np.stack([-vlim, vlim], axis=1)),
            constraint.JointAccelerationConstraint(np.stack([-alim, alim], axis=1)),
        ],
        path,
        gridpoints=np.linspace(0.0, 1.0, n_grid),
        parametrizer="ParametrizeConstAccel",
    )
    jnt = inst.compute_trajectory(0.0, 0.0)
    tf = np.linspace(0.0, jnt.duration, max(2000, 8 * n_grid))
    rv = float(np.max(np.abs(jnt(tf, 1)) / vlim))
    ra = float(np.max(np.abs(jnt(tf, 2)) / alim))
    return float(jnt.duration) * max(1.0, rv, math.sqrt(ra)) * (1.0 + 1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_duration_matches_toppra_on_random_joint_paths(seed):
    """Random smooth joint paths: same time-optimal duration as toppra (within 0.1 %),
    limits kept at every output sample, at rest at both ends."""
    arm = load_robot()
    rng = np.random.default_rng(seed)
    k = int(rng.integers(4, 12))
    knots = np.cumsum(rng.normal(scale=0.15, size=(k, 4)), axis=0)
    # A dense path through the knots, as IK of a densified cup polyline gives.
    u = np.linspace(0.0, 1.0, k)
    q = CubicSpline(u, knots)(np.linspace(0.0, 1.0, 40 * k))
    alim = np.full(4, 2.0)
    t, qs, qd, qdd = time_parameterize(q, arm.velocity, alim, 0.02)
    assert t[-1] == pytest.approx(_toppra_duration(q, arm.velocity, alim), rel=1e-3)
    assert np.all(np.abs(qd) <= arm.velocity * (1 + 1e-6))
    assert np.all(np.abs(qdd) <= alim * (1 + 1e-6))
    np.testing.assert_allclose(qs[[0, -1]], q[[0, -1]], atol=1e-12)
    np.testing.assert_allclose(qd[[0, -1]], 0.0, atol=1e-9)


def test_spline_matches_scipy_not_a_knot():
    """The compiled spline is scipy's not-a-knot CubicSpline (values and derivatives)."""
    rng = np.random.default_rng(7)
    x = np.concatenate([[0.0], np.cumsum(rng.uniform(0.01, 0.1, 60))])
    y = rng.normal(size=(61, 4))
    ref = CubicSpline(x, y)
    s = np.linspace(0.0, x[-1], 777)
    q, d1, d2 = Spline(x, y).eval(s)
    for got, nu in ((q, 0), (d1, 1), (d2, 2)):
        want = ref(s, nu)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max())
