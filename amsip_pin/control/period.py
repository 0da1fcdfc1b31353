"""`Period`: what one control period knows, each part evaluated once (Fig. 3's arrows).

`Controller.step` makes one `Period` per period: the time t, the measured angles q_meas and
the upstream blocks' products (the estimator's predictions q^(t + i t~), eqs 14-15; the GA's
imaginary manipulators q~_d(t + i t~), Section III), and evaluates on first use, once:

- ``target``: the hand path's r_d(t), r'_d(t);
- ``body(dampers)``: the whole-body state at q_meas (one Pinocchio pass, the collision
  geometry placed, coal's distances and witnesses: `BodyDampers.measure`), shared by the
  laws that keep dampers (NEO) and the safety layer when their geometry is the same.

The law's task term at q_meas comes from the compiled chain (`HandKinematics`, fused with the
damped pseudo-inverse, eq 1) in the period's `HeldCommand`, once, with its task part for the
joint limits. Two engines evaluate q_meas at most once each: the compiled chain (the law's
hand Jacobian, bit for bit the GA kernel's kinematics) and Pinocchio (the collision
geometry, only with dampers); `tests/test_period.py` counts them.

``q_posture`` is the scenario's null-space posture target (`Scenario.q_posture`, e.g. a
problem's goal configuration; None without one), read by the laws that take a posture
(`NullSpaceLaw.posture_term`, pink's posture task).

A law reads only what it declared: `ControlLaw.uses_plan` (``q_tilde``),
`ControlLaw.uses_prediction` (``q_pred``); the others are None.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..kinematics.ik import HandKinematics


class Period:
    """One control period's inputs (module docstring).

    Args:
        t: The period's time [s].
        q: The measured joint angles q_meas (n,) [rad].
        path: t -> (r_d, r'_d), the hand path.
        hand: The controller's `HandKinematics` (the law's task term, compiled).
        q_pred: The estimator's predictions (p, n) [rad] (None: the law does not use them).
        q_tilde: The GA's imaginary manipulators (p, n) [rad] (None: no plan).
        q_posture: The posture target (n,) [rad] (None: none).
    """

    __slots__ = ("t", "q", "q_pred", "q_tilde", "q_posture", "path", "hand", "_target", "_body")

    def __init__(
        self,
        t: float,
        q: np.ndarray,
        path: Callable[[float], tuple[np.ndarray, np.ndarray]],
        hand: HandKinematics,
        q_pred: np.ndarray | None = None,
        q_tilde: np.ndarray | None = None,
        q_posture: np.ndarray | None = None,
    ):
        self.t, self.q, self.q_pred, self.q_tilde = t, q, q_pred, q_tilde
        self.q_posture = q_posture
        self.path, self.hand = path, hand
        self._target: tuple[np.ndarray, np.ndarray] | None = None
        self._body: tuple[Any, Any] | None = None  # (geometry key, state)

    @property
    def target(self) -> tuple[np.ndarray, np.ndarray]:
        """(r_d (task size,), r'_d (m,)) of the hand path at t, read once."""
        if self._target is None:
            self._target = self.path(self.t)
        return self._target

    def body(self, dampers: Any) -> Any:
        """The whole-body state of q_meas for `dampers` (a `BodyDampers`), measured once for
        every block whose dampers see the same geometry (`BodyDampers.geometry_key`)."""
        key = dampers.geometry_key
        if self._body is None or self._body[0] != key:
            self._body = (key, dampers.measure(self.q))
        return self._body[1]


__all__ = ["Period"]
