"""The safety layer's velocity dampers (`amsip_pin.control.safety`): of the whole body
(`BodyDampers`, coal's distances), of the paper's link capsules (`Dampers`) and of the joints
with the velocity limits (`JointDampers`, the QP's box); each gives the QP's `Constraints` of
a configuration and checks the held step's end."""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from .._checks import check_number
from ..avoidance.body import BodyDistances, Witnesses
from ..avoidance.witness import WitnessKernel
from ..exceptions import SettingError
from ..kinematics.linalg import jacobian6
from .limits import (
    JOINT_DAMPER_GAIN,
    JOINT_INFLUENCE_RAD,
    JOINT_SAFE_RAD,
    joint_box,
    velocity_limits,
)
from .qp import Constraints

if TYPE_CHECKING:
    from ..avoidance.scene import Scene
    from ..kinematics.robot import Robot

#: The damper rows aim at d_safe + this [m], so that the exact end-of-step check
#: (`Dampers.checked_step`, floor d_safe) leaves room for the arm's curvature.
DAMPER_MARGIN = 1e-4
#: A whole-body row below d_s asks for retreat at most this share of the fastest retreat
#: its joints' box allows (more would make the QP infeasible near a slow joint).
RETREAT_SHARE = 0.5
#: A whole-body row with no entry above this [m/rad] is dropped: no joint moves the pair
#: (0.1 mm/s at 1 rad/s; the end-of-step check still holds its distance).
ROW_MIN = 1e-4
#: The end-of-step check's allowance [m] for coal's GJK noise on curved shapes (~1e-9 m).
STEP_TOL_M = 1e-7
#: The most halvings of a step before it becomes 0.
MAX_HALVINGS = 10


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


class Dampers:
    """The velocity dampers of the links and joints and the velocity limits
    (`amsip_pin.control.safety`).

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

    @property
    def geometry_key(self) -> tuple:
        """What `measure` depends on: the robot's link capsules (`BodyDampers.geometry_key`)."""
        return (id(self.robot), "capsules")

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
    """The joint dampers and velocity limits (`amsip_pin.control.safety`): the QP's box.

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
    r_hand: np.ndarray | None = None  # (3,) the hand's position [m] (world)
    R_hand: np.ndarray | None = None  # (3, 3) the hand's rotation (world)
    drift: np.ndarray | None = None  # (A,) n^T v_o: d' = rows @ q' + drift (moving obstacles)


class BodyDampers:
    """The velocity dampers of the whole body, and the joint dampers and velocity limits.

    One row per pair of `amsip_pin.avoidance.body.BodyDistances`: every (robot geometry,
    obstacle) pair, then every allowed self pair (`Robot.collision`). A pair within
    d_influence gets the damper row n^T (J_p2 - J_p1) q' >= -xi (d - d_s) / (d_i - d_s)
    (`amsip_pin.control.safety`) from coal's witness points and normal, J_p the Jacobian of
    the witness point as a point of its body; the other rows are inactive. Pairs whose
    bounding spheres are d_influence apart or more are not computed (the broad phase). The
    end-of-step check (`check_step`) uses the same geometry, exactly where the bounds are
    below d_safe.

    With obstacles that move (`ap.Moving`, placed each period by `move`), an obstacle pair's
    clearance changes also by the obstacle's own velocity v_o: d' = n^T (J_p2 - J_p1) q' +
    n^T v_o, so its row asks n^T (J_p2 - J_p1) q' >= -xi (d - d_s) / (d_i - d_s) - n^T v_o
    (the design notes, "the safety layer's derivation"), and the end-of-step check places the
    obstacles where they are at t + h.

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
        self.body = BodyDistances(robot, None if scene is None else scene.at(0.0))
        #: the period's time and the obstacles' velocities (k, 3) [m/s] (`move`)
        self._t = 0.0
        self._v_obs: np.ndarray | None = None
        self._moving = [k for k, _ in scene.motions] if scene is not None else []
        self.n_rows, self.n_obstacle_rows = self.body.n_pairs, self.body.n_obstacle_pairs
        self._hand = robot.hand_frame_id
        #: pairs computed exactly by the last `measure` and the last step checks
        self.exact_pairs = 0
        self.checked_pairs = 0

    @property
    def geometry_key(self) -> tuple:
        """What `measure` depends on (the robot, the scene, d_influence): dampers with equal
        keys share one measurement per period (`control.period.Period.body`)."""
        return (id(self.robot), id(self.scene), self.d_influence)

    def move(self, t: float) -> None:
        """The obstacles of a scene that moves (`ap.Moving`) where they are at the period's
        time t, with their velocities (the rows' drift, `measure`); nothing for a fixed
        scene."""
        if self.scene is None or not self.scene.moving:
            return
        self._t = float(t)
        self.body.move(self.scene.at(self._t), self._moving)
        self._v_obs = self.scene.velocities(self._t)

    def _drift(self, w: Witnesses) -> np.ndarray | None:
        """n^T v_o of the witnessed pairs (0 for the self pairs): the obstacle's own share of
        d' (n from the robot's shape toward the obstacle, so an approaching obstacle has
        n^T v_o < 0)."""
        if self._v_obs is None:
            return None
        k = self.body.second[w.pairs] - self.body.n_robot
        out = np.zeros(len(w.pairs))
        obs = w.pairs < self.n_obstacle_rows
        out[obs] = np.einsum("ax,ax->a", w.n[obs], self._v_obs[k[obs]])
        return out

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
        oMh = pin.updateFramePlacement(body.model, body.data, self._hand)
        self.exact_pairs = int(pd.exact.sum())
        return BodyState(J_hand6, pd.d, pd.exact, w.pairs, rows[movable], w,
                         oMh.translation.copy(), oMh.rotation.copy(), self._drift(w))  # fmt: skip

    def constraints(self, state: BodyState, q: np.ndarray) -> Constraints:
        """The QP's constraints at q: rows in pair order, -inf beyond d_influence."""
        C = np.zeros((self.n_rows, self.robot.nq))
        l = np.full(self.n_rows, -np.inf)
        a = state.active
        C[a] = state.rows
        ds, di = self.d_safe + DAMPER_MARGIN, self.d_influence
        lb, ub = self.joints.box(q)
        la = (-self.damper_gain / (di - ds)) * (state.d[a] - ds)
        if state.drift is not None:  # rows q' + n^T v_o >= la (an obstacle that moves)
            la = la - state.drift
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
        moving = self._v_obs is not None
        if moving:  # the step's end: the obstacles where they are at t + h
            assert self.scene is not None
            self.body.move(self.scene.at(self._t + self.h_s), self._moving)
        alpha, checked, cuts = 1.0, 0, 0
        while cuts <= MAX_HALVINGS:
            self.body.update(q + alpha * self.h_s * v, jacobians=False)
            pd = self.body.distances(self.d_safe)
            checked += int(pd.exact.sum())
            if np.all(pd.d >= floor):
                self.checked_pairs = checked
                return alpha * v, cuts
            if moving:  # an obstacle that comes closer by itself: no worse than stopping
                moving = False
                self.body.update(q, jacobians=False)
                floor = np.minimum(floor, self.body.distances(self.d_safe).d - STEP_TOL_M)
                continue  # the same step against that floor
            alpha *= 0.5
            cuts += 1
        self.checked_pairs = checked
        return np.zeros_like(v), MAX_HALVINGS + 1


def check_dampers(
    d_safe: float, d_influence: float, damper_gain: float, h_s: float | None
) -> tuple[float, float, float]:
    """d_safe, d_influence, damper_gain validated (SettingError naming the rule); with a
    control period h_s also xi h_s <= d_influence - d_safe (`amsip_pin.control.safety`)."""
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


__all__ = [
    "DAMPER_MARGIN",
    "MAX_HALVINGS",
    "RETREAT_SHARE",
    "ROW_MIN",
    "STEP_TOL_M",
    "ArmKinematics",
    "ArmState",
    "BodyDampers",
    "BodyState",
    "Dampers",
    "JointDampers",
    "check_dampers",
]
