"""Scenarios from parts (`make_scenario`, `LinePath`, `ArcPath`), reproducible random scenes
(`random_scenes`) and the `bench-scenes` benchmark."""

from __future__ import annotations

import json
import warnings
from collections import Counter

import numpy as np
import pandas as pd
import pytest
from wholebody_judge import robot_judge, scene_obstacles

import amsip_pin as ap
from amsip_pin.apps.cli import main
from amsip_pin.apps.studies import scenes as bench
from amsip_pin.scenarios import check_reachable, scenario, scenario_of
from amsip_pin.scenarios import generator as rs

# ----- LinePath and ArcPath against closed forms ------------------------------------------


def _central_difference(path, t: float, h: float = 1e-6) -> np.ndarray:
    return (path(t + h)[0] - path(t - h)[0]) / (2 * h)


def test_line_path_is_the_closed_form():
    a, b, T = np.array([0.4, -0.3, 0.5]), np.array([0.1, 0.2, 0.8]), 4.0
    path = ap.LinePath(tuple(a), tuple(b), T)
    for t in (0.0, 0.7, 2.0, 3.99):
        r, v = path(t)
        np.testing.assert_allclose(r, a + (t / T) * (b - a), atol=1e-15)
        np.testing.assert_allclose(v, (b - a) / T, atol=1e-15)
    for t, held in ((-1.0, a), (T, b), (T + 2.0, b)):
        r, v = path(t)
        np.testing.assert_allclose(r, held, atol=1e-15)
        np.testing.assert_array_equal(v, np.zeros(3))
    assert path.length_m == pytest.approx(np.linalg.norm(b - a), rel=1e-15)


def test_back_and_forth_line_is_the_cosine_ping_pong():
    a, b, T = np.array([0.65, -0.2]), np.array([0.65, 0.2]), 2.0
    path = ap.LinePath(start=tuple(a), end=tuple(b), duration_s=T, mode="back-and-forth")
    for t in (0.0, 0.3, 1.0, 2.0, 3.1):
        s = 0.5 * (1 - np.cos(np.pi * t / T))
        np.testing.assert_allclose(path(t)[0], a + s * (b - a), atol=1e-15)
        np.testing.assert_allclose(path(t)[1], _central_difference(path, t), atol=1e-8)
    np.testing.assert_allclose(path(2 * T)[0], a, atol=1e-15)  # back at the start


def test_arc_path_is_the_closed_form():
    c, R = np.array([0.55, 0.0, 0.48]), 0.25
    u, v = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.6, 0.8])
    a0, a1, T = 0.3, -1.1, 3.0  # clockwise
    path = ap.ArcPath(tuple(c), R, tuple(u), tuple(v), a0, a1, T)
    for t in (0.0, 0.4, 1.5, 2.9):
        th = a0 + (t / T) * (a1 - a0)
        r, rdot = path(t)
        np.testing.assert_allclose(r, c + R * (np.cos(th) * u + np.sin(th) * v), atol=1e-15)
        assert np.linalg.norm(r - c) == pytest.approx(R, rel=1e-14)
        assert np.linalg.norm(rdot) == pytest.approx(R * abs(a1 - a0) / T, rel=1e-12)
        assert abs((r - c) @ rdot) < 1e-14  # tangent
        if t > 0:  # (held before 0)
            np.testing.assert_allclose(rdot, _central_difference(path, t), atol=1e-8)
    end = c + R * (np.cos(a1) * u + np.sin(a1) * v)
    for t in (T, T + 1.0):
        np.testing.assert_allclose(path(t)[0], end, atol=1e-15)
        np.testing.assert_array_equal(path(t)[1], np.zeros(3))
    assert path.length_m == pytest.approx(R * 1.4)


@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: ap.LinePath((0, 0, 0), (1, 0), 1.0), "LinePath.end"),
        (lambda: ap.LinePath((0, 0, 0), (1, 0, 0), 0.0), "LinePath.duration_s"),
        (lambda: ap.LinePath((0, 0, 0), (1, 0, 0), 1.0, "loop"), "LinePath.mode"),
        (lambda: ap.LinePath((0, np.nan, 0), (1, 0, 0), 1.0), "LinePath.start"),
        (lambda: ap.ArcPath((0, 0, 0), 0.1, (1, 0, 0), (0, 2, 0), 0, 1, 1.0), "ArcPath.v"),
        (lambda: ap.ArcPath((0, 0, 0), 0.1, (1, 0, 0), (0.6, 0.8, 0), 0, 1, 1), "ArcPath.v"),
        (lambda: ap.ArcPath((0, 0, 0), -0.1, (1, 0, 0), (0, 1, 0), 0, 1, 1.0), "ArcPath.radius"),
        (lambda: ap.ArcPath((0, 0, 0), 0.1, (1, 0, 0), (0, 1, 0), 0, 1, -1), "ArcPath.duration_s"),
    ],
)
def test_bad_paths_are_setting_errors(make, name):
    with pytest.raises(ap.SettingError, match=name):
        make()


# ----- make_scenario -------------------------------------------------------------------------

LINE = ap.LinePath((0.5, -0.2, 0.5), (0.5, 0.2, 0.5), 8.0)
SCENE = ap.Scene([ap.Sphere((0.3, 0.3, 0.9), 0.05)])


def test_make_scenario_finds_q0_by_ik_and_runs():
    sc = ap.make_scenario("pa10", SCENE, LINE, 2.0)
    assert sc.robot.name == "pa10" and sc.duration_s == 2.0 and sc.name == "custom"
    assert np.linalg.norm(sc.robot.hand_position(sc.q0) - LINE(0.0)[0]) < 1e-6
    assert np.all(sc.q0 >= sc.robot.lower) and np.all(sc.q0 <= sc.robot.upper)
    run = ap.simulate(sc, controller="multi-preview")
    assert run.settings["scenario"] == "custom" and len(run.t) == round(2.0 / 0.03) + 1
    assert np.max(np.linalg.norm(run.r - run.r_d, axis=1)) < 1e-3


def test_make_scenario_keeps_a_given_q0_and_takes_a_robot(pa10):
    q0 = np.array([-0.6, 0.9, 0.0, 1.0, 0.0, 1.4, 0.0])
    start = pa10.hand_position(q0)
    path = ap.LinePath(tuple(start), tuple(start + [0.0, 0.1, 0.0]), 2.0)
    sc = ap.make_scenario(pa10, None, path, 2.0, q0=q0, name="mine")
    assert sc.robot is pa10 and sc.name == "mine" and sc.scene.primitives == ()
    np.testing.assert_array_equal(sc.q0, q0)
    again = ap.make_scenario(pa10, None, path, 2.0, q_seed=q0)
    assert np.linalg.norm(pa10.hand_position(again.q0) - start) < 1e-6


def test_make_scenario_on_the_planar_arm_with_an_arc():
    arc = ap.ArcPath((0.5, 0.0), 0.15, (1.0, 0.0), (0.0, 1.0), -0.8, 0.8, 3.0)
    sc = ap.make_scenario("planar4", None, arc, 3.0, q_seed=[0.9, -0.9, -0.6, 0.4])
    assert np.linalg.norm(sc.robot.hand_position(sc.q0)[:2] - arc(0.0)[0]) < 1e-6
    run = ap.simulate(sc, controller="none", duration_s=1.0)
    assert np.max(np.linalg.norm(run.r - run.r_d, axis=1)) < 1e-3


def test_a_made_scenario_registers_by_name():
    made = ap.make_scenario("pa10", SCENE, LINE, 1.0, name="made")
    ap.register_scenario("made", lambda: made)
    try:
        settings = ap.SimSettings(scenario="made", controller="gradient")
        run = ap.simulate(settings)
        direct = ap.simulate(made, controller="gradient")
        np.testing.assert_array_equal(run.q, direct.q)
        assert run.settings == settings.to_dict()
    finally:
        ap.scenarios.library.SCENARIO_REGISTRY.remove("made")


# ----- the path check: refused only where IK cannot come within 1 cm / 0.05 rad ------------


def _planar_line(end_x: float) -> ap.LinePath:
    """planar4 (reach 1 m, at q = 0) along x from 0.6 m to end_x [m]."""
    return ap.LinePath((0.6, 0.2), (end_x, 0.0), 4.0)


def test_a_path_beyond_reach_is_refused_and_one_just_short_warns():
    from amsip_pin.scenarios.library import UNREACHABLE_M

    assert UNREACHABLE_M == 0.01
    with pytest.raises(
        ap.UnreachablePathError,
        match=r"planar4 at t = 3\.\d\d s \(r_d = \[1\.01\d, 0\.0\d+\] m; "
        r"closest hand error 1\d\.\d\d mm",
    ):
        ap.make_scenario("planar4", None, _planar_line(1.05), 4.0)
    with pytest.warns(ap.PathWarning, match=r"only to 5\.\d+ mm at t = 4\.00 s"):
        sc = ap.make_scenario("planar4", None, _planar_line(1.005), 4.0)
    with pytest.warns(ap.PathWarning):
        ap.Controller(sc, controller="none")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # reached: no warning
        ap.make_scenario("planar4", None, _planar_line(0.99), 4.0)


def test_the_path_check_can_be_skipped_for_reactive_tasks():
    far = _planar_line(1.3)
    sc = ap.make_scenario("planar4", None, far, 4.0, check_path=False)
    with pytest.raises(ap.UnreachablePathError):
        ap.Controller(sc, controller="none")
    ctrl = ap.Controller(sc, controller="none", path_check=False)
    ctrl.reset()
    assert np.all(np.isfinite(ctrl.step(sc.q0, 0.0)))
    assert ap.SimSettings(path_check=False).key() != ap.SimSettings().key()
    assert "path_check" not in ap.SimSettings().canonical_json()  # the keys made before
    with pytest.raises(ap.SettingError, match="path_check"):
        ap.SimSettings(path_check="no")
    with pytest.raises(ap.SettingError, match="check_path"):
        ap.make_scenario("planar4", None, far, 4.0, check_path=1)


def test_the_cli_skips_the_path_check_with_no_path_check():
    import argparse

    from amsip_pin.apps.cli import _add_simulate_flags, _settings_from_args

    p = argparse.ArgumentParser()
    _add_simulate_flags(p)
    for argv, value in (([], True), (["--no-path-check"], False), (["--path-check"], True)):
        assert _settings_from_args(p.parse_args(argv)).path_check is value


def test_ik_that_leaves_its_branch_restarts():
    """panda seed 77 pose: warm-started IK jumped to another branch at t = 4.16 s (1.09 m
    off) and the scene was refused; the monotone IK and its restarts reach it."""
    sc = rs.random_scene(0, "panda", 77, "pose")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ap.PathWarning)  # 5 mm short at the end: a warning
        check_reachable(sc, sc.duration_s + 0.9)


#: Pose scenes whose held rotation leaves the reach at their first draw (panda 63, pa10 26):
#: the generator draws their path again.
REDRAWN = (("panda", 63), ("pa10", 26))


@pytest.mark.parametrize(("robot", "seed"), [*REDRAWN, ("panda", 77)])
def test_random_pose_scenes_pass_the_controllers_check(robot, seed):
    for task in rs.TASKS:
        sc = rs.random_scene(0, robot, seed, task)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ap.PathWarning)
            ap.Controller(sc, controller="none")
    position, pose = (rs.random_scene(0, robot, seed, task) for task in rs.TASKS)
    same = np.array_equal(position.q0, pose.q0)
    assert same == ((robot, seed) not in REDRAWN)


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["pa10", "panda"])
def test_every_random_scene_passes_the_path_check(robot):
    """Scene 0 of 100 seeds, both tasks: the Controller accepts each (~0.05 s a check);
    a short simulate of three."""
    for seed in range(100):
        for task in rs.TASKS:
            sc = rs.random_scene(0, robot, seed, task)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ap.PathWarning)
                ap.Controller(sc, controller="none")
                if seed < 3:
                    ap.simulate(sc, controller="none", duration_s=0.3)


def test_make_scenario_errors(pa10):
    far = ap.LinePath((2.5, -0.2, 0.5), (2.5, 0.2, 0.5), 8.0)
    with pytest.raises(ap.UnreachablePathError, match="not reachable"):
        ap.make_scenario("pa10", None, far, 2.0)
    leaves = ap.LinePath((0.5, -0.2, 0.5), (2.5, 0.2, 0.5), 8.0)
    with pytest.raises(ap.UnreachablePathError, match="not reachable"):
        ap.make_scenario("pa10", None, leaves, 8.0)
    for bad in (0.0, -1.0, float("nan"), "5"):
        with pytest.raises(ap.SettingError, match="duration_s"):
            ap.make_scenario("pa10", None, LINE, bad)
    with pytest.raises(ap.SettingError, match="path"):
        ap.make_scenario("pa10", None, "a line", 2.0)
    with pytest.raises(ap.SettingError, match="path"):
        ap.make_scenario("pa10", None, ap.LinePath((0.5, 0.2), (0.5, 0.3), 1.0), 2.0)
    with pytest.raises(ap.SettingError, match="within the joint limits"):
        ap.make_scenario(pa10, None, LINE, 2.0, q0=pa10.upper + 0.1)
    with pytest.raises(ap.SettingError, match=r"\(7,\)"):
        ap.make_scenario(pa10, None, LINE, 2.0, q0=np.zeros(6))
    with pytest.raises(ap.SettingError, match="scene"):
        ap.make_scenario(pa10, [ap.Sphere((0, 0, 0), 0.1)], LINE, 2.0)
    with pytest.raises(ap.UnknownRobotError, match="pa10"):
        ap.make_scenario("ur5", None, LINE, 2.0)


# ----- random_scenes -------------------------------------------------------------------------


def _fingerprint(sc: ap.Scenario) -> list[np.ndarray]:
    """Every number of a scene: q0, the path at 50 times, the primitives' parameters."""
    out = [sc.q0, np.array([sc.duration_s])]
    out += [np.concatenate(sc.path(t)) for t in np.linspace(0, sc.duration_s + 1, 50)]
    for p in sc.scene.primitives:
        out.append(np.concatenate([np.ravel(np.asarray(v, float)) for v in vars(p).values()
                                   if v is not None]))  # fmt: skip
    return out


def _identical(a: ap.Scenario, b: ap.Scenario) -> bool:
    fa, fb = _fingerprint(a), _fingerprint(b)
    return (
        type(a.path) is type(b.path)
        and [type(p) for p in a.scene.primitives] == [type(p) for p in b.scene.primitives]
        and len(fa) == len(fb)
        and all(
            x.shape == y.shape and x.tobytes() == y.tobytes() for x, y in zip(fa, fb, strict=True)
        )
    )


@pytest.mark.parametrize("robot", ["pa10", "panda"])
def test_random_scenes_are_reproducible_per_seed(robot):
    a, b = ap.random_scenes(6, robot=robot, seed=3), ap.random_scenes(6, robot=robot, seed=3)
    assert all(x is not y and _identical(x, y) for x, y in zip(a, b, strict=True))
    # scene i depends on (robot, seed, i) only
    assert all(_identical(x, y) for x, y in zip(ap.random_scenes(3, robot, 3), a[:3], strict=True))
    other = ap.random_scenes(6, robot=robot, seed=4)
    assert not any(_identical(x, y) for x, y in zip(a, other, strict=True))
    assert not any(_identical(x, y) for x, y in zip(a[:-1], a[1:], strict=True))  # scenes differ


@pytest.mark.parametrize("robot", ["pa10", "panda"])
def test_random_hand_paths_are_reachable_and_obstacles_clear_of_them(robot):
    """The whole-body rules, judged by the independent judge (yourdfpy + meshes + coal) on
    the generator's reference motion: every obstacle 3 cm from the body at t = 0, 5 cm from
    the hand and gripper geometry, within 5 cm of the body somewhere; no self pair closer
    than 2 cm."""
    judge = robot_judge(robot)
    hand_links = {"pa10": {"link7"}, "panda": {"panda_link7", "panda_hand",
                  "panda_leftfinger", "panda_rightfinger"}}[robot]  # fmt: skip
    hand = [i for i, (link, _, _) in enumerate(judge.shapes) if link in hand_links]
    scenes = ap.random_scenes(12, robot=robot, seed=0)
    for n, sc in enumerate(scenes):
        arm = sc.robot
        assert arm.name == robot and sc.name == "random"
        assert np.linalg.norm(arm.hand_position(sc.q0) - sc.path(0.0)[0]) < 1e-6
        assert np.all(sc.q0 > arm.lower) and np.all(sc.q0 < arm.upper)
        check_reachable(sc, sc.duration_s + 0.9, samples=40, tol_m=1e-6)  # + the preview
        if n >= 3:  # the judge is slow: the rules on the first three scenes
            continue
        ref = rs._reference_motion(arm, rs.WORKSPACES[robot], sc.path)
        np.testing.assert_array_equal(ref[0], sc.q0)
        motion = rs.refine(ref)[::2]
        for prim in sc.scene.primitives:
            obstacle = scene_obstacles(ap.Scene([prim]))
            assert judge.obstacle_distance(sc.q0, obstacle) >= rs.START_CLEARANCE_M - 1e-9
            near, hand_gap = np.inf, np.inf
            for q in motion:
                T = judge.transforms(q)
                d = [judge._distance(s, t, *obstacle[0][:1], _tf(obstacle[0][1]))
                     for (_, _, s), t in zip(judge.shapes, T, strict=True)]  # fmt: skip
                near = min(near, min(d))
                hand_gap = min(hand_gap, min(d[i] for i in hand))
            assert near <= rs.NEAR_M + 1e-9 and hand_gap >= rs.HAND_MARGIN_M - 1e-9
        assert min(judge.self_distance(q) for q in motion) >= rs.SELF_CLEARANCE_M - 1e-9


def _tf(M):
    import coal

    return coal.Transform3s(M[:3, :3], M[:3, 3])


def test_random_scenes_draw_every_count_kind_and_path():
    for robot in ("pa10", "panda"):
        scenes = ap.random_scenes(30, robot=robot, seed=1)
        counts = Counter(len(sc.scene.primitives) for sc in scenes)
        kinds = Counter(type(p).__name__ for sc in scenes for p in sc.scene.primitives)
        paths = Counter(type(sc.path).__name__ for sc in scenes)
        assert set(counts) == {1, 2, 3, 4}, counts
        assert set(kinds) == {"Sphere", "Box", "Capsule"}, kinds
        assert set(paths) == {"LinePath", "ArcPath"}, paths
        for sc in scenes:
            assert 1.6 <= sc.duration_s <= 6.4 and sc.path.length_m == pytest.approx(
                rs.SPEED_M_S * sc.duration_s
            )


def test_a_random_scene_is_the_registered_scenario_random():
    sc = ap.random_scenes(3, robot="panda", seed=2)[2]
    assert sc.overrides == {"robot": "panda", "seed": 2, "index": 2}
    assert _identical(scenario("random", **sc.overrides), sc)
    run = ap.simulate(sc, controller="none", duration_s=0.3)
    assert run.settings["scenario"] == "random"
    assert _identical(scenario_of(run), sc)
    named = ap.simulate(ap.SimSettings(scenario="random", scenario_overrides=sc.overrides,
                                       controller="none", duration_s=0.3))  # fmt: skip
    np.testing.assert_array_equal(named.q, run.q)


def test_random_scenes_bad_arguments():
    with pytest.raises(ap.SettingError, match=r"n=0.*>= 1"):
        ap.random_scenes(0)
    with pytest.raises(ap.SettingError, match="pa10 | panda"):
        ap.random_scenes(2, robot="planar4")
    with pytest.raises(ap.SettingError, match="seed"):
        ap.random_scenes(2, seed=-1)
    with pytest.raises(ap.SettingError, match="index"):
        scenario("random", index=-1)
    with pytest.raises(ap.SettingError, match="index, robot, seed"):
        scenario("random", size=3)


# ----- bench-scenes --------------------------------------------------------------------------

ROW_COLUMNS = [
    "robot", "scene", "scene_seed", "path", "n_obstacles", "obstacles", "controller",
    "safety", "task", "status", "error", "success", "contact", "self_contact", "min_clearance_m",
    "min_self_clearance_m", "floor_margin_m", "mean_amsip", "mean_manipulability",
    "mean_avoidance_axis", "rms_hand_error_m", "max_hand_error_m", "rms_orientation_error_rad",
    "max_orientation_error_rad", "period_ms_median", "period_ms_p95", "n_periods", "wall_s",
]  # fmt: skip
SUMMARY_COLUMNS = [
    "controller", "safety", "task", "runs", "errors", "success_pct", "contact_runs",
    "min_clearance_m", "min_self_clearance_m", "floor_margin_m", "mean_amsip",
    "mean_manipulability", "mean_avoidance_axis", "rms_hand_error_m",
    "max_orientation_error_rad",
    "period_ms_median", "period_ms_p95",
]  # fmt: skip


def test_bench_scenes_cli_end_to_end(tmp_path, capsys):
    out = tmp_path / "bench"
    argv = ["bench-scenes", "--n", "2", "--robot", "panda", "--seed", "5", "--controllers",
            "none", "gradient", "--safety", "off", "--out", str(out), "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "| none | off | position | 2 |" in printed and "4 runs" in printed
    assert sorted(p.name for p in out.iterdir()) == [
        "bench_scenes.json",
        "bench_scenes.md",
        "bench_scenes.parquet",
    ]  # nothing half-written left behind
    rows = pd.read_parquet(out / "bench_scenes.parquet")
    assert list(rows.columns) == ROW_COLUMNS and len(rows) == 4
    assert list(rows.controller) == ["none", "gradient"] * 2 and set(rows.safety) == {"off"}
    assert set(rows.task) == {"position"} and (rows.max_orientation_error_rad == 0).all()
    assert list(rows.scene) == [0, 0, 1, 1] and set(rows.robot) == {"panda"}
    assert (rows.status == "ok").all() and (rows.n_periods > 10).all()
    scenes = ap.random_scenes(2, robot="panda", seed=5)
    assert list(rows.n_obstacles) == [len(scenes[i].scene.primitives) for i in (0, 0, 1, 1)]
    # the row's metrics against the run itself
    run = ap.simulate(scenes[1], controller="gradient", seed=5)
    err = np.linalg.norm(run.r - run.r_d, axis=1)
    row = rows.iloc[3]
    assert row.min_clearance_m == run.clearance.min() and row.mean_amsip == run.amsip.mean()
    assert row.min_self_clearance_m == run.self_clearance.min()
    assert row.floor_margin_m == run.clearance.min() - min(0.02, run.clearance[0])
    assert row.max_hand_error_m == err.max()
    yoshikawa = ap.manipulability(scenes[1].robot, run.q).mean()
    assert row.mean_manipulability == pytest.approx(yoshikawa, rel=1e-12)
    want = (rows.status == "ok") & ~rows.contact & ~rows.self_contact
    assert (rows.success == want & (rows.max_hand_error_m < 0.005)).all()
    assert (rows.contact == (rows.min_clearance_m <= 0)).all()
    assert (rows.self_contact == (rows.min_self_clearance_m <= 0)).all()
    data = json.loads((out / "bench_scenes.json").read_text())
    summary = data["summary"]
    assert [list(s) for s in summary] == [SUMMARY_COLUMNS] * 2
    for s in summary:
        group = rows[rows.controller == s["controller"]]
        assert s["runs"] == 2 and s["success_pct"] == 100.0 * group.success.mean()
        assert s["min_clearance_m"] == group.min_clearance_m.min()
        assert s["contact_runs"] == (group.contact | group.self_contact).sum()
        assert s["mean_amsip"] == pytest.approx(group.mean_amsip.mean(), rel=1e-12)
        assert 0 < s["period_ms_median"] <= s["period_ms_p95"]
    assert data["info"]["n"] == 2 and data["info"]["controllers"] == ["none", "gradient"]
    md = (out / "bench_scenes.md").read_text()
    assert "| controller | safety | task | runs | success % | runs in contact |" in md
    assert "| gradient | off | position | 2 |" in md


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--n", "0"], "n=0; allowed: an integer >= 1"),
        (["--robot", "ur5"], "allowed: pa10 | panda"),
        (["--controllers", "none", "neo2"], "allowed: none | multi-preview | predictive"),
        (["--safety", "maybe"], "allowed: off"),
        (["--workers", "0"], "workers"),
        (["--duration", "-1"], "duration_s"),
    ],
)
def test_bench_scenes_bad_arguments(tmp_path, capsys, flags, message):
    assert main(["bench-scenes", *flags, "--out", str(tmp_path / "b"), "--no-progress"]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "b" / "bench_scenes.parquet").exists()


def test_bad_bench_arguments_are_amsip_errors(tmp_path):
    with pytest.raises(ap.SettingError, match="pa10 | panda"):
        bench.bench_scenes(tmp_path, n=1, robot="planar4")
    with pytest.raises(ap.SettingError, match="controller"):
        bench.bench_scenes(tmp_path, n=1, controllers=["none", "nope"])
    with pytest.raises(ap.SettingError, match="n=-3"):
        bench.bench_scenes(tmp_path, n=-3)


def test_controllers_default_to_the_registry():
    from amsip_pin.control import law_names

    assert bench.check_controllers(None) == law_names()
    assert bench.check_controllers(["gradient", "none", "gradient"]) == ("gradient", "none")


def test_safety_modes_are_checked_by_name():
    assert bench.safety_modes(None) == ("off", "on")
    assert bench.safety_modes(["on", "off", "on"]) == ("on", "off")
    with pytest.raises(ap.SettingError, match="later.*allowed: off"):
        bench.safety_modes(["off", "later"])


def test_a_controller_whose_settings_are_refused_is_skipped_unless_named():
    from amsip_pin.control import NoRedundancy
    from amsip_pin.control.base import LAWS, register_law

    @register_law("needs-a-package")
    class NeedsAPackage(NoRedundancy):
        @classmethod
        def check_settings(cls, s, weights):
            raise ap.SettingError("controller", "needs-a-package", "pip install it first")

    try:
        names = ("none", "needs-a-package")
        pairs, refused = bench._accepted_pairs("pa10", 0, names, ("off",), None, skip=True)
        assert pairs == [("none", "off")]
        assert len(refused) == 1 and "'needs-a-package'" in refused[0] and "pip" in refused[0]
        with pytest.raises(ap.SettingError, match="pip install it first"):
            bench._accepted_pairs("pa10", 0, names, ("off",), None, skip=False)
    finally:
        LAWS.remove("needs-a-package")


def test_a_failing_run_is_an_error_row(monkeypatch):
    def boom(*args, **kwargs):
        raise ap.UnreachablePathError("the path left")

    settings = bench.run_settings("pa10", 0, 0, "none", "off", 0.3)
    monkeypatch.setattr(bench, "build_simulation", boom)
    row, periods = bench.bench_row(settings, "off")
    assert row["status"] == "error" and "the path left" in row["error"] and not row["success"]
    assert periods == [] and np.isnan(row["mean_amsip"])
    summary = bench.summarize([row], [periods])[0]
    assert summary["errors"] == 1 and summary["success_pct"] == 0.0


def test_a_run_that_crashes_inside_the_package_is_named_and_fails_the_command(
    tmp_path, capsys, monkeypatch
):
    """A RuntimeError (not an AmsipError: a defect, not the scene's) in one law: its runs are
    `crashed` rows, the command names the error at the end and exits with status 1."""
    from amsip_pin.control import NoRedundancy

    def boom(self, period):
        raise RuntimeError("boom in the law")

    monkeypatch.setattr(NoRedundancy, "redundant_term", boom)
    out = tmp_path / "bench"
    argv = ["bench-scenes", "--n", "2", "--robot", "panda", "--controllers", "none",
            "gradient", "--safety", "off", "--duration", "0.3", "--out", str(out),
            "--no-progress"]  # fmt: skip
    assert main(argv) == 1
    captured = capsys.readouterr()
    assert "| none | off | position | 2 (2 failed) | 0 |" in captured.out
    err = captured.err.strip().splitlines()
    assert err == [
        "amsip-pin bench-scenes: 2 of 4 runs crashed inside amsip_pin (not because of their "
        "scene; their rows are in the table with status 'crashed'):",
        "amsip-pin bench-scenes:   2 x RuntimeError: boom in the law (first: scene 0 none "
        "safety off)",
    ]
    rows = pd.read_parquet(out / "bench_scenes.parquet")
    assert list(rows.status) == ["crashed", "ok", "crashed", "ok"]
    info = json.loads((out / "bench_scenes.json").read_text())["info"]
    assert info["crashed"] == [
        {"error": "RuntimeError: boom in the law", "runs": 2, "first": "scene 0 none safety off"}
    ]
    assert "2 x RuntimeError: boom in the law" in (out / "bench_scenes.md").read_text()
    # a run's own failure (an AmsipError: an error row) does not fail the command

    def unreachable(self, period):
        raise ap.UnreachablePathError("the path left the workspace")

    monkeypatch.setattr(NoRedundancy, "redundant_term", unreachable)
    assert main(argv) == 0
    assert capsys.readouterr().err == ""
    rows = pd.read_parquet(out / "bench_scenes.parquet")
    assert list(rows.status) == ["error", "ok", "error", "ok"]


def test_the_loop_times_every_control_period():
    from amsip_pin.sim import build_simulation, run_simulation

    sc = ap.random_scenes(1)[0]
    sim = build_simulation(ap.SimSettings(scenario="random", duration_s=0.3), sc)
    run = run_simulation(sim)
    assert sim.recorder.period_s.shape == run.t.shape
    assert np.all(np.isfinite(sim.recorder.period_s)) and np.all(sim.recorder.period_s > 0)
    assert "timing" not in run.metadata and "period_s" not in run.arrays()


@pytest.mark.slow
def test_bench_scenes_on_a_local_cluster_matches_the_serial_rows(tmp_path):
    """2 workers with the safety layer and the GA: every run finishes (the workers once
    failed every run that compiled a kernel after the GA had launched numba's threads)."""
    kw = dict(
        n=1, robot="panda", controllers=["none", "multi-preview"], safety=["off", "on"],
        duration_s=1.0, progress=False,
    )  # fmt: skip
    serial = bench.bench_scenes(tmp_path / "a", workers=1, **kw)
    dask = bench.bench_scenes(tmp_path / "b", workers=2, **kw)
    assert [r["status"] for r in dask.rows] == ["ok"] * 4, [r["error"] for r in dask.rows]
    assert [(r["controller"], r["safety"]) for r in dask.rows] == [
        ("none", "off"), ("none", "on"), ("multi-preview", "off"), ("multi-preview", "on")
    ]  # fmt: skip
    timing = {"period_ms_median", "period_ms_p95", "wall_s"}
    strip = [{k: v for k, v in r.items() if k not in timing} for r in serial.rows]
    assert strip == [{k: v for k, v in r.items() if k not in timing} for r in dask.rows]


def test_a_diverged_row_says_why():
    err = np.array([0.0, 0.05, 0.107, 0.02])
    assert bench._divergence(err) == "the hand left its path by 107 mm (> 100 mm) at period 2"
    assert bench._divergence(np.array([0.0, np.nan])) == "non-finite angles"


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["pa10", "panda"])
def test_random_scenes_with_the_safety_layer_keep_d_safe(robot):
    """On random scenes: without the layer the plain pseudo-inverse comes closer than d_safe
    (or touches) in some scene; with it every controller keeps the whole body at
    min(d_safe, its clearance at t = 0) - 2 mm, by the run's record and by an independent
    ap.body_clearance of the recorded angles (the judge's check is
    tests/test_wholebody_safety.py)."""
    from amsip_pin.avoidance.body import body_clearance

    scenes = ap.random_scenes(6, robot=robot, seed=3)
    assert all(
        np.array_equal(a.q0, b.q0) and a.scene == b.scene
        for a, b in zip(scenes, ap.random_scenes(6, robot=robot, seed=3), strict=True)
    )
    plain = [ap.simulate(sc, controller="none").clearance.min() for sc in scenes]
    assert min(plain) < 0.02, plain  # the check can fail: there is something to avoid
    for sc in scenes:
        for controller in ("none", "multi-preview", "gradient", "neo"):
            run = ap.simulate(sc, controller=controller, safety=True)
            d = body_clearance(sc.robot, run.q, sc.scene)
            floor = min(0.02, d[0]) - 0.002
            assert np.all(np.isfinite(run.q))
            assert run.clearance.min() >= floor and d.min() >= floor, (controller, d.min())
            assert run.self_clearance.min() > 0
