"""Problems from the field's formats: MoveIt's planning scenes and motion requests
(`moveit`)."""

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
    "load_motion_request",
    "load_planning_scene",
    "read_planning_scene",
]
