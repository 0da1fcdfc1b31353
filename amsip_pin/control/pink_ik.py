"""The "pink" baselines' solver: pink's differential IK (PyPI `pin-pink`, imported as `pink`).

Two barriers keep the arm d_safe away: `BodyClearanceBarrier`, pink's coal-based collision
barrier over the whole body (the ``pink`` controller), and `LinkClearanceBarrier`, one
barrier per link capsule and scene primitive (``pink-capsules``). Imported only by
`PinkIK.from_settings`, after `require_pink` checked that pink is there.
"""

from __future__ import annotations

import numpy as np
import pink
import pinocchio as pin
from pink.barriers import Barrier, SelfCollisionBarrier
from pink.exceptions import NoSolutionFound
from pink.limits import Limit
from pink.tasks import FrameTask, PostureTask

from ..exceptions import ControllerStateError, SettingError
from ..kinematics.robot import Robot
from .base import step_target
from .dampers import ROW_MIN, ArmKinematics, BodyDampers, Dampers, JointDampers
from .qp import Degraded

#: proxqp tolerance of pink's QP (qpsolvers' default for proxqp, 1e-3, is coarse for a
#: step of Delta q = h q' ~ 0.03 rad).
PINK_EPS_ABS = 1e-9


class BodyClearanceBarrier(SelfCollisionBarrier):
    """pink's coal-based collision barrier (`pink.barriers.SelfCollisionBarrier`) on the
    whole body: h_k(q) = d_k(q) - d_safe of every pair of the safety layer's dampers
    (`BodyDampers`: every (robot geometry, obstacle) pair of the URDF's collision model and
    the scene, then the SRDF's allowed self pairs; `amsip_pin.avoidance.body`), with
    dh_k/dq = n_k^T (J_p2 - J_p1), and pink keeps dh/dq q' >= -gain h.

    The geometry is one pinocchio `GeometryModel`, the robot's collision model plus the
    scene's primitives fixed to the world, whose ``collisionPairs`` are those pairs;
    pink's `Configuration` holds it (`collision_model`, `collision_data`) and computes
    every pair's coal distance when it is built, with the safety layer's GJK and EPA
    tolerances and signed distances. Three departures from pink's own evaluation, where it
    would not match the safety layer's rows:

    - every pair is a row, in pair order (pink keeps the ``dim`` closest, in
      ``np.argpartition``'s order: with ``dim`` = every pair the same rows, permuted);
    - the rows use coal's normal (pink's normalises p1 - p2, which flips inside an overlap
      and is zeroed where ``np.allclose(p1, p2)``: within ~5 um of contact at 0.5 m from
      the origin); a failed EPA depth (-DBL_MAX) is recomputed (`BodyDistances`);
    - a pair no joint moves (its row below `ROW_MIN`, e.g. the base link and an obstacle)
      has its row set to 0 and h clamped at 0: a row 0 >= -gain h would make the QP
      infeasible below d_safe (the safety layer drops such rows).

    pink's barrier has no influence distance: every pair is computed by coal and is a
    row of the QP at every period, however far (the safety layer's broad phase skips pairs
    d_influence apart and more). A pair at distance d may approach at up to
    gain (d - d_safe), which binds only near d_safe (gain = damper_gain / (d_influence -
    d_safe): the damper's rate at d_influence is damper_gain, as the safety layer's); the
    cost is coal's distance of every pair (pink's `Configuration` also runs coal's
    collision test on each) and a larger QP.

    Args:
        dampers: The whole-body dampers (their geometry, d_safe, d_influence, damper_gain).
    """

    def __init__(self, dampers: BodyDampers):
        body = dampers.body
        if body.collision.floating:
            raise SettingError(
                "controller",
                "pink",
                f"a robot whose collision geometry is on its joints: {dampers.robot.name}'s "
                "fallback capsules float between frames, which pink's Configuration does "
                "not place; 'pink-capsules' keeps its link capsules",
            )
        gain = dampers.damper_gain / (dampers.d_influence - dampers.d_safe)  # [1/s]
        super().__init__(body.n_pairs, gain=gain, safe_displacement_gain=0.0, d_min=dampers.d_safe)
        self.dampers, self.body = dampers, body
        #: What pink's `Configuration` is given (`PinkSolver.configuration`).
        self.collision_model, self.collision_data = body.geometry, body.gdata
        self._q: np.ndarray | None = None
        self._rows: tuple[np.ndarray, np.ndarray] = (np.zeros((0, body.model.nv)), np.zeros(0))
        self._fixed = np.zeros(0, bool)

    def distances(self, configuration) -> np.ndarray:
        """(P,) every pair's signed distance [m] at the configuration, in pair order."""
        return self._at(configuration)[1]

    def _at(self, configuration) -> tuple[np.ndarray, np.ndarray]:
        """(dd/dq (P, n), d (P,)) of the configuration, read once per q."""
        q = configuration.q
        if self._q is None or not np.array_equal(self._q, q):
            if configuration.collision_data is not self.collision_data:
                raise ControllerStateError(
                    "BodyClearanceBarrier reads the distances of a pink Configuration built "
                    "with its collision_model and collision_data (PinkSolver.configuration)"
                )
            d = self.body.pass_distances()
            w = self.body.witnesses(np.arange(self.body.n_pairs))
            rows = self.body.rates(w, configuration.data.J)
            fixed = np.abs(rows).max(axis=1, initial=0.0) <= ROW_MIN
            rows[fixed] = 0.0  # exactly, as the safety layer drops them (~1e-17 otherwise)
            self._q, self._rows, self._fixed = np.array(q), (rows, d), fixed
        return self._rows

    def compute_barrier(self, configuration) -> np.ndarray:
        d = self._at(configuration)[1]
        h = d - self.d_min
        return np.where(self._fixed, np.maximum(h, 0.0), h)

    def compute_jacobian(self, configuration) -> np.ndarray:
        return self._at(configuration)[0]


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
    """A `BodyClearanceBarrier` or `LinkClearanceBarrier` relaxed to "no approach":
    h(q) = max(d_ij - d_safe, 0), so a pair below d_safe need not retreat and none may come
    closer (the safety layer's relaxed rows, `control.qp.relaxed`). Shares the barrier's
    rows (its own cache: pink caches a barrier's values by q)."""

    def __init__(self, barrier: BodyClearanceBarrier | LinkClearanceBarrier):
        super().__init__(dim=barrier.dim, gain=barrier.gain, safe_displacement_gain=0.0)
        self.barrier = barrier

    def compute_barrier(self, configuration) -> np.ndarray:
        return np.maximum(self.barrier.compute_barrier(configuration), 0.0)

    def compute_jacobian(self, configuration) -> np.ndarray:
        return self.barrier.compute_jacobian(configuration)


class JointDamperLimit(Limit):
    """The package's joint dampers and velocity limits as a pink limit: lb(q) <= q' <= ub(q)
    (`JointDampers.box`), as G dq <= h with dq = h_s q'. pink's own configuration limit stops
    a joint only at its limit; the controller's joint limits (`control.limits`) slow it from
    0.3 rad before, and would otherwise rescale pink's command after pink kept its barrier."""

    def __init__(self, joints: JointDampers):
        self.joints = joints

    def compute_qp_inequalities(self, configuration, dt: float) -> tuple[np.ndarray, np.ndarray]:
        lb, ub = self.joints.box(np.asarray(configuration.q, float))
        n = lb.size
        return np.vstack([np.eye(n), -np.eye(n)]), np.concatenate([ub * dt, -lb * dt])


class PinkSolver:
    """One pink IK step per control period (see `PinkIK`).

    Args:
        robot: The arm (a copy of its model goes to pink).
        barrier: The clearance barrier (None: none, e.g. link capsules and no scene).
        joints: The joint dampers and velocity limits (the box of a stopped period).
        h_s: The control period [s] (pink's dt).
        posture_cost: The posture task's cost [cost / rad].
    """

    def __init__(
        self,
        robot: Robot,
        barrier: BodyClearanceBarrier | LinkClearanceBarrier | None,
        joints: JointDampers,
        h_s: float,
        posture_cost: float,
    ):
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
        self.joints = joints
        self.joint_limit = JointDamperLimit(joints)
        self.barriers = [] if barrier is None else [barrier]
        self.relaxed_barriers = [RelaxedBarrier(b) for b in self.barriers]
        #: pink's `Configuration` collision arguments (the whole-body barrier's geometry)
        self._collision = {}
        if isinstance(barrier, BodyClearanceBarrier):
            self._collision = dict(
                collision_model=barrier.collision_model, collision_data=barrier.collision_data
            )
        self.ax = list(robot.task_axes)
        self._posture_set = False
        #: Periods where pink's QP as posed found no solution (relaxed or stopped).
        self.failures = 0
        #: How the last period's QP ended: None, "relaxed" or "stopped".
        self.last_degraded: Degraded = None

    def move(self, t: float) -> None:
        """A moving scene's obstacles where they are at t, in the whole-body barrier's
        geometry (pink's `Configuration` places them at its next update; the link-capsule
        barrier sees a fixed scene)."""
        for b in self.barriers:
            if isinstance(b, BodyClearanceBarrier):
                b.dampers.move(t)

    def _target(self, hand: pin.SE3, r_d, rdot_d, K_p: float, K_R: float | None) -> pin.SE3:
        return step_target(self.robot, hand, r_d, rdot_d, K_p, K_R, self.h_s)

    def configuration(self, q: np.ndarray) -> pink.Configuration:
        """pink's `Configuration` at q (within the joint limits), with the whole-body
        barrier's geometry where there is one (its coal distances computed)."""
        return pink.Configuration(self.model, self.data, q, **self._collision)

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
        q_posture: np.ndarray | None = None,
    ) -> np.ndarray:
        """pink's joint velocity [rad/s] at the measured angles for the period whose hand
        target is `target` = (r_d, r'_d).

        The hand target is one period ahead: r + h (r'_d + K_p (r_d - r)) on the linear task
        axes (the others held), and with angular task axes the rotation exp3(h (omega_d +
        K_R e_R)) R, e_R = log3(R_d R^T) on the angular axes (0 on the others: they are held
        too, pink's orientation cost being on all three axes of the hand frame). The
        posture task aims at `q_posture` (the scenario's null-space posture), or where it
        is None at the run's first measurement.

        Where pink finds no solution (proxqp reports the problem infeasible: its barriers,
        limits and velocity limits conflict, or a false detection on this flat QP) it is
        solved again with the `RelaxedBarrier`s; failing that the arm stops (q' = 0 in the
        joint dampers' box); `last_degraded` says which, `failures` counts both."""
        q = np.clip(q_meas, self.robot.lower, self.robot.upper)  # pink refuses q off limits
        conf = self.configuration(q)
        if q_posture is not None:
            self.posture.set_target(np.asarray(q_posture, float))
            self._posture_set = True
        elif not self._posture_set:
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
        lb, ub = self.joints.box(q)
        return np.clip(np.zeros(self.robot.nq), lb, ub)

    def _solve(self, conf: pink.Configuration, barriers: list) -> np.ndarray:
        """pink's joint velocity [rad/s] under `barriers` (NoSolutionFound where none)."""
        v = pink.solve_ik(
            conf,
            [self.hand, self.posture],
            self.h_s,
            solver="proxqp",
            limits=[conf.model.configuration_limit, self.joint_limit],
            barriers=barriers,
            safety_break=False,
            eps_abs=PINK_EPS_ABS,
            eps_rel=0.0,
        )
        return np.asarray(v, float)
