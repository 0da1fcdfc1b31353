"""The clearances of `avoidance._clearance` on a block of lanes (layout and rule of
bit-identical lanes: `lanes_kinematics`): the closed-form distances of `distances` called on
each lane's scalars inside the lane loop: they are branch-free after LLVM's if-conversion
(selects), so they vectorise. The segment-box distance is `distances._seg_box`'s algorithm
rewritten for lanes: the face crossings sorted by a 12-comparator min/max network instead
of an insertion sort (the same sorted values: the breakpoints 0 and 1 stay at the ends),
each piece's quadratic branch-free, the 7 pieces a loop over the sorted breakpoints (kept
in arrays: the unrolled pieces cost LLVM seconds of compilation, see
docs/design/measurements.md). Its helpers take no arrays (a box is a tuple, `box_row`): an
array argument of an inlined helper is reference-counted by calls that keep LLVM from
vectorising the lane loop.
"""

from __future__ import annotations

import numpy as np

from .constants import _CAPSULE, _SPHERE
from .distances import _seg_point, _seg_seg
from .jit import inline, lanes


@lanes
def clearance_lanes(par, pf, k, i, radius, dmin, bw, B):
    """dmin[lane] = d_i: link i's capsule (frame rows 1+k+i to 1+2k+i, `radius`) to the
    nearest primitive (inf without primitives); bw (15, W) is the boxes' work."""
    fa, fb = 1 + k + i, 1 + 2 * k + i
    for lane in range(B):
        dmin[lane] = np.inf
    for s in range(par.shape[0]):
        kind = par[s, 15]
        if kind == _SPHERE:
            c0, c1, c2, rs = par[s, 0], par[s, 1], par[s, 2], par[s, 3]
            for lane in range(B):
                a0, a1, a2 = pf[fa, 0, lane], pf[fa, 1, lane], pf[fa, 2, lane]
                b0, b1, b2 = pf[fb, 0, lane], pf[fb, 1, lane], pf[fb, 2, lane]
                d = max(_seg_point(a0, a1, a2, b0, b1, b2, c0, c1, c2) - rs, 0.0)
                dmin[lane] = d if d < dmin[lane] else dmin[lane]
        elif kind == _CAPSULE:
            c0, c1, c2, rc = par[s, 0], par[s, 1], par[s, 2], par[s, 6]
            e0, e1, e2 = par[s, 3], par[s, 4], par[s, 5]
            for lane in range(B):
                a0, a1, a2 = pf[fa, 0, lane], pf[fa, 1, lane], pf[fa, 2, lane]
                b0, b1, b2 = pf[fb, 0, lane], pf[fb, 1, lane], pf[fb, 2, lane]
                d = max(_seg_seg(a0, a1, a2, b0, b1, b2, c0, c1, c2, e0, e1, e2) - rc, 0.0)
                dmin[lane] = d if d < dmin[lane] else dmin[lane]
        else:
            box_lanes(pf, fa, fb, box_row(par, s), dmin, bw, B)
    for lane in range(B):
        dmin[lane] = max(dmin[lane] - radius, 0.0)


@lanes
def box_lanes(pf, fa, fb, bx, dmin, bw, B):
    """dmin[lane] <- min(dmin[lane], distance of the lane's segment pf[fa] - pf[fb] to the
    box bx): `distances._seg_box` per lane. bw (15, W): rows 0-7 the sorted breakpoints,
    8-10 pa, 11-13 u, 14 the best squared distance."""
    h0, h1, h2 = bx[3], bx[4], bx[5]
    for lane in range(B):
        a0, a1, a2 = pf[fa, 0, lane], pf[fa, 1, lane], pf[fa, 2, lane]
        b0, b1, b2 = pf[fb, 0, lane], pf[fb, 1, lane], pf[fb, 2, lane]
        p0, u0, t0, t3 = _box_axis(a0, a1, a2, b0, b1, b2, bx, 0)
        p1, u1, t1, t4 = _box_axis(a0, a1, a2, b0, b1, b2, bx, 1)
        p2, u2, t2, t5 = _box_axis(a0, a1, a2, b0, b1, b2, bx, 2)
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
        bw[0, lane], bw[1, lane], bw[2, lane], bw[3, lane] = 0.0, t0, t1, t2
        bw[4, lane], bw[5, lane], bw[6, lane], bw[7, lane] = t3, t4, t5, 1.0
        bw[8, lane], bw[9, lane], bw[10, lane] = p0, p1, p2
        bw[11, lane], bw[12, lane], bw[13, lane] = u0, u1, u2
    for lane in range(B):
        bw[14, lane] = np.inf
    for piece in range(7):  # a loop, not unrolled: one copy of the piece's code
        for lane in range(B):
            sq = _box_piece(
                bw[piece, lane],
                bw[piece + 1, lane],
                bw[8, lane],
                bw[9, lane],
                bw[10, lane],
                bw[11, lane],
                bw[12, lane],
                bw[13, lane],
                h0,
                h1,
                h2,
            )
            bw[14, lane] = sq if sq < bw[14, lane] else bw[14, lane]
    for lane in range(B):
        d = np.sqrt(bw[14, lane])
        dmin[lane] = d if d < dmin[lane] else dmin[lane]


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
