"""The compiled kernel (numba): small helpers, one per step of the mathematics, composed into
the evaluation of a configuration, its repair and the GA's generation.

Inputs are bundles, not long lists of arrays:

    KChain   the robot's kinematic tree and frames (`_compiled.chain_from_robot`);
    KScene   the scene primitives packed as rows of 16 numbers, and rho;
    KRepair  hand targets, repair steps and tolerance;
    KGA      the GA's population size, old fitness, generation seed and operator settings;
    KOut     the output arrays (an output with 0 rows is not computed);
    Work     the per-thread work arrays (`_work`).

The helpers, in the order of one individual:

    _breed             the GA child (elite, tournament + blend crossover + mutation, immigrant)
    _joint_fk          forward kinematics of every joint (R, o, z) from the sines and cosines
    _frame_points      the world positions of frame rows
    _frame_jacobian    the task-axes position Jacobian of a frame row
    _pinv_factor       Cholesky factor of J J^T + lambda^2 I (the damping of `_linalg.damping`)
    _hand_error        r_d - r(q) and its squared norm
    _dls_step          one damped-least-squares step q <- clip(q + J^+ (r_d - r(q)))
    _avoidance_matrix  M_i = J_i (I - J^+ J)                                       eq (4)
    _shape_index       w_i = sqrt(e_p(M_i M_i^T))                                  eq (6)
    _clearance         d_i, capsule of link i to the nearest primitive
    _potential         phi(d) = 1 - exp(-(d / rho)^2)

The per-row helpers are inlined into their callers (numba `inline="always"`: numba does
not inline one compiled function into another by itself, and the calls cost ~15 % of the
evaluator's speed); `_gram` and `_elem_sym` stay plain calls (measured faster).

Speed rule for helpers with array arguments: numba inlines at the level of its own IR,
where every array argument of an inlined helper is a new reference, counted by an atomic
NRT incref/decref pair that LLVM cannot remove when the helper contains loops. Such a
helper must therefore not be called once per item of an inner loop (per primitive, per
GA child): it loops over the items itself (`_clearance` dispatches over the primitives
with scalar-only distance helpers; the GA children are bred in one loop before their
repair). These pairs cost the split kernel ~10 % of the evaluator (measured with them
disabled: the split kernel then matched the former one-function kernel).

`evaluate_rows` (the evaluator's modes, and the public AMSIP and clearances),
`matrices_rows` (manipulability, avoidance matrices, shape indices, AMSI) and
`hand_velocity` (the control law) compose them. All random numbers come from `_u01` (the
layout of one child's stream is in `STREAM_LAYOUT`; `ga.draws_numpy` is its numpy mirror).
Compiled with cache=True, fastmath=False: the floating-point operations are those of the
numpy reference, up to their order.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

#: Spacing of the GA children's random counters: child p's stream starts at
#: base + p * golden * 2^32 (mod 2^64), so streams never overlap below 2^32 draws each.
SEED_STRIDE = (0x9E3779B97F4A7C15 << 32) % 2**64

#: Columns of one child's random stream (t = tournament size, n = joints): the k-th draw
#: of stream s is `_u01(s, k)`.
STREAM_LAYOUT = (
    "0..2t-1 tournaments (t per parent), 2t crossover, 2t+1+c blend of joint c, "
    "2t+1+n+c mutation of joint c, 2t+1+2n+2c and +1 the Box-Muller pair of joint c, "
    "2t+1+4n+c immigrant joint c"
)

_SPHERE, _CAPSULE, _BOX = 0.0, 1.0, 2.0
_PRISMATIC, _ROT_X, _ROT_Y, _ROT_Z = 5, 1, 2, 3


class KChain(NamedTuple):
    """The kinematic tree for the kernel (see `_compiled.Chain` for the meaning)."""

    ji: np.ndarray  # (nj, 3 + nj) int64: parent, kind, column of q, support row
    jd: np.ndarray  # (nj, 33): A0, A1, A2 (row-major), t_pl, b
    fr: np.ndarray  # (F,) int64 parent joint of each frame row
    ft: np.ndarray  # (F, 3) frame origin in its joint's frame
    axes: np.ndarray  # (m,) int64 task axes
    ranks: np.ndarray  # (k,) int64 generic ranks
    radii: np.ndarray  # (k,) link capsule radii [m]
    lower: np.ndarray  # (n,) joint limits
    upper: np.ndarray  # (n,)
    eps: float  # PINV_EPS [m/rad]
    lmax: float  # PINV_LAMBDA_MAX [m/rad]


class KScene(NamedTuple):
    """Scene primitives for the kernel: rows [kind-specific 15 numbers, kind] and rho."""

    par: np.ndarray  # (S, 16)
    rho: float


class KRepair(NamedTuple):
    targets: np.ndarray  # (rows or populations, m) hand targets [m]
    steps: int
    tol: float  # [m]


class KGA(NamedTuple):
    P_pop: int  # individuals per population
    fit_old: np.ndarray  # (rows,) fitness of the previous generation
    seed: np.uint64  # the generation's base seed
    ga_i: np.ndarray  # int64 [n_elite, tournament, n_immigrants]
    ga_f: np.ndarray  # [crossover_rate, blend_alpha, mutation_rate, mutation_std]
    eps_fit: float  # [m] fitness penalty scale


class KOut(NamedTuple):
    """Outputs; one with 0 rows is skipped."""

    Q: np.ndarray  # (rows, n) the (bred, repaired) configurations
    amsip: np.ndarray  # (rows,)
    amsi: np.ndarray  # (rows,)
    r: np.ndarray  # (rows, m) hand position, task axes [m]
    dist: np.ndarray  # (rows, k) clearances [m]
    w: np.ndarray  # (rows, k) shape indices
    fit: np.ndarray  # (rows,) GA fitness
    err: np.ndarray  # (rows,) hand error [m]
    M: np.ndarray  # (rows, k, m, n) avoidance matrices
    manip: np.ndarray  # (rows,) Yoshikawa manipulability of the hand


class Work(NamedTuple):
    R: np.ndarray  # (nj, 3, 3) joint rotations (world)
    o: np.ndarray  # (nj, 3) joint origins
    z: np.ndarray  # (nj, 3) joint axes
    pf: np.ndarray  # (F, 3) frame positions
    J: np.ndarray  # (m, n) hand Jacobian
    Jl: np.ndarray  # (m, n) link Jacobian
    G: np.ndarray  # (m, m) J J^T
    L: np.ndarray  # (m, m) Cholesky factor of J J^T + lambda^2 I
    Gi: np.ndarray  # (m, m)
    C: np.ndarray  # (m, m)
    Mi: np.ndarray  # (m, n)
    x: np.ndarray  # (m,)
    ts: np.ndarray  # (14,) segment-box work
    q: np.ndarray  # (n,)
    sn: np.ndarray  # (n,) sin q
    cn: np.ndarray  # (n,) cos q


_jit = njit(cache=True, fastmath=False, error_model="numpy", nogil=True)
_inline = njit(cache=True, fastmath=False, error_model="numpy", nogil=True, inline="always")


@_inline
def _work(ch, n):
    nj = ch.ji.shape[0]
    m = ch.axes.shape[0]
    R = np.empty((nj, 3, 3))
    o = np.empty((nj, 3))
    z = np.empty((nj, 3))
    for a in range(3):
        for c in range(3):
            R[0, a, c] = 1.0 if a == c else 0.0
        o[0, a] = 0.0
        z[0, a] = 0.0
    return Work(
        R,
        o,
        z,
        np.empty((ch.fr.shape[0], 3)),
        np.zeros((m, n)),
        np.zeros((m, n)),
        np.empty((m, m)),
        np.zeros((m, m)),
        np.empty((m, m)),
        np.empty((m, m)),
        np.empty((m, n)),
        np.empty(m),
        np.empty(14),
        np.empty(n),
        np.empty(n),
        np.empty(n),
    )


# ----- small linear algebra ----------------------------------------------------------------


@_jit
def _gram(A, G):
    """G = A A^T for an m x n matrix A, into the preallocated m x m G."""
    m, n = A.shape
    for a in range(m):
        for c in range(a + 1):
            acc = 0.0
            for d in range(n):
                acc += A[a, d] * A[c, d]
            G[a, c] = acc
            G[c, a] = acc


@_inline
def _smallest_eig(G, eps):
    """The smallest eigenvalue s^2 of the PSD m x m G (m <= 3), exact where it may be below
    eps^2: for m = 3, s^2 >= e3 / e2 (e_p elementary symmetric), refined when needed by
    Newton on the characteristic polynomial from the left (increasing and concave there,
    so the iterates rise monotonically to the root)."""
    m = G.shape[0]
    if m == 1:
        s2 = G[0, 0]
    elif m == 2:
        tr = G[0, 0] + G[1, 1]
        det = G[0, 0] * G[1, 1] - G[0, 1] * G[0, 1]
        lmx = 0.5 * (tr + np.sqrt((G[0, 0] - G[1, 1]) ** 2 + 4.0 * G[0, 1] ** 2))
        s2 = det / lmx if lmx > 0.0 else 0.0
    else:
        e1 = G[0, 0] + G[1, 1] + G[2, 2]
        e2 = (
            G[0, 0] * G[1, 1]
            - G[0, 1] * G[0, 1]
            + G[0, 0] * G[2, 2]
            - G[0, 2] * G[0, 2]
            + G[1, 1] * G[2, 2]
            - G[1, 2] * G[1, 2]
        )
        e3 = (
            G[0, 0] * (G[1, 1] * G[2, 2] - G[1, 2] * G[1, 2])
            - G[0, 1] * (G[0, 1] * G[2, 2] - G[1, 2] * G[0, 2])
            + G[0, 2] * (G[0, 1] * G[1, 2] - G[1, 1] * G[0, 2])
        )
        x = e3 / e2 if e2 > 0.0 else 0.0
        if x < eps * eps:
            if x < 0.0:
                x = 0.0
            for _ in range(100):
                fx = ((x - e1) * x + e2) * x - e3
                dfx = (3.0 * x - 2.0 * e1) * x + e2
                if dfx <= 0.0:
                    break
                dx = -fx / dfx
                x += dx
                if abs(dx) <= 1e-17 + 1e-15 * abs(x):
                    break
        s2 = x
    return s2 if s2 > 0.0 else 0.0


@_inline
def _pinv_factor(J, eps, lmax, G, L):
    """G = J J^T and the Cholesky factor L of G + lambda^2 I, lambda^2 by the schedule of
    `_linalg.damping` (0 unless s_min < eps)."""
    m = J.shape[0]
    _gram(J, G)
    u = _smallest_eig(G, eps) / (eps * eps)
    lam2 = 2.0 * lmax * lmax * (1.0 - u) ** 2 / (2.0 - u) if u < 1.0 else 0.0
    for a in range(m):
        for c in range(a + 1):
            acc = G[a, c] + (lam2 if a == c else 0.0)
            for d in range(c):
                acc -= L[a, d] * L[c, d]
            if a == c:
                L[a, a] = np.sqrt(acc) if acc > 0.0 else 1e-300
            else:
                L[a, c] = acc / L[c, c]


@_inline
def _chol_solve(L, x):
    """x <- (L L^T)^-1 x in place."""
    m = L.shape[0]
    for a in range(m):
        acc = x[a]
        for d in range(a):
            acc -= L[a, d] * x[d]
        x[a] = acc / L[a, a]
    for a in range(m - 1, -1, -1):
        acc = x[a]
        for d in range(a + 1, m):
            acc -= L[d, a] * x[d]
        x[a] = acc / L[a, a]


@_jit
def _elem_sym(G, p):
    """e_p of the eigenvalues of a symmetric m x m matrix (m <= 3), clipped at 0."""
    m = G.shape[0]
    if p == 1:
        e = 0.0
        for a in range(m):
            e += G[a, a]
    elif p == 2 and m == 2:
        e = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
    elif p == 2:
        e = (
            G[0, 0] * G[1, 1]
            - G[0, 1] * G[1, 0]
            + G[0, 0] * G[2, 2]
            - G[0, 2] * G[2, 0]
            + G[1, 1] * G[2, 2]
            - G[1, 2] * G[2, 1]
        )
    else:
        e = (
            G[0, 0] * (G[1, 1] * G[2, 2] - G[1, 2] * G[2, 1])
            - G[0, 1] * (G[1, 0] * G[2, 2] - G[1, 2] * G[2, 0])
            + G[0, 2] * (G[1, 0] * G[2, 1] - G[1, 1] * G[2, 0])
        )
    return e if e > 0.0 else 0.0


# ----- distances (the closed forms of amsip_pin.avoidance.scene) -----------------------------


@_inline
def _seg_point(a0, a1, a2, b0, b1, b2, p0, p1, p2):
    """Distance segment [a, b] - point p (scene.segment_point_distance)."""
    u0, u1, u2 = b0 - a0, b1 - a1, b2 - a2
    L2 = u0 * u0 + u1 * u1 + u2 * u2
    t = ((p0 - a0) * u0 + (p1 - a1) * u1 + (p2 - a2) * u2) / (L2 if L2 > 0.0 else 1.0)
    t = min(max(t, 0.0), 1.0)
    d0, d1, d2 = a0 + t * u0 - p0, a1 + t * u1 - p1, a2 + t * u2 - p2
    return np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


@_inline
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


@_inline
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


# ----- random streams (the only source of the kernel's random numbers) ------------------------


@_inline
def _u01(seed, k):
    """k-th uniform in [0, 1) of the stream `seed`: splitmix64(seed + (k + 1) golden)."""
    z = seed + np.uint64(k + 1) * np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return np.float64(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@_inline
def _normal(sp, k, std):
    """N(0, std^2) from the Box-Muller pair (k, k + 1) of stream sp."""
    ua = _u01(sp, k)
    ub = _u01(sp, k + 1)
    return std * np.sqrt(-2.0 * np.log(1.0 - ua)) * np.cos(2.0 * np.pi * ub)


# ----- the GA's breeding ------------------------------------------------------------------------


@_inline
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


@_inline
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


@_inline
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


# ----- kinematics -------------------------------------------------------------------------------


@_inline
def _sincos(q, sn, cn):
    for c in range(q.shape[0]):
        sn[c] = np.sin(q[c])
        cn[c] = np.cos(q[c])


@_inline
def _joint_fk(ji, jd, q, sn, cn, R, o, z):
    """Forward kinematics of every joint: world rotation R_j, origin o_j and axis z_j."""
    for j in range(1, ji.shape[0]):
        pj = ji[j, 0]
        kind = ji[j, 1]
        for a in range(3):
            r0 = R[pj, a, 0]
            r1 = R[pj, a, 1]
            r2 = R[pj, a, 2]
            o[j, a] = o[pj, a] + (r0 * jd[j, 27] + r1 * jd[j, 28] + r2 * jd[j, 29])
            z[j, a] = r0 * jd[j, 30] + r1 * jd[j, 31] + r2 * jd[j, 32]
        if kind == _PRISMATIC:
            qj = q[ji[j, 2]]
            for a in range(3):
                o[j, a] += z[j, a] * qj
                for c in range(3):
                    R[j, a, c] = (
                        R[pj, a, 0] * jd[j, c]
                        + R[pj, a, 1] * jd[j, 3 + c]
                        + R[pj, a, 2] * jd[j, 6 + c]
                    )
            continue
        s = sn[ji[j, 2]]
        cs = cn[ji[j, 2]]
        if kind == _ROT_Z:  # identity placement rotation, axis z
            for a in range(3):
                r0 = R[pj, a, 0]
                r1 = R[pj, a, 1]
                R[j, a, 0] = cs * r0 + s * r1
                R[j, a, 1] = cs * r1 - s * r0
                R[j, a, 2] = R[pj, a, 2]
        elif kind == _ROT_Y:
            for a in range(3):
                r0 = R[pj, a, 0]
                r2 = R[pj, a, 2]
                R[j, a, 0] = cs * r0 - s * r2
                R[j, a, 1] = R[pj, a, 1]
                R[j, a, 2] = s * r0 + cs * r2
        elif kind == _ROT_X:
            for a in range(3):
                r1 = R[pj, a, 1]
                r2 = R[pj, a, 2]
                R[j, a, 0] = R[pj, a, 0]
                R[j, a, 1] = cs * r1 + s * r2
                R[j, a, 2] = cs * r2 - s * r1
        else:  # R_pl Rot(a, q) = A0 + sin q A1 + (1 - cos q) A2
            cm = 1.0 - cs
            for c in range(3):
                l0 = jd[j, c] + s * jd[j, 9 + c] + cm * jd[j, 18 + c]
                l1 = jd[j, 3 + c] + s * jd[j, 12 + c] + cm * jd[j, 21 + c]
                l2 = jd[j, 6 + c] + s * jd[j, 15 + c] + cm * jd[j, 24 + c]
                for a in range(3):
                    R[j, a, c] = R[pj, a, 0] * l0 + R[pj, a, 1] * l1 + R[pj, a, 2] * l2


@_inline
def _frame_points(fr, ft, R, o, pf, f0, f1):
    """World positions of frame rows f0..f1-1: o_j + R_j t_f (j the frame's parent joint)."""
    for f in range(f0, f1):
        jf = fr[f]
        for a in range(3):
            pf[f, a] = o[jf, a] + (
                R[jf, a, 0] * ft[f, 0] + R[jf, a, 1] * ft[f, 1] + R[jf, a, 2] * ft[f, 2]
            )


@_inline
def _frame_jacobian(ji, axes, jf, o, z, pf, f, Jt):
    """Task-axes position Jacobian of frame row f (parent joint jf), LOCAL_WORLD_ALIGNED:
    column of joint j = z_j x (p_f - o_j) (revolute) or z_j (prismatic), 0 off-support."""
    m = axes.shape[0]
    for j in range(1, ji.shape[0]):
        cidx = ji[j, 2]
        if ji[jf, 3 + j] == 0:
            for r in range(m):
                Jt[r, cidx] = 0.0
        elif ji[j, 1] == _PRISMATIC:
            for r in range(m):
                Jt[r, cidx] = z[j, axes[r]]
        else:
            dx = pf[f, 0] - o[j, 0]
            dy = pf[f, 1] - o[j, 1]
            dz = pf[f, 2] - o[j, 2]
            for r in range(m):
                ax = axes[r]
                if ax == 0:
                    Jt[r, cidx] = z[j, 1] * dz - z[j, 2] * dy
                elif ax == 1:
                    Jt[r, cidx] = z[j, 2] * dx - z[j, 0] * dz
                else:
                    Jt[r, cidx] = z[j, 0] * dy - z[j, 1] * dx


@_inline
def _sincos_step(s0, c0, dq, v):
    """(sin, cos) of q + dq from (sin q, cos q) = (s0, c0): by the addition theorem (Taylor)
    for a small step, else directly of v = q + dq."""
    if abs(dq) < 0.05:
        d2 = dq * dq
        sd = dq * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (1.0 - d2 / 72.0))))
        cd = 1.0 - d2 / 2.0 * (
            1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0 * (1.0 - d2 / 90.0)))
        )
        return s0 * cd + c0 * sd, c0 * cd - s0 * sd
    return np.sin(v), np.cos(v)


@_inline
def _hand_error(targets, t, axes, pf, x):
    """x = r_d - r(q) in the task axes (r_d = targets[t]); returns |x|^2."""
    e2 = 0.0
    for r in range(axes.shape[0]):
        x[r] = targets[t, r] - pf[0, axes[r]]
        e2 += x[r] * x[r]
    return e2


@_inline
def _dls_step(J, L, x, lower, upper, q, sn, cn):
    """The damped-least-squares step q <- clip(q + J^+ x) (J^+ x = J^T (L L^T)^-1 x),
    updating the sines and cosines."""
    m = J.shape[0]
    _chol_solve(L, x)
    for c in range(q.shape[0]):
        acc = 0.0
        for r in range(m):
            acc += J[r, c] * x[r]
        v = min(max(q[c] + acc, lower[c]), upper[c])
        dq = v - q[c]
        q[c] = v
        sn[c], cn[c] = _sincos_step(sn[c], cn[c], dq, v)


# ----- avoidance manipulability, clearances, AMSIP ----------------------------------------------


@_inline
def _avoidance_matrix(J, Jl, L, C, x, Mi):
    """M_i = J_i - (J_i J^T) (J J^T + lambda^2 I)^-1 J = J_i (I - J^+ J), eq (4), into Mi;
    J the hand Jacobian, Jl = J_i the link's, L from `_pinv_factor`."""
    m, n = J.shape
    for a in range(m):
        for c in range(m):
            acc = 0.0
            for d in range(n):
                acc += Jl[a, d] * J[c, d]
            x[c] = acc
        _chol_solve(L, x)
        for c in range(m):
            C[a, c] = x[c]
    for a in range(m):
        for d in range(n):
            acc = Jl[a, d]
            for c in range(m):
                acc -= C[a, c] * J[c, d]
            Mi[a, d] = acc


@_inline
def _shape_index(Mi, Gi, p):
    """w_i = sqrt(e_p(M_i M_i^T)), eq (6)."""
    _gram(Mi, Gi)
    return np.sqrt(_elem_sym(Gi, p))


@_inline
def _clearance(par, pf, k, i, radius, ts):
    """d_i: link i's capsule (frame rows 1+k+i to 1+2k+i, `radius`) to the nearest primitive
    (inf without primitives)."""
    a0, a1, a2 = pf[1 + k + i, 0], pf[1 + k + i, 1], pf[1 + k + i, 2]
    b0, b1, b2 = pf[1 + 2 * k + i, 0], pf[1 + 2 * k + i, 1], pf[1 + 2 * k + i, 2]
    dmin = np.inf
    for s in range(par.shape[0]):  # the surface distance to primitive s (>= 0)
        kind = par[s, 15]
        if kind == _SPHERE:
            d = max(
                _seg_point(a0, a1, a2, b0, b1, b2, par[s, 0], par[s, 1], par[s, 2]) - par[s, 3], 0.0
            )
        elif kind == _CAPSULE:
            d = _seg_seg(
                a0,
                a1,
                a2,
                b0,
                b1,
                b2,
                par[s, 0],
                par[s, 1],
                par[s, 2],
                par[s, 3],
                par[s, 4],
                par[s, 5],
            )
            d = max(d - par[s, 6], 0.0)
        else:
            d = _seg_box(a0, a1, a2, b0, b1, b2, par, s, ts)
        if d < dmin:
            dmin = d
    return max(dmin - radius, 0.0)


@_inline
def _potential(d, rho):
    """phi(d) = 1 - exp(-(d / rho)^2)."""
    return 1.0 - np.exp(-((d / rho) ** 2))


# ----- compositions -------------------------------------------------------------------------------


@_jit
def evaluate_rows(lo, hi, mode, Q, ch, sc, rep, ga, out):
    """Rows lo..hi-1. mode 0: evaluate Q; 1: repair Q; 2: repair then evaluate;
    3: the GA's generation (breed child p from population p // P_pop of Q, repair toward
    that population's target, evaluate, fitness).

    The FK of the last repair iteration is reused by the evaluation when the hand error is
    already <= tol (then the step would not change q anyway).
    """
    ji, jd, fr, ft, axes, ranks, radii, lower, upper, eps, lmax = ch
    par, rho = sc
    targets, steps, tol = rep
    P_pop, fit_old, seed, ga_i, ga_f, eps_fit = ga
    out_Q, out_amsip, out_amsi, out_r, out_dist, out_w, out_fit, out_err, _, _ = out
    n, m, k, nf = Q.shape[1], axes.shape[0], ranks.shape[0], fr.shape[0]
    R, o, z, pf, J, Jl, G, L, Gi, C, Mi, x, ts, q, sn, cn = _work(ch, n)
    do_eval = mode != 1
    n_steps = 0 if mode == 0 else steps
    if mode == 3:  # the GA's children first: an elite or a bred child, into out_Q
        for p in range(lo, hi):
            _breed(p, Q, lower, upper, P_pop, fit_old, seed, ga_i, ga_f, out_Q)
    src = out_Q if mode == 3 else Q
    for p in range(lo, hi):
        # ---- the individual: a row of Q, or (GA) the child --------------------------------
        for c in range(n):
            q[c] = src[p, c]
        tgt = p // P_pop if mode == 3 else p
        _sincos(q, sn, cn)
        # ---- repair steps, then the evaluation: one FK pass each ------------------------------
        for it in range(n_steps + 1):
            if it == n_steps and not do_eval:
                break
            _joint_fk(ji, jd, q, sn, cn, R, o, z)
            _frame_points(fr, ft, R, o, pf, 0, 1)
            _frame_jacobian(ji, axes, fr[0], o, z, pf, 0, J)
            _pinv_factor(J, eps, lmax, G, L)
            if it < n_steps:
                if _hand_error(targets, tgt, axes, pf, x) > tol * tol:
                    _dls_step(J, L, x, lower, upper, q, sn, cn)
                    continue
                if not do_eval:
                    break
            # ---- evaluation at q: the other frames, shape indices, clearances, AMSIP ----------
            _frame_points(fr, ft, R, o, pf, 1, nf)
            for r in range(m):
                out_r[p, r] = pf[0, axes[r]]
            amsi = 0.0
            for i in range(k):  # shape indices
                wi = 0.0
                if ranks[i] > 0:
                    _frame_jacobian(ji, axes, fr[1 + i], o, z, pf, 1 + i, Jl)
                    _avoidance_matrix(J, Jl, L, C, x, Mi)
                    wi = _shape_index(Mi, Gi, ranks[i])
                out_w[p, i] = wi
                amsi += wi
            amsip = 0.0
            for i in range(k):  # clearances and AMSIP
                d = _clearance(par, pf, k, i, radii[i], ts)
                out_dist[p, i] = d
                amsip += out_w[p, i] * _potential(d, rho)
            out_amsip[p] = amsip
            out_amsi[p] = amsi
            break
        if mode != 0:
            for c in range(n):
                out_Q[p, c] = q[c]
        if mode == 3:  # fitness AMSIP exp(-|e|^2 / eps^2) and the hand error |e|
            e2 = 0.0
            for r in range(m):
                e = targets[tgt, r] - out_r[p, r]
                e2 += e * e
            out_err[p] = np.sqrt(e2)
            out_fit[p] = out_amsip[p] * np.exp(-e2 / (eps_fit * eps_fit))


@njit(cache=True, fastmath=False, error_model="numpy", parallel=True)
def evaluate_rows_parallel(n_chunks, mode, Q, ch, sc, rep, ga, out):
    """`evaluate_rows` over n_chunks chunks of rows on numba's threads."""
    n_rows = out.Q.shape[0] if mode != 0 else Q.shape[0]
    for c in prange(n_chunks):
        evaluate_rows(
            c * n_rows // n_chunks, (c + 1) * n_rows // n_chunks, mode, Q, ch, sc, rep, ga, out
        )


@_jit
def matrices_rows(lo, hi, Q, ch, out):
    """Rows lo..hi-1 of Q, without a scene: the hand's Yoshikawa manipulability
    sqrt(det(J J^T)) (out.manip), the avoidance matrices (out.M), the shape indices (out.w)
    and AMSI (out.amsi); an output with 0 rows is skipped. (Clearances and AMSIP are
    `evaluate_rows`' mode 0, whose shape indices and AMSI are the same numbers.)"""
    ji, jd, fr, ft, axes, ranks, radii, lower, upper, eps, lmax = ch
    out_manip, out_M, out_w, out_amsi = out.manip, out.M, out.w, out.amsi
    n, m, k = Q.shape[1], axes.shape[0], ranks.shape[0]
    R, o, z, pf, J, Jl, G, L, Gi, C, Mi, x, ts, q, sn, cn = _work(ch, n)
    want_M = out_M.shape[0] > 0
    want_w = out_w.shape[0] > 0 or out_amsi.shape[0] > 0
    for p in range(lo, hi):
        for c in range(n):
            q[c] = Q[p, c]
        _sincos(q, sn, cn)
        _joint_fk(ji, jd, q, sn, cn, R, o, z)
        _frame_points(fr, ft, R, o, pf, 0, 1 + k)
        _frame_jacobian(ji, axes, fr[0], o, z, pf, 0, J)
        _pinv_factor(J, eps, lmax, G, L)
        if out_manip.shape[0] > 0:
            out_manip[p] = np.sqrt(_elem_sym(G, m))
        amsi = 0.0
        for i in range(k):
            if not (want_M or (want_w and ranks[i] > 0)):
                if out_w.shape[0] > 0:
                    out_w[p, i] = 0.0
                continue
            _frame_jacobian(ji, axes, fr[1 + i], o, z, pf, 1 + i, Jl)
            _avoidance_matrix(J, Jl, L, C, x, Mi)
            if want_M:
                out_M[p, i] = Mi
            if want_w:
                wi = _shape_index(Mi, Gi, ranks[i]) if ranks[i] > 0 else 0.0
                if out_w.shape[0] > 0:
                    out_w[p, i] = wi
                amsi += wi
        if out_amsi.shape[0] > 0:
            out_amsi[p] = amsi


@njit(cache=True, fastmath=False, error_model="numpy", parallel=True)
def matrices_rows_parallel(n_chunks, Q, ch, out):
    """`matrices_rows` over n_chunks chunks of rows on numba's threads."""
    n_rows = Q.shape[0]
    for c in prange(n_chunks):
        matrices_rows(c * n_rows // n_chunks, (c + 1) * n_rows // n_chunks, Q, ch, out)


# ----- the control law's hand kinematics (one configuration) ---------------------------------


@_jit
def hand_kinematics(q, ch, r_out, J_out):
    """Hand position r (m,) and Jacobian J (m, n) of one configuration, task axes."""
    ji, jd, fr, ft, axes, ranks, radii, lower, upper, eps, lmax = ch
    R, o, z, pf, J, Jl, G, L, Gi, C, Mi, x, ts, qw, sn, cn = _work(ch, q.shape[0])
    _sincos(q, sn, cn)
    _joint_fk(ji, jd, q, sn, cn, R, o, z)
    _frame_points(fr, ft, R, o, pf, 0, 1)
    _frame_jacobian(ji, axes, fr[0], o, z, pf, 0, J_out)
    for r in range(axes.shape[0]):
        r_out[r] = pf[0, axes[r]]


@_jit
def hand_velocity(q, ch, law, out):
    """The joint velocity of the redundancy laws (`control.joint_velocity`) at q:

        q'_d = J^+ (r'_d + K_p (r_d - r)) + S l - J^+ (J S l),

    J^+ = J^T (J J^T + lambda^2 I)^-1 (the damped pseudo-inverse), `law` = (r_d (m,),
    r'_d (m,), l (n,), mask (n,), K_p)."""
    ji, jd, fr, ft, axes, ranks, radii, lower, upper, eps, lmax = ch
    rd, rdot, l, mask, K_p = law
    n, m = q.shape[0], axes.shape[0]
    R, o, z, pf, J, Jl, G, L, Gi, C, Mi, x, ts, qw, sn, cn = _work(ch, n)
    _sincos(q, sn, cn)
    _joint_fk(ji, jd, q, sn, cn, R, o, z)
    _frame_points(fr, ft, R, o, pf, 0, 1)
    _frame_jacobian(ji, axes, fr[0], o, z, pf, 0, J)
    _pinv_factor(J, eps, lmax, G, L)
    for r in range(m):  # the task term: J^+ (r'_d + K_p (r_d - r))
        x[r] = rdot[r] + K_p * (rd[r] - pf[0, axes[r]])
    _chol_solve(L, x)
    y = Gi[0]  # the null-space term: J^+ (J S l)
    for r in range(m):
        acc = 0.0
        for c in range(n):
            acc += J[r, c] * (mask[c] * l[c])
        y[r] = acc
    _chol_solve(L, y)
    for c in range(n):
        task = 0.0
        back = 0.0
        for r in range(m):
            task += J[r, c] * x[r]
            back += J[r, c] * y[r]
        out[c] = (task + mask[c] * l[c]) - back
