"""Forward kinematics of the joints from their sines and cosines, frame positions, the
task-axes frame Jacobian, and the damped-least-squares repair step.
"""

from __future__ import annotations

import numpy as np

from .constants import _PRISMATIC, _ROT_X, _ROT_Y, _ROT_Z
from .jit import inline
from .linalg import _chol_solve


@inline
def _sincos(q, sn, cn):
    for c in range(q.shape[0]):
        sn[c] = np.sin(q[c])
        cn[c] = np.cos(q[c])


@inline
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


@inline
def _frame_points(fr, ft, R, o, pf, f0, f1):
    """World positions of frame rows f0..f1-1: o_j + R_j t_f (j the frame's parent joint)."""
    for f in range(f0, f1):
        jf = fr[f]
        for a in range(3):
            pf[f, a] = o[jf, a] + (
                R[jf, a, 0] * ft[f, 0] + R[jf, a, 1] * ft[f, 1] + R[jf, a, 2] * ft[f, 2]
            )


@inline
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


@inline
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


@inline
def _hand_error(targets, t, axes, pf, x):
    """x = r_d - r(q) in the task axes (r_d = targets[t]); returns |x|^2."""
    e2 = 0.0
    for r in range(axes.shape[0]):
        x[r] = targets[t, r] - pf[0, axes[r]]
        e2 += x[r] * x[r]
    return e2


@inline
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
