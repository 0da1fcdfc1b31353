"""The OMPL run of `planning.motion.plan`, in a process of its own.

OMPL seeds every random generator from one process-wide seed generator, whose seed can be
set only before the first generator exists ("Random number generation already started.
Changing seed now will not lead to deterministic sampling."): a plan repeats for its seed only
in a fresh process. That process also keeps OMPL's console output (read back into `logging`
by the parent) and nanobind's reference-leak report at interpreter exit (OMPL 2.0's bindings
leak their planner objects) away from the user's terminal.

Protocol: the job (a `Job`, pickled) on stdin; the result (a dict, pickled) written to the
file named by the first argument; OMPL's messages on stdout.
"""

from __future__ import annotations

import pickle
import sys
import time
from typing import Any, NamedTuple

import numpy as np

from .validity import StateValidity


class Job(NamedTuple):
    """What the child plans (`plan`'s arguments, checked by the parent)."""

    robot: Any
    scene: Any
    q_start: np.ndarray
    q_goal: np.ndarray
    planner: str
    time_s: float
    margin_m: float
    seed: int
    step_rad: float


def _planner(og: Any, name: str, si: Any) -> Any:
    return {"rrtconnect": og.RRTConnect, "aorrtc": og.AORRTC}[name](si)


def run(job: Job) -> dict:
    """Plan `job` with OMPL (seeded first) and simplify; the waypoints and the counts."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.RNG.setSeed(job.seed + 1)  # OMPL refuses 0
    n = job.robot.nq
    validity = StateValidity(job.robot, job.scene, job.margin_m)
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i, (lo, hi) in enumerate(zip(job.robot.lower, job.robot.upper, strict=True)):
        bounds.setLow(i, float(lo))
        bounds.setHigh(i, float(hi))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda s: validity(np.fromiter((s[i] for i in range(n)), float, n)))
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(job.step_rad / space.getMaximumExtent())
    start, goal = space.allocState(), space.allocState()
    for i in range(n):
        start[i], goal[i] = float(job.q_start[i]), float(job.q_goal[i])
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(_planner(og, job.planner, si))
    tic = time.perf_counter()
    status = ss.solve(job.time_s)
    exact = bool(ss.haveExactSolutionPath())
    waypoints = None
    if exact:
        ss.simplifySolution()
        path = ss.getSolutionPath()
        waypoints = np.array(
            [[path.getState(k)[i] for i in range(n)] for k in range(path.getStateCount())]
        )
    return dict(
        exact=exact,
        status=str(status),
        waypoints=waypoints,
        planning_s=time.perf_counter() - tic,
        checks=validity.checks,
        check_s=validity.seconds,
    )


def main() -> None:
    job = pickle.load(sys.stdin.buffer)
    result = run(job)
    with open(sys.argv[1], "wb") as f:
        pickle.dump(result, f)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
