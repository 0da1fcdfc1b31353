"""The predictors: noise gains, exactness, loop poles, determinism, settings (issue 9)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.apps.paper.claims import noise_spread
from amsip_pin.control.stability import default_gain, gain_limit, loop_poles, loop_radius
from amsip_pin.estimation import predictor_class, predictor_names

H = 0.03
OFFSETS = np.arange(1, 4) * 0.3
W = np.full(3, 1 / 3)
ALL = [(p, o) for p in ("paper", "lagrange", "lsq", "kalman", "model") for o in (1, 2)]


def test_registry_names_every_predictor():
    assert predictor_names() == ("paper", "lagrange", "kalman", "lsq", "model")


@pytest.mark.parametrize("name, order", ALL)
def test_analytic_noise_gain_equals_the_open_loop_spread(name, order):
    """White noise on the measurements of a motionless joint, the command known (zero)."""
    est = predictor_class(name)(order, H, 0.03)
    rng = np.random.default_rng(3)
    n, steps, skip = 50, 3000, 200
    preds = []
    for k in range(steps):
        est.update(rng.normal(0.0, 0.03, n), None if k == 0 else np.zeros(n))
        if k >= skip:
            preds.append(est.predict(OFFSETS))
    spread = np.std(np.array(preds), axis=(0, 2)) / 0.03  # (p,)
    np.testing.assert_allclose(spread, est.noise_gain(OFFSETS), rtol=0.03)


@pytest.mark.slow
@pytest.mark.parametrize("name, order", ALL)
def test_analytic_noise_gain_equals_the_simulated_spread(name, order):
    """120 s runs: the long windows and filters correlate the prediction noise over up to
    60 steps, so shorter runs estimate its spread only to ~10 %."""
    sc = ap.scenario("straight", back_and_forth=True, duration_s=12.0)
    run = ap.simulate(sc, controller="none", predictor=name, order=order, noise_std=0.03,
                      seed=2, duration_s=120.0)  # fmt: skip
    gain = predictor_class(name)(order, H, 0.03).noise_gain(OFFSETS)[0]
    assert noise_spread(run) / 0.03 == pytest.approx(gain, rel=0.05)


def _polynomial(order: int, t: np.ndarray) -> np.ndarray:
    c = np.array([0.3, -0.7, 0.45])[: order + 1]
    return sum(ci * t**i for i, ci in enumerate(c))


@pytest.mark.parametrize("name", ["lagrange", "lsq"])
@pytest.mark.parametrize("order", [1, 2])
def test_fir_predictors_are_exact_for_motion_of_their_order(name, order):
    est = predictor_class(name)(order, H)
    t = np.arange(200) * H
    for k, tk in enumerate(t):
        est.update(np.array([_polynomial(order, tk)]))
        if k >= est.window:
            pred = est.predict(OFFSETS)[:, 0]
            np.testing.assert_allclose(pred, _polynomial(order, tk + OFFSETS), atol=1e-9)


def test_lsq_coefficients_equal_a_numpy_polyfit_extrapolation():
    rng = np.random.default_rng(0)
    for order, window in ((1, 7), (2, 12), (2, 60)):
        est = predictor_class("lsq")(order, H, window=window)
        y = rng.normal(size=window)  # newest first
        t = -np.arange(window) * H
        ref = np.polyval(np.polyfit(t, y, order), OFFSETS)
        np.testing.assert_allclose(est.fir(OFFSETS) @ y, ref, atol=1e-10)


@pytest.mark.parametrize("order", [1, 2])
def test_kalman_is_exact_for_motion_of_its_order_once_settled(order):
    """A steady-state Kalman filter of the integrator chain has no steady-state error for
    polynomial inputs of its model's order (a type-(order+1) loop); settled after ~10 time
    constants of its slowest pole (0.97 per step here: 3000 steps), within 1e-7 rad."""
    est = predictor_class("kalman")(order, H, 0.03)
    t = np.arange(3000) * H
    for tk in t:
        est.update(np.array([_polynomial(order, tk)]))
    np.testing.assert_allclose(est.predict(OFFSETS)[:, 0], _polynomial(order, t[-1] + OFFSETS),
                               atol=1e-7)  # fmt: skip


def test_kalman_gain_is_the_riccati_steady_state_and_stays_there():
    for order in (1, 2):
        est = predictor_class("kalman")(order, H, 0.03)
        est.update(np.zeros(1))
        for _ in range(5):
            est.update(np.zeros(1))
        np.testing.assert_allclose(est.gain(), est.steady_gain(), rtol=1e-9)
        # the same gain from a plain time-varying filter started broad, after it settles
        F, Q, R = est.F, est.Q, est.R
        P = np.eye(order + 1)
        for _ in range(3000):
            P = F @ P @ F.T + Q
            K = P[:, 0] / (P[0, 0] + R)
            P = P - np.outer(K, P[0])
        np.testing.assert_allclose(K, est.steady_gain(), rtol=1e-6)


@pytest.mark.parametrize("order", [1, 2])
def test_model_predictor_is_exact_up_to_the_half_step_lag_of_the_command(order):
    """Fed the last period's mean velocity as the command, the model predictor settles on
    the true angle; for order 2 the command of the last period lags the present velocity
    by h/2 of acceleration, so the prediction is off by at most dt h |a| / 2."""
    est = predictor_class("model")(order, H)
    t = np.arange(400) * H
    y = _polynomial(order, t)
    for k in range(len(t)):
        est.update(np.array([y[k]]), None if k == 0 else np.array([(y[k] - y[k - 1]) / H]))
    err = est.predict(OFFSETS)[:, 0] - _polynomial(order, t[-1] + OFFSETS)
    a = 2 * 0.45 if order == 2 else 0.0
    assert np.all(np.abs(err) <= OFFSETS * H * a / 2 * 1.001 + 1e-9)


def _scalar_loop(est, K_v: float, steps: int = 1500) -> np.ndarray:
    """The null-space recursion of one mode with the real estimator object:
    x_{k+1} = x_k + h u_k, u_k = K_v (1 - sum_i k_i q^_i), the command fed back."""
    x, u, errors = 0.0, None, []
    for _ in range(steps):
        est.update(np.array([x]), None if u is None else np.array([u]))
        u = K_v * (1.0 - W @ est.predict(OFFSETS)[:, 0])
        x = x + H * u
        errors.append(abs(1.0 - x))
    return np.array(errors)


@pytest.mark.parametrize("name, order, K_v", [
    ("paper", 1, 1.0), ("paper", 1, 1.8), ("lsq", 1, 2.0), ("lsq", 2, 1.7), ("kalman", 1, 2.0),
    ("kalman", 2, 2.0), ("kalman", 2, 10.0), ("model", 1, 1.0), ("model", 1, 1.8),
    ("model", 2, 0.5), ("model", 2, 1.0),
])  # fmt: skip
def test_loop_poles_predict_the_growth_or_decay_of_a_null_space_mode(name, order, K_v):
    est = predictor_class(name)(order, H, 0.03)
    rho = loop_radius(est, OFFSETS, W, K_v)
    err = _scalar_loop(predictor_class(name)(order, H, 0.03), K_v)
    # the rate per step once the slowest mode dominates: the second half of the steps where
    # the error is between 1e-3 of its start and rounding (decay) or growing past 1e-3 (growth)
    k = np.arange(err.size)
    late = (err > 1e-3) if rho > 1 else (err < 1e-3 * err[:50].max())
    live = (err > 1e-10) & (err < 1e12) & late
    idx = k[live][k[live].size // 2 :]
    assert idx.size >= 20
    rate = np.exp(np.polyfit(idx, np.log(err[idx]), 1)[0])
    assert rate == pytest.approx(rho, abs=2e-3)


def test_fir_loop_polynomial_equals_the_state_space_eigenvalues():
    """The FIR poles (polynomial roots) against the eigenvalues of the loop's state matrix,
    built here from the shift-register model: z = (x, s, u), s' = A s + B_y x + B_u u,
    u' = -K_v k.C s', x' = x + h u'."""
    K_v = 1.2
    est = predictor_class("lsq")(2, H, window=12)
    A, B_y, B_u, C = est.linear_model(OFFSETS)
    m = A.shape[0]
    M = np.zeros((m + 2, m + 2))
    M[1 : m + 1, 0], M[1 : m + 1, 1 : m + 1], M[1 : m + 1, -1] = B_y, A, B_u
    M[-1] = -K_v * (W @ C) @ M[1 : m + 1]
    M[0] = np.eye(m + 2)[0] + H * M[-1]
    eig = np.linalg.eigvals(M)
    poly = loop_poles(est, OFFSETS, W, K_v)

    def big(z):
        return np.sort_complex(z[np.abs(z) > 1e-6])

    np.testing.assert_allclose(big(poly), big(eig), atol=1e-8)


def test_the_paper_limits_and_default_gains_stay_put():
    est = predictor_class("paper")(1, H)
    assert gain_limit(est, OFFSETS, W) == pytest.approx(2 / (0.03 + 1.2), rel=1e-6)
    assert default_gain(est, OFFSETS, W) == pytest.approx(0.8197, abs=1e-4)
    assert default_gain(predictor_class("paper")(2, H), OFFSETS, W) == pytest.approx(
        0.0231, abs=1e-4
    )


@pytest.mark.parametrize("name, order", [(p, o) for p, o in ALL if p != "paper"])
def test_same_seed_gives_identical_runs(name, order):
    kw = dict(controller="predictive", predictor=name, order=order, noise_std=0.03, seed=4,
              duration_s=0.9)  # fmt: skip
    a, b = ap.simulate("planar", **kw), ap.simulate("planar", **kw)
    for key, arr in a.arrays().items():
        np.testing.assert_array_equal(arr, b.arrays()[key])


def test_exact_is_an_alias_of_lagrange_with_identical_results():
    a = ap.simulate("planar", controller="predictive", order=2, prediction_form="exact",
                    duration_s=0.9)  # fmt: skip
    b = ap.simulate("planar", controller="predictive", order=2, predictor="lagrange",
                    duration_s=0.9)  # fmt: skip
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.q_pred, b.q_pred)
    with pytest.raises(ap.SettingError, match="prediction_form"):
        ap.SimSettings(prediction_form="exact", predictor="kalman")


@pytest.mark.parametrize("kw, name, needle", [
    (dict(predictor="spline"), "predictor", "paper | lagrange | kalman | lsq | model"),
    (dict(predictor="lsq", order=2, predictor_options={"window": 2}), "window", "order + 1 = 3"),
    (dict(predictor="lsq", predictor_options={"process_std": 1.0}), "predictor_options", "window"),
    (dict(predictor="kalman", predictor_options={"window": 9}), "predictor_options",
     "measurement_std, process_std"),
    (dict(predictor="kalman", predictor_options={"process_std": -1.0}), "process_std", "> 0"),
    (dict(predictor="kalman", predictor_options={"measurement_std": -0.1}), "measurement_std",
     ">= 0"),
    (dict(predictor="model", predictor_options={"alpha": 0.0}), "alpha", "> 0.0"),
    (dict(predictor="kalman", noise_std=-0.1), "noise_std", ">= 0"),
    (dict(predictor="paper", predictor_options={"alpha": 0.1}), "predictor_options", "none"),
    (dict(predictor_options=[1]), "predictor_options", "dict"),
    (dict(predictor="kalman", order=2, K_v=1e9), "K_v", "0 <= K_v <"),
])  # fmt: skip
def test_bad_predictor_settings_name_the_allowed_values(kw, name, needle):
    with pytest.raises(ap.SettingError) as info:
        ap.SimSettings(controller="predictive", **kw)
    assert info.value.name == name
    assert needle in str(info.value)


def test_a_robust_order2_predictor_runs_stable_at_K_v_2_under_noise():
    """The issue's target in a short run: kalman order 2 at K_v = 2 under sigma = 0.03."""
    run = ap.simulate("straight", controller="predictive", predictor="kalman", order=2,
                      K_v=2.0, noise_std=0.03, seed=11, duration_s=6.0)  # fmt: skip
    L = 10
    err = np.sqrt(np.mean((run.q_pred[:-L, 0] - run.q[L:]) ** 2))
    guess = np.sqrt(np.mean((run.q_meas[:-L] - run.q[L:]) ** 2))
    assert err < guess
    assert np.abs(run.r - run.r_d).max() < 0.05


@pytest.mark.slow
def test_the_study_writes_its_table_and_figures(tmp_path):
    from amsip_pin.apps.studies.predictors import study_predictors

    result = study_predictors(tmp_path, jobs=2, progress=False, seeds=(0,))
    for name in ("predictors.md", "predictors.json", "predictors_tradeoff.png",
                 "predictors_fig21.png"):  # fmt: skip
        assert (tmp_path / name).stat().st_size > 500
    data = json.loads((tmp_path / "predictors.json").read_text())
    assert len(data["rows"]) == len(result.rows) and len(data["predictors"]) == 20
    rows = [r for r in data["rows"] if r["predictor"] == "kalman" and r["order"] == 2
            and r["noise_std"] > 0 and r["K_v_mode"] == "2"]  # fmt: skip
    assert len(rows) == 2 and all("noise_gain_measured" in r for r in rows)
    assert "## `curve`, σ = 0.03 rad" in (tmp_path / "predictors.md").read_text()


def test_kalman_needs_process_noise_and_its_loop_limit_is_unbounded():
    with pytest.raises(ap.SettingError, match="process_std"):
        ap.SimSettings(predictor="kalman", predictor_options={"process_std": 0.0})
    est = predictor_class("kalman")(1, H, 0.03)
    assert gain_limit(est, OFFSETS, W) == float("inf")  # stable for every K_v up to 2/h
    assert loop_radius(est, OFFSETS, W, 2.0 / H) < 1.0


@pytest.mark.parametrize("name", ["kalman", "paper"])
def test_offset_rows_are_cached_boundedly_and_not_shared(name):
    """The rows of each preview offsets (the Kalman filter's output rows, a FIR predictor's
    coefficients) are built once (read-only) and kept for at most `OFFSETS_CACHE_SIZE`
    offsets; predictions equal a fresh estimator's, and `linear_model` hands out a writable
    copy."""
    from amsip_pin.estimation.base import OFFSETS_CACHE_SIZE

    def filtered():
        est = predictor_class(name)(2, 0.01, 0.001)
        for i in range(5):
            est.update(np.full(3, 0.01 * i))
        return est

    est = filtered()
    for i in range(3 * OFFSETS_CACHE_SIZE):
        offsets = np.array([0.01 * (i + 1), 0.02 * (i + 1)])
        assert np.array_equal(est.predict(offsets), filtered().predict(offsets))
        assert len(est._by_offsets) <= OFFSETS_CACHE_SIZE
    model = est.linear_model(np.array([0.1]))
    kept = est._by_offsets[(0.1,)]
    assert not kept.flags.writeable
    assert model.C.flags.writeable and not np.shares_memory(model.C, kept)
