"""Scenarios: a robot, its scene, a hand path and q0. Paths (`paths`), the named scenarios
and their registry (`library`), and reproducible random scenes (`generator`)."""

from .generator import random_scene, random_scenes
from .library import (
    SCENARIOS,
    Scenario,
    check_reachable,
    make_scenario,
    register_scenario,
    scenario,
    scenario_names,
    scenario_of,
)
from .paths import ArcPath, JointPath, LinePath, PosePath

__all__ = [
    "SCENARIOS",
    "ArcPath",
    "JointPath",
    "LinePath",
    "PosePath",
    "Scenario",
    "check_reachable",
    "make_scenario",
    "random_scene",
    "random_scenes",
    "register_scenario",
    "scenario",
    "scenario_names",
    "scenario_of",
]
