"""The control law's hand kinematics (one configuration): the hand's task vector and
Jacobian, and the joint velocity of the redundancy laws (position rows with K_p, angular
rows, the pose's orientation, with K_R: `kinematics.pose`).
"""

from __future__ import annotations

from .bundles import _work
from .jit import inline, jit
from .kinematics import (
    _frame_jacobian,
    _frame_points,
    _hand_task,
    _joint_fk,
    _sincos,
    _task_error,
)
from .linalg import _chol_solve, _pinv_factor


@jit
def hand_kinematics(q, ch, r_out, J_out):
    """The hand's task vector r (task size,) (its position in the task axes for a position
    task) and Jacobian J (m, n) of one configuration, task axes."""
    ji, jd, fr, ft, axes, laxes, hR, ranks, radii, lower, upper, eps, lmax = ch
    R, o, z, pf, J, Jl, G, L, Gi, C, Mi, x, ts, qw, sn, cn, y, Rh, xh = _work(ch, q.shape[0])
    _sincos(q, sn, cn)
    _joint_fk(ji, jd, q, sn, cn, R, o, z)
    _frame_points(fr, ft, R, o, pf, 0, 1)
    _frame_jacobian(ji, axes, fr[0], o, z, pf, 0, J_out)
    if axes.shape[0] > laxes.shape[0]:
        _hand_task(axes, laxes.shape[0], fr[0], hR, R, pf, Rh, xh)
        for r in range(xh.shape[0]):
            r_out[r] = xh[r]
    else:
        for r in range(axes.shape[0]):
            r_out[r] = pf[0, axes[r]]


@jit
def hand_velocity(q, ch, law, out, task_out):
    """The joint velocity of the redundancy laws (`control.joint_velocity`) at q for a
    position task (no angular task axes; `pose_velocity` for a pose task), into `out`, and
    its task part J^+ (r'_d + K_p (r_d - r)) into `task_out` (the law with l = 0, bit for
    bit, for the joint limits' task-first scaling):

        q'_d = J^+ (r'_d + K_p (r_d - r)) + S l - J^+ (J S l),

    J^+ = J^T (J J^T + lambda^2 I)^-1 (the damped pseudo-inverse), `law` = (r_d (task
    size,), r'_d (m,), l (n,), mask (n,), K_p, K_R). Two kernels, so that a run compiles
    only its task's (the first call's compile time)."""
    ji, jd, fr, ft, axes, laxes, hR, ranks, radii, lower, upper, eps, lmax = ch
    rd, rdot, l, mask, K_p, K_R = law
    R, o, z, pf, J, Jl, G, L, Gi, C, Mi, x, ts, qw, sn, cn, y, Rh, xh = _work(ch, q.shape[0])
    _hand_jacobian(q, ch, sn, cn, R, o, z, pf, J, G, L)
    _position_rows(axes, laxes.shape[0], rd, rdot, K_p, pf, x)
    _redundancy_tail(J, L, x, y, l, mask, out, task_out)


@jit
def pose_velocity(q, ch, law, out, task_out):
    """`hand_velocity` for a task with angular axes: r_d is the target's task vector, r'_d
    its twist and the task term J^+ (xi_d + K e): K_p (r_d - r) on the position rows, K_R
    log3(R_d R^T) on the angular rows."""
    ji, jd, fr, ft, axes, laxes, hR, ranks, radii, lower, upper, eps, lmax = ch
    rd, rdot, l, mask, K_p, K_R = law
    m, nl = axes.shape[0], laxes.shape[0]
    R, o, z, pf, J, Jl, G, L, Gi, C, Mi, x, ts, qw, sn, cn, y, Rh, xh = _work(ch, q.shape[0])
    _hand_jacobian(q, ch, sn, cn, R, o, z, pf, J, G, L)
    # the angular rows' error log3(R_d R^T), into x[nl:]
    _hand_task(axes, nl, fr[0], hR, R, pf, Rh, xh)
    _task_error(rd.reshape((1, rd.shape[0])), 0, axes, nl, xh, x)
    for r in range(nl, m):
        x[r] = rdot[r] + K_R * x[r]
    _position_rows(axes, nl, rd, rdot, K_p, pf, x)
    _redundancy_tail(J, L, x, y, l, mask, out, task_out)


@inline
def _hand_jacobian(q, ch, sn, cn, R, o, z, pf, J, G, L):
    """The FK at q, the hand's frame point and task Jacobian J, and the Cholesky factor L of
    J J^T + lambda^2 I."""
    ji, jd, fr, ft, axes, laxes, hR, ranks, radii, lower, upper, eps, lmax = ch
    _sincos(q, sn, cn)
    _joint_fk(ji, jd, q, sn, cn, R, o, z)
    _frame_points(fr, ft, R, o, pf, 0, 1)
    _frame_jacobian(ji, axes, fr[0], o, z, pf, 0, J)
    _pinv_factor(J, eps, lmax, G, L)


@inline
def _position_rows(axes, nl, rd, rdot, K_p, pf, x):
    """The task term's position rows r'_d + K_p (r_d - r), into x[:nl]."""
    for r in range(nl):
        x[r] = rdot[r] + K_p * (rd[r] - pf[0, axes[r]])


@inline
def _redundancy_tail(J, L, x, y, l, mask, out, task_out):
    """out = J^+ x + S l - J^+ (J S l) and task_out = J^+ x (x the task term, overwritten)."""
    m, n = J.shape[0], J.shape[1]
    _chol_solve(L, x)
    # the null-space term: J^+ (J S l)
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
        task_out[c] = (task + 0.0) - 0.0  # as with l = 0 (a -0.0 becomes 0.0)
