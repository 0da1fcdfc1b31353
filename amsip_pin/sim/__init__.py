"""The simulation as the paper's blocks (Fig. 3): settings, scenarios and paths, the sensor,
the planner, the plant, the recorder, and the loop that composes them."""

from .loop import POSITIONAL, Simulation, build_simulation, run_simulation, simulate
from .paths import ArcPath, LinePath
from .planner import PreviewPlanner
from .plant import KinematicPlant, PlantState, rk4_step
from .recorder import Recorder, StepFrame
from .scenarios import (
    SCENARIOS,
    Scenario,
    check_reachable,
    make_scenario,
    register_scenario,
    scenario,
    scenario_names,
    scenario_of,
)
from .scene_generator import random_scene, random_scenes
from .sensor import JointSensor
from .settings import ONLINE_GA_OPTIONS, SimSettings

__all__ = [
    "ONLINE_GA_OPTIONS",
    "POSITIONAL",
    "SCENARIOS",
    "ArcPath",
    "JointSensor",
    "KinematicPlant",
    "LinePath",
    "PlantState",
    "PreviewPlanner",
    "Recorder",
    "Scenario",
    "SimSettings",
    "Simulation",
    "StepFrame",
    "build_simulation",
    "check_reachable",
    "make_scenario",
    "random_scene",
    "random_scenes",
    "register_scenario",
    "rk4_step",
    "run_simulation",
    "scenario",
    "scenario_names",
    "scenario_of",
    "simulate",
]
