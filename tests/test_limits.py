"""Joint limits on every law's command (`control.limits`): velocity, position and acceleration
held by every controller, with and without the safety layer, under noise and measurement
jumps; bad measurements refused; ``limits="none"`` the paper's unlimited laws.

The references are closed forms: the scaled command is s q'_d with s = min_i v_max,i / |q'_i|
(so its direction is q'_d's), and the damper bounds are the formula of the module docstring
evaluated here by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.control import limits as L
from amsip_pin.control.limits import JointLimits, joint_box, velocity_limits

CONTROLLERS = ("none", "multi-preview", "predictive", "gradient", "park", "neo", "pink", "mink")
#: the peers on optional extras (skipped where their package is missing)
OPTIONAL = ("pink", "mink")
#: ratio bound of the targets: the box is exact, the scaling rounds once (1 ulp)
RATIO_TOL = 1e-9


@pytest.fixture(scope="module")
def pa10() -> ap.Robot:
    return ap.load_robot("pa10")


# ----- the block against closed forms --------------------------------------------------------
def test_velocity_scaling_keeps_direction_and_bounds_every_joint(pa10):
    lim = JointLimits(pa10, 0.03)
    rng = np.random.default_rng(0)
    q = np.zeros(pa10.nq)  # mid-range: no damper acts
    for _ in range(200):
        v = rng.normal(0, 5, pa10.nq)
        out, bound = lim.apply(v, q, None)
        s = 1.0 / np.max(np.abs(v) / lim.v_max)
        assert np.max(np.abs(out) / lim.v_max) <= 1.0 + RATIO_TOL
        if s < 1:
            assert bound & L.VELOCITY
            np.testing.assert_allclose(out, s * v, rtol=4e-16 * 4, atol=0)
        else:
            assert bound == 0 and np.array_equal(out, v)


def test_damper_bound_is_the_formula(pa10):
    lim = JointLimits(pa10, 0.03)
    q = np.zeros(pa10.nq)
    rho = 0.2  # inside the influence band (0.3), outside the stop (0.05)
    q[1] = pa10.upper[1] - rho
    q[2] = pa10.lower[2] + rho
    v = np.zeros(pa10.nq)
    v[1], v[2] = 0.9, -0.9  # both toward their limits, within v_max = 1
    out, bound = lim.apply(v, q, None)
    allowed = 1.0 * (rho - 0.05) / (0.3 - 0.05)  # eta (rho - rho_s) / (rho_i - rho_s)
    assert bound == L.POSITION
    assert out[1] == pytest.approx(allowed, rel=1e-12)
    assert out[2] == pytest.approx(-allowed, rel=1e-12)
    away, _ = lim.apply(-v, q, None)  # moving away is free
    assert np.array_equal(away, -v)


def test_box_matches_the_safety_layers_box(pa10):
    """The safety QP's box (`JointDampers`) is the same function, bit for bit."""
    from amsip_pin.control.safety import JointDampers

    rng = np.random.default_rng(1)
    jd = JointDampers(pa10, 0.03)
    for q in pa10.random_q(rng, 100):
        a, b = jd.box(q)
        c, d = joint_box(q, pa10.lower, pa10.upper, velocity_limits(pa10))
        assert np.array_equal(a, c) and np.array_equal(b, d)


def test_a_held_step_never_crosses_the_stop_even_for_fast_joints(pa10):
    """With v_max h beyond the damper band (a fast URDF joint), the one-step bound still
    stops a held step at rho_s; 400 periods pushing at v_max end at the stop, never past."""
    lim = JointLimits(pa10, 0.03)
    lim.v_max = np.full(pa10.nq, 20.0)  # 20 rad/s x 0.03 s = 0.6 rad > the 0.25 rad band
    q = np.zeros(pa10.nq)
    for _ in range(400):
        v, _ = lim.apply(np.full(pa10.nq, 1e3), q, None)
        q = q + 0.03 * v
        assert np.all(q <= pa10.upper - L.JOINT_SAFE_RAD + 1e-12)
    np.testing.assert_allclose(q, pa10.upper - L.JOINT_SAFE_RAD, atol=1e-6)


def test_outside_the_range_the_joint_is_driven_back_in(pa10):
    lim = JointLimits(pa10, 0.03)
    q = np.zeros(pa10.nq)
    q[0] = pa10.upper[0] + 0.1  # measured past the limit (within the tolerance)
    v, bound = lim.apply(np.zeros(pa10.nq), q, None)
    assert bound == L.POSITION and v[0] < 0 and -v[0] <= lim.v_max[0]


def test_acceleration_limit_clips_the_change(pa10):
    lim = JointLimits(pa10, 0.03, a_max=2.0)
    prev = np.zeros(pa10.nq)
    v, bound = lim.apply(np.full(pa10.nq, 0.5), np.zeros(pa10.nq), prev)
    assert bound == L.ACCELERATION
    np.testing.assert_array_equal(v, np.full(pa10.nq, 2.0 * 0.03))


def test_no_velocity_limit_in_the_urdf_gets_the_default(pa10):
    robot = ap.load_robot("pa10")
    robot.model.velocityLimit[:] = 0.0
    assert np.all(velocity_limits(robot) == L.DEFAULT_VELOCITY_LIMIT)


# ----- the controller: every law, safety off and on, noise and a measurement jump -----------
def _run_with_jump(controller: str, safety: bool, jump: float = 0.3, steps: int = 24):
    """A kinematic loop (q += h q', the held command) with noise and a measured jump of
    `jump` rad on every joint at periods 8-11; the commands and the true angles."""
    ctrl = ap.Controller("straight", controller=controller, safety=safety, noise_std=0.01, seed=3)
    ctrl.reset()
    q = ctrl.scenario.q0.copy()
    rng = np.random.default_rng(5)
    vs, qs = [], [q]
    for k in range(steps):
        q_meas = q + rng.normal(0, 0.01, q.shape) + (jump if 8 <= k < 12 else 0.0)
        v = ctrl.step(q_meas, k * ctrl.h)
        q = q + ctrl.h * v
        vs.append(v)
        qs.append(q)
    return ctrl, np.array(vs), np.array(qs)


@pytest.mark.parametrize("safety", [False, True], ids=["safety-off", "safety-on"])
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_every_law_keeps_the_velocity_limits_through_a_jump(controller, safety):
    if controller in OPTIONAL:
        pytest.importorskip(controller)
    ctrl, v, q = _run_with_jump(controller, safety)
    v_max = velocity_limits(ctrl.robot)
    assert np.max(np.abs(v) / v_max) <= 1.0 + RATIO_TOL
    assert np.all(q >= ctrl.robot.lower) and np.all(q <= ctrl.robot.upper)


def test_unlimited_laws_exceed_them_so_the_test_can_fail():
    """limits="none" (the paper's law) commands ~6x v_max after the jump: the limit test above
    would fail without the block."""
    ctrl = ap.Controller("straight", controller="none", limits="none")
    ctrl.reset()
    q = ctrl.scenario.q0 + 0.3
    v = ctrl.step(q, 0.0)
    assert np.max(np.abs(v) / velocity_limits(ctrl.robot)) > 3.0
    assert ctrl.resolved["limits"] == {"mode": "none"}


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_simulated_runs_stay_within_every_limit(controller):
    """`simulate` (RK4 of the held, limited law at every stage) with noise, on a scene whose
    path drives the PA10's joints toward their limits: run.v within v_max, run.q within the
    range."""
    if controller in OPTIONAL:
        pytest.importorskip(controller)
    run = ap.simulate(
        "straight",
        controller=controller,
        noise_std=0.02,
        seed=1,
        duration_s=0.9,
        scenario_overrides=dict(speed_m_s=1.0),
    )
    robot = ap.load_robot("pa10")
    assert np.max(np.abs(run.v) / velocity_limits(robot)) <= 1.0 + RATIO_TOL
    assert np.all(run.q >= robot.lower) and np.all(run.q <= robot.upper)
    assert run.resolved["limits"]["mode"] == "urdf"
    assert set(run.resolved["limited_periods"]) == {"velocity", "acceleration", "position"}


def _push_out(pa10, limits: str, steps: int = 300) -> np.ndarray:
    """The true angles of a kinematic loop whose hand target circles the base at 0.8 rad/s
    for 9 s: the base joint S1 (range +-3.09 rad) is driven toward and past its limit."""
    from amsip_pin.control import NoRedundancy

    q0 = np.array([0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0])
    r0, w = pa10.hand_position(q0), 0.8

    def path(t: float) -> tuple[np.ndarray, np.ndarray]:
        c, s = np.cos(w * t), np.sin(w * t)
        r = np.array([c * r0[0] - s * r0[1], s * r0[0] + c * r0[1], r0[2]])
        return r, w * np.array([-r[1], r[0], 0.0])

    est = ap.SimSettings(controller="none").make_estimator()
    ctrl = ap.Controller.from_parts(pa10, path, NoRedundancy(), est, 0.03, limits=limits)
    ctrl.reset(t0=0.0)
    q = q0
    qs = [q]
    for k in range(steps):
        q = q + 0.03 * ctrl.step(q, k * 0.03)
        qs.append(q)
    return np.array(qs)


def test_position_limits_hold_where_the_task_drives_a_joint_past_them(pa10):
    """The hand asked to leave the workspace: limited, the joints end at their stops
    (rho_s inside), never past; unlimited (the same loop), a joint leaves its range."""
    q = _push_out(pa10, "urdf")
    assert np.all(q >= pa10.lower + L.JOINT_SAFE_RAD - 1e-9)
    assert np.all(q <= pa10.upper - L.JOINT_SAFE_RAD + 1e-9)
    assert q[-1, 0] == pytest.approx(pa10.upper[0] - L.JOINT_SAFE_RAD, abs=0.01)
    free = _push_out(pa10, "none")
    assert np.any(free < pa10.lower) or np.any(free > pa10.upper)


def test_step_info_and_resolved_report_the_limits():
    ctrl = ap.Controller("straight", controller="none")
    ctrl.reset()
    ctrl.step(ctrl.scenario.q0 + 0.3, 0.0)
    assert ctrl.info is not None and ctrl.info.limited == ("velocity",)
    assert ctrl.counts()["limited_periods"]["velocity"] == 1
    ctrl.reset()
    assert ctrl.counts()["limited_periods"]["velocity"] == 0
    assert ctrl.resolved["limits"]["mode"] == "urdf"
    assert ctrl.resolved["limits"]["v_max"] == velocity_limits(ctrl.robot).tolist()


def test_a_max_bounds_the_change_between_periods():
    a_max = 3.0
    ctrl = ap.Controller("straight", controller="predictive", a_max=a_max)
    ctrl.reset()
    q, prev = ctrl.scenario.q0.copy(), np.zeros(7)
    for k in range(15):
        v = ctrl.step(q + (0.3 if k == 6 else 0.0), k * ctrl.h)
        assert np.max(np.abs(v - prev)) <= a_max * ctrl.h * (1 + 1e-12)
        q, prev = q + ctrl.h * v, v


def test_a_max_needs_limits():
    with pytest.raises(ap.SettingError, match="a_max"):
        ap.SimSettings(a_max=1.0, limits="none")
    with pytest.raises(ap.SettingError, match="limits"):
        ap.SimSettings(limits="joint")


def test_from_parts_takes_limits(pa10):
    from amsip_pin.control import NoRedundancy

    est = ap.SimSettings(controller="none").make_estimator()
    path = ap.scenario("straight").path
    ctrl = ap.Controller.from_parts(pa10, path, NoRedundancy(), est, 0.03)
    assert ctrl.limits is not None
    none = ap.Controller.from_parts(pa10, path, NoRedundancy(), est, 0.03, limits="none")
    assert none.limits is None
    with pytest.raises(ap.SettingError, match="limits"):
        ap.Controller.from_parts(pa10, path, NoRedundancy(), est, 0.03, limits="soft")


# ----- measurements --------------------------------------------------------------------------
def test_a_measurement_far_outside_the_range_is_refused_and_nothing_commanded():
    ctrl = ap.Controller("straight", controller="none")
    ctrl.reset()
    q = ctrl.scenario.q0.copy()
    q[3] = 50.0
    with pytest.raises(ap.MeasurementError) as err:
        ctrl.step(q, 0.0)
    e = err.value
    assert isinstance(e, ap.AmsipError)
    assert e.joint == ctrl.robot.model.names[4] and e.value == 50.0
    assert e.allowed == (float(ctrl.robot.lower[3]), float(ctrl.robot.upper[3]))
    assert "50" in str(e) and e.joint in str(e)
    assert ctrl.info is None  # nothing commanded; the clock did not tick
    ctrl.step(ctrl.scenario.q0, 0.0)  # the first period is still due at t0


def test_a_measurement_within_the_tolerance_is_accepted():
    ctrl = ap.Controller("straight", controller="none")
    ctrl.reset()
    q = ctrl.scenario.q0.copy()
    q[0] = ctrl.robot.upper[0] + L.MEASUREMENT_TOL * 0.99
    v = ctrl.step(q, 0.0)
    assert v[0] < 0  # driven back into the range


def test_without_limits_measurements_are_not_range_checked():
    ctrl = ap.Controller("straight", controller="none", limits="none")
    ctrl.reset()
    q = ctrl.scenario.q0.copy()
    q[3] = 5.0
    ctrl.step(q, 0.0)


# ----- a failing QP: counted, reported, the run goes on -------------------------------------
def test_a_failing_law_qp_is_reported_in_step_info_and_resolved(monkeypatch):
    """NEO's QP made to fail in every period: the run goes on, each period says "stopped" in
    StepInfo.degraded and run.resolved["law_qp"] counts them."""
    from amsip_pin.exceptions import SafetyError

    def fail(H, g, cons):
        raise SafetyError("no joint velocity (forced)")

    ctrl = ap.Controller("straight", controller="neo")
    monkeypatch.setattr(ctrl.law.qp, "solve", fail)
    monkeypatch.setattr(ctrl.law, "objective", _unconstrained_is_infeasible(ctrl.law.objective))
    ctrl.reset()
    for k in range(3):
        ctrl.step(ctrl.scenario.q0, k * ctrl.h)
        assert ctrl.info is not None and ctrl.info.degraded == "stopped"
    assert ctrl.counts()["law_qp"] == {"relaxed_periods": 0, "stopped_periods": 3}


def _unconstrained_is_infeasible(objective):
    """NEO solves only when its free minimiser breaks a constraint: ask for a fast motion."""

    def fast(period):
        H, g, cons = objective(period)
        return H, g - 1e3 * np.ones_like(g), cons

    return fast


def test_runs_report_the_law_qp_counts():
    run = ap.simulate("straight", controller="neo", duration_s=0.3)
    assert run.resolved["law_qp"] == {"relaxed_periods": 0, "stopped_periods": 0}


# ----- the task first: the redundant part yields --------------------------------------------
def test_null_share_is_the_largest_feasible_share():
    """alpha of `null_share` against its definition: v_t + alpha v_n within the limits, and
    any larger share (up to 1) leaves them."""
    from amsip_pin.control.limits import null_share

    rng = np.random.default_rng(2)
    v_max = rng.uniform(0.5, 2.0, 7)
    for _ in range(300):
        v_t = rng.uniform(-1, 1, 7) * v_max
        v_n = rng.normal(0, 3, 7)
        a = null_share(v_t, v_n, v_max)
        assert 0.0 <= a <= 1.0
        assert np.all(np.abs(v_t + a * v_n) <= v_max * (1 + 1e-12))
        if a < 1.0:
            assert np.any(np.abs(v_t + (a + 1e-9) * v_n) > v_max)


@pytest.mark.parametrize("controller", ["multi-preview", "gradient"])
def test_the_limits_cut_the_redundant_part_before_the_task(pa10, controller):
    """A null-space term far beyond v_max (K_v, k_g x 100): the command stays within the
    limits and the hand moves as the task part alone asks (J q' = J q'_t)."""
    gains = {"multi-preview": dict(K_v=200.0), "gradient": dict(gradient_gain=5000.0)}
    ctrl = ap.Controller("straight", controller=controller, **gains[controller])
    ctrl.reset()
    q = ctrl.scenario.q0.copy()
    bound = 0
    for k in range(12):
        v = ctrl.step(q, k * ctrl.h)
        held = ctrl.held
        v_t = held.parts(k * ctrl.h, q)[1]
        assert np.max(np.abs(v) / ctrl.limits.v_max) <= 1.0 + RATIO_TOL
        if ctrl.info.limited:
            bound += 1
            J = pa10.jacobian(q)
            np.testing.assert_allclose(J @ v, J @ v_t, atol=1e-9)
        q = q + ctrl.h * v
    assert bound > 0  # the limit did bind: the test checks something
