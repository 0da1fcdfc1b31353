"""A reactive reaching task from a start and a goal configuration: the hand's straight path
from the start's pose to the goal's, timed from a hand speed, then held.

The hand moves along `ap.PosePath` (a straight line, the rotation along the geodesic, both
at constant rates) in

    T = max(min_move_s, |p_goal - p_start| / hand_speed_m_s, angle / angular_speed_rad_s)

(angle: the rotation angle between the two hand orientations), then holds the goal pose for
`hold_s`: the scenario lasts T + hold_s. The defaults: 0.1 m/s (`HAND_SPEED_M_S`), at most
0.5 rad/s (`ANGULAR_SPEED_RAD_S`), at least 1 s (`MIN_MOVE_S`), held 2 s (`HOLD_S`). The
scenario starts at the start configuration and records the goal configuration as its
null-space posture target (`Scenario.q_posture`): the hand path fixes the pose, not the arm's
configuration along it, and a redundant arm can reach the goal pose in another one. The
posture reference on the way (`Scenario.posture`) is the joint-space line from the start
configuration to the goal's over the same T (`ap.JointPath`), so the null-space term draws
the arm along the configurations between the two as the hand moves, never toward the goal's
configuration while the hand is still near the start (the design notes' problem-sets page
compares the two on MotionBenchMaker's problems).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .._checks import check_number
from ..avoidance.scene import Scene
from ..exceptions import SettingError
from ..kinematics.pose import POSE_AXES, POSITION_AXES
from ..kinematics.robot import Robot, check_robot
from ..planning.motion import HandPath, PlannedPath
from ..scenarios.library import Scenario, make_scenario
from ..scenarios.paths import JointPath, LinePath, PosePath

#: Hand speed along the straight line [m/s].
HAND_SPEED_M_S = 0.1
#: Largest angular speed of the hand [rad/s].
ANGULAR_SPEED_RAD_S = 0.5
#: Shortest motion [s] (a goal next to the start still takes this long).
MIN_MOVE_S = 1.0
#: Time the goal pose is held after the motion [s].
HOLD_S = 2.0
#: The hand tasks: the pose (position and orientation) or the position alone.
TASKS = ("pose", "position")


def reaching_scenario(
    robot: Robot,
    scene: Scene | None,
    q_start,
    q_goal,
    *,
    hand_speed_m_s: float = HAND_SPEED_M_S,
    angular_speed_rad_s: float = ANGULAR_SPEED_RAD_S,
    min_move_s: float = MIN_MOVE_S,
    hold_s: float = HOLD_S,
    task: str = "pose",
    name: str = "reach",
    check_path: bool = True,
) -> Scenario:
    """The reaching task from `q_start` to `q_goal` (n,) [rad] (module docstring).

    Args:
        robot: The robot; with ``task="pose"`` a copy with the pose task axes (0-5) runs the
            task, with "position" one with (0, 1, 2).
        scene: The obstacles (None: none).
        q_start, q_goal: Configurations within the joint limits [rad].
        hand_speed_m_s: The hand's speed along the line [m/s] > 0.
        angular_speed_rad_s: The largest angular speed [rad/s] > 0 ("pose" task).
        min_move_s: The shortest motion [s] > 0.
        hold_s: How long the goal pose is held [s] >= 0.
        task: "pose" (an `ap.PosePath`) or "position" (an `ap.LinePath` of the hand origin).
        name: The scenario's name.
        check_path: Check that IK reaches the path (`make_scenario`).
    """
    robot = check_robot(robot)
    v = check_number("hand_speed_m_s", hand_speed_m_s, lo=0.0, lo_open=True)
    w = check_number("angular_speed_rad_s", angular_speed_rad_s, lo=0.0, lo_open=True)
    t_min = check_number("min_move_s", min_move_s, lo=0.0, lo_open=True)
    hold = check_number("hold_s", hold_s, lo=0.0)
    if task not in TASKS:
        raise SettingError("task", task, " | ".join(TASKS))
    axes = POSE_AXES if task == "pose" else POSITION_AXES
    if robot.task_axes != axes:
        robot = dataclasses.replace(robot, task_axes=axes)
    q_start, q_goal = (np.array(robot.check_q(q)[0][0]) for q in (q_start, q_goal))
    start, goal = robot.hand_pose(q_start), robot.hand_pose(q_goal)
    dp = float(np.linalg.norm(goal.translation - start.translation))
    path: PosePath | LinePath
    if task == "pose":
        path = PosePath(start, goal, 1.0)  # its angle, then the real duration
        T = max(t_min, dp / v, path.angle_rad / w)
        path = PosePath(start, goal, T)
    else:
        T = max(t_min, dp / v)
        path = LinePath(tuple(start.translation), tuple(goal.translation), T)
    return make_scenario(
        robot,
        scene,
        path,
        T + hold,
        q0=q_start,
        name=name,
        check_path=check_path,
        q_posture=q_goal,
        posture=JointPath(tuple(q_start), tuple(q_goal), T),
    )


def planned_scenario(
    robot: Robot,
    scene: Scene | None,
    planned: PlannedPath,
    *,
    hold_s: float = HOLD_S,
    task: str = "pose",
    name: str = "plan",
) -> Scenario:
    """The task of tracking a plan (`ap.plan`): the hand along the plan's hand path
    (`PlannedPath.path`, the hand's motion along q(t)), then held `hold_s` [s] at the goal;
    q0 the plan's start, its q(t) the posture reference (`Scenario.posture`) and its end the
    posture target, so the laws that take a posture follow the planned configurations in
    their null space (``posture_gain=0`` leaves the AMSIP laws their own).

    Args:
        robot: The robot; with ``task="pose"`` a copy with the pose task axes runs the task.
        scene: The obstacles (None: none).
        planned: The plan.
        hold_s: How long the goal is held [s] >= 0.
        task: "pose" | "position".
        name: The scenario's name.
    """
    robot = check_robot(robot)
    hold = check_number("hold_s", hold_s, lo=0.0)
    if task not in TASKS:
        raise SettingError("task", task, " | ".join(TASKS))
    axes = POSE_AXES if task == "pose" else POSITION_AXES
    if robot.task_axes != axes:
        robot = dataclasses.replace(robot, task_axes=axes)
    W = planned.waypoints
    T = planned.duration_s
    return make_scenario(
        robot,
        scene,
        HandPath(robot, planned.timed),
        T + hold,
        q0=W[0],
        name=name,
        check_path=False,
        q_posture=W[-1],
        posture=planned.reference,
    )
