"""Redundancy control laws (paper eqs 1, 7-9): the common form with hand feedback

    q'_d = J_n^+ (r'_d + K_p (r_d - r)) + (I - J_n^+ J_n) S l(t)

evaluated with the *measured* joint angles. The laws differ in the redundant term l(t):

    none           l = 0
    multi-preview  l = K_v (sum_i k_i q~_d(t_i*) - q(t))          eq (7), (8); sum k_i = 1
    predictive     l = K_v sum_i k_i (q~_d(t_i*) - q^(t_i*))       eq (9)
    gradient       l = k_g grad_q AMSIP(q)                         (local baseline, no GA)

`K_p = 0` reproduces the paper's literal eq (7). `S` is the diagonal mask of the redundant
joints used (eq 8).

Stability of the predictive law. The prediction q^ is built from the measured angles, which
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

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ._checks import check_array, check_number
from .exceptions import SettingError
from .manipulability import damped_pinv
from .prediction import prediction_coefficients

CONTROLLERS = ("none", "multi-preview", "predictive", "gradient")
#: Controllers that need the 1-step GA's imaginary manipulators.
USES_GA = ("multi-preview", "predictive")


@dataclass(frozen=True)
class ControlLaw:
    """Settings of a control law (validated at construction).

    Args:
        controller: One of CONTROLLERS.
        K_p: Hand-position feedback gain [1/s] (>= 0).
        K_v: Null-space gain [1/s] of multi-preview and predictive (>= 0).
        weights: Preview weights k_i (p,), each >= 0, normalised to sum 1.
        mask: Diagonal of S (n,), 0 or 1 per joint.
        gradient_gain: k_g of the gradient law (>= 0).
    """

    controller: str
    K_p: float
    K_v: float
    weights: tuple
    mask: tuple
    gradient_gain: float = 1.0

    def __post_init__(self):
        if self.controller not in CONTROLLERS:
            raise SettingError("controller", self.controller, " | ".join(CONTROLLERS))
        for name in ("K_p", "K_v", "gradient_gain"):
            object.__setattr__(self, name, check_number(name, getattr(self, name), lo=0.0))
        w = check_array(
            "weights", self.weights, (-1,), "(p,): one weight >= 0 per preview point", setting=True
        )
        if w.size == 0 or np.any(w < 0) or w.sum() <= 0:
            raise SettingError(
                "weights",
                self.weights,
                "one weight >= 0 per preview point, not all 0 (they are normalised to sum 1)",
            )
        object.__setattr__(self, "weights", tuple(w / w.sum()))
        s = check_array("mask", self.mask, (-1,), "(n,): 0 or 1 per joint", setting=True)
        if not np.all((s == 0) | (s == 1)):
            raise SettingError("mask", self.mask, "one 0 or 1 per joint")
        object.__setattr__(self, "mask", tuple(s))

    def redundant_term(self, q_meas, q_tilde=None, q_pred=None, grad=None) -> np.ndarray:
        """l(t) of the law, shape (n,), before the mask S."""
        k = np.asarray(self.weights)
        if self.controller == "none":
            return np.zeros_like(q_meas)
        if self.controller == "multi-preview":
            return self.K_v * (k @ q_tilde - q_meas)  # eq (7)
        if self.controller == "predictive":
            return self.K_v * (k @ (q_tilde - q_pred))  # eq (9)
        return self.gradient_gain * grad


def joint_velocity(J_hand, r_hand, r_d, rdot_d, l, K_p: float, mask) -> np.ndarray:
    """q'_d = J^+ (r'_d + K_p (r_d - r)) + (I - J^+ J) S l   (eq 1 with hand feedback)."""
    J_pinv = damped_pinv(J_hand)
    task = J_pinv @ (rdot_d + K_p * (r_d - r_hand))
    Sl = np.asarray(mask) * l
    return task + Sl - J_pinv @ (J_hand @ Sl)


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
