"""`compose.evaluate_rows` on blocks of lanes: the individuals of a block of `LANES` rows
are the SIMD lanes (structure of arrays: the lane is the last, contiguous axis of every
work array, and every helper of `lanes_kinematics`, `lanes_linalg` and `lanes_distances`
loops over it innermost), so LLVM's loop vectorizer computes 4 individuals per AVX2 `ymm`
instruction (LLVM's default vector width on this machine's AVX-512 cores is 256 bits).

Results are bit-identical to the scalar kernel's, row by row: each lane performs the
scalar row's operations in the same order (no fastmath, no reassociation, no FMA
contraction: numba does not allow LLVM to contract without fastmath). A block's repair
moves its still-repairing lanes to the front after every step (`_compact`) and steps only
those; a converged lane keeps its q, and its evaluation recomputes the FK of that same q,
equal to the FK the scalar kernel reuses. The GA's children are bred into the block's
lanes (`lanes_breeding`), then repaired and evaluated there. `tests/test_lanes.py` checks
the equality bit for bit on every mode, task, joint and primitive kind, with blocks of
every size (the scalar tail of the last block included).

How the vectorisation was checked: `lanes_vectorised()` counts the packed double-precision
arithmetic instructions (`v...pd` on `ymm`/`zmm` registers) in the machine code of the hot
helpers (numba's `inspect_asm`, which needs a fresh compilation: the code of cached
functions cannot be inspected); `tests/test_lanes.py::test_hot_helpers_are_vectorised`
runs it in a child with an empty numba cache and asserts each helper has them. On this
machine (AVX2 + AVX-512) LLVM emits ymm arithmetic only (its preferred width here is 256
bits), e.g. 441 packed instructions in `fk_lanes` and 429 in `clearance_lanes`.
"""

from __future__ import annotations

import re

import numpy as np
from numba import prange

from .avoidance import _potential
from .constants import KernelMode
from .jit import inline, jit, parallel_jit
from .lanes_breeding import breed_lanes
from .lanes_distances import box_lanes, clearance_lanes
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
    blocks of `LANES` lanes: per block, load the rows (GA: breed the children), repair them
    (the still-repairing lanes first, `_compact`), evaluate and store. The one composer of
    the lane helpers (numba re-optimises the code a function links in: one level of
    composition keeps the first compilation short)."""
    ji, jd, fr, ft, axes, laxes, hR, ranks, radii, lower, upper, eps, lmax = ch
    P_pop, fit_old, seed, ga_i, ga_f, eps_fit = ga
    targets, steps, tol = rep
    par, rho = sc
    W = min(LANES, hi - lo) if hi > lo else 1
    work = _lane_work(ch, Q.shape[1], W)
    R, o, z, pf, J, Jl, G, L, Gi, C, Mi, x, q, sn, cn, xh = work
    e2, acc, dmin, es, xs, xhs, Gs, Ws, rows, bw, big, tgt, sp, ia, ib = _lane_vectors(ch, W)
    k, nf, nl = ranks.shape[0], fr.shape[0], laxes.shape[0]
    # the hand's frame row 0 and the row after it, as run-time integers: a literal argument
    # would compile a second specialisation of the helpers it is passed to
    f0 = nf - nf
    f1 = f0 + 1
    ga_mode = mode == KernelMode.GA_GENERATION
    n_steps = 0 if mode == KernelMode.EVALUATE else steps
    for b0 in range(lo, hi, W):
        B = min(W, hi - b0)
        if ga_mode:  # the children, bred from the populations of Q
            breed_lanes(
                b0,
                B,
                Q,
                lower,
                upper,
                P_pop,
                fit_old,
                seed,
                ga_i,
                ga_f,
                q,
                sp,
                ia,
                ib,
                acc,
                big,
                out.Q,
            )
        _start_lanes(b0, B, Q, ga_mode, P_pop, q, rows, tgt)
        sincos_lanes(q, sn, cn, B)
        n_act = B  # the lanes still repairing: the first n_act
        fk_all = False  # the FK in work is that of all B lanes at their final q
        for _ in range(n_steps):
            fk_lanes(ji, jd, q, sn, cn, R, o, z, n_act)
            frame_points_lanes(fr, ft, R, o, pf, f0, f1, n_act)
            frame_jacobian_lanes(ji, axes, fr[0], o, z, pf, f0, J, n_act)
            pinv_factor_lanes(J, eps, lmax, G, L, e2, es, Gs, Ws, n_act)
            hand_task_lanes(axes, nl, fr[0], hR, R, pf, xh, n_act)
            task_error_lanes(targets, tgt, axes, nl, xh, x, e2, xs, xhs, n_act)
            was = n_act
            n_act = _compact(e2, tol * tol, n_act, work, rows, tgt)
            if n_act == 0:  # every lane converged; the FK above is theirs if all took part
                fk_all = was == B
                break
            dls_step_lanes(J, L, x, lower, upper, q, sn, cn, acc, n_act)
        if mode != KernelMode.REPAIR:  # the evaluation: eqs (4) and (6), clearances, AMSIP
            if not fk_all:
                fk_lanes(ji, jd, q, sn, cn, R, o, z, B)
                frame_points_lanes(fr, ft, R, o, pf, f0, f1, B)
            frame_jacobian_lanes(ji, axes, fr[0], o, z, pf, f0, J, B)
            pinv_factor_lanes(J, eps, lmax, G, L, e2, es, Gs, Ws, B)
            frame_points_lanes(fr, ft, R, o, pf, f1, nf, B)
            hand_task_lanes(axes, nl, fr[0], hR, R, pf, xh, B)
            _store_task(b0, B, rows, xh, out)
            for i in range(k):
                if ranks[i] > 0:
                    frame_jacobian_lanes(ji, laxes, fr[1 + i], o, z, pf, 1 + i, Jl, B)
                    avoidance_matrix_lanes(J, Jl, L, C, x, Mi, B)
                    shape_index_lanes(Mi, Gi, ranks[i], acc, B)
                _store_shape_index(b0, B, rows, i, ranks[i] > 0, acc, out)
            for i in range(k):
                clearance_lanes(par, pf, k, i, radii[i], dmin, bw, B)
                _store_clearance(b0, B, rows, i, dmin, rho, out)
        if mode != KernelMode.EVALUATE:
            _store_q(b0, B, rows, q, out.Q)
        if ga_mode:
            task_error_lanes(targets, tgt, axes, nl, xh, x, e2, xs, xhs, B)
            _fitness_lanes(b0, B, nl, x, eps_fit, rows, out)


@jit
def _lane_vectors(ch, W):
    """The per-lane vectors and small work of a block of W lanes (`evaluate_lanes`)."""
    m, ml = ch.axes.shape[0], ch.laxes.shape[0]
    size = ml + (9 if m > ml else 0)
    return (
        np.empty(W),  # e2 / lambda^2
        np.empty(W),  # acc / w
        np.empty(W),  # dmin
        np.empty((3, W)),  # es
        np.empty(m),  # xs
        np.empty(size),  # xhs
        np.empty((m, m)),  # Gs
        np.empty((m, m)),  # Ws
        np.zeros(W, np.int64),  # rows: the lane's row in the block
        np.empty((15, W)),  # bw: the boxes' work
        np.zeros(W, np.bool_),  # big
        np.zeros(W, np.int64),  # tgt
        np.zeros(W, np.uint64),  # sp: the children's random streams
        np.zeros(W, np.int64),  # ia: their parents
        np.zeros(W, np.int64),  # ib
    )


@jit
def _start_lanes(b0, B, Q, ga_mode, P_pop, q, rows, tgt):
    """The block's lanes: q from the rows of Q (unless bred), each lane's row and target."""
    if not ga_mode:
        for c in range(Q.shape[1]):
            for lane in range(B):
                q[c, lane] = Q[b0 + lane, c]
    for lane in range(B):
        rows[lane] = lane
        tgt[lane] = (b0 + lane) // P_pop if ga_mode else b0 + lane


@jit
def _compact(e2, tol2, n_act, work, rows, tgt):
    """Partition the first n_act lanes: those whose error e2 > tol2 (still repairing) first,
    with their state (q, sines, cosines, J, the factor L, the error x, row and target), the
    converged ones after them; returns the number still repairing. (A lane's arithmetic
    does not depend on its position: the results stay those of the one-row kernel.)"""
    R, o, z, pf, J, Jl, G, L, Gi, C, Mi, x, q, sn, cn, xh = work
    j = n_act - n_act  # a run-time 0 (see `evaluate_lanes`)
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
        _swap(q, c, i, j)
        _swap(sn, c, i, j)
        _swap(cn, c, i, j)
        for r in range(J.shape[0]):
            t = J[r, c, i]
            J[r, c, i] = J[r, c, j]
            J[r, c, j] = t
    for a in range(L.shape[0]):
        _swap(x, a, i, j)
        for c in range(L.shape[1]):
            t = L[a, c, i]
            L[a, c, i] = L[a, c, j]
            L[a, c, j] = t
    t_row, t_tgt = rows[i], tgt[i]
    rows[i], tgt[i] = rows[j], tgt[j]
    rows[j], tgt[j] = t_row, t_tgt


@inline
def _swap(A, r, i, j):
    """A[r, i] <-> A[r, j]."""
    t = A[r, i]
    A[r, i] = A[r, j]
    A[r, j] = t


@jit
def _store_task(b0, B, rows, xh, out):
    """The hand's task vectors of the lanes into out.r and AMSI, AMSIP reset."""
    for r in range(xh.shape[0]):
        for lane in range(B):
            out.r[b0 + rows[lane], r] = xh[r, lane]
    for lane in range(B):
        out.amsi[b0 + rows[lane]] = 0.0
        out.amsip[b0 + rows[lane]] = 0.0


@jit
def _store_shape_index(b0, B, rows, i, ranked, w, out):
    """Shape index i of the lanes (0 for a link point of generic rank 0), added to AMSI."""
    for lane in range(B):
        p = b0 + rows[lane]
        wi = w[lane] if ranked else 0.0
        out.w[p, i] = wi
        out.amsi[p] += wi


@jit
def _store_clearance(b0, B, rows, i, dmin, rho, out):
    """Clearance i of the lanes, and its term w_i phi(d_i) of AMSIP."""
    for lane in range(B):
        p = b0 + rows[lane]
        out.dist[p, i] = dmin[lane]
        out.amsip[p] += out.w[p, i] * _potential(dmin[lane], rho)


@jit
def _store_q(b0, B, rows, q, out_Q):
    """The lanes' (bred, repaired) configurations into their rows of out_Q."""
    for c in range(q.shape[0]):
        for lane in range(B):
            out_Q[b0 + rows[lane], c] = q[c, lane]


@jit
def _fitness_lanes(b0, B, nl, x, eps_fit, rows, out):
    """GA fitness AMSIP exp(-|e|^2 / eps^2) and the errors |e| of the block's lanes from
    their task errors x (m, W) (`task_error_lanes` at the evaluated hand: as
    `compose.evaluate_rows`; 1 mrad counts as 1 mm)."""
    for lane in range(B):
        p = b0 + rows[lane]
        e2 = 0.0
        e2_R = 0.0
        for r in range(nl):
            e2 += x[r, lane] * x[r, lane]
        for r in range(nl, x.shape[0]):
            e2_R += x[r, lane] * x[r, lane]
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
    sincos_lanes,
    fk_lanes,
    frame_points_lanes,
    frame_jacobian_lanes,
    pinv_factor_lanes,
    avoidance_matrix_lanes,
    shape_index_lanes,
    clearance_lanes,
    box_lanes,
    dls_step_lanes,
)

_PACKED = re.compile(r"\bv(?:mul|add|sub|div|sqrt|max|min|round)pd\s+[^\n]*\b([yz])mm")


def lanes_vectorised() -> dict[str, dict[str, int]]:
    """For each compiled hot helper, the count of packed double-precision arithmetic
    instructions on ymm and zmm registers in its machine code (numba's `inspect_asm`)."""
    counts: dict[str, dict[str, int]] = {}
    for fn in HOT_HELPERS:
        asm = "\n".join(fn.inspect_asm().values())
        found = _PACKED.findall(asm)
        counts[fn.py_func.__name__] = {"ymm": found.count("y"), "zmm": found.count("z")}
    return counts
