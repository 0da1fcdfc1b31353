"""The "pink" baseline's solver: pink's differential IK (PyPI `pin-pink`, imported as `pink`).

Imported only by `PinkIK.from_settings`, after `require_pink` checked that pink is there.
"""

from __future__ import annotations

import numpy as np
import pink
import pinocchio as pin
from pink.barriers import Barrier
from pink.exceptions import NoSolutionFound
from pink.tasks import FrameTask, PostureTask

from ..kinematics.robot import Robot
from .base import step_target
from .dampers import ArmKinematics, Dampers
from .qp import Degraded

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


class RelaxedBarrier(Barrier):
    """A `LinkClearanceBarrier` relaxed to "no approach": h(q) = max(d_ij - d_safe, 0), so
    a pair below d_safe need not retreat and none may come closer (the safety layer's
    relaxed rows, `control.qp.relaxed`). Shares the barrier's rows (its own cache:
    pink caches a barrier's values by q)."""

    def __init__(self, barrier: LinkClearanceBarrier):
        super().__init__(dim=barrier.dim, gain=barrier.gain, safe_displacement_gain=0.0)
        self.barrier = barrier

    def compute_barrier(self, configuration) -> np.ndarray:
        return np.maximum(self.barrier.compute_barrier(configuration), 0.0)

    def compute_jacobian(self, configuration) -> np.ndarray:
        return self.barrier.compute_jacobian(configuration)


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
        #: The hand task: its position; and its orientation with angular task axes (cost 1
        #: per rad, as 1 per m of position).
        orientation_cost = 1.0 if robot.rotation_axes else 0.0
        self.hand = FrameTask(
            robot.hand_frame, position_cost=1.0, orientation_cost=orientation_cost
        )
        self.posture = PostureTask(cost=posture_cost)
        self.dampers = dampers
        self.barriers = [LinkClearanceBarrier(robot, dampers)] if dampers.n_rows else []
        self.relaxed_barriers = [RelaxedBarrier(b) for b in self.barriers]
        self.ax = list(robot.task_axes)
        self._posture_set = False
        #: Periods where pink's QP as posed found no solution (relaxed or stopped).
        self.failures = 0
        #: How the last period's QP ended: None, "relaxed" or "stopped".
        self.last_degraded: Degraded = None

    def _target(self, hand: pin.SE3, r_d, rdot_d, K_p: float, K_R: float | None) -> pin.SE3:
        return step_target(self.robot, hand, r_d, rdot_d, K_p, K_R, self.h_s)

    def reset(self) -> None:
        """A new run: the posture target is the next measurement; no failures counted."""
        self._posture_set = False
        self.failures = 0
        self.last_degraded = None

    def velocity(
        self,
        q_meas: np.ndarray,
        target: tuple[np.ndarray, np.ndarray],
        K_p: float,
        K_R: float | None = None,
    ) -> np.ndarray:
        """pink's joint velocity [rad/s] at the measured angles for the period whose hand
        target is `target` = (r_d, r'_d).

        The hand target is one period ahead: r + h (r'_d + K_p (r_d - r)) on the linear task
        axes (the others held), and with angular task axes the rotation exp3(h (omega_d +
        K_R e_R)) R, e_R = log3(R_d R^T) on the angular axes (0 on the others: they are held
        too, pink's orientation cost being on all three axes of the hand frame).

        Where pink finds no solution (proxqp reports the problem infeasible: its barriers,
        limits and velocity limits conflict, or a false detection on this flat QP) it is
        solved again with the `RelaxedBarrier`s; failing that the arm stops (q' = 0 in the
        dampers' joint box); `last_degraded` says which, `failures` counts both."""
        q = np.clip(q_meas, self.robot.lower, self.robot.upper)  # pink refuses q off limits
        conf = pink.Configuration(self.model, self.data, q)
        if not self._posture_set:
            self.posture.set_target(q)
            self._posture_set = True
        hand = conf.get_transform_frame_to_world(self.robot.hand_frame)
        r_d, rdot_d = target
        self.hand.set_target(self._target(hand, r_d, rdot_d, K_p, K_R))
        attempts: tuple[tuple[Degraded, list], ...] = (
            (None, self.barriers),
            ("relaxed", self.relaxed_barriers),
        )
        for how, barriers in attempts:
            try:
                v = self._solve(conf, barriers)
            except NoSolutionFound:
                self.failures += how is None
                continue
            self.last_degraded = how
            return v
        self.last_degraded = "stopped"
        lb, ub = self.dampers.box(q)
        return np.clip(np.zeros(self.robot.nq), lb, ub)

    def _solve(self, conf: pink.Configuration, barriers: list) -> np.ndarray:
        """pink's joint velocity [rad/s] under `barriers` (NoSolutionFound where none)."""
        v = pink.solve_ik(
            conf,
            [self.hand, self.posture],
            self.h_s,
            solver="proxqp",
            barriers=barriers,
            safety_break=False,
            eps_abs=PINK_EPS_ABS,
            eps_rel=0.0,
        )
        return np.asarray(v, float)
