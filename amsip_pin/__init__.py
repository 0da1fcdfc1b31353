"""amsip_pin: avoidance manipulability (AMSI/AMSIP), Multi-Preview and predictive
configuration control of redundant manipulators, on Pinocchio."""

from typing import Any

from . import problems as problems  # ap.problems: the problem sets
from ._version import __version__
from .avoidance.body import body_clearance, self_clearance
from .avoidance.manipulability import (
    amsi,
    avoidance_ellipsoids,
    avoidance_matrices,
    manipulability,
    shape_indices,
)
from .avoidance.scene import Box, Capsule, Cylinder, Moving, Scene, Sphere, amsip, link_distances
from .control import Controller, ControllerSettings, StepInfo
from .estimation import Predictor, noise_gain
from .exceptions import (
    AmsipError,
    ControllerStateError,
    DivergenceError,
    DTypeError,
    GeometryWarning,
    MeasurementError,
    MissingExtraError,
    NonFiniteError,
    NotACloneError,
    PathWarning,
    PlanningError,
    ProblemDataError,
    ProblemFileError,
    ResourceError,
    RobotLoadError,
    RunFileError,
    SafetyError,
    SceneError,
    SettingError,
    ShapeError,
    SweepError,
    TimingError,
    UnknownFrameError,
    UnknownRobotError,
    UnreachablePathError,
    ViewerError,
)
from .kinematics.robot import Kinematics, LinkSegment, Robot, load_robot
from .planning.evaluator import Evaluation, PopulationEvaluator
from .planning.ga import GAOptions, GAResult, OneStepGA
from .planning.motion import PlannedPath, plan
from .problems import MotionRequest, load_motion_request, load_planning_scene
from .results import Run, load_run
from .scenarios import (
    ArcPath,
    JointPath,
    LinePath,
    PosePath,
    Scenario,
    make_scenario,
    random_scenes,
    register_scenario,
    scenario,
)
from .sim import StepFrame, simulate
from .sim.settings import SimSettings


def sweep(spec, out, client=None, **options) -> Any:
    """Run a parameter sweep (`amsip_pin.apps.sweeps.sweep`: a TOML path, a spec dict or a
    `SweepSpec`, into the folder `out`; `client`: a `dask.distributed.Client`, None for a
    LocalCluster). Imports Dask and pyarrow only when called: `MissingExtraError` without
    the `sweep` extra (pip install amsip_pin[sweep])."""
    from .apps.sweeps import sweep as run_sweep

    return run_sweep(spec, out, client=client, **options)


__all__ = [
    "AmsipError",
    "ControllerStateError",
    "TimingError",
    "Controller",
    "ControllerSettings",
    "StepInfo",
    "DivergenceError",
    "DTypeError",
    "MeasurementError",
    "MissingExtraError",
    "NonFiniteError",
    "NotACloneError",
    "PlanningError",
    "GeometryWarning",
    "PathWarning",
    "ProblemDataError",
    "ProblemFileError",
    "ResourceError",
    "RobotLoadError",
    "RunFileError",
    "SafetyError",
    "SceneError",
    "SettingError",
    "ShapeError",
    "SweepError",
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
    "Cylinder",
    "Moving",
    "Scene",
    "Sphere",
    "amsip",
    "link_distances",
    "MotionRequest",
    "load_motion_request",
    "load_planning_scene",
    "body_clearance",
    "self_clearance",
    "Predictor",
    "noise_gain",
    "Run",
    "load_run",
    "Scenario",
    "SimSettings",
    "StepFrame",
    "ArcPath",
    "JointPath",
    "LinePath",
    "PosePath",
    "make_scenario",
    "random_scenes",
    "register_scenario",
    "scenario",
    "simulate",
    "sweep",
    "Evaluation",
    "PopulationEvaluator",
    "GAOptions",
    "GAResult",
    "OneStepGA",
    "PlannedPath",
    "plan",
    "__version__",
]
