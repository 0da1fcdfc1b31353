"""The GA's breeding (`breeding._breed`) on a block of lanes (layout and rule of bit-identical
lanes: `lanes_kinematics`): the tournaments, the blend crossover and the mutation draws of
every child at once (the counter-based random streams of `stream` are integer arithmetic,
so they vectorise), the Gaussian mutations (libm's log and cos) one lane at a time, and the
few elite and immigrant children by the scalar helper.
"""

from __future__ import annotations

import numpy as np

from .breeding import _breed
from .constants import SEED_STRIDE
from .jit import lanes
from .stream import _normal, _u01


@lanes
def breed_lanes(
    b0, B, Q, lower, upper, P_pop, fit_old, seed, ga_i, ga_f, q, sp, ia, ib, fb, flag, out_Q
):
    """Children b0..b0+B-1 of the flattened populations of Q into the lanes of q (n, W), as
    `breeding._breed` (elite and immigrant children through it, also into out_Q). sp (W,)
    uint64, ia, ib (W,) int64, fb (W,) and flag (W,) bool are work."""
    n = Q.shape[1]
    tsize = ga_i[1]
    for lane in range(B):
        sp[lane] = seed + np.uint64(b0 + lane) * np.uint64(SEED_STRIDE)  # the child's stream
    # (tsize - tsize: a run-time 0, so that one specialisation serves both calls)
    _tournament_lanes(b0, B, P_pop, fit_old, sp, tsize - tsize, tsize, ia, fb)
    _tournament_lanes(b0, B, P_pop, fit_old, sp, tsize, tsize, ib, fb)
    rate, alpha, mut_rate, std = ga_f[0], ga_f[1], ga_f[2], ga_f[3]
    off = 2 * tsize + 1
    for lane in range(B):
        flag[lane] = _u01(sp[lane], 2 * tsize) < rate  # crossover
    for c in range(n):
        lo, hi = lower[c], upper[c]
        for lane in range(B):
            qa = Q[ia[lane], c]
            u = _u01(sp[lane], off + c)
            blend = qa + (-alpha + (1.0 + 2.0 * alpha) * u) * (Q[ib[lane], c] - qa)
            q[c, lane] = blend if flag[lane] else qa
            fb[lane] = _u01(sp[lane], off + n + c)  # the mutation draw
        for lane in range(B):  # Gaussian mutation (libm), the lanes that mutate
            if fb[lane] < mut_rate:
                q[c, lane] += _normal(sp[lane], off + 2 * n + 2 * c, std)
        for lane in range(B):
            q[c, lane] = min(max(q[c, lane], lo), hi)
    for lane in range(B):  # elite and immigrant children: the scalar helper
        p = b0 + lane
        i = p - (p // P_pop) * P_pop
        if i < ga_i[0] or i >= P_pop - ga_i[2]:
            _breed(p, Q, lower, upper, P_pop, fit_old, seed, ga_i, ga_f, out_Q)
            for c in range(n):
                q[c, lane] = out_Q[p, c]


@lanes
def _tournament_lanes(b0, B, P_pop, fit_old, sp, first, tsize, win, fb):
    """`breeding._tournament` per lane: the winner (its row of Q, in win) of `tsize` draws
    from column `first` of the lane's stream, within the lane's population; fb is work."""
    for t in range(tsize):
        for lane in range(B):
            base = ((b0 + lane) // P_pop) * P_pop
            cand = int(_u01(sp[lane], first + t) * P_pop)
            cand = base + (cand if cand < P_pop else P_pop - 1)
            f = fit_old[cand]
            better = t == 0 or f > fb[lane]
            win[lane] = cand if better else win[lane]
            fb[lane] = f if better else fb[lane]
