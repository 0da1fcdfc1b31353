"""amsip_pin: avoidance manipulability (AMSI/AMSIP), Multi-Preview and predictive
configuration control of redundant manipulators, on Pinocchio."""

from .evaluator import Evaluation, PopulationEvaluator
from .exceptions import (
    AmsipError,
    NonFiniteError,
    RobotLoadError,
    RunFileError,
    SceneError,
    SettingError,
    ShapeError,
    UnknownFrameError,
    UnknownRobotError,
    UnreachablePathError,
    ViewerError,
)
from .ga import GAResult, OneStepGA
from .manipulability import (
    amsi,
    avoidance_ellipsoids,
    avoidance_matrices,
    manipulability,
    shape_indices,
)
from .prediction import Predictor, noise_gain
from .results import Run, load_run
from .robot import Kinematics, LinkSegment, Robot, load_robot
from .scene import Box, Capsule, Scene, Sphere, amsip, link_distances
from .simulation import Scenario, StepFrame, scenario, simulate

__version__ = "0.1.0"

__all__ = [
    "AmsipError",
    "NonFiniteError",
    "RobotLoadError",
    "RunFileError",
    "SceneError",
    "SettingError",
    "ShapeError",
    "UnknownFrameError",
    "UnknownRobotError",
    "UnreachablePathError",
    "ViewerError",
    "avoidance_ellipsoids",
    "avoidance_matrices",
    "amsi",
    "manipulability",
    "shape_indices",
    "Kinematics",
    "LinkSegment",
    "Robot",
    "load_robot",
    "Box",
    "Capsule",
    "Scene",
    "Sphere",
    "amsip",
    "link_distances",
    "Predictor",
    "noise_gain",
    "Run",
    "load_run",
    "Scenario",
    "StepFrame",
    "scenario",
    "simulate",
    "Evaluation",
    "PopulationEvaluator",
    "GAResult",
    "OneStepGA",
    "__version__",
]
