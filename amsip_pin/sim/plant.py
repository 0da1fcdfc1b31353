"""The manipulator block: the `Plant` protocol, its settings and registry (the `plant`
setting), and the kinematic plant (the arm follows q' = q'_d exactly; the default).

A plant is one class with the `Plant` methods and two class methods, `check_settings`
(refuse `PlantSettings` it cannot run with, when the run's settings are made) and
`from_settings` (the plant of a run), registered by name with `register_plant`: the
kinematic plant here, the dynamic one in `sim.dynamics`, MuJoCo's in `sim.mujoco_plant`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, TypeVar

import numpy as np

from .._checks import check_number
from .._registry import Registry
from ..exceptions import SettingError

if TYPE_CHECKING:
    from ..avoidance.scene import Scene
    from ..kinematics.robot import Robot

#: Fastest servo rate of the dynamic plant [Hz] (real joint servos run at <= 40 kHz; each
#: servo step is one ABA call).
MAX_SERVO_RATE_HZ = 1e6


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


@dataclass(frozen=True)
class PlantSettings:
    """What a plant reads of a run's settings (`SimSettings.plant_settings`), checked by
    the plant's `check_settings` at construction.

    Attributes:
        plant: The registered plant's name.
        h_s: The control period h [s].
        servo_bandwidth_hz: The joint servo's bandwidth [Hz] (dynamic and mujoco plants).
        servo_rate_hz: The servo rate [Hz] (dynamic and mujoco plants).
    """

    plant: str = "kinematic"
    h_s: float = 0.03
    servo_bandwidth_hz: float = 5.0
    servo_rate_hz: float = 1000.0

    def __post_init__(self) -> None:
        plant_class(self.plant).check_settings(self)


class Plant(Protocol):
    """The manipulator a run steps: `initial`, then `step` once per control period.

    `last_command` is the joint velocity the arm executed over the last step [rad/s]
    (None before the first step); it reaches the estimator as `Controller.step`'s `applied`.
    """

    last_command: np.ndarray | None

    def initial(self, q0: np.ndarray) -> PlantState:
        """The state at the start of a run (the arm at rest at q0)."""
        ...

    def step(
        self,
        t: float,
        state: PlantState,
        command: Callable[[float, np.ndarray], np.ndarray],
        first: np.ndarray | None = None,
    ) -> tuple[PlantState, np.ndarray]:
        """The state after one control period under `command` (stage time, true stage
        angles) -> q'_d, and the joint velocity commanded at its start."""
        ...

    def motion(self, state: PlantState, v_cmd: np.ndarray) -> tuple[np.ndarray, Any]:
        """What the run records at a control instant: (joint velocities, torques or None)."""
        ...

    def resolved(self) -> dict[str, Any]:
        """What the run adds to `Run.resolved` after its last step."""
        ...


class PlantType(Protocol):
    """A registered plant class: its settings check and its constructor from settings."""

    def check_settings(self, s: PlantSettings) -> None:
        """Refuse settings this plant cannot run with (SettingError)."""
        ...

    def from_settings(self, s: PlantSettings, robot: Robot, scene: Scene | None) -> Plant:
        """The plant of a run."""
        ...


#: The plants by name (the `plant` setting), in registration order.
PLANTS: Registry[PlantType] = Registry("plant")
P = TypeVar("P")


def register_plant(name: str) -> Callable[[P], P]:
    """Class decorator: make a plant class (`PlantType`) available as plant `name`."""

    def add(cls: P) -> P:
        PLANTS.add(name, cls)  # type: ignore[arg-type]
        return cls

    return add


def plant_class(name: str) -> PlantType:
    """The plant registered as `name` (SettingError listing the names)."""
    return PLANTS[name]


def plant_names() -> tuple[str, ...]:
    """Every registered plant name, in registration order."""
    return PLANTS.names()


def make_plant(s: PlantSettings, robot: Robot, scene: Scene | None) -> Plant:
    """The plant of `s` for `robot` in `scene`."""
    return plant_class(s.plant).from_settings(s, robot, scene)


def servo_steps(h_s: float, servo_rate_hz: float) -> int:
    """Servo steps per control period (SettingError unless a whole number >= 1)."""
    rate = check_number("servo_rate_hz", servo_rate_hz, lo=0.0, lo_open=True)
    n = h_s * rate
    if abs(n - round(n)) > 1e-9 * max(1.0, n) or round(n) < 1:
        raise SettingError(
            "servo_rate_hz",
            servo_rate_hz,
            f"a whole number of servo steps per control period h_s = {h_s} s "
            f"(h_s x rate = {n:g}), e.g. {1.0 / h_s * max(1, round(n)):g}",
        )
    return int(round(n))


@register_plant("kinematic")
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

    @classmethod
    def check_settings(cls, s: PlantSettings) -> None:
        """Every setting runs (the servo settings are not used)."""
        return None

    @classmethod
    def from_settings(cls, s: PlantSettings, robot: Robot, scene: Scene | None) -> KinematicPlant:
        """The kinematic plant at step `s.h_s`."""
        return cls(s.h_s)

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

    def resolved(self) -> dict[str, Any]:
        """What the run adds to `Run.resolved`: nothing for this plant."""
        return {}
