"""The "pink" baseline's solver: pink's differential IK (PyPI `pin-pink`, imported as `pink`).

Imported only by `PinkIK.from_settings`, after `require_pink` checked that pink is there.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pink
import pinocchio as pin
from pink.barriers import Barrier
from pink.exceptions import NoSolutionFound
from pink.tasks import FrameTask, PostureTask

from ..kinematics.robot import Robot
from .safety import ArmKinematics, Dampers

#: proxqp tolerance of pink's QP (qpsolvers' default for proxqp, 1e-3, is coarse for a
#: step of Delta q = h q' ~ 0.03 rad).
PINK_EPS_ABS = 1e-9


class LinkClearanceBarrier(Barrier):
    """pink barrier h(q) = d_ij(q) - d_safe of every link-segment-primitive pair, with
    dh/dq = n_ij^T J_ij (the safety layer's damper rows, `Dampers.rows`): pink keeps
    dh/dq q' >= -gain h.

    Args:
        robot: The arm.
        dampers: Its dampers (scene, segments, d_safe, d_influence, damper_gain).
    """

    def __init__(self, robot: Robot, dampers: Dampers):
        gain = dampers.damper_gain / (dampers.d_influence - dampers.d_safe)  # [1/s]
        super().__init__(dim=dampers.n_rows, gain=gain, safe_displacement_gain=0.0)
        self.dampers, self.kinematics = dampers, ArmKinematics(robot)
        self._q: np.ndarray | None = None
        self._rows: tuple[np.ndarray, np.ndarray] = (np.zeros((0, robot.nq)), np.zeros(0))

    def _at(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._q is None or not np.array_equal(self._q, q):
            C, _, clearance = self.dampers.rows(self.kinematics(q))
            self._q, self._rows = np.array(q), (C, clearance)
        return self._rows

    def compute_barrier(self, configuration) -> np.ndarray:
        return self._at(configuration.q)[1] - self.dampers.d_safe

    def compute_jacobian(self, configuration) -> np.ndarray:
        return self._at(configuration.q)[0]


class PinkSolver:
    """One pink IK step per control period (see `PinkIK`).

    Args:
        robot: The arm (a copy of its model goes to pink).
        dampers: The link dampers' geometry and gains (for the barrier).
        h_s: The control period [s] (pink's dt).
        posture_cost: The posture task's cost [cost / rad].
    """

    def __init__(self, robot: Robot, dampers: Dampers, h_s: float, posture_cost: float):
        self.robot, self.h_s = robot, h_s
        self.model = pin.Model(robot.model)  # pink sets attributes on its model
        self.data = self.model.createData()
        self.hand = FrameTask(robot.hand_frame, position_cost=1.0, orientation_cost=0.0)
        self.posture = PostureTask(cost=posture_cost)
        self.barriers = [LinkClearanceBarrier(robot, dampers)] if dampers.n_rows else []
        self.ax = list(robot.task_axes)
        self._posture_set = False
        #: Periods where pink found no solution (the arm was stopped for them).
        self.failures = 0

    def reset(self) -> None:
        """A new run: the posture target is the next measurement; no failures counted."""
        self._posture_set = False
        self.failures = 0

    def velocity(self, t: float, q_meas: np.ndarray, path: Callable, K_p: float) -> np.ndarray:
        """pink's joint velocity [rad/s] at the measured angles for the period at t."""
        q = np.clip(q_meas, self.robot.lower, self.robot.upper)  # pink refuses q off limits
        conf = pink.Configuration(self.model, self.data, q)
        if not self._posture_set:
            self.posture.set_target(q)
            self._posture_set = True
        hand = conf.get_transform_frame_to_world(self.robot.hand_frame)
        r_d, rdot_d = path(t)
        target = hand.translation.copy()
        r = target[self.ax]
        target[self.ax] = r + self.h_s * (rdot_d + K_p * (r_d - r))
        self.hand.set_target(pin.SE3(hand.rotation, target))
        try:
            v = pink.solve_ik(
                conf,
                [self.hand, self.posture],
                self.h_s,
                solver="proxqp",
                barriers=self.barriers,
                safety_break=False,
                eps_abs=PINK_EPS_ABS,
                eps_rel=0.0,
            )
        except NoSolutionFound:
            # proxqp reports the problem infeasible (its barriers, limits and velocity limits
            # conflict, or a false detection on this flat QP): stop for this period
            self.failures += 1
            return np.zeros(self.robot.nq)
        return np.asarray(v, float)
