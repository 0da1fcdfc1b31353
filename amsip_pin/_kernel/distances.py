"""Distances of a segment to a point, a segment and a solid box: the closed forms of
`amsip_pin.avoidance.scene`, on scalars (no array arguments: a box is a tuple, `box_row`).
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
def _box_axis(a0, a1, a2, b0, b1, b2, bx, i):
    """Box axis i of the box bx (`box_row`): pa = R^T (a - c), u = R^T (b - a) on it and
    the parameters t in [0, 1] where the segment crosses its faces -h and +h (0 where u =
    0)."""
    ra = (a0 - bx[0]) * bx[6 + i] + (a1 - bx[1]) * bx[9 + i] + (a2 - bx[2]) * bx[12 + i]
    rb = (b0 - bx[0]) * bx[6 + i] + (b1 - bx[1]) * bx[9 + i] + (b2 - bx[2]) * bx[12 + i]
    u = rb - ra
    h = bx[3 + i]
    lo_t = (-h - ra) / u
    hi_t = (h - ra) / u
    lo_c = min(max(lo_t, 0.0), 1.0) if np.isfinite(lo_t) else 0.0
    hi_c = min(max(hi_t, 0.0), 1.0) if np.isfinite(hi_t) else 0.0
    return ra, u, lo_c, hi_c


@inline
def box_row(par, s):
    """Row s of `par` (a box: centre, half sizes, R row-major) as a tuple of 15 numbers (a
    value: the distance helpers take no array, whose reference counting would keep LLVM
    from vectorising their callers' lane loops)."""
    return (
        par[s, 0],
        par[s, 1],
        par[s, 2],
        par[s, 3],
        par[s, 4],
        par[s, 5],
        par[s, 6],
        par[s, 7],
        par[s, 8],
        par[s, 9],
        par[s, 10],
        par[s, 11],
        par[s, 12],
        par[s, 13],
        par[s, 14],
    )


@inline
def _box_piece(lo, hi, p0, p1, p2, u0, u1, u2, h0, h1, h2):
    """The squared distance of the segment's piece t in [lo, hi] to the box (inf when the
    piece is empty: its point is covered by a neighbouring piece): the minimiser of the
    piece's quadratic, from the faces its midpoint lies outside of."""
    mid = 0.5 * (lo + hi)
    pm0, pm1, pm2 = p0 + mid * u0, p1 + mid * u1, p2 + mid * u2
    # (adding 0.0 leaves num, den and sq unchanged: they start at +0.0)
    num = 0.0
    num += (-h0 - p0) * u0 if pm0 < -h0 else ((h0 - p0) * u0 if pm0 > h0 else 0.0)
    num += (-h1 - p1) * u1 if pm1 < -h1 else ((h1 - p1) * u1 if pm1 > h1 else 0.0)
    num += (-h2 - p2) * u2 if pm2 < -h2 else ((h2 - p2) * u2 if pm2 > h2 else 0.0)
    den = 0.0
    den += u0 * u0 if (pm0 < -h0 or pm0 > h0) else 0.0
    den += u1 * u1 if (pm1 < -h1 or pm1 > h1) else 0.0
    den += u2 * u2 if (pm2 < -h2 or pm2 > h2) else 0.0
    tstar = num / den if den > 0.0 else mid
    tstar = min(max(tstar, lo), hi)
    e0 = abs(p0 + tstar * u0) - h0
    e1 = abs(p1 + tstar * u1) - h1
    e2 = abs(p2 + tstar * u2) - h2
    sq = 0.0
    sq += e0 * e0 if e0 > 0.0 else 0.0
    sq += e1 * e1 if e1 > 0.0 else 0.0
    sq += e2 * e2 if e2 > 0.0 else 0.0
    return sq if hi > lo else np.inf


@inline
def _sort2(x, y):
    return (x, y) if not x > y else (y, x)


@inline
def _seg_box(a0, a1, a2, b0, b1, b2, bx):
    """Distance segment-solid box (bx: `box_row`): the piecewise-quadratic algorithm of
    scene.segment_box_distance, on scalars only (so that it vectorises over lanes): the
    face crossings of the three axes sorted by a 12-comparator network (the breakpoints 0
    and 1 stay at the ends), then the best of the 7 pieces between consecutive
    breakpoints."""
    p0, u0, l0, g0 = _box_axis(a0, a1, a2, b0, b1, b2, bx, 0)
    p1, u1, l1, g1 = _box_axis(a0, a1, a2, b0, b1, b2, bx, 1)
    p2, u2, l2, g2 = _box_axis(a0, a1, a2, b0, b1, b2, bx, 2)
    h0, h1, h2 = bx[3], bx[4], bx[5]
    t0, t1, t2, t3, t4, t5 = l0, l1, l2, g0, g1, g2
    t0, t5 = _sort2(t0, t5)
    t1, t3 = _sort2(t1, t3)
    t2, t4 = _sort2(t2, t4)
    t1, t2 = _sort2(t1, t2)
    t3, t4 = _sort2(t3, t4)
    t0, t3 = _sort2(t0, t3)
    t2, t5 = _sort2(t2, t5)
    t0, t1 = _sort2(t0, t1)
    t2, t3 = _sort2(t2, t3)
    t4, t5 = _sort2(t4, t5)
    t1, t2 = _sort2(t1, t2)
    t3, t4 = _sort2(t3, t4)
    best = _box_piece(0.0, t0, p0, p1, p2, u0, u1, u2, h0, h1, h2)  # (the pieces unrolled)
    best = _min_piece(best, t0, t1, p0, p1, p2, u0, u1, u2, h0, h1, h2)
    best = _min_piece(best, t1, t2, p0, p1, p2, u0, u1, u2, h0, h1, h2)
    best = _min_piece(best, t2, t3, p0, p1, p2, u0, u1, u2, h0, h1, h2)
    best = _min_piece(best, t3, t4, p0, p1, p2, u0, u1, u2, h0, h1, h2)
    best = _min_piece(best, t4, t5, p0, p1, p2, u0, u1, u2, h0, h1, h2)
    best = _min_piece(best, t5, 1.0, p0, p1, p2, u0, u1, u2, h0, h1, h2)
    return np.sqrt(best)


@inline
def _min_piece(best, lo, hi, p0, p1, p2, u0, u1, u2, h0, h1, h2):
    """The smaller of best and the piece [lo, hi]'s squared distance (best if not smaller)."""
    sq = _box_piece(lo, hi, p0, p1, p2, u0, u1, u2, h0, h1, h2)
    return sq if sq < best else best
