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
from collections.abc import Callable
from typing import TYPE_CHECKING, Literal, NamedTuple

import numpy as np
import pinocchio as pin

from .._checks import check_number
from ..avoidance.body import BodyDistances, Witnesses
from ..avoidance.witness import WitnessKernel
from ..exceptions import SafetyError, SettingError
from ..kinematics.linalg import jacobian6
from .limits import (
    DEFAULT_VELOCITY_LIMIT,
    JOINT_DAMPER_GAIN,
    JOINT_INFLUENCE_RAD,
    JOINT_SAFE_RAD,
    joint_box,
    velocity_limits,
)

if TYPE_CHECKING:
    from ..avoidance.scene import Scene
    from ..kinematics.robot import Robot

#: Weight w of the hand task's slack (module docstring).
HAND_TASK_WEIGHT = 1e4
#: The damper rows aim at d_safe + this [m], so that the exact end-of-step check
#: (`Dampers.checked_step`, floor d_safe) leaves room for the arm's curvature.
DAMPER_MARGIN = 1e-4
#: A whole-body row below d_s asks for retreat at most this share of the fastest retreat
#: its joints' box allows (more would make the QP infeasible near a slow joint).
RETREAT_SHARE = 0.5
#: The safety filter's QP (DAQP): iteration limit, primal tolerance [m/s or rad/s], and the
#: bound that stands for "no upper bound".
QP_ITER_LIMIT = 1000
QP_PRIMAL_TOL = 1e-9
DAQP_INF = 1e30
#: A whole-body row with no entry above this [m/rad] is dropped: no joint moves the pair
#: (0.1 mm/s at 1 rad/s; the end-of-step check still holds its distance).
ROW_MIN = 1e-4
#: The end-of-step check's allowance [m] for coal's GJK noise on curved shapes (~1e-9 m).
STEP_TOL_M = 1e-7
#: The most halvings of a step before it becomes 0.
MAX_HALVINGS = 10
#: The QP solver's absolute tolerance.
QP_EPS_ABS = 1e-9


#: How a period's QP degraded where it had no solution (`solve_or_degrade`): solved with
#: the damper rows relaxed to "no approach", or the arm stopped; None: solved as posed.
Degraded = Literal["relaxed", "stopped"] | None


class HeldVelocity:
    """A joint velocity q' [rad/s] held constant over one control period (zero-order hold):
    the plant's command for every integrator stage."""

    __slots__ = ("v",)

    def __init__(self, v: np.ndarray):
        self.v = v

    def __call__(self, t: float, q: np.ndarray) -> np.ndarray:
        return self.v


class ArmState(NamedTuple):
    """The kinematics of one configuration that the dampers and NEO read."""

    J_hand6: np.ndarray  # (6, n) hand Jacobian, LOCAL_WORLD_ALIGNED [J_v; J_w]
    r_hand: np.ndarray  # (3,) hand position, world [m]
    seg_a: np.ndarray  # (k, 3) segment starts [m]
    seg_b: np.ndarray  # (k, 3) segment ends [m]
    J_a: np.ndarray  # (k, 3, n) translational Jacobians of the segment starts
    J_b: np.ndarray  # (k, 3, n) ... of the segment ends
    R_hand: np.ndarray | None = None  # (3, 3) hand rotation, world


class ArmKinematics:
    """One Pinocchio pass per configuration: hand and segment-end Jacobians (owns its
    `pin.Data` workspace)."""

    def __init__(self, robot: Robot):
        self.robot, self.model, self.data = robot, robot.model, robot.model.createData()
        self.start_ids = [robot.frame_id(s.start) for s in robot.segments]
        self.end_ids = [robot.frame_id(s.end) for s in robot.segments]

    def __call__(self, q: np.ndarray) -> ArmState:
        model, data, ref = self.model, self.data, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)

        def jac(fid: int) -> np.ndarray:
            return jacobian6(pin.getFrameJacobian(model, data, fid, ref), model.nv)[:3]

        hid = self.robot.hand_frame_id
        return ArmState(
            jacobian6(pin.getFrameJacobian(model, data, hid, ref), model.nv),
            data.oMf[hid].translation.copy(),
            np.array([data.oMf[f].translation for f in self.start_ids]),
            np.array([data.oMf[f].translation for f in self.end_ids]),
            np.array([jac(f) for f in self.start_ids]),
            np.array([jac(f) for f in self.end_ids]),
            data.oMf[hid].rotation.copy(),
        )

    def segments(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The segment ends (k, 3), (k, 3) [m] at q (forward kinematics only)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        oMf = self.data.oMf
        return (
            np.array([oMf[f].translation for f in self.start_ids]),
            np.array([oMf[f].translation for f in self.end_ids]),
        )


class Constraints(NamedTuple):
    """The QP's constraints of one configuration: C q' >= l (rows; -inf when inactive) and
    lb <= q' <= ub, with the pairs' clearances."""

    C: np.ndarray  # (R, n), R = segments x primitives
    l: np.ndarray  # (R,) [m/s]
    lb: np.ndarray  # (n,) [rad/s]
    ub: np.ndarray  # (n,) [rad/s]
    clearance: np.ndarray  # (R,) signed clearance of each pair [m]
    exact: np.ndarray | None = None  # (R,) bool: computed (else a lower bound); None: all

    def active(self) -> np.ndarray:
        """The rows of the pairs within the influence distance."""
        return np.isfinite(self.l)

    def satisfied_by(self, v: np.ndarray, tol: float = 0.0) -> bool:
        """Whether q' = v meets every constraint (to `tol`)."""
        act = self.active()
        rows_ok = bool(np.all(self.C[act] @ v >= self.l[act] - tol))
        return rows_ok and bool(np.all(v >= self.lb - tol) and np.all(v <= self.ub + tol))


class Dampers:
    """The velocity dampers of the links and joints and the velocity limits (module docstring).

    Args:
        robot: The arm (its segments, joint and velocity limits).
        scene: The primitives to keep away from (None or empty: only the joint constraints).
        d_safe: d_s [m] (>= 0), the clearance kept.
        d_influence: d_i [m] (> d_safe), where a pair's damper starts acting.
        damper_gain: xi [m/s] (> 0), the approach speed allowed at d_i.
        h_s: The control period [s] over which the command is held (checks the gains).
    """

    def __init__(
        self,
        robot: Robot,
        scene: Scene | None,
        d_safe: float = 0.02,
        d_influence: float = 0.15,
        damper_gain: float = 1.0,
        h_s: float = 0.03,
    ):
        self.d_safe, self.d_influence, self.damper_gain = check_dampers(
            d_safe, d_influence, damper_gain, h_s
        )
        self.robot, self.scene, self.h_s = robot, scene, h_s
        self.radii = np.array([s.radius for s in robot.segments])
        self.n_primitives = 0 if scene is None else len(scene.primitives)
        self.n_rows = robot.n_links * self.n_primitives
        self.witness = WitnessKernel(scene) if scene is not None and self.n_rows else None
        self.n_obstacle_rows = self.n_rows
        self.joints = JointDampers(robot, h_s)
        self.v_max, self.lower, self.upper = self.joints.v_max, robot.lower, robot.upper
        self._kinematics: ArmKinematics | None = None

    def measure(self, q: np.ndarray) -> ArmState:
        """The `ArmState` at q (the safety filter's entry point)."""
        if self._kinematics is None:
            self._kinematics = ArmKinematics(self.robot)
        return self._kinematics(q)

    def check_step(self, q: np.ndarray, v: np.ndarray, cons: Constraints) -> tuple[np.ndarray, int]:
        """`checked_step` with this object's own kinematics."""
        if self._kinematics is None:
            self._kinematics = ArmKinematics(self.robot)
        return self.checked_step(self._kinematics, q, v, cons)

    def constraints(self, state: ArmState, q: np.ndarray) -> Constraints:
        """The QP's constraints at configuration q (its `ArmState`)."""
        C, l, clearance = self.rows(state)
        lb, ub = self.box(q)
        return Constraints(C, l, lb, ub, clearance)

    def rows(self, state: ArmState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(C (R, n), l (R,), clearance (R,)) of the link dampers, pairs in segment-major
        order; l = -inf for pairs beyond d_influence."""
        n = self.robot.nq
        if self.witness is None:
            return np.zeros((0, n)), np.zeros(0), np.zeros(0)
        w = self.witness(state.seg_a, state.seg_b)  # (k, N)
        clearance = w.d - self.radii[:, None]
        s = w.s[..., None, None]  # (k, N, 1, 1)
        J_w = (1.0 - s) * state.J_a[:, None] + s * state.J_b[:, None]  # (k, N, 3, n)
        C = np.einsum("kjx,kjxn->kjn", w.n, J_w).reshape(self.n_rows, n)
        d = clearance.reshape(self.n_rows)
        ds, di = self.d_safe + DAMPER_MARGIN, self.d_influence
        l = np.where(d < di, -self.damper_gain * (d - ds) / (di - ds), -np.inf)
        return C, l, d

    def clearances(self, seg_a: np.ndarray, seg_b: np.ndarray) -> np.ndarray:
        """The signed clearance of every pair (R,) [m] (segment-major) of segments (k, 3)."""
        if self.witness is None:
            return np.zeros(0)
        w = self.witness(seg_a, seg_b)
        return (w.d - self.radii[:, None]).reshape(self.n_rows)

    def checked_step(
        self, kinematics: ArmKinematics, q: np.ndarray, v: np.ndarray, cons: Constraints
    ) -> tuple[np.ndarray, int]:
        """v, shortened where the held step q + h v would end a pair below min(d_k, d_s).

        Below d_s the floor is d_k itself, so clearances never creep down; the rows aim at
        d_s + `DAMPER_MARGIN`, so below that their first-order rate is positive and a short
        enough step always passes (no dead lock at d_s).

        The dampers are linear in q'; a witness that jumps (a segment nearly parallel to a
        box face, two primitives close together) or a fast turn can end a step nearer than
        they predict. The step's end is checked with the exact distances; v is halved up to
        `MAX_HALVINGS` times, then 0 (which keeps every clearance). Returns (v, halvings).
        """
        if self.n_rows == 0 or not np.any(cons.active()):
            return v, 0
        floor = np.minimum(cons.clearance, self.d_safe)  # never below d_s, nor below d_k
        alpha = 1.0
        for cuts in range(MAX_HALVINGS + 1):
            if np.all(self.clearances(*kinematics.segments(q + alpha * self.h_s * v)) >= floor):
                return alpha * v, cuts
            alpha *= 0.5
        return np.zeros_like(v), MAX_HALVINGS + 1

    def box(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lb, ub) [rad/s]: the velocity limits tightened by the joint dampers."""
        return self.joints.box(q)


class JointDampers:
    """The joint dampers and velocity limits (module docstring): the QP's box.

    Args:
        robot: The arm (its joint and velocity limits).
        h_s: The control period [s]; one held step at the velocity limit (or at the damper
            gain) must not cross the dampers' band (`SettingError` otherwise).
    """

    def __init__(self, robot: Robot, h_s: float):
        self.v_max = velocity_limits(robot)
        self.lower, self.upper = robot.lower, robot.upper
        span = JOINT_INFLUENCE_RAD - JOINT_SAFE_RAD
        worst = float(np.max(self.v_max)) * h_s
        if worst > span or JOINT_DAMPER_GAIN * h_s > span:
            raise SettingError(
                "h_s",
                h_s,
                f"<= {span / max(float(np.max(self.v_max)), JOINT_DAMPER_GAIN):.4g} s for the "
                f"safety layer on {robot.name}: one held step at the velocity limit must not "
                f"cross the joint dampers' {span} rad band",
            )

    def box(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lb, ub) [rad/s]: the velocity limits tightened by the joint dampers (`joint_box`)."""
        return joint_box(q, self.lower, self.upper, self.v_max)


class BodyState(NamedTuple):
    """One configuration as the whole-body dampers see it (`BodyDampers.measure`)."""

    J_hand6: np.ndarray  # (6, n) hand Jacobian, LOCAL_WORLD_ALIGNED [J_v; J_w]
    d: np.ndarray  # (R,) every pair's distance [m]: exact where exact, else a lower bound
    exact: np.ndarray  # (R,) bool: computed by coal (bound below d_influence)
    active: np.ndarray  # (A,) the pairs within d_influence
    rows: np.ndarray  # (A, n) their rates: d' = rows @ q'
    witnesses: Witnesses  # their witness points and normals


class BodyDampers:
    """The velocity dampers of the whole body, and the joint dampers and velocity limits.

    One row per pair of `amsip_pin.avoidance.body.BodyDistances`: every (robot geometry,
    obstacle) pair, then every allowed self pair (`Robot.collision`). A pair within
    d_influence gets the damper row n^T (J_p2 - J_p1) q' >= -xi (d - d_s) / (d_i - d_s)
    (module docstring) from coal's witness points and normal, J_p the Jacobian of the witness
    point as a point of its body; the other rows are inactive. Pairs whose bounding spheres
    are d_influence apart or more are not computed (the broad phase). The end-of-step check
    (`check_step`) uses the same geometry, exactly where the bounds are below d_safe.

    Args: as `Dampers`.
    """

    def __init__(
        self,
        robot: Robot,
        scene: Scene | None,
        d_safe: float = 0.02,
        d_influence: float = 0.15,
        damper_gain: float = 1.0,
        h_s: float = 0.03,
    ):
        self.d_safe, self.d_influence, self.damper_gain = check_dampers(
            d_safe, d_influence, damper_gain, h_s
        )
        self.robot, self.scene, self.h_s = robot, scene, h_s
        self.joints = JointDampers(robot, h_s)
        self.body = BodyDistances(robot, scene)
        self.n_rows, self.n_obstacle_rows = self.body.n_pairs, self.body.n_obstacle_pairs
        self._hand = robot.hand_frame_id
        #: pairs computed exactly by the last `measure` and the last step checks
        self.exact_pairs = 0
        self.checked_pairs = 0

    def measure(self, q: np.ndarray) -> BodyState:
        """Kinematics, distances (broad phase, then coal), witnesses and rows at q."""
        body = self.body
        body.update(q)
        pd = body.distances(self.d_influence)
        w = body.witnesses(np.flatnonzero(pd.d < self.d_influence))
        rows = body.rates(w)
        # a pair no joint can move (the base, a body spinning about its own axis) has a zero
        # row: its distance stays what it is, and a row 0 >= l > 0 would be infeasible
        movable = np.abs(rows).max(axis=1, initial=0.0) > ROW_MIN
        w = Witnesses(*(x[movable] for x in w))
        ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        J_hand6 = pin.getFrameJacobian(body.model, body.data, self._hand, ref)
        self.exact_pairs = int(pd.exact.sum())
        return BodyState(J_hand6, pd.d, pd.exact, w.pairs, rows[movable], w)

    def constraints(self, state: BodyState, q: np.ndarray) -> Constraints:
        """The QP's constraints at q: rows in pair order, -inf beyond d_influence."""
        C = np.zeros((self.n_rows, self.robot.nq))
        l = np.full(self.n_rows, -np.inf)
        a = state.active
        C[a] = state.rows
        ds, di = self.d_safe + DAMPER_MARGIN, self.d_influence
        lb, ub = self.joints.box(q)
        la = (-self.damper_gain / (di - ds)) * (state.d[a] - ds)
        retreat = la > 0
        if np.any(retreat):  # below d_s: at most a share of what the box allows
            rows = state.rows[retreat]
            reach = np.sum(np.maximum(rows * lb, rows * ub), axis=1)
            la[retreat] = np.minimum(la[retreat], RETREAT_SHARE * reach)
        l[a] = la
        return Constraints(C, l, lb, ub, state.d, state.exact)

    def check_step(self, q: np.ndarray, v: np.ndarray, cons: Constraints) -> tuple[np.ndarray, int]:
        """v, shortened where the held step q + h v would end a pair below min(d_k, d_s)
        (`Dampers.checked_step`), checked with coal on every pair whose bound at the step's
        end is below d_s (the others are above every floor). Returns (v, halvings)."""
        if self.n_rows == 0 or not np.any(cons.active()):
            return v, 0
        floor = np.minimum(cons.clearance, self.d_safe) - STEP_TOL_M
        alpha, checked = 1.0, 0
        for cuts in range(MAX_HALVINGS + 1):
            self.body.update(q + alpha * self.h_s * v, jacobians=False)
            pd = self.body.distances(self.d_safe)
            checked += int(pd.exact.sum())
            if np.all(pd.d >= floor):
                self.checked_pairs = checked
                return alpha * v, cuts
            alpha *= 0.5
        self.checked_pairs = checked
        return np.zeros_like(v), MAX_HALVINGS + 1


def check_dampers(
    d_safe: float, d_influence: float, damper_gain: float, h_s: float | None
) -> tuple[float, float, float]:
    """d_safe, d_influence, damper_gain validated (SettingError naming the rule); with a
    control period h_s also xi h_s <= d_influence - d_safe (module docstring)."""
    ds = check_number("d_safe", d_safe, lo=0.0)
    di = check_number("d_influence", d_influence, lo=0.0, lo_open=True)
    if ds >= di:
        raise SettingError("d_safe", d_safe, f"0 <= d_safe < d_influence = {di} m")
    xi = check_number("damper_gain", damper_gain, lo=0.0, lo_open=True)
    if h_s is not None and xi * h_s > di - ds:
        raise SettingError(
            "damper_gain",
            damper_gain,
            f"0 < damper_gain <= (d_influence - d_safe) / h_s = {(di - ds) / h_s:.4g} m/s, so "
            "that one held control period cannot cross d_safe",
        )
    return ds, di, xi


class DamperQP:
    """A dense proxsuite QP of fixed dimensions, warm-started from period to period:
    min 1/2 x^T H x + g^T x s.t. C x >= l, lb <= x <= ub.

    Args:
        n: Number of variables (joints).
        n_rows: Number of damper rows.
    """

    def __init__(self, n: int, n_rows: int):
        from proxsuite import proxqp

        self._proxqp = proxqp
        self.n, self.n_rows = n, n_rows
        self._upper = np.full(n_rows, np.inf)
        #: Wall time of every solve [s].
        self.solve_times: list[float] = []
        self.reset()

    def reset(self) -> None:
        """A fresh solver: no warm start, as at construction (the timings are kept)."""
        self.qp = self._proxqp.dense.QP(self.n, 0, self.n_rows, True)
        self.qp.settings.eps_abs = QP_EPS_ABS
        self.qp.settings.eps_rel = 0.0
        self.qp.settings.verbose = False
        self._initialised = False

    def solve(self, H: np.ndarray, g: np.ndarray, cons: Constraints) -> np.ndarray:
        """The minimiser (SafetyError when the solver finds none)."""
        t0 = time.perf_counter()
        C = cons.C if self.n_rows else None
        l = cons.l if self.n_rows else None
        u = self._upper if self.n_rows else None
        guess = self._proxqp.InitialGuess
        if not self._initialised:
            # a warm start before any result segfaults proxsuite 0.8: the first solve is cold
            self.qp.settings.initial_guess = guess.NO_INITIAL_GUESS
            self.qp.init(H, g, None, None, C, l, u, cons.lb, cons.ub)
            self.qp.solve()
            self.qp.settings.initial_guess = guess.WARM_START_WITH_PREVIOUS_RESULT
            self._initialised = True
        else:
            self.qp.update(H, g, None, None, C, l, u, cons.lb, cons.ub)
            self.qp.solve()
        self.solve_times.append(time.perf_counter() - t0)
        status = self.qp.results.info.status
        x = np.array(self.qp.results.x)
        if status != self._proxqp.QPSolverOutput.PROXQP_SOLVED or not np.all(np.isfinite(x)):
            self._initialised = False  # start the next period cold
            act = cons.active()
            raise SafetyError(
                f"the safety QP found no joint velocity ({status.name}): "
                f"{int(act.sum())} active link dampers, smallest clearance "
                f"{float(np.min(cons.clearance, initial=np.inf)) * 1000:.1f} mm; the dampers "
                "and the joint limits conflict here (lower damper_gain or d_influence, or "
                "start the arm farther from the obstacles)"
            )
        return x


def relaxed(cons: Constraints) -> Constraints:
    """The constraints with every damper row relaxed to "no approach": C q' >= min(l, 0)
    (a pair below d_safe need not retreat, none may come closer)."""
    return cons._replace(l=np.minimum(cons.l, 0.0))


def stop(cons: Constraints) -> np.ndarray:
    """q' = 0 clipped into the joint box [lb, ub] (the joint dampers may ask for motion off
    a limit): it keeps every clearance to first order."""
    return np.clip(np.zeros_like(cons.lb), cons.lb, cons.ub)


def solve_or_degrade(
    solve: Callable[[Constraints], np.ndarray], cons: Constraints
) -> tuple[np.ndarray, Degraded]:
    """(q', how) of a period's QP `solve` (SafetyError when it finds no solution) under
    `cons`: the minimiser (how None); where there is none (rows of pairs below d_safe that
    ask for more retreat than the joints give, or rows in conflict, or the solver's
    iteration limit) the minimiser under the `relaxed` rows ("relaxed"); failing that the
    arm stops (`stop`, "stopped"). Each keeps every clearance."""
    try:
        return solve(cons), None
    except SafetyError:
        pass
    try:
        return solve(relaxed(cons)), "relaxed"
    except SafetyError:
        return stop(cons), "stopped"


class DegradedPeriods:
    """How the last period's QP ended (`last`, a `Degraded`) and the periods since `reset`
    whose QP was solved only relaxed (`relaxed`) or stopped the arm (`stopped`)."""

    def __init__(self) -> None:
        self.last: Degraded = None
        self.relaxed = self.stopped = 0

    def reset(self) -> None:
        """No period yet."""
        self.last, self.relaxed, self.stopped = None, 0, 0

    def record(self, how: Degraded) -> None:
        """Count one period that ended as `how`."""
        self.last = how
        self.relaxed += how == "relaxed"
        self.stopped += how == "stopped"

    def stats(self) -> dict[str, int]:
        """{"relaxed_periods": int, "stopped_periods": int} since `reset`."""
        return {"relaxed_periods": self.relaxed, "stopped_periods": self.stopped}


class ActiveRowsQP:
    """The safety filter's QP on its active rows, solved by DAQP (a dual active-set solver
    for small dense QPs):

        min 1/2 x^T H x + g^T x   s.t.   C_a x >= l_a,   lb <= x <= ub

    with C_a, l_a the rows within d_influence. The whole body has ~10^2 pairs of which ~20
    are active near an obstacle: on the Panda's random scenes DAQP solves these QPs far
    faster than proxsuite's dense solver (its setup, and a warm start from the previous
    period's multipliers that can take hundreds of iterations once the active set changes;
    the times: docs/design/measurements.md); the solutions agree to 5e-12.

    Args:
        n: Number of variables (joints).
    """

    def __init__(self, n: int):
        import daqp

        self._solve, self.n = daqp.solve, n
        self._sense = {0: np.zeros(n, dtype=np.intc)}
        #: Wall time of every solve [s].
        self.solve_times: list[float] = []

    def reset(self) -> None:
        """Nothing to forget: DAQP solves every period from scratch (no warm start)."""
        return None

    def solve(self, H: np.ndarray, g: np.ndarray, cons: Constraints) -> np.ndarray:
        """The minimiser (SafetyError when the solver finds none)."""
        t0 = time.perf_counter()
        act = cons.active()
        rows = int(act.sum())
        if rows not in self._sense:
            self._sense[rows] = np.zeros(self.n + rows, dtype=np.intc)
        upper = np.concatenate([cons.ub, np.full(rows, DAQP_INF)])
        lower = np.concatenate([cons.lb, cons.l[act]])
        C = np.ascontiguousarray(cons.C[act]) if rows else np.zeros((0, self.n))
        x, _, flag, _ = self._solve(
            np.ascontiguousarray(H, float),
            np.array(g, float),
            C,
            upper,
            lower,
            self._sense[rows],
            primal_tol=QP_PRIMAL_TOL,
            iter_limit=QP_ITER_LIMIT,
        )
        self.solve_times.append(time.perf_counter() - t0)
        x = np.asarray(x, float)
        if flag != 1 or not np.all(np.isfinite(x)):
            raise SafetyError(
                f"the safety QP found no joint velocity (DAQP exit flag {flag}): {rows} active "
                "damper rows, smallest clearance "
                f"{float(np.min(cons.clearance, initial=np.inf)) * 1000:.1f} mm"
            )
        return x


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

    def solve(self, q_meas: np.ndarray, qdot_d: np.ndarray) -> tuple[np.ndarray, Constraints]:
        """The safe joint velocity of q'_d at q_meas, and the constraints it met.

        Where q'_d meets every constraint it is the QP's minimiser (cost 0) and is returned
        as is, without a solve.
        """
        state = self.dampers.measure(q_meas)
        cons = self.dampers.constraints(state, q_meas)  # type: ignore[arg-type]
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

    def filter(self, q_meas: np.ndarray, qdot_d: np.ndarray) -> HeldVelocity:
        """The plant's command of this period: the safe q', held over the step."""
        t0 = time.perf_counter()
        v, self.last_constraints = self.solve(q_meas, np.asarray(qdot_d, float))
        self.filter_times.append(time.perf_counter() - t0)
        return HeldVelocity(v)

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
    "HeldVelocity",
    "JointDampers",
    "SafetyFilter",
    "SafetyStats",
    "check_dampers",
    "relaxed",
    "solve_or_degrade",
    "stop",
    "velocity_limits",
]
