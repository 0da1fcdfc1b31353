"""The simulation around the controller: the sensor, the plants (the `Plant` protocol and
registry; kinematic, dynamic, mujoco), the recorder, the divergence guard, and the loop that
composes them (`simulate`)."""

from . import dynamics, mujoco_plant  # noqa: F401  (register the dynamic and mujoco plants)
from .loop import Simulation, build_simulation, run_simulation, simulate
from .plant import (
    KinematicPlant,
    Plant,
    PlantSettings,
    PlantState,
    make_plant,
    plant_class,
    plant_names,
    register_plant,
    rk4_step,
)
from .recorder import Recorder, StepFrame
from .sensor import JointSensor

__all__ = [
    "JointSensor",
    "KinematicPlant",
    "Plant",
    "PlantSettings",
    "PlantState",
    "Recorder",
    "Simulation",
    "StepFrame",
    "build_simulation",
    "make_plant",
    "plant_class",
    "plant_names",
    "register_plant",
    "rk4_step",
    "run_simulation",
    "simulate",
]
