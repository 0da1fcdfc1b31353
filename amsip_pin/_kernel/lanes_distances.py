"""The clearances of `avoidance._clearance` on a block of lanes (layout and rule of
bit-identical lanes: `lanes_kinematics`): the closed-form distances of `distances` called on
each lane's scalars inside the lane loop: they are branch-free after LLVM's if-conversion
(selects; the box's sort a min/max network), so they vectorise.
"""

from __future__ import annotations

import numpy as np

from .constants import _CAPSULE, _SPHERE
from .distances import _seg_box, _seg_point, _seg_seg, box_row
from .jit import lanes


@lanes
def clearance_lanes(par, pf, k, i, radius, dmin, B):
    """dmin[lane] = d_i: link i's capsule (frame rows 1+k+i to 1+2k+i, `radius`) to the
    nearest primitive (inf without primitives)."""
    fa, fb = 1 + k + i, 1 + 2 * k + i
    for lane in range(B):
        dmin[lane] = np.inf
    for s in range(par.shape[0]):
        kind = par[s, 15]
        if kind == _SPHERE:
            c0, c1, c2, rs = par[s, 0], par[s, 1], par[s, 2], par[s, 3]
            for lane in range(B):
                d = _seg_point(
                    pf[fa, 0, lane],
                    pf[fa, 1, lane],
                    pf[fa, 2, lane],
                    pf[fb, 0, lane],
                    pf[fb, 1, lane],
                    pf[fb, 2, lane],
                    c0,
                    c1,
                    c2,
                )
                d = max(d - rs, 0.0)
                dmin[lane] = d if d < dmin[lane] else dmin[lane]
        elif kind == _CAPSULE:
            c0, c1, c2, e0, e1, e2 = (
                par[s, 0],
                par[s, 1],
                par[s, 2],
                par[s, 3],
                par[s, 4],
                par[s, 5],
            )
            rc = par[s, 6]
            for lane in range(B):
                d = _seg_seg(
                    pf[fa, 0, lane],
                    pf[fa, 1, lane],
                    pf[fa, 2, lane],
                    pf[fb, 0, lane],
                    pf[fb, 1, lane],
                    pf[fb, 2, lane],
                    c0,
                    c1,
                    c2,
                    e0,
                    e1,
                    e2,
                )
                d = max(d - rc, 0.0)
                dmin[lane] = d if d < dmin[lane] else dmin[lane]
        else:
            bx = box_row(par, s)
            for lane in range(B):
                d = _seg_box(
                    pf[fa, 0, lane],
                    pf[fa, 1, lane],
                    pf[fa, 2, lane],
                    pf[fb, 0, lane],
                    pf[fb, 1, lane],
                    pf[fb, 2, lane],
                    bx,
                )
                dmin[lane] = d if d < dmin[lane] else dmin[lane]
    for lane in range(B):
        dmin[lane] = max(dmin[lane] - radius, 0.0)
