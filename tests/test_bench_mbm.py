"""`amsip-pin bench-mbm`: MotionBenchMaker's problems under every controller x safety mode,
on the vendored problems of tests/data/mbm (no download)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pinocchio as pin
import psutil
import pytest

import amsip_pin as ap
from amsip_pin.apps.cli import main
from amsip_pin.apps.studies import _bench
from amsip_pin.apps.studies import mbm as bench
from amsip_pin.avoidance.body import GJK_TOLERANCE
from amsip_pin.problems import load_problems

DATA = Path(__file__).resolve().parent / "data" / "mbm"
ROW_COLUMNS = [
    "robot", "model", "scene", "problem", "controller", "safety", "mode", "status", "error",
    "success_1cm", "success_1cm_15deg", "failure", "env_contact", "self_contact",
    "limit_violation", "min_clearance_m", "min_self_clearance_m", "final_clearance_m",
    "final_self_clearance_m", "final_limit_margin_rad", "final_position_error_m",
    "final_orientation_error_rad", "time_to_1cm_s", "hand_path_m", "joint_path_rad",
    "mean_amsip", "ms_per_step", "planning_s", "n_steps", "wall_s",
]  # fmt: skip
FILES = ["bench_mbm.json", "bench_mbm.md", "bench_mbm.parquet", "contacts_by_scene.png",
         "success_by_scene.png"]  # fmt: skip


def _argv(out: Path, *flags: str) -> list[str]:
    return ["bench-mbm", "--problems", str(DATA), "--out", str(out), "--no-progress", *flags]


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_tiny_run_writes_one_judged_row_per_problem_controller_and_safety(tmp_path, capsys):
    out = tmp_path / "mbm"
    argv = _argv(out, "--scenes", "box", "cage", "--n", "1", "--controllers", "none",
                 "gradient", "--safety", "off", "on")  # fmt: skip
    assert main(argv) == 0
    assert "| none | off | 2 |" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == FILES  # nothing half-written left
    rows = pd.read_parquet(out / "bench_mbm.parquet")
    assert list(rows.columns) == ROW_COLUMNS
    keys = list(zip(rows.scene, rows.problem, rows.controller, rows.safety, strict=True))
    assert len(keys) == len(set(keys)) == 8
    assert set(keys) == {(f, 1, c, m) for f in ("box", "cage") for c in ("none", "gradient")
                         for m in ("off", "on")}  # fmt: skip
    assert (rows.status == "ok").all() and set(rows.model) == {"mbm-panda"}
    # robometrics' rule, from the row's own columns
    clean = ~rows.env_contact & ~rows.self_contact & ~rows.limit_violation
    rule = clean & (rows.final_position_error_m < 0.01)
    assert (rows.success_1cm == rule).all()
    assert (
        rows.success_1cm_15deg == rule & (rows.final_orientation_error_rad < np.radians(15))
    ).all()
    assert (rows.env_contact == (rows.min_clearance_m < 0)).all()
    assert (rows.self_contact == (rows.min_self_clearance_m < 0)).all()
    assert ((rows.failure == "") == rows.success_1cm_15deg).all()
    # a row against its run, simulated again here and judged independently
    (problem,) = load_problems("panda", "box", problems=1, problems_dir=DATA)
    run = ap.simulate(problem.scenario(), controller="gradient", safety=True)
    row = rows[(rows.scene == "box") & (rows.controller == "gradient") & (rows.safety == "on")]
    row = row.iloc[0]
    robot = problem.robot
    goal, end = robot.hand_pose(problem.q_goal), robot.hand_pose(run.q[-1])
    assert row.final_position_error_m == pytest.approx(
        np.linalg.norm(end.translation - goal.translation), abs=1e-9
    )
    angle = np.linalg.norm(pin.log3(goal.rotation @ end.rotation.T))
    assert row.final_orientation_error_rad == pytest.approx(angle, abs=1e-7)
    assert row.min_clearance_m == run.clearance.min()
    assert row.min_self_clearance_m == run.self_clearance.min()
    outside = (run.q < robot.lower) | (run.q > robot.upper)
    assert row.limit_violation == bool(outside.any())
    margin = np.minimum(run.q[-1] - robot.lower, robot.upper - run.q[-1]).min()
    assert row.final_limit_margin_rad == pytest.approx(margin, abs=1e-12)
    assert row.final_clearance_m == run.clearance[-1]
    _judged_independently(problem, run)
    assert row.n_steps == len(run.t) and row.mean_amsip == pytest.approx(run.amsip.mean())
    hand = np.array([robot.hand_pose(q).translation for q in run.q])
    assert row.hand_path_m == pytest.approx(
        np.linalg.norm(np.diff(hand, axis=0), axis=1).sum(), rel=1e-9
    )
    # the summary and the report
    data = json.loads((out / "bench_mbm.json").read_text())
    for s in data["summary"]:
        group = rows[(rows.controller == s["controller"]) & (rows.safety == s["safety"])]
        assert s["posed"] == 2 and s["success_1cm_pct"] == 100.0 * group.success_1cm.mean()
        assert s["env_contact_runs"] == group.env_contact.sum()
    md = (out / "bench_mbm.md").read_text()
    assert "## Why it fails" in md and "| gradient | on | 2 |" in md


def _judged_independently(problem, run, every: int = 25) -> None:
    """The run's whole-body clearances (hulls of the meshes; boxes and cylinders exact)
    against yourdfpy + trimesh meshes + coal (`wholebody_judge`) at every `every`-th step:
    never above the meshes' distance (to coal's 1e-8 m), at most 1 mm below it (a hull's
    face nearer than its mesh: 0.75 mm at most on this run)."""
    from wholebody_judge import Judge, scene_obstacles

    assert any(isinstance(p, ap.Cylinder) for p in problem.scene.primitives)
    judge = Judge(DATA / "panda.urdf", [f"panda_joint{i}" for i in range(1, 8)],
                  package_root=DATA, srdf=DATA / "panda.srdf")  # fmt: skip
    obstacles = scene_obstacles(problem.scene)
    for k in range(0, len(run.t), every):
        for got, want in ((run.clearance[k], judge.obstacle_distance(run.q[k], obstacles)),
                          (run.self_clearance[k], judge.self_distance(run.q[k]))):  # fmt: skip
            assert got <= want + 1e-8
            assert got >= want - 1e-3 if want > 0 else got <= 1e-8


def test_problems_invalid_on_the_model_are_not_run_and_counted_apart(tmp_path, capsys):
    """On example-robot-data's Panda (closed fingers) the vendored goals are in collision:
    their rows carry the check's status, no run, NA where a run is judged."""
    out = tmp_path / "mbm"
    argv = _argv(out, "--scenes", "cage", "box", "--n", "1", "--controllers", "none",
                 "--safety", "off", "on", "--model", "panda")  # fmt: skip
    assert main(argv) == 0
    rows = pd.read_parquet(out / "bench_mbm.parquet")
    assert list(rows.columns) == ROW_COLUMNS and len(rows) == 4
    assert set(rows.status) == {"goal_in_collision"} and set(rows.model) == {"panda"}
    for column in ("success_1cm", "success_1cm_15deg", "env_contact", "limit_violation"):
        assert rows[column].isna().all()
    assert rows.final_position_error_m.isna().all() and (rows.n_steps == 0).all()
    info = json.loads((out / "bench_mbm.json").read_text())
    assert info["info"]["runs"] == 0 and info["info"]["statuses"]["goal_in_collision"] == 2
    assert all(s["posed"] == 0 for s in info["summary"])
    assert "Not posed (invalid on panda" in (out / "bench_mbm.md").read_text()


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_crashing_controller_is_a_named_row_and_fails_the_command(tmp_path, capsys, monkeypatch):
    from amsip_pin.control import NoRedundancy

    def boom(self, period):
        raise RuntimeError("boom in the law")

    monkeypatch.setattr(NoRedundancy, "redundant_term", boom)
    out = tmp_path / "mbm"
    argv = _argv(out, "--scenes", "cage", "--n", "1", "--controllers", "none", "gradient",
                 "--safety", "off", "--set", "duration_s=0.3")  # fmt: skip
    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "amsip-pin bench-mbm: 1 of 2 runs crashed inside amsip_pin (not because of their "
        "scene; their rows are in the table with status 'crashed'):",
        "amsip-pin bench-mbm:   1 x RuntimeError: boom in the law (first: cage/1 none safety off)",
    ]
    rows = pd.read_parquet(out / "bench_mbm.parquet")
    assert list(rows.status) == ["crashed", "ok"]
    assert list(rows.failure)[0] == "crashed" and not rows.success_1cm.iloc[0]
    assert rows.error.iloc[0] == "RuntimeError: boom in the law"
    assert (rows.n_steps.iloc[1]) == 11  # duration_s = 0.3 s: the --set reached the run


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--controllers", "none", "nope"], "allowed: none | multi-preview | predictive"),
        (["--scenes", "kitchen"], "allowed: None (all) or families of the set: table_pick"),
        (["--robot", "ur5"], "allowed: panda"),
        (["--safety", "maybe"], "allowed: off | on"),
        (["--workers", "0"], "workers"),
        (["--set", "K_q=3"], "setting='K_q'"),
        (["--set", "K_p=-1"], "K_p"),
        (["--set", "controller=neo"], "a setting other than scenario"),
        (["--set", "K_p"], "KEY=VALUE"),
        (["--n", "0"], "n=0"),
    ],
)
def test_bad_arguments_name_the_allowed_values_and_write_nothing(tmp_path, capsys, flags, message):
    assert main(_argv(tmp_path / "b", *flags)) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


def test_bad_arguments_are_amsip_errors(tmp_path):
    with pytest.raises(ap.SettingError, match="nope.*allowed: none"):
        bench.bench_mbm(tmp_path / "b", controllers=["none", "nope"], problems_dir=DATA)
    with pytest.raises(ap.SettingError, match="kitchen.*cage"):
        bench.bench_mbm(tmp_path / "b", scenes=["kitchen"], problems_dir=DATA)
    with pytest.raises(ap.SettingError, match="mode.*allowed: reach | plan | dynamic"):
        bench.bench_mbm(tmp_path / "b", mode="fly", problems_dir=DATA)
    with pytest.raises(ap.SettingError, match="safety"):
        bench.bench_mbm(tmp_path / "b", settings={"safety": True}, problems_dir=DATA)
    assert not (tmp_path / "b").exists()


def test_mode_has_its_flag_with_its_three_choices(capsys):
    with pytest.raises(SystemExit):
        main(["bench-mbm", "--mode", "fly"])
    assert "invalid choice: 'fly'" in capsys.readouterr().err
    with pytest.raises(ap.SettingError, match="reach | plan | dynamic"):
        bench.check_mode("fly")


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_plan_and_dynamic_modes_plan_then_track(tmp_path, capsys):
    """``--mode plan``: the problem planned (`ap.plan`, seed 0), then tracked; the row has
    the planning time; ``dynamic``: the same plan with a sphere crossing it (a moving
    obstacle in the run's scene: the run records its offsets)."""
    pytest.importorskip("ompl")
    for mode in ("plan", "dynamic"):
        out = tmp_path / mode
        argv = _argv(out, "--scenes", "bookshelf_small", "--n", "1", "--controllers", "none",
                     "--safety", "on", "--mode", mode)  # fmt: skip
        assert main(argv) == 0
        rows = pd.read_parquet(out / "bench_mbm.parquet")
        assert list(rows.columns) == ROW_COLUMNS and len(rows) == 1
        row = rows.iloc[0]
        assert row["mode"] == mode and row["status"] == "ok" and row["planning_s"] > 0
    job = bench.MbmJob("panda", "bookshelf_small", 1, "none", "on", str(DATA), mode="dynamic")
    sc, _ = bench.posed(bench.load_problem(job), job)
    assert sc.scene.moving and len(sc.scene.motions) == 1
    again, _ = bench.posed(bench.load_problem(job), job)
    assert again.scene.primitives[-1] == sc.scene.primitives[-1]  # seeded


def test_the_crossing_sphere_meets_the_plan_at_its_middle(panda):
    """The sphere is at one of the arm's points (hand or link point) at q(t_m), t_m = T / 2,
    with a radius and speed in their ranges, horizontal, and the same for the same seed."""
    from amsip_pin.planning.timing import TimedPath
    from amsip_pin.problems.dynamic import RADIUS_M, SPEED_M_S, crossing_sphere

    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    planned = ap.PlannedPath(panda, TimedPath([q0, q0 + 0.4], panda.model.velocityLimit, 2.0),
                             "rrtconnect", 0.1, 0.1, 1, 1.0, 0.005, 0.02, 0)  # fmt: skip
    T = planned.duration_s
    for seed in range(5):
        m = crossing_sphere(panda, planned, 3.0 * T, seed)
        c = np.asarray(m.at(T / 2).center)
        points = [panda.frame_position(planned.q(T / 2), f)
                  for f in (panda.hand_frame, *panda.link_frames)]  # fmt: skip
        assert min(np.linalg.norm(c - p) for p in points) < 1e-9
        v = m.velocity(T / 2)
        assert SPEED_M_S[0] <= np.linalg.norm(v) <= SPEED_M_S[1] and v[2] == 0.0
        assert RADIUS_M[0] <= m.primitive.radius <= RADIUS_M[1]
        same = crossing_sphere(panda, planned, 3.0 * T, seed)
        assert same.primitive == m.primitive and np.array_equal(same.velocity(0.3), m.velocity(0.3))


def test_default_controllers_are_the_tables_registered_ones():
    from amsip_pin.control import law_names

    want = tuple(c for c in bench.BENCH_CONTROLLERS if c in law_names())
    assert _bench.check_controllers(None, bench.BENCH_CONTROLLERS) == want
    assert "none" in want and "pink" in want and set(want) <= set(bench.BENCH_CONTROLLERS)


def test_set_values_are_parsed_as_json_then_checked_by_the_settings():
    sets = _bench.parse_sets(["K_p=5", "limits=urdf", "mask=[1,1,1,1,1,1,0]", "safety=true"])
    assert sets == {"K_p": 5, "limits": "urdf", "mask": [1, 1, 1, 1, 1, 1, 0], "safety": True}
    with pytest.raises(ap.SettingError, match="safety.*a setting other than"):
        _bench.parse_sets(["safety=true"], bench.RESERVED)
    with pytest.raises(ap.SettingError, match="posture"):
        _bench.parse_sets(["posturegain=1"])


def test_a_run_lost_with_its_worker_is_a_crashed_row():
    job = bench.MbmJob("panda", "cage", 1, "none", "on")
    row = bench.lost_row((job,), RuntimeError("worker died"))
    assert set(row) == set(ROW_COLUMNS) and row["status"] == row["failure"] == "crashed"
    assert row["error"] == "RuntimeError: worker died" and row["success_1cm"] is False


def test_time_to_1cm_is_when_the_hand_stays_within():
    t = np.arange(5) * 0.1
    assert bench.time_to(t, np.array([0.5, 0.005, 0.02, 0.004, 0.003]), 0.01) == t[3]
    assert bench.time_to(t, np.array([0.005] * 5), 0.01) == 0.0
    assert np.isnan(bench.time_to(t, np.array([0.5, 0.005, 0.004, 0.003, 0.02]), 0.01))


def test_failures_are_classified_in_order():
    base = {
        "success_1cm_15deg": False,
        "env_contact": False,
        "self_contact": False,
        "limit_violation": False,
        "final_position_error_m": 0.05,
        "final_clearance_m": 0.3,
        "final_self_clearance_m": 0.0214,
        "final_limit_margin_rad": 0.2,
    }
    held, free = bench.Stops(0.02, True, 0.05), bench.Stops(0.02, False, 0.0)
    classify = bench.classify
    assert classify(base, held) == "local_minimum"
    assert classify({**base, "final_clearance_m": 0.0205}, held) == "stalled"
    assert classify({**base, "final_self_clearance_m": 0.0202}, held) == "stalled"
    assert classify({**base, "final_clearance_m": 0.0205}, free) == "local_minimum"
    assert classify({**base, "final_limit_margin_rad": 0.0502}, held) == "joint_limits"
    assert classify({**base, "final_limit_margin_rad": 0.0502}, free) == "local_minimum"
    assert classify({**base, "limit_violation": True}, free) == "joint_limits"
    contact = {**base, "self_contact": True, "limit_violation": True}
    assert classify(contact, free) == "contact"
    assert classify({**base, "final_position_error_m": 0.001}, held) == "orientation"
    assert classify({**base, "success_1cm_15deg": True}, held) == ""


def test_the_stops_follow_the_settings():
    stops = bench.stops_of(ap.SimSettings(controller="none"))
    assert stops == bench.Stops(0.02, False, 0.05)
    assert bench.stops_of(ap.SimSettings(controller="none", safety=True)).obstacles
    assert bench.stops_of(ap.SimSettings(controller="neo")).obstacles
    assert bench.stops_of(ap.SimSettings(limits="none")).joint_stop_rad == 0.0


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_on_a_local_cluster_the_rows_are_those_of_the_process_and_no_process_is_left(tmp_path):
    kw = dict(scenes=["box"], n=1, controllers=["none"], safety=["on"], problems_dir=DATA,
              progress=False, settings={"duration_s": 0.6})  # fmt: skip
    here = bench.bench_mbm(tmp_path / "a", **kw)
    there = bench.bench_mbm(tmp_path / "b", workers=2, **kw)
    a, b = here.rows[0], there.rows[0]
    assert a["status"] == b["status"] == "ok"
    for column in ("final_position_error_m", "mean_amsip", "hand_path_m"):
        assert a[column] == b[column]  # the run itself: bit for bit
    # coal's distances converge to its GJK tolerance from warm starts that depend on what
    # the process computed before (measured: 2.5e-11 m apart after other tests ran first)
    assert abs(a["min_clearance_m"] - b["min_clearance_m"]) <= 2 * GJK_TOLERANCE
    left = [p for p in psutil.Process().children(recursive=True)
            if "resource_tracker" not in " ".join(p.cmdline())]  # fmt: skip
    assert not left


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_on_an_existing_scheduler_the_bench_runs_there_and_leaves_it_open(tmp_path):
    from dask.distributed import Client

    from amsip_pin.apps.sweeps import local_cluster

    kw = dict(scenes=["box"], n=1, controllers=["none"], safety=["off"], problems_dir=DATA,
              progress=False, settings={"duration_s": 0.3})  # fmt: skip
    with local_cluster(1) as cluster:
        result = bench.bench_mbm(tmp_path / "a", scheduler=cluster.scheduler_address, **kw)
        assert result.rows[0]["status"] == "ok" and result.info["scheduler"]
        with Client(cluster) as client:  # the bench closed its client, not the cluster
            assert len(client.scheduler_info()["workers"]) == 1
        # a task Dask returns as an exception (a dead worker's KilledWorker, here a raise)
        # is the caller's `lost` row, the others are kept
        import operator

        done = _bench.run_jobs(operator.truediv, [(1, 2), (1, 0)], scheduler=
                               cluster.scheduler_address, progress=False,
                               lost=lambda job, exc: ("lost", job, type(exc).__name__))  # fmt: skip
        assert done == [0.5, ("lost", (1, 0), "ZeroDivisionError")]
    assert (tmp_path / "a" / "bench_mbm.parquet").is_file()
