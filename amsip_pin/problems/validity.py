"""Whether a problem can be posed to a robot model: its start and goal within the joint
limits and free of collision with the scene and with itself.

A problem set is made and checked with one model (MotionBenchMaker's Panda: robowflex's
meshes and limits); another model of the same arm (example-robot-data's Panda: other
collision meshes, fingers and tighter limits) can find a start or goal in collision or out
of range. Such a problem says nothing about a controller, so a benchmark counts it apart:
`ProblemCheck.status` is the first failure in the order of `STATUSES`, "ok" for none.

Collision is a signed whole-body distance below 0 (`avoidance.body.BodyDistances`: coal on
the robot's collision geometry, meshes as their convex hulls, which contain them, so a hull
can report a touch a mesh would clear by up to the hull's offset, 0.38 mm on the Panda),
against the scene's primitives and between the robot's allowed self pairs (its SRDF).
Limits are exact: q < lower or q > upper.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..avoidance.body import BodyDistances
from ..avoidance.scene import Scene, check_scene
from ..kinematics.robot import Robot, check_robot

#: The statuses, in the order they are tested.
STATUSES = (
    "ok",
    "start_outside_limits",
    "start_in_collision",
    "goal_outside_limits",
    "goal_in_collision",
)


class ProblemCheck(NamedTuple):
    """A problem's start and goal checked on one robot model (`check_configurations`).
    Clearances are signed (negative: penetration), inf where there is nothing to meet."""

    status: str  # one of STATUSES
    start_clearance_m: float  # [m] smallest distance of the start to the scene
    start_self_clearance_m: float  # [m] smallest distance of its allowed self pairs
    goal_clearance_m: float  # [m] the same at the goal
    goal_self_clearance_m: float  # [m]
    start_limit_excess: float  # [rad] how far the start is outside the limits (0 within)
    goal_limit_excess: float  # [rad] the same for the goal

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def start_margin_m(self) -> float:
        """The start's smallest distance [m], to the scene or to itself."""
        return min(self.start_clearance_m, self.start_self_clearance_m)

    @property
    def goal_margin_m(self) -> float:
        """The goal's smallest distance [m], to the scene or to itself."""
        return min(self.goal_clearance_m, self.goal_self_clearance_m)


def limit_excess(robot: Robot, q: np.ndarray) -> float:
    """How far q (n,) lies outside the robot's joint limits [rad] (0 within)."""
    below, above = robot.lower - q, q - robot.upper
    return float(max(0.0, below.max(), above.max()))


def check_configurations(robot: Robot, scene: Scene | None, q_start, q_goal) -> ProblemCheck:
    """Check a start and a goal (n,) [rad] against `robot`'s limits and collision geometry
    and the scene (module docstring)."""
    robot = check_robot(robot)
    scene = check_scene(scene)
    Q, _ = robot.check_q(np.stack([np.asarray(q_start, float), np.asarray(q_goal, float)]))
    d_obs, d_self = BodyDistances(robot, scene).clearances(Q)
    excess = [limit_excess(robot, q) for q in Q]
    failed = [
        excess[0] > 0,
        min(d_obs[0], d_self[0]) < 0,
        excess[1] > 0,
        min(d_obs[1], d_self[1]) < 0,
    ]
    status = next((s for s, bad in zip(STATUSES[1:], failed, strict=True) if bad), "ok")
    return ProblemCheck(
        status=status,
        start_clearance_m=float(d_obs[0]),
        start_self_clearance_m=float(d_self[0]),
        goal_clearance_m=float(d_obs[1]),
        goal_self_clearance_m=float(d_self[1]),
        start_limit_excess=excess[0],
        goal_limit_excess=excess[1],
    )
