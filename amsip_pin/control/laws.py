"""The control laws, one class each (registered by their `controller` names):

none           l = 0
multi-preview  l = K_v (sum_i k_i q~_d(t_i*) - q(t))          eq (7), (8); sum k_i = 1
predictive     l = K_v sum_i k_i (q~_d(t_i*) - q^(t_i*))       eq (9)
gradient       l = k_g grad_q AMSIP(q)                         (local baseline, no GA)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, cast

import numpy as np

from .._checks import check_number
from ..exceptions import SettingError
from .base import NullSpaceLaw, check_weights, register_law, resolve_mask
from .stability import default_gain, gain_limit, loop_radius

if TYPE_CHECKING:
    from ..avoidance.scene import Scene
    from ..kinematics.robot import Robot
    from .period import Period
    from .settings import ControllerSettings

#: K_v [1/s] of multi-preview when none is given.
DEFAULT_K_V = 2.0


@register_law("none")
class NoRedundancy(NullSpaceLaw):
    """The plain pseudo-inverse: l = 0 (the baseline without configuration control)."""

    def redundant_term(self, period: Period) -> np.ndarray:
        return np.zeros_like(period.q)

    @classmethod
    def from_settings(cls, s: ControllerSettings, robot, scene) -> NoRedundancy:
        law = cls(K_p=s.K_p, mask=resolve_mask(s.mask, robot), K_R=s.K_R)
        return law.with_posture(s.posture_gain)


@register_law("multi-preview")
class MultiPreview(NullSpaceLaw):
    """Multi-Preview control, eqs (7)-(8): l = K_v (sum_i k_i q~_d(t_i*) - q(t)).

    Args:
        K_p: Hand-position feedback gain [1/s] (>= 0).
        K_v: Null-space gain [1/s] (>= 0).
        mask: Diagonal of S (n,), 0 or 1 per joint (None: every joint).
        weights: Preview weights k_i (p,), each >= 0, not all 0; normalised to sum 1.
        K_R: Hand-orientation feedback gain [1/s] (None: K_p).
    """

    uses_plan = True

    def __init__(
        self,
        K_p: float = 10.0,
        K_v: float = DEFAULT_K_V,
        mask=None,
        weights=(1.0,),
        K_R: float | None = None,
    ):
        super().__init__(K_p, mask, K_R)
        self.K_v = check_number("K_v", K_v, lo=0.0)
        w = check_weights(weights)
        self.weights = tuple(w / w.sum())

    def redundant_term(self, period: Period) -> np.ndarray:
        return self.K_v * (np.asarray(self.weights) @ period.q_tilde - period.q)  # eq (7)

    @classmethod
    def from_settings(cls, s: ControllerSettings, robot, scene) -> MultiPreview:
        K_v = DEFAULT_K_V if s.K_v is None else s.K_v
        law = cls(s.K_p, K_v, resolve_mask(s.mask, robot), s.raw_weights(), s.K_R)
        return law.with_posture(s.posture_gain)


@register_law("predictive")
class Predictive(MultiPreview):
    """Predictive control, eq (9): l = K_v sum_i k_i (q~_d(t_i*) - q^(t_i*)).

    Without a K_v, the run uses the largest gain whose linearised discrete loop is stable
    without ringing (`stable_gain`); a K_v that makes the loop unstable is rejected
    (`allow_unstable=True` runs it anyway).
    """

    uses_prediction = True

    def redundant_term(self, period: Period) -> np.ndarray:
        q_tilde, q_pred = cast(np.ndarray, period.q_tilde), cast(np.ndarray, period.q_pred)
        return self.K_v * (np.asarray(self.weights) @ (q_tilde - q_pred))  # eq (9)

    @classmethod
    def default_gain(cls, s: ControllerSettings, weights: np.ndarray) -> float:
        """The largest ringing-free stable K_v of the settings' predictor (`default_gain`)."""
        w = tuple(float(x) for x in np.ravel(weights))
        return default_gain(s.make_estimator(), s.preview_offsets(), w)

    @classmethod
    def check_settings(cls, s: ControllerSettings, weights: np.ndarray) -> None:
        if s.K_v is None or s.allow_unstable:
            return
        k = tuple(np.asarray(weights) / np.sum(weights))  # the law's normalised weights
        est, offsets = s.make_estimator(), s.preview_offsets()
        radius = loop_radius(est, offsets, k, s.K_v)
        if radius >= 1.0:
            limit = gain_limit(est, offsets, k)
            raise SettingError(
                "K_v",
                s.K_v,
                f"0 <= K_v < {limit:.4g} /s: with predictor {est.name!r}, order {s.order}, "
                f"h_s = {s.h_s}, preview_s = {s.preview_s} the predictive loop's spectral "
                f"radius is {radius:.3g} >= 1 (unstable; allow_unstable=True to run it anyway)",
            )

    @classmethod
    def from_settings(cls, s: ControllerSettings, robot, scene) -> Predictive:
        weights = s.raw_weights()
        K_v = cls.default_gain(s, weights) if s.K_v is None else s.K_v
        law = cls(s.K_p, K_v, resolve_mask(s.mask, robot), weights, s.K_R)
        return law.with_posture(s.posture_gain)


@register_law("gradient")
class AmsipGradient(NullSpaceLaw):
    """The local baseline: l = k_g grad_q AMSIP(q) of the measured configuration (no GA).

    Args:
        gradient: q (n,) -> grad_q AMSIP (n,) (`amsip_gradient`).
        gradient_gain: k_g (>= 0).
        K_p, mask, K_R: as `NullSpaceLaw`.
    """

    def __init__(
        self,
        gradient: Callable[[np.ndarray], np.ndarray],
        gradient_gain: float = 50.0,
        K_p: float = 10.0,
        mask=None,
        K_R: float | None = None,
    ):
        super().__init__(K_p, mask, K_R)
        self.gradient = gradient
        self.gradient_gain = check_number("gradient_gain", gradient_gain, lo=0.0)
        #: the scene the gradient sees (a moving one is read at each period's t)
        self.scene: Scene | None = None

    def redundant_term(self, period: Period) -> np.ndarray:
        return self.gradient_gain * self.gradient(period.q)

    def move_obstacles(self, t: float) -> None:
        """The gradient's evaluator on the scene at t (a gradient of `amsip_gradient`)."""
        evaluator = getattr(self.gradient, "evaluator", None)
        if evaluator is not None and self.scene is not None:
            evaluator.set_scene(self.scene.at(t))

    @classmethod
    def from_settings(cls, s: ControllerSettings, robot, scene) -> AmsipGradient:
        mask = resolve_mask(s.mask, robot)
        law = cls(amsip_gradient(robot, scene), s.gradient_gain, s.K_p, mask, s.K_R)
        law.scene = scene
        return law.with_posture(s.posture_gain)


def amsip_gradient(
    robot: Robot, scene: Scene | None, step: float = 1e-6
) -> Callable[[np.ndarray], np.ndarray]:
    """grad_q AMSIP by central differences, all 2n configurations in one evaluator batch."""
    from ..planning.evaluator import PopulationEvaluator

    evaluator = PopulationEvaluator(robot, scene)
    n = robot.nq
    E = np.vstack([np.eye(n), -np.eye(n)]) * step

    def grad(q: np.ndarray) -> np.ndarray:
        vals = evaluator.evaluate(q[None, :] + E).amsip
        return (vals[:n] - vals[n:]) / (2 * step)

    grad.evaluator = evaluator  # type: ignore[attr-defined]  # moved with the scene
    return grad
