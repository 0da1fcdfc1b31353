"""Predictors (eqs 14-15): exact for polynomial motion of their order; analytic noise gain."""

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.estimation import Predictor, noise_gain, prediction_coefficients


def _poly(rng, degree):
    c = rng.normal(size=(degree + 1, 7))
    return lambda s: sum(c[j] * s**j for j in range(degree + 1))


@pytest.mark.parametrize("order, form", [(1, "paper"), (1, "exact"), (2, "exact")])
def test_predictor_exact_for_polynomials_of_its_order(order, form):
    rng = np.random.default_rng(order)
    h, preview, p, t = 0.03, 0.3, 3, 1.7
    pred = Predictor(order, h, preview, p, form=form)
    q = _poly(rng, order)
    got = pred.predict(q(t), q(t - h), q(t - 2 * h))
    want = np.stack([q(t + i * preview) for i in range(1, p + 1)])
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10)


def test_paper_second_order_is_exact_for_linear_motion_and_lags_for_quadratic():
    """Eq (15) estimates q' by a backward difference (eq 12): for q'' = c the prediction
    is off by exactly -(i t~ h / 2) c."""
    rng = np.random.default_rng(5)
    h, preview, p, t = 0.03, 0.3, 3, 0.4
    pred = Predictor(2, h, preview, p)
    q = _poly(rng, 1)
    want = np.stack([q(t + i * preview) for i in range(1, p + 1)])
    np.testing.assert_allclose(pred.predict(q(t), q(t - h), q(t - 2 * h)), want, atol=1e-12)
    c = rng.normal(size=7)
    q2 = lambda s: 0.5 * c * s * s  # noqa: E731
    got = pred.predict(q2(t), q2(t - h), q2(t - 2 * h))
    want = np.stack([q2(t + i * preview) - 0.5 * i * preview * h * c for i in range(1, p + 1)])
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_first_order_is_not_exact_for_quadratic_motion():
    pred = Predictor(1, 0.03, 0.3, 1)
    q = lambda s: np.array([s * s])  # noqa: E731
    got = pred.predict(q(1.0), q(0.97), q(0.94))
    assert abs(got[0, 0] - q(1.3)[0]) > 1e-3


@pytest.mark.parametrize("order, form", [(1, "paper"), (2, "paper"), (2, "exact")])
@pytest.mark.parametrize("h", [0.06, 0.03, 0.015])
def test_noise_spread_matches_analytic_gain(order, form, h):
    rng = np.random.default_rng(42)
    sigma, preview = 0.03, 0.3
    pred = Predictor(order, h, preview, 1, form=form)
    samples = 40_000
    noise = rng.normal(0.0, sigma, size=(3, samples))
    spread = (pred.coefficients @ noise).std()
    analytic = sigma * noise_gain(order, preview / h, form)
    assert abs(spread / analytic - 1.0) < 0.05
    if form == "exact":
        return
    a = preview / h
    closed = (
        np.sqrt((1 + a) ** 2 + a**2)
        if order == 1
        else np.sqrt((1 + a + a * a / 2) ** 2 + (a + a * a) ** 2 + (a * a / 2) ** 2)
    )
    assert pred.noise_gain()[0] == pytest.approx(closed, rel=1e-12)


def test_coefficients_sum_to_one():
    """Constant motion is predicted exactly by both orders."""
    for order in (1, 2):
        assert np.allclose(prediction_coefficients(order, [0.5, 10, 60]).sum(axis=-1), 1.0)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(order=3, h_s=0.03, preview_s=0.3), "order"),
        (dict(order=1, h_s=0.0, preview_s=0.3), "h_s"),
        (dict(order=1, h_s=0.03, preview_s=-1.0), "preview_s"),
        (dict(order=1, h_s=0.03, preview_s=0.3, n_preview=0), "n_preview"),
        (dict(order=2, h_s=0.03, preview_s=0.3, form="spline"), "form"),
    ],
)
def test_predictor_validates(kwargs, name):
    with pytest.raises(ap.SettingError, match=name):
        Predictor(**kwargs)
