"""Time for a planned joint path: every segment of the polyline rest to rest, along its line,
within the joint velocity limits and one acceleration limit.

Between waypoints q_k and q_k+1 (Delta = q_k+1 - q_k) every joint follows the same
progress, q(t) = q_k + sigma(t) Delta, sigma from 0 to 1 on a trapezoid: accelerate at A,
cruise at V, decelerate at A, with

    V = min_i v_max,i / |Delta_i|,   A = min_i a_max / |Delta_i|

(progress per second and per second squared), so joint i moves at |Delta_i| sigma' <= v_max,i
and accelerates at |Delta_i| sigma'' <= a_max, the bound reached by the limiting joint. A
segment lasts T = 1/V + V/A where it reaches V (1 >= V^2 / A), else T = 2 / sqrt(A) (a
triangle, peak sqrt(A)). The path stays exactly on the planner's polyline (what the validity
checker certified) and stops at every waypoint: slower than a time-optimal parameterisation
(TOPP-RA), which would round the corners and need a dependency, but every state it passes is
on the checked segments.
"""

from __future__ import annotations

import numpy as np

from .._checks import check_array, check_number
from ..exceptions import SettingError


def _segment(delta: np.ndarray, v_max: np.ndarray, a_max: float) -> tuple[float, float, float]:
    """(T, V, A) of one segment's trapezoid (module docstring); (0, inf, inf) for no motion."""
    moving = np.abs(delta) > 0
    if not moving.any():
        return 0.0, np.inf, np.inf
    d = np.abs(delta[moving])
    V = float(np.min(v_max[moving] / d))
    A = float(a_max / d.max())
    if V * V <= A:  # reaches its cruise progress rate
        return 1.0 / V + V / A, V, A
    return 2.0 / np.sqrt(A), np.sqrt(A), A


def _progress(tau: float, T: float, V: float, A: float) -> tuple[float, float]:
    """(sigma, sigma') at tau in [0, T] of the trapezoid (T, V, A)."""
    ta = V / A  # the acceleration phase (= T / 2 for a triangle)
    if tau < ta:
        return 0.5 * A * tau * tau, A * tau
    if tau > T - ta:
        r = T - tau
        return 1.0 - 0.5 * A * r * r, A * r
    return 0.5 * A * ta * ta + V * (tau - ta), V


class TimedPath:
    """A polyline of configurations timed rest to rest (module docstring): t -> (q, q').

    Args:
        waypoints: (k, n) configurations [rad], k >= 2.
        v_max: (n,) joint velocity limits [rad/s] > 0.
        a_max: The acceleration limit [rad/s^2] > 0.

    Attributes:
        times: (k,) the time at each waypoint [s] (times[0] = 0).
        duration_s: times[-1].
    """

    def __init__(self, waypoints, v_max, a_max: float):
        W = check_array("waypoints", waypoints, (-1, -1), "(k, n) configurations [rad]")
        if W.shape[0] < 2:
            raise SettingError("waypoints", W.tolist(), "(k, n) configurations, k >= 2")
        n = W.shape[1]
        v = check_array("v_max", v_max, (n,), f"({n},) velocity limits [rad/s] > 0")
        if not np.all(v > 0):
            raise SettingError("v_max", v.tolist(), f"({n},) velocity limits [rad/s] > 0")
        self.a_max = check_number("a_max", a_max, lo=0.0, lo_open=True)
        self.waypoints, self.v_max = W, v
        self._segments = [_segment(W[k + 1] - W[k], v, self.a_max) for k in range(len(W) - 1)]
        self.times = np.concatenate([[0.0], np.cumsum([s[0] for s in self._segments])])
        self.duration_s = float(self.times[-1])

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q(t) (n,) [rad], q'(t) (n,) [rad/s]); held at the ends outside [0, duration_s]."""
        W = self.waypoints
        if t <= 0.0:
            return W[0].copy(), np.zeros(W.shape[1])
        if t >= self.duration_s:
            return W[-1].copy(), np.zeros(W.shape[1])
        k = min(int(np.searchsorted(self.times, t, side="right")) - 1, len(self._segments) - 1)
        T, V, A = self._segments[k]
        if T == 0.0:
            return W[k + 1].copy(), np.zeros(W.shape[1])
        s, ds = _progress(t - self.times[k], T, V, A)
        delta = W[k + 1] - W[k]
        return W[k] + s * delta, ds * delta


__all__ = ["TimedPath"]
