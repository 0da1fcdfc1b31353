"""The kinematics of `kinematics` on a block of lanes (one individual per lane): every array
has the lane as its last, contiguous axis (`Q[p, c]` of individual p is `q[c, l]`), and
every function loops over the first B lanes innermost, so that LLVM's loop vectorizer runs
one lane per SIMD slot (see `lanes_compose` for how this is checked).

Each lane performs, operation for operation, the sequence of the scalar helper of the same
name (same operands, same order, no reassociation): the results are bit-identical to the
scalar kernel's. Lane-divergent branches become selects (both sides computed, one kept)
where both sides are cheap, and a scalar fix-up loop over the lanes that need the rare side
(libm's sine and cosine outside `trig.sincos`'s domain).
"""

from __future__ import annotations

import numpy as np

from .constants import JointKind
from .jit import lanes
from .kinematics import _task_error
from .lanes_linalg import chol_solve_lanes
from .trig import needs_libm, sincos


@lanes
def sincos_lanes(q, sn, cn, B):
    """sn, cn = sin q, cos q: `trig.sincos` on every lane (vectorised), libm on the rare
    lanes outside its domain."""
    for c in range(q.shape[0]):
        for lane in range(B):
            sn[c, lane], cn[c, lane] = sincos(q[c, lane])
        _libm_fixup(q, sn, cn, c, B)


@lanes
def _libm_fixup(q, sn, cn, c, B):
    """libm's sine and cosine of joint c on the lanes where `trig.sincos` does not hold
    (`kinematics._sincos_of`, lane by lane)."""
    for lane in range(B):
        if needs_libm(q[c, lane]):
            sn[c, lane] = np.sin(q[c, lane])
            cn[c, lane] = np.cos(q[c, lane])


@lanes
def fk_lanes(ji, jd, q, sn, cn, R, o, z, B):
    """`kinematics._joint_fk` per lane: world rotation R_j, origin o_j and axis z_j of
    every joint (R (nj, 3, 3, W), o and z (nj, 3, W))."""
    for j in range(1, ji.shape[0]):
        pj, kind, col = ji[j, 0], ji[j, 1], ji[j, 2]
        t0, t1, t2 = jd[j, 27], jd[j, 28], jd[j, 29]
        b0, b1, b2 = jd[j, 30], jd[j, 31], jd[j, 32]
        for a in range(3):
            for lane in range(B):
                r0 = R[pj, a, 0, lane]
                r1 = R[pj, a, 1, lane]
                r2 = R[pj, a, 2, lane]
                o[j, a, lane] = o[pj, a, lane] + (r0 * t0 + r1 * t1 + r2 * t2)
                z[j, a, lane] = r0 * b0 + r1 * b1 + r2 * b2
        if kind == JointKind.PRISMATIC:
            _prismatic_lanes(j, pj, col, jd, q, R, o, z, B)
        elif kind == JointKind.ROT_Z:
            for a in range(3):
                for lane in range(B):
                    s, cs = sn[col, lane], cn[col, lane]
                    r0, r1 = R[pj, a, 0, lane], R[pj, a, 1, lane]
                    R[j, a, 0, lane] = cs * r0 + s * r1
                    R[j, a, 1, lane] = cs * r1 - s * r0
                    R[j, a, 2, lane] = R[pj, a, 2, lane]
        elif kind == JointKind.ROT_Y:
            for a in range(3):
                for lane in range(B):
                    s, cs = sn[col, lane], cn[col, lane]
                    r0, r2 = R[pj, a, 0, lane], R[pj, a, 2, lane]
                    R[j, a, 0, lane] = cs * r0 - s * r2
                    R[j, a, 1, lane] = R[pj, a, 1, lane]
                    R[j, a, 2, lane] = s * r0 + cs * r2
        elif kind == JointKind.ROT_X:
            for a in range(3):
                for lane in range(B):
                    s, cs = sn[col, lane], cn[col, lane]
                    r1, r2 = R[pj, a, 1, lane], R[pj, a, 2, lane]
                    R[j, a, 0, lane] = R[pj, a, 0, lane]
                    R[j, a, 1, lane] = cs * r1 + s * r2
                    R[j, a, 2, lane] = cs * r2 - s * r1
        else:
            _revolute_lanes(j, pj, col, jd, sn, cn, R, B)


@lanes
def _prismatic_lanes(j, pj, col, jd, q, R, o, z, B):
    """A prismatic joint's origin shift and rotation R_pj R_pl."""
    for a in range(3):
        for lane in range(B):
            o[j, a, lane] += z[j, a, lane] * q[col, lane]
        for c in range(3):
            A0, A1, A2 = jd[j, c], jd[j, 3 + c], jd[j, 6 + c]
            for lane in range(B):
                R[j, a, c, lane] = (
                    R[pj, a, 0, lane] * A0 + R[pj, a, 1, lane] * A1 + R[pj, a, 2, lane] * A2
                )


@lanes
def _revolute_lanes(j, pj, col, jd, sn, cn, R, B):
    """A revolute joint about any axis: R_pl Rot(a, q) = A0 + sin q A1 + (1 - cos q) A2."""
    for c in range(3):
        a00, a01, a02 = jd[j, c], jd[j, 9 + c], jd[j, 18 + c]
        a10, a11, a12 = jd[j, 3 + c], jd[j, 12 + c], jd[j, 21 + c]
        a20, a21, a22 = jd[j, 6 + c], jd[j, 15 + c], jd[j, 24 + c]
        for lane in range(B):
            s = sn[col, lane]
            cm = 1.0 - cn[col, lane]
            l0 = a00 + s * a01 + cm * a02
            l1 = a10 + s * a11 + cm * a12
            l2 = a20 + s * a21 + cm * a22
            for a in range(3):
                R[j, a, c, lane] = (
                    R[pj, a, 0, lane] * l0 + R[pj, a, 1, lane] * l1 + R[pj, a, 2, lane] * l2
                )


@lanes
def frame_points_lanes(fr, ft, R, o, pf, f0, f1, B):
    """`kinematics._frame_points` per lane: pf[f] = o_j + R_j t_f for frame rows f0..f1-1."""
    for f in range(f0, f1):
        jf = fr[f]
        t0, t1, t2 = ft[f, 0], ft[f, 1], ft[f, 2]
        for a in range(3):
            for lane in range(B):
                pf[f, a, lane] = o[jf, a, lane] + (
                    R[jf, a, 0, lane] * t0 + R[jf, a, 1, lane] * t1 + R[jf, a, 2, lane] * t2
                )


@lanes
def frame_jacobian_lanes(ji, axes, jf, o, z, pf, f, Jt, B):
    """`kinematics._frame_jacobian` per lane: the task-axes Jacobian of frame row f (parent
    joint jf), Jt (m, n, W): column of joint j = z_j x (p_f - o_j) (revolute) or z_j
    (prismatic) on the linear axes, z_j or 0 on the angular axes; 0 off-support. (One
    function: a helper called per column would count references to its arrays per call.)"""
    m = axes.shape[0]
    for j in range(1, ji.shape[0]):
        c = ji[j, 2]
        on = ji[jf, 3 + j] != 0
        prismatic = ji[j, 1] == JointKind.PRISMATIC
        for r in range(m):
            ax = axes[r]
            if not on or (prismatic and ax >= 3):
                for lane in range(B):
                    Jt[r, c, lane] = 0.0
            elif prismatic or ax >= 3:
                zi = ax if prismatic else ax - 3
                for lane in range(B):
                    Jt[r, c, lane] = z[j, zi, lane]
            elif ax == 0:
                for lane in range(B):
                    dy = pf[f, 1, lane] - o[j, 1, lane]
                    dz = pf[f, 2, lane] - o[j, 2, lane]
                    Jt[r, c, lane] = z[j, 1, lane] * dz - z[j, 2, lane] * dy
            elif ax == 1:
                for lane in range(B):
                    dx = pf[f, 0, lane] - o[j, 0, lane]
                    dz = pf[f, 2, lane] - o[j, 2, lane]
                    Jt[r, c, lane] = z[j, 2, lane] * dx - z[j, 0, lane] * dz
            else:
                for lane in range(B):
                    dx = pf[f, 0, lane] - o[j, 0, lane]
                    dy = pf[f, 1, lane] - o[j, 1, lane]
                    Jt[r, c, lane] = z[j, 0, lane] * dy - z[j, 1, lane] * dx


@lanes
def hand_task_lanes(axes, nl, jf, hR, R, pf, xh, B):
    """`kinematics._hand_task` per lane: the hand's task vector xh (size, W)."""
    for r in range(nl):
        ax = axes[r]
        for lane in range(B):
            xh[r, lane] = pf[0, ax, lane]
    if axes.shape[0] > nl:
        for a in range(3):
            for c in range(3):
                h0, h1, h2 = hR[0, c], hR[1, c], hR[2, c]
                for lane in range(B):
                    xh[nl + 3 * a + c, lane] = (
                        R[jf, a, 0, lane] * h0 + R[jf, a, 1, lane] * h1 + R[jf, a, 2, lane] * h2
                    )


@lanes
def task_error_lanes(targets, tgt, axes, nl, xh, x, e2, xs, xhs, B):
    """The task error x (m, W) of each lane's target targets[tgt[lane]] and |x|^2 into e2:
    `kinematics._hand_error` (position task) or `kinematics._task_error` (angular axes, one
    lane at a time on the scalar helper, xs (m,) and xhs (size,) its work)."""
    m = axes.shape[0]
    if m == nl:
        for lane in range(B):
            e2[lane] = 0.0
        for r in range(m):
            for lane in range(B):
                x[r, lane] = targets[tgt[lane], r] - xh[r, lane]
                e2[lane] += x[r, lane] * x[r, lane]
        return
    for lane in range(B):
        for r in range(xh.shape[0]):
            xhs[r] = xh[r, lane]
        e2[lane] = _task_error(targets, tgt[lane], axes, nl, xhs, xs)
        for r in range(m):
            x[r, lane] = xs[r]


@lanes
def dls_step_lanes(J, L, x, lower, upper, q, sn, cn, acc, B):
    """`kinematics._dls_step` on the first B lanes (all still repairing): q <- clip(q + J^+
    x), with the sines and cosines of the new q (`sincos_lanes`' arithmetic). acc (W,) is
    work."""
    m = J.shape[0]
    chol_solve_lanes(L, x, B)
    for c in range(q.shape[0]):
        for lane in range(B):
            acc[lane] = 0.0
        for r in range(m):
            for lane in range(B):
                acc[lane] += J[r, c, lane] * x[r, lane]
        lo, hi = lower[c], upper[c]
        for lane in range(B):
            v = min(max(q[c, lane] + acc[lane], lo), hi)
            q[c, lane] = v
            sn[c, lane], cn[c, lane] = sincos(v)
        _libm_fixup(q, sn, cn, c, B)
