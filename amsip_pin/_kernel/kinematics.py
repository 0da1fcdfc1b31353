"""Forward kinematics of the joints from their sines and cosines, frame positions, the
task-axes frame Jacobian, the hand's task vector and task error (the position rows, and
log3(R_d R^T) on the angular axes: `kinematics.pose`), and the damped-least-squares repair
step.
"""

from __future__ import annotations

import numpy as np

from .constants import JointKind
from .jit import inline
from .linalg import _chol_solve
from .trig import needs_libm, sincos


@inline
def _sincos(q, sn, cn):
    """sn, cn = sin q, cos q (`trig.sincos`; libm outside its domain)."""
    for c in range(q.shape[0]):
        sn[c], cn[c] = _sincos_of(q[c])


@inline
def _sincos_of(v):
    """(sin v, cos v): `trig.sincos`, libm outside its domain."""
    if needs_libm(v):
        return np.sin(v), np.cos(v)
    return sincos(v)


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
        if kind == JointKind.PRISMATIC:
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
        if kind == JointKind.ROT_Z:  # identity placement rotation, axis z
            for a in range(3):
                r0 = R[pj, a, 0]
                r1 = R[pj, a, 1]
                R[j, a, 0] = cs * r0 + s * r1
                R[j, a, 1] = cs * r1 - s * r0
                R[j, a, 2] = R[pj, a, 2]
        elif kind == JointKind.ROT_Y:
            for a in range(3):
                r0 = R[pj, a, 0]
                r2 = R[pj, a, 2]
                R[j, a, 0] = cs * r0 - s * r2
                R[j, a, 1] = R[pj, a, 1]
                R[j, a, 2] = s * r0 + cs * r2
        elif kind == JointKind.ROT_X:
            for a in range(3):
                r1 = R[pj, a, 1]
                r2 = R[pj, a, 2]
                R[j, a, 0] = R[pj, a, 0]
                R[j, a, 1] = cs * r1 + s * r2
                R[j, a, 2] = cs * r2 - s * r1
        else:  # JointKind.REVOLUTE: R_pl Rot(a, q) = A0 + sin q A1 + (1 - cos q) A2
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
    """Task-axes Jacobian of frame row f (parent joint jf), LOCAL_WORLD_ALIGNED: column of
    joint j = z_j x (p_f - o_j) (revolute) or z_j (prismatic) on the linear axes 0-2, z_j
    (revolute) or 0 (prismatic) on the angular axes 3-5; 0 off-support."""
    m = axes.shape[0]
    for j in range(1, ji.shape[0]):
        cidx = ji[j, 2]
        if ji[jf, 3 + j] == 0:
            for r in range(m):
                Jt[r, cidx] = 0.0
        elif ji[j, 1] == JointKind.PRISMATIC:
            for r in range(m):
                Jt[r, cidx] = z[j, axes[r]] if axes[r] < 3 else 0.0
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
                elif ax == 2:
                    Jt[r, cidx] = z[j, 0] * dy - z[j, 1] * dx
                else:
                    Jt[r, cidx] = z[j, ax - 3]


@inline
def _hand_error(targets, t, axes, pf, x):
    """x = r_d - r(q) in the task axes of a position task (r_d = targets[t]); returns
    |x|^2."""
    e2 = 0.0
    for r in range(axes.shape[0]):
        x[r] = targets[t, r] - pf[0, axes[r]]
        e2 += x[r] * x[r]
    return e2


@inline
def _hand_task(axes, nl, jf, hR, R, pf, Rh, xh):
    """The hand's task vector xh: its position on the nl linear task axes, then (angular
    axes) its rotation Rh = R_jf hR (world, row-major); jf the hand's parent joint."""
    for r in range(nl):
        xh[r] = pf[0, axes[r]]
    if axes.shape[0] > nl:
        for a in range(3):
            for c in range(3):
                Rh[a, c] = R[jf, a, 0] * hR[0, c] + R[jf, a, 1] * hR[1, c] + R[jf, a, 2] * hR[2, c]
                xh[nl + 3 * a + c] = Rh[a, c]


@inline
def _log3(m00, m01, m02, m10, m11, m12, m20, m21, m22):
    """The rotation vector w (|w| <= pi) of the rotation matrix M (`kinematics.pose.log3`):
    theta = atan2(|s|, c), s = vee(M - M^T) / 2, c = (tr M - 1) / 2, w = theta s / |s|; near
    pi (|s| < 1e-3, c < 0) the axis from the symmetric part's largest column, its sign
    from s."""
    s0, s1, s2 = 0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01)
    c = 0.5 * (m00 + m11 + m22 - 1.0)
    sn = np.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    th = np.arctan2(sn, c)
    if sn < 1e-3 and c < 0.0:
        b00, b11, b22 = m00 - c, m11 - c, m22 - c
        b01, b02, b12 = 0.5 * (m01 + m10), 0.5 * (m02 + m20), 0.5 * (m12 + m21)
        if b00 >= b11 and b00 >= b22:
            a0, a1, a2 = b00, b01, b02
        elif b11 >= b22:
            a0, a1, a2 = b01, b11, b12
        else:
            a0, a1, a2 = b02, b12, b22
        na = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        k = th / na if a0 * s0 + a1 * s1 + a2 * s2 >= 0.0 else -th / na
        return k * a0, k * a1, k * a2
    k = th / sn if sn > 0.0 else 1.0
    return k * s0, k * s1, k * s2


@inline
def _task_error(targets, t, axes, nl, xh, x):
    """x = the task error e of the target targets[t] at the hand's task vector xh: r_d - r
    on the nl linear rows, then log3(R_d R^T) on the angular axes; returns |x|^2."""
    e2 = 0.0
    for r in range(nl):
        x[r] = targets[t, r] - xh[r]
        e2 += x[r] * x[r]
    m = axes.shape[0]
    if m > nl:
        d, h = nl, nl  # R_d (row-major) from targets[t, d:], R from xh[h:]: M = R_d R^T
        m00 = targets[t, d] * xh[h] + targets[t, d + 1] * xh[h + 1] + targets[t, d + 2] * xh[h + 2]
        m01 = (
            targets[t, d] * xh[h + 3]
            + targets[t, d + 1] * xh[h + 4]
            + targets[t, d + 2] * xh[h + 5]
        )
        m02 = (
            targets[t, d] * xh[h + 6]
            + targets[t, d + 1] * xh[h + 7]
            + targets[t, d + 2] * xh[h + 8]
        )
        m10 = (
            targets[t, d + 3] * xh[h]
            + targets[t, d + 4] * xh[h + 1]
            + targets[t, d + 5] * xh[h + 2]
        )
        m11 = (
            targets[t, d + 3] * xh[h + 3]
            + targets[t, d + 4] * xh[h + 4]
            + targets[t, d + 5] * xh[h + 5]
        )
        m12 = (
            targets[t, d + 3] * xh[h + 6]
            + targets[t, d + 4] * xh[h + 7]
            + targets[t, d + 5] * xh[h + 8]
        )
        m20 = (
            targets[t, d + 6] * xh[h]
            + targets[t, d + 7] * xh[h + 1]
            + targets[t, d + 8] * xh[h + 2]
        )
        m21 = (
            targets[t, d + 6] * xh[h + 3]
            + targets[t, d + 7] * xh[h + 4]
            + targets[t, d + 8] * xh[h + 5]
        )
        m22 = (
            targets[t, d + 6] * xh[h + 6]
            + targets[t, d + 7] * xh[h + 7]
            + targets[t, d + 8] * xh[h + 8]
        )
        w0, w1, w2 = _log3(m00, m01, m02, m10, m11, m12, m20, m21, m22)
        for r in range(nl, m):
            ax = axes[r]
            x[r] = w0 if ax == 3 else (w1 if ax == 4 else w2)
            e2 += x[r] * x[r]
    return e2


@inline
def _dls_step(J, L, x, lower, upper, q, sn, cn):
    """The damped-least-squares step q <- clip(q + J^+ x) (J^+ x = J^T (L L^T)^-1 x),
    updating the sines and cosines (of the new q, `_sincos_of`)."""
    m = J.shape[0]
    _chol_solve(L, x)
    for c in range(q.shape[0]):
        acc = 0.0
        for r in range(m):
            acc += J[r, c] * x[r]
        v = min(max(q[c] + acc, lower[c]), upper[c])
        q[c] = v
        sn[c], cn[c] = _sincos_of(v)
