"""A per-joint Kalman filter with a constant-velocity (order 1) or constant-acceleration
(order 2) model, propagated to each preview time.

State x = (q, q') or (q, q', q''), transition F(h) of the integrator chain, measurement
y = q + v, v ~ N(0, R). Process noise: a piecewise-constant white acceleration (order 1) or
jerk (order 2) of standard deviation `process_std`, Q = G G^T process_std^2 with
G = (h^2/2, h) or (h^3/6, h^2/2, h). The filter starts from the first measurement (q = y,
zero velocity and acceleration) with its steady-state covariance, so its gain is the
steady-state gain from the start (a broad prior would make the first predictions
extrapolate wild acceleration estimates: 19 rad off within 10 steps in the closed loop);
the prediction is q^(t + dt) = H F(dt) x(t|t). The command is not used:
the model is kinematic in the measurements alone (the `model` predictor uses the command).

Defaults. R = `measurement_std`^2, default the run's `noise_std` (floored at 1e-3 rad, a
Kalman filter needs R > 0; without noise the filter then follows the measurements closely).
`process_std` defaults to 1 rad/s^2 (order 1) and 1 rad/s^3 (order 2): measured on
`straight` at sigma = 0.03 rad with the predictive law at K_v = 2 /s (3 seeds), they give
the smallest RMS error against the true future at the first preview point among
0.1-3: order 1 0.033 rad (0.3: 0.042, 3: 0.046), order 2 0.035 rad (0.1: 0.067,
0.3: 0.044, 3: 0.039); the no-motion guess is off by 0.058-0.060 rad. Noise gains at
t~ = 0.3 s, h = 0.03 s: 0.80 and 0.78 (first preview point).

Analysis: the steady-state gain K from the discrete algebraic Riccati equation gives the
linear model s_k = (I - K H) F s_{k-1} + K y_k.
"""

from __future__ import annotations

from math import factorial
from typing import Any

import numpy as np

from .._checks import check_number
from .base import Estimator, LinearModel, register_predictor

#: Floor of the measurement noise [rad] of the filter's model.
MEASUREMENT_STD_MIN = 1e-3
#: Default process noise: white acceleration [rad/s^2] (order 1), jerk [rad/s^3] (order 2).
PROCESS_STD = {1: 1.0, 2: 1.0}


def transition(order: int, dt: float) -> np.ndarray:
    """F(dt) of the integrator chain of the order: (order + 1, order + 1)."""
    d = order + 1
    F = np.zeros((d, d))
    for i in range(d):
        for j in range(i, d):
            F[i, j] = dt ** (j - i) / factorial(j - i)
    return F


@register_predictor("kalman")
class KalmanPredictor(Estimator):
    """Per-joint Kalman filter (module docstring). Options: process_std (order 1: rad/s^2,
    order 2: rad/s^3; default 1), measurement_std [rad] (default: the run's noise_std)."""

    OPTIONS = {"process_std": None, "measurement_std": None}

    def __init__(self, order: int, h_s: float, noise_std: float = 0.0, **options: Any):
        super().__init__(order, h_s, noise_std, **options)
        q = self.options["process_std"]
        q = (
            PROCESS_STD[self.order]
            if q is None
            else check_number("process_std", q, lo=0.0, lo_open=True)
        )
        r = self.options["measurement_std"]
        r = self.noise_std if r is None else check_number("measurement_std", r, lo=0.0)
        self.process_std, self.measurement_std = float(q), max(float(r), MEASUREMENT_STD_MIN)
        d = self.order + 1
        self.F = transition(self.order, self.h_s)
        G = np.array([self.h_s ** (d - i) / factorial(d - i) for i in range(d)])
        self.Q = np.outer(G, G) * self.process_std**2
        self.R = self.measurement_std**2
        self.reset()

    def reset(self) -> None:
        self.x: np.ndarray | None = None  # (d, n)
        self.P = self._steady_posterior()

    def update(self, q_meas: np.ndarray, command: np.ndarray | None = None) -> None:
        if self.x is None:
            self.x = np.zeros((self.order + 1, q_meas.shape[-1]))
            self.x[0] = q_meas
            return
        x = self.F @ self.x
        P = self.F @ self.P @ self.F.T + self.Q
        K = P[:, 0] / (P[0, 0] + self.R)
        self.x = x + np.outer(K, q_meas - x[0])
        self.P = P - np.outer(K, P[0])

    def gain(self) -> np.ndarray:
        """The filter's current gain K (d,)."""
        P = self.F @ self.P @ self.F.T + self.Q
        return P[:, 0] / (P[0, 0] + self.R)

    def _output(self, offsets_s: np.ndarray) -> np.ndarray:
        """The output rows (p, d) of the offsets: the first rows of F(dt) (`per_offsets`)."""
        return self.per_offsets(
            offsets_s, lambda key: np.stack([transition(self.order, dt)[0] for dt in key])
        )

    def predict(self, offsets_s: np.ndarray) -> np.ndarray:
        if self.x is None:
            raise ValueError("update() with a measurement first")
        return self._output(offsets_s) @ self.x

    def _steady_prior(self) -> np.ndarray:
        from scipy.linalg import solve_discrete_are

        H = np.eye(self.order + 1)[:1]
        return solve_discrete_are(self.F.T, H.T, self.Q, np.array([[self.R]]))

    def _steady_posterior(self) -> np.ndarray:
        P = self._steady_prior()
        K = P[:, 0] / (P[0, 0] + self.R)
        return P - np.outer(K, P[0])

    def steady_gain(self) -> np.ndarray:
        """The steady-state gain K (d,) of the discrete algebraic Riccati equation."""
        P = self._steady_prior()
        return P[:, 0] / (P[0, 0] + self.R)

    def linear_model(self, offsets_s: np.ndarray) -> LinearModel:
        K, d = self.steady_gain(), self.order + 1
        A = (np.eye(d) - np.outer(K, np.eye(d)[0])) @ self.F
        return LinearModel(A, K, np.zeros(d), self._output(offsets_s).copy())
