"""The measurement block: joint angles with white Gaussian noise."""

from __future__ import annotations

import numpy as np


class JointSensor:
    """q_meas[k] = q[k] + eps_k, eps_k ~ N(0, sigma^2 I) white, one draw per control period.

    The period's error is held: `held(q)` is a configuration of the same period (an
    integrator stage) as the controller measures it.

    Args:
        noise_std: sigma [rad] (>= 0; 0: exact measurements, no random draws).
        rng: The noise stream.
        n: Number of joints.
    """

    def __init__(self, noise_std: float, rng: np.random.Generator, n: int):
        self.noise_std, self.rng, self.n = noise_std, rng, n
        self.eps = np.zeros(n)

    def measure(self, q: np.ndarray) -> np.ndarray:
        """Draw this period's error; the measured angles (n,) [rad]."""
        sd = self.noise_std
        self.eps = self.rng.normal(0.0, sd, self.n) if sd > 0 else np.zeros(self.n)
        return q + self.eps

    def held(self, q: np.ndarray) -> np.ndarray:
        """`q` with this period's error (no new draw)."""
        return q + self.eps
