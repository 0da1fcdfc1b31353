"""`amsip-pin bench-scenes`: every controller x safety mode x hand task over random scenes.

Each run is scene i of ``random_scenes(n, robot, seed, task)`` (the registered scenario
"random", overrides robot, seed, index, and task="pose" for the pose) under one controller
(the SimSettings defaults, plus `CONTROLLER_SETTINGS`), one safety mode (`SAFETY_MODES`:
settings overrides, "off" and "on" = ``safety=True`` with the layer's default d_safe,
d_influence and damper gain) and one hand task (`TASKS`: "position", the default, or
"pose": the same scene with the hand rotation of q0 held along the path). The run's `seed`
(noise, GA) is the bench's seed; noise-free. `plant` is the runs' plant (``--plant
mujoco``: MuJoCo's physics, where a contact also counts MuJoCo's own contacts).

Measured per run: **success** (no contact: the whole body's clearance to the scene
(`Run.clearance`, the robot's collision geometry) and its self clearance
(`Run.self_clearance`, the allowed self pairs) > 0 at every step, and with the MuJoCo plant
no MuJoCo contact, ``run.resolved["mujoco_contacts"]`` = 0; the hand within 5 mm of its path
at every step, and for the pose within 5 mrad of its orientation; the run finished), the
minimum whole-body clearance and self clearance [m], the floor margin [m] (min_t
clearance(t) - min(d_safe, clearance(0)): how far the clearance went below what the safety
layer keeps; d_safe the run's), mean AMSIP, mean Yoshikawa manipulability of the hand
position (sqrt(det(J_v J_v^T)), the same measure for both tasks), the mean avoidance axis
(`avoidance_axes`: the sum over the link points of their avoidance ellipsoid's largest
semi-axis [m/rad], of the run's own task; comparable across tasks, AMSI is not: it
multiplies 2 semi-axes on the Panda for its position, 1 for its pose), RMS and max hand
error [m], RMS and max orientation error |log3(R_d R^T)| [rad] (0 for the position task),
the wall time of each control period [ms] (`Recorder.period_s`: median and 95th percentile
of the run; each controller x mode x task runs 3 periods once per process first, so numba's
compilation is not timed) and of the whole run (scene build, reachability check,
simulation) [s].

A run's status: `ok`; `diverged` (it left its path, or its angles are not finite);
`error` (an `AmsipError`: the run's scene or settings, e.g. an unreachable path or an
infeasible safety QP); `crashed` (any other exception: a defect of amsip_pin or of a
library it calls, not of the scene). Crashed runs are listed in ``info["crashed"]`` (the
CLI names them at the end and exits with status 1).

Per controller x safety mode x task (`summarize`): runs, errors (runs that raised or
diverged), success % over all runs, the minimum clearance over the runs, the means of mean
AMSIP and manipulability, the RMS hand error over every step of every run, the largest
orientation error, the median and 95th percentile of every control period of every run
[ms]. With both tasks, bench_scenes.md compares them per controller and safety mode over
the scenes that both ran (`pose_cost`).

Writes (`scenes_report`) ``DIR/bench_scenes.parquet`` (one row per run, `ROW_COLUMNS`),
``DIR/bench_scenes.md`` (the summary table, the scenes, the settings) and
``DIR/bench_scenes.json`` (summary rows and run information), each through a temporary
file and a rename. ``workers`` > 1 runs on a Dask LocalCluster of the sweep engine
(127.0.0.1); the per-period times then include the other worker's load.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..._checks import check_int, check_number
from ...avoidance.manipulability import avoidance_ellipsoids, manipulability
from ...exceptions import SettingError
from ...kinematics.robot import load_robot
from ...results import ensure_folder, versions
from ...scenarios import scenario
from ...scenarios.generator import WORKSPACES, random_scenes
from ...sim import build_simulation, run_simulation
from ...sim.metrics import DIVERGED_HAND_ERROR_M, diverged, orientation_errors
from ...sim.settings import SimSettings
from ..extras import require_extra
from ._bench import (
    CONTROLLER_SETTINGS,
    SAFETY_MODES,
    accepted_pairs,
    check_controllers,
    choices,
    failure,
    run_jobs,
    safety_modes,
    warm_up,
)
from .scenes_report import (
    _METRICS,
    SUCCESS_ANGLE_ERROR_RAD,
    SUCCESS_HAND_ERROR_M,
    TASKS,
    BenchResult,
    crashes,
    summarize,
    write_bench,
)

# re-exported (their home is the report, or the benchmarks' shared `_bench`)
from .scenes_report import ROW_COLUMNS as ROW_COLUMNS
from .scenes_report import SUMMARY_COLUMNS as SUMMARY_COLUMNS
from .scenes_report import bench_markdown as bench_markdown
from .scenes_report import crash_lines as crash_lines
from .scenes_report import pose_cost as pose_cost
from .scenes_report import pose_cost_table as pose_cost_table
from .scenes_report import summary_table as summary_table


def check_tasks(tasks: Sequence[str] | None) -> tuple[str, ...]:
    """The hand tasks to run (None: the position only), each once."""
    return choices(tasks, TASKS, "tasks", "task") or ("position",)


def run_settings(
    robot: str,
    seed: int,
    index: int,
    controller: str,
    mode: str,
    duration_s: float | None,
    plant: str = "kinematic",
    task: str = "position",
) -> dict[str, Any]:
    """The `SimSettings.to_dict()` of one run of the bench."""
    overrides: dict[str, Any] = {"robot": robot, "seed": seed, "index": index}
    if task != "position":
        overrides["task"] = task
    s = SimSettings(
        scenario="random",
        scenario_overrides=overrides,
        controller=controller,
        seed=seed,
        duration_s=duration_s,
        plant=plant,
        **CONTROLLER_SETTINGS.get(controller, {}),
        **SAFETY_MODES[mode],
    )
    return s.to_dict()


def _accepted_pairs(
    robot: str,
    seed: int,
    names: tuple[str, ...],
    modes: tuple[str, ...],
    duration_s: float | None,
    skip: bool,
) -> tuple[list[tuple[str, str]], list[str]]:
    """The (controller, mode) pairs whose settings `SimSettings` accepts, and a message per
    pair it refuses (`_bench.accepted_pairs`)."""
    return accepted_pairs(
        lambda c, m: run_settings(robot, seed, 0, c, m, duration_s), names, modes, skip
    )


def _divergence(err: np.ndarray) -> str:
    """Why a run is a `diverged` row: non-finite angles, or how far the hand left its path
    (with the safety layer, the hand task's slack lets the hand yield to an obstacle)."""
    if not np.all(np.isfinite(err)):
        return "non-finite angles"
    return (
        f"the hand left its path by {err.max() * 1e3:.0f} mm "
        f"(> {DIVERGED_HAND_ERROR_M * 1e3:.0f} mm) at period {int(np.argmax(err))}"
    )


def bench_row(settings: dict[str, Any], mode: str) -> tuple[dict[str, Any], list[float]]:
    """Run one bench run: its row (`ROW_COLUMNS`) and its control periods' wall times [ms].

    A run that raises an `AmsipError` is an `error` row, one that raises anything else a
    `crashed` row, one whose hand leaves its path by 0.1 m or whose angles are not finite a
    `diverged` row; none succeeds.
    """
    t0 = time.perf_counter()
    s = SimSettings.from_dict(settings)
    sc = scenario(s.scenario, **s.scenario_overrides)
    ov = s.scenario_overrides
    row: dict[str, Any] = {
        "robot": ov["robot"],
        "scene": ov["index"],
        "scene_seed": ov["seed"],
        "path": type(sc.path).__name__.removesuffix("Path").lower(),
        "n_obstacles": len(sc.scene.primitives),
        "obstacles": ",".join(type(p).__name__.lower() for p in sc.scene.primitives),
        "controller": s.controller,
        "safety": mode,
        "task": ov.get("task", "position"),
        "status": "ok",
        "error": "",
        "success": False,
        "contact": False,
        "self_contact": False,
        **dict.fromkeys(_METRICS, float("nan")),
        "n_periods": 0,
    }
    periods: list[float] = []
    try:
        _warm_up(s, sc, mode)
        sim = build_simulation(s, sc)
        run = run_simulation(sim)
        periods = (sim.recorder.period_s * 1e3).tolist()
        err = np.linalg.norm(run.r - run.r_d, axis=1)
        angle = orientation_errors(run)
        clear, self_clear = run.clearance, run.self_clearance
        if clear is None or self_clear is None:  # cannot happen: simulate records them
            raise RuntimeError("the run has no whole-body clearances")
        contact = bool(np.any(clear <= 0.0)) or run.resolved.get("mujoco_contacts", 0) > 0
        self_contact = bool(np.any(self_clear <= 0.0))
        gone = diverged(run)
        row.update(
            status="diverged" if gone else "ok",
            error=_divergence(err) if gone else "",
            contact=contact,
            self_contact=self_contact,
            min_clearance_m=float(clear.min()),
            min_self_clearance_m=float(self_clear.min()),
            floor_margin_m=float(clear.min() - min(s.d_safe, clear[0])),
            mean_amsip=float(run.amsip.mean()),
            mean_manipulability=float(np.mean(manipulability(_position_robot(sc.robot), run.q))),
            mean_avoidance_axis=float(np.mean(avoidance_axes(sc.robot, run.q))),
            rms_hand_error_m=float(np.sqrt(np.mean(err**2))),
            max_hand_error_m=float(err.max()),
            rms_orientation_error_rad=float(np.sqrt(np.mean(angle**2))),
            max_orientation_error_rad=float(angle.max()),
            period_ms_median=float(np.median(periods)),
            period_ms_p95=float(np.percentile(periods, 95)),
            n_periods=len(periods),
        )
        row["success"] = bool(
            row["status"] == "ok"
            and not contact
            and not self_contact
            and err.max() < SUCCESS_HAND_ERROR_M
            and angle.max() < SUCCESS_ANGLE_ERROR_RAD
        )
    except Exception as exc:  # noqa: BLE001 - a failing run is a row; `crashes` names it
        status, error = failure(exc)
        row.update(status=status, error=error)
    row["wall_s"] = time.perf_counter() - t0
    return row, periods


def avoidance_axes(robot: Any, q: np.ndarray) -> np.ndarray:
    """sum_i sigma_1(M_i) (T,) [m/rad]: the largest semi-axis of every link point's avoidance
    ellipsoid (eq 6), summed: how fast the self-motion can move the link points, per unit
    null-space velocity. Unlike AMSI (the product of p_i semi-axes: p_i = 2 on the Panda
    for its position, 1 for its pose) it has the same unit for every task."""
    return avoidance_ellipsoids(robot, q)[1][..., 0].sum(axis=-1)


def _position_robot(robot: Any) -> Any:
    """The arm with the hand position as its task (the robot itself for a position task)."""
    if not robot.rotation_axes:
        return robot
    return _POSITION_ROBOTS.setdefault(robot.name, load_robot(robot.name))


_POSITION_ROBOTS: dict[str, Any] = {}


def _warm_up(s: SimSettings, sc: Any, mode: str) -> None:
    """Each controller x mode x task warmed up once per process (`_bench.warm_up`)."""
    warm_up(s, sc, (s.controller, mode, s.scenario_overrides.get("task", "position")))


def bench_scenes(
    out: str | Path,
    n: int = 100,
    robot: str = "pa10",
    seed: int = 0,
    controllers: Sequence[str] | None = None,
    safety: Sequence[str] | None = None,
    duration_s: float | None = None,
    workers: int = 1,
    progress: bool = True,
    plant: str = "kinematic",
    tasks: Sequence[str] | None = None,
    scheduler: str | None = None,
) -> BenchResult:
    """Run every controller x safety mode x task over `n` random scenes of `robot`; write the
    table.

    Args:
        out: Output folder (bench_scenes.parquet, .md, .json).
        n: Number of scenes (>= 1).
        robot: "pa10" | "panda".
        seed: Seed of the scenes (and of the runs' GA).
        controllers: Controller names (None: every registered one).
        safety: Safety modes, names of `SAFETY_MODES` (None: every one).
        duration_s: Simulated time per run [s] (None: each scene's path duration).
        workers: 1: in this process; more: a Dask LocalCluster of that many workers.
        progress: Show a progress bar.
        plant: The runs' plant, kinematic | dynamic | mujoco (`SimSettings.plant`).
        tasks: The hand tasks, names of `TASKS` (None: the position only).
        scheduler: The address of a Dask scheduler to run on instead (its workers import
            this amsip_pin).
    """
    t0 = time.perf_counter()
    require_extra("sweep", "bench-scenes (its Parquet table and its Dask workers)")
    n = check_int("n", n, lo=1)
    if robot not in WORKSPACES:
        raise SettingError("robot", robot, " | ".join(WORKSPACES))
    seed, workers = check_int("seed", seed, lo=0), check_int("workers", workers, lo=1)
    if duration_s is not None:
        duration_s = check_number("duration_s", duration_s, lo=0.0, lo_open=True)
    SimSettings(plant=plant)  # validates the plant (and MuJoCo's extra) before any run
    names = check_controllers(controllers)
    modes = safety_modes(safety)
    task_names = check_tasks(tasks)
    pairs, skipped = _accepted_pairs(robot, seed, names, modes, duration_s, controllers is None)
    for msg in skipped:
        print(f"bench-scenes: {msg}", flush=True)
    out = ensure_folder(Path(out))
    scenes = random_scenes(n, robot, seed)
    t_scenes = time.perf_counter() - t0
    jobs = [
        (run_settings(robot, seed, i, c, m, duration_s, plant, task), m)
        for i in range(n)
        for task in task_names
        for c, m in pairs
    ]
    results = run_jobs(bench_row, jobs, workers, scheduler, progress, "bench-scenes")
    rows, periods = [r for r, _ in results], [p for _, p in results]
    info = {
        "robot": robot,
        "plant": plant,
        "n": n,
        "seed": seed,
        "controllers": list(names),
        "safety": list(modes),
        "tasks": list(task_names),
        "pairs": [list(p) for p in pairs],
        "skipped": skipped,
        "controller_settings": {c: CONTROLLER_SETTINGS.get(c, {}) for c in names},
        "duration_s": duration_s,
        "workers": workers,
        "runs": len(rows),
        "scene_generation_s": t_scenes,
        "wall_s": time.perf_counter() - t0,
        "versions": versions(),
        "scenes": [_describe(i, sc) for i, sc in enumerate(scenes)],
        "crashed": crashes(rows),
    }
    result = BenchResult(rows, summarize(rows, periods), info)
    result.paths = write_bench(out, result)
    return result


def _describe(index: int, sc: Any) -> dict[str, Any]:
    return {
        "scene": index,
        "path": type(sc.path).__name__,
        "length_m": round(float(sc.path.length_m), 4),
        "duration_s": round(float(sc.duration_s), 3),
        "obstacles": [type(p).__name__ for p in sc.scene.primitives],
    }
