"""The compiled geometry of the in-plane model: frames, element placement and pair
distances (numba; flat arrays, see ``CollisionModel.kernel_args``)."""

from __future__ import annotations

import math

import numpy as np

from app.jit import kernel


@kernel(inline=True)
def _frames(q, chain):
    """Planar frames (x, z, cos, sin) of carriage, upper arm, forearm and wrist for q,
    as 16 scalars (no scratch array: a heap allocation per call would dominate)."""
    c0, s0 = math.cos(chain[2]), math.sin(chain[2])
    x1, z1 = chain[3], chain[4]
    t1 = chain[5] + chain[12] * q[1]
    c1, s1 = math.cos(t1), math.sin(t1)
    x2 = x1 + c1 * chain[6] - s1 * chain[7]
    z2 = z1 + s1 * chain[6] + c1 * chain[7]
    t2 = t1 + chain[8] + chain[13] * q[2]
    c2, s2 = math.cos(t2), math.sin(t2)
    x3 = x2 + c2 * chain[9] - s2 * chain[10]
    z3 = z2 + s2 * chain[9] + c2 * chain[10]
    t3 = t2 + chain[11] + chain[14] * q[3]
    c3, s3 = math.cos(t3), math.sin(t3)
    return (
        chain[0], chain[1], c0, s0, x1, z1, c1, s1, x2, z2, c2, s2, x3, z3, c3, s3
    )  # fmt: skip


@kernel
def _place(q, chain, frame, start, count, verts, centre, out_v, out_c):
    """World vertices (out_v) and circle centres (out_c) of every element for q: the
    moving ones through their frame, the static ones copied."""
    fr = _frames(q, chain)
    for e in range(frame.shape[0]):
        f = frame[e]
        if f < 0:
            fx, fz, c, s = 0.0, 0.0, 1.0, 0.0
        else:
            fx, fz, c, s = fr[4 * f], fr[4 * f + 1], fr[4 * f + 2], fr[4 * f + 3]
        for k in range(start[e], start[e] + count[e]):
            x, z = verts[k, 0], verts[k, 1]
            out_v[k, 0] = fx + c * x - s * z
            out_v[k, 1] = fz + s * x + c * z
        x, z = centre[e, 0], centre[e, 1]
        out_c[e, 0] = fx + c * x - s * z
        out_c[e, 1] = fz + s * x + c * z


@kernel(inline=True)
def _point_seg(px, pz, ax, az, bx, bz):
    dx, dz = bx - ax, bz - az
    dd = dx * dx + dz * dz
    t = 0.0 if dd == 0.0 else min(1.0, max(0.0, ((px - ax) * dx + (pz - az) * dz) / dd))
    ex, ez = ax + t * dx - px, az + t * dz - pz
    return math.sqrt(ex * ex + ez * ez)


@kernel
def _overlap(w, sa, na, sb, nb, nx, nz):
    """How far cores a and b must move apart along the axis (nx, nz) to separate their
    projections on it (< 0: they are apart by that much)."""
    lo_a = hi_a = w[sa, 0] * nx + w[sa, 1] * nz
    for k in range(sa + 1, sa + na):
        v = w[k, 0] * nx + w[k, 1] * nz
        lo_a = min(lo_a, v)
        hi_a = max(hi_a, v)
    lo_b = hi_b = w[sb, 0] * nx + w[sb, 1] * nz
    for k in range(sb + 1, sb + nb):
        v = w[k, 0] * nx + w[k, 1] * nz
        lo_b = min(lo_b, v)
        hi_b = max(hi_b, v)
    return min(hi_a - lo_b, hi_b - lo_a)


@kernel
def _min_overlap(w, s, n, so, no, best):
    """min(best, overlap on every axis that core (s, n) contributes): its edge normals,
    and a segment's direction too (so two collinear segments can come apart)."""
    if n < 2:
        return best
    ne = 1 if n == 2 else n
    for k in range(ne):
        a = s + k
        b = s + (k + 1) % n
        ex, ez = w[b, 0] - w[a, 0], w[b, 1] - w[a, 1]
        L = math.sqrt(ex * ex + ez * ez)
        if L == 0.0:
            continue
        best = min(best, _overlap(w, s, n, so, no, ez / L, -ex / L))
        if n == 2:
            best = min(best, _overlap(w, s, n, so, no, ex / L, ez / L))
        if best < 0.0:
            return best
    return best


@kernel
def _poly_sd(w, sa, na, sb, nb):
    """Signed distance of two convex cores given by their world vertices w[sa:sa+na]
    and w[sb:sb+nb] (CCW; 1 vertex = point, 2 = segment): the Euclidean distance when
    apart (separating axis found), minus the smallest overlap over the axes otherwise."""
    pen = _min_overlap(w, sa, na, sb, nb, np.inf)
    if pen >= 0.0:
        pen = _min_overlap(w, sb, nb, sa, na, pen)
    if 0.0 <= pen < np.inf:
        return -pen
    # Apart (a separating axis), or no axis at all (points, zero-length segments): the
    # closest points of two convex polygons lie on a vertex of one and an edge of the
    # other.
    best = np.inf
    for s1, n1, s2, n2 in ((sa, na, sb, nb), (sb, nb, sa, na)):
        ne = 0 if n2 < 2 else (1 if n2 == 2 else n2)
        for i in range(s1, s1 + n1):
            px, pz = w[i, 0], w[i, 1]
            if n2 == 1:
                dx, dz = px - w[s2, 0], pz - w[s2, 1]
                best = min(best, math.sqrt(dx * dx + dz * dz))
            for k in range(ne):
                a = s2 + k
                b = s2 + (k + 1) % n2
                best = min(best, _point_seg(px, pz, w[a, 0], w[a, 1], w[b, 0], w[b, 1]))
    return best


@kernel(inline=True)
def _pair_lb(a, b, wc, reach, y_lo, y_hi):
    dx, dz = wc[a, 0] - wc[b, 0], wc[a, 1] - wc[b, 1]
    s = math.sqrt(dx * dx + dz * dz) - reach[a] - reach[b]
    gap = max(0.0, y_lo[a] - y_hi[b], y_lo[b] - y_hi[a])
    return s if gap == 0.0 else math.sqrt(max(s, 0.0) ** 2 + gap * gap)


@kernel(inline=True)
def _pair_d(a, b, wv, start, count, radius, y_lo, y_hi):
    s = _poly_sd(wv, start[a], count[a], start[b], count[b]) - radius[a] - radius[b]
    gap = max(0.0, y_lo[a] - y_hi[b], y_lo[b] - y_hi[a])
    return s if gap == 0.0 else math.sqrt(max(s, 0.0) ** 2 + gap * gap)


@kernel
def _closest(wv, wc, start, count, radius, y_lo, y_hi, reach, pairs, stop_below, dist):
    """(min distance, its pair) over the pairs for placed elements; pairs whose circle
    bound cannot beat the best are skipped. Fills ``dist`` (P,) with each pair's exact
    distance or, if skipped, its lower bound. Returns as soon as the best is below
    ``stop_below``."""
    best = np.inf
    at = -1
    for p in range(pairs.shape[0]):
        a, b = pairs[p, 0], pairs[p, 1]
        lb = _pair_lb(a, b, wc, reach, y_lo, y_hi)
        if lb >= best:
            dist[p] = lb
            continue
        d = _pair_d(a, b, wv, start, count, radius, y_lo, y_hi)
        dist[p] = d
        if d < best:
            best, at = d, p
            if best < stop_below:
                return best, at
    return best, at


@kernel
def _one(
    q, chain, frame, start, count, verts, radius, y_lo, y_hi, centre, reach, pairs, stop_below
):
    """(clearance, closest pair) of one configuration (NaN, -1 for a NaN one)."""
    wv = np.empty(verts.shape)
    wc = np.empty(centre.shape)
    dist = np.empty(pairs.shape[0])
    return _one_in(
        q,
        chain,
        frame,
        start,
        count,
        verts,
        radius,
        y_lo,
        y_hi,
        centre,
        reach,
        pairs,
        stop_below,
        wv,
        wc,
        dist,
    )


@kernel(inline=True)
def _one_in(
    q,
    chain,
    frame,
    start,
    count,
    verts,
    radius,
    y_lo,
    y_hi,
    centre,
    reach,
    pairs,
    stop_below,
    wv,
    wc,
    dist,
):
    if not (q[1] == q[1] and q[2] == q[2] and q[3] == q[3]):
        return np.nan, -1
    _place(q, chain, frame, start, count, verts, centre, wv, wc)
    return _closest(wv, wc, start, count, radius, y_lo, y_hi, reach, pairs, stop_below, dist)


@kernel
def _many_chunk(
    q,
    lo,
    hi,
    stop_below,
    chain,
    frame,
    start,
    count,
    verts,
    radius,
    y_lo,
    y_hi,
    centre,
    reach,
    pairs,
    out,
    at,
):
    # One set of scratch arrays per chunk: an allocation per configuration would cost
    # more than the geometry of a far-from-everything configuration.
    wv = np.empty(verts.shape)
    wc = np.empty(centre.shape)
    dist = np.empty(pairs.shape[0])
    for i in range(lo, hi):
        out[i], at[i] = _one_in(
            q[i],
            chain,
            frame,
            start,
            count,
            verts,
            radius,
            y_lo,
            y_hi,
            centre,
            reach,
            pairs,
            stop_below,
            wv,
            wc,
            dist,
        )


@kernel
def _many_serial(
    q, stop_below, chain, frame, start, count, verts, radius, y_lo, y_hi, centre, reach, pairs
):
    out = np.empty(q.shape[0])
    at = np.empty(q.shape[0], dtype=np.int64)
    _many_chunk(
        q,
        0,
        q.shape[0],
        stop_below,
        chain,
        frame,
        start,
        count,
        verts,
        radius,
        y_lo,
        y_hi,
        centre,
        reach,
        pairs,
        out,
        at,
    )
    return out, at
