"""Problems from the field's formats: MoveIt's planning scenes and motion requests
(`moveit`), MotionBenchMaker's problem sets with their own robot models (`sets`, `models`), fetched
into the user's cache (`fetch`), each problem's validity on a model (`validity`) and its
reactive reaching task (`reaching`)."""

from .fetch import cache_dir, ensure_data
from .models import hold_joints
from .moveit import (
    MotionRequest,
    PlanningSceneFile,
    PoseGoal,
    load_motion_request,
    load_planning_scene,
    read_planning_scene,
)
from .reaching import planned_scenario, reaching_scenario
from .sets import (
    PROBLEM_SETS,
    Problem,
    ProblemSet,
    available,
    load_problems,
    problem_robot,
    problem_set,
    problem_sets,
)
from .validity import STATUSES, ProblemCheck, check_configurations

__all__ = [
    "PROBLEM_SETS",
    "STATUSES",
    "MotionRequest",
    "PlanningSceneFile",
    "PoseGoal",
    "Problem",
    "ProblemCheck",
    "ProblemSet",
    "available",
    "cache_dir",
    "check_configurations",
    "ensure_data",
    "hold_joints",
    "load_motion_request",
    "load_planning_scene",
    "load_problems",
    "problem_robot",
    "problem_set",
    "planned_scenario",
    "problem_sets",
    "reaching_scenario",
    "read_planning_scene",
]
