"""The hand's kinematic Hessian and the manipulability Jacobian J_m = dm/dq (NEO, Park).

For a serial chain, with the hand's Jacobian in world axes split into its translational
rows J_v and angular rows J_w (LOCAL_WORLD_ALIGNED: the joint axes z_j for revolute joints,
0 for prismatic ones), the derivative of the translational column j by joint i is

    dJ_v[:, j] / dq_i = J_w[:, min(i, j)] x J_v[:, max(i, j)]

(Haviland & Corke, "Manipulator differential kinematics, part II", the kinematic Hessian),
and that of the angular column j by joint i is J_w[:, i] x J_w[:, j] for i < j, else 0 (a
joint turns the axes after it). With J the task axes' rows of [J_v; J_w] (the position rows
of a position task, `kinematics.pose`) and m = sqrt(det(J J^T)) the hand's manipulability
of `amsip_pin.avoidance.manipulability` (Yoshikawa),

    dm/dq_i = m tr((J J^T)^-1 (dJ/dq_i) J^T)      (d det A = det A tr(A^-1 dA), A = J J^T)

which is NEO's manipulability Jacobian (Haviland & Corke 2021) and the gradient of Park et
al.'s null-space manipulability law. Tested against finite differences taken with
`pin.integrate`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .linalg import jacobian6
from .robot import Robot, check_robot


def hand_jacobian6(robot: Robot, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
    """The hand frame's 6 x n Jacobian (LOCAL_WORLD_ALIGNED: [J_v; J_w]) at one q (n,)."""
    data = robot.model.createData() if data is None else data
    ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    J6 = pin.computeFrameJacobian(robot.model, data, q, robot.hand_frame_id, ref)
    return jacobian6(J6, robot.model.nv)


def position_hessian(J6: np.ndarray) -> np.ndarray:
    """dJ_v/dq of a point from its 6 x n world-aligned Jacobian: H[i] = dJ_v / dq_i, (n, 3, n)."""
    n = J6.shape[1]
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    Jv, Jw = J6[:3], J6[3:]
    H = np.cross(Jw[:, np.minimum(i, j)], Jv[:, np.maximum(i, j)], axis=0)  # (3, n_i, n_j)
    return np.moveaxis(H, 0, 1)


def angular_hessian(J6: np.ndarray) -> np.ndarray:
    """dJ_w/dq of a frame from its 6 x n world-aligned Jacobian: H[i][:, j] = J_w[:, i] x
    J_w[:, j] for i < j, else 0; shape (n, 3, n)."""
    n = J6.shape[1]
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    Jw = J6[3:]
    H = np.cross(Jw[:, i], Jw[:, j], axis=0) * (i < j)  # (3, n_i, n_j)
    return np.moveaxis(H, 0, 1)


def task_hessian(J6: np.ndarray, task_axes) -> np.ndarray:
    """dJ/dq of the task axes' rows of a 6 x n world-aligned Jacobian: (n, m, n)."""
    ax = list(task_axes)
    if max(ax) < 3:
        return position_hessian(J6)[:, ax, :]
    H6 = np.concatenate([position_hessian(J6), angular_hessian(J6)], axis=1)
    return H6[:, ax, :]


def manipulability_jacobian_from(J6: np.ndarray, task_axes) -> tuple[float, np.ndarray]:
    """(m, dm/dq (n,)) from the hand's 6 x n world-aligned Jacobian (module docstring)."""
    ax = list(task_axes)
    J = J6[:3][ax] if max(ax) < 3 else J6[ax]
    A = J @ J.T
    det = float(np.linalg.det(A))
    if det <= 0.0:  # a singular hand Jacobian: m = 0, not differentiable
        return 0.0, np.zeros(J6.shape[1])
    m = np.sqrt(det)
    dJ = task_hessian(J6, ax)  # (n, m_task, n)
    B = np.linalg.solve(A, J)  # A^-1 J
    return float(m), m * np.einsum("aj,iaj->i", B, dJ)


def manipulability_jacobian(robot: Robot, q) -> np.ndarray:
    """NEO's manipulability Jacobian J_m = dm/dq of the hand's manipulability
    m = sqrt(det(J_n J_n^T)) (J_n the task axes' rows): shape (n,) for q (n,), (P, n) for q
    (P, n) [1/rad]."""
    qs, single = check_robot(robot).check_q(q)
    data = robot.model.createData()
    out = np.stack(
        [manipulability_jacobian_from(hand_jacobian6(robot, qp, data), robot.task_axes)[1]
         for qp in qs]
    )  # fmt: skip
    return out[0] if single else out


__all__ = [
    "angular_hessian",
    "hand_jacobian6",
    "manipulability_jacobian",
    "manipulability_jacobian_from",
    "position_hessian",
    "task_hessian",
]
