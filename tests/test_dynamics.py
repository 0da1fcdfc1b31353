"""The dynamic plant: Pinocchio's ABA under a computed-torque servo (issue 10)."""

from __future__ import annotations

import re
import types

import numpy as np
import pinocchio as pin
import pytest

import amsip_pin as ap
from amsip_pin.kinematics.robot import planar_urdf
from amsip_pin.sim.dynamics import DynamicPlant


def _energy(model, data, q, v) -> float:
    return pin.computeKineticEnergy(model, data, q, v) + pin.computePotentialEnergy(model, data, q)


@pytest.mark.parametrize("name", ["pa10", "panda"])
def test_aba_agrees_with_crba_and_rnea(name):
    robot = ap.load_robot(name)
    m, d = robot.model, robot.model.createData()
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = robot.random_q(rng)
        v, tau = rng.normal(size=m.nv), rng.normal(scale=5.0, size=m.nv)
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        nle = pin.rnea(m, d, q, v, np.zeros(m.nv))  # C(q, v) v + g(q)
        a_ref = np.linalg.solve(M, tau - nle)
        np.testing.assert_allclose(pin.aba(m, d, q, v, tau), a_ref, atol=1e-10)


def test_free_motion_conserves_energy():
    """Zero torque, no damping (the PA10's URDF has none): 2 s at the 1 kHz servo rate."""
    robot = ap.load_robot("pa10")
    plant = DynamicPlant(robot, 0.03)
    m, d = robot.model, robot.model.createData()
    q, v = np.array([0.3, 0.9, -0.4, 1.2, 0.5, -0.7, 0.2]), np.full(7, 0.5)
    e0 = _energy(m, d, q, v)
    zero = np.zeros(7)
    drift = 0.0
    for _ in range(2000):
        q, v = plant.integrate(q, v, zero)
        drift = max(drift, abs(_energy(m, d, q, v) - e0) / abs(e0))
    assert drift <= 1e-6


def _hold(t, q):
    return np.zeros_like(q)


def test_gravity_compensation_holds_a_pose():
    robot = ap.load_robot("panda")  # gravity loads every pitch joint of the Panda
    plant = DynamicPlant(robot, 0.03)
    q0 = np.array([0.2, -0.6, 0.1, -2.0, 0.1, 1.5, 0.4])
    state = plant.initial(q0)
    assert (
        np.abs(pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q0)).max() > 1
    )
    for k in range(int(5.0 / 0.03)):
        state, _ = plant.step(k * 0.03, state, _hold)
    assert np.abs(state.q - q0).max() <= 1e-6
    # the torque at rest is the generalized gravity (plus nothing else)
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), state.q)
    np.testing.assert_allclose(plant.tau, g, atol=1e-6)


@pytest.mark.parametrize("bandwidth_hz", [2.0, 5.0, 20.0])
def test_servo_step_response_matches_its_bandwidth(bandwidth_hz):
    """Critically damped at w = 2 pi f: the 10-90 % rise time is 3.358 / w."""
    robot = ap.load_robot("pa10")
    plant = DynamicPlant(robot, 0.001, bandwidth_hz, 1000.0)  # one servo step per period
    q0 = np.array([0.0, 0.8, 0.0, 1.2, 0.0, 0.6, 0.0])
    state = plant.initial(q0)
    plant.q_ref = q0 + np.eye(7)[1] * 0.001  # a 1 mrad step of joint 2 (unsaturated)
    x = []
    for k in range(3000):
        state, _ = plant.step(k * 0.001, state, _hold)
        x.append((state.q[1] - q0[1]) / 0.001)
    x = np.array(x)
    t = (np.arange(x.size) + 1) * 0.001
    rise = t[np.argmax(x >= 0.9)] - t[np.argmax(x >= 0.1)]
    assert rise == pytest.approx(3.3579 / (2 * np.pi * bandwidth_hz), rel=0.10)
    assert x.max() < 1.0 + 1e-3  # critically damped: no overshoot
    assert plant.saturated_steps == 0


def test_a_stiff_servo_converges_to_the_kinematic_run():
    kw = dict(controller="predictive", order=1, duration_s=3.0)
    kin = ap.simulate("straight", **kw)
    dyn = ap.simulate("straight", plant="dynamic", servo_bandwidth_hz=50.0, **kw)
    assert np.linalg.norm(dyn.r - kin.r, axis=1).max() < 1e-3


def test_torques_stay_within_the_effort_limits_and_q_and_v_agree():
    run = ap.simulate("straight", controller="multi-preview", plant="dynamic", duration_s=3.0)
    effort = ap.load_robot("pa10").model.effortLimit
    assert run.tau is not None and np.all(np.abs(run.tau) <= effort)
    assert run.resolved["servo_steps"] == 30 * (len(run.t) - 1)
    # q and v: between control instants the trapezoid rule of v gives the change of q, to
    # h^2/12 max|third derivative of q|. Under the plain pseudo-inverse the command is
    # smooth, and after the start-up (0.6 s, the servo catching the first command) that
    # bound is ~1e-4 rad/s.
    smooth = ap.simulate("straight", controller="none", plant="dynamic", duration_s=4.0)
    h = smooth.settings["h_s"]
    fd = np.diff(smooth.q, axis=0) / h
    np.testing.assert_allclose(fd[20:], 0.5 * (smooth.v[1:] + smooth.v[:-1])[20:], atol=2e-4)
    assert np.abs(smooth.v).max() > 0.05  # the arm moves


def test_saturated_servo_steps_are_counted_and_the_torque_clipped():
    robot = ap.load_robot("pa10")
    weak = pin.Model(robot.model)
    weak.effortLimit = np.full(7, 2.0)
    plant = DynamicPlant(types.SimpleNamespace(model=weak, name="weak pa10"), 0.03)  # type: ignore[arg-type]
    state = plant.initial(np.array([0.0, 0.8, 0.0, 1.2, 0.0, 0.6, 0.0]))
    for k in range(20):
        state, _ = plant.step(k * 0.03, state, lambda t, q: np.full(7, 0.8))
        assert np.all(np.abs(plant.tau) <= 2.0)
    assert plant.saturated_steps > 0


def test_the_kinematic_plant_records_the_command_and_no_torque(tmp_path):
    run = ap.simulate("planar", controller="none", duration_s=0.3)
    assert run.tau is None and run.v is not None
    dyn = ap.simulate("planar", controller="none", duration_s=0.3, plant="dynamic")
    back = ap.load_run(dyn.save(tmp_path / "d.npz"))
    np.testing.assert_array_equal(back.tau, dyn.tau)
    assert back.resolved["saturated_servo_steps"] == dyn.resolved["saturated_servo_steps"]


def test_a_dynamic_run_replays_as_html(tmp_path):
    from amsip_pin.apps import viz

    run = ap.simulate("planar", controller="multi-preview", duration_s=0.6, plant="dynamic")
    path = viz.export_html(run, tmp_path / "replay.html")
    assert path.stat().st_size > 10_000


@pytest.mark.parametrize("kw, name", [
    (dict(plant="hydraulic"), "plant"),
    (dict(plant="dynamic", servo_rate_hz=1010.0), "servo_rate_hz"),
    (dict(plant="dynamic", servo_bandwidth_hz=0.0), "servo_bandwidth_hz"),
    (dict(servo_bandwidth_hz=-1.0), "servo_bandwidth_hz"),
])  # fmt: skip
def test_bad_plant_settings_name_the_problem(kw, name):
    with pytest.raises(ap.SettingError) as info:
        ap.SimSettings(**kw)
    assert info.value.name == name


def test_a_urdf_without_masses_is_refused_for_the_dynamic_plant_only(tmp_path):
    urdf = re.sub(r'<mass value="[^"]*"/>', '<mass value="0"/>', planar_urdf())
    path = tmp_path / "massless.urdf"
    path.write_text(urdf)
    robot = ap.load_robot(path, link_frames=["link1_tip", "link2_tip", "link3_tip"],
                          hand_frame="hand", task_axes=(0, 1))  # fmt: skip
    with pytest.raises(ap.RobotLoadError, match="no usable inertias"):
        DynamicPlant(robot, 0.03)
    base = ap.scenario("planar")
    sc = ap.Scenario("massless", robot, base.scene, base.path, base.q0, 0.3)
    assert ap.simulate(sc, controller="none").q.shape == (11, 4)  # kinematic still works
    with pytest.raises(ap.RobotLoadError):
        ap.simulate(sc, controller="none", plant="dynamic")


@pytest.mark.slow
def test_the_dynamics_study_writes_its_table_and_figures(tmp_path, monkeypatch):
    """The study on a reduced grid (one scenario, noise level, bandwidth pair and seed)."""
    import json

    import amsip_pin.apps.studies.dynamics as study

    monkeypatch.setattr(study, "SCENARIOS", ("straight",))
    monkeypatch.setattr(study, "NOISES", (0.03,))
    monkeypatch.setattr(study, "BANDWIDTHS_HZ", (2.0, 20.0))
    monkeypatch.setattr(study, "CONTROLLERS", study.CONTROLLERS[:2] + study.CONTROLLERS[-1:])
    result = study.study_dynamics(tmp_path, jobs=1, progress=False, seeds=(0,))
    assert len(result["rows"]) == 6
    for name in ("dynamics.md", "dynamics.json", "dynamics_link1.png"):
        assert (tmp_path / name).stat().st_size > 300
    rows = json.loads((tmp_path / "dynamics.json").read_text())["rows"]
    assert {r["servo_bandwidth_hz"] for r in rows} == {2.0, 20.0}
    assert all(0.0 <= r["oscillation_share"]["mean"] <= 1.0 for r in rows)


def test_overshoot_and_oscillation_measure_what_they_say():
    from amsip_pin.apps.studies.dynamics import dynamics_metrics

    run = ap.simulate("straight", controller="none", duration_s=3.0)
    lagging = type(run)(**{**{k: getattr(run, k) for k in run.arrays()},
                           "r": run.r_d - np.array([0.0, 0.002, 0.0]),  # 2 mm behind (+y path)
                           "settings": run.settings, "metadata": run.metadata})  # fmt: skip
    m = dynamics_metrics(lagging)
    assert m["overshoot_m"] == 0.0 and m["rms_hand_error_m"] == pytest.approx(0.002)
    t = run.t
    ringing = type(run)(**{**{k: getattr(run, k) for k in run.arrays()},
                           "r": run.r_d + 1e-3 * np.sin(2 * np.pi * 5.0 * t)[:, None]
                           * np.array([0.0, 1.0, 0.0]),
                           "settings": run.settings, "metadata": run.metadata})  # fmt: skip
    m = dynamics_metrics(ringing)
    assert m["oscillation_share"] > 0.95 and m["overshoot_m"] == pytest.approx(1e-3, rel=0.05)
