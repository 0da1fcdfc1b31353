"""The reactive reaching task of a problem (`amsip_pin.problems.reaching`) and the scenario's
posture target (`Scenario.q_posture`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.kinematics.pose import log3
from amsip_pin.problems import load_problems, reaching_scenario
from amsip_pin.problems.reaching import ANGULAR_SPEED_RAD_S, HAND_SPEED_M_S, MIN_MOVE_S

DATA = Path(__file__).resolve().parent / "data" / "mbm"


@pytest.fixture(scope="module")
def cage1():
    (p,) = load_problems(scenes="cage", problems=1, problems_dir=DATA)
    return p


def test_the_path_runs_from_the_start_pose_to_the_goal_pose(cage1):
    sc = cage1.scenario()
    robot = sc.robot
    assert robot.task_axes == (0, 1, 2, 3, 4, 5) and cage1.robot.task_axes == (0, 1, 2)
    start, goal = cage1.robot.hand_pose(cage1.q_start), cage1.robot.hand_pose(cage1.q_goal)
    path = sc.path
    T = path.duration_s
    assert np.allclose(path.pose(0.0).homogeneous, start.homogeneous, atol=1e-12)
    assert np.allclose(path.pose(T).homogeneous, goal.homogeneous, atol=1e-12)
    assert np.allclose(path.pose(sc.duration_s).homogeneous, goal.homogeneous, atol=1e-12)
    # the task vector at the ends is the hand's own (the controller's r)
    assert np.allclose(path(0.0)[0], robot.hand_task(cage1.q_start), atol=1e-12)
    assert np.allclose(path(T)[0], robot.hand_task(cage1.q_goal), atol=1e-12)
    assert np.allclose(path(T + 0.5)[1], 0.0)  # held
    # timed from the speeds
    dp = np.linalg.norm(goal.translation - start.translation)
    angle = np.linalg.norm(log3(goal.rotation @ start.rotation.T))
    assert T == pytest.approx(max(MIN_MOVE_S, dp / HAND_SPEED_M_S, angle / ANGULAR_SPEED_RAD_S))
    assert sc.duration_s == pytest.approx(T + 2.0)
    assert np.array_equal(sc.q0, cage1.q_start) and np.array_equal(sc.q_posture, cage1.q_goal)
    assert sc.name == "panda-cage-0001" and sc.scene is cage1.scene


def test_speeds_hold_and_the_position_task(cage1):
    slow = cage1.scenario(hand_speed_m_s=0.01, hold_s=0.0, angular_speed_rad_s=10.0)
    start = cage1.robot.hand_pose(cage1.q_start).translation
    goal = cage1.robot.hand_pose(cage1.q_goal).translation
    assert slow.duration_s == pytest.approx(np.linalg.norm(goal - start) / 0.01)
    turn = cage1.scenario(hand_speed_m_s=10.0, angular_speed_rad_s=0.1)
    assert turn.path.duration_s == pytest.approx(turn.path.angle_rad / 0.1)
    fast = cage1.scenario(hand_speed_m_s=100.0, angular_speed_rad_s=100.0, min_move_s=1.5)
    assert fast.path.duration_s == 1.5
    pos = cage1.scenario(task="position")
    assert pos.robot.task_axes == (0, 1, 2) and isinstance(pos.path, ap.LinePath)
    assert np.allclose(pos.path(0.0)[0], start) and np.allclose(pos.path(1e3)[0], goal)
    for bad in ({"hand_speed_m_s": 0.0}, {"hold_s": -1.0}, {"task": "joint"}):
        with pytest.raises(ap.SettingError):
            cage1.scenario(**bad)


def test_a_reaching_scenario_of_your_own(panda):
    rng = np.random.default_rng(2)
    q0, q1 = panda.random_q(rng, 2, margin=0.3)
    sc = reaching_scenario(panda, None, q0, q1, check_path=False)
    assert sc.scene == ap.Scene() and np.array_equal(sc.q_posture, q1)
    out = q1.copy()
    out[0] = panda.upper[0] + 0.5
    with pytest.raises(ap.SettingError, match="q_posture"):
        reaching_scenario(panda, None, q0, out, check_path=False)


def test_the_posture_target_is_optional():
    assert ap.scenario("planar").q_posture is None
    sc = ap.make_scenario("planar4", None, ap.LinePath((0.6, 0.0), (0.6, 0.1), 1.0), 1.0,
                          q_posture=[0.1, 0.2, 0.3, 0.4])  # fmt: skip
    assert np.array_equal(sc.q_posture, [0.1, 0.2, 0.3, 0.4])
    with pytest.raises(ap.SettingError, match="q_posture"):
        ap.make_scenario("planar4", None, ap.LinePath((0.6, 0.0), (0.6, 0.1), 1.0), 1.0,
                         q_posture=[0.1, 0.2])  # fmt: skip


def test_a_joint_path_is_the_line_between_its_ends():
    """q_r(t) = a + (t / T)(b - a) on [0, T), held outside; q_r' its derivative (central
    differences: exact for a line up to rounding, 1e-6 s steps, error ~ eps |q| / 1e-6)."""
    a, b = np.array([0.1, -0.4, 0.9]), np.array([0.5, 0.2, -0.3])
    path = ap.JointPath(tuple(a), tuple(b), 2.0)
    for t in (0.0, 0.5, 1.3):
        q, dq = path(t)
        np.testing.assert_allclose(q, a + t / 2.0 * (b - a), rtol=0, atol=1e-15)
        fd = (path(t + 1e-6)[0] - path(t - 1e-6)[0]) / 2e-6 if t > 0 else dq
        np.testing.assert_allclose(dq, fd, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(path(-1.0)[0], a)
    np.testing.assert_array_equal(path(2.0)[0], b)
    assert not path(5.0)[1].any() and not path(-1.0)[1].any()
    with pytest.raises(ap.SettingError, match="JointPath.end"):
        ap.JointPath((0.0, 1.0), (0.0,), 1.0)
    with pytest.raises(ap.SettingError, match="JointPath.duration_s"):
        ap.JointPath((0.0,), (1.0,), 0.0)


def test_a_reaching_task_moves_its_posture_reference_with_the_hand(cage1):
    """The reference runs from the start configuration to the goal's over the hand's motion,
    and the controller's period reads it at t (`Period.q_posture`)."""
    sc = cage1.scenario()
    T = sc.path.duration_s
    np.testing.assert_array_equal(sc.posture(0.0)[0], cage1.q_start)
    np.testing.assert_array_equal(sc.posture(T)[0], cage1.q_goal)
    np.testing.assert_array_equal(sc.posture(sc.duration_s)[0], sc.q_posture)
    c = ap.Controller(sc, controller="none", path_check=False)
    for t in (0.0, 0.4 * T, T, T + 1.0):
        np.testing.assert_array_equal(c._posture_at(t), sc.posture(t)[0])
    line = ap.LinePath((0.6, 0.0), (0.6, 0.1), 1.0)
    with pytest.raises(ap.SettingError, match="posture"):
        ap.make_scenario(
            "planar4", None, line, 1.0, posture=ap.JointPath((0.0,) * 4, (0.1,) * 4, 1.0)
        )
    with pytest.raises(ap.SettingError, match="posture"):
        ap.make_scenario("planar4", None, line, 1.0, q_posture=[0.1] * 4,
                         posture=ap.JointPath((0.0,) * 3, (0.1,) * 3, 1.0))  # fmt: skip
