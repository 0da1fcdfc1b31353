"""Control laws: stability analysis of the predictive loop, the default mask, the laws' l(t)."""

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin import Predictor, scenario, simulate
from amsip_pin.control import (
    RINGING_MAX,
    default_mask,
    law_class,
    predictive_loop_poles,
    predictive_loop_radius,
    stable_gain,
    stable_gain_limit,
)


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


def test_redundant_terms_of_the_laws():
    q = np.arange(7) * 0.1
    q_tilde = np.tile(q + 0.2, (3, 1))
    q_pred = np.tile(q + 0.05, (3, 1))
    mp = law_class("multi-preview")(K_p=1.0, K_v=2.0, weights=[1, 1, 1], mask=[1] * 7)
    np.testing.assert_allclose(mp.redundant_term(q, q_tilde), 2.0 * 0.2)  # eq (7)
    pr = law_class("predictive")(K_p=1.0, K_v=2.0, weights=[1, 1, 1], mask=[1] * 7)
    np.testing.assert_allclose(pr.redundant_term(q, q_tilde, q_pred), 2.0 * 0.15)  # eq (9)
    none = law_class("none")(K_p=1.0, weights=[1], mask=[1] * 7)
    assert not none.redundant_term(q).any()
