"""Small linear algebra: J J^T, its smallest eigenvalue, the Cholesky factor of the damped
J J^T + lambda^2 I and its solve, elementary symmetric polynomials (m <= 3) and the
determinant of a PSD matrix. Closed forms for m <= 3 (the position task); for m > 3 (a task
with angular axes, m <= 6) a Cholesky test of G - eps^2 I and, only where it fails (s_min <
eps), the cyclic Jacobi eigenvalue method.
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


@jit
def _cholesky_shifted(G, shift, W):
    """The Cholesky factor of G - shift I into W's lower triangle; False when a pivot is
    <= 0 (G - shift I is not positive definite: its smallest eigenvalue is <= shift)."""
    m = G.shape[0]
    for a in range(m):
        for c in range(a + 1):
            acc = G[a, c] - (shift if a == c else 0.0)
            for d in range(c):
                acc -= W[a, d] * W[c, d]
            if a == c:
                if not acc > 0.0:
                    return False
                W[a, a] = np.sqrt(acc)
            else:
                W[a, c] = acc / W[c, c]
    return True


@jit
def _jacobi_eigenvalues(G, W):
    """The eigenvalues of the symmetric m x m G on W's diagonal (W <- the diagonalised G):
    cyclic Jacobi rotations until the off-diagonal part is below 1e-36 of the diagonal's
    (squared norms; at most 50 sweeps)."""
    m = G.shape[0]
    for a in range(m):
        for c in range(m):
            W[a, c] = G[a, c]
    for _ in range(50):
        off = 0.0
        diag = 0.0
        for a in range(m):
            diag += W[a, a] * W[a, a]
            for c in range(a + 1, m):
                off += W[a, c] * W[a, c]
        if off <= 1e-36 * diag or off == 0.0:
            return
        for a in range(m - 1):
            for b in range(a + 1, m):
                apq = W[a, b]
                if abs(apq) < 1e-300:
                    continue
                theta = (W[b, b] - W[a, a]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                cs = 1.0 / np.sqrt(t * t + 1.0)
                sn = t * cs
                for r in range(m):  # columns a, b
                    wra = W[r, a]
                    wrb = W[r, b]
                    W[r, a] = cs * wra - sn * wrb
                    W[r, b] = sn * wra + cs * wrb
                for r in range(m):  # rows a, b
                    war = W[a, r]
                    wbr = W[b, r]
                    W[a, r] = cs * war - sn * wbr
                    W[b, r] = sn * war + cs * wbr


@jit
def _det_psd(G, W):
    """det G of a PSD m x m G (>= 0): the squared pivots of its Cholesky factor, or where
    that fails (G near singular) the product of its eigenvalues clipped at 0 (W is work)."""
    m = G.shape[0]
    if _cholesky_shifted(G, 0.0, W):
        det = 1.0
        for a in range(m):
            det *= W[a, a] * W[a, a]
        return det
    _jacobi_eigenvalues(G, W)
    det = 1.0
    for a in range(m):
        det *= W[a, a] if W[a, a] > 0.0 else 0.0
    return det


@jit
def _smallest_eig_large(G, eps, W):
    """`_smallest_eig` of an m x m G with m > 3 (a task with angular axes): eps^2 when
    G - eps^2 I is positive definite (s^2 > eps^2: no damping), else the smallest Jacobi
    eigenvalue, clipped at 0 (W is work, overwritten)."""
    m = G.shape[0]
    if _cholesky_shifted(G, eps * eps, W):
        return eps * eps
    _jacobi_eigenvalues(G, W)
    s2 = W[0, 0]
    for a in range(1, m):
        s2 = min(s2, W[a, a])
    return s2 if s2 > 0.0 else 0.0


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
            x = _newton_smallest(e1, e2, e3, x)
        s2 = x
    return s2 if s2 > 0.0 else 0.0


@inline
def _newton_smallest(e1, e2, e3, x):
    """The smallest root of x^3 - e1 x^2 + e2 x - e3 (the characteristic polynomial of a PSD
    3 x 3 matrix), by Newton from max(x, 0) below it."""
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
    return x


@inline
def _pinv_factor(J, eps, lmax, G, L):
    """G = J J^T and the Cholesky factor L of G + lambda^2 I, lambda^2 by the schedule of
    `_linalg.damping` (0 unless s_min < eps); for m > 3 `_smallest_eig_large` (L its work,
    before the factor is written)."""
    m = J.shape[0]
    _gram(J, G)
    s2 = _smallest_eig(G, eps) if m <= 3 else _smallest_eig_large(G, eps, L)
    u = s2 / (eps * eps)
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
