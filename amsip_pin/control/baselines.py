"""The field's redundancy-resolution baselines as controllers (registered by name):

park   l = k_m dm/dq                              Park et al.: the hand's manipulability
                                                  gradient in the null space (the peer of
                                                  the AMSIP `gradient` law)
neo    min 1/2 |q'|^2 - k_m J_m q' + w/2 |delta|^2   NEO (Haviland & Corke 2021): a QP with
       s.t. J q' + delta = xi_d + K e,              the manipulability Jacobian as linear
       the link and joint dampers, velocity limits  cost and a slack on the hand task
pink   pink's differential IK: a hand FrameTask (position; and orientation when the task has
       angular axes), a PostureTask, pink's configuration and velocity limits and pink's
       coal-based collision barrier on the whole body (the safety layer's pairs); as
       "pink-capsules" one pink barrier per link-capsule-primitive pair instead
       (optional extra: pip install amsip_pin[pink])
mink   mink's differential IK on MuJoCo's model of the URDF: the same hand and posture tasks,
       mink's configuration, velocity and collision-avoidance limits (the whole body's
       MuJoCo geoms against the scene's and themselves), daqp
       (optional extra: pip install amsip_pin[mink])

m = sqrt(det(J_n J_n^T)) is the hand's manipulability of `ap.manipulability` and J_m = dm/dq
its analytic gradient (`amsip_pin.kinematics.hessian`); J_n, the task term xi_d + K e and
the slack are those of the robot's task axes: the position, or the pose with angular task
axes (NEO's 6-D equality constraint on the end-effector twist; `kinematics.pose`). With the
same k_m, NEO without active constraints and with an infinite slack weight is Park's law
(its null-space motion is exactly k_m N J_m), so the two differ only in the dampers and the
slack.

`neo`, `pink` and `mink` command the whole joint velocity once per period (a QP), held over the
control period like the safety layer's output (`VelocityLaw`); `neo` keeps the safety
layer's dampers itself and `pink` barriers on the same pairs (`uses_dampers`), so with
``safety=True`` the filter rarely changes its output. A period whose QP has no solution
degrades as the safety layer's does: the damper rows relaxed to "no approach", failing that
q' = 0 in the joint box (`control.qp.solve_or_degrade`); `degraded` says how the last
period ended and `qp_stats()` counts them since `reset`.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable
from typing import TYPE_CHECKING, cast

import numpy as np

from .._checks import check_number
from ..exceptions import SettingError
from ..kinematics.hessian import hand_jacobian6, manipulability_jacobian_from
from ..kinematics.mujoco_model import require_mujoco
from ..kinematics.pose import task_vector
from .base import ControlLaw, HeldCommand, check_mask, register_law, resolve_mask, task_feedback
from .dampers import BodyDampers, Dampers
from .laws import AmsipGradient
from .qp import DamperQP, Degraded, DegradedPeriods, solve_or_degrade
from .safety import HAND_TASK_WEIGHT

if TYPE_CHECKING:
    from ..avoidance.scene import Scene
    from ..kinematics.robot import Robot
    from .period import Period
    from .settings import ControllerSettings

#: Weight of pink's posture task relative to its hand task [cost / rad vs cost / m]. At 1e-3
#: the QP is so flat in the null space that pink's velocities chatter between the limits when
#: two barriers are active, and proxqp reports false infeasibility (measured on `straight`).
PINK_POSTURE_COST = 1e-2
#: How the "mink" peer is installed.
MINK_EXTRA = "pip install amsip_pin[mink]"


def manipulability_gradient(robot: Robot) -> Callable[[np.ndarray], np.ndarray]:
    """q (n,) -> dm/dq (n,) of the hand position manipulability (its own workspace)."""
    data = robot.model.createData()

    def grad(q: np.ndarray) -> np.ndarray:
        return manipulability_jacobian_from(hand_jacobian6(robot, q, data), robot.task_axes)[1]

    return grad


@register_law("park")
class ManipulabilityGradient(AmsipGradient):
    """Park et al.'s law: l = k_m dm/dq, the hand manipulability gradient projected in the
    null space of the hand Jacobian (the form of `AmsipGradient`, with dm/dq in closed form
    instead of the AMSIP gradient; `gradient_gain` holds k_m)."""

    @classmethod
    def from_settings(cls, s: ControllerSettings, robot, scene) -> ManipulabilityGradient:
        mask = resolve_mask(s.mask, robot)
        law = cls(manipulability_gradient(robot), s.manipulability_gain, s.K_p, mask, s.K_R)
        return law.with_posture(s.posture_gain)


class VelocityLaw(ControlLaw):
    """A law that computes the whole joint velocity once per period (a QP), held over the
    step (`HeldCommand.hold`); it reads the period's time, measured angles and hand target,
    neither the plan nor the prediction. `velocity` records how the period's QP ended
    (`_record`)."""

    def __init__(self, K_p: float = 10.0, K_R: float | None = None):
        super().__init__(K_p, K_R)
        self._degraded_periods = DegradedPeriods()

    def reset(self) -> None:
        """No degraded period counted."""
        self._degraded_periods.reset()
        self.degraded = None

    def qp_stats(self) -> dict[str, int]:
        return self._degraded_periods.stats()

    def _record(self, how: Degraded) -> None:
        """The period's QP ended as `how` (`degraded`, counted)."""
        self.degraded = how
        self._degraded_periods.record(how)

    @abstractmethod
    def velocity(self, period: Period) -> np.ndarray:
        """The joint velocity [rad/s] of the period, at its measured angles."""

    def command(self, period: Period) -> HeldCommand:
        return HeldCommand.hold(self.velocity(period))


@register_law("neo")
class Neo(VelocityLaw):
    """NEO (Haviland & Corke 2021) on the hand task: the position, or the pose with angular
    task axes (module docstring).

    The slack delta is eliminated: the cost 1/2 |q'|^2 - k_m (S J_m) q' + w/2 |J q' - nu|^2,
    nu = r'_d + K_p (r_d - r) (xi_d + K e with angular task axes: `control.task_feedback`),
    under the safety layer's dampers on the whole body (`BodyDampers`: every pair of the
    URDF's collision geometry and the scene, and the allowed self pairs) and its joint
    dampers and velocity limits, solved by proxsuite, warm-started. With the safety layer on,
    the two read one whole-body state per period (`Period.body`).

    Args:
        robot: The arm.
        dampers: The constraints (the run's d_safe, d_influence, damper_gain).
        manipulability_gain: k_m (>= 0).
        K_p, K_R: as `ControlLaw`.
        mask: Diagonal of S (n,), 0 or 1 per joint, masking J_m (None: every joint).
        hand_weight: w of the hand task's slack.
    """

    uses_dampers = True

    def __init__(
        self,
        robot: Robot,
        dampers: BodyDampers,
        manipulability_gain: float = 5.0,
        K_p: float = 10.0,
        mask=None,
        hand_weight: float = HAND_TASK_WEIGHT,
        K_R: float | None = None,
    ):
        super().__init__(K_p, K_R)
        self.mask: tuple | None = None if mask is None else tuple(check_mask(mask))
        self.robot, self.dampers = robot, dampers
        self.manipulability_gain = check_number("manipulability_gain", manipulability_gain, lo=0)
        self.hand_weight = check_number("hand_weight", hand_weight, lo=0.0, lo_open=True)
        self.qp = DamperQP(robot.nq, dampers.n_rows)
        self.ax = list(robot.task_axes)

    def move_obstacles(self, t: float) -> None:
        self.dampers.move(t)

    def objective(self, period: Period):
        """(H, g, the arm's state) of the period's QP 1/2 x^T H x + g^T x."""
        state = period.body(self.dampers)
        r_d, rdot_d = period.target
        r_hand = cast(np.ndarray, state.r_hand)  # BodyDampers.measure always gives both
        if self.robot.rotation_axes:
            J = state.J_hand6[self.ax]
            x = task_vector(self.robot.task_axes, r_hand, cast(np.ndarray, state.R_hand))
            nu = rdot_d + task_feedback(r_d, x, self.K_p, self.K_R, self.robot.task_axes)
        else:
            J, r = state.J_hand6[:3][self.ax], r_hand[self.ax]
            nu = rdot_d + self.K_p * (r_d - r)
        _, J_m = manipulability_jacobian_from(state.J_hand6, self.ax)
        S = np.ones(self.robot.nq) if self.mask is None else np.asarray(self.mask)
        H = np.eye(self.robot.nq) + self.hand_weight * (J.T @ J)
        g = -(self.manipulability_gain * S * J_m + self.hand_weight * (J.T @ nu))
        return H, g, state

    def reset(self) -> None:
        """Forget the QP's warm start and the degraded periods."""
        super().reset()
        self.qp.reset()

    def velocity(self, period: Period) -> np.ndarray:
        """The QP's minimiser (the unconstrained one where it meets the constraints); where
        proxsuite finds none, relaxed rows, then a stop (`solve_or_degrade`); the step
        shortened by the exact end-of-step check (`BodyDampers.check_step`)."""
        q_meas = period.q
        H, g, state = self.objective(period)
        cons = self.dampers.constraints(state, q_meas)
        free = np.linalg.solve(H, -g)
        if cons.satisfied_by(free):
            v, how = free, None
        else:
            v, how = solve_or_degrade(lambda c: self.qp.solve(H, g, c), cons)
        self._record(how)
        return self.dampers.check_step(q_meas, v, cons)[0]

    @classmethod
    def from_settings(cls, s: ControllerSettings, robot, scene) -> Neo:
        dampers = BodyDampers(robot, scene, s.d_safe, s.d_influence, s.damper_gain, s.h_s)
        mask = resolve_mask(s.mask, robot)
        return cls(robot, dampers, s.manipulability_gain, s.K_p, mask, K_R=s.K_R)


def require_pink(name: str = "pink") -> None:
    """SettingError unless pink (PyPI `pin-pink`) can be imported (`name`: the controller)."""
    try:
        import pink  # noqa: F401
    except ImportError as exc:
        raise SettingError(
            "controller",
            name,
            f"an installed controller: {name!r} needs pink's differential IK, "
            f"pip install amsip_pin[pink] (or pip install pin-pink); import failed: {exc}",
        ) from None


class SolverLaw(VelocityLaw):
    """A peer library's differential IK as a law: its solver (`pink_ik.PinkSolver`,
    `mink_ik.MinkSolver`) holds the tasks, the limits, the collision geometry and the QP;
    each period it gets the measured angles, the hand target and the posture target
    (`Period.q_posture`, None without one), and a moving scene's time (`move_obstacles`).

    Args:
        solver: The solver.
        K_p, K_R: as `ControlLaw`.
    """

    uses_dampers = True

    def __init__(self, solver, K_p: float = 10.0, K_R=None):
        super().__init__(K_p, K_R)
        self.solver = solver

    def reset(self) -> None:
        """The posture target is taken again from the next period; no degraded period
        counted."""
        super().reset()
        self.solver.reset()

    def move_obstacles(self, t: float) -> None:
        self.solver.move(t)

    def velocity(self, period: Period) -> np.ndarray:
        v = self.solver.velocity(period.q, period.target, self.K_p, self.gain_R,
                                 period.q_posture)  # fmt: skip
        self._record(self.solver.last_degraded)
        return v


@register_law("pink")
class PinkIK(SolverLaw):
    """pink's differential IK as the ecosystem's reference (`amsip_pin.control.pink_ik`).

    Tasks: the hand position (a `FrameTask` with no orientation cost) aiming at
    r + h (r'_d + K_p (r_d - r)), the same hand velocity as every law (with angular task
    axes also the orientation, cost 1 per rad as 1 per m, aiming at exp3(h (omega_d + K_R
    e_R)) R; `pink_ik.PinkSolver`), and a `PostureTask` toward the period's posture target
    (`Period.q_posture`, the scenario's), or without one the run's first configuration
    (cost `PINK_POSTURE_COST`); pink's configuration and velocity limits; and pink's
    coal-based collision barrier on the whole body (`pink_ik.BodyClearanceBarrier`, a
    `SelfCollisionBarrier`): every pair of the safety layer's dampers, the URDF's collision
    geometry against the scene and the SRDF's allowed self pairs, h(q) = d(q) - d_safe with
    gain damper_gain / (d_influence - d_safe), every pair at every period (pink's barrier
    has no influence distance). `PinkCapsules` ("pink-capsules") is the same on the paper's
    link capsules. Runs on a copy of the robot's model (pink adds attributes to the model
    it is given). S is not used. A period where pink's QP finds no solution (proxqp:
    infeasible) is solved again with the barriers relaxed to "no approach", failing that
    commands q' = 0 in the joint box (`degraded`, `qp_stats`; `PinkSolver.velocity`).

    Args:
        solver: The `pink_ik.PinkSolver`.
        K_p, K_R: as `ControlLaw`.
    """

    @classmethod
    def check_settings(cls, s: ControllerSettings, weights: np.ndarray) -> None:
        require_pink(cls.name)

    @classmethod
    def from_settings(cls, s: ControllerSettings, robot, scene: Scene | None) -> PinkIK:
        require_pink(cls.name)
        from .pink_ik import BodyClearanceBarrier, PinkSolver

        dampers = BodyDampers(robot, scene, s.d_safe, s.d_influence, s.damper_gain, s.h_s)
        barrier = BodyClearanceBarrier(dampers) if dampers.n_rows else None
        solver = PinkSolver(robot, barrier, dampers.joints, s.h_s, PINK_POSTURE_COST)
        return cls(solver, s.K_p, s.K_R)


@register_law("pink-capsules")
class PinkCapsules(PinkIK):
    """`PinkIK` with one pink `Barrier` per link-capsule-primitive pair of the paper's link
    capsules (`pink_ik.LinkClearanceBarrier`: the rows of the safety layer's `Dampers`),
    h(q) = d(q) - d_safe with gain damper_gain / (d_influence - d_safe), instead of the
    whole-body collision barrier; no self pairs. pink's built-in barriers,
    `PositionBarrier` and `BodySphericalBarrier`, bound frame positions and frame-to-frame
    distances, not a link's distance to a box or a capsule."""

    @classmethod
    def from_settings(cls, s: ControllerSettings, robot, scene: Scene | None) -> PinkCapsules:
        require_pink(cls.name)
        from .pink_ik import LinkClearanceBarrier, PinkSolver

        dampers = Dampers(robot, scene, s.d_safe, s.d_influence, s.damper_gain, s.h_s)
        barrier = LinkClearanceBarrier(robot, dampers) if dampers.n_rows else None
        solver = PinkSolver(robot, barrier, dampers.joints, s.h_s, PINK_POSTURE_COST)
        return cls(solver, s.K_p, s.K_R)


def require_mink() -> None:
    """SettingError unless mink (PyPI `mink`) and MuJoCo can be imported."""
    try:
        import mink  # noqa: F401
    except ImportError as exc:
        raise SettingError(
            "controller",
            "mink",
            "an installed controller: 'mink' needs mink's differential IK, "
            f"{MINK_EXTRA} (or pip install mink); import failed: {exc}",
        ) from None
    require_mujoco("controller", "mink", MINK_EXTRA)


@register_law("mink")
class MinkIK(SolverLaw):
    """mink's differential IK (`amsip_pin.control.mink_ik`), the MuJoCo peer of `PinkIK`.

    mink's `Configuration` on the kinematics layer's MuJoCo model of the URDF and the scene
    (`kinematics.mujoco_model.build_model`, with a site at the hand frame), updated to the
    measured angles each period. Tasks: a `FrameTask` on the hand site aiming at pink's
    target (`control.base.step_target`: r + h (r'_d + K_p (r_d - r)), and with angular
    task axes the orientation, cost 1 per rad as 1 per m), and a `PostureTask` (cost
    `PINK_POSTURE_COST`) toward the period's `q_posture` (the scenario's, where the period
    carries one), else the run's first configuration. Limits: mink's `ConfigurationLimit`
    (the URDF's joint ranges), `VelocityLimit` (`control.limits.velocity_limits`) and a
    `CollisionAvoidanceLimit` on every moving robot geom against every scene geom and on
    the robot's self pairs that the collision model allows (`kinematics.collision`: the
    SRDF's), keeping d_safe, active below d_influence, a pair closing at most
    h damper_gain (d - d_safe) / (d_influence - d_safe) per period (the safety layer's
    damper). Solved by daqp (`solve_ik`). S is not used.

    The whole-body geometry is MuJoCo's import of the URDF's collision elements: primitives
    exact, meshes as MuJoCo's convex hulls, so mink sees the hulls, not coal's meshes
    (coal's hulls, `kinematics.collision`, are qhull's of the same meshes). The Panda's
    finger joints, which the Robot locks, are fixed joints in that model: mink's q is the
    Robot's (mapped through `MujocoModel.qpos`). A period whose QP has no solution is
    solved again with the collision rows relaxed to "no approach", failing that commands
    q' = 0 (`degraded`, `qp_stats`; `mink_ik.MinkSolver.velocity`). The controller's joint
    limits bound the command as every law's.

    Args:
        solver: The `mink_ik.MinkSolver`.
        K_p, K_R: as `ControlLaw`.
    """

    @classmethod
    def check_settings(cls, s: ControllerSettings, weights: np.ndarray) -> None:
        require_mink()

    @classmethod
    def from_settings(cls, s: ControllerSettings, robot, scene: Scene | None) -> MinkIK:
        require_mink()
        from .mink_ik import MinkSolver

        solver = MinkSolver(
            robot, scene, s.h_s, PINK_POSTURE_COST, s.d_safe, s.d_influence, s.damper_gain
        )
        return cls(solver, s.K_p, s.K_R)


__all__ = [
    "MINK_EXTRA",
    "PINK_POSTURE_COST",
    "ManipulabilityGradient",
    "MinkIK",
    "Neo",
    "PinkCapsules",
    "PinkIK",
    "SolverLaw",
    "VelocityLaw",
    "manipulability_gradient",
    "require_mink",
    "require_pink",
]
