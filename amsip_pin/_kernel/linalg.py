"""Small linear algebra for m <= 3: J J^T, its smallest eigenvalue, the Cholesky factor of
the damped J J^T + lambda^2 I and its solve, elementary symmetric polynomials.
"""

from __future__ import annotations

import numpy as np

from .jit import inline, jit


@jit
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


@inline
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


@inline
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


@inline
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


@jit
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
