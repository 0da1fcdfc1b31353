"""The dynamic plant: the URDF's rigid-body dynamics (Pinocchio's ABA) under a joint servo.

Each control period the law's joint velocity q'_d (evaluated once, at the period's start,
with the measured angles: a zero-order hold) is clipped to the URDF's velocity limits and
integrated into a reference q_ref(t) = q_ref(t_k) + (t - t_k) q'_d. A computed-torque
servo at `servo_rate_hz` tracks it:

    tau = RNEA(q, q', a_des) + D q',   a_des = K_p (q_ref - q) + K_d (q'_d - q'),
    K_p = w^2, K_d = 2 w, w = 2 pi servo_bandwidth_hz,

so that, unsaturated, every joint's error obeys e'' + 2 w e' + w^2 e = 0: critically damped,
natural frequency w (10-90 % rise time 3.36 / w). Computed torque rather than PD with
gravity compensation: with the model's inertia the bandwidth is the same on every joint and
in every configuration, so "servo bandwidth" names one thing. tau is clipped to the URDF's
effort limits (counted as saturated servo steps) and held over the servo step, over which
the state (q, q') integrates M q'' = tau - C q' - g - D q' (ABA) by classical RK4: fourth
order, so free motion conserves energy to 4e-8 (relative) over 2 s at 1 kHz, where a
semi-implicit Euler step (one ABA call instead of four) drifts by 32 % in the same test (the
Coriolis forces depend on q'). D is the URDF's viscous joint damping.

The measured angles come from q of this state (noise as for the kinematic plant); the run
records the joint velocities q' and the torques tau at the control instants.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from .._checks import check_number
from ..avoidance.scene import Scene
from ..exceptions import RobotLoadError
from ..kinematics.robot import Robot
from .plant import PlantSettings, PlantState, register_plant, servo_steps

#: Default servo bandwidth [Hz] and rate [Hz].
SERVO_BANDWIDTH_HZ = 5.0
SERVO_RATE_HZ = 1000.0


def check_inertias(robot: Robot) -> None:
    """RobotLoadError unless every moving body has a positive mass and inertia."""
    m = robot.model
    bad = [
        m.names[j]
        for j in range(1, m.njoints)
        if m.inertias[j].mass <= 0 or np.linalg.eigvalsh(m.inertias[j].inertia).min() <= 0
    ]
    if bad or not np.all(np.linalg.eigvalsh(pin.crba(m, m.createData(), pin.neutral(m))) > 0):
        raise RobotLoadError(
            f"{robot.name} has no usable inertias for the dynamic plant (joints "
            f"{', '.join(bad) or 'all'} carry zero mass or a non-positive inertia); give the "
            "URDF <inertial> masses and inertias, or use plant='kinematic'"
        )


def check_limits(robot: Robot, plant: str = "dynamic") -> tuple[np.ndarray, np.ndarray]:
    """The URDF's effort [N m or N] and velocity [rad/s or m/s] limits, RobotLoadError
    unless all > 0 (the plant clips to them)."""
    effort = np.asarray(robot.model.effortLimit, float)
    velocity = np.asarray(robot.model.velocityLimit, float)
    for what, limit in (("effort", effort), ("velocity", velocity)):
        if not np.all(limit > 0):
            raise RobotLoadError(
                f"{robot.name}: the URDF's {what} limits {limit.tolist()} are not all > 0; "
                f"the {plant} plant clips to them (give every joint a positive limit)"
            )
    return effort, velocity


@register_plant("dynamic")
class DynamicPlant:
    """Rigid-body dynamics under a computed-torque joint servo (module docstring).

    Args:
        robot: The robot (its URDF's inertias, effort and velocity limits, damping).
        h_s: The control period h [s].
        servo_bandwidth_hz: The servo's natural frequency w / 2 pi [Hz] (> 0).
        servo_rate_hz: The servo rate [Hz]: a whole number of servo steps per period.
    """

    def __init__(
        self,
        robot: Robot,
        h_s: float,
        servo_bandwidth_hz: float = SERVO_BANDWIDTH_HZ,
        servo_rate_hz: float = SERVO_RATE_HZ,
    ):
        check_inertias(robot)
        self.model, self.data = robot.model, robot.model.createData()
        self.h_s = h_s
        bw = check_number("servo_bandwidth_hz", servo_bandwidth_hz, lo=0.0, lo_open=True)
        self.steps = servo_steps(h_s, servo_rate_hz)
        self.dt = h_s / self.steps
        w = 2.0 * np.pi * bw
        self.K_p, self.K_d = w * w, 2.0 * w
        self.effort, self.velocity = check_limits(robot)
        self.damping = np.asarray(self.model.damping, float)
        self._damped = bool(np.any(self.damping != 0))
        self.last_command: np.ndarray | None = None
        self.tau = np.zeros(self.model.nv)  # the torque at the last control instant
        self.saturated_steps = 0
        self.periods = 0  # control periods stepped since `initial`
        self.q_ref = np.zeros(self.model.nq)

    @classmethod
    def check_settings(cls, s: PlantSettings) -> None:
        """A whole number of servo steps per control period."""
        servo_steps(s.h_s, s.servo_rate_hz)

    @classmethod
    def from_settings(cls, s: PlantSettings, robot: Robot, scene: Scene | None) -> DynamicPlant:
        """The dynamic plant of `robot` (the scene is not simulated)."""
        return cls(robot, s.h_s, s.servo_bandwidth_hz, s.servo_rate_hz)

    def initial(self, q0: np.ndarray) -> PlantState:
        self.q_ref = np.array(q0, float)
        self.saturated_steps = self.periods = 0
        self.last_command = None
        self.tau = pin.rnea(
            self.model, self.data, q0, np.zeros(self.model.nv), np.zeros(self.model.nv)
        ).copy()
        return PlantState(q0.copy(), np.zeros(self.model.nv))

    def accel(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q'' of the arm under joint torques tau (ABA, with the viscous damping)."""
        if self._damped:
            tau = tau - self.damping * v
        return pin.aba(self.model, self.data, q, v, tau).copy()

    def servo(
        self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray
    ) -> tuple[np.ndarray, bool]:
        """Computed torque toward (q_ref, v_ref), clipped to the effort limits."""
        a_des = self.K_p * (q_ref - q) + self.K_d * (v_ref - v)
        tau = pin.rnea(self.model, self.data, q, v, a_des)
        if self._damped:
            tau = tau + self.damping * v
        if (np.abs(tau) > self.effort).any():
            return np.clip(tau, -self.effort, self.effort), True
        return tau.copy(), False

    def integrate(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """One servo step of (q, q') by classical RK4, tau held."""
        dt, acc = self.dt, self.accel
        h2, h6 = 0.5 * dt, dt / 6.0
        a1 = acc(q, v, tau)
        v2 = v + h2 * a1
        a2 = acc(q + h2 * v, v2, tau)
        v3 = v + h2 * a2
        a3 = acc(q + h2 * v2, v3, tau)
        v4 = v + dt * a3
        a4 = acc(q + dt * v3, v4, tau)
        return q + h6 * (v + 2.0 * (v2 + v3) + v4), v + h6 * (a1 + 2.0 * (a2 + a3) + a4)

    def motion(self, state: PlantState, v_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What the run records at a control instant: the joint velocities and the torque
        the servo applies then (after the last period: toward the final reference)."""
        assert state.v is not None
        if self.last_command is not v_cmd:  # the final instant: no step follows
            v_ref = np.clip(v_cmd, -self.velocity, self.velocity)
            self.tau = self.servo(state.q, state.v, self.q_ref, v_ref)[0]
        return state.v, self.tau

    def step(
        self,
        t: float,
        state: PlantState,
        command: Callable[[float, np.ndarray], np.ndarray],
        first: np.ndarray | None = None,
    ) -> tuple[PlantState, np.ndarray]:
        """One control period: the command at its start (`first`: command(t, state.q), when
        the caller has it already), clipped to the velocity limits, then the servo steps."""
        v0 = command(t, state.q) if first is None else first
        v_cmd = np.clip(v0, -self.velocity, self.velocity)
        self.last_command = v_cmd
        q, v = state.q, state.v
        assert v is not None
        dt = self.dt
        q_ref = self.q_ref
        step_ref = dt * v_cmd
        for i in range(self.steps):
            tau, sat = self.servo(q, v, q_ref, v_cmd)
            self.saturated_steps += sat
            if i == 0:
                self.tau = tau
            q, v = self.integrate(q, v, tau)
            q_ref = q_ref + step_ref
        self.q_ref = self.q_ref + self.h_s * v_cmd
        self.periods += 1
        return PlantState(q, v), v_cmd

    def resolved(self) -> dict[str, int]:
        """What the run adds to `Run.resolved`: the servo steps whose torque was clipped to
        the effort limits, of all servo steps."""
        return {
            "saturated_servo_steps": self.saturated_steps,
            "servo_steps": self.steps * self.periods,
        }
