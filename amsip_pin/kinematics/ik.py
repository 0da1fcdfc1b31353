"""Hand kinematics of one configuration and hand-position inverse kinematics (damped least
squares), used to place a scenario's initial configuration and to check a path's reach."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .. import _kernel
from ._compiled import HAVE_NUMBA, call_kernel, contiguous
from ._compiled import compiled as _compiled_robot
from .linalg import damped_pinv, jacobian6
from .robot import Robot


def _compiled_chain(robot: Robot):
    return _compiled_robot(robot).kchain


class HandKinematics:
    """Hand position and Jacobian of one configuration, and the redundancy laws' joint
    velocity, on the compiled kernel (`_kernel.hand_kinematics`, `_kernel.hand_velocity`;
    Pinocchio and numpy with `compiled=False` or without numba). The control loop calls it
    at every RK4 stage; `solve_ik` (scenario set-up) uses Pinocchio, so building a scenario
    does not load numba's compiler (~60 MB) into a process that runs no kernel."""

    def __init__(self, robot: Robot, compiled: bool = True):
        self.model, self.data = robot.model, robot.model.createData()
        self.fid, self.ax = robot.hand_frame_id, list(robot.task_axes)
        self.n, self.m = robot.nq, robot.m
        self._kchain = _compiled_chain(robot) if HAVE_NUMBA and compiled else None

    def __call__(self, q) -> tuple[np.ndarray, np.ndarray]:
        """(J (m, n) [m/rad], r (m,) [m]) of the hand at q, task axes."""
        if self._kchain is None:
            J6 = pin.computeFrameJacobian(
                self.model, self.data, q, self.fid, pin.LOCAL_WORLD_ALIGNED
            )
            J = jacobian6(J6, self.n)[:3][self.ax]
            return J, self.data.oMf[self.fid].translation[self.ax]
        J, r = np.empty((self.m, self.n)), np.empty(self.m)
        call_kernel(_kernel.hand_kinematics, contiguous(q), self._kchain, r, J)
        return J, r

    def joint_velocity(self, q, r_d, rdot_d, l, K_p: float, mask) -> np.ndarray:
        """q'_d = J^+ (r'_d + K_p (r_d - r)) + (I - J^+ J) S l at q (`control.joint_velocity`)
        in one compiled call [rad/s]."""
        if self._kchain is None:
            from .linalg import damped_pinv as pinv

            J, r = self(q)
            J_pinv = pinv(J)
            Sl = np.asarray(mask) * l
            return J_pinv @ (rdot_d + K_p * (r_d - r)) + Sl - J_pinv @ (J @ Sl)
        out = np.empty(self.n)
        law = (contiguous(r_d), contiguous(rdot_d), contiguous(l), contiguous(mask), float(K_p))
        call_kernel(_kernel.hand_velocity, contiguous(q), self._kchain, law, out)
        return out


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
    hand = HandKinematics(robot, compiled=False)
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
