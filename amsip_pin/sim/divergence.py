"""No silent divergence: the guard that stops a run whose state blows up.

The kinematic plant integrates q' = q'_d exactly as commanded: it does not clip, stop or
saturate at the joint limits (the laws keep the arm inside them only through the GA's
clipped imaginary manipulator, and the dynamic plant only clips torques and velocities).
So an unstable loop (a gain too large for h_s, an unstable predictive K_v) shows as angles
that grow without bound, e.g. multi-preview with K_v = 1e6 /s reached 4e43 rad.

`DivergenceGuard.check` runs after every plant step and raises `DivergenceError` naming the
step, the time, the joint and the settings most likely at fault when

- the state is not finite (always), or
- an angle is further outside its limits than the joint's range (at least
  FAR_OUTSIDE_MIN [rad or m]): `lower - span <= q <= upper + span`, span = upper - lower;
  with `allow_unstable=True` (the user asked for an unstable loop) only beyond
  +-`Q_MAX` (1e6), where the kinematics refuse angles.

A sweep records such a run as status `diverged` (`amsip_pin.apps.sweeps.runner`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import DivergenceError
from ..kinematics.robot import Q_MAX

#: The smallest distance beyond a joint limit [rad or m] counted as "far outside".
FAR_OUTSIDE_MIN = 1.0
#: RK4 is stable for a decay rate lambda with lambda h <= ~2.785 (real axis).
RK4_STABLE_LH = 2.785
#: A joint-angle noise from which the measurements alone can throw the arm out [rad].
NOISE_SUSPECT_RAD = 0.3


@dataclass(frozen=True)
class DivergenceGuard:
    """Bounds of the angles and the gains to blame, for one run."""

    lo: np.ndarray  # (n,) lower limit - span
    hi: np.ndarray  # (n,) upper limit + span
    joints: tuple[str, ...]
    h_s: float
    gains: tuple[tuple[str, float], ...]  # (name, value [1/s]) of the run's gains
    check_limits: bool  # False: only |q| <= Q_MAX (allow_unstable=True)
    noise_std: float = 0.0

    @classmethod
    def of(cls, sim) -> DivergenceGuard:
        """The guard of a `Simulation` (its robot, settings and resolved K_v)."""
        robot, s = sim.scenario.robot, sim.settings
        span = np.maximum(robot.upper - robot.lower, FAR_OUTSIDE_MIN)
        gains = [("K_p", s.K_p)]
        if sim.law.K_v is not None:
            gains.insert(0, ("K_v", float(sim.law.K_v)))
        if s.controller == "gradient":
            gains.append(("gradient_gain", s.gradient_gain))
        return cls(
            lo=robot.lower - span,
            hi=robot.upper + span,
            joints=tuple(str(j) for j in robot.model.names[1:]),
            h_s=s.h_s,
            gains=tuple(gains),
            check_limits=not s.allow_unstable,
            noise_std=s.noise_std,
        )

    def check(self, k: int, q: np.ndarray) -> None:
        """Raise `DivergenceError` if the state q after step k is non-finite or far out."""
        finite = np.isfinite(q)
        lo, hi = (self.lo, self.hi) if self.check_limits else (-Q_MAX, Q_MAX)
        if (finite & (q >= lo) & (q <= hi)).all():  # one reduction: it runs every period
            return
        if not finite.all():
            j = int(np.argmin(finite))
            what = f"the state became non-finite (joint {self.joints[j]!r}: {q[j]})"
        elif not self.check_limits:
            j = int(np.argmax(np.abs(q)))
            what = f"joint {self.joints[j]!r} reached {q[j]:.4g}, beyond +-{Q_MAX:g}"
        else:
            excess = np.maximum(self.lo - q, q - self.hi)
            j = int(np.argmax(excess))
            what = (
                f"joint {self.joints[j]!r} reached {q[j]:.4g}, far outside its limits "
                f"(beyond [{self.lo[j]:.4g}, {self.hi[j]:.4g}]: the limits widened by the "
                "joint's range)"
            )
        raise DivergenceError(
            f"the run diverged at step {k} (t = {k * self.h_s:.4g} s): {what}. "
            f"Likely setting: {self.suspect()}",
            step=k,
            t=k * self.h_s,
        )

    def suspect(self) -> str:
        """The gains ranked by gain * h_s, and the advice: the largest gain when it passes
        RK4's stability bound, else a large noise_std, else the unstable loop asked for
        (allow_unstable), else the largest gain."""
        ranked = sorted(self.gains, key=lambda g: -g[1])
        parts = [f"{name}={v:.4g} /s (gain*h_s = {v * self.h_s:.3g})" for name, v in ranked]
        name, top = ranked[0]
        if top * self.h_s > RK4_STABLE_LH:
            advice = (
                f"RK4 at h_s={self.h_s:g} s is stable for gain*h_s below ~{RK4_STABLE_LH}: "
                f"lower {name} (or h_s)"
            )
        elif self.noise_std >= NOISE_SUSPECT_RAD:
            advice = (
                f"noise_std={self.noise_std:g} rad: the laws act on measurements that far "
                "off; lower noise_std"
            )
        elif not self.check_limits:
            advice = "allow_unstable=True ran a loop outside its stable K_v range; lower K_v"
        else:
            advice = f"lower {name} (or h_s)"
        return ", ".join(parts) + "; " + advice
