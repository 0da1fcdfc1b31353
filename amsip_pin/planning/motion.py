"""`plan`: a collision-free joint path between two configurations, by OMPL (the ``[plan]``
extra), on the whole-body collision model, timed within the joint limits.

**The model.** The validity check is the runs' whole-body clearance (`planning.validity`:
the URDF's collision geometry against the scene, cylinders exact, and the self pairs the
SRDF allows, by coal, with the broad phase as cut-off): a configuration is valid within the
joint limits at clearance >= `margin_m` from the scene and from itself. OMPL checks the
motion between two states at steps of at most `step_rad` of joint-space distance (its
state-validity resolution); after planning the whole timed path is checked again at that
step, every pair exact, and its smallest clearance reported (`PlannedPath.min_clearance_m`).
Between two checked states a point of the arm at distance r from a joint axis moves at most
r x step_rad (1.2 cm for the Panda's reach at 0.01 rad): the margin covers that motion where
it exceeds it (the recorded clearance says what the path keeps).

**The planner.** RRTConnect (``planner="rrtconnect"``) or AORRTC (``"aorrtc"``, asymptotically
optimal, runs its whole budget), then OMPL's path simplification (to convergence, not to a
time budget, so its result depends only on the seed). OMPL runs in a child process
(`planning._ompl_run`): OMPL's random seed can be set only once per process, so a plan
repeats for its seed only there; OMPL's console output reaches `logging` (logger
``amsip_pin.plan``: its Info and Debug lines at DEBUG, Warning at WARNING, Error at ERROR),
and nanobind's leak report at the child's exit (OMPL 2.0's bindings leak their planner
objects) is logged at DEBUG, never printed.

**The timing.** `planning.timing.TimedPath`: every segment rest to rest on its line, within
`velocity_scale` x the URDF's velocity limits and `a_max`.
"""

from __future__ import annotations

import logging
import os
import pickle
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from importlib.util import find_spec
from pathlib import Path

import numpy as np

from .._checks import check_array, check_int, check_number
from ..avoidance.scene import Scene, check_scene
from ..exceptions import MissingExtraError, PlanningError, SettingError
from ..kinematics.robot import Robot, check_robot
from ._ompl_run import Job
from .timing import TimedPath
from .validity import StateValidity

#: The planners by name.
PLANNERS = ("rrtconnect", "aorrtc")
#: Default clearance a planned configuration keeps [m].
MARGIN_M = 0.005
#: Largest joint-space step between checked states [rad] (module docstring).
STEP_RAD = 0.01
#: Default fraction of the URDF velocity limits the timed path uses.
VELOCITY_SCALE = 0.5
#: Default acceleration limit of the timed path [rad/s^2].
A_MAX = 2.0
#: The child process's time beyond the planning budget (its start, imports and the
#: simplification) before it is stopped [s].
CHILD_GRACE_S = 120.0

_log = logging.getLogger("amsip_pin.plan")
_LEVELS = {"Error": logging.ERROR, "Warning": logging.WARNING}


@dataclass(frozen=True, eq=False)
class PlannedPath:
    """A planned, timed joint path and what it took (`plan`).

    Attributes:
        robot: The arm it was planned for.
        timed: The timed path, t -> (q, q') (`planning.timing.TimedPath`).
        planner: The planner's name.
        planning_s: OMPL's time: the search and the simplification [s].
        wall_s: The whole `plan` call, the child process's start included [s].
        checks: The validity checks made while planning.
        check_us: Their mean time [us].
        margin_m: The clearance asked for [m].
        min_clearance_m: The smallest whole-body clearance along the timed path, checked at
            `STEP_RAD` steps, every pair exact [m].
        seed: The seed it was planned with.
    """

    robot: Robot
    timed: TimedPath
    planner: str
    planning_s: float
    wall_s: float
    checks: int
    check_us: float
    margin_m: float
    min_clearance_m: float
    seed: int

    @property
    def waypoints(self) -> np.ndarray:
        """(k, n) the simplified path's configurations [rad]."""
        return self.timed.waypoints

    @property
    def duration_s(self) -> float:
        """The timed path's duration [s]."""
        return self.timed.duration_s

    def q(self, t: float) -> np.ndarray:
        """The joint reference q(t) (n,) [rad] (held at the ends)."""
        return self.timed(t)[0]

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q(t), q'(t)): a posture reference (`Scenario.posture`)."""
        return self.timed(t)

    @property
    def path(self) -> HandPath:
        """The hand path the plan implies (`HandPath`), which `make_scenario` takes."""
        return HandPath(self.robot, self.timed)


class HandPath:
    """The hand's path along a timed joint path: t -> (r(q(t)), J(q(t)) q'(t)) in the robot's
    task axes (the task vector and its twist, `scenarios.paths`).

    Args:
        robot: The arm (its task axes).
        timed: t -> (q, q').
    """

    def __init__(self, robot: Robot, timed: TimedPath):
        self.robot, self.timed = robot, timed
        self.duration_s = timed.duration_s

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        q, dq = self.timed(float(t))
        return self.robot.hand_task(q), self.robot.jacobian(q) @ dq

    def pose(self, t: float):
        """The hand pose at t (a `pin.SE3`)."""
        return self.robot.hand_pose(self.timed(float(t))[0])


def require_ompl() -> None:
    """`MissingExtraError` unless OMPL's Python bindings (PyPI `ompl`) can be found."""
    try:
        found = find_spec("ompl") is not None
    except ImportError:
        found = False
    if not found:
        raise MissingExtraError("ap.plan", "plan", "no module named 'ompl'")


def _configuration(name: str, q, robot: Robot) -> np.ndarray:
    n = robot.nq
    q = check_array(name, q, (n,), f"({n},) joint angles [rad]", setting=True)
    if np.any(q < robot.lower) or np.any(q > robot.upper):
        raise SettingError(name, q.tolist(), "joint angles within the robot's limits")
    return q


def _check_end(validity: StateValidity, name: str, q: np.ndarray) -> None:
    if not validity(q):
        d = validity.clearance(q)
        raise PlanningError(
            f"the {name} configuration clears the scene and the arm itself by "
            f"{1000 * d:.1f} mm, below margin_m = {1000 * validity.margin_m:.1f} mm: no valid "
            "path starts or ends there (a smaller margin_m, or another configuration)"
        )


def _child_env() -> dict:
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])  # the folder holding amsip_pin/
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    return env


def _forward(stdout: str, stderr: str) -> None:
    """OMPL's messages (stdout) and the child's exit messages (stderr) into `logging`."""
    for line in stdout.splitlines():
        if line.strip():
            head = line.split(":", 1)[0].strip()
            _log.log(_LEVELS.get(head, logging.DEBUG), "%s", line.rstrip())
    for line in stderr.splitlines():
        if line.strip():
            _log.debug("%s", line.rstrip())


def _run_child(job: Job) -> dict:
    fd, out = tempfile.mkstemp(prefix="amsip_pin-plan-", suffix=".pkl")
    os.close(fd)
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "amsip_pin.planning._ompl_run", out],
            input=pickle.dumps(job),
            capture_output=True,
            timeout=job.time_s + CHILD_GRACE_S,
            env=_child_env(),
        )
        _forward(proc.stdout.decode(errors="replace"), proc.stderr.decode(errors="replace"))
        if proc.returncode != 0 or os.path.getsize(out) == 0:
            tail = proc.stderr.decode(errors="replace").strip().splitlines()[-3:]
            raise PlanningError(f"the planner's process failed ({proc.returncode}): {tail}")
        with open(out, "rb") as f:
            return pickle.load(f)
    except subprocess.TimeoutExpired:
        raise PlanningError(
            f"the planner's process did not end within time_s + {CHILD_GRACE_S:g} s "
            f"({job.time_s + CHILD_GRACE_S:g} s) and was stopped"
        ) from None
    finally:
        os.unlink(out)


def plan(
    robot: Robot,
    scene: Scene | None,
    q_start,
    q_goal,
    *,
    planner: str = "rrtconnect",
    time_s: float = 5.0,
    margin_m: float = MARGIN_M,
    seed: int = 0,
    step_rad: float = STEP_RAD,
    velocity_scale: float = VELOCITY_SCALE,
    a_max: float = A_MAX,
) -> PlannedPath:
    """A collision-free timed joint path from `q_start` to `q_goal` (module docstring).

    Args:
        robot: The arm (its collision geometry, self pairs, joint and velocity limits).
        scene: The obstacles (None: none).
        q_start, q_goal: (n,) configurations within the joint limits [rad].
        planner: "rrtconnect" | "aorrtc".
        time_s: The planning budget [s] > 0.
        margin_m: The clearance every configuration keeps from the scene and itself [m].
        seed: OMPL's seed (>= 0): the same seed, the same plan.
        step_rad: The joint-space step between checked states [rad] > 0.
        velocity_scale: The fraction of the URDF velocity limits the timing uses, in (0, 1].
        a_max: The timing's acceleration limit [rad/s^2] > 0.

    Raises:
        MissingExtraError: OMPL is not installed (pip install amsip_pin[plan]).
        SettingError: A bad argument (named, with what is allowed).
        PlanningError: The start or goal is within the margin, or no path was found within
            `time_s` (its message gives the checks made and their mean time).
    """
    tic = time.perf_counter()
    require_ompl()
    robot = check_robot(robot)
    scene = None if scene is None else check_scene(scene, allow_none=False)
    q_start = _configuration("q_start", q_start, robot)
    q_goal = _configuration("q_goal", q_goal, robot)
    if planner not in PLANNERS:
        raise SettingError("planner", planner, " | ".join(PLANNERS))
    time_s = check_number("time_s", time_s, lo=0.0, lo_open=True)
    margin_m = check_number("margin_m", margin_m, lo=0.0)
    seed = check_int("seed", seed, lo=0, hi=2**31 - 2)
    step_rad = check_number("step_rad", step_rad, lo=0.0, lo_open=True)
    scale = check_number("velocity_scale", velocity_scale, lo=0.0, hi=1.0, lo_open=True)
    a_max = check_number("a_max", a_max, lo=0.0, lo_open=True)
    validity = StateValidity(robot, scene, margin_m)
    _check_end(validity, "start", q_start)
    _check_end(validity, "goal", q_goal)
    job = Job(robot, scene, q_start, q_goal, planner, time_s, margin_m, seed, step_rad)
    result = _run_child(job)
    checks, check_s = result["checks"], result["check_s"]
    if not result["exact"]:
        raise PlanningError(
            f"no path within time_s = {time_s:g} s ({planner}, {result['status']}): "
            f"{checks} validity checks, {1e6 * check_s / max(checks, 1):.0f} us each"
        )
    v_max = scale * np.asarray(robot.model.velocityLimit, float)
    timed = TimedPath(result["waypoints"], v_max, a_max)
    clearance = path_clearance(validity, timed.waypoints, step_rad)
    return PlannedPath(
        robot=robot,
        timed=timed,
        planner=planner,
        planning_s=result["planning_s"],
        wall_s=time.perf_counter() - tic,
        checks=checks,
        check_us=1e6 * check_s / max(checks, 1),
        margin_m=margin_m,
        min_clearance_m=clearance,
        seed=seed,
    )


def path_clearance(validity: StateValidity, waypoints: np.ndarray, step_rad: float) -> float:
    """The smallest whole-body clearance [m] along the polyline `waypoints`, at steps of at
    most `step_rad` in every joint (every pair exact)."""
    d = np.inf
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        k = max(1, int(np.ceil(np.abs(b - a).max() / step_rad)))
        for s in np.linspace(0.0, 1.0, k + 1):
            d = min(d, validity.clearance(a + s * (b - a)))
    return float(d)


__all__ = ["PLANNERS", "HandPath", "PlannedPath", "path_clearance", "plan", "require_ompl"]
