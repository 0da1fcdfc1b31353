"""Joint limits on every law's command (``limits="urdf"``, the default): what a robot
driver accepts.

The paper's laws (eqs 1, 7-9) command whatever q'_d the task asks for: a measured jump of
0.3 rad gives K_p (r_d - r) a step of the arm's size, and 6x the URDF's velocity limit. Each
period the `Controller` passes the law's command through `JointLimits`, in this order:

1. **velocity, the task first:** a null-space law's command q' = q'_t + q'_n (the task
   part J^+ (r'_d + K e) and the redundant part (I - J^+ J) S l, eq 1) keeps its task part
   and takes the largest share alpha in [0, 1] of the redundant part within the limits,
   q' = q'_t + alpha q'_n, so the hand stays on its path; where the task part alone is too
   fast, it is scaled by s = min_i v_max,i / |q'_t,i| (its direction, the hand's direction
   of motion, kept; a per-joint clip would turn the hand off its path) and the redundant
   part dropped. A whole-velocity law (NEO, pink) is scaled as a whole;
2. **acceleration** (``a_max`` set, none by default since URDFs carry none): each joint's
   change from the last period's command is clipped to +-a_max h, the way drivers require it
   (a Franka stops with a reflex error otherwise);
3. **position:** joint dampers as the safety layer's box (`joint_box`): within
   ``JOINT_INFLUENCE_RAD`` of a limit the approach speed is at most
   eta (rho - rho_s) / (rho_i - rho_s), and never more than (rho - rho_s) / h, so one held step
   never crosses rho_s (rho the distance to the limit; a joint measured past its limit is
   driven back in at up to v_max).

The box lies within +-v_max, so position and velocity hold exactly
(``max |q'_i| / v_max,i <= 1``) and win over the acceleration limit where they conflict (a
measurement jump that puts a joint inside its damper band). With the safety layer, steps 1-2
shape the law's command before the QP, whose own box has the same dampers and velocity
limits, and step 3 (with 1) is applied to the QP's result (a no-op within the QP's
tolerance). URDF joints without a velocity limit get ``DEFAULT_VELOCITY_LIMIT``.

``limits="none"`` keeps the paper's unlimited laws (`reproduce` runs them): no block, no
measurement range check.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._checks import check_number
from ..exceptions import MeasurementError

if TYPE_CHECKING:
    from ..kinematics.robot import Robot

#: The `limits` setting: the URDF's velocity and position limits, or none (the paper's laws).
LIMIT_MODES = ("urdf", "none")
#: Joint dampers: stop rho_s [rad] inside each limit, act within rho_i [rad] of it.
JOINT_SAFE_RAD = 0.05
JOINT_INFLUENCE_RAD = 0.3
#: Joint damper gain eta [rad/s] (NEO's joint_velocity_damper gain).
JOINT_DAMPER_GAIN = 1.0
#: Joint velocity limit [rad/s] where the URDF gives none (0 or not finite).
DEFAULT_VELOCITY_LIMIT = 2.0
#: A measured angle further than this outside its joint's range is refused
#: (`MeasurementError`) [rad, or m for a prismatic joint]. No arm stands 0.35 rad (20 deg)
#: past its limit: such a value is a sensor fault, a unit error (degrees) or a wrong joint
#: order. A 0.3 rad glitch on a joint at its damper's stop (0.05 rad inside) stays accepted.
MEASUREMENT_TOL = 0.35

#: The bits of `JointLimits.apply`'s report: which limits changed the command.
VELOCITY, ACCELERATION, POSITION = 1, 2, 4
LIMIT_NAMES = ((VELOCITY, "velocity"), (ACCELERATION, "acceleration"), (POSITION, "position"))


def velocity_limits(robot: Robot) -> np.ndarray:
    """The URDF's joint velocity limits [rad/s]; `DEFAULT_VELOCITY_LIMIT` where it has none."""
    v = np.asarray(robot.model.velocityLimit, float).copy()
    bad = ~np.isfinite(v) | (v <= 0)
    v[bad] = DEFAULT_VELOCITY_LIMIT
    return v


def joint_box(
    q: np.ndarray, lower: np.ndarray, upper: np.ndarray, v_max: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(lb, ub) [rad/s]: +-v_max tightened by the joint dampers (module docstring, step 3)
    at configuration q; always lb <= ub and both within +-v_max."""
    span = JOINT_INFLUENCE_RAD - JOINT_SAFE_RAD
    rho_lo, rho_hi = q - lower, upper - q
    lb = np.where(
        rho_lo < JOINT_INFLUENCE_RAD,
        np.maximum(-v_max, -JOINT_DAMPER_GAIN * (rho_lo - JOINT_SAFE_RAD) / span),
        -v_max,
    )
    ub = np.where(
        rho_hi < JOINT_INFLUENCE_RAD,
        np.minimum(v_max, JOINT_DAMPER_GAIN * (rho_hi - JOINT_SAFE_RAD) / span),
        v_max,
    )
    lb = np.minimum(lb, v_max)
    ub = np.maximum(ub, -v_max)
    return np.minimum(lb, ub), np.maximum(lb, ub)


class JointLimits:
    """The limits block of a controller (module docstring).

    Args:
        robot: The arm (its position and velocity limits, joint names).
        h_s: The control period h [s] over which the command is held.
        a_max: The largest change of a joint's command per second [rad/s^2] (None: no
            acceleration limit).
    """

    def __init__(self, robot: Robot, h_s: float, a_max: float | None = None):
        self.h_s = check_number("h_s", h_s, lo=0.0, lo_open=True)
        self.a_max = None if a_max is None else check_number("a_max", a_max, lo=0.0, lo_open=True)
        self.v_max = velocity_limits(robot)
        self.lower, self.upper = robot.lower, robot.upper
        self.names = tuple(robot.model.names[1:])
        # per-joint floats of the period's fast path: v_max, and the interval strictly
        # inside which no damper acts
        self._v_max = self.v_max.tolist()
        self._range = list(
            zip(
                (self.lower - MEASUREMENT_TOL).tolist(),
                (self.upper + MEASUREMENT_TOL).tolist(),
                strict=True,
            )
        )
        self._inner = list(
            zip(
                (self.lower + JOINT_INFLUENCE_RAD).tolist(),
                (self.upper - JOINT_INFLUENCE_RAD).tolist(),
                strict=True,
            )
        )

    def describe(self) -> dict:
        """JSON-safe: what the block enforces (`run.resolved["limits"]`)."""
        return dict(
            mode="urdf",
            v_max=self.v_max.tolist(),
            lower=self.lower.tolist(),
            upper=self.upper.tolist(),
            a_max=self.a_max,
            joint_safe=JOINT_SAFE_RAD,
            joint_influence=JOINT_INFLUENCE_RAD,
            joint_damper_gain=JOINT_DAMPER_GAIN,
            measurement_tol=MEASUREMENT_TOL,
        )

    def check_measurement(self, q_meas: np.ndarray) -> None:
        """Refuse a measurement outside a joint's range by more than `MEASUREMENT_TOL`."""
        for i, ((lo, hi), x) in enumerate(zip(self._range, q_meas.tolist(), strict=True)):
            if not lo <= x <= hi:
                allowed = (float(self.lower[i]), float(self.upper[i]))
                raise MeasurementError(self.names[i], x, allowed, MEASUREMENT_TOL)

    def box(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lb, ub) [rad/s] at q: `joint_box`, and no held step past rho_s."""
        lb, ub = joint_box(q, self.lower, self.upper, self.v_max)
        h = self.h_s
        # a held step stops at rho_s (inside rho_s: no approach; joint_box drives it back)
        lb = np.maximum(lb, np.minimum(-(q - self.lower - JOINT_SAFE_RAD) / h, 0.0))
        ub = np.minimum(ub, np.maximum((self.upper - q - JOINT_SAFE_RAD) / h, 0.0))
        return lb, np.maximum(lb, ub)

    def shape(
        self, v: np.ndarray, v_prev: np.ndarray | None, task: np.ndarray | None = None
    ) -> tuple[np.ndarray, int]:
        """Steps 1-2 (velocity, acceleration): the command and the limits that bound.
        `task`: the command's task part (n,) (a null-space law's; None: a whole-velocity
        law's command, scaled as a whole)."""
        v, bound = self._scaled(v, task)
        if self.a_max is not None:
            prev = np.zeros_like(v) if v_prev is None else v_prev
            dv = self.a_max * self.h_s
            clipped = np.clip(v, prev - dv, prev + dv)
            if np.any(clipped != v):
                v, bound = clipped, bound | ACCELERATION
        return v, bound

    def hold(self, v: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, int]:
        """Steps 1 and 3 on a command at q (the safety QP's): velocity scaling, position box."""
        v, first = self._scaled(v)
        v, second = self._positioned(v, q)
        return v, first | second

    def apply(
        self,
        v: np.ndarray,
        q: np.ndarray,
        v_prev: np.ndarray | None,
        task: np.ndarray | None = None,
    ) -> tuple[np.ndarray, int]:
        """The command within every limit at q (steps 1-3) and the limits that bound."""
        v, first = self.shape(v, v_prev, task)
        v, second = self._positioned(v, q, first & VELOCITY != 0)
        return v, first | second

    def _worst(self, v: np.ndarray) -> float:
        """max_i |v_i| / v_max,i (Python floats: for n ~ 7 they beat numpy's per-call overhead:
        docs/design/measurements.md)."""
        return max([abs(x) / m for x, m in zip(v.tolist(), self._v_max, strict=True)])

    def _scaled(self, v: np.ndarray, task: np.ndarray | None = None) -> tuple[np.ndarray, int]:
        """Step 1: v within the velocity limits, the task part first (module docstring)."""
        worst = self._worst(v)
        if worst <= 1.0:
            return v, 0
        if task is None:
            return v * (1.0 / worst), VELOCITY
        v_t = task
        worst_t = self._worst(v_t)
        if worst_t >= 1.0:
            return v_t * (1.0 / worst_t), VELOCITY
        return v_t + null_share(v_t, v - v_t, self.v_max) * (v - v_t), VELOCITY

    def _positioned(
        self, v: np.ndarray, q: np.ndarray, scaled: bool = True
    ) -> tuple[np.ndarray, int]:
        """Step 3: v within the box at q (exactly within +-v_max; `POSITION` where a damper
        changed it). `scaled`: v may lie an ulp beyond v_max (False: v is within it, as a
        command whose max |v_i| / v_max,i <= 1 is)."""
        if all([lo < x < hi for (lo, hi), x in zip(self._inner, q.tolist(), strict=True)]):
            # no damper acts: the box is +-v_max
            return (np.clip(v, -self.v_max, self.v_max) if scaled else v), 0
        lb, ub = self.box(q)
        held = np.clip(v, lb, ub)
        inside = np.clip(v, -self.v_max, self.v_max)  # what velocity alone would give
        return held, POSITION if bool(np.any(held != inside)) else 0


def null_share(v_t: np.ndarray, v_n: np.ndarray, v_max: np.ndarray) -> float:
    """The largest alpha in [0, 1] with |v_t + alpha v_n| <= v_max on every joint, for a task
    part |v_t| <= v_max: each joint that v_n moves toward a bound allows
    (+-v_max - v_t) / v_n >= 0 of it."""
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(v_n > 0, v_max - v_t, -v_max - v_t) / v_n
    room = room[np.isfinite(room)]
    return float(min(1.0, room.min())) if room.size else 1.0


def limit_names(bound: int) -> tuple[str, ...]:
    """The names of the limits in a report of `JointLimits.apply` (() when none bound)."""
    return tuple(name for bit, name in LIMIT_NAMES if bound & bit)


__all__ = [
    "ACCELERATION",
    "DEFAULT_VELOCITY_LIMIT",
    "JOINT_DAMPER_GAIN",
    "JOINT_INFLUENCE_RAD",
    "JOINT_SAFE_RAD",
    "LIMIT_MODES",
    "MEASUREMENT_TOL",
    "POSITION",
    "VELOCITY",
    "JointLimits",
    "joint_box",
    "limit_names",
    "null_share",
    "velocity_limits",
]
