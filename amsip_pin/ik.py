"""Hand kinematics of one configuration and hand-position inverse kinematics (damped least
squares), used to place a scenario's initial configuration and to check a path's reach."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ._linalg import damped_pinv
from .robot import Robot


class HandKinematics:
    """Hand position and Jacobian of one configuration (owns its pin.Data workspace)."""

    def __init__(self, robot: Robot):
        self.model, self.data = robot.model, robot.model.createData()
        self.fid, self.ax = robot.hand_frame_id, list(robot.task_axes)

    def __call__(self, q):
        J = pin.computeFrameJacobian(self.model, self.data, q, self.fid, pin.LOCAL_WORLD_ALIGNED)[
            :3
        ][self.ax]
        return J, self.data.oMf[self.fid].translation[self.ax]


def solve_ik(
    robot: Robot,
    target,
    q_seed,
    iters: int = 200,
    tol_m: float = 1e-10,
    q_rest=None,
    rest_gain: float = 0.1,
) -> tuple[np.ndarray, float]:
    """Hand-position IK by damped least squares from `q_seed`, staying near `q_rest`.

    Returns (q, hand error [m]).
    """
    q = np.array(q_seed, float)
    q_rest = q if q_rest is None else np.asarray(q_rest, float)
    hand = HandKinematics(robot)
    err = np.inf
    for _ in range(iters):
        J, r = hand(q)
        e = np.asarray(target) - r
        err = float(np.linalg.norm(e))
        if err < tol_m:
            break
        Jp = damped_pinv(J)
        q = q + Jp @ e + rest_gain * (np.eye(robot.nq) - Jp @ J) @ (q_rest - q)
        q = np.clip(q, robot.lower, robot.upper)
    return q, err
