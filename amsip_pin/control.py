"""Redundancy control laws (paper eqs 1, 7-9): the common form with hand feedback

    q'_d = J_n^+ (r'_d + K_p (r_d - r)) + (I - J_n^+ J_n) S l(t)

evaluated with the *measured* joint angles. The laws differ in the redundant term l(t):

    none           l = 0
    multi-preview  l = K_v (sum_i k_i q~_d(t_i*) - q(t))          eq (7), (8); sum k_i = 1
    predictive     l = K_v sum_i k_i (q~_d(t_i*) - q^(t_i*))       eq (9)
    gradient       l = k_g grad_q AMSIP(q)                         (local baseline, no GA)

`K_p = 0` reproduces the paper's literal eq (7). `S` is the diagonal mask of the redundant
joints used (eq 8).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .exceptions import SettingError
from .manipulability import damped_pinv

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
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise SettingError(name, v, ">= 0")
        w = np.asarray(self.weights, float)
        if w.ndim != 1 or w.size == 0 or np.any(w < 0) or not np.isfinite(w).all() or w.sum() <= 0:
            raise SettingError("weights", self.weights, "one weight >= 0 per preview point, "
                               "not all 0 (they are normalised to sum 1)")
        object.__setattr__(self, "weights", tuple(w / w.sum()))
        s = np.asarray(self.mask, float)
        if s.ndim != 1 or not np.all((s == 0) | (s == 1)):
            raise SettingError("mask", self.mask, "one 0 or 1 per joint")
        object.__setattr__(self, "mask", tuple(s))

    def redundant_term(self, q_meas, q_tilde=None, q_pred=None, grad=None) -> np.ndarray:
        """l(t) of the law, shape (n,), before the mask S."""
        k = np.asarray(self.weights)
        if self.controller == "none":
            return np.zeros_like(q_meas)
        if self.controller == "multi-preview":
            return self.K_v * (k @ q_tilde - q_meas)                  # eq (7)
        if self.controller == "predictive":
            return self.K_v * (k @ (q_tilde - q_pred))                # eq (9)
        return self.gradient_gain * grad


def joint_velocity(J_hand, r_hand, r_d, rdot_d, l, K_p: float, mask) -> np.ndarray:
    """q'_d = J^+ (r'_d + K_p (r_d - r)) + (I - J^+ J) S l   (eq 1 with hand feedback)."""
    J_pinv = damped_pinv(J_hand)
    task = J_pinv @ (rdot_d + K_p * (r_d - r_hand))
    Sl = np.asarray(mask) * l
    return task + Sl - J_pinv @ (J_hand @ Sl)
