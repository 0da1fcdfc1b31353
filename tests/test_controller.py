"""`ap.Controller`: the replay contract with `simulate`, the timing rules, resets, parts, and
bad input.

The replay contract (kinematic plant): ``run.v[k]`` equals, bit for bit, what a fresh
Controller with the run's settings returns for ``step(run.q_meas[k], run.t[k])`` replayed
in order from ``reset()``.
"""

from __future__ import annotations

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.control import MultiPreview
from amsip_pin.planning import OneStepGA, PreviewPlanner
from amsip_pin.sim.dynamics import DynamicPlant

SHORT = dict(duration_s=0.45)

#: (scenario, keywords): every controller, with noise, with and without safety.
REPLAYS = {
    "none-noise": ("straight", dict(controller="none", noise_std=0.01, seed=1)),
    "multi-preview-noise": ("straight", dict(controller="multi-preview", noise_std=0.01, seed=2)),
    "predictive-kalman-noise": (
        "straight",
        dict(controller="predictive", predictor="kalman", order=1, noise_std=0.001, seed=3),
    ),
    "predictive-2": ("curve", dict(controller="predictive", order=2)),
    "gradient-noise": ("planar", dict(controller="gradient", noise_std=0.01, seed=4)),
    "park": ("straight", dict(controller="park", noise_std=0.005, seed=5)),
    "neo": ("straight", dict(controller="neo", noise_std=0.005, seed=6)),
    "pink": ("straight", dict(controller="pink", noise_std=0.005, seed=7)),
    "mink": ("straight", dict(controller="mink", noise_std=0.005, seed=8)),
}
#: the hand's pose as the task (one redundant degree of freedom on the Panda)
POSE = dict(scenario_overrides=dict(robot="panda", seed=0, index=2, task="pose"))
for _name in ("none", "multi-preview", "predictive", "neo"):
    REPLAYS[f"{_name}-pose-noise"] = (
        "random",
        dict(controller=_name, noise_std=0.002, seed=12, safety=_name == "predictive", **POSE),
    )
#: a random scene where the safety layer's QP binds within the first half second for every
#: controller (1-16 solves; a low damper gain makes the dampers bind early)
SAFE = dict(scenario_overrides=dict(robot="panda", seed=0, index=1), safety=True, damper_gain=0.05)
for _name in ("none", "multi-preview", "predictive", "gradient", "park", "neo", "pink", "mink"):
    REPLAYS[f"{_name}-safety-noise"] = (
        "random",
        dict(controller=_name, noise_std=0.002, seed=11, **SAFE),
    )


def _needs(kw: dict) -> None:
    if kw.get("controller") in ("pink", "mink"):
        pytest.importorskip(kw["controller"])


def _replay(ctrl: ap.Controller, run: ap.Run) -> np.ndarray:
    ctrl.reset()
    return np.array([ctrl.step(q, t) for q, t in zip(run.q_meas, run.t, strict=True)])


@pytest.mark.parametrize("name", sorted(REPLAYS))
def test_a_fresh_controller_replays_the_run_bit_for_bit(name):
    scenario, kw = REPLAYS[name]
    _needs(kw)
    run = ap.simulate(scenario, **SHORT, **kw)
    ctrl = ap.Controller(ap.SimSettings.from_dict(run.settings))
    v = _replay(ctrl, run)
    assert v.shape == run.v.shape
    if name == "pink-safety-noise":
        # pink's QP (qpsolvers' proxqp, a new solver each call) is not bit-reproducible when
        # its barriers bind, not even from one simulate to the next (measured: up to 5e-14
        # rad/s): Eigen's vectorised sums start at the first aligned element of arrays that
        # pink allocates. The replay holds to that.
        np.testing.assert_allclose(v, run.v, rtol=0, atol=1e-12)
    else:
        assert np.array_equal(v, run.v), np.abs(v - run.v).max()
    if kw.get("safety") and "damper_gain" in kw:
        assert run.resolved["safety"]["qp_solves"] > 0  # the layer changed commands
        assert ctrl.info.safety_rows is not None and ctrl.info.clearance_m is not None


def test_reset_replays_the_same_commands_again():
    run = ap.simulate("random", controller="multi-preview", noise_std=0.01, **SAFE, **SHORT)
    ctrl = ap.Controller(ap.SimSettings.from_dict(run.settings))
    first = _replay(ctrl, run)
    again = _replay(ctrl, run)  # the GA's population, the estimator, the QP: all anew
    assert np.array_equal(first, again) and np.array_equal(first, run.v)


def test_realtime_mode_commands_the_same_bits_and_restores_the_collector():
    """`Controller.realtime()`: the same commands as outside it, the cyclic collector off and
    the heap frozen inside, both restored after (also when the block raises)."""
    import gc

    run = ap.simulate("random", controller="predictive", noise_std=0.01, **SAFE, **SHORT)
    ctrl = ap.Controller(ap.SimSettings.from_dict(run.settings))
    with pytest.raises(ap.ControllerStateError, match="reset"):
        with ctrl.realtime():
            pass
    ctrl.reset()
    assert gc.isenabled()
    with ctrl.realtime():
        assert not gc.isenabled() and gc.get_freeze_count() > 0
        v = np.array([ctrl.step(q, t) for q, t in zip(run.q_meas, run.t, strict=True)])
    assert gc.isenabled() and gc.get_freeze_count() == 0
    assert np.array_equal(v, run.v)
    ctrl.reset()
    with pytest.raises(RuntimeError, match="inside"), ctrl.realtime():
        raise RuntimeError("inside")
    assert gc.isenabled() and gc.get_freeze_count() == 0
    gc.freeze()  # the application's own freeze (before a fork, say) is left as it was
    try:
        frozen = gc.get_freeze_count()
        ctrl.reset()
        with ctrl.realtime(), ctrl.realtime():  # nested: the outer one's freeze stays too
            pass
        assert gc.isenabled() and gc.get_freeze_count() >= frozen > 0
    finally:
        gc.unfreeze()


def test_the_dynamic_plant_passes_its_clipped_command_as_applied():
    """The dynamic plant clips the command to the velocity limits and `simulate` passes that
    as `applied`: replaying with the clipped commands gives the run's predictions exactly
    (the "model" predictor integrates the commands it is given)."""
    kw = dict(controller="predictive", predictor="model", order=1, plant="dynamic")
    run = ap.simulate("straight", **kw, **SHORT)
    ctrl = ap.Controller(ap.SimSettings.from_dict(run.settings))
    s = ctrl.settings
    limit = DynamicPlant(ctrl.robot, s.h_s, s.servo_bandwidth_hz, s.servo_rate_hz).velocity
    ctrl.reset()
    applied = None
    for k, (q, t) in enumerate(zip(run.q_meas, run.t, strict=True)):
        v = ctrl.step(q, t, applied=applied)
        assert np.array_equal(ctrl.info.q_pred, run.q_pred[k]), k
        applied = np.clip(v, -limit, limit)


# ----- timing rules -------------------------------------------------------------------------
@pytest.fixture
def ctrl():
    c = ap.Controller("straight", controller="predictive", order=1)
    c.reset()
    return c


def test_a_repeated_tick_returns_the_same_command_and_changes_nothing(ctrl):
    q0 = ctrl.scenario.q0
    h = ctrl.h
    v0 = ctrl.step(q0, 0.0)
    v1 = ctrl.step(q0 + 1e-3, h)
    again = ctrl.step(q0 + 5e-3, h)  # the same t: the period's command, measurement ignored
    assert np.array_equal(again, v1) and ctrl.info.repeated
    v2 = ctrl.step(q0 + 2e-3, 2 * h)
    ref = ap.Controller("straight", controller="predictive", order=1)
    ref.reset()
    assert np.array_equal(ref.step(q0, 0.0), v0)
    assert np.array_equal(ref.step(q0 + 1e-3, h), v1)
    assert np.array_equal(ref.step(q0 + 2e-3, 2 * h), v2)  # the repeat left no trace


def test_a_late_or_early_tick_within_half_a_period_is_a_regular_period(ctrl):
    q0, h = ctrl.scenario.q0, ctrl.h
    ctrl.step(q0, 0.0)
    ctrl.step(q0, 1.4 * h)
    assert ctrl.info.k == 1 and not ctrl.info.reinitialised
    ctrl.step(q0, 1.4 * h + 0.6 * h)
    assert ctrl.info.k == 2 and not ctrl.info.reinitialised


def test_skipped_periods_reinitialise_the_estimator(ctrl):
    q0, h = ctrl.scenario.q0, ctrl.h
    ctrl.step(q0, 0.0)
    ctrl.step(q0, h)
    ctrl.step(q0, 4 * h)
    assert ctrl.info.reinitialised and ctrl.info.k == 4
    # re-initialised: the same as an estimator that starts at this measurement
    fresh = ap.Controller("straight", controller="predictive", order=1)
    fresh.reset(t0=4 * h)
    fresh.step(q0, 4 * h)
    np.testing.assert_array_equal(ctrl.info.q_pred, fresh.info.q_pred)


@pytest.mark.parametrize("t", [0.3, -0.01, 0.0 + 0.4])
def test_an_early_or_backward_tick_is_a_timing_error(ctrl, t):
    q0, h = ctrl.scenario.q0, ctrl.h
    ctrl.step(q0, 0.0)
    ctrl.step(q0, h)
    with pytest.raises(ap.TimingError, match="next period is due"):
        ctrl.step(q0, h + t * h)


def test_the_first_tick_must_be_at_t0(ctrl):
    with pytest.raises(ap.TimingError, match="reset"):
        ctrl.step(ctrl.scenario.q0, 5.0)
    ctrl.reset(t0=5.0)
    ctrl.step(ctrl.scenario.q0, 5.0 + 0.4 * ctrl.h)
    assert ctrl.info.k == 0


# ----- bad input ----------------------------------------------------------------------------
def test_step_before_reset_is_an_error():
    c = ap.Controller("straight")
    with pytest.raises(ap.ControllerStateError, match="reset"):
        c.step(c.scenario.q0, 0.0)
    with pytest.raises(ap.ControllerStateError):
        c.held(0.0, c.scenario.q0)


@pytest.mark.parametrize(
    "q, error",
    [
        (np.full(7, np.nan), ap.NonFiniteError),
        (np.zeros(6), ap.ShapeError),
        (np.zeros((2, 7)), ap.ShapeError),
        ("abc", ap.DTypeError),
    ],
)
def test_bad_measurements_are_refused(ctrl, q, error):
    with pytest.raises(error):
        ctrl.step(q, 0.0)


def test_bad_times_and_applied_velocities_are_refused(ctrl):
    q0 = ctrl.scenario.q0
    with pytest.raises(ap.SettingError):
        ctrl.step(q0, float("nan"))
    with pytest.raises(ap.ShapeError):
        ctrl.step(q0, 0.0, applied=np.zeros(3))
    with pytest.raises(ap.SettingError):
        ap.Controller("straight", settings="not settings")
    with pytest.raises(ap.SettingError):
        ap.Controller("straight", no_such_setting=1)


# ----- construction -------------------------------------------------------------------------
def test_settings_beside_a_scenario_are_the_base_the_keywords_override():
    s = ap.SimSettings(controller="multi-preview", K_p=5.0)
    c = ap.Controller("planar", s, K_v=1.5)
    assert c.settings.scenario == "planar" and c.settings.K_p == 5.0 and c.law.K_v == 1.5
    assert c.robot.nq == 4


def test_a_controller_from_controller_settings_equals_the_one_from_sim_settings():
    cs = ap.ControllerSettings(controller="multi-preview", safety=True, noise_std=0.01, seed=2)
    mine = ap.Controller("straight", settings=cs)
    ref = ap.Controller(ap.SimSettings(controller="multi-preview", safety=True, noise_std=0.01,
                                       seed=2))  # fmt: skip
    assert mine.settings is cs and mine.controller_settings is cs
    assert ref.controller_settings == cs
    q = ref.scenario.q0
    mine.reset()
    ref.reset()
    for k in range(3):
        assert np.array_equal(mine.step(q, k * cs.h_s), ref.step(q, k * cs.h_s))
    with pytest.raises(ap.SettingError):
        ap.Controller("straight", settings=cs, plant="dynamic")  # not a controller setting


def test_a_controller_from_parts_equals_the_one_from_settings():
    s = ap.SimSettings(scenario="straight", controller="multi-preview", noise_std=0.0)
    ref = ap.Controller(s)
    sc = ref.scenario
    ga = OneStepGA(
        sc.robot,
        sc.scene,
        n_preview=s.n_preview,
        population=s.population,
        seed=np.random.default_rng(np.random.SeedSequence(s.seed).spawn(2)[1]),
        q0=sc.q0,
        options=s.ga_options,
    )
    law = MultiPreview(K_p=s.K_p, K_v=ref.law.K_v, weights=s.raw_weights())
    mine = ap.Controller.from_parts(
        sc.robot,
        sc.path,
        law,
        s.make_estimator(),
        s.h_s,
        scene=sc.scene,
        planner=PreviewPlanner(ga, sc.path, s.preview_offsets()),
        q0=sc.q0,
    )
    ref.reset()
    mine.reset()
    q = sc.q0
    for k in range(5):
        a, b = ref.step(q, k * s.h_s), mine.step(q, k * s.h_s)
        np.testing.assert_array_equal(a, b)
        q = q + s.h_s * a


def test_a_law_that_plans_needs_a_planner():
    sc = ap.scenario("straight")
    with pytest.raises(ap.SettingError, match="planner"):
        ap.Controller.from_parts(
            sc.robot, sc.path, MultiPreview(), ap.SimSettings().make_estimator(), 0.03
        )


@pytest.mark.parametrize(
    ("name", "changes"),
    [
        ("robot", dict(robot=None)),
        ("robot", dict(robot="pa10")),
        ("path", dict(path=None)),
        ("law", dict(law=None)),
        ("law", dict(law="none")),
        ("estimator", dict(estimator=None)),
        ("h", dict(h=0.0)),
        ("h", dict(h=None)),
        ("scene", dict(scene=[])),
        ("planner", dict(planner="ga")),
        ("safety", dict(safety=True)),
        ("offsets_s", dict(offsets_s=[[0.3]])),
        ("offsets_s", dict(offsets_s=[])),
        ("offsets_s", dict(offsets_s=[-0.3])),
        ("q0", dict(q0=np.zeros(3))),
        ("q0", dict(q0="home")),
    ],
)
def test_from_parts_names_a_wrong_argument(name, changes):
    """Each argument checked: a SettingError naming it, never a raw AttributeError."""
    sc = ap.scenario("straight")
    parts = dict(
        robot=sc.robot,
        path=sc.path,
        law=ap.control.law_class("none")(),
        estimator=ap.SimSettings().make_estimator(),
        h=0.03,
    )
    keywords = dict(scene=sc.scene, planner=None, safety=None, offsets_s=None, q0=sc.q0)
    for key, value in changes.items():
        (parts if key in parts else keywords)[key] = value
    with pytest.raises(ap.SettingError) as exc:
        ap.Controller.from_parts(*parts.values(), **keywords)
    assert exc.value.name == name


def test_from_parts_with_all_none_is_a_setting_error():
    with pytest.raises(ap.SettingError, match="invalid path="):  # was an AttributeError
        ap.Controller.from_parts(ap.load_robot("pa10"), None, None, None, 0.03)


def test_info_holds_the_period():
    c = ap.Controller("straight", controller="multi-preview", safety=True)
    c.reset()
    c.step(c.scenario.q0, 0.0)
    info = c.info
    p, n = c.settings.n_preview, c.robot.nq
    assert info.q_tilde.shape == (p, n) and info.q_pred.shape == (p, n)
    assert info.redundant.shape == (n,)  # the law's l(t), before the safety layer
    assert info.command.shape == (n,) and info.wall_s > 0 and info.safety_rows is not None
    plain = ap.Controller("straight", controller="multi-preview")
    plain.reset()
    plain.step(plain.scenario.q0, 0.0)
    assert plain.info.safety_rows is None and plain.info.clearance_m is None
    np.testing.assert_array_equal(plain.held(0.0, plain.scenario.q0), plain.info.command)


def test_a_zero_order_hold_loop_outside_the_package_tracks_the_path():
    """The issue's target: predictive + Kalman + GA + safety, 1 mrad sensor noise, on
    `straight`, in a plain loop that holds each command over the period: RMS hand error
    <= 5 mm (measured 0.39 mm over the scenario's 6 s)."""
    ctrl = ap.Controller("straight", controller="predictive", predictor="kalman", order=1,
                         safety=True)  # fmt: skip
    rng = np.random.default_rng(0)
    q = ctrl.scenario.q0.copy()
    ctrl.reset(q0=q)
    steps = int(round(ctrl.scenario.duration_s / ctrl.h))
    err = np.zeros(steps)
    for k in range(steps):
        t = k * ctrl.h
        qd = ctrl.step(q + rng.normal(0.0, 1e-3, q.size), t)
        err[k] = np.linalg.norm(ctrl.robot.hand_position(q) - ctrl.path(t)[0])
        q = q + ctrl.h * qd
    assert np.sqrt(np.mean(err**2)) <= 5e-3
    assert ctrl.safety is not None and ctrl.safety.stats().periods == steps


def test_the_run_fields_that_define_the_task_are_keywords_too():
    """scenario_overrides and duration_s (the path check's reach) as simulate takes them;
    the plant's fields are simulate's (a SettingError naming the field)."""
    ctrl = ap.Controller(
        "random", controller="none", scenario_overrides=dict(robot="panda", seed=0, index=1)
    )
    assert ctrl.robot.name == "panda"
    ap.Controller("straight", controller="none", duration_s=2.0)
    for bad, name in ((dict(scenario_overrides=5), "scenario_overrides"),
                      (dict(scenario_overrides=dict(foo=1)), "foo"),
                      (dict(duration_s=-1.0), "duration_s"),
                      (dict(plant="dynamic"), "plant")):  # fmt: skip
        with pytest.raises(ap.SettingError, match=name):
            ap.Controller("straight", **bad)
    sc = ap.scenario("straight")
    with pytest.raises(ap.SettingError, match="scenario_overrides"):
        ap.Controller(sc, scenario_overrides=dict(speed_m_s=0.1))
