"""Distances of a segment to a point, a segment and a solid box: the closed forms of
`amsip_pin.avoidance.scene`, on scalars (no array arguments but the box's rows).
"""

from __future__ import annotations

import numpy as np

from .jit import inline


@inline
def _seg_point(a0, a1, a2, b0, b1, b2, p0, p1, p2):
    """Distance segment [a, b] - point p (scene.segment_point_distance)."""
    u0, u1, u2 = b0 - a0, b1 - a1, b2 - a2
    L2 = u0 * u0 + u1 * u1 + u2 * u2
    t = ((p0 - a0) * u0 + (p1 - a1) * u1 + (p2 - a2) * u2) / (L2 if L2 > 0.0 else 1.0)
    t = min(max(t, 0.0), 1.0)
    d0, d1, d2 = a0 + t * u0 - p0, a1 + t * u1 - p1, a2 + t * u2 - p2
    return np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


@inline
def _seg_seg(a0, a1, a2, b0, b1, b2, c0, c1, c2, e0, e1, e2):
    """Distance segment-segment: Ericson 5.1.9, the case analysis of
    scene.segment_segment_distance."""
    d10, d11, d12 = b0 - a0, b1 - a1, b2 - a2
    d20, d21, d22 = e0 - c0, e1 - c1, e2 - c2
    r0, r1, r2 = a0 - c0, a1 - c1, a2 - c2
    A = d10 * d10 + d11 * d11 + d12 * d12
    E = d20 * d20 + d21 * d21 + d22 * d22
    F = d20 * r0 + d21 * r1 + d22 * r2
    C = d10 * r0 + d11 * r1 + d12 * r2
    B = d10 * d20 + d11 * d21 + d12 * d22
    tiny = 1e-300
    denom = A * E - B * B
    if denom > 1e-14 * max(A * E, tiny):
        s = min(max((B * F - C * E) / (denom if denom > 0.0 else 1.0), 0.0), 1.0)
    else:
        s = 0.0
    if A <= tiny:
        s = 0.0
    t = 0.0 if E <= tiny else (B * s + F) / E
    t_c = min(max(t, 0.0), 1.0)
    if (t != t_c or E <= tiny) and A > tiny:  # E = 0: a point; s from the projection
        s = min(max((t_c * B - C) / A, 0.0), 1.0)
    t = t_c
    x0 = a0 + s * d10 - (c0 + t * d20)
    x1 = a1 + s * d11 - (c1 + t * d21)
    x2 = a2 + s * d12 - (c2 + t * d22)
    return np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)


@inline
def _seg_box(a0, a1, a2, b0, b1, b2, par, s, ts):
    """Distance segment-solid box (row s of `par`): the piecewise-quadratic algorithm of
    scene.segment_box_distance. `ts` is a work array of 14."""
    for i in range(3):  # ts[8 + i] = pa = R^T (a - c), ts[11 + i] = u = R^T (b - a)
        ra = (
            (a0 - par[s, 0]) * par[s, 6 + i]
            + (a1 - par[s, 1]) * par[s, 9 + i]
            + (a2 - par[s, 2]) * par[s, 12 + i]
        )
        rb = (
            (b0 - par[s, 0]) * par[s, 6 + i]
            + (b1 - par[s, 1]) * par[s, 9 + i]
            + (b2 - par[s, 2]) * par[s, 12 + i]
        )
        ts[8 + i] = ra
        ts[11 + i] = rb - ra
    ts[0] = 0.0
    ts[7] = 1.0
    for i in range(3):
        h = par[s, 3 + i]
        lo_t = (-h - ts[8 + i]) / ts[11 + i]
        hi_t = (h - ts[8 + i]) / ts[11 + i]
        ts[1 + i] = min(max(lo_t, 0.0), 1.0) if np.isfinite(lo_t) else 0.0
        ts[4 + i] = min(max(hi_t, 0.0), 1.0) if np.isfinite(hi_t) else 0.0
    for i in range(1, 8):  # insertion sort of the 8 breakpoints
        v = ts[i]
        j = i - 1
        while j >= 0 and ts[j] > v:
            ts[j + 1] = ts[j]
            j -= 1
        ts[j + 1] = v
    best = np.inf
    for piece in range(7):
        lo = ts[piece]
        hi = ts[piece + 1]
        if hi <= lo:  # empty piece: its point is covered by a neighbouring piece
            continue
        mid = 0.5 * (lo + hi)
        num = 0.0
        den = 0.0
        for i in range(3):
            h = par[s, 3 + i]
            pa = ts[8 + i]
            u = ts[11 + i]
            pm = pa + mid * u
            if pm < -h:
                num += (-h - pa) * u
                den += u * u
            elif pm > h:
                num += (h - pa) * u
                den += u * u
        tstar = num / den if den > 0.0 else mid
        tstar = min(max(tstar, lo), hi)
        sq = 0.0
        for i in range(3):
            ex = abs(ts[8 + i] + tstar * ts[11 + i]) - par[s, 3 + i]
            if ex > 0.0:
                sq += ex * ex
        if sq < best:
            best = sq
    return np.sqrt(best)
