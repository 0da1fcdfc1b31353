"""The small linear algebra of `linalg` and the avoidance matrices of `avoidance` on a block
of lanes (the lane the last, contiguous axis of every array; the layout and the rule of
bit-identical lanes are those of `lanes_kinematics`).

Accumulations run over the lane axis innermost, into an array that starts at 0.0 and adds
the terms in the scalar helper's order, so that each lane's sum is the scalar sum. The
rare, lane-divergent parts (the Newton refinement of a small eigenvalue, the Jacobi
eigenvalues of a 6-row task) run one lane at a time on the scalar helpers.
"""

from __future__ import annotations

import numpy as np

from .jit import lanes
from .linalg import _newton_smallest, _smallest_eig_large


@lanes
def gram_lanes(A, G, B):
    """G = A A^T per lane (`linalg._gram`), A (m, n, W), G (m, m, W)."""
    m, n = A.shape[0], A.shape[1]
    if m == 3:
        _gram3_lanes(A, G, B)
        return
    for a in range(m):
        for c in range(a + 1):
            for lane in range(B):
                G[a, c, lane] = 0.0
            for d in range(n):
                for lane in range(B):
                    G[a, c, lane] += A[a, d, lane] * A[c, d, lane]
            for lane in range(B):
                G[c, a, lane] = G[a, c, lane]


@lanes
def _gram3_lanes(A, G, B):
    """`gram_lanes` of a 3-row A: the six sums in one pass over the columns (each sum adds
    its terms in the same order; fewer loads and stores per term)."""
    for lane in range(B):
        G[0, 0, lane] = 0.0
        G[1, 0, lane] = 0.0
        G[1, 1, lane] = 0.0
        G[2, 0, lane] = 0.0
        G[2, 1, lane] = 0.0
        G[2, 2, lane] = 0.0
    for d in range(A.shape[1]):
        for lane in range(B):
            a0, a1, a2 = A[0, d, lane], A[1, d, lane], A[2, d, lane]
            G[0, 0, lane] += a0 * a0
            G[1, 0, lane] += a1 * a0
            G[1, 1, lane] += a1 * a1
            G[2, 0, lane] += a2 * a0
            G[2, 1, lane] += a2 * a1
            G[2, 2, lane] += a2 * a2
    for lane in range(B):
        G[0, 1, lane] = G[1, 0, lane]
        G[0, 2, lane] = G[2, 0, lane]
        G[1, 2, lane] = G[2, 1, lane]


@lanes
def chol_solve_lanes(L, x, B):
    """x <- (L L^T)^-1 x per lane (`linalg._chol_solve`), L (m, m, W), x (m, W)."""
    m = L.shape[0]
    for a in range(m):
        for d in range(a):
            for lane in range(B):
                x[a, lane] -= L[a, d, lane] * x[d, lane]
        for lane in range(B):
            x[a, lane] = x[a, lane] / L[a, a, lane]
    for a in range(m - 1, -1, -1):
        for d in range(a + 1, m):
            for lane in range(B):
                x[a, lane] -= L[d, a, lane] * x[d, lane]
        for lane in range(B):
            x[a, lane] = x[a, lane] / L[a, a, lane]


@lanes
def smallest_eig_lanes(G, eps, s2, es, Gs, Ws, Wl, B):
    """s2[lane] = `linalg._smallest_eig` (m <= 3) or `linalg._smallest_eig_large` (m > 3)
    of G[:, :, lane]; es (3, W), Gs and Ws (m, m), Wl (m, m, W) are work."""
    m = G.shape[0]
    if m > 3:  # eps^2 where G - eps^2 I is positive definite, else Jacobi (one lane)
        _positive_definite_lanes(G, eps * eps, Wl, es, B)
        for lane in range(B):
            if es[0, lane] != 0.0:
                s2[lane] = eps * eps
                continue
            for a in range(m):
                for c in range(m):
                    Gs[a, c] = G[a, c, lane]
            s2[lane] = _smallest_eig_large(Gs, eps, Ws)
        return
    if m == 1:
        for lane in range(B):
            s2[lane] = G[0, 0, lane] if G[0, 0, lane] > 0.0 else 0.0
        return
    if m == 2:
        for lane in range(B):
            g00, g01, g11 = G[0, 0, lane], G[0, 1, lane], G[1, 1, lane]
            tr = g00 + g11
            det = g00 * g11 - g01 * g01
            lmx = 0.5 * (tr + np.sqrt((g00 - g11) ** 2 + 4.0 * g01**2))
            v = det / lmx if lmx > 0.0 else 0.0
            s2[lane] = v if v > 0.0 else 0.0
        return
    e_eps = eps * eps
    for lane in range(B):
        g00, g01, g02 = G[0, 0, lane], G[0, 1, lane], G[0, 2, lane]
        g11, g12, g22 = G[1, 1, lane], G[1, 2, lane], G[2, 2, lane]
        e1 = g00 + g11 + g22
        e2 = g00 * g11 - g01 * g01 + g00 * g22 - g02 * g02 + g11 * g22 - g12 * g12
        e3 = (
            g00 * (g11 * g22 - g12 * g12)
            - g01 * (g01 * g22 - g12 * g02)
            + g02 * (g01 * g12 - g11 * g02)
        )
        es[0, lane], es[1, lane], es[2, lane] = e1, e2, e3
        s2[lane] = e3 / e2 if e2 > 0.0 else 0.0
    for lane in range(B):  # the rare lanes below eps^2: Newton, one lane at a time
        if s2[lane] < e_eps:
            s2[lane] = _newton_smallest(es[0, lane], es[1, lane], es[2, lane], s2[lane])
    for lane in range(B):
        s2[lane] = s2[lane] if s2[lane] > 0.0 else 0.0


@lanes
def _positive_definite_lanes(G, shift, Wl, es, B):
    """es[0, lane] = 1.0 where G - shift I is positive definite (every pivot of its
    Cholesky factor > 0: `linalg._cholesky_shifted` True), else 0.0; Wl (m, m, W) the
    factor. (A lane past a non-positive pivot computes on, with NaNs: its flag is 0 either
    way.)"""
    m = G.shape[0]
    for lane in range(B):
        es[0, lane] = 1.0
    for a in range(m):
        for c in range(a + 1):
            for lane in range(B):
                Wl[a, c, lane] = G[a, c, lane] - (shift if a == c else 0.0)
            for d in range(c):
                for lane in range(B):
                    Wl[a, c, lane] -= Wl[a, d, lane] * Wl[c, d, lane]
            if a == c:
                for lane in range(B):
                    v = Wl[a, a, lane]
                    es[0, lane] = es[0, lane] if v > 0.0 else 0.0
                    Wl[a, a, lane] = np.sqrt(v)
            else:
                for lane in range(B):
                    Wl[a, c, lane] = Wl[a, c, lane] / Wl[c, c, lane]


@lanes
def pinv_factor_lanes(J, eps, lmax, G, L, s2, es, Gs, Ws, B):
    """`linalg._pinv_factor` per lane: G = J J^T and the Cholesky factor L of
    G + lambda^2 I, lambda^2 by `_linalg.damping`'s schedule (s2 (W,) holds lambda^2)."""
    m = J.shape[0]
    gram_lanes(J, G, B)
    smallest_eig_lanes(G, eps, s2, es, Gs, Ws, L, B)  # L: its work, before the factor
    e_eps = eps * eps
    for lane in range(B):
        u = s2[lane] / e_eps
        s2[lane] = 2.0 * lmax * lmax * (1.0 - u) ** 2 / (2.0 - u) if u < 1.0 else 0.0
    for a in range(m):
        for c in range(a + 1):
            for lane in range(B):
                L[a, c, lane] = G[a, c, lane] + (s2[lane] if a == c else 0.0)
            for d in range(c):
                for lane in range(B):
                    L[a, c, lane] -= L[a, d, lane] * L[c, d, lane]
            if a == c:
                for lane in range(B):
                    v = L[a, a, lane]
                    L[a, a, lane] = np.sqrt(v) if v > 0.0 else 1e-300
            else:
                for lane in range(B):
                    L[a, c, lane] = L[a, c, lane] / L[c, c, lane]


@lanes
def avoidance_matrix_lanes(J, Jl, L, C, x, Mi, B):
    """`avoidance._avoidance_matrix` per lane: M_i = J_i - (J_i J^T)(J J^T + lambda^2 I)^-1 J
    = J_i (I - J^+ J), eq (4)."""
    m, n = J.shape[0], J.shape[1]
    ml = Jl.shape[0]
    if m == 3:
        _avoidance_matrix3_lanes(J, Jl, L, C, x, Mi, B)
        return
    for a in range(ml):
        for c in range(m):
            for lane in range(B):
                x[c, lane] = 0.0
            for d in range(n):
                for lane in range(B):
                    x[c, lane] += Jl[a, d, lane] * J[c, d, lane]
        chol_solve_lanes(L, x, B)
        for c in range(m):
            for lane in range(B):
                C[a, c, lane] = x[c, lane]
    for a in range(ml):
        for d in range(n):
            for lane in range(B):
                Mi[a, d, lane] = Jl[a, d, lane]
            for c in range(m):
                for lane in range(B):
                    Mi[a, d, lane] -= C[a, c, lane] * J[c, d, lane]


@lanes
def _avoidance_matrix3_lanes(J, Jl, L, C, x, Mi, B):
    """`avoidance_matrix_lanes` of a 3-row hand task: the three sums of J_i J^T in one pass
    over the columns, and M_i's three corrections in one expression (the same terms in the
    same order as the general loops)."""
    n, ml = J.shape[1], Jl.shape[0]
    for a in range(ml):
        for lane in range(B):
            x[0, lane] = 0.0
            x[1, lane] = 0.0
            x[2, lane] = 0.0
        for d in range(n):
            for lane in range(B):
                jl = Jl[a, d, lane]
                x[0, lane] += jl * J[0, d, lane]
                x[1, lane] += jl * J[1, d, lane]
                x[2, lane] += jl * J[2, d, lane]
        chol_solve_lanes(L, x, B)
        for lane in range(B):
            C[a, 0, lane] = x[0, lane]
            C[a, 1, lane] = x[1, lane]
            C[a, 2, lane] = x[2, lane]
    for a in range(ml):
        for d in range(n):
            for lane in range(B):
                Mi[a, d, lane] = (
                    Jl[a, d, lane]
                    - C[a, 0, lane] * J[0, d, lane]
                    - C[a, 1, lane] * J[1, d, lane]
                    - C[a, 2, lane] * J[2, d, lane]
                )


@lanes
def shape_index_lanes(Mi, Gi, p, w, B):
    """w[lane] = sqrt(e_p(M_i M_i^T)), eq (6) (`avoidance._shape_index`; e_p as
    `linalg._elem_sym`, m_l <= 3)."""
    gram_lanes(Mi, Gi, B)
    m = Gi.shape[0]
    for lane in range(B):
        if p == 1:
            e = 0.0
            for a in range(m):
                e += Gi[a, a, lane]
        elif p == 2 and m == 2:
            e = Gi[0, 0, lane] * Gi[1, 1, lane] - Gi[0, 1, lane] * Gi[1, 0, lane]
        elif p == 2:
            e = (
                Gi[0, 0, lane] * Gi[1, 1, lane]
                - Gi[0, 1, lane] * Gi[1, 0, lane]
                + Gi[0, 0, lane] * Gi[2, 2, lane]
                - Gi[0, 2, lane] * Gi[2, 0, lane]
                + Gi[1, 1, lane] * Gi[2, 2, lane]
                - Gi[1, 2, lane] * Gi[2, 1, lane]
            )
        else:
            e = (
                Gi[0, 0, lane] * (Gi[1, 1, lane] * Gi[2, 2, lane] - Gi[1, 2, lane] * Gi[2, 1, lane])
                - Gi[0, 1, lane]
                * (Gi[1, 0, lane] * Gi[2, 2, lane] - Gi[1, 2, lane] * Gi[2, 0, lane])
                + Gi[0, 2, lane]
                * (Gi[1, 0, lane] * Gi[2, 1, lane] - Gi[1, 1, lane] * Gi[2, 0, lane])
            )
        w[lane] = np.sqrt(e if e > 0.0 else 0.0)
