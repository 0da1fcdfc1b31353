"""The simulation around the controller: the sensor, the plants (kinematic, dynamic), the
recorder, the divergence guard, and the loop that composes them (`simulate`)."""

from .loop import Simulation, build_simulation, run_simulation, simulate
from .plant import KinematicPlant, PlantState, rk4_step
from .recorder import Recorder, StepFrame
from .sensor import JointSensor

__all__ = [
    "JointSensor",
    "KinematicPlant",
    "PlantState",
    "Recorder",
    "Simulation",
    "StepFrame",
    "build_simulation",
    "rk4_step",
    "run_simulation",
    "simulate",
]
