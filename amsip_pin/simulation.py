"""Former home of the simulation; it lives in `amsip_pin.sim` (and IK in `amsip_pin.ik`) now.
Kept as an alias so that ``from amsip_pin.simulation import simulate`` keeps working."""

from .control import default_mask
from .ik import HandKinematics, solve_ik
from .sim import (
    ONLINE_GA_OPTIONS,
    SCENARIOS,
    ArcPath,
    LinePath,
    Scenario,
    SimSettings,
    StepFrame,
    check_reachable,
    rk4_step,
    scenario,
    simulate,
)

__all__ = [
    "ONLINE_GA_OPTIONS",
    "SCENARIOS",
    "ArcPath",
    "HandKinematics",
    "LinePath",
    "Scenario",
    "SimSettings",
    "StepFrame",
    "check_reachable",
    "default_mask",
    "rk4_step",
    "scenario",
    "simulate",
    "solve_ik",
]
