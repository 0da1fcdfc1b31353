"""`compose.evaluate_rows` on blocks of lanes: the individuals of a block of `LANES` rows
are the SIMD lanes (structure of arrays: the lane is the last, contiguous axis of every
work array, and every helper of `lanes_kinematics`, `lanes_linalg` and `lanes_distances`
loops over it innermost), so LLVM's loop vectorizer computes 4 individuals per AVX2 `ymm`
instruction (LLVM's default vector width on this machine's AVX-512 cores is 256 bits).

Results are bit-identical to the scalar kernel's, row by row: each lane performs the
scalar row's operations in the same order (no fastmath, no reassociation, no FMA
contraction: numba does not allow LLVM to contract without fastmath). A block's repair runs
until all its lanes have converged (or `steps`): a converged lane keeps its q (its steps are
masked), and its evaluation recomputes the FK of that same q, equal to the FK the scalar
kernel reuses. `tests/test_lanes.py` checks the equality bit for bit on every mode, task
and primitive kind, with blocks of every size (the scalar tail of the last block
included).

How the vectorisation was checked: `lanes_vectorised()` counts the packed double-precision
arithmetic instructions (`v...pd` on `ymm`/`zmm` registers) in the machine code of the hot
helpers (numba's `inspect_asm`); a test asserts each helper has them.
"""

from __future__ import annotations

import re

import numpy as np
from numba import prange

from .avoidance import _potential
from .constants import KernelMode
from .jit import jit, parallel_jit
from .kinematics import _task_error
from .lanes_breeding import breed_lanes
from .lanes_distances import clearance_lanes
from .lanes_kinematics import (
    dls_step_lanes,
    fk_lanes,
    frame_jacobian_lanes,
    frame_points_lanes,
    hand_task_lanes,
    sincos_lanes,
    task_error_lanes,
)
from .lanes_linalg import avoidance_matrix_lanes, pinv_factor_lanes, shape_index_lanes

#: Individuals per block (the lane count of the work arrays).
LANES = 64


@jit
def _lane_work(ch, n, W):
    """The work arrays of a block of W lanes (lane last), R[0] the identity."""
    nj, m, ml, F = ch.ji.shape[0], ch.axes.shape[0], ch.laxes.shape[0], ch.fr.shape[0]
    size = ml + (9 if m > ml else 0)
    R = np.zeros((nj, 3, 3, W))
    for a in range(3):
        for lane in range(W):
            R[0, a, a, lane] = 1.0
    return (
        R,
        np.zeros((nj, 3, W)),  # o
        np.zeros((nj, 3, W)),  # z
        np.empty((F, 3, W)),  # pf
        np.zeros((m, n, W)),  # J
        np.zeros((ml, n, W)),  # Jl
        np.empty((m, m, W)),  # G
        np.zeros((m, m, W)),  # L
        np.empty((ml, ml, W)),  # Gi
        np.empty((ml, m, W)),  # C
        np.empty((ml, n, W)),  # Mi
        np.empty((m, W)),  # x
        np.empty((n, W)),  # q
        np.empty((n, W)),  # sn
        np.empty((n, W)),  # cn
        np.empty((size, W)),  # xh
    )


@jit
def evaluate_lanes(lo, hi, mode, Q, ch, sc, rep, ga, out):
    """`compose.evaluate_rows` (same arguments, same outputs bit for bit), rows lo..hi-1 in
    blocks of `LANES` lanes."""
    W = min(LANES, hi - lo) if hi > lo else 1
    work = _lane_work(ch, Q.shape[1], W)
    m = ch.axes.shape[0]
    vec = (
        np.empty(W),  # e2 / lambda^2
        np.empty(W),  # acc / w
        np.empty(W),  # dmin
        np.empty((3, W)),  # es
        np.empty(m),  # xs
        np.empty(work[15].shape[0]),  # xhs
        np.empty((m, m)),  # Gs
        np.empty((m, m)),  # Ws
        np.zeros(W, np.int64),  # rows: the lane's row in the block
        np.zeros(W, np.bool_),  # big
        np.zeros(W, np.int64),  # tgt
        np.zeros(W, np.uint64),  # sp: the children's random streams
        np.zeros(W, np.int64),  # ia: their parents
        np.zeros(W, np.int64),  # ib
    )
    for b0 in range(lo, hi, W):
        _block(b0, min(W, hi - b0), mode, Q, ch, sc, rep, ga, out, work, vec)


@jit
def _block(b0, B, mode, Q, ch, sc, rep, ga, out, work, vec):
    """Rows b0..b0+B-1 as lanes: load, repair, evaluate, store (`evaluate_lanes`)."""
    R, o, z, pf, J, Jl, G, L, Gi, C, Mi, x, q, sn, cn, xh = work
    e2, acc, dmin, es, xs, xhs, Gs, Ws, rows, big, tgt, sp, ia, ib = vec
    ji, jd, fr, ft, axes, laxes, hR, ranks, radii, lower, upper, eps, lmax = ch
    targets, steps, tol = rep
    n, nl = Q.shape[1], laxes.shape[0]
    if mode == KernelMode.GA_GENERATION:  # the children, bred from the populations of Q
        P_pop, fit_old, seed, ga_i, ga_f, eps_fit = ga
        breed_lanes(
            b0, B, Q, lower, upper, P_pop, fit_old, seed, ga_i, ga_f, q, sp, ia, ib, acc, big, out.Q
        )
    else:
        for c in range(n):
            for lane in range(B):
                q[c, lane] = Q[b0 + lane, c]
    for lane in range(B):
        rows[lane] = lane
        tgt[lane] = (b0 + lane) // ga.P_pop if mode == KernelMode.GA_GENERATION else b0 + lane
    sincos_lanes(q, sn, cn, B)
    n_steps = 0 if mode == KernelMode.EVALUATE else steps
    n_act = B  # the active lanes: the first n_act (`_compact`)
    fk_all = False  # the FK of work is that of all B lanes at their final q
    for _ in range(n_steps):
        fk_lanes(ji, jd, q, sn, cn, R, o, z, n_act)
        frame_points_lanes(fr, ft, R, o, pf, 0, 1, n_act)
        frame_jacobian_lanes(ji, axes, fr[0], o, z, pf, 0, J, n_act)
        pinv_factor_lanes(J, eps, lmax, G, L, e2, es, Gs, Ws, n_act)
        hand_task_lanes(axes, nl, fr[0], hR, R, pf, xh, n_act)
        task_error_lanes(targets, tgt, axes, nl, xh, x, e2, xs, xhs, n_act)
        was = n_act
        n_act = _compact(e2, tol * tol, n_act, work, rows, tgt)
        if n_act == 0:  # every lane converged, and the FK above is theirs if all took part
            fk_all = was == B
            break
        dls_step_lanes(J, L, x, lower, upper, q, sn, cn, acc, big, n_act)
    if mode != KernelMode.REPAIR:
        if not fk_all:
            fk_lanes(ji, jd, q, sn, cn, R, o, z, B)
            frame_points_lanes(fr, ft, R, o, pf, 0, 1, B)
        _evaluate_block(b0, B, ch, sc, out, work, vec)
    if mode != KernelMode.EVALUATE:
        for c in range(n):
            for lane in range(B):
                out.Q[b0 + rows[lane], c] = q[c, lane]
    if mode == KernelMode.GA_GENERATION:
        _fitness_block(b0, B, ch, targets, ga.eps_fit, out, work, vec)


@jit
def _compact(e2, tol2, n_act, work, rows, tgt):
    """Partition the first n_act lanes: those whose error e2 > tol2 (still repairing) first,
    with their state (q, sines, cosines, J, the factor L, the error x, row and target), the
    converged ones after them; returns the number still repairing. (A lane's arithmetic
    does not depend on its position: the results stay those of the one-row kernel.)"""
    R, o, z, pf, J, Jl, G, L, Gi, C, Mi, x, q, sn, cn, xh = work
    j = 0
    for lane in range(n_act):
        if e2[lane] > tol2:
            if j != lane:
                _swap_lanes(j, lane, q, sn, cn, J, L, x, rows, tgt)
            j += 1
    return j


@jit
def _swap_lanes(i, j, q, sn, cn, J, L, x, rows, tgt):
    """Exchange lanes i and j of the repair's state."""
    for c in range(q.shape[0]):
        q[c, i], q[c, j] = q[c, j], q[c, i]
        sn[c, i], sn[c, j] = sn[c, j], sn[c, i]
        cn[c, i], cn[c, j] = cn[c, j], cn[c, i]
        for r in range(J.shape[0]):
            J[r, c, i], J[r, c, j] = J[r, c, j], J[r, c, i]
    for a in range(L.shape[0]):
        x[a, i], x[a, j] = x[a, j], x[a, i]
        for c in range(L.shape[1]):
            L[a, c, i], L[a, c, j] = L[a, c, j], L[a, c, i]
    rows[i], rows[j] = rows[j], rows[i]
    tgt[i], tgt[j] = tgt[j], tgt[i]


@jit
def _evaluate_block(b0, B, ch, sc, out, work, vec):
    """The evaluation at the block's q (FK and the hand's frame already computed): the other
    frames, the hand's task vector, shape indices, clearances and AMSIP, into the lanes'
    rows b0 + rows[lane]."""
    R, o, z, pf, J, Jl, G, L, Gi, C, Mi, x, q, sn, cn, xh = work
    e2, w, dmin, es, xs, xhs, Gs, Ws, rows, big, tgt, sp, ia, ib = vec
    ji, jd, fr, ft, axes, laxes, hR, ranks, radii, lower, upper, eps, lmax = ch
    par, rho = sc
    k, nf = ranks.shape[0], fr.shape[0]
    frame_jacobian_lanes(ji, axes, fr[0], o, z, pf, 0, J, B)
    pinv_factor_lanes(J, eps, lmax, G, L, e2, es, Gs, Ws, B)
    frame_points_lanes(fr, ft, R, o, pf, 1, nf, B)
    hand_task_lanes(axes, laxes.shape[0], fr[0], hR, R, pf, xh, B)
    for r in range(xh.shape[0]):
        for lane in range(B):
            out.r[b0 + rows[lane], r] = xh[r, lane]
    for lane in range(B):
        out.amsi[b0 + rows[lane]] = 0.0
        out.amsip[b0 + rows[lane]] = 0.0
    for i in range(k):  # shape indices, eq (6); AMSI
        if ranks[i] > 0:
            frame_jacobian_lanes(ji, laxes, fr[1 + i], o, z, pf, 1 + i, Jl, B)
            avoidance_matrix_lanes(J, Jl, L, C, x, Mi, B)
            shape_index_lanes(Mi, Gi, ranks[i], w, B)
        else:
            for lane in range(B):
                w[lane] = 0.0
        for lane in range(B):
            out.w[b0 + rows[lane], i] = w[lane]
            out.amsi[b0 + rows[lane]] += w[lane]
    for i in range(k):  # clearances and AMSIP = sum_i w_i phi(d_i)
        clearance_lanes(par, pf, k, i, radii[i], dmin, B)
        for lane in range(B):
            p = b0 + rows[lane]
            out.dist[p, i] = dmin[lane]
            out.amsip[p] += out.w[p, i] * _potential(dmin[lane], rho)


@jit
def _fitness_block(b0, B, ch, targets, eps_fit, out, work, vec):
    """GA fitness AMSIP exp(-|e|^2 / eps^2) and the errors |e| of the block's lanes (as
    `compose.evaluate_rows`; 1 mrad counts as 1 mm)."""
    xh = work[15]
    e2_, acc, dmin, es, xs, xhs, Gs, Ws, rows, big, tgt, sp, ia, ib = vec
    axes, nl = ch.axes, ch.laxes.shape[0]
    m = axes.shape[0]
    for lane in range(B):
        p = b0 + rows[lane]
        e2 = 0.0
        e2_R = 0.0
        if m > nl:
            for r in range(xh.shape[0]):
                xhs[r] = xh[r, lane]
            _task_error(targets, tgt[lane], axes, nl, xhs, xs)
            for r in range(nl):
                e2 += xs[r] * xs[r]
            for r in range(nl, m):
                e2_R += xs[r] * xs[r]
        else:
            for r in range(m):
                e = targets[tgt[lane], r] - out.r[p, r]
                e2 += e * e
        out.err[p] = np.sqrt(e2)
        out.err_R[p] = np.sqrt(e2_R)
        out.fit[p] = out.amsip[p] * np.exp(-(e2 + e2_R) / (eps_fit * eps_fit))


@parallel_jit
def evaluate_lanes_parallel(n_chunks, mode, Q, ch, sc, rep, ga, out):
    """`evaluate_lanes` over n_chunks chunks of whole blocks on numba's threads."""
    n_rows = out.Q.shape[0] if mode != KernelMode.EVALUATE else Q.shape[0]
    n_blocks = (n_rows + LANES - 1) // LANES
    for c in prange(n_chunks):
        lo = min(c * n_blocks // n_chunks * LANES, n_rows)
        hi = min((c + 1) * n_blocks // n_chunks * LANES, n_rows)
        evaluate_lanes(lo, hi, mode, Q, ch, sc, rep, ga, out)


#: The hot helpers whose machine code must hold packed double arithmetic.
HOT_HELPERS = (
    breed_lanes,
    fk_lanes,
    frame_points_lanes,
    frame_jacobian_lanes,
    pinv_factor_lanes,
    avoidance_matrix_lanes,
    shape_index_lanes,
    clearance_lanes,
    dls_step_lanes,
)

_PACKED = re.compile(r"\bv(?:mul|add|sub|div|sqrt|max|min)pd\s+[^\n]*\b([yz])mm")


def lanes_vectorised() -> dict[str, dict[str, int]]:
    """For each compiled hot helper, the count of packed double-precision arithmetic
    instructions on ymm and zmm registers in its machine code (numba's `inspect_asm`)."""
    counts: dict[str, dict[str, int]] = {}
    for fn in HOT_HELPERS:
        asm = "\n".join(fn.inspect_asm().values())
        found = _PACKED.findall(asm)
        counts[fn.py_func.__name__] = {"ymm": found.count("y"), "zmm": found.count("z")}
    return counts
