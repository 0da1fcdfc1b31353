"""Hand kinematics of one configuration and the hand task's inverse kinematics (damped least
squares, the position or the pose: `kinematics.pose`), used to place a scenario's initial
configuration and to check a path's reach."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .. import _kernel
from .._checks import deprecated, resolve_backend
from ._compiled import HAVE_NUMBA, call_kernel, contiguous
from ._compiled import compiled as _compiled_robot
from .linalg import damped_pinv, jacobian6
from .pose import task_error, task_vector
from .robot import Robot


def _compiled_chain(robot: Robot):
    return _compiled_robot(robot).kchain


class HandKinematics:
    """Hand task vector and Jacobian of one configuration, and the redundancy laws' joint
    velocity, on the compiled kernel (`_kernel.hand_kinematics`, `_kernel.hand_velocity` or
    `_kernel.pose_velocity` by the task;
    Pinocchio and numpy with `backend="numpy"`; `backend="auto"`, the default, is numba if it
    imports, else numpy). The control loop calls it
    at every RK4 stage; `solve_ik` (scenario set-up) uses Pinocchio, so building a scenario
    does not load numba's compiler (docs/design/measurements.md) into a process that runs no
    kernel."""

    def __init__(self, robot: Robot, backend: str = "auto", *, compiled: bool | None = None):
        if isinstance(backend, bool):  # the former positional `compiled`
            backend, compiled = "auto", backend
        if compiled is not None:  # the former spelling (issue 28)
            backend = "numba" if compiled else "numpy"
            deprecated(f"compiled={compiled}", f"backend={backend!r}")
        self.backend = resolve_backend(backend, HAVE_NUMBA)
        self.model, self.data = robot.model, robot.model.createData()
        self.fid, self.ax = robot.hand_frame_id, list(robot.task_axes)
        self.task_axes = robot.task_axes
        self.n, self.m, self.size = robot.nq, robot.m, robot.task_size
        self.pose = bool(robot.rotation_axes)
        self._kchain = _compiled_chain(robot) if self.backend == "numba" else None

    def __call__(self, q) -> tuple[np.ndarray, np.ndarray]:
        """(J (m, n), x (task_size,)) of the hand at q: the task axes' rows of its
        world-aligned Jacobian [m/rad; rad/rad] and its task vector (its position [m] in
        the task axes for a position task; `kinematics.pose`)."""
        if self._kchain is None:
            J6 = jacobian6(
                pin.computeFrameJacobian(
                    self.model, self.data, q, self.fid, pin.LOCAL_WORLD_ALIGNED
                ),
                self.n,
            )
            oMf = self.data.oMf[self.fid]
            if not self.pose:
                return J6[:3][self.ax], oMf.translation[self.ax]
            return J6[self.ax], task_vector(self.task_axes, oMf.translation, oMf.rotation)
        J, r = np.empty((self.m, self.n)), np.empty(self.size)
        call_kernel(_kernel.hand_kinematics, contiguous(q), self._kchain, r, J)
        return J, r

    def joint_velocity(
        self,
        q,
        r_d,
        rdot_d,
        l,
        K_p: float,
        mask,
        K_R: float | None = None,
        task_out: np.ndarray | None = None,
    ) -> np.ndarray:
        """q'_d = J^+ (xi_d + K e) + (I - J^+ J) S l at q (`control.joint_velocity`; K = K_p
        on the position rows, K_R (default K_p) on the angular rows) in one compiled call
        [rad/s]; its task part J^+ (xi_d + K e) (the law with l = 0, bit for bit) into
        `task_out` (n,) when given."""
        K_R = K_p if K_R is None else K_R
        if self._kchain is None:
            return self._joint_velocity_numpy(q, r_d, rdot_d, l, K_p, mask, K_R, task_out)
        out = np.empty(self.n)
        task = np.empty(self.n) if task_out is None else task_out
        law = (
            contiguous(r_d),
            contiguous(rdot_d),
            contiguous(l),
            contiguous(mask),
            float(K_p),
            float(K_R),
        )
        ch = self._kchain
        kernel = _kernel.pose_velocity if ch.axes.shape[0] > ch.laxes.shape[0] else None
        call_kernel(kernel or _kernel.hand_velocity, contiguous(q), ch, law, out, task)
        return out

    def _joint_velocity_numpy(self, q, r_d, rdot_d, l, K_p, mask, K_R, task_out):
        """`joint_velocity` with Pinocchio and numpy (the compiled kernel's oracle)."""
        from .linalg import damped_pinv as pinv

        J, r = self(q)
        J_pinv = pinv(J)
        if not self.pose:
            e = K_p * (r_d - r)
        else:
            e = task_error(self.task_axes, r_d, r)
            n_pos = self.size - 9
            e[:n_pos] *= K_p
            e[n_pos:] *= K_R
        task = J_pinv @ (rdot_d + e)
        if task_out is not None:  # as with l = 0
            zero = np.zeros(self.n)
            task_out[:] = task + zero - J_pinv @ (J @ zero)
        Sl = np.asarray(mask) * l
        return task + Sl - J_pinv @ (J @ Sl)


#: Halvings of a `solve_ik` step with ``monotone=True`` before it gives up, and the share
#: of |e| below which a step's gain counts as none (a local minimum: it stops).
MONOTONE_HALVINGS = 10
MONOTONE_STALL = 1e-4


def solve_ik(
    robot: Robot,
    target,
    q_seed,
    iters: int = 200,
    tol_m: float = 1e-10,
    q_rest=None,
    rest_gain: float = 0.1,
    monotone: bool = False,
) -> tuple[np.ndarray, float]:
    """The hand task's IK by damped least squares from `q_seed`, staying near `q_rest`.

    Args:
        robot: The arm.
        target: The hand's target: its position in the task axes (m,) [m], or with angular
            task axes its task vector (position rows, rotation matrix; `kinematics.pose`).
        q_seed: The start (n,) [rad].
        iters: At most this many steps.
        tol_m: Stop once the hand error |e| is below it (e = (p_d - p [m],
            log3(R_d R^T) [rad]): 1 mrad counts as 1 mm).
        q_rest: The posture the null-space term pulls toward (default `q_seed`).
        rest_gain: Its gain per step.
        monotone: Halve a step (up to `MONOTONE_HALVINGS` times) until it lowers |e|, and
            stop where none does, or where it gains less than `MONOTONE_STALL` |e| (a
            local minimum, e.g. a target out of reach): the error never grows, so IK stays
            on the branch of its start (a full step toward a target just out of reach can
            throw the arm onto another branch, metres away).

    Returns (q, hand error |e|).
    """
    q = np.array(q_seed, float)
    q_rest = q if q_rest is None else np.asarray(q_rest, float)
    hand = HandKinematics(robot, backend="numpy")
    pose = bool(robot.rotation_axes)
    if monotone:
        return _monotone_ik(robot, hand, target, q, q_rest, iters, tol_m, rest_gain)
    err = np.inf
    for _ in range(iters):
        J, r = hand(q)
        e = task_error(robot.task_axes, target, r) if pose else np.asarray(target) - r
        err = float(np.linalg.norm(e))
        if err < tol_m:
            break
        Jp = damped_pinv(J)
        q = q + Jp @ e + rest_gain * (np.eye(robot.nq) - Jp @ J) @ (q_rest - q)
        q = np.clip(q, robot.lower, robot.upper)
    return q, err


def _monotone_ik(
    robot: Robot,
    hand: HandKinematics,
    target,
    q: np.ndarray,
    q_rest: np.ndarray,
    iters: int,
    tol_m: float,
    rest_gain: float,
) -> tuple[np.ndarray, float]:
    """`solve_ik` with ``monotone=True``: (q, |e| at q)."""
    pose = bool(robot.rotation_axes)

    def error(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        J, r = hand(q)
        e = task_error(robot.task_axes, target, r) if pose else np.asarray(target) - r
        return J, e, float(np.linalg.norm(e))

    J, e, err = error(q)
    for _ in range(iters):
        if err < tol_m:
            break
        Jp = damped_pinv(J)
        dq = Jp @ e + rest_gain * (np.eye(robot.nq) - Jp @ J) @ (q_rest - q)
        for _ in range(MONOTONE_HALVINGS + 1):
            q_new = np.clip(q + dq, robot.lower, robot.upper)
            J_new, e_new, err_new = error(q_new)
            if err_new < err:
                break
            dq = 0.5 * dq
        else:
            break  # no step lowers the error: a local minimum
        stalled = err - err_new < MONOTONE_STALL * err
        q, J, e, err = q_new, J_new, e_new, err_new
        if stalled:
            break
    return q, err
