"""amsip_pin: avoidance manipulability (AMSI/AMSIP), Multi-Preview and predictive
configuration control of redundant manipulators, on Pinocchio."""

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
from .manipulability import (
    avoidance_ellipsoids,
    avoidance_matrices,
    amsi,
    manipulability,
    shape_indices,
)
from .robot import Kinematics, LinkSegment, Robot, load_robot
from .scene import Box, Capsule, Scene, Sphere, amsip, link_distances

__version__ = "0.1.0"

__all__ = [
    "AmsipError", "NonFiniteError", "RobotLoadError", "RunFileError", "SceneError",
    "SettingError", "ShapeError", "UnknownFrameError", "UnknownRobotError",
    "UnreachablePathError", "ViewerError",
    "avoidance_ellipsoids", "avoidance_matrices", "amsi", "manipulability", "shape_indices",
    "Kinematics", "LinkSegment", "Robot", "load_robot",
    "Box", "Capsule", "Scene", "Sphere", "amsip", "link_distances",
    "__version__",
]
