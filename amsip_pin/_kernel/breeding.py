"""The GA's breeding: elitism, tournament selection, blend crossover, Gaussian mutation and
random immigrants, one child per row (`amsip_pin.planning.ga`).
"""

from __future__ import annotations

import numpy as np

from .constants import SEED_STRIDE
from .jit import inline
from .stream import _normal, _u01


@inline
def _elite(fit_old, base, P_pop, i):
    """Index of the i-th best individual of the population at `base` (ties: lowest index)."""
    f_prev = np.inf
    j_prev = -1
    for _ in range(i + 1):
        bj = -1
        for j in range(P_pop):
            fj = fit_old[base + j]
            if (fj < f_prev or (fj == f_prev and j > j_prev)) and (
                bj < 0 or fj > fit_old[base + bj]
            ):
                bj = j
        f_prev = fit_old[base + bj]
        j_prev = bj
    return j_prev


@inline
def _tournament(fit_old, base, P_pop, sp, first, tsize):
    """The winner of a tournament of `tsize` draws from column `first` of stream sp."""
    best = -1
    for t in range(tsize):
        cand = int(_u01(sp, first + t) * P_pop)
        if cand >= P_pop:
            cand = P_pop - 1
        if best < 0 or fit_old[base + cand] > fit_old[base + best]:
            best = cand
    return best


@inline
def _breed(p, Q, lower, upper, P_pop, fit_old, seed, ga_i, ga_f, out_Q):
    """Child p of the flattened populations into row p of out_Q (random columns:
    `STREAM_LAYOUT`): the first n_elite of each population are its best individuals, the
    last n_immigrants uniform within the limits, the others tournament winners crossed
    (BLX-alpha) and mutated."""
    n = Q.shape[1]
    pop = p // P_pop
    i = p - pop * P_pop
    base = pop * P_pop
    sp = seed + np.uint64(p) * np.uint64(SEED_STRIDE)  # this child's stream
    tsize = ga_i[1]
    if i < ga_i[0]:
        j = _elite(fit_old, base, P_pop, i)
        for c in range(n):
            out_Q[p, c] = Q[base + j, c]
    elif i >= P_pop - ga_i[2]:  # random immigrant
        off = 2 * tsize + 1 + 4 * n
        for c in range(n):
            out_Q[p, c] = lower[c] + _u01(sp, off + c) * (upper[c] - lower[c])
    else:
        ia = base + _tournament(fit_old, base, P_pop, sp, 0, tsize)
        ib = base + _tournament(fit_old, base, P_pop, sp, tsize, tsize)
        cross = _u01(sp, 2 * tsize) < ga_f[0]
        alpha = ga_f[1]
        off = 2 * tsize + 1
        for c in range(n):
            qa = Q[ia, c]
            v = qa
            if cross:  # blend crossover BLX-alpha
                v = qa + (-alpha + (1.0 + 2.0 * alpha) * _u01(sp, off + c)) * (Q[ib, c] - qa)
            if _u01(sp, off + n + c) < ga_f[2]:  # Gaussian mutation
                v += _normal(sp, off + 2 * n + 2 * c, ga_f[3])
            out_Q[p, c] = min(max(v, lower[c]), upper[c])
