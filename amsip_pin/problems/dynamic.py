"""An obstacle the planner never saw: a sphere that crosses a planned motion at mid-motion
(MotionBenchMaker's problems posed ``dynamic``, `apps.studies.mbm`).

The generator, seeded: at the plan's middle t_m = T / 2 the arm is at q(t_m); one of its
points (the hand, or a link point of `Robot.link_frames`, drawn uniformly) is the crossing
point c. The sphere's radius is drawn uniformly in `RADIUS_M`, its speed v in `SPEED_M_S`,
its direction u uniformly on the horizontal circle (a hand-like pass across the workspace),
and it moves along the line through c,

    p(t) = c + v u (t - t_m),

so it is at c at mid-motion and starts v t_m before it (0.2-0.5 m/s over half the motion:
from outside the arm's reach for the longer motions). Planned around the scene without it,
the arm meets it only through the controller.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..avoidance.scene import Moving, Sphere
from ..kinematics.robot import Robot
from ..planning.motion import PlannedPath
from ..scenarios.paths import LinePath

#: The sphere's radius range [m].
RADIUS_M = (0.05, 0.10)
#: Its speed range [m/s].
SPEED_M_S = (0.2, 0.5)


def crossing_sphere(
    robot: Robot, planned: PlannedPath, duration_s: float, seed: int | Sequence[int] = 0
) -> Moving:
    """The sphere that crosses `planned` at its middle (module docstring), moving for
    `duration_s` [s] (the run's length); `seed`: numpy's `default_rng` seed (an int or a
    sequence of ints)."""
    rng = np.random.default_rng(seed)
    t_m = 0.5 * planned.duration_s
    frames = (robot.hand_frame, *robot.link_frames)
    frame = frames[int(rng.integers(len(frames)))]
    c = robot.frame_position(planned.q(t_m), frame)
    radius = float(rng.uniform(*RADIUS_M))
    speed = float(rng.uniform(*SPEED_M_S))
    phi = float(rng.uniform(0.0, 2.0 * np.pi))
    u = np.array([np.cos(phi), np.sin(phi), 0.0])
    start = c - speed * t_m * u
    end = start + speed * duration_s * u
    path = LinePath(tuple(start), tuple(end), duration_s)
    return Moving(Sphere(tuple(start), radius), path)


__all__ = ["RADIUS_M", "SPEED_M_S", "crossing_sphere"]
