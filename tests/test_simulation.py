"""Simulation: RK4 order, tracking, null-space invariance, run files, settings validation."""

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.control import joint_velocity, law_class
from amsip_pin.scenarios import LinePath, Scenario, scenario, scenario_of
from amsip_pin.sim import rk4_step, simulate


def test_rk4_step_is_fourth_order_on_a_linear_ode():
    lam = -1.3
    f = lambda t, y: lam * y + np.cos(t)  # noqa: E731

    def exact(t):
        return np.exp(lam * t) * (1 + lam / (1 + lam**2)) + (np.sin(t) - lam * np.cos(t)) / (
            1 + lam**2
        )

    errors = []
    for h in (0.2, 0.1, 0.05):
        y, t = np.array([1.0]), 0.0
        for _ in range(int(round(2.0 / h))):
            y, t = rk4_step(f, t, y, h), t + h
        errors.append(abs(y[0] - exact(2.0)))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 13) & (ratios < 19)), ratios


def test_closed_loop_rk4_converges_at_order_4():
    """planar4 with l = 0, K_p = 0: the exact solution keeps the hand on the path, so the
    hand error is the integration error; halving h divides it by ~16."""
    sc = scenario("planar", speed_m_s=0.4)
    errs = []
    for h in (0.2, 0.1, 0.05):
        run = simulate(sc, controller="none", K_p=0.0, h_s=h, preview_s=h, duration_s=1.2)
        errs.append(np.linalg.norm(run.r[-1] - run.r_d[-1]) - np.linalg.norm(run.r[0] - run.r_d[0]))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 12) & (ratios < 20)), (errs, ratios)


def test_null_space_term_never_moves_the_hand_to_first_order():
    robot = ap.load_robot("pa10")
    rng = np.random.default_rng(3)
    for q in robot.random_q(rng, 20, margin=0.2):
        kin = robot.kinematics(q)
        J, r = kin.J_hand[0], kin.r_hand[0]
        l = rng.normal(size=7)
        args = (J, r, r + 0.01, np.array([0.05, 0.0, -0.02]))
        dq = joint_velocity(*args, l, 3.0, np.ones(7)) - joint_velocity(
            *args, 0 * l, 3.0, np.ones(7)
        )
        assert np.linalg.norm(J @ dq) < 1e-9 * max(1.0, np.linalg.norm(dq))


@pytest.fixture(scope="module")
def straight():
    return scenario("straight")


@pytest.fixture(scope="module")
def predictive_run(straight):
    return simulate(straight, controller="predictive", order=2, seed=1, duration_s=3.0)


def test_hand_tracks_the_path(straight, predictive_run):
    err = np.linalg.norm(predictive_run.r - predictive_run.r_d, axis=1)
    assert np.sqrt(np.mean(err**2)) < 1e-3
    none = simulate(straight, controller="none", duration_s=3.0)
    # the null-space term leaves the hand's path unchanged (both follow r_d to < 1 mm)
    assert np.max(np.linalg.norm(predictive_run.r - none.r, axis=1)) < 1e-3
    # ... while the configuration is really different
    assert np.max(np.abs(predictive_run.q - none.q)) > 0.05


def test_run_records_everything_with_the_right_shapes(predictive_run):
    run = predictive_run
    T = len(run.t)
    assert run.q.shape == run.q_meas.shape == (T, 7)
    assert run.q_pred.shape == run.q_tilde.shape == (T, 3, 7)
    assert run.r.shape == run.r_d.shape == (T, 3)
    assert run.amsi.shape == run.amsip.shape == (T,)
    assert run.dist.shape == (T, 2)
    assert np.all(np.isfinite(run.q_tilde))
    assert np.all(run.amsip <= run.amsi + 1e-15)
    # q_pred[k] is made from q_meas[k], q_meas[k-1], q_meas[k-2] (eq 15, a = i t~ / h)
    k, a = 20, 0.3 / 0.03
    want = (
        (1 + a + a * a / 2) * run.q_meas[k]
        - (a + a * a) * run.q_meas[k - 1]
        + (a * a / 2) * run.q_meas[k - 2]
    )
    np.testing.assert_allclose(run.q_pred[k, 0], want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(
        run.amsip, ap.amsip(scenario_of(run).robot, run.q, scenario_of(run).scene), rtol=1e-12
    )


def test_same_seed_gives_bit_identical_run_files(tmp_path, straight):
    kw = dict(controller="predictive", order=1, noise_std=0.03, seed=7, duration_s=1.5)
    a = simulate(straight, **kw).save(tmp_path / "a.npz")
    b = simulate(straight, **kw).save(tmp_path / "b.npz")
    assert a.read_bytes() == b.read_bytes()
    c = simulate(straight, **{**kw, "seed": 8}).save(tmp_path / "c.npz")
    assert a.read_bytes() != c.read_bytes()


def test_run_file_round_trips(tmp_path, predictive_run):
    path = predictive_run.save(tmp_path / "run.npz")
    back = ap.load_run(path)
    for name, arr in predictive_run.arrays().items():
        np.testing.assert_array_equal(getattr(back, name), arr)
    assert back.settings == predictive_run.settings
    assert "numpy" in back.metadata["versions"]
    assert np.load(path, allow_pickle=False)["q"].shape == predictive_run.q.shape
    assert not list(tmp_path.glob("*.tmp"))


def test_unwritable_output_leaves_nothing_behind(tmp_path, predictive_run):
    with pytest.raises(ap.RunFileError, match="does not exist"):
        predictive_run.save(tmp_path / "missing" / "run.npz")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        import os

        if os.access(ro, os.W_OK):  # root ignores permissions: use a file as folder instead
            (tmp_path / "file").write_text("x")
            target = tmp_path / "file" / "run.npz"
        else:
            target = ro / "run.npz"
        with pytest.raises(ap.RunFileError):
            predictive_run.save(target)
    finally:
        ro.chmod(0o700)
    assert list(ro.iterdir()) == []


def test_load_run_rejects_other_files(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ap.RunFileError):
        ap.load_run(bad)
    with pytest.raises(ap.RunFileError, match="not found"):
        ap.load_run(tmp_path / "nope.npz")


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(h_s=0.0), "h_s"),
        (dict(h_s=-0.1), "h_s"),
        (dict(preview_s=0.0), "preview_s"),
        (dict(preview_s=0.31), "preview_s"),
        (dict(order=3), "order"),
        (dict(controller="pid"), "controller"),
        (dict(noise_std=-0.1), "noise_std"),
        (dict(duration_s=0.0), "duration_s"),
        (dict(duration_s=-1.0), "duration_s"),
        (dict(n_preview=0), "n_preview"),
        (dict(weights=[1, 2]), "weights"),
        (dict(mask=[1, 0]), "mask"),
        (dict(K_v=-1.0), "K_v"),
    ],
)
def test_bad_settings_name_the_setting(straight, kwargs, name):
    with pytest.raises(ap.SettingError, match=name) as info:
        simulate(straight, **kwargs)
    assert "allowed" in str(info.value)


def test_unknown_scenario_lists_the_known_ones():
    with pytest.raises(ap.SettingError, match="straight"):
        scenario("zigzag")


def test_unreachable_path_is_reported_before_the_run(straight):
    far = Scenario(
        "far",
        straight.robot,
        straight.scene,
        LinePath((0.4, -0.3, 0.42), (1.6, 0.0, 0.42), 5.0),
        straight.q0,
        5.0,
    )
    calls = []
    with pytest.raises(ap.UnreachablePathError, match="not reachable"):
        simulate(far, controller="none", progress=lambda k, T: calls.append(k))
    assert calls == []


def test_control_law_validates():
    with pytest.raises(ap.SettingError, match="weights"):
        law_class("predictive")(K_p=1.0, K_v=1.0, weights=[-1, 2], mask=[1] * 7)
    law = law_class("predictive")(K_p=1.0, K_v=1.0, weights=[1, 1, 2], mask=[1] * 7)
    assert sum(law.weights) == pytest.approx(1.0)


@pytest.mark.slow
def test_ten_minute_back_and_forth_run_stays_bounded():
    sc = scenario("straight", back_and_forth=True, duration_s=600.0)
    run = simulate(
        sc,
        controller="predictive",
        order=1,
        h_s=0.06,
        preview_s=0.3,
        noise_std=0.03,
        population=16,
        seed=0,
    )
    assert run.t[-1] == pytest.approx(600.0)
    assert np.all(np.isfinite(run.q)) and np.all(np.isfinite(run.amsip))
    err = np.linalg.norm(run.r - run.r_d, axis=1)
    assert err.max() < 0.1  # noise of 0.03 rad on 7 joints -> hand feedback error of cm
    # the kinematic plant does not clip: the law itself keeps q inside the joint limits
    assert np.all(run.q >= sc.robot.lower) and np.all(run.q <= sc.robot.upper)


@pytest.mark.parametrize("order", [1, 2])
def test_simulated_prediction_noise_matches_the_analytic_gain(straight, order):
    """Monte Carlo through `simulate`: the spread that measurement noise causes in the
    recorded prediction q_pred (vs the same predictor on the true angles) is sigma times the
    analytic gain of eq (14)/(15), within 5 %."""
    from amsip_pin.apps.paper.claims import noise_spread

    spreads = [
        noise_spread(simulate(straight, controller="none", order=order, noise_std=0.03, seed=seed))
        for seed in range(4)
    ]
    gain = np.sqrt(np.mean(np.square(spreads))) / 0.03
    assert abs(gain / float(ap.noise_gain(order, 0.3 / 0.03)) - 1.0) < 0.05


def test_a_new_plant_is_one_class_and_one_registration():
    from amsip_pin.sim.plant import PLANTS, KinematicPlant, register_plant

    @register_plant("test-kinematic")
    class Mine(KinematicPlant):
        pass

    try:
        assert ap.SimSettings(plant="test-kinematic").plant_settings().plant == "test-kinematic"
        run = simulate("straight", controller="none", plant="test-kinematic", duration_s=0.3)
        ref = simulate("straight", controller="none", duration_s=0.3)
        assert np.array_equal(run.q, ref.q)
    finally:
        PLANTS.remove("test-kinematic")
    with pytest.raises(ap.SettingError, match=r"kinematic \| dynamic \| mujoco"):
        ap.SimSettings(plant="test-kinematic")
