"""The path-planning block: the 1-step GA toward the hand targets of the preview points."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .ga import OneStepGA


class PreviewPlanner:
    """One GA generation per control period toward r_d(t + i t~), i = 1..p.

    Returns the imaginary manipulators q~_d(t + i t~) (the best individual of each
    population), shape (p, n) [rad].
    """

    def __init__(self, ga: OneStepGA, path: Callable, offsets_s: np.ndarray):
        self.ga, self.path, self.offsets_s = ga, path, offsets_s

    def plan(self, t: float) -> np.ndarray:
        targets = np.array([self.path(t + dt)[0] for dt in self.offsets_s])
        return self.ga.step(targets).best_q
