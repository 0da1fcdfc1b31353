"""Prediction from the command: a filtered current angle plus the commanded joint velocity
(and, for order 2, its rate of change) integrated over the preview time.

The arm follows its command, so no measurement needs differentiating:

    q_f(t_k)  = (1 - alpha) (q_f(t_{k-1}) + h u_{k-1}) + alpha q_meas(t_k)   (complementary filter)
    a(t_k)    = (1 - beta) a(t_{k-1}) + beta (u_{k-1} - u_{k-2}) / h           (order 2)
    q^(t + dt) = q_f(t) + dt u_{k-1} [+ dt^2 a(t) / 2]

with u_{k-1} the joint velocity commanded over the last period. White measurement noise
reaches the prediction only through alpha: noise gain sqrt(alpha / (2 - alpha)) (0.33 at the
default alpha = 0.2, a time constant h / alpha = 0.15 s at h = 0.03 s). beta = 0.1 smooths
the command's rate, which carries the noise the law feeds back (time constant 0.3 s).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._checks import check_number
from .base import Estimator, LinearModel, register_predictor


@register_predictor("model")
class CommandModelPredictor(Estimator):
    """Filtered angle + integrated command (module docstring). Options: alpha (angle filter
    gain, (0, 1], default 0.2), beta (command-rate filter gain, (0, 1], default 0.1)."""

    OPTIONS = {"alpha": 0.2, "beta": 0.1}

    def __init__(self, order: int, h_s: float, noise_std: float = 0.0, **options: Any):
        super().__init__(order, h_s, noise_std, **options)
        for key in ("alpha", "beta"):
            self.options[key] = check_number(key, self.options[key], lo=0.0, hi=1.0, lo_open=True)
        self.alpha, self.beta = self.options["alpha"], self.options["beta"]
        self.reset()

    def reset(self) -> None:
        self.q_f: np.ndarray | None = None
        self.u1: np.ndarray | None = None  # u_{k-1}
        self.rate: np.ndarray | None = None  # filtered du/dt

    def update(self, q_meas: np.ndarray, command: np.ndarray | None = None) -> None:
        if self.q_f is None:
            self.q_f, self.u1, self.rate = (
                q_meas.copy(),
                np.zeros_like(q_meas),
                np.zeros_like(q_meas),
            )
            return
        u = np.zeros_like(q_meas) if command is None else command
        a, b, h = self.alpha, self.beta, self.h_s
        self.q_f = (1.0 - a) * (self.q_f + h * u) + a * q_meas
        assert self.u1 is not None and self.rate is not None
        self.rate = (1.0 - b) * self.rate + b * (u - self.u1) / h
        self.u1 = u

    def predict(self, offsets_s: np.ndarray) -> np.ndarray:
        if self.q_f is None or self.u1 is None or self.rate is None:
            raise ValueError("update() with a measurement first")
        dt = np.asarray(offsets_s, float)[:, None]
        out = self.q_f + dt * self.u1
        if self.order == 2:
            out = out + 0.5 * dt**2 * self.rate
        return out

    def linear_model(self, offsets_s: np.ndarray) -> LinearModel:
        # s = (q_f, u_{k-1}, rate): updated from (s_{k-1}, y_k, u_{k-1})
        a, b, h = self.alpha, self.beta, self.h_s
        A = np.array([[1 - a, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, -b / h, 1 - b]])
        B_y = np.array([a, 0.0, 0.0])
        B_u = np.array([(1 - a) * h, 1.0, b / h])
        dt = np.asarray(offsets_s, float)
        C = np.stack([np.ones_like(dt), dt, 0.5 * dt**2 * (self.order == 2)], axis=-1)
        return LinearModel(A, B_y, B_u, C)
