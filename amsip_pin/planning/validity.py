"""The motion planner's state validity: a configuration is valid when it is within the joint
limits and its whole body clears the scene and itself by the stated margin.

The check is the runs' own whole-body model (`avoidance.body.BodyDistances`: the URDF's
collision geometry against every primitive of the scene, cylinders exact, and the allowed
self pairs, by coal) with its broad phase as the cut-off: a pair whose bounding spheres are
at least `margin_m` apart is valid without a coal call, and the pairs left get coal's
collision test with `margin_m` as its security margin, which stops at the first pair within
it (`BodyDistances.any_within`; no distance is computed). Its time per check is measured
(`StateValidity.check_us`).
"""

from __future__ import annotations

import time

import numpy as np

from .._checks import check_number
from ..avoidance.body import BodyDistances
from ..avoidance.scene import Scene
from ..kinematics.robot import Robot


class StateValidity:
    """q (n,) -> valid, with the counts a planner reports.

    Args:
        robot: The arm (its collision geometry, self pairs and joint limits).
        scene: The obstacles (None: the self pairs only).
        margin_m: The clearance a valid configuration keeps from the scene and from itself
            [m] (>= 0).

    Attributes:
        checks: The configurations checked so far.
        seconds: Their total time [s].
    """

    def __init__(self, robot: Robot, scene: Scene | None, margin_m: float):
        self.robot, self.margin_m = robot, check_number("margin_m", margin_m, lo=0.0)
        self.body = BodyDistances(robot, scene)
        self.lower, self.upper = robot.lower, robot.upper
        self.checks, self.seconds = 0, 0.0

    def __call__(self, q: np.ndarray) -> bool:
        tic = time.perf_counter()
        ok = bool(np.all(q >= self.lower) and np.all(q <= self.upper))
        if ok:
            self.body.update(q, jacobians=False)
            ok = not self.body.any_within(self.margin_m)
        self.checks += 1
        self.seconds += time.perf_counter() - tic
        return ok

    def clearance(self, q: np.ndarray) -> float:
        """The smallest distance of every pair at q [m] (exact, no cut-off)."""
        self.body.update(np.asarray(q, float), jacobians=False)
        return float(self.body.all_distances().min())

    @property
    def check_us(self) -> float:
        """The mean time of a check [us] (NaN before the first)."""
        return 1e6 * self.seconds / self.checks if self.checks else float("nan")


__all__ = ["StateValidity"]
