"""Control laws: stability analysis of the predictive loop, the default mask, the laws' l(t)."""

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin import Predictor, scenario, simulate
from amsip_pin.control import (
    RINGING_MAX,
    HeldCommand,
    Period,
    default_mask,
    law_class,
    predictive_loop_poles,
    predictive_loop_radius,
    stable_gain,
    stable_gain_limit,
)
from amsip_pin.kinematics.ik import HandKinematics


def _scalar_loop(order, h, preview, K_v, steps=400, form="paper"):
    """x_{k+1} = x_k + h K_v mean_i (target - q^_i): the null-space recursion of one mode."""
    pred = Predictor(order, h, preview, 3, form=form)
    x = [0.0, 0.0, 0.0]
    for _ in range(steps):
        q_hat = pred.predict(np.array([x[-1]]), np.array([x[-2]]), np.array([x[-3]]))[:, 0]
        x.append(x[-1] + h * K_v * np.mean(1.0 - q_hat))
    return np.array(x)


@pytest.mark.parametrize(
    "order, preview, K_v",
    [(1, 0.3, 1.0), (1, 0.3, 2.0), (2, 0.3, 0.05), (2, 0.3, 0.2), (1, 0.9, 0.6)],
)
def test_spectral_radius_predicts_the_recursion(order, preview, K_v):
    rho = predictive_loop_radius(order, 0.03, preview, [1, 1, 1], K_v)
    x = _scalar_loop(order, 0.03, preview, K_v)
    err = np.abs(1.0 - x)
    if rho < 1:
        assert err[-1] < 1e-2 * max(1.0, err[3]) or err[-1] < rho**300 * 10
    else:
        assert err[-1] > 1e3


def test_stable_gain_is_stable_and_the_limit_is_sharp():
    for order, preview in [(1, 0.3), (1, 0.9), (2, 0.3), (2, 0.6)]:
        K = stable_gain(order, 0.03, preview, [1, 1, 1])
        assert predictive_loop_radius(order, 0.03, preview, [1, 1, 1], K) < 1
        poles = predictive_loop_poles(order, 0.03, preview, [1, 1, 1], K)
        ringing = np.abs(poles[(poles.real <= 0) | (np.abs(poles.imag) > 1e-12)])
        assert ringing.max() <= RINGING_MAX + 1e-9
        assert ringing.max() > 0.49  # the largest such gain: at the ringing bound
        lim = stable_gain_limit(order, 0.03, preview, [1, 1, 1])
        assert lim >= K
        assert predictive_loop_radius(order, 0.03, preview, [1, 1, 1], lim * 0.999) < 1
        assert predictive_loop_radius(order, 0.03, preview, [1, 1, 1], lim * 1.001) >= 1
    # order 1 (Jury's condition at z = -1): stable iff K_v < 2 / (h + 2 mean(i t~))
    assert stable_gain_limit(1, 0.03, 0.3, [1, 1, 1]) == pytest.approx(2 / (0.03 + 1.2), rel=1e-6)


def test_unstable_predictive_gain_is_rejected_naming_the_limit():
    sc = scenario("straight")
    with pytest.raises(ap.SettingError, match=r"K_v.*0 <= K_v < 0\.06"):
        simulate(sc, controller="predictive", order=2, K_v=2.0, duration_s=0.3)
    run = simulate(sc, controller="predictive", order=1, duration_s=0.3)
    assert run.resolved["K_v"] == pytest.approx(stable_gain(1, 0.03, 0.3, [1 / 3] * 3))


def test_default_mask_drops_joints_that_move_nothing():
    assert default_mask(ap.load_robot("pa10")).tolist() == [1, 1, 1, 1, 1, 1, 0]
    assert default_mask(ap.load_robot("planar4")).tolist() == [1, 1, 1, 1]


def _period(q, q_pred=None, q_tilde=None):
    robot = ap.load_robot("pa10")
    path = ap.LinePath(robot.hand_position(q), robot.hand_position(q) + 0.1, 1.0)
    return Period(0.0, q, path, HandKinematics(robot), q_pred, q_tilde)


def test_redundant_terms_of_the_laws():
    q = np.arange(7) * 0.1
    q_tilde = np.tile(q + 0.2, (3, 1))
    q_pred = np.tile(q + 0.05, (3, 1))
    mp = law_class("multi-preview")(K_p=1.0, K_v=2.0, weights=[1, 1, 1], mask=[1] * 7)
    np.testing.assert_allclose(mp.redundant_term(_period(q, None, q_tilde)), 2.0 * 0.2)  # eq (7)
    pr = law_class("predictive")(K_p=1.0, K_v=2.0, weights=[1, 1, 1], mask=[1] * 7)
    l_pr = pr.redundant_term(_period(q, q_pred, q_tilde))
    np.testing.assert_allclose(l_pr, 2.0 * 0.15)  # eq (9)
    none = law_class("none")(K_p=1.0, mask=[1] * 7)
    assert not none.redundant_term(_period(q)).any()


def test_a_null_space_command_is_eq_1_and_keeps_its_task_part():
    """The held command at (t, q) is J^+ (r'_d + K_p (r_d - r)) + (I - J^+ J) S l (eq 1,
    numpy's pinv of Pinocchio's Jacobian as the reference) and its task part the same law
    with l = 0, bit for bit."""
    robot = ap.load_robot("pa10")
    q = robot.random_q(np.random.default_rng(3), margin=0.5)
    law = law_class("multi-preview")(K_p=3.0, K_v=2.0, weights=[1], mask=[1] * 7)
    period = _period(q, None, q[None, :] + 0.1)
    held = law.command(period)
    v, task = held.parts(0.0, q)
    J, r = robot.jacobian(q), robot.hand_position(q)
    r_d, rdot_d = period.target
    J_pinv = np.linalg.pinv(J)
    l = 2.0 * np.full(7, 0.1)
    expected_task = J_pinv @ (rdot_d + 3.0 * (r_d - r))
    np.testing.assert_allclose(task, expected_task, atol=1e-9)
    np.testing.assert_allclose(v, expected_task + (np.eye(7) - J_pinv @ J) @ l, atol=1e-9)
    zero = HeldCommand.null_space(np.zeros(7), 3.0, np.ones(7), period.hand, period.path)
    np.testing.assert_array_equal(zero(0.0, q), task)


def test_the_posture_term_draws_the_null_space_toward_the_target():
    """With a posture target q_p and gain k_q, l gains k_q (q_p - q) (eq 1 with numpy's pinv
    as the reference); without a target, or with k_q = 0, the command is the law's own, bit
    for bit."""
    robot = ap.load_robot("pa10")
    q = robot.random_q(np.random.default_rng(5), margin=0.5)
    q_p = robot.random_q(np.random.default_rng(6), margin=0.5)
    law = law_class("none")(K_p=3.0, mask=[1] * 7)
    plain = _period(q)
    with_target = Period(0.0, q, plain.path, plain.hand, q_posture=q_p)
    v_plain, _ = law.command(plain).parts(0.0, q)
    np.testing.assert_array_equal(law.command(with_target).parts(0.0, q)[0], v_plain)
    v, _ = law.with_posture(1.5).command(with_target).parts(0.0, q)
    np.testing.assert_array_equal(law.command(plain).parts(0.0, q)[0], v_plain)
    J = robot.jacobian(q)
    J_pinv = np.linalg.pinv(J)
    np.testing.assert_allclose(v - v_plain, (np.eye(7) - J_pinv @ J) @ (1.5 * (q_p - q)), atol=1e-9)
    np.testing.assert_allclose(J @ (v - v_plain), 0.0, atol=1e-9)  # the hand does not see it
    with pytest.raises(ap.SettingError, match="posture_gain"):
        law.with_posture(-1.0)
