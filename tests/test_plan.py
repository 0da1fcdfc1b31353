"""The motion planner (`ap.plan`, OMPL on the whole-body model) and its timing
(`planning.timing.TimedPath`)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.planning import motion
from amsip_pin.planning.timing import TimedPath
from amsip_pin.problems import load_problems

DATA = Path(__file__).resolve().parent / "data" / "mbm"


# ----- the timing: closed forms and finite differences ----------------------------------------
def test_a_segment_takes_the_trapezoids_closed_form_time():
    """One joint over d with v, a: T = d / v + v / a when it reaches v (d >= v^2 / a), else
    2 sqrt(d / a); the slowest joint sets the segment's time."""
    v, a = np.array([1.0, 2.0]), 4.0
    t = TimedPath([[0.0, 0.0], [2.0, 0.5]], v, a)  # joint 0 limits: V = 1/2, A = 2 per s
    assert t.duration_s == pytest.approx(2.0 / 1.0 + 1.0 / 4.0, rel=1e-12)
    short = TimedPath([[0.0, 0.0], [0.1, 0.0]], v, a)  # 0.1 < v^2 / a = 0.25: a triangle
    assert short.duration_s == pytest.approx(2.0 * np.sqrt(0.1 / 4.0), rel=1e-12)
    still = TimedPath([[0.3, 0.3], [0.3, 0.3], [0.4, 0.3]], v, a)
    assert still.times[1] == 0.0
    assert still.duration_s == pytest.approx(short.duration_s, rel=1e-12)


def test_the_timed_path_keeps_its_limits_and_its_polyline():
    """Along the path |q'| <= v_max and |q''| <= a_max (q'' by differences of q': the
    trapezoid's q' is piecewise linear, so a difference quotient is exact up to rounding away
    from its kinks; bounds within 1e-9 relative), q' = dq/dt by central differences of q
    (O(h^2) = 0 for the quadratic pieces, rounding ~ eps / h), and the waypoints are passed
    at rest at their times."""
    rng = np.random.default_rng(4)
    W = rng.uniform(-1, 1, (5, 3))
    v, a = np.array([0.8, 1.1, 0.5]), 2.0
    t = TimedPath(W, v, a)
    for k, tk in enumerate(t.times):
        q, dq = t(tk)
        np.testing.assert_allclose(q, W[k], atol=1e-12)
        np.testing.assert_allclose(dq, 0.0, atol=1e-12)
    ts = np.linspace(0.0, t.duration_s, 4001)
    dq = np.array([t(x)[1] for x in ts])
    assert np.all(np.abs(dq) <= v * (1 + 1e-9))
    ddq = np.diff(dq, axis=0) / np.diff(ts)[:, None]
    assert np.abs(ddq).max() <= a * (1 + 1e-9)
    h = 1e-6
    for x in ts[1:-1:97]:
        fd = (t(x + h)[0] - t(x - h)[0]) / (2 * h)
        np.testing.assert_allclose(t(x)[1], fd, atol=1e-7)
    # on the polyline: each state is a convex combination of its segment's ends
    for x in ts[::50]:
        k = min(np.searchsorted(t.times, x, side="right") - 1, len(W) - 2)
        q = t(x)[0]
        d = W[k + 1] - W[k]
        s = float(np.dot(q - W[k], d) / np.dot(d, d))
        assert -1e-12 <= s <= 1 + 1e-12
        np.testing.assert_allclose(q, W[k] + s * d, atol=1e-12)


def test_bad_timings_are_named():
    with pytest.raises(ap.SettingError, match="waypoints"):
        TimedPath([[0.0, 0.0]], [1.0, 1.0], 1.0)
    with pytest.raises(ap.SettingError, match="v_max"):
        TimedPath([[0.0], [1.0]], [0.0], 1.0)
    with pytest.raises(ap.SettingError, match="a_max"):
        TimedPath([[0.0], [1.0]], [1.0], 0.0)


# ----- the planner ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def shelf():
    (p,) = load_problems(scenes="bookshelf_small", problems=1, problems_dir=DATA)
    return p


@pytest.fixture(scope="module")
def planned(shelf):
    pytest.importorskip("ompl")
    return ap.plan(shelf.robot, shelf.scene, shelf.q_start, shelf.q_goal, time_s=10.0, seed=3)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_plan_is_collision_free_by_an_independent_judge(shelf, planned):
    """Every state of the timed path, at the planner's step, clears the scene and the arm
    itself by an independent coal model of the URDF (meshes as meshes: a hull contains its
    mesh, so the judge's distance is at least the planner's; >= 0 everywhere), and the
    planner's own recorded minimum is within 0.1 mm of the judge's at the same states or
    below it (hull vs mesh)."""
    from wholebody_judge import Judge, scene_obstacles

    judge = Judge(DATA / "panda.urdf", [f"panda_joint{i}" for i in range(1, 8)],
                  package_root=DATA, srdf=DATA / "panda.srdf")  # fmt: skip
    obstacles = scene_obstacles(shelf.scene)
    W = planned.waypoints
    np.testing.assert_array_equal(W[0], shelf.q_start)
    np.testing.assert_array_equal(W[-1], shelf.q_goal)
    best = np.inf
    for a, b in zip(W[:-1], W[1:], strict=True):
        k = max(1, int(np.ceil(np.abs(b - a).max() / motion.STEP_RAD)))
        for s in np.linspace(0.0, 1.0, k + 1):
            q = a + s * (b - a)
            best = min(best, judge.obstacle_distance(q, obstacles), judge.self_distance(q))
    assert best > 0.0
    assert planned.min_clearance_m <= best + 1e-4
    assert planned.min_clearance_m > 0.0
    lo, hi = shelf.robot.lower, shelf.robot.upper
    assert np.all(W >= lo) and np.all(W <= hi)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_the_same_seed_plans_the_same_path_and_the_log_goes_to_logging(
    shelf, planned, caplog, capfd
):
    capfd.readouterr()
    with caplog.at_level(logging.DEBUG, logger="amsip_pin.plan"):
        again = ap.plan(shelf.robot, shelf.scene, shelf.q_start, shelf.q_goal, time_s=10.0, seed=3)
    np.testing.assert_array_equal(again.waypoints, planned.waypoints)
    out, err = capfd.readouterr()
    assert "Info" not in out + err and "leaked" not in out + err  # nothing on the terminal
    assert any("RRTConnect" in r.getMessage() for r in caplog.records)
    assert planned.checks > 0 and planned.check_us > 0 and planned.planning_s > 0
    assert planned.wall_s >= planned.planning_s


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_the_hand_path_is_the_plans_hand_motion(shelf, planned):
    """path(t) = the hand's task vector at q(t), its twist J q' (central differences of the
    position rows: O(h^2) with h = 1e-5 s, |q'''| ~ 0 inside a trapezoid's pieces); the
    scenario made from it starts at q_start's hand and ends at q_goal's."""
    robot = shelf.scenario().robot  # the pose task's model
    path = motion.HandPath(robot, planned.timed)
    T = path.duration_s
    np.testing.assert_allclose(path(0.0)[0], robot.hand_task(shelf.q_start), atol=1e-12)
    np.testing.assert_allclose(path(T)[0], robot.hand_task(shelf.q_goal), atol=1e-12)
    h = 1e-5
    for t in np.linspace(0.05, T - 0.05, 7):
        fd = (path(t + h)[0][:3] - path(t - h)[0][:3]) / (2 * h)
        np.testing.assert_allclose(path(t)[1][:3], fd, atol=1e-6)
    sc = ap.make_scenario(robot, shelf.scene, path, T + 1.0, q0=shelf.q_start,
                          q_posture=shelf.q_goal, posture=planned.reference)  # fmt: skip
    np.testing.assert_array_equal(sc.posture(T + 0.5)[0], shelf.q_goal)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_no_plan_in_time_is_a_clear_error():
    pytest.importorskip("ompl")
    (p,) = load_problems(scenes="cage", problems=2, problems_dir=DATA)
    with pytest.raises(ap.PlanningError, match=r"no path within time_s = 0.01 s.*checks"):
        ap.plan(p.robot, p.scene, p.q_start, p.q_goal, time_s=0.01)


def test_bad_plans_are_named(shelf, monkeypatch):
    pytest.importorskip("ompl")
    args = (shelf.robot, shelf.scene, shelf.q_start, shelf.q_goal)
    with pytest.raises(ap.SettingError, match="planner.*rrtconnect | aorrtc"):
        ap.plan(*args, planner="prm")
    with pytest.raises(ap.SettingError, match="time_s"):
        ap.plan(*args, time_s=0.0)
    with pytest.raises(ap.SettingError, match="q_goal"):
        ap.plan(*args[:3], shelf.robot.upper + 0.1)
    with pytest.raises(ap.PlanningError, match="start configuration clears .* below margin_m"):
        ap.plan(*args, margin_m=0.5)
    monkeypatch.setattr(motion, "find_spec", lambda name: None)
    with pytest.raises(ap.MissingExtraError, match=r"amsip_pin\[plan\]"):
        ap.plan(*args)


def test_the_validity_check_agrees_with_the_exact_clearance(shelf):
    """A configuration is valid iff it is within the limits and its exact smallest distance
    (every pair, coal's distance) is >= the margin; checked on 400 random configurations,
    those within coal's GJK tolerance (1e-9 m) of the margin left out."""
    from amsip_pin.avoidance.body import GJK_TOLERANCE
    from amsip_pin.planning.validity import StateValidity

    margin = 0.005
    v = StateValidity(shelf.robot, shelf.scene, margin)
    Q = shelf.robot.random_q(np.random.default_rng(8), 400)
    valid = np.array([v(q) for q in Q])
    exact = np.array([v.clearance(q) for q in Q])
    clear = np.abs(exact - margin) > 2 * GJK_TOLERANCE
    np.testing.assert_array_equal(valid[clear], exact[clear] >= margin)
    assert 0 < valid.sum() < len(Q) and v.checks == 400 and v.check_us > 0
    outside = shelf.q_start.copy()
    outside[0] = shelf.robot.upper[0] + 1e-3
    assert not v(outside)
