"""Time-optimal timing of a joint path: TOPP-RA, the not-a-knot spline, the profile.

``time_parameterize(q_dense, vlim, alim, dt_s)`` times a dense joint path rest to rest
within per-joint velocity and acceleration limits: a not-a-knot cubic spline q(s)
through the points (as toppra's SplineInterpolator), the time-optimal s(t) by
reachability analysis (TOPP-RA: Pham and Pham, IEEE T-RO 2018, the algorithm the
toppra library implements, compiled here for speed and tested against toppra), and
piecewise-constant path accelerations (toppra's ParametrizeConstAccel).
"""

from __future__ import annotations

import math

import numpy as np

from app.errors import TrajectoryError
from app.jit import kernel


@kernel
def _u_range(x, i, two_d, qs, qss, alim, kmax_next):
    """Interval (lo, hi) of path accelerations u allowed at squared path speed x on the
    grid step i -> i + 1 (hi < lo: none), and the slopes d lo / dx, d hi / dx of the
    active bounds: joint accelerations within alim at both ends of the step (toppra's
    "interpolation" discretisation) and 0 <= x + 2 d u <= kmax_next.
    """
    lo = -x / two_d
    hi = (kmax_next - x) / two_d
    s_lo = s_hi = -1.0 / two_d
    for g in (i, i + 1):
        xu = two_d if g > i else 0.0  # x at grid point g is x + xu * u
        for k in range(qs.shape[1]):
            a = qs[g, k] + qss[g, k] * xu  # coefficient of u
            c = qss[g, k]  # coefficient of x
            if abs(a) <= 1e-12:
                if abs(c * x) > alim[k]:
                    return 1.0, -1.0, 0.0, 0.0
                continue
            up = (alim[k] - c * x) / a
            dn = (-alim[k] - c * x) / a
            if a < 0.0:
                up, dn = dn, up
            if up < hi:
                hi, s_hi = up, -c / a
            if dn > lo:
                lo, s_lo = dn, -c / a
    return lo, hi, s_lo, s_hi


@kernel
def _x_max(i, xcap, two_d, qs, qss, alim, kmax_next):
    """Largest x in [0, xcap] with an admissible u on step i (-1 if not even x = 0).

    g(x) = lo(x) - hi(x) is convex and piecewise linear, g(0) <= 0: Newton from the
    right lands on its largest root in a few exact steps."""
    for k in range(qs.shape[1]):
        # Constraints that do not involve u bound x directly.
        for g, xu in ((i, 0.0), (i + 1, two_d)):
            if abs(qs[g, k] + qss[g, k] * xu) <= 1e-12 and qss[g, k] != 0.0:
                xcap = min(xcap, alim[k] / abs(qss[g, k]))
    lo, hi, s_lo, s_hi = _u_range(xcap, i, two_d, qs, qss, alim, kmax_next)
    if lo <= hi:
        return xcap  # the usual case: the velocity limit decides
    lo, hi, s_lo, s_hi = _u_range(0.0, i, two_d, qs, qss, alim, kmax_next)
    if hi < lo:
        return -1.0
    x = xcap
    for _ in range(64):
        lo, hi, s_lo, s_hi = _u_range(x, i, two_d, qs, qss, alim, kmax_next)
        gx = lo - hi
        if gx <= 1e-12 * (abs(lo) + abs(hi)):  # a root up to rounding
            return x
        slope = s_lo - s_hi
        if not slope > 0.0:
            break
        nx = x - gx / slope
        if not 0.0 <= nx < x:
            break
        x = nx
    # Did not settle (rounding on flat pieces): bisect [0, x].
    a, b = 0.0, x
    for _ in range(100):
        mid = 0.5 * (a + b)
        lo, hi, s_lo, s_hi = _u_range(mid, i, two_d, qs, qss, alim, kmax_next)
        if lo <= hi:
            a = mid
        else:
            b = mid
        if b - a <= 1e-12 * b:
            break
    return a


@kernel
def _topp(qs, qss, vlim, alim, delta):
    """Time-optimal path parameterisation by reachability analysis (TOPP-RA: Pham and
    Pham, IEEE T-RO 2018, the algorithm toppra implements), rest to rest, on a uniform
    grid of step ``delta`` in s.

    qs, qss: (N+1, 4) dq/ds and d2q/ds2 at the grid points. Returns x = sdot^2 (N+1,)
    and the constant u = sddot of each step (N,); empty arrays if no profile exists.
    """
    n = qs.shape[0]
    two_d = 2.0 * delta
    # Backward pass: the largest x_i from which the rest of the path can still stop.
    kmax = np.empty(n)
    kmax[n - 1] = 0.0
    for i in range(n - 2, -1, -1):
        xv = 1e12
        for k in range(qs.shape[1]):
            if abs(qs[i, k]) > 1e-12:
                xv = min(xv, (vlim[k] / abs(qs[i, k])) ** 2)
        kmax[i] = _x_max(i, xv, two_d, qs, qss, alim, kmax[i + 1])
        if kmax[i] < 0.0:
            return np.empty(0), np.empty(0)
    # Forward pass: the greatest admissible acceleration, staying inside the sets.
    x = np.empty(n)
    u = np.empty(n - 1)
    x[0] = 0.0
    for i in range(n - 1):
        lo, hi, _, _ = _u_range(x[i], i, two_d, qs, qss, alim, kmax[i + 1])
        ui = max(hi, lo)
        xn = x[i] + two_d * ui
        if xn < 0.0:
            xn = 0.0
            ui = -x[i] / two_d
        u[i] = ui
        x[i + 1] = xn
    if n > 1:
        x[n - 1] = 0.0
        u[n - 2] = -x[n - 2] / two_d
    for i in range(n - 1):
        if x[i] + x[i + 1] <= 0.0:
            return np.empty(0), np.empty(0)
    return x, u


@kernel
def _spline_not_a_knot(x, y):
    """Coefficients (4, n - 1, d) in scipy's PPoly layout of the not-a-knot cubic
    spline through (x (n,), y (n, d)), n >= 4: scipy's CubicSpline system (slopes from
    a tridiagonal system with not-a-knot end rows), solved by the Thomas algorithm."""
    n, dim = y.shape
    dx = np.empty(n - 1)
    for i in range(n - 1):
        dx[i] = x[i + 1] - x[i]
    slope = np.empty((n - 1, dim))
    for i in range(n - 1):
        for k in range(dim):
            slope[i, k] = (y[i + 1, k] - y[i, k]) / dx[i]
    lower = np.zeros(n)  # lower[i]: coefficient of s[i - 1] in row i
    diag = np.empty(n)
    upper = np.zeros(n)  # upper[i]: coefficient of s[i + 1] in row i
    b = np.empty((n, dim))
    diag[0] = dx[1]
    upper[0] = x[2] - x[0]
    d = x[2] - x[0]
    for k in range(dim):
        b[0, k] = ((dx[0] + 2.0 * d) * dx[1] * slope[0, k] + dx[0] ** 2 * slope[1, k]) / d
    for i in range(1, n - 1):
        lower[i] = dx[i]
        diag[i] = 2.0 * (dx[i - 1] + dx[i])
        upper[i] = dx[i - 1]
        for k in range(dim):
            b[i, k] = 3.0 * (dx[i] * slope[i - 1, k] + dx[i - 1] * slope[i, k])
    diag[n - 1] = dx[n - 3]
    lower[n - 1] = x[n - 1] - x[n - 3]
    d = x[n - 1] - x[n - 3]
    for k in range(dim):
        b[n - 1, k] = (
            dx[n - 2] ** 2 * slope[n - 3, k] + (2.0 * d + dx[n - 2]) * dx[n - 3] * slope[n - 2, k]
        ) / d
    for i in range(1, n):
        w = lower[i] / diag[i - 1]
        diag[i] -= w * upper[i - 1]
        for k in range(dim):
            b[i, k] -= w * b[i - 1, k]
    s = np.empty((n, dim))
    for k in range(dim):
        s[n - 1, k] = b[n - 1, k] / diag[n - 1]
    for i in range(n - 2, -1, -1):
        for k in range(dim):
            s[i, k] = (b[i, k] - upper[i] * s[i + 1, k]) / diag[i]
    c = np.empty((4, n - 1, dim))
    for i in range(n - 1):
        for k in range(dim):
            t = (s[i, k] + s[i + 1, k] - 2.0 * slope[i, k]) / dx[i]
            c[0, i, k] = t / dx[i]
            c[1, i, k] = (slope[i, k] - s[i, k]) / dx[i] - t
            c[2, i, k] = s[i, k]
            c[3, i, k] = y[i, k]
    return c


@kernel
def _right_of(a, v):
    """np.searchsorted(a, v, side="right") for a sorted a (a string argument would
    compile numba's whole unicode support into the caller: seconds on a cold start)."""
    lo, hi = 0, a.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] <= v:
            lo = mid + 1
        else:
            hi = mid
    return lo


@kernel
def _pp_eval(brk, coef, s):
    """Value, first and second derivative (each (len(s), d)) of a PPoly at s."""
    m, dim = s.shape[0], coef.shape[2]
    q = np.empty((m, dim))
    d1 = np.empty((m, dim))
    d2 = np.empty((m, dim))
    last = brk.shape[0] - 2
    for j in range(m):
        p = min(max(_right_of(brk, s[j]) - 1, 0), last)
        h = s[j] - brk[p]
        for k in range(dim):
            c0, c1, c2, c3 = coef[0, p, k], coef[1, p, k], coef[2, p, k], coef[3, p, k]
            q[j, k] = ((c0 * h + c1) * h + c2) * h + c3
            d1[j, k] = (3.0 * c0 * h + 2.0 * c1) * h + c2
            d2[j, k] = 6.0 * c0 * h + 2.0 * c1
    return q, d1, d2


class Spline:
    """q(s) through dense IK points: not-a-knot cubic, as toppra's SplineInterpolator."""

    def __init__(self, ss: np.ndarray, q: np.ndarray) -> None:
        if len(ss) >= 4:
            self.x, self.c = ss, _spline_not_a_knot(ss, q)
        else:
            from scipy.interpolate import CubicSpline

            sp = CubicSpline(ss, q, bc_type="not-a-knot" if len(ss) > 2 else "natural")
            self.x, self.c = np.ascontiguousarray(sp.x), np.ascontiguousarray(sp.c)

    def eval(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _pp_eval(self.x, self.c, np.ascontiguousarray(s, dtype=float))


class Profile:
    """q(s(t)) for a joint spline q(s) and a piecewise-constant-acceleration s(t)
    (toppra's ParametrizeConstAccel)."""

    def __init__(self, spline: Spline, ss: np.ndarray, x: np.ndarray, u: np.ndarray) -> None:
        sd = np.sqrt(np.maximum(x, 0.0))
        self.spline, self.ss, self.sd, self.u = spline, ss, sd, u
        self.ts = np.concatenate([[0.0], np.cumsum(2.0 * np.diff(ss) / (sd[:-1] + sd[1:]))])
        self.duration = float(self.ts[-1])

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        idx = np.clip(np.searchsorted(self.ts, t, side="right") - 1, 0, len(self.u) - 1)
        dt = t - self.ts[idx]
        u = self.u[idx]
        sd = self.sd[idx] + dt * u
        s = np.clip(self.ss[idx] + dt * (self.sd[idx] + 0.5 * dt * u), 0.0, 1.0)
        q, d1, d2 = self.spline.eval(s)
        return q, d1 * sd[:, None], d2 * (sd * sd)[:, None] + d1 * u[:, None]


@kernel
def _limit_ratios(ts, sd, u, ss, n_check, brk, coef, vlim, alim):
    """max_t |qd_k(t)| / vlim_k and max_t |qdd_k(t)| / alim_k over n_check times evenly
    spaced in [0, ts[-1]], for the spline with breaks brk and coefficients coef (4, m, d)
    (scipy PPoly layout) along the profile (ts, sd, u). One sweep: s(t) is monotone."""
    rv = 0.0
    ra = 0.0
    seg = 0
    piece = 0
    duration = ts[-1]
    for c in range(n_check):
        t = duration * c / (n_check - 1)
        while seg < u.shape[0] - 1 and ts[seg + 1] <= t:
            seg += 1
        dt = t - ts[seg]
        sdot = sd[seg] + dt * u[seg]
        s = min(max(ss[seg] + dt * (sd[seg] + 0.5 * dt * u[seg]), 0.0), 1.0)
        while piece < brk.shape[0] - 2 and brk[piece + 1] <= s:
            piece += 1
        h = s - brk[piece]
        for k in range(coef.shape[2]):
            d1 = (3.0 * coef[0, piece, k] * h + 2.0 * coef[1, piece, k]) * h + coef[2, piece, k]
            d2 = 6.0 * coef[0, piece, k] * h + 2.0 * coef[1, piece, k]
            rv = max(rv, abs(d1 * sdot) / vlim[k])
            ra = max(ra, abs(d2 * sdot * sdot + d1 * u[seg]) / alim[k])
    return rv, ra


def time_parameterize(
    q_dense: np.ndarray, vlim: np.ndarray, alim: np.ndarray, dt_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, q, qd, qdd) of the time-optimal rest-to-rest motion through q_dense (n, d)
    (distinct consecutive points) within vlim, alim (d,), sampled at t = 0, dt_s,
    2 dt_s, ... and at the end (so the last step may be shorter than dt_s).

    Every returned sample is within both limits exactly (|qd| <= vlim, |qdd| <= alim).
    Raises TrajectoryError when no velocity profile exists.
    """
    # Path parameter: cumulative joint-space distance (strictly increasing after dedupe).
    seg = np.linalg.norm(np.diff(q_dense, axis=0), axis=1)
    ss = np.concatenate([[0.0], np.cumsum(seg)])
    ss /= ss[-1]
    spline = Spline(ss, q_dense)
    n_grid = int(min(2000, max(100, 4 * len(q_dense))))
    grid = np.linspace(0.0, 1.0, n_grid)
    _, d1, d2 = spline.eval(grid)
    x, u = _topp(d1, d2, vlim, alim, 1.0 / (n_grid - 1))
    if len(x) == 0:
        raise TrajectoryError("time parameterisation failed (no feasible velocity profile)")
    prof = Profile(spline, grid, x, u)
    duration = prof.duration
    # The limits hold at the grid points only; between them (and where the dense spline
    # turns a polyline corner) they can be exceeded a little. Check on a fine time grid
    # and stretch time uniformly: q(t / k) has velocity / k and acceleration / k^2, so
    # k = max(ratio_v, sqrt(ratio_a)) restores both limits.
    ratio_v, ratio_a = _limit_ratios(
        prof.ts, prof.sd, prof.u, grid, max(2000, 8 * n_grid), spline.x, spline.c, vlim, alim
    )
    k = max(1.0, ratio_v, math.sqrt(ratio_a)) * (1.0 + 1e-9)
    # The exported samples land between the check's times: check them too, and stretch
    # again until every one is within the limits (a stretch lowers the ratios at every
    # point of the profile, but moves the samples to other points: hence the loop; one
    # extra round is the most seen).
    for _ in range(50):
        t = sample_times(duration * k, dt_s)
        q, qd, qdd = prof(t / k)
        qd, qdd = qd / k, qdd / (k * k)
        rv = float(np.max(np.abs(qd) / vlim))
        ra = float(np.max(np.abs(qdd) / alim))
        if rv <= 1.0 and ra <= 1.0:
            return t, q, qd, qdd
        k *= max(1.0, rv, math.sqrt(ra)) * (1.0 + 1e-12)
    raise TrajectoryError("time parameterisation did not settle within the joint limits")


def sample_times(duration_s: float, dt_s: float) -> np.ndarray:
    """0, dt, 2 dt, ... < duration, then the duration itself (the last step shorter)."""
    n = math.floor(duration_s / dt_s * (1.0 + 1e-12))
    t = np.arange(n + 1) * dt_s
    if duration_s - t[-1] > 1e-9 * max(1.0, duration_s):
        t = np.append(t, duration_s)
    else:
        t[-1] = duration_s
    return t if len(t) >= 2 else np.array([0.0, duration_s])
