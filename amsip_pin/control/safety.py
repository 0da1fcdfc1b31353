"""The safety layer: a QP that keeps the whole robot `d_safe` away from the scene and from
itself.

Each control period (``safety=True``) the law's joint velocity q'_d, evaluated at the
measured angles, is replaced by the solution of

    min_q'  1/2 |q' - q'_d|^2 + 1/2 w |J (q' - q'_d)|^2
    s.t.    n_ij^T (J_j - J_i) q' >= -xi (d_ij - d_s) / (d_i - d_s)   every pair, d_ij < d_i
            lb <= q' <= ub                                          joint dampers, limits

- **Hand task: soft, with a slack.** The second term is the hand task J q' + delta = J q'_d
  (J the task axes' rows of the hand's world-aligned Jacobian: its position, and its
  orientation with angular task axes, `kinematics.pose`) with its slack delta eliminated
  (cost w/2 |delta|^2, w = `HAND_TASK_WEIGHT` = 1e4 [s^2 per rad^2 / m^2]: 1 mm/s of hand
  error costs as much as 0.1 rad/s of joint motion, as does 1 mrad/s). When the
  dampers leave room, the hand task holds exactly; when a hand path runs into an obstacle the
  QP stays feasible and the hand yields (NEO's choice; a hard task would make the QP
  infeasible there).
- **Velocity dampers of the whole body** (Faverjon & Tournassoud; NEO's
  `link_collision_damper`), `BodyDampers`: one row per pair of the robot's collision geometry
  (`Robot.collision`, the URDF's ``<collision>``) with an obstacle, and per allowed self pair,
  within `d_influence` d_i (`amsip_pin.avoidance.body`). d_ij is coal's signed distance
  (negative inside), n_ij its unit normal from shape i to shape j and p_i, p_j its witness
  points; J_i, J_j are the translational Jacobians of the witness points as points of their
  bodies (the parent joint's Jacobian shifted to the point, LOCAL_WORLD_ALIGNED; an obstacle
  does not move). Pairs whose bounding spheres are d_i apart or more are not computed (broad
  phase). Below d_s a row asks for retreat, at most `RETREAT_SHARE` of what its joints' box
  allows; a row no joint moves (`ROW_MIN`) is dropped. The QP of the active rows is solved by
  DAQP (`ActiveRowsQP`). `Dampers` is the same on the paper's link capsules (one row per link
  segment and primitive, J = (1 - s) J_a + s J_b at the witness point a + s (b - a) of the
  segment's axis): neo's and pink's constraints, and the layer on request.
- **Joint dampers and velocity limits** as the QP's box (`JointDampers`): within
  `JOINT_INFLUENCE_RAD` of a limit, the approach speed is at most eta (rho - rho_s) / (rho_i -
  rho_s) (rho the distance to the limit, rho_s = `JOINT_SAFE_RAD`, eta = `JOINT_DAMPER_GAIN`);
  |q'| never exceeds the URDF's velocity limit (`DEFAULT_VELOCITY_LIMIT` where it gives none).
- **Where the QP has no solution** (rows in conflict) the rows are relaxed to "no approach"
  and solved again, and failing that the arm stops (`solve_or_degrade`): both keep every
  distance; the periods are counted (`SafetyStats.relaxed_periods`, `stopped_periods`). NEO
  and pink degrade alike (`ControlLaw.degraded`, `ControlLaw.qp_stats`).

**How the dampers survive the step.** The QP's output is held constant over the control
period h (a zero-order hold, as a robot's velocity interface does; the kinematic plant's RK4
of a constant velocity is exact), so q(t_k + tau) = q_k + tau q'. To first order in h a
pair's clearance then evolves as d(t_k + tau) = d_k + tau n^T J q' >= d_s + (1 - tau xi /
(d_i - d_s)) (d_k - d_s), which stays >= d_s for every tau <= h if xi h <= d_i - d_s:
SimSettings rejects a `damper_gain` beyond that. A pair outside d_i moves at most h v_max
closer before the next period; the joint dampers are linear in q, so the joint limits hold
exactly (q stays >= rho_s inside its limits) when eta h <= rho_i - rho_s and
v_max h <= rho_i - rho_s (checked at construction). What is left is the second-order
term h^2/2 d'' of the arm's curved motion (a point on a link turning at omega about an axis
r away accelerates by omega^2 r): about 0.5 mm at h = 0.03 s, omega = 1 rad/s, r = 1 m,
against d_s = 20 mm, and the witness jumping between faces; the end-of-step check
(`BodyDampers.check_step`) catches both: it computes the step's end exactly, on every pair
whose bound is below d_s, and halves the step until no pair ends below min(d_k, d_s). The
guarantee is for the configuration the controller measures: with joint-angle noise the true
clearance differs by the noise's effect.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .._checks import check_number
from ..exceptions import SettingError
from .dampers import (
    DAMPER_MARGIN,
    MAX_HALVINGS,
    RETREAT_SHARE,
    ROW_MIN,
    STEP_TOL_M,
    ArmKinematics,
    ArmState,
    BodyDampers,
    BodyState,
    Dampers,
    JointDampers,
    check_dampers,
)
from .limits import (
    DEFAULT_VELOCITY_LIMIT,
    JOINT_DAMPER_GAIN,
    JOINT_INFLUENCE_RAD,
    JOINT_SAFE_RAD,
    velocity_limits,
)
from .qp import (
    QP_ITER_LIMIT,
    QP_PRIMAL_TOL,
    ActiveRowsQP,
    Constraints,
    DamperQP,
    Degraded,
    DegradedPeriods,
    relaxed,
    solve_or_degrade,
    stop,
)

if TYPE_CHECKING:
    from ..avoidance.scene import Scene
    from ..kinematics.robot import Robot
    from .period import Period

#: Weight w of the hand task's slack (module docstring).
HAND_TASK_WEIGHT = 1e4


class SafetyStats(NamedTuple):
    """What the safety layer did over a run (`Run.resolved["safety"]`)."""

    periods: int
    qp_solves: int  # periods where q'_d violated a constraint and the QP ran
    active_periods: int  # periods with at least one damper row within d_influence
    shortened_periods: int  # periods whose step the exact end-of-step check shortened
    min_clearance_m: float | None  # smallest obstacle pair distance seen (None: no pair)
    max_hand_slack_m_s: float  # largest |J (q' - q'_d)|: how much the hand yielded
    min_self_clearance_m: float | None = None  # smallest self pair distance seen (computed)
    pairs: int = 0  # damper rows of the QP: obstacle pairs + self pairs
    mean_rows: float = 0.0  # active damper rows per period (pairs within d_influence)
    max_rows: int = 0
    mean_exact_pairs: float = 0.0  # pairs coal computed per period (after the broad phase)
    relaxed_periods: int = 0  # periods solved only with the rows relaxed (`solve_or_degrade`)
    stopped_periods: int = 0  # periods whose relaxed QP had no solution either: q' = 0

    def to_dict(self) -> dict:
        """JSON-safe (floats, ints, None)."""
        return {
            k: v if v is None else (float(v) if isinstance(v, float) else int(v))
            for k, v in self._asdict().items()
        }


class SafetyFilter:
    """The safety layer (module docstring): q'_d -> the closest safe q', held over h.

    Args:
        robot: The arm.
        scene: The scene (the target object included: the body keeps away from it too).
        dampers: The constraints: `BodyDampers` (the whole body, `from_settings`) or the link
            capsules' `Dampers`.
        hand_weight: w of the hand task's slack.
    """

    def __init__(
        self,
        robot: Robot,
        scene: Scene | None,
        dampers: BodyDampers | Dampers,
        hand_weight: float = HAND_TASK_WEIGHT,
    ):
        self.robot, self.scene, self.dampers = robot, scene, dampers
        self.hand_weight = check_number("hand_weight", hand_weight, lo=0.0)
        self.qp = ActiveRowsQP(robot.nq)
        self.ax = list(robot.task_axes)
        self._periods = self._solves = self._active = self._cut_periods = 0
        self._min = np.full(2, np.inf)  # obstacle pairs, self pairs
        self._max_slack = 0.0
        self._rows = self._max_rows = self._exact = 0
        self._degraded = DegradedPeriods()
        #: Wall time of every `filter` call [s] (kinematics, distances and the QP).
        self.filter_times: list[float] = []
        #: The constraints of the last filtered period (None before the first).
        self.last_constraints: Constraints | None = None

    @classmethod
    def from_settings(cls, s, robot: Robot, scene: Scene | None) -> SafetyFilter:
        """The whole-body filter of a run's settings (d_safe, d_influence, damper_gain, h_s)."""
        dampers = BodyDampers(robot, scene, s.d_safe, s.d_influence, s.damper_gain, s.h_s)
        return cls(robot, scene, dampers)

    def hessian(self, J: np.ndarray) -> np.ndarray:
        """H = I + w J^T J of the cost 1/2 |q' - q'_d|^2 + w/2 |J (q' - q'_d)|^2."""
        return np.eye(J.shape[1]) + self.hand_weight * (J.T @ J)

    def solve(
        self, q_meas: np.ndarray, qdot_d: np.ndarray, state=None
    ) -> tuple[np.ndarray, Constraints]:
        """The safe joint velocity of q'_d at q_meas, and the constraints it met; `state`:
        the dampers' state at q_meas when already measured (None: measured here).

        Where q'_d meets every constraint it is the QP's minimiser (cost 0) and is returned
        as is, without a solve.
        """
        if state is None:
            state = self.dampers.measure(q_meas)
        cons = self.dampers.constraints(state, q_meas)
        self._count(cons)
        if cons.satisfied_by(qdot_d):
            v = qdot_d
            self._degraded.record(None)
        else:
            v = self._solve_qp(self.hessian(state.J_hand6[self.ax]), qdot_d, cons)
            self._solves += 1
        v, cuts = self.dampers.check_step(q_meas, v, cons)
        self._cut_periods += cuts > 0
        if v is not qdot_d:
            J = state.J_hand6[self.ax]
            self._max_slack = max(self._max_slack, float(np.linalg.norm(J @ (v - qdot_d))))
        return v, cons

    @property
    def last_degraded(self) -> Degraded:
        """How the last period's QP ended: None (solved, or not needed), "relaxed" or
        "stopped" (`solve_or_degrade`)."""
        return self._degraded.last

    def _solve_qp(self, H: np.ndarray, qdot_d: np.ndarray, cons: Constraints) -> np.ndarray:
        """The QP's minimiser; where the solver finds none, relaxed rows and then a stop
        (`solve_or_degrade`), counted (`relaxed_periods`, `stopped_periods`)."""
        g = -H @ qdot_d
        v, how = solve_or_degrade(lambda c: self.qp.solve(H, g, c), cons)
        self._degraded.record(how)
        return v

    def _count(self, cons: Constraints) -> None:
        """The period's statistics: active rows, pairs computed, smallest distances."""
        self._periods += 1
        rows = int(np.count_nonzero(cons.active()))
        self._active += rows > 0
        self._rows += rows
        self._max_rows = max(self._max_rows, rows)
        exact = np.ones(cons.clearance.size, bool) if cons.exact is None else cons.exact
        self._exact += int(exact.sum())
        m = self.dampers.n_obstacle_rows
        for i, part in enumerate((slice(0, m), slice(m, None))):
            d = cons.clearance[part][exact[part]]
            if d.size:
                self._min[i] = min(self._min[i], float(d.min()))

    def filter(self, period: Period, qdot_d: np.ndarray) -> np.ndarray:
        """The period's safe q' [rad/s] of the law's q'_d at its measured angles, on the
        period's whole-body state (`Period.body`: measured once, shared with a law that
        keeps the same dampers); the `Controller` holds it over the step."""
        t0 = time.perf_counter()
        state = period.body(self.dampers)
        v, self.last_constraints = self.solve(period.q, np.asarray(qdot_d, float), state)
        self.filter_times.append(time.perf_counter() - t0)
        return v

    def move_obstacles(self, t: float) -> None:
        """A moving scene's obstacles where they are at the period's time t, with their
        velocities in the damper rows (`BodyDampers.move`; the link-capsule `Dampers` see a
        fixed scene only)."""
        if not isinstance(self.dampers, BodyDampers):
            raise SettingError(
                "scene", "a moving scene", "fixed obstacles with link-capsule Dampers"
            )
        self.dampers.move(t)

    def reset(self) -> None:
        """Forget the QP's warm start, the counters and the timings (a new run)."""
        self.qp.reset()
        self.qp.solve_times.clear()
        self._periods = self._solves = self._active = self._cut_periods = 0
        self._min = np.full(2, np.inf)
        self._max_slack = 0.0
        self._rows = self._max_rows = self._exact = 0
        self._degraded.reset()
        self.filter_times.clear()
        self.last_constraints = None

    def stats(self) -> SafetyStats:
        """What the filter did so far."""
        periods = max(self._periods, 1)
        lo, lo_self = (float(x) if np.isfinite(x) else None for x in self._min)
        return SafetyStats(
            self._periods,
            self._solves,
            self._active,
            self._cut_periods,
            lo,
            float(self._max_slack),
            lo_self,
            int(self.dampers.n_rows),
            self._rows / periods,
            self._max_rows,
            self._exact / periods,
            self._degraded.relaxed,
            self._degraded.stopped,
        )


__all__ = [
    "DEFAULT_VELOCITY_LIMIT",
    "HAND_TASK_WEIGHT",
    "JOINT_DAMPER_GAIN",
    "JOINT_INFLUENCE_RAD",
    "JOINT_SAFE_RAD",
    "DAMPER_MARGIN",
    "MAX_HALVINGS",
    "QP_ITER_LIMIT",
    "QP_PRIMAL_TOL",
    "RETREAT_SHARE",
    "ROW_MIN",
    "STEP_TOL_M",
    "ActiveRowsQP",
    "ArmKinematics",
    "ArmState",
    "BodyDampers",
    "BodyState",
    "Constraints",
    "DamperQP",
    "Dampers",
    "Degraded",
    "DegradedPeriods",
    "JointDampers",
    "SafetyFilter",
    "SafetyStats",
    "check_dampers",
    "relaxed",
    "solve_or_degrade",
    "stop",
    "velocity_limits",
]
