"""Stability of the predictive law. The prediction q^ is built from the measured angles, which
the law itself moves: with l held over a step, each null-space mode follows the linear
recursion x_{k+1} = x_k + h K_v (q~ - sum_j C_j x_{k-j}), C_j = sum_i k_i c_ij the
weighted coefficients of eqs (14)/(15). Its characteristic polynomial
z^3 - z^2 + h K_v (C_0 z^2 + C_1 z + C_2) must have all roots inside the unit circle. For
order 1 (Jury) this needs K_v < min(1 / T, 2 / (h + 2 T)), T = sum_i k_i i t~ (1.63 /s at
t~ = 0.3 s, h = 0.03 s, p = 3); for the paper's order 2 the a^2/2 terms allow only K_v of a
few hundredths (0.068 /s at t~ = 0.3 s, h = 0.03 s). `predictive_loop_radius` computes the
spectral radius; `stable_gain` the largest K_v that keeps the loop stable without ringing
(oscillating poles <= RINGING_MAX; the gain of the smallest spectral radius puts a pole
near -1, and the arm rings at the sampling rate). `simulate` uses that gain by default for
the predictive law and rejects a K_v that makes the loop unstable (unless
`allow_unstable=True`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..estimation.finite_difference import prediction_coefficients

#: Largest magnitude allowed for the loop's oscillating (negative or complex) poles in the
#: default gain: above it the arm visibly rings at the sampling rate.
RINGING_MAX = 0.5


def predictive_loop_poles(
    order: int, h_s: float, preview_s: float, weights, K_v: float, form: str = "paper"
) -> np.ndarray:
    """Poles of the linearised predictive null-space loop (module docstring)."""
    k = np.asarray(weights, float) / np.sum(weights)
    a = np.arange(1, k.size + 1) * preview_s / h_s
    C = k @ prediction_coefficients(order, a, form)  # (3,)
    g = h_s * K_v
    return np.roots([1.0, g * C[0] - 1.0, g * C[1], g * C[2]])


def predictive_loop_radius(
    order: int, h_s: float, preview_s: float, weights, K_v: float, form: str = "paper"
) -> float:
    """Spectral radius of the linearised predictive null-space loop (< 1: stable)."""
    return float(np.max(np.abs(predictive_loop_poles(order, h_s, preview_s, weights, K_v, form))))


def _ringing(poles: np.ndarray) -> float:
    oscillating = (np.abs(poles.imag) > 1e-12) | (poles.real <= 0)
    oscillating &= np.abs(poles) > 1e-12
    return float(np.max(np.abs(poles[oscillating]), initial=0.0))


def stable_gain(
    order: int, h_s: float, preview_s: float, weights, form: str = "paper", K_max: float = 2.0
) -> float:
    """Default K_v of the predictive law: the largest gain in (0, K_max] whose loop is stable
    and rings little (every negative or complex pole of magnitude <= RINGING_MAX), i.e. the
    fastest smooth convergence toward the imaginary manipulator."""
    return _stable_gain(
        order,
        float(h_s),
        float(preview_s),
        tuple(float(w) for w in np.ravel(weights)),
        form,
        float(K_max),
    )


@lru_cache(maxsize=256)
def _stable_gain(order, h_s, preview_s, weights, form, K_max) -> float:
    def ok(K):
        poles = predictive_loop_poles(order, h_s, preview_s, weights, K, form)
        return np.max(np.abs(poles)) < 1.0 and _ringing(poles) <= RINGING_MAX

    grid = np.geomspace(1e-5, K_max, 300)
    good = [K for K in grid if ok(K)]
    if not good:
        return float(grid[0])
    lo = good[-1]
    if lo == grid[-1]:
        return float(lo)
    hi = grid[np.searchsorted(grid, lo) + 1]
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return float(lo)


def stable_gain_limit(
    order: int, h_s: float, preview_s: float, weights, form: str = "paper"
) -> float:
    """The largest K_v for which the predictive loop is stable (bisection above `stable_gain`)."""
    lo = stable_gain(order, h_s, preview_s, weights, form, K_max=2.0 / h_s)
    if predictive_loop_radius(order, h_s, preview_s, weights, lo, form) >= 1.0:
        return 0.0
    hi = 2.0 / h_s
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if predictive_loop_radius(order, h_s, preview_s, weights, mid, form) < 1.0:
            lo = mid
        else:
            hi = mid
    return float(lo)
