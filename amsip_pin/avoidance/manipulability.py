"""Avoidance manipulability (paper eqs 1-6): avoidance matrices, shape indices, AMSI.

Every function takes `q` of shape (n,) or (P, n) and returns the matching shape; the single
case is the batch case with P = 1. The public functions run compiled by default
(`backend="auto"`: numba if it imports; `backend="numba"` insists), through a kernel cached per
robot (`amsip_pin.kinematics._compiled`); `backend="numpy"` is the readable numpy path below,
kept as the test oracle. The two agree to 1e-10 relative to each quantity's scale
(tests/test_compiled_api.py states the bounds).

Definitions (the paper's section II):
    N   = I_n - J_n^+ J_n                       null-space projector of J_n           eq (1)
    M_i = J_i N                                 avoidance matrix of link point i      eq (4)
    w_i = prod of the p_i largest singular values of M_i = sqrt(e_{p_i}(M_i M_i^T)),
          the shape index: proportional to the volume of the ellipsoid of eq (6)
    AMSI = sum_i w_i
where p_i is the generic rank of M_i (computed once per robot) and e_p the p-th elementary
symmetric polynomial of the eigenvalues of the Gram matrix (sum of its p x p principal minors).
J_n is the m x n task Jacobian: the task axes' rows of the hand's world-aligned 6 x n
Jacobian (the position, or the pose with angular task axes, `kinematics.pose`), so N
projects on the null space of the whole task; J_i is link point i's position Jacobian over
the linear task axes (m_links rows), so M_i is m_links x n.

The pseudo-inverse is damped only near a singularity (Nakamura-Hanafusa style):
    J^+ = J^T (J J^T + lambda^2 I)^-1,
    lambda^2 = 0 if s_min >= EPS, else 2 LAMBDA_MAX^2 (1 - u)^2 / (2 - u),  u = (s_min / EPS)^2,
with s_min the smallest singular value of J, EPS = 1e-3 m/rad and LAMBDA_MAX = EPS / sqrt(2)
(`_linalg.damping`). Away from singularities this is exactly the Moore-Penrose inverse; at a
singularity it stays finite (never NaN/inf).

Why this schedule (the paper leaves the pseudo-inverse at a singularity open). AMSI is
discontinuous at an exact singularity of the hand: the null space gains the direction the hand
cannot move in, so w_i jumps (planar4, q = (0, t, 0, 0): AMSI 0.375 at t = 0, 0.164 for |t| > 1
mrad). Damping turns the jump into a transition whose steepness is set by the filter factor f =
s^2 / (s^2 + lambda^2) of the weakest direction (N = I - J^+ J keeps 1 - f of it). The former
schedule lambda^2 = (1e-3)^2 (1 - u) with EPS = 1e-4 made f fall from 1 to 0.33 between s = EPS
and 0.99 EPS, with a kink at EPS: the whole jump happened within 0.04 mrad and the gradient
law's central difference reached 3.6e4. Here f = 1 - (1 - u)^2 exactly: f = 1 with zero slope
at s = EPS (C^1), f -> 0 at s = 0, |df/ds| <= 1.54 / EPS, so the transition spreads over the
whole band s in [0, EPS] and |grad_q AMSI| ~ (jump) * 1.54 / EPS * |ds/dq|. With EPS = 1e-3
m/rad the planar4 sweep above gives max |grad_q AMSI| = 81 (810 with EPS = 1e-4, hence the
wider band); the largest damping, LAMBDA_MAX = 7.1e-4 m/rad, is close to the former 1e-3. The
hand is tracked exactly (J J^+ = I) wherever s_min >= 1e-3 m/rad.
"""

from __future__ import annotations

import numpy as np

from ..kinematics._compiled import compiled, empty_scene, public_outputs, use_compiled
from ..kinematics.linalg import (
    PINV_EPS,
    PINV_LAMBDA_MAX,
    RANK_RTOL,
    damped_pinv,
    damping,
    elementary_symmetric,
    null_space_projector,
)
from ..kinematics.robot import Kinematics, Robot, check_robot, compute_generic_ranks

__all__ = [
    "PINV_EPS",
    "PINV_LAMBDA_MAX",
    "RANK_RTOL",
    "amsi",
    "avoidance_ellipsoids",
    "avoidance_matrices",
    "avoidance_matrices_from",
    "compute_generic_ranks",
    "damped_pinv",
    "damping",
    "elementary_symmetric",
    "manipulability",
    "null_space_projector",
    "shape_indices",
    "shape_indices_from",
    "shape_indices_svd",
]

# ----- from precomputed kinematics (shared by the public functions and scene.amsip) --------


def avoidance_matrices_from(kin: Kinematics) -> np.ndarray:
    """M_i = J_i (I - J_n^+ J_n), eq (4): shape (P, k, m_links, n)."""
    N = null_space_projector(kin.J_hand)  # (P, n, n)
    return kin.J_links @ N[:, None, :, :]


def shape_indices_from(kin: Kinematics, ranks) -> np.ndarray:
    """Shape index w_i = sqrt(e_{p_i}(M_i M_i^T)) of every link point: shape (P, k).

    A link point of generic rank p_i = 0 (it cannot move while the hand is held) has w_i = 0,
    not the empty product 1: its avoidance ellipsoid is a point.
    """
    M = avoidance_matrices_from(kin)
    G = M @ np.swapaxes(M, -1, -2)  # (P, k, m, m)
    w = np.zeros(G.shape[:2])
    for i, p in enumerate(ranks):
        if int(p) > 0:
            w[:, i] = np.sqrt(elementary_symmetric(G[:, i], int(p)))
    return w


def _out(x: np.ndarray, single: bool):
    """Drop the batch axis of a single configuration's result (a float for a (P,) result)."""
    if single:
        return float(x[0]) if x.ndim == 1 else x[0]
    return x


# ----- public API ----------------------------------------------------------------------------
#
# backend="numba" runs the compiled kernel through the robot's cached `CompiledRobot`;
# backend="numpy" the readable numpy path above (the test oracle); backend="auto" (the
# default) numba if it imports, else numpy. Both
# validate the robot and q with the same checks (`check_robot`, `Robot.check_q`) first.


def _compiled_output(robot: Robot, q, what: str, backend) -> tuple[np.ndarray, bool] | None:
    """(the compiled output `what` (`_compiled.public_outputs`), single), or None for the
    numpy path."""
    if not use_compiled(backend, stacklevel=4):
        return None
    Q, single = robot.check_q(q)
    return public_outputs(compiled(robot), Q, empty_scene(), what), single


def avoidance_matrices(robot: Robot, q, *, backend: str = "auto") -> np.ndarray:
    """Avoidance matrices M_i (eq 4) of every link point: (k, m_links, n) or (P, k, m_links,
    n) (m_links = m for a position task)."""
    robot = check_robot(robot)
    res = _compiled_output(robot, q, "M", backend)
    if res is not None:
        return _out(*res)
    kin = robot.kinematics(q)
    return _out(avoidance_matrices_from(kin), kin.single)


def shape_indices(robot: Robot, q, *, backend: str = "auto") -> np.ndarray:
    """Shape indices w_i (volume measure of the avoidance ellipsoid, eq 6): (k,) or (P, k).

    w_i = product of the p_i largest singular values of M_i, p_i = `robot.generic_ranks[i]`
    (0 for a link point of generic rank 0).
    """
    robot = check_robot(robot)
    res = _compiled_output(robot, q, "w", backend)
    if res is not None:
        return _out(*res)
    kin = robot.kinematics(q)
    return _out(shape_indices_from(kin, robot.generic_ranks), kin.single)


def shape_indices_svd(robot: Robot, q) -> np.ndarray:
    """Reference path of `shape_indices`: product of the p_i largest singular values of M_i."""
    kin = check_robot(robot).kinematics(q)
    s = np.linalg.svd(avoidance_matrices_from(kin), compute_uv=False)  # (P, k, m) descending
    w = np.stack(
        [
            np.prod(s[:, i, :p], axis=-1) if p > 0 else np.zeros(s.shape[0])
            for i, p in enumerate(robot.generic_ranks)
        ],
        axis=-1,
    )
    return _out(w, kin.single)


def amsi(robot: Robot, q, *, backend: str = "auto"):
    """Avoidance Manipulability Shape Index: AMSI = sum_i w_i. float or (P,)."""
    robot = check_robot(robot)
    res = _compiled_output(robot, q, "amsi", backend)
    if res is not None:
        return _out(*res)
    kin = robot.kinematics(q)
    return _out(shape_indices_from(kin, robot.generic_ranks).sum(axis=-1), kin.single)


def manipulability(robot: Robot, q, *, backend: str = "auto"):
    """Yoshikawa manipulability of the hand task, sqrt(det(J_n J_n^T)) (J_n the task axes'
    rows: the hand position's, or its pose's with angular task axes). float or (P,)."""
    robot = check_robot(robot)
    res = _compiled_output(robot, q, "manip", backend)
    if res is not None:
        return _out(*res)
    kin = robot.kinematics(q)
    G = kin.J_hand @ np.swapaxes(kin.J_hand, -1, -2)
    return _out(np.sqrt(np.clip(np.linalg.det(G), 0.0, None)), kin.single)


def avoidance_ellipsoids(robot: Robot, q, *, backend: str = "auto"):
    """Principal axes of the avoidance manipulability ellipsoid (eq 6) of every link point.

    The ellipsoid {M_i l : |l| <= 1} has semi-axes sigma_j u_j (SVD M_i = U S V^T; the
    avoidance matrices from `backend`, the SVD by numpy).

    Returns:
        (axes, radii): unit axes U of shape (k, m_l, m_l) or (P, k, m_l, m_l) (columns), and
        semi-axis lengths of shape (k, m_l) or (P, k, m_l) [m/s per unit |l|], m_l =
        `Robot.m_links` (the linear task axes). Degenerate axes have radius 0.
    """
    robot = check_robot(robot)
    res = _compiled_output(robot, q, "M", backend)
    if res is not None:
        M, single = res
    else:
        kin = robot.kinematics(q)
        M, single = avoidance_matrices_from(kin), kin.single
    U, s, _ = np.linalg.svd(M)
    return _out(U, single), _out(s, single)
