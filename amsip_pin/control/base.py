"""The common form of the redundancy control laws (paper eqs 1, 7-9) and their registry.

Every law commands

    q'_d = J_n^+ (r'_d + K_p (r_d - r)) + (I - J_n^+ J_n) S l(t)

evaluated with the *measured* joint angles. With angular task axes (`kinematics.pose`) the
task term is J_n^+ (xi_d + K e): xi_d the desired twist (linear, then world angular
velocity rows), e the task error (p_d - p, e_R = log3(R_d R^T)), K = K_p on the position
rows and K_R on the angular rows (K_R = K_p unless given: 1/s on both, so a position error
and an angle error decay alike); the laws differ in the redundant term l(t)
(`ControlLaw.redundant_term`). `K_p = 0` reproduces the paper's literal eq (7); `S` is the
diagonal mask of the redundant joints used (eq 8). Each law declares what it needs: the
planner's imaginary manipulators (`uses_plan`), the estimator's predictions
(`uses_prediction`). A law returns a `HeldCommand`: l(t) and the period's measurement
error held over the step, which the plant evaluates at every integrator stage.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from .._checks import check_array, check_number
from .._registry import Registry
from ..avoidance.manipulability import damped_pinv
from ..exceptions import SettingError
from ..kinematics.ik import HandKinematics
from ..kinematics.pose import task_error

if TYPE_CHECKING:
    from ..avoidance.scene import Scene
    from ..kinematics.robot import Robot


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
    """q'_d(t, q) over one control period, with l(t) and the measurement error held.

    Args:
        l: The redundant term (n,) of the period.
        K_p: Hand feedback gain [1/s] (the position rows).
        mask: Diagonal of S (n,).
        hand: q -> (J_hand (m, n), r_hand (task_size,)) of a configuration.
        path: t -> (r_d, r'_d) [m, m/s] (task vectors and twists, `kinematics.pose`).
        measure: q -> the configuration as the controller measures it (q + the period's
            measurement error).
        K_R: Feedback gain of the angular rows [1/s] (None: K_p).
        task_axes: The robot's task axes (for a `hand` that is not a `HandKinematics`).
    """

    __slots__ = ("l", "K_p", "mask", "hand", "path", "measure", "K_R", "task_axes", "_path_at")

    def __init__(
        self,
        l: np.ndarray,
        K_p: float,
        mask: np.ndarray,
        hand: Callable,
        path: Callable,
        measure: Callable[[np.ndarray], np.ndarray],
        K_R: float | None = None,
        task_axes: tuple[int, ...] | None = None,
    ):
        self.l, self.K_p, self.mask = l, K_p, mask
        self.hand, self.path, self.measure = hand, path, measure
        self.K_R, self.task_axes = K_R, task_axes
        self._path_at: tuple = (None, None)  # (t, path(t)) of the last call

    def __call__(self, t: float, q: np.ndarray) -> np.ndarray:
        return self._velocity(t, q, self.l)

    def task(self, t: float, q: np.ndarray) -> np.ndarray:
        """The task part J^+ (r'_d + K e) of the command at (t, q): the law with l = 0 (the
        joint limits keep it and cut the null-space part first, `control.limits`)."""
        return self._velocity(t, q, np.zeros_like(self.l))

    def _velocity(self, t: float, q: np.ndarray, l: np.ndarray) -> np.ndarray:
        rd, rdot = self._path(t)
        if isinstance(self.hand, HandKinematics):  # the kinematics and the law in one call
            return self.hand.joint_velocity(self.measure(q), rd, rdot, l, self.K_p, self.mask,
                                            self.K_R)  # fmt: skip
        J, r = self.hand(self.measure(q))
        return joint_velocity(J, r, rd, rdot, l, self.K_p, self.mask, self.K_R, self.task_axes)

    def _path(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """path(t), read once for the RK4's two middle stages (at the same time)."""
        t_last, value = self._path_at
        if t != t_last:
            value = self.path(t)
            self._path_at = (t, value)
        return value


class ControlLaw(ABC):
    """Base of the redundancy control laws (module docstring).

    Args:
        K_p: Hand-position feedback gain [1/s] (>= 0).
        mask: Diagonal of S (n,), 0 or 1 per joint.
        weights: Preview weights k_i (p,), each >= 0, not all 0; normalised to sum 1.
        K_R: Hand-orientation feedback gain [1/s] (>= 0) of the angular task axes; None:
            the same as K_p.
    """

    #: Name in the registry (the `controller` setting).
    name: ClassVar[str] = ""
    #: Needs the planner's imaginary manipulators q~_d(t + i t~).
    uses_plan: ClassVar[bool] = False
    #: Needs the estimator's predictions q^(t + i t~).
    uses_prediction: ClassVar[bool] = False
    #: Keeps the link and joint velocity dampers itself (NEO, pink's barriers).
    uses_dampers: ClassVar[bool] = False
    #: The null-space gain K_v [1/s] of the laws that have one (None otherwise).
    K_v: float | None = None
    #: How the last period's QP ended (set by every `command` of the laws that solve one,
    #: NEO and pink): None (solved as posed, or no QP), "relaxed" (solved with the damper
    #: rows relaxed to "no approach") or "stopped" (q' = 0 in the joint box); as the safety
    #: layer degrades (`control.qp.solve_or_degrade`).
    degraded: str | None = None

    def __init__(self, K_p: float = 10.0, mask=None, weights=(1.0,), K_R: float | None = None):
        self.K_p = check_number("K_p", K_p, lo=0.0)
        self.K_R: float | None = None if K_R is None else check_number("K_R", K_R, lo=0.0)
        w = check_weights(weights)
        self.weights = tuple(w / w.sum())
        self.mask: tuple | None = None if mask is None else tuple(check_mask(mask))

    def reset(self) -> None:
        """Forget what the law carries from period to period (a new run); the laws with a
        warm-started solver or a remembered target override it."""
        return None

    def qp_stats(self) -> dict[str, int]:
        """The periods since `reset` whose QP was solved only relaxed and that stopped the
        arm (`degraded`): {"relaxed_periods": int, "stopped_periods": int}; zeros for the
        laws without a QP."""
        return {"relaxed_periods": 0, "stopped_periods": 0}

    @abstractmethod
    def redundant_term(self, q_meas: np.ndarray, q_tilde=None, q_pred=None) -> np.ndarray:
        """l(t) of the law, shape (n,), before the mask S."""

    def command(
        self,
        q_meas: np.ndarray,
        q_tilde,
        q_pred,
        hand: Callable,
        path: Callable,
        measure: Callable[[np.ndarray], np.ndarray],
        t: float = 0.0,
    ) -> Callable[[float, np.ndarray], np.ndarray]:
        """The joint-velocity law of this period (l(t) held over the step), a function of
        (stage time, stage state); `t` is the period's start [s] (laws that evaluate the path
        once per period read it)."""
        mask = np.ones(q_meas.shape[-1]) if self.mask is None else np.asarray(self.mask)
        return HeldCommand(
            self.redundant_term(q_meas, q_tilde, q_pred),
            self.K_p,
            mask,
            hand,
            path,
            measure,
            self.K_R,
            getattr(hand, "task_axes", None),
        )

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
    def from_settings(
        cls,
        s: Any,
        weights: np.ndarray,
        mask: np.ndarray,
        robot: Robot,
        scene: Scene | None,
    ) -> ControlLaw:
        """The law of the `ControllerSettings` `s`: `weights` (p,) as given (not yet
        normalised), `mask` (n,)."""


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
