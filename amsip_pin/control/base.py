"""The common form of the redundancy control laws (paper eqs 1, 7-9) and their registry.

Every law commands

    q'_d = J_n^+ (r'_d + K_p (r_d - r)) + (I - J_n^+ J_n) S l(t)

evaluated with the *measured* joint angles. With angular task axes (`kinematics.pose`) the
task term is J_n^+ (xi_d + K e): xi_d the desired twist (linear, then world angular
velocity rows), e the task error (p_d - p, e_R = log3(R_d R^T)), K = K_p on the position
rows and K_R on the angular rows (K_R = K_p unless given: 1/s on both, so a position error
and an angle error decay alike); the laws differ in the redundant term l(t)
(`NullSpaceLaw.redundant_term`). `K_p = 0` reproduces the paper's literal eq (7); `S` is the
diagonal mask of the redundant joints used (eq 8). Each law declares what it needs: the
planner's imaginary manipulators (`uses_plan`), the estimator's predictions
(`uses_prediction`), and reads them from the period's `Period` (`control.period`); the
whole-velocity laws (NEO, pink: `control.baselines.VelocityLaw`) read neither. A law
returns the period's `HeldCommand` (l(t) held, or a held velocity), which the plant
evaluates at every integrator stage.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import numpy as np
import pinocchio as pin

from .._checks import check_array, check_number
from .._registry import Registry
from ..avoidance.manipulability import damped_pinv
from ..exceptions import SettingError
from ..kinematics.ik import HandKinematics
from ..kinematics.pose import exp3, task_error, task_vector

if TYPE_CHECKING:
    from ..avoidance.scene import Scene
    from ..kinematics.robot import Robot
    from .limits import JointLimits
    from .period import Period


def check_weights(
    weights: object, shape: tuple = (-1,), expected: str = "(p,): one weight >= 0 per preview point"
) -> np.ndarray:
    """Preview weights k_i: each >= 0, not all 0 (SettingError naming the rule)."""
    w = check_array("weights", weights, shape, expected, setting=True)
    if w.size == 0 or np.any(w < 0) or w.sum() <= 0:
        raise SettingError(
            "weights",
            weights,
            "one weight >= 0 per preview point, not all 0 (they are normalised to sum 1)",
        )
    return w


def check_mask(mask: object, expected: str = "(n,): 0 or 1 per joint") -> np.ndarray:
    """The diagonal of S (eq 8): one 0 or 1 per joint (SettingError otherwise)."""
    s = check_array("mask", mask, (-1,), expected, setting=True, allow_bool=True)
    if s.size == 0 or not np.all((s == 0) | (s == 1)):
        raise SettingError("mask", mask, "one 0 or 1 per joint")
    return s


def task_feedback(
    r_d, r_hand, K_p: float, K_R: float | None = None, task_axes: tuple[int, ...] | None = None
) -> np.ndarray:
    """K e of the task term: K_p (r_d - r) for a position task; with angular `task_axes`
    (task vectors r_d, r_hand, `kinematics.pose`) K_p on the position rows of the task error
    and K_R (default K_p) on its angular rows."""
    if task_axes is None or max(task_axes) < 3:
        return K_p * (r_d - r_hand)
    e = task_error(task_axes, r_d, r_hand)
    n_pos = sum(a < 3 for a in task_axes)
    e[:n_pos] *= K_p
    e[n_pos:] *= K_p if K_R is None else K_R
    return e


def step_target(
    robot: Robot, hand: pin.SE3, r_d, rdot_d, K_p: float, K_R: float | None, h_s: float
) -> pin.SE3:
    """The hand pose one control period h_s ahead of `hand` under the task term xi_d + K e:
    r + h_s (r'_d + K_p (r_d - r)) on the linear task axes (the others held), and with
    angular task axes the rotation exp3(h_s (omega_d + K_R e_R)) R (the target of the peers'
    hand tasks, pink's and mink's: `pink_ik.PinkSolver.velocity`)."""
    pos, rot = list(robot.position_axes), list(robot.rotation_axes)
    target = hand.translation.copy()
    if not rot:
        r = target[pos]
        target[pos] = r + h_s * (rdot_d + K_p * (r_d - r))
        return pin.SE3(hand.rotation, target)
    x = task_vector(robot.task_axes, hand.translation, hand.rotation)
    xi = rdot_d + task_feedback(r_d, x, K_p, K_R, robot.task_axes)
    n_pos = len(pos)
    target[pos] = target[pos] + h_s * xi[:n_pos]
    omega = np.zeros(3)
    omega[rot] = xi[n_pos:]
    return pin.SE3(exp3(h_s * omega) @ hand.rotation, target)


def joint_velocity(
    J_hand, r_hand, r_d, rdot_d, l, K_p: float, mask, K_R: float | None = None, task_axes=None
) -> np.ndarray:
    """q'_d = J^+ (r'_d + K_p (r_d - r)) + (I - J^+ J) S l   (eq 1 with hand feedback);
    with angular `task_axes` J^+ (xi_d + K e) + (I - J^+ J) S l (`task_feedback`)."""
    J_pinv = damped_pinv(J_hand)
    task = J_pinv @ (rdot_d + task_feedback(r_d, r_hand, K_p, K_R, task_axes))
    Sl = np.asarray(mask) * l
    return task + Sl - J_pinv @ (J_hand @ Sl)


class HeldCommand:
    """The command of one control period as the plant evaluates it: (stage time [s],
    measured stage angles (n,)) -> q' (n,) [rad/s]. The one command type of every law, the
    safety layer and the joint limits, in one of two forms:

    - ``HeldCommand.hold(v)``: v held over the step (zero-order hold: the whole-velocity
      laws, NEO and pink, and the safety layer's output);
    - ``HeldCommand.null_space(l, ...)``: a null-space law with l(t) held, q'_d =
      J^+ (r'_d + K e) + (I - J^+ J) S l (eq 1) evaluated at each stage (the kinematic
      plant's RK4), its task part J^+ (r'_d + K e) kept for the limits;

    either within the joint limits (`within`, `control.limits`): the task part first, then
    acceleration and position. ``bound`` holds the limits that bound its last evaluation.
    """

    __slots__ = ("v", "l", "K_p", "K_R", "mask", "hand", "path", "limits", "v_prev",
                 "bound", "_path_at", "_task")  # fmt: skip

    def __init__(self, v: np.ndarray | None = None):
        self.v = v
        self.l: np.ndarray | None = None
        self.K_p = 0.0
        self.K_R: float | None = None
        self.mask: np.ndarray | None = None
        self.hand: HandKinematics | None = None
        self.path: Callable | None = None
        self.limits: JointLimits | None = None
        self.v_prev: np.ndarray | None = None
        self.bound = 0
        self._path_at: tuple = (None, None)  # (t, path(t)) of the last call
        self._task: np.ndarray | None = None

    @classmethod
    def hold(cls, v: np.ndarray) -> HeldCommand:
        """v [rad/s] held over the period."""
        return cls(v)

    @classmethod
    def null_space(
        cls,
        l: np.ndarray,
        K_p: float,
        mask: np.ndarray,
        hand: HandKinematics,
        path: Callable,
        K_R: float | None = None,
        target: tuple[np.ndarray, np.ndarray] | None = None,
        t: float | None = None,
    ) -> HeldCommand:
        """The null-space law with the redundant term `l` (n,) held.

        Args:
            l: The redundant term (n,) of the period.
            K_p: Hand feedback gain [1/s] (the position rows).
            mask: Diagonal of S (n,).
            hand: The hand's `HandKinematics` (the task term and the pseudo-inverse in one
                compiled call).
            path: t -> (r_d, r'_d) [m, m/s] (task vectors and twists, `kinematics.pose`).
            K_R: Feedback gain of the angular rows [1/s] (None: K_p).
            target, t: path(t) already read at t (the period's `Period.target`).
        """
        self = cls()
        self.l, self.K_p, self.K_R, self.mask = l, K_p, K_R, mask
        self.hand, self.path = hand, path
        if target is not None:
            self._path_at = (t, target)
        return self

    def within(self, limits: JointLimits | None, v_prev: np.ndarray | None) -> HeldCommand:
        """This command within the joint `limits` (None: as it is); `v_prev` is the last
        period's command (the acceleration limit's reference)."""
        self.limits, self.v_prev = limits, v_prev
        return self

    def __call__(self, t: float, q: np.ndarray) -> np.ndarray:
        v, task = self.parts(t, q)
        if self.limits is None:
            return v
        v, self.bound = self.limits.apply(np.asarray(v, float), q, self.v_prev, task)
        return v

    def parts(self, t: float, q: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(q', its task part) at (t, q) before the limits: the held velocity and None, or the
        null-space law's q'_d and J^+ (r'_d + K e), in one compiled call."""
        if self.l is None:
            assert self.v is not None  # the held form
            return self.v, None
        rd, rdot = self._path(t)
        if self._task is None:
            self._task = np.empty(q.shape[-1])
        task = self._task
        assert self.hand is not None and self.l is not None  # the null-space form
        v = self.hand.joint_velocity(q, rd, rdot, self.l, self.K_p, self.mask, self.K_R, task)
        return v, task

    def _path(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """path(t), read once for the RK4's two middle stages (at the same time)."""
        t_last, value = self._path_at
        if t != t_last:
            assert self.path is not None
            value = self.path(t)
            self._path_at = (t, value)
        return value


class ControlLaw(ABC):
    """Base of the control laws: one period's `Period` -> the period's `HeldCommand`
    (`command`). The null-space laws (`NullSpaceLaw`: eq 1 with the redundant term l(t)) and
    the whole-velocity laws (`control.baselines.VelocityLaw`: one QP per period) derive from
    it.

    Args:
        K_p: Hand-position feedback gain [1/s] (>= 0).
        K_R: Hand-orientation feedback gain [1/s] (>= 0) of the angular task axes; None:
            the same as K_p.
    """

    #: Name in the registry (the `controller` setting).
    name: ClassVar[str] = ""
    #: Needs the planner's imaginary manipulators q~_d(t + i t~) (`Period.q_tilde`).
    uses_plan: ClassVar[bool] = False
    #: Needs the estimator's predictions q^(t + i t~) (`Period.q_pred`).
    uses_prediction: ClassVar[bool] = False
    #: Keeps the link and joint velocity dampers itself (NEO, pink's barriers).
    uses_dampers: ClassVar[bool] = False
    #: The null-space gain K_v [1/s] of the laws that have one (None otherwise).
    K_v: float | None = None
    #: The preview weights k_i (normalised) of the laws that use the plan; (1.0,) for the
    #: others (one preview point, as the run's `resolved["weights"]` reports).
    weights: tuple[float, ...] = (1.0,)
    #: How the last period's QP ended (set by every `command` of the laws that solve one,
    #: NEO and pink): None (solved as posed, or no QP), "relaxed" (solved with the damper
    #: rows relaxed to "no approach") or "stopped" (q' = 0 in the joint box); as the safety
    #: layer degrades (`control.qp.solve_or_degrade`).
    degraded: str | None = None

    def __init__(self, K_p: float = 10.0, K_R: float | None = None):
        self.K_p = check_number("K_p", K_p, lo=0.0)
        self.K_R: float | None = None if K_R is None else check_number("K_R", K_R, lo=0.0)

    def reset(self) -> None:
        """Forget what the law carries from period to period (a new run); the laws with a
        warm-started solver or a remembered target override it."""
        return None

    def move_obstacles(self, t: float) -> None:
        """Place a moving scene's obstacles where they are at the period's time t (`ap.Moving`;
        the laws that keep the scene's geometry themselves override it)."""
        return None

    def qp_stats(self) -> dict[str, int]:
        """The periods since `reset` whose QP was solved only relaxed and that stopped the
        arm (`degraded`): {"relaxed_periods": int, "stopped_periods": int}; zeros for the
        laws without a QP."""
        return {"relaxed_periods": 0, "stopped_periods": 0}

    @abstractmethod
    def command(self, period: Period) -> HeldCommand:
        """The period's command, a `HeldCommand` the plant evaluates at each stage, from the
        period's `Period` (t, q_meas, and the plan and the prediction for the laws that
        declared them)."""

    @property
    def gain_R(self) -> float:
        """The angular rows' feedback gain in use [1/s]: K_R, or K_p when K_R is None."""
        return self.K_p if self.K_R is None else self.K_R

    # ----- construction from the controller's settings --------------------------------------
    # `s` is a `control.settings.ControllerSettings` (typed Any here: that module imports
    # this one; the laws' overrides name the type)
    @classmethod
    def check_settings(cls, s: Any, weights: np.ndarray) -> None:
        """Reject `ControllerSettings` this law cannot run with (called when the settings
        are made).

        The base accepts every setting; laws with constraints override it.
        """
        return None

    @classmethod
    @abstractmethod
    def from_settings(cls, s: Any, robot: Robot, scene: Scene | None) -> ControlLaw:
        """The law of the `ControllerSettings` `s` on `robot` in `scene` (each law reads
        its own settings: gains, the mask `resolve_mask(s.mask, robot)`, the weights)."""


_Law = TypeVar("_Law", bound="NullSpaceLaw")


class NullSpaceLaw(ControlLaw):
    """A law of the common form (paper eqs 1, 7-9; module docstring): q'_d = J^+ (r'_d +
    K e) + (I - J^+ J) S l(t), with the law's redundant term l(t) (`redundant_term`) held
    over the period.

    With a posture target q_p (`Period.q_posture`: the scenario's, e.g. a problem's goal
    configuration) and a posture gain k_q > 0 (`with_posture`), the redundant term gains a
    posture term, l(t) + k_q (q_p - q(t)): the null-space motion is also drawn toward q_p
    (a joint-space attractor; with J^+ J it moves only in the null space, so the hand task
    is unchanged). Without a target, or with k_q = 0, l(t) is the law's own, bit for bit.

    Args:
        K_p, K_R: as `ControlLaw`.
        mask: Diagonal of S (n,), 0 or 1 per joint (None: every joint).
    """

    #: The posture gain k_q [1/s] (0: no posture term; `with_posture`).
    posture_gain: float = 0.0

    def __init__(self, K_p: float = 10.0, mask=None, K_R: float | None = None):
        super().__init__(K_p, K_R)
        self.mask: tuple | None = None if mask is None else tuple(check_mask(mask))

    def with_posture(self: _Law, gain: float) -> _Law:
        """This law with the posture gain k_q = `gain` [1/s] (>= 0; class docstring)."""
        self.posture_gain = check_number("posture_gain", gain, lo=0.0)
        return self

    def posture_term(self, period: Period, l: np.ndarray) -> np.ndarray:
        """l(t) with the posture term k_q (q_p - q) added where the period has a target."""
        if self.posture_gain == 0.0 or period.q_posture is None:
            return l
        return l + self.posture_gain * (period.q_posture - period.q)

    @abstractmethod
    def redundant_term(self, period: Period) -> np.ndarray:
        """l(t) of the law, shape (n,), before the mask S."""

    def command(self, period: Period) -> HeldCommand:
        q = period.q
        mask = np.ones(q.shape[-1]) if self.mask is None else np.asarray(self.mask)
        l = self.posture_term(period, self.redundant_term(period))
        return HeldCommand.null_space(l, self.K_p, mask, period.hand,
                                      period.path, self.K_R, period.target, period.t)  # fmt: skip


#: The control laws by name (the `controller` setting).
LAWS: Registry[type[ControlLaw]] = Registry("controller")


def register_law(name: str) -> Callable[[type[ControlLaw]], type[ControlLaw]]:
    """Class decorator: make a `ControlLaw` available as controller `name`."""

    def add(cls: type[ControlLaw]) -> type[ControlLaw]:
        cls.name = name
        return LAWS.add(name, cls)

    return add


def law_names() -> tuple[str, ...]:
    """Every registered controller name, in registration order."""
    return LAWS.names()


def law_class(name: str) -> type[ControlLaw]:
    """The control law registered as `name` (SettingError listing the names)."""
    return LAWS[name]


def resolve_mask(mask: tuple[float, ...] | str | None, robot: Robot) -> np.ndarray:
    """The diagonal of S (eq 8) of a `mask` setting: None (all joints), 'auto'
    (`default_mask`) or one 0/1 per joint."""
    n = robot.nq
    if mask == "auto":
        return default_mask(robot)
    return check_array(
        "mask",
        np.ones(n) if mask is None else mask,
        (n,),
        f"({n},): 0 or 1 per joint, or 'auto'",
        setting=True,
        allow_bool=True,
    )


def default_mask(robot: Robot, samples: int = 50, seed: int = 7) -> np.ndarray:
    """Mask S of eq (8): every joint that moves the hand or a link point.

    A joint whose Jacobian columns vanish for the hand and every link point at all sampled
    configurations (the PA10's last roll W2, on whose axis the hand lies) changes nothing
    the task or AMSIP sees; the GA leaves it random, so it is excluded from l(t).
    """
    kin = robot.kinematics(robot.random_q(np.random.default_rng(seed), samples))
    cols = np.concatenate(
        [np.abs(kin.J_hand), np.abs(kin.J_links).reshape(samples, -1, robot.nq)], axis=1
    ).max(axis=(0, 1))
    return (cols > 1e-9).astype(float)
