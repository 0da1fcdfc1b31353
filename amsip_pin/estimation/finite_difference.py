"""Configuration prediction from past measurements (paper eqs 10-15).

With a = i t~ / h (preview i·t~ in units of the sampling step h), the Taylor series
q(t + i t~) ~ q(t) + i t~ q'(t) + (i t~)^2 q''(t) / 2 (eq 11) with backward differences
q' ~ (q(t) - q(t-h)) / h (eq 12) and q'' ~ (q'(t) - q'(t-h)) / h (eq 13) gives

    order 1 (eq 14): q^ = (1 + a) q(t) - a q(t-h)
    order 2 (eq 15): q^ = (1 + a + a^2/2) q(t) - (a + a^2) q(t-h) + (a^2/2) q(t-2h)

Order 1 is exact for motion linear in time. The paper's order 2 (eq 15, ``form="paper"``,
the default, used to reproduce the paper) is exact for linear motion but NOT for quadratic
motion: its velocity estimate (eq 12) is a backward difference, which lags by h q''/2, so
for q'' = const the prediction is off by -(a h^2 / 2) q'' = -(i t~ h / 2) q''. The
``form="exact"`` variant is the quadratic (Lagrange) extrapolation through the three samples,

    order 2, exact: q^ = (1 + 3a/2 + a^2/2) q(t) - (2a + a^2) q(t-h) + (a/2 + a^2/2) q(t-2h),

exact for quadratic motion. (For order 1 both forms coincide.) White measurement noise of
standard deviation sigma on each sample gives a prediction spread of
sigma * sqrt(sum of squared coefficients) (`noise_gain`).
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._checks import MAX_PREVIEW_POINTS, check_array, check_int, check_number
from ..exceptions import SettingError
from .base import ORDERS, Estimator, LinearModel, register_predictor

FORMS = ("paper", "exact")
#: Largest a = i t~ / h accepted (the coefficients grow as a^2).
A_MAX = 1e6


def prediction_coefficients(order: int, a, form: str = "paper") -> np.ndarray:
    """Weights (c0, c1, c2) of q(t), q(t-h), q(t-2h): shape (..., 3), for a = i t~ / h."""
    if order not in ORDERS or isinstance(order, bool):
        raise SettingError("order", order, "1 or 2")
    if not isinstance(form, str) or form not in FORMS:
        raise SettingError("prediction form", form, " | ".join(FORMS))
    a = check_array("a", a, expected=f"real numbers 0 <= a <= {A_MAX:g}", setting=True)
    if np.any(a < 0) or np.any(a > A_MAX):
        raise SettingError("a", a.tolist(), f"i t~ / h within [0, {A_MAX:g}]")
    if order == 1:
        return np.stack([1.0 + a, -a, np.zeros_like(a)], axis=-1)  # eq (14)
    if form == "exact":
        return np.stack([1.0 + 1.5 * a + 0.5 * a**2, -(2.0 * a + a**2), 0.5 * (a + a**2)], axis=-1)
    return np.stack([1.0 + a + 0.5 * a**2, -(a + a**2), 0.5 * a**2], axis=-1)  # eq (15)


def noise_gain(order: int, a, form: str = "paper") -> np.ndarray:
    """Analytic ratio std(q^) / sigma for white noise on every sample: sqrt of the sum of the
    squared coefficients of eq (14) or (15) (the module docstring)."""
    return np.sqrt(np.sum(prediction_coefficients(order, a, form) ** 2, axis=-1))


@dataclass(frozen=True)
class Predictor:
    """Predicts q(t + i t~), i = 1..p, from q(t), q(t-h), q(t-2h).

    Args:
        order: 1 (eq 14) or 2 (eq 15).
        h_s: Sampling step h [s] (> 0).
        preview_s: Preview time t~ [s] (> 0).
        n_preview: Number p of preview points (>= 1).
        form: "paper" (eqs 14, 15 as printed) or "exact" (Lagrange extrapolation, exact for
            polynomials of the order; differs from "paper" for order 2 only).
    """

    order: int
    h_s: float
    preview_s: float
    n_preview: int = 1
    form: str = "paper"
    coefficients: np.ndarray = field(init=False, repr=False)  # (p, 3)

    def __post_init__(self):
        if self.order not in ORDERS or isinstance(self.order, bool):
            raise SettingError("order", self.order, "1 or 2")
        check_number("h_s", self.h_s, lo=0.0, lo_open=True)
        check_number("preview_s", self.preview_s, lo=0.0, lo_open=True)
        check_int("n_preview", self.n_preview, lo=1, hi=MAX_PREVIEW_POINTS)
        with np.errstate(over="ignore"):  # an overflowing a is refused just below
            a = np.arange(1, self.n_preview + 1) * self.preview_s / self.h_s
        object.__setattr__(self, "coefficients", prediction_coefficients(self.order, a, self.form))

    @property
    def a(self) -> np.ndarray:
        """i t~ / h for i = 1..p."""
        return np.arange(1, self.n_preview + 1) * self.preview_s / self.h_s

    def predict(self, q_now, q_prev, q_prev2) -> np.ndarray:
        """q^(t + i t~) for i = 1..p: shape (p, n). Arguments are q(t), q(t-h), q(t-2h)."""
        history = np.stack([q_now, q_prev, q_prev2])  # (3, n)
        return self.coefficients @ history

    def noise_gain(self) -> np.ndarray:
        """Analytic std(q^) / sigma for each preview point, shape (p,)."""
        return np.sqrt(np.sum(self.coefficients**2, axis=-1))


class FIRPredictor(Estimator):
    """A predictor linear in the last W measurements: q^(t + dt) = sum_j c_j(dt) q(t - j h).

    Before W measurements have arrived, the missing past samples repeat the oldest one (no
    motion assumed before t = 0). The command is not used.
    """

    def __init__(self, order: int, h_s: float, noise_std: float = 0.0, **options: Any):
        super().__init__(order, h_s, noise_std, **options)
        self.reset()

    @property
    def window(self) -> int:
        """W, the number of measurements the prediction uses."""
        return 3

    @abstractmethod
    def _coefficients(self, a: np.ndarray) -> np.ndarray:
        """(p, W) coefficients for the offsets a = dt / h (in steps)."""

    def fir(self, offsets_s: np.ndarray) -> np.ndarray:
        return self.per_offsets(offsets_s, lambda key: self._coefficients(np.array(key) / self.h_s))

    def reset(self) -> None:
        self._history: list[np.ndarray] = []  # q(t), q(t - h), ..., q(t - (W-1) h)

    def update(self, q_meas: np.ndarray, command: np.ndarray | None = None) -> None:
        h = self._history
        self._history = [q_meas, *h[: self.window - 1]] if h else [q_meas] * self.window

    def predict(self, offsets_s: np.ndarray) -> np.ndarray:
        if not self._history:
            raise SettingError("predict", "before update", "update() with a measurement first")
        return self.fir(offsets_s) @ np.array(self._history)  # (W, n): q(t), q(t - h), ...

    def noise_gain(self, offsets_s: np.ndarray) -> np.ndarray:
        return np.sqrt(np.sum(self.fir(offsets_s) ** 2, axis=-1))

    def linear_model(self, offsets_s: np.ndarray) -> LinearModel:
        W = self.window
        A = np.eye(W, k=-1)  # shift register: s_k = (y_k, y_{k-1}, ..., y_{k-W+1})
        B_y = np.eye(W)[0]
        return LinearModel(A, B_y, np.zeros(W), self.fir(offsets_s).copy())


@register_predictor("paper")
class PaperPredictor(FIRPredictor):
    """Eqs (14)/(15) as printed (the default; reproduces the paper)."""

    def _coefficients(self, a: np.ndarray) -> np.ndarray:
        return prediction_coefficients(self.order, a, "paper")


@register_predictor("lagrange")
class LagrangePredictor(FIRPredictor):
    """Lagrange extrapolation through the last 2 or 3 samples: exact for polynomial motion
    of the order (equal to eq 14 for order 1; `prediction_form="exact"` is an alias)."""

    def _coefficients(self, a: np.ndarray) -> np.ndarray:
        return prediction_coefficients(self.order, a, "exact")


#: The former name of the paper's FIR predictors (kept for imports).
FiniteDifferencePredictor = FIRPredictor
