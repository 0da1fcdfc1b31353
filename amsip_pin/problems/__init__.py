"""Problems from the field's formats: MoveIt's planning scenes and motion requests
(`moveit`), and the problem sets' data, fetched into the user's cache (`fetch`)."""

from .fetch import cache_dir, ensure_data
from .moveit import (
    MotionRequest,
    PlanningSceneFile,
    PoseGoal,
    load_motion_request,
    load_planning_scene,
    read_planning_scene,
)

__all__ = [
    "MotionRequest",
    "PlanningSceneFile",
    "PoseGoal",
    "cache_dir",
    "ensure_data",
    "load_motion_request",
    "load_planning_scene",
    "read_planning_scene",
]
