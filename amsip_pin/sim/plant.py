"""The manipulator block: the kinematic plant (the arm follows q' = q'_d exactly; the default)
and the state type it shares with the dynamic plant (`sim.dynamics`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np


def rk4_step(f: Callable, t: float, y: np.ndarray, h: float) -> np.ndarray:
    """One classical Runge-Kutta step of y' = f(t, y)."""
    return _rk4(f, t, y, h)[0]


def _rk4(
    f: Callable, t: float, y: np.ndarray, h: float, k1: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(y after the step, k1); `k1` = f(t, y) when the caller has it already."""
    if k1 is None:
        k1 = f(t, y)
    k2 = f(t + 0.5 * h, y + 0.5 * h * k1)
    k3 = f(t + 0.5 * h, y + 0.5 * h * k2)
    k4 = f(t + h, y + h * k3)
    return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4), k1


class PlantState(NamedTuple):
    """The true state of the arm (a dynamic plant adds joint velocities)."""

    q: np.ndarray  # (n,) joint angles [rad]
    v: np.ndarray | None = None  # (n,) joint velocities [rad/s] (a dynamic plant)


class KinematicPlant:
    """q' = q'_d(t, q), integrated by classical RK4 at step h_s.

    The joint limits are not enforced: the arm moves as commanded (the divergence guard,
    `amsip_pin.sim.divergence`, stops a run that leaves them far).

    The command is evaluated at every RK4 stage (stage time and state), so with exact
    measurements this is plain RK4 of the closed loop. `last_command` is the commanded
    joint velocity at the start of the last step [rad/s] (None before the first step).
    """

    def __init__(self, h_s: float):
        self.h_s = h_s
        self.last_command: np.ndarray | None = None

    def initial(self, q0: np.ndarray) -> PlantState:
        self.last_command = None
        return PlantState(q0.copy())

    def motion(self, state: PlantState, v_cmd: np.ndarray) -> tuple[np.ndarray, None]:
        """What the run records at a control instant: the commanded velocity (the arm's
        velocity, for this plant), no torque."""
        return v_cmd, None

    def step(
        self,
        t: float,
        state: PlantState,
        command: Callable[[float, np.ndarray], np.ndarray],
        first: np.ndarray | None = None,
    ) -> tuple[PlantState, np.ndarray]:
        """The state after one step, and the joint velocity commanded at its start
        (`first`: command(t, state.q), when the caller has it already)."""
        q, self.last_command = _rk4(command, t, state.q, self.h_s, first)
        return PlantState(q), self.last_command
