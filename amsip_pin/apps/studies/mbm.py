"""`amsip-pin bench-mbm`: every controller x safety mode on MotionBenchMaker's problems.

Each run is one problem of a set (`problems.load_problems`: a scene family, "cage", and a
number, 1 for ``scene0001.yaml``) posed as its reactive reaching task (``--mode reach``,
`Problem.scenario`: the hand from the start's pose to the goal's along a straight line at
0.1 m/s, then held 2 s; q0 the start, the goal configuration the null-space posture target)
under one controller (the SimSettings defaults, `CONTROLLER_SETTINGS`, then the user's
``--set KEY=VALUE``) and one safety mode (`SAFETY_MODES`), on the model in use (the set's
own, "mbm-panda", unless ``model`` names another). Noise-free, seed 0.

**The judge** is robometrics' rule on the whole body, from the run's own record: the
clearance to the scene and the self clearance of the allowed pairs at every step
(`Run.clearance`, `Run.self_clearance`: coal on the model's collision geometry, meshes as
their convex hulls, primitives exact, cylinders included), the joint angles against the
model's limits. A run succeeds (``success_1cm``) when it finished (status "ok"), the hand's
final position is within 1 cm of the goal's (forward kinematics of the goal configuration),
and at no step it touched the scene (``env_contact``: clearance < 0), itself
(``self_contact``) or left a joint's range (``limit_violation``: q < lower or q > upper,
exact); ``success_1cm_15deg`` also asks the final orientation within 15 degrees.

**Problems that cannot be posed.** A problem whose start or goal is outside the model's
limits or in collision (`Problem.check`) says nothing about a controller: it is not run;
its rows (one per controller x safety mode, as for every problem) carry the check's status
(`problems.STATUSES`, e.g. "start_in_collision"), their success and contact columns are
empty (NA), and the report counts them apart, outside every success rate. With the set's
own model every problem of MotionBenchMaker's Panda set is valid.

**The columns** (`ROW_COLUMNS`, one row per problem x controller x safety mode):

- ``robot`` (the set), ``model`` (the robot model), ``scene`` (the family), ``problem``
  (its number), ``controller``, ``safety`` ("off" | "on"), ``mode`` ("reach");
- ``status``: "ok" (the run finished), "error" (an `AmsipError`: the run's problem or
  settings, e.g. an infeasible QP or a divergence), "crashed" (any other exception, or
  its Dask worker died: a defect, named at the end; the command exits with status 1), or
  the check's status of a problem not posed; ``error``: the exception's message;
- ``success_1cm``, ``success_1cm_15deg`` (bool; NA for a problem not posed; False for an
  error or a crash);
- ``failure``: why a posed problem fails ``success_1cm_15deg`` (`FAILURES`, "" on success;
  `classify`), the first that applies: "crashed", "error", "contact" (scene or self),
  "joint_limits" (a violation, or the final error >= 1 cm with a joint within
  `AT_LIMIT_RAD` of where the joint dampers stop it, 0.05 rad inside its limit with
  ``limits="urdf"``), "stalled" (the final error >= 1 cm, the safety layer on or
  a law with its own dampers, and the final clearance to the scene or between self pairs
  within `STALL_MARGIN_M` of d_safe: the arm held at an obstacle), "local_minimum" (the
  final error >= 1 cm otherwise), "orientation" (within 1 cm, not within 15 degrees);
- ``env_contact``, ``self_contact``, ``limit_violation`` (bool);
- ``min_clearance_m``, ``min_self_clearance_m`` [m]: the smallest over the run;
  ``final_clearance_m``, ``final_self_clearance_m`` [m]: both at the last step;
  ``final_limit_margin_rad`` [rad]: the last step's smallest distance of a joint to its
  limits (negative outside);
- ``final_position_error_m`` [m], ``final_orientation_error_rad`` [rad] (|log3(R_goal
  R^T)|): the last step's hand against the goal's pose;
- ``time_to_1cm_s`` [s]: from when on the hand stays within 1 cm of the goal to the end
  (NaN when the final error is 1 cm or more);
- ``hand_path_m`` [m], ``joint_path_rad`` [rad]: the length of the hand's path and of the
  joint-space path (sum of the steps' Euclidean norms);
- ``mean_amsip``; ``ms_per_step`` [ms]: the mean wall time of a control period (each
  controller x safety mode runs 3 periods once per process first, so numba's compilation
  is not timed); ``n_steps``; ``wall_s`` [s]: the whole run (problem load, simulation).

Writes (`mbm_report.write_report`) ``DIR/bench_mbm.parquet``, ``bench_mbm.md`` (the summary,
per-scene success, the failure breakdown, the problems not posed), ``bench_mbm.json`` and
``success_by_scene.png``, ``contacts_by_scene.png``, only when every run is done, each
through a temporary file and a rename. ``workers`` > 1 runs on a Dask LocalCluster of the
sweep engine (127.0.0.1), ``scheduler`` on an existing Dask scheduler (whose workers read
the same problem files); the per-period times then include the other workers' load.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..._checks import check_int
from ...avoidance.scene import Scene
from ...control import law_class
from ...control.limits import JOINT_SAFE_RAD
from ...exceptions import PathWarning, PlanningError, SettingError
from ...kinematics.pose import log3
from ...planning.motion import PlannedPath, plan
from ...problems import (
    STATUSES,
    Problem,
    load_problems,
    planned_scenario,
    problem_set,
    problem_sets,
)
from ...problems.dynamic import crossing_sphere
from ...results import versions
from ...scenarios.library import Scenario
from ...sim import build_simulation, run_simulation
from ...sim.settings import SimSettings
from ..extras import require_extra
from ._bench import (
    CONTROLLER_SETTINGS,
    SAFETY_MODES,
    accepted_pairs,
    check_controllers,
    check_sets,
    failure,
    run_jobs,
    safety_modes,
    warm_up,
)
from .mbm_report import (
    AT_LIMIT_RAD,
    JUDGED,
    ROW_COLUMNS,
    STALL_MARGIN_M,
    SUCCESS_ANGLE_RAD,
    SUCCESS_POSITION_M,
    finish,
)
from .mbm_report import FAILURES as FAILURES  # re-exported (its home is the report)
from .scenes_report import BenchResult

#: The tasks a problem is posed as: the reactive reach (later: plan, dynamic).
MODES = ("reach", "plan", "dynamic")
#: The planner's budget per problem in the modes that plan [s] (RRTConnect, seed 0).
PLAN_TIME_S = 5.0
#: The controllers of the benchmark's table, run by default where registered and installed.
BENCH_CONTROLLERS = ("none", "multi-preview", "predictive", "gradient", "park", "neo", "pink",
                     "mink")  # fmt: skip
#: The settings the bench sets itself (its axes and the problem's scenario).
RESERVED = ("scenario", "scenario_overrides", "given_scenario", "controller", "safety")
_NUMBERS = ROW_COLUMNS[ROW_COLUMNS.index("min_clearance_m") : ROW_COLUMNS.index("n_steps")]


@dataclass(frozen=True)
class MbmJob:
    """One run of the bench: a problem, a controller, a safety mode and the user's settings
    (what a worker needs to load the problem again; plain data, so it pickles)."""

    robot: str
    scene: str
    problem: int
    controller: str
    safety: str
    problems_dir: str | None = None
    model: str | None = None
    mode: str = "reach"
    settings: dict[str, Any] = field(default_factory=dict)

    def keywords(self) -> dict[str, Any]:
        """The run's `SimSettings` fields beyond its scenario."""
        return run_keywords(self.controller, self.safety, self.settings)


def run_keywords(controller: str, mode: str, settings: dict[str, Any]) -> dict[str, Any]:
    """The `SimSettings` fields of a controller x safety mode with the user's settings."""
    return {
        "controller": controller,
        **CONTROLLER_SETTINGS.get(controller, {}),
        **SAFETY_MODES[mode],
        **settings,
    }


def base_row(job: MbmJob, model: str, status: str = "ok") -> dict[str, Any]:
    """A row of `job` with nothing measured yet (judged columns NA, numbers NaN)."""
    return {
        "robot": job.robot,
        "model": model,
        "scene": job.scene,
        "problem": job.problem,
        "controller": job.controller,
        "safety": job.safety,
        "mode": job.mode,
        "status": status,
        "error": "",
        **dict.fromkeys(JUDGED),
        "failure": "",
        **dict.fromkeys(_NUMBERS, float("nan")),
        "n_steps": 0,
        "wall_s": 0.0,
    }


#: Problems loaded in this process, by (robot, problems_dir, model, scene, number).
_PROBLEMS: dict[tuple[Any, ...], Problem] = {}


def load_problem(job: MbmJob) -> Problem:
    """The problem of `job`, from disk (never downloading: the bench fetched it first)."""
    key = (job.robot, job.problems_dir, job.model, job.scene, job.problem)
    if key not in _PROBLEMS:
        (_PROBLEMS[key],) = load_problems(
            job.robot, job.scene, problems=job.problem, problems_dir=job.problems_dir,
            model=job.model, fetch=False,
        )  # fmt: skip
    return _PROBLEMS[key]


def mbm_row(job: MbmJob) -> dict[str, Any]:
    """Run `job` and judge it: its row (`ROW_COLUMNS`). A run that raises is an "error"
    row (an `AmsipError`) or a "crashed" row (anything else); neither succeeds."""
    t0 = time.perf_counter()
    row = base_row(job, job.model or "")
    try:
        problem = load_problem(job)
        row["model"] = problem.robot.name
        with warnings.catch_warnings():  # a reach the arm follows only roughly: its job
            warnings.simplefilter("ignore", PathWarning)
            scenario, row["planning_s"] = posed(problem, job)
            s, sc = SimSettings.of(scenario, job.keywords())
            warm_up(s, sc, ("mbm", job.mode, job.controller, job.safety))
            sim = build_simulation(s, sc)
            run = run_simulation(sim)
        row.update(judge(run, problem, sim.recorder.period_s, stops_of(s)))
    except Exception as exc:  # noqa: BLE001 - a failing run is a row; `crashes` names it
        status, error = failure(exc)
        why = "no_plan" if isinstance(exc, PlanningError) else status
        row.update(status=status, error=error, success_1cm=False, success_1cm_15deg=False,
                   failure=why)  # fmt: skip
    row["wall_s"] = time.perf_counter() - t0
    return row


#: Plans made in this process, by problem (a plan repeats for its seed, so every worker
#: that plans a problem plans the same path).
_PLANS: dict[tuple[Any, ...], PlannedPath] = {}


def posed(problem: Problem, job: MbmJob) -> tuple[Scenario, float]:
    """(the task of `problem` in the job's mode, the planning time [s]; NaN without a plan):
    "reach" the straight reaching task; "plan" the plan's hand path tracked, its q(t) the
    posture reference (`planned_scenario`); "dynamic" the same with a sphere the planner
    never saw crossing the motion at its middle (`problems.dynamic.crossing_sphere`, seeded
    by the problem)."""
    if job.mode == "reach":
        return problem.scenario(), float("nan")
    key = (job.robot, job.problems_dir, job.model, job.scene, job.problem)
    if key not in _PLANS:
        _PLANS[key] = plan(problem.robot, problem.scene, problem.q_start, problem.q_goal,
                           time_s=PLAN_TIME_S, seed=0)  # fmt: skip
    planned = _PLANS[key]
    sc = planned_scenario(problem.robot, problem.scene, planned)
    if job.mode == "dynamic":
        index = [f for p in problem_sets() for f in p.families].index(job.scene)
        sphere = crossing_sphere(sc.robot, planned, sc.duration_s, (index, job.problem))
        items: list[Any] = [*problem.scene.primitives, sphere]  # a Scene takes Moving ones
        scene = Scene(items, problem.scene.rho)
        sc = planned_scenario(problem.robot, scene, planned)
    return sc, planned.planning_s


def lost_row(job: tuple[MbmJob], exc: BaseException) -> dict[str, Any]:
    """The "crashed" row of a run whose Dask worker died (`run_jobs`' `lost`)."""
    row = base_row(job[0], job[0].model or "", "crashed")
    error = f"{type(exc).__name__}: {exc}".strip()
    row.update(error=error, success_1cm=False, success_1cm_15deg=False, failure="crashed")
    return row


def judge(run: Any, problem: Problem, period_s: np.ndarray, stops: Stops) -> dict[str, Any]:
    """The judged columns and the numbers of a finished run of `problem` (module docstring);
    `period_s` the wall time of each control period [s], `stops` what held the arm."""
    robot = problem.robot
    goal = robot.hand_pose(problem.q_goal)
    err = np.linalg.norm(run.r - goal.translation, axis=1)
    R_end = run.R[-1] if run.R is not None else robot.hand_pose(run.q[-1]).rotation
    angle = float(np.linalg.norm(log3(goal.rotation @ R_end.T)))
    clear, self_clear = run.clearance, run.self_clearance
    if clear is None or self_clear is None:  # cannot happen: simulate records them
        raise RuntimeError("the run has no whole-body clearances")
    outside = np.maximum(robot.lower - run.q, run.q - robot.upper)
    m: dict[str, Any] = {
        "env_contact": bool(clear.min() < 0.0),
        "self_contact": bool(self_clear.min() < 0.0),
        "limit_violation": bool(np.any(outside > 0.0)),
        "min_clearance_m": float(clear.min()),
        "min_self_clearance_m": float(self_clear.min()),
        "final_clearance_m": float(clear[-1]),
        "final_self_clearance_m": float(self_clear[-1]),
        "final_limit_margin_rad": float(-outside[-1].max()),
        "final_position_error_m": float(err[-1]),
        "final_orientation_error_rad": angle,
        "time_to_1cm_s": time_to(run.t, err, SUCCESS_POSITION_M),
        "hand_path_m": float(np.linalg.norm(np.diff(run.r, axis=0), axis=1).sum()),
        "joint_path_rad": float(np.linalg.norm(np.diff(run.q, axis=0), axis=1).sum()),
        "mean_amsip": float(run.amsip.mean()),
        "ms_per_step": float(np.mean(period_s) * 1e3),
        "n_steps": len(run.t),
    }
    clean = not (m["env_contact"] or m["self_contact"] or m["limit_violation"])
    m["success_1cm"] = bool(clean and m["final_position_error_m"] < SUCCESS_POSITION_M)
    m["success_1cm_15deg"] = bool(m["success_1cm"] and angle < SUCCESS_ANGLE_RAD)
    m["failure"] = classify(m, stops)
    return m


def time_to(t: np.ndarray, err: np.ndarray, within: float) -> float:
    """The first time [s] from which `err` stays below `within` to the end (NaN if its last
    value does not)."""
    bad = np.flatnonzero(err >= within)
    if bad.size == 0:
        return float(t[0])
    if bad[-1] == len(err) - 1:
        return float("nan")
    return float(t[bad[-1] + 1])


class Stops(NamedTuple):
    """What holds a run's arm short of an obstacle or a joint limit (`classify`)."""

    d_safe_m: float  # [m] the clearance kept ...
    obstacles: bool  # ... when the safety layer is on or the law has its own dampers
    joint_stop_rad: float  # [rad] inside each limit where the joint dampers stop a joint


def stops_of(s: SimSettings) -> Stops:
    """The `Stops` of a run's settings: d_safe with the safety layer or a law with its own
    dampers (neo, pink); the joint dampers' stop with ``limits="urdf"`` (else the limit)."""
    held = s.safety or law_class(s.controller).uses_dampers
    return Stops(s.d_safe, held, JOINT_SAFE_RAD if s.limits == "urdf" else 0.0)


def classify(m: dict[str, Any], stops: Stops) -> str:
    """Why a finished run fails ``success_1cm_15deg`` (`FAILURES`, in their order; "" when
    it succeeds): `m` its judged columns, `stops` what held its arm."""
    if m["success_1cm_15deg"]:
        return ""
    if m["env_contact"] or m["self_contact"]:
        return "contact"
    short = m["final_position_error_m"] >= SUCCESS_POSITION_M
    at_limit = m["final_limit_margin_rad"] < stops.joint_stop_rad + AT_LIMIT_RAD
    if m["limit_violation"] or (short and at_limit):
        return "joint_limits"
    if short:
        final = min(m["final_clearance_m"], m["final_self_clearance_m"])
        stalled = stops.obstacles and final < stops.d_safe_m + STALL_MARGIN_M
        return "stalled" if stalled else "local_minimum"
    return "orientation"


def check_mode(mode: object) -> str:
    """`mode` if it is one of `MODES` (SettingError listing them)."""
    if mode not in MODES:
        raise SettingError("mode", mode, " | ".join(MODES))
    return str(mode)


def bench_mbm(
    out: str | Path,
    robot: str = "panda",
    scenes: Sequence[str] | None = None,
    n: int | None = 100,
    controllers: Sequence[str] | None = None,
    safety: Sequence[str] | None = None,
    mode: str = "reach",
    workers: int = 1,
    scheduler: str | None = None,
    problems_dir: str | Path | None = None,
    model: str | None = None,
    settings: dict[str, Any] | None = None,
    problems: Sequence[int] | None = None,
    fetch: bool = True,
    progress: bool = True,
) -> BenchResult:
    """Run every controller x safety mode on the first `n` problems of each scene family of a
    problem set; write the table and the report (module docstring).

    Args:
        out: Output folder (created only when every run is done).
        robot: The problem set ("panda").
        scenes: Scene families (None: all of the set's).
        n: The first n problems of each family (None: all).
        controllers: Controller names (None: those of `BENCH_CONTROLLERS` registered here,
            less those whose optional package is missing).
        safety: Safety modes, names of `SAFETY_MODES` (None: every one).
        mode: How a problem is posed (`MODES`: "reach").
        workers: 1: in this process; more: a Dask LocalCluster of that many workers.
        scheduler: The address of a Dask scheduler to run on instead.
        problems_dir: A folder of problems (`load_problems`); None: the user's cache.
        model: The robot model (a name or URDF for `ap.load_robot`; None: the set's own).
        settings: `SimSettings` fields for every run (e.g. {"K_p": 5.0}), not its axes.
        problems: Only these problem numbers (None: all, up to `n`).
        fetch: Download the set into the cache on first use (False: never).
        progress: Show a progress bar.
    """
    t0 = time.perf_counter()
    require_extra("sweep", "bench-mbm (its Parquet table and its Dask workers)")
    problem_set(robot)  # a known set (SettingError listing them)
    mode, workers = check_mode(mode), check_int("workers", workers, lo=1)
    user = check_sets(settings or {}, RESERVED)
    names = check_controllers(controllers, BENCH_CONTROLLERS)
    modes = safety_modes(safety)
    pairs, skipped = accepted_pairs(
        lambda c, m: SimSettings(**run_keywords(c, m, user)), names, modes, controllers is None
    )
    for msg in skipped:
        print(f"bench-mbm: {msg}", flush=True)
    folder = None if problems_dir is None else str(Path(problems_dir).expanduser().resolve())
    chosen = load_problems(robot, scenes, n=n, problems=problems, problems_dir=folder,
                           model=model, fetch=fetch)  # fmt: skip
    if not chosen:
        raise SettingError("problems", problems, f"problems on disk in {folder or 'the cache'}")
    jobs, rows = _jobs(chosen, pairs, folder, model, mode, user)
    t_load = time.perf_counter() - t0
    ran = run_jobs(mbm_row, [(j,) for j in jobs], workers, scheduler, progress, "bench-mbm",
                   lost_row)  # fmt: skip
    rows = _in_order(rows + ran)
    info = _info(robot, chosen, names, modes, pairs, skipped, user, mode, workers, scheduler)
    info.update(runs=len(ran), rows=len(rows), load_s=t_load, wall_s=time.perf_counter() - t0)
    return finish(Path(out), rows, info)


def _jobs(
    chosen: list[Problem],
    pairs: list[tuple[str, str]],
    folder: str | None,
    model: str | None,
    mode: str,
    user: dict[str, Any],
) -> tuple[list[MbmJob], list[dict[str, Any]]]:
    """The runs of the valid problems, and the rows of the others (not posed)."""
    jobs, rows = [], []
    for p in chosen:
        for c, m in pairs:
            job = MbmJob(p.set, p.family, p.index, c, m, folder, model, mode, user)
            if p.status == "ok":
                jobs.append(job)
            else:
                rows.append(base_row(job, p.robot.name, p.status))
    return jobs, rows


def _in_order(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows by scene (in the set's order), problem, then as the pairs came."""
    order = {f: i for p in problem_sets() for i, f in enumerate(p.families)}
    return sorted(rows, key=lambda r: (order.get(r["scene"], 99), r["problem"]))


def _info(
    robot: str,
    chosen: list[Problem],
    names: tuple[str, ...],
    modes: tuple[str, ...],
    pairs: list[tuple[str, str]],
    skipped: list[str],
    user: dict[str, Any],
    mode: str,
    workers: int,
    scheduler: str | None,
) -> dict[str, Any]:
    """What the bench ran: the problems (and those not posed), the axes, the settings."""
    invalid = [{"problem": p.name, "status": p.status} for p in chosen if p.status != "ok"]
    return {
        "robot": robot,
        "model": chosen[0].robot.name,
        "mode": mode,
        "scenes": list(dict.fromkeys(p.family for p in chosen)),
        "problems": len(chosen),
        "not_posed": invalid,
        "statuses": {s: sum(p.status == s for p in chosen) for s in STATUSES},
        "controllers": list(names),
        "safety": list(modes),
        "pairs": [list(p) for p in pairs],
        "skipped": skipped,
        "controller_settings": {c: CONTROLLER_SETTINGS.get(c, {}) for c in names},
        "settings": user,
        "d_safe_m": SimSettings(**user).d_safe,
        "workers": workers,
        "scheduler": scheduler,
        "versions": versions(),
    }
