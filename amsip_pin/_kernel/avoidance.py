"""Avoidance manipulability (the paper's eqs 4 and 6), clearances and the potential of AMSIP."""

from __future__ import annotations

import numpy as np

from .constants import _CAPSULE, _SPHERE
from .distances import _seg_box, _seg_point, _seg_seg
from .jit import inline
from .linalg import _chol_solve, _elem_sym, _gram


@inline
def _avoidance_matrix(J, Jl, L, C, x, Mi):
    """M_i = J_i - (J_i J^T) (J J^T + lambda^2 I)^-1 J = J_i (I - J^+ J), eq (4), into Mi;
    J the hand Jacobian (m rows: the task axes), Jl = J_i the link's (m_l rows: the linear
    task axes), L from `_pinv_factor`."""
    m, n = J.shape
    ml = Jl.shape[0]
    for a in range(ml):
        for c in range(m):
            acc = 0.0
            for d in range(n):
                acc += Jl[a, d] * J[c, d]
            x[c] = acc
        _chol_solve(L, x)
        for c in range(m):
            C[a, c] = x[c]
    for a in range(ml):
        for d in range(n):
            acc = Jl[a, d]
            for c in range(m):
                acc -= C[a, c] * J[c, d]
            Mi[a, d] = acc


@inline
def _shape_index(Mi, Gi, p):
    """w_i = sqrt(e_p(M_i M_i^T)), eq (6)."""
    _gram(Mi, Gi)
    return np.sqrt(_elem_sym(Gi, p))


@inline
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


@inline
def _potential(d, rho):
    """phi(d) = 1 - exp(-(d / rho)^2)."""
    return 1.0 - np.exp(-((d / rho) ** 2))
