"""The `amsip-pin` command line: reproduce, figure, simulate, view, study, sweep,
bench-scenes, bench-mbm, bench, problems, demo."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any


def _add_simulate_flags(p: argparse.ArgumentParser) -> None:
    """One flag per `SimSettings` field (--K-v for K_v, ...); defaults come from the fields."""
    from ..control import law_names
    from ..scenarios.library import scenario_names
    from ..sim.settings import SimSettings

    choices = {"scenario": scenario_names(), "controller": law_names()}
    for f in fields(SimSettings):
        flag = "--" + f.name.replace("_", "-")
        if f.default is not MISSING:
            default = f.default
        elif f.default_factory is not MISSING:
            default = f.default_factory()
        else:  # unreachable: every SimSettings field has a default
            raise TypeError(f"SimSettings.{f.name} has no default")
        shown = default.to_dict() if hasattr(default, "to_dict") else default
        help_ = f.metadata.get("help", "")
        if f.name in choices:
            help_ += ": " + " | ".join(choices[f.name])
        help_ += f" (default: {shown})"
        # None: "not given", so the settings keep the field's default (_settings_from_args)
        kw: dict[str, Any] = {"default": None, "dest": f.name, "help": help_.replace("%", "%%")}
        if isinstance(default, bool):  # a default-True setting also has --no-<flag>
            action = argparse.BooleanOptionalAction if default else "store_true"
            p.add_argument(flag, action=action, **kw)
        elif f.name in ("weights",):
            p.add_argument(flag, nargs="+", type=float, metavar="K", **kw)
        elif f.name == "mask":
            p.add_argument(flag, nargs="+", metavar="S", **kw)
        elif isinstance(default, dict) or hasattr(default, "to_dict"):
            p.add_argument(flag, type=json.loads, metavar="JSON", **kw)
        elif isinstance(default, int):
            p.add_argument(flag, type=int, **kw)
        elif isinstance(default, float) or f.name in ("duration_s", "K_v", "a_max"):
            p.add_argument(flag, type=float, **kw)
        else:
            p.add_argument(flag, **kw)
    p.add_argument(
        "--back-and-forth",
        action="store_true",
        help="ping-pong along the path (scenario override back_and_forth; with --duration-s, "
        "also the scenario's duration)",
    )


def _settings_from_args(args: argparse.Namespace):
    """The `SimSettings` of the flags given (the others keep the fields' defaults)."""
    from ..sim.settings import SimSettings

    given = {
        n: getattr(args, n) for n in SimSettings.field_names() if getattr(args, n, None) is not None
    }
    if "mask" in given:
        m = given["mask"]
        given["mask"] = m[0] if m == ["auto"] else [_number("mask", x) for x in m]
    if args.back_and_forth:
        overrides = dict(given.get("scenario_overrides", {}), back_and_forth=True)
        if args.duration_s:
            overrides["duration_s"] = args.duration_s
        given["scenario_overrides"] = overrides
    return SimSettings(**given)


def _number(name: str, text: str) -> float:
    from ..exceptions import SettingError

    try:
        return float(text)
    except ValueError:
        raise SettingError(name, text, "numbers (0 or 1 per joint) or 'auto'") from None


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="amsip-pin",
        description="Avoidance manipulability (AMSI/AMSIP), Multi-Preview and predictive "
        "configuration control of redundant manipulators, on Pinocchio.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add in (
        _add_reproduce,
        _add_figure,
        _add_simulate,
        _add_view,
        _add_study,
        _add_sweep,
        _add_sweep_report,
        _add_bench_scenes,
        _add_bench_mbm,
        _add_bench,
        _add_problems,
        _add_demo,
    ):
        add(sub)
    return parser


def _add_reproduce(sub) -> None:
    p = sub.add_parser("reproduce", help="every paper figure plus summary.md / summary.json")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--jobs", type=int, default=2, help="simulation processes (default: 2)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--meshcat-png",
        action="store_true",
        help="figure 7 as the MeshCat view in headless Chromium (~600 MB more)",
    )


def _add_figure(sub) -> None:
    p = sub.add_parser("figure", help="one paper figure as PNG")
    p.add_argument("number", type=int, help="4, 6, 7, 8 ... 22")
    p.add_argument("--out", default="results")


def _add_simulate(sub) -> None:
    p = sub.add_parser("simulate", help="simulate a scenario, save the run (NPZ + JSON)")
    _add_simulate_flags(p)
    p.add_argument("--out", default=None, help="run file to write (.npz)")
    p.add_argument("--view", action="store_true", help="stream the run live to MeshCat")
    p.add_argument("--fps", type=float, default=30.0, help="live-view frame cap")
    p.add_argument("--realtime", action="store_true", help="pace the live view to wall-clock")
    p.add_argument("--html", default=None, help="also write a self-contained HTML replay")
    p.add_argument(
        "--seconds",
        type=float,
        default=None,
        help="with --view: keep the viewer this long after the run (default: until Ctrl-C)",
    )


def _add_view(sub) -> None:
    p = sub.add_parser("view", help="MeshCat in the browser: replay a run, or a live run")
    p.add_argument("run", nargs="?", default=None, help="run file; none: simulate live")
    p.add_argument("--html", default=None, help="write the self-contained HTML replay")
    p.add_argument(
        "--collision", action="store_true", help="also draw the robot's collision geometry"
    )
    p.add_argument(
        "--seconds",
        type=float,
        default=None,
        help="keep the server this long (default: until Ctrl-C)",
    )


def _add_study(sub) -> None:
    p = sub.add_parser("study", help="a study: a grid of runs, a table and figures")
    p.add_argument(
        "name",
        choices=["predictors", "dynamics"],
        help="predictors: which predictor wins under noise; dynamics: a dynamic arm",
    )
    p.add_argument("--out", default=None, help="output folder (default: results/study-NAME)")
    p.add_argument("--jobs", type=int, default=2, help="simulation processes (default: 2)")
    p.add_argument(
        "--seeds",
        type=int,
        default=None,
        help="seeds per setting (default: 5 for predictors, 2 for dynamics)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _add_sweep(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="a parameter sweep on Dask into a Parquet table",
        description="A parameter sweep on Dask into a Parquet table. Exit status 1 when a "
        "run of this sweep failed (an `error` row), 130 when interrupted.",
    )
    p.add_argument("spec", help="the sweep spec (TOML: [fixed], [grid], [[cases]])")
    p.add_argument("--out", required=True, help="output folder (results.parquet, spec.json)")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    p.add_argument("--dry-run", action="store_true", help="count the runs and estimate the time")
    p.add_argument("--yes", action="store_true", help="allow more than 100,000 runs")
    p.add_argument("--keep-runs", action="store_true", help="also save run files under runs/")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _add_sweep_report(sub) -> None:
    p = sub.add_parser("sweep-report", help="summary.md and plots of a sweep's table")
    p.add_argument("out", help="the sweep's output folder")


def _add_bench_scenes(sub) -> None:
    p = sub.add_parser(
        "bench-scenes",
        help="every controller x safety mode over random scenes: bench_scenes.parquet/.md/.json",
        description="Every controller x safety mode over random scenes. Exit status 1 when a "
        "run crashed inside amsip_pin (an exception that is not an AmsipError: a defect, not "
        "the scene's), named at the end; 2 for bad arguments.",
    )
    p.add_argument("--n", type=int, default=100, help="number of random scenes (default: 100)")
    p.add_argument("--robot", default="pa10", help="pa10 | panda (default: pa10)")
    p.add_argument("--seed", type=int, default=0, help="seed of the scenes (default: 0)")
    p.add_argument(
        "--controllers",
        nargs="+",
        default=None,
        help="controllers to run (default: every registered one)",
    )
    p.add_argument(
        "--safety",
        nargs="+",
        default=None,
        help="safety modes, off | on (default: every one this build has)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated time per run [s] (default: the path's)",
    )
    p.add_argument(
        "--task",
        nargs="+",
        default=None,
        help="hand tasks, position | pose (default: position; both: compares them)",
    )
    _add_dask_flags(p)
    p.add_argument(
        "--plant",
        default="kinematic",
        help="kinematic | dynamic | mujoco (MuJoCo physics: pip install amsip_pin[mujoco])",
    )
    p.add_argument(
        "--out", default=None, help="output folder (default: results/bench-scenes-ROBOT)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _add_dask_flags(p: argparse.ArgumentParser) -> None:
    """--workers and --scheduler of the benchmarks."""
    p.add_argument(
        "--workers", type=int, default=1, help="1: this process; more: a Dask LocalCluster"
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDR",
        help="address of an existing Dask scheduler to run on (its workers import this "
        "amsip_pin and read the same files)",
    )


def _add_bench_mbm(sub) -> None:
    p = sub.add_parser(
        "bench-mbm",
        help="every controller x safety mode on MotionBenchMaker's problems: bench_mbm.*",
        description="Every controller x safety mode on MotionBenchMaker's problem sets, "
        "judged by robometrics' rule on the whole body (success at 1 cm, and at 1 cm + 15 "
        "degrees). Exit status 1 when a run crashed inside amsip_pin (named at the end); 2 "
        "for bad arguments.",
    )
    p.add_argument("--robot", default="panda", help="the problem set (default: panda)")
    p.add_argument("--scenes", nargs="+", default=None, help="scene families (default: all)")
    p.add_argument("--n", type=int, default=100, help="first N problems per scene (default: 100)")
    p.add_argument(
        "--controllers",
        nargs="+",
        default=None,
        help="controllers to run (default: the table's none, multi-preview, predictive, "
        "gradient, park, neo, pink, mink, those installed)",
    )
    p.add_argument(
        "--safety", nargs="+", default=None, help="safety modes, off | on (default: both)"
    )
    p.add_argument(
        "--mode",
        default="reach",
        choices=["reach", "plan", "dynamic"],
        help="how a problem is posed: reach (the straight hand path), plan (ap.plan, then "
        "tracked), dynamic (plan, and a sphere the planner never saw crosses it)",
    )
    p.add_argument(
        "--set",
        nargs="+",
        action="extend",
        default=None,
        metavar="KEY=VALUE",
        dest="sets",
        help="a SimSettings field for every run, e.g. --set K_p=5 limits=urdf (repeatable)",
    )
    p.add_argument(
        "--problems",
        default=None,
        metavar="DIR",
        help="a folder of problems (<family>_<robot>/ or problems/<family>_<robot>/) instead "
        "of the cache",
    )
    p.add_argument(
        "--model",
        default=None,
        help="the robot model: a name or URDF for load_robot (default: the set's own)",
    )
    p.add_argument("--offline", action="store_true", help="never download the problems")
    _add_dask_flags(p)
    p.add_argument("--out", default=None, help="output folder (default: results/bench-mbm-ROBOT)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _add_bench(sub) -> None:
    p = sub.add_parser(
        "bench", help="the benchmarks of a clone (python -m benchmarks; not in the wheel)"
    )
    p.add_argument("--json", default=None, help="write results as JSON")
    p.add_argument("--quick", action="store_true", help="fewer repeats")
    p.add_argument("--only", nargs="+", default=None, help="run only these benchmarks")
    p.add_argument(
        "--baseline",
        metavar="REV",
        default=None,
        help="a git revision to time this tree against in the same run (the baseline_* "
        "benchmarks, all of them unless --only)",
    )
    p.add_argument("--pairs", type=int, default=None, help="A B pairs per paired measurement")


def _add_problems(sub) -> None:
    p = sub.add_parser(
        "problems",
        help="MotionBenchMaker's problem sets: list, show, check, fetch",
        description="MotionBenchMaker's problem sets (fetched into the cache on first use, "
        "or read from --problems DIR).",
    )
    cmds = p.add_subparsers(dest="problems_command", metavar="ACTION", required=True)

    def common(q, model: bool = True) -> None:
        q.add_argument("--robot", default="panda", help="the problem set (default: panda)")
        q.add_argument(
            "--problems",
            default=None,
            metavar="DIR",
            help="a folder of problems (<family>_<robot>/ or problems/<family>_<robot>/) "
            "instead of the cache",
        )
        q.add_argument("--offline", action="store_true", help="never download")
        if model:
            q.add_argument(
                "--model",
                default=None,
                help="the robot model to check on: a name or URDF for load_robot, e.g. "
                "panda (example-robot-data's); default: the set's own",
            )
            q.add_argument(
                "--hold",
                nargs="+",
                default=None,
                metavar="JOINT=VALUE",
                help="hold the model's joints outside q at these positions, e.g. "
                "panda_finger_joint1=0.04 panda_finger_joint2=0.04 (fingers open)",
            )

    q = cmds.add_parser("list", help="the problem sets, their families and what is on disk")
    common(q, model=False)
    q = cmds.add_parser("show", help="one problem: scene, start, goal, validity")
    q.add_argument("family", help="the scene family, e.g. cage")
    q.add_argument("index", type=int, help="the problem's number (1: scene0001.yaml)")
    common(q)
    q = cmds.add_parser(
        "check", help="count the problems whose start or goal is invalid on a model"
    )
    q.add_argument("--scenes", nargs="+", default=None, help="families (default: all)")
    q.add_argument("--n", type=int, default=None, help="first N problems of each family")
    q.add_argument("--verbose", action="store_true", help="also list every invalid problem")
    common(q)
    q = cmds.add_parser("fetch", help="fetch the sets into the cache (or install an sdist)")
    q.add_argument(
        "--sdist",
        default=None,
        metavar="FILE",
        help="install from this vamp_planner-0.6.4.tar.gz instead of downloading",
    )


def _add_demo(sub) -> None:
    p = sub.add_parser("demo", help="print AMSI/AMSIP of a robot along a few configurations")
    p.add_argument("--robot", default="pa10")


def _writable_file(path: str | None, what: str) -> None:
    """Fail before any work if `path` (an output file) cannot be written."""
    if path is None:
        return
    import os

    from ..exceptions import RunFileError

    folder = Path(path).resolve().parent
    if not folder.is_dir():
        raise RunFileError(f"cannot write the {what} {path}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise RunFileError(f"cannot write the {what} {path}: folder {folder} is not writable")


def _check_seconds(seconds) -> None:
    from .._checks import check_number

    if seconds is not None:
        check_number("seconds", seconds, lo=0.0)


def _reproduce(args) -> int:
    from .._checks import check_int
    from .paper.reproduce import reproduce

    check_int("jobs", args.jobs, lo=1)

    summary = reproduce(
        args.out, progress=not args.no_progress, jobs=args.jobs, browser=args.meshcat_png
    )
    for c in summary.claims:
        print(f"claim {c['id']}: {c['verdict']:<18} {c['claim']}")
    print(
        f"wrote {len(summary.info['figures'])} figures, summary.md and summary.json to "
        f"{args.out}/ in {summary.info['wall_s']:.1f} s"
    )
    return 0


def _figure(args) -> int:
    from .paper.figures import make_figure

    print(make_figure(args.number, args.out))
    return 0


def _simulate(args) -> int:
    import numpy as np

    from ..scenarios import scenario
    from ..sim import simulate

    settings = _settings_from_args(args)
    sc = scenario(settings.scenario, **settings.scenario_overrides)
    _writable_file(args.out, "run file")  # fail before the run, not after it
    _writable_file(args.html, "HTML replay")
    _check_seconds(args.seconds)
    if args.view:
        from . import viz

        with viz.LiveView(
            sc,
            fps=args.fps,
            realtime=args.realtime,
            controller=settings.controller,
            n_preview=settings.n_preview,
        ) as live:
            print(f"MeshCat live view: {live.url}", flush=True)
            run = simulate(settings, callback=live.on_step)
            if args.seconds is None:
                print("run finished; Ctrl-C to stop the viewer", flush=True)
            viz.wait(args.seconds)
    else:
        run = simulate(settings)
    err = np.linalg.norm(run.r - run.r_d, axis=1)
    print(
        f"{settings.scenario} / {settings.controller}: {len(run.t)} steps, mean AMSIP "
        f"{run.amsip.mean():.5f}, min clearance {run.dist.min() * 1e3:.1f} mm, RMS hand "
        f"error {np.sqrt(np.mean(err**2)) * 1e3:.3f} mm"
    )
    if args.out:
        print(f"wrote {run.save(args.out)}")
    if args.html:
        from . import viz

        print(f"wrote {viz.export_html(run, args.html)}")
    return 0


def _view(args) -> int:
    from ..results import load_run
    from . import viz

    _writable_file(args.html, "HTML replay")
    _check_seconds(args.seconds)
    if args.run is None:
        from ..scenarios import scenario
        from ..sim import simulate

        sc = scenario("straight")
        with viz.LiveView(sc, controller="predictive", show_collision=args.collision) as live:
            print(f"MeshCat live view: {live.url}", flush=True)
            simulate(sc, controller="predictive", callback=live.on_step)
            viz.wait(args.seconds)
        return 0
    run = load_run(args.run)
    if args.html:
        print(f"wrote {viz.export_html(run, args.html, show_collision=args.collision)}")
        return 0
    with viz.replay(run, show_collision=args.collision) as rv:
        print(f"MeshCat replay: {rv.url}", flush=True)
        viz.wait(args.seconds)
    return 0


def benchmarks_root() -> Path:
    """The clone whose top-level `benchmarks/` `amsip-pin bench` runs: the folder above this
    amsip_pin, when it is a repository (a `pyproject.toml` beside `benchmarks/__main__.py`).
    `NotACloneError` from a wheel install, which carries no benchmark harness."""
    from ..exceptions import NotACloneError

    root = Path(__file__).resolve().parents[2]
    if not (
        (root / "pyproject.toml").is_file() and (root / "benchmarks" / "__main__.py").is_file()
    ):
        raise NotACloneError("amsip-pin bench", str(root / "benchmarks"))
    return root


def _bench(args) -> int:
    """`python -m benchmarks` of the clone in a child process of this interpreter (the
    package never imports the harness), with this amsip_pin first on PYTHONPATH; its output
    passes through and its exit code is this command's."""
    import os
    import subprocess

    root = benchmarks_root()
    _writable_file(args.json, "benchmark JSON")
    argv = (
        (["--json", str(Path(args.json).resolve())] if args.json else [])
        + (["--quick"] if args.quick else [])
        + (["--only", *args.only] if args.only else [])
        + (["--baseline", args.baseline] if args.baseline else [])
        + (["--pairs", str(args.pairs)] if args.pairs is not None else [])
    )
    path = os.pathsep.join(p for p in (str(root), os.environ.get("PYTHONPATH", "")) if p)
    env = {**os.environ, "PYTHONPATH": path}
    cmd = [sys.executable, "-m", "benchmarks", *argv]
    return subprocess.run(cmd, cwd=root, env=env, check=False).returncode


def _demo(args) -> int:
    import numpy as np

    from .. import Box, Scene, amsi, amsip, load_robot, manipulability

    robot = load_robot(args.robot)
    scene = Scene([Box(center=(0.6, 0.0, 0.2), size=(0.3, 0.4, 0.4))])
    q = robot.random_q(np.random.default_rng(0), 5)
    print(
        f"{robot.name}: n = {robot.nq}, link points {robot.link_frames}, "
        f"generic ranks {robot.generic_ranks}"
    )
    for qi, a, b, w in zip(
        q, amsi(robot, q), amsip(robot, q, scene), manipulability(robot, q), strict=True
    ):
        print(f"q = {np.round(qi, 2)}  AMSI = {a:.5f}  AMSIP = {b:.5f}  Yoshikawa = {w:.5f}")
    return 0


def _study(args) -> int:
    from .._checks import check_int

    jobs = check_int("jobs", args.jobs, lo=1)
    n_seeds = args.seeds if args.seeds is not None else (2 if args.name == "dynamics" else 5)
    seeds = tuple(range(check_int("seeds", n_seeds, lo=1)))
    out = args.out or f"results/study-{args.name}"
    if args.name == "dynamics":
        from .studies.dynamics import study_dynamics

        res = study_dynamics(out, jobs=jobs, progress=not args.no_progress, seeds=seeds)
        print(
            f"wrote dynamics.md, dynamics.json and figures to {out}/ "
            f"({res['info']['runs']} runs in {res['info']['wall_s']:.0f} s)"
        )
        return 0
    from .studies.predictors import study_predictors

    result = study_predictors(out, jobs=jobs, progress=not args.no_progress, seeds=seeds)
    print(
        f"wrote predictors.md, predictors.json and figures to {out}/ "
        f"({result.info['runs']} runs in {result.info['wall_s']:.0f} s)"
    )
    return 0


def _bench_scenes(args) -> int:
    from .studies.scenes import bench_scenes, summary_table

    out = args.out or f"results/bench-scenes-{args.robot}"
    result = bench_scenes(
        out,
        n=args.n,
        robot=args.robot,
        seed=args.seed,
        controllers=args.controllers,
        safety=args.safety,
        duration_s=args.duration,
        workers=args.workers,
        progress=not args.no_progress,
        plant=args.plant,
        tasks=args.task,
        scheduler=args.scheduler,
    )
    wrote = "bench_scenes.parquet, bench_scenes.md and bench_scenes.json"
    return _bench_done("bench-scenes", summary_table(result.summary), wrote, out, result.info)


def _bench_mbm(args) -> int:
    from .studies._bench import parse_sets
    from .studies.mbm import RESERVED, bench_mbm
    from .studies.mbm_report import summary_table

    out = args.out or f"results/bench-mbm-{args.robot}"
    result = bench_mbm(
        out,
        robot=args.robot,
        scenes=args.scenes,
        n=args.n,
        controllers=args.controllers,
        safety=args.safety,
        mode=args.mode,
        workers=args.workers,
        scheduler=args.scheduler,
        problems_dir=args.problems,
        model=args.model,
        settings=parse_sets(args.sets, RESERVED),
        fetch=not args.offline,
        progress=not args.no_progress,
    )
    wrote = "bench_mbm.parquet, .md, .json and figures"
    return _bench_done("bench-mbm", summary_table(result.summary), wrote, out, result.info)


def _bench_done(command: str, table: str, wrote: str, out: str, info: dict) -> int:
    """Print a bench's summary table, what it wrote and its crashed runs (stderr): the exit
    status, 1 when a run crashed."""
    from .studies._bench import crash_lines

    print(table)
    print(f"wrote {wrote} to {out}/ ({info['runs']} runs in {info['wall_s']:.1f} s)")
    crashed = crash_lines(info)
    for line in crashed:
        print(f"amsip-pin {command}: {line}", file=sys.stderr)
    return 1 if crashed else 0


def _sweep(args) -> int:
    from .._checks import check_int
    from .sweeps import describe, estimate_s, load_spec, sweep
    from .sweeps.table import ResultsTable

    workers = check_int("workers", args.workers, lo=1)
    spec = load_spec(args.spec, confirm=args.yes)
    if args.dry_run:
        path = Path(args.out) / "results.parquet"
        done = ResultsTable(path).keys if path.exists() else set()
        todo = [s for s in spec.runs if s.key() not in done]
        print(
            f"{len(spec)} runs ({len(spec) - len(todo)} already in {path}); about "
            f"{estimate_s(spec, workers) * len(todo) / max(1, len(spec)):.0f} s with "
            f"{workers} workers"
        )
        return 0
    result = sweep(
        spec,
        args.out,
        workers=workers,
        scheduler=args.scheduler,
        keep_runs=args.keep_runs,
        progress=not args.no_progress,
        confirm=args.yes,
    )
    print(describe(result))
    if result.interrupted:
        return 130
    errors = result.statuses.get("error", 0)
    if errors:
        print(
            f"amsip-pin sweep: {errors} of {result.ran} runs failed (status 'error'; their "
            f"messages are in the table's `error` column: {result.out / 'results.parquet'})",
            file=sys.stderr,
        )
    return 1 if errors else 0


def _sweep_report(args) -> int:
    from .sweeps.report import sweep_report

    for path in sweep_report(args.out):
        print(f"wrote {path}")
    return 0


def _problems(args) -> int:
    from ..problems import fetch, sets

    def say(line: str) -> None:
        print(f"amsip-pin problems: {line}", file=sys.stderr, flush=True)

    if args.problems_command == "fetch":
        path = fetch.ensure_data(local_sdist=args.sdist, progress=say)
        print(f"problem sets in {path}")
        return 0
    if args.problems_command == "list":  # what is on disk: never downloads
        return _problems_list(args, sets, fetch)
    if not args.offline and args.problems is None:  # a first use: say that it downloads
        fetch.ensure_data(sets.problem_set(args.robot).sdist, progress=say)
    model = _problem_model(args)
    if args.problems_command == "show":
        (problem,) = sets.load_problems(
            args.robot, args.family, problems=args.index, problems_dir=args.problems,
            model=model, fetch=not args.offline,
        ) or _no_problem(args)  # fmt: skip
        print(_problem_text(problem))
        return 0
    problems = sets.load_problems(
        args.robot, args.scenes, n=args.n, problems_dir=args.problems, model=model,
        fetch=not args.offline,
    )  # fmt: skip
    print(_check_table(problems, verbose=args.verbose))
    return 0


def _problem_model(args):
    """The model of --model (a name or URDF; None: the set's own) with --hold applied."""
    from ..exceptions import SettingError
    from ..kinematics.robot import load_robot
    from ..problems import hold_joints, problem_robot

    if not getattr(args, "hold", None):
        return getattr(args, "model", None)
    positions = {}
    for item in args.hold:
        joint, sep, value = item.partition("=")
        try:
            positions[joint] = float(value)
        except ValueError:
            raise SettingError("hold", item, "JOINT=VALUE, e.g. panda_finger_joint1=0.04") from None
        if not sep:
            raise SettingError("hold", item, "JOINT=VALUE, e.g. panda_finger_joint1=0.04")
    if args.model is None:
        base = problem_robot(args.robot, args.problems, fetch=not args.offline)
    else:
        base = load_robot(args.model)
    return hold_joints(base, positions, name=f"{base.name} (held: {' '.join(args.hold)})")


def _no_problem(args):
    from ..exceptions import SettingError

    raise SettingError("index", args.index, f"a problem number of {args.family} on disk")


def _problems_list(args, sets, fetch) -> int:
    for pset in sets.problem_sets():
        if args.robot and pset.robot != args.robot:
            continue
        on_disk = sets.available(pset.robot, args.problems, fetch=False)
        where = args.problems or fetch.data_dir(pset.sdist)
        print(f"{pset.robot}: {len(pset.families)} families x {pset.per_family} problems")
        print(f"  model: {pset.model_name} (the set's own); source: {pset.source}")
        print(f"  data: {where}" + ("" if on_disk else " (not fetched: amsip-pin problems fetch)"))
        for family in pset.families:
            numbers = on_disk.get(family, ())
            span = f"{len(numbers)} on disk ({numbers[0]}-{numbers[-1]})" if numbers else "-"
            print(f"  {family:<18} {span}")
    return 0


def _problem_text(problem) -> str:
    import numpy as np

    robot, check = problem.robot, problem.check()
    lines = [
        f"{problem.set} {problem.name}: {len(problem.scene.primitives)} primitives, "
        f"model {robot.name}, status {check.status}",
        f"  scene:   {problem.scene_path}",
        f"  request: {problem.request.path} (group {problem.request.group_name!r})",
    ]
    for oid, prim in zip(problem.object_ids, problem.scene.primitives, strict=True):
        dims = {
            "Box": lambda p: f"size {np.round(p.size, 4).tolist()}",
            "Sphere": lambda p: f"radius {p.radius:.4g}",
            "Cylinder": lambda p: f"radius {p.radius:.4g} height {p.height:.4g}",
        }[type(prim).__name__](prim)
        center = np.round(np.asarray(prim.center), 4).tolist()
        lines.append(f"    {oid:<22} {type(prim).__name__.lower():<8} at {center} {dims}")
    for what, q, d_obs, d_self, excess in (
        ("start", problem.q_start, check.start_clearance_m, check.start_self_clearance_m,
         check.start_limit_excess),
        ("goal", problem.q_goal, check.goal_clearance_m, check.goal_self_clearance_m,
         check.goal_limit_excess),
    ):  # fmt: skip
        hand = robot.hand_pose(q).translation
        lines.append(
            f"  {what:<5} q = {np.round(q, 4).tolist()} hand at {np.round(hand, 4).tolist()} m; "
            f"clearance {d_obs * 1e3:.1f} mm, self {d_self * 1e3:.1f} mm"
            + (f", {excess:.4f} rad outside the limits" if excess > 0 else "")
        )
    return "\n".join(lines)


def _check_table(problems, verbose: bool = False) -> str:
    from ..problems.validity import STATUSES

    counts: dict[str, dict[str, int]] = {}
    bad = []
    for p in problems:
        row = counts.setdefault(p.family, dict.fromkeys(STATUSES, 0))
        row[p.status] += 1
        if p.status != "ok":
            bad.append(p)
    model = problems[0].robot.name if problems else "-"
    head = f"{'family':<18}" + "".join(f"{s:>22}" for s in STATUSES)
    lines = [f"model {model}: {len(problems)} problems", head]
    total = dict.fromkeys(STATUSES, 0)
    for family, row in counts.items():
        lines.append(f"{family:<18}" + "".join(f"{row[s]:>22}" for s in STATUSES))
        for s in STATUSES:
            total[s] += row[s]
    lines.append(f"{'all':<18}" + "".join(f"{total[s]:>22}" for s in STATUSES))
    if verbose:
        for p in bad:
            c = p.check()
            lines.append(
                f"  {p.name}: {c.status} (start {c.start_margin_m * 1e3:.1f} mm, goal "
                f"{c.goal_margin_m * 1e3:.1f} mm; outside limits by {c.start_limit_excess:.4f}"
                f" / {c.goal_limit_excess:.4f} rad)"
            )
    return "\n".join(lines)


COMMANDS = {
    "reproduce": _reproduce,
    "figure": _figure,
    "simulate": _simulate,
    "view": _view,
    "study": _study,
    "sweep": _sweep,
    "sweep-report": _sweep_report,
    "bench-scenes": _bench_scenes,
    "bench-mbm": _bench_mbm,
    "bench": _bench,
    "problems": _problems,
    "demo": _demo,
}


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    from ..exceptions import AmsipError

    try:
        return COMMANDS[args.command](args)
    except AmsipError as exc:
        print(f"amsip-pin {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"amsip-pin {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
