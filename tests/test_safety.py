"""The safety layer: witness distances and their rates, the dampers, the QP, whole runs."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import amsip_pin as ap
from amsip_pin.avoidance.scene import primitive_distance
from amsip_pin.avoidance.witness import Witness, WitnessKernel, closest_points
from amsip_pin.control.safety import (
    JOINT_SAFE_RAD,
    ArmKinematics,
    Dampers,
    SafetyFilter,
)

D_SAFE = 0.02


def _scene():
    return ap.Scene(
        [
            ap.Box(
                center=(0.5, 0.1, 0.3),
                size=(0.2, 0.3, 0.4),
                rotation=pin.exp3(np.array([0.2, 0.1, 0.3])),
            ),
            ap.Sphere(center=(0.2, -0.3, 0.7), radius=0.08),
            ap.Capsule(a=(-0.3, 0.3, 0.2), b=(-0.2, 0.4, 0.9), radius=0.05),
        ]
    )


# ----- witness points --------------------------------------------------------------------------


def test_witness_distances_equal_the_scene_closed_forms_outside():
    rng = np.random.default_rng(0)
    scene = _scene()
    a, b = rng.uniform(-1, 1, (400, 3)), rng.uniform(-1, 1, (400, 3))
    w = closest_points(scene, a, b)
    for j, prim in enumerate(scene.primitives):
        ref = primitive_distance(prim, a, b)
        out = ref > 0
        np.testing.assert_allclose(w.d[out, j], ref[out], atol=1e-12)
        assert np.all(w.d[~out, j] <= 1e-12)  # signed: inside is <= 0
        gap = np.linalg.norm(w.p_segment[out, j] - w.p_primitive[out, j], axis=-1)
        np.testing.assert_allclose(gap, w.d[out, j], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(w.n, axis=-1), 1.0, atol=1e-12)


def test_compiled_witnesses_equal_the_numpy_path():
    rng = np.random.default_rng(7)
    scene = ap.Scene([*_scene().primitives, ap.Capsule(a=(0.1, 0, 0), b=(0.1, 0, 0), radius=0.1)])
    a, b = rng.uniform(-1, 1, (300, 3)), rng.uniform(-1, 1, (300, 3))
    b[:5] = a[:5]  # point segments
    fast, ref = WitnessKernel(scene)(a, b), closest_points(scene, a, b)
    assert WitnessKernel(scene).backend == "numba"
    for name in Witness._fields:
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), atol=1e-12)
    np.testing.assert_array_equal(WitnessKernel(scene, "numpy")(a, b).d, ref.d)
    with pytest.raises(ap.SettingError, match=r"auto \| numba \| numpy"):
        WitnessKernel(scene, "fortran")


@pytest.mark.parametrize("robot_name", ["pa10", "panda"])
def test_damper_rows_are_the_clearance_rates(robot_name):
    """n^T J_w q' against finite differences of the exact clearances along q' (pin.integrate)."""
    robot = ap.load_robot(robot_name)
    dampers = Dampers(robot, _scene())
    kin = ArmKinematics(robot)
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(20):
        q = robot.random_q(rng, margin=0.3)
        C, _, d = dampers.rows(kin(q))
        v = rng.normal(size=robot.nq)
        eps = 1e-6
        dp = dampers.clearances(*kin.segments(pin.integrate(robot.model, q, eps * v)))
        dm = dampers.clearances(*kin.segments(pin.integrate(robot.model, q, -eps * v)))
        fd = (dp - dm) / (2 * eps)
        ok = d > 1e-3  # away from contact, where the witnesses are unique
        np.testing.assert_allclose(C[ok] @ v, fd[ok], atol=1e-6)
        checked += int(ok.sum())
    assert checked > 50


# ----- the QP ------------------------------------------------------------------------------------


def _filter(robot, scene, **kw):
    return SafetyFilter(robot, scene, Dampers(robot, scene, **kw))


def test_without_an_active_damper_the_law_passes_unchanged():
    robot = ap.load_robot("pa10")
    far = ap.Scene([ap.Sphere(center=(3.0, 3.0, 3.0), radius=0.1)])
    f = _filter(robot, far)
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = robot.random_q(rng, margin=0.4)
        qdot = rng.uniform(-0.5, 0.5, robot.nq)
        v, cons = f.solve(q, qdot)
        assert not cons.active().any()
        assert np.array_equal(v, qdot)
        # and the solver itself, with every damper row inactive, returns the law (1e-9)
        H = f.hessian(robot.jacobian(q))
        np.testing.assert_allclose(f.qp.solve(H, -H @ qdot, cons), qdot, atol=1e-9)


def test_the_qp_meets_its_constraints_and_keeps_the_hand_when_it_can():
    robot = ap.load_robot("pa10")
    sc = ap.scenario("straight")
    f = _filter(robot, sc.scene)
    q = sc.q0
    J = robot.jacobian(q)
    N = np.eye(robot.nq) - np.linalg.pinv(J) @ J
    qdot = N @ np.array([0.0, 3.0, 0.0, -3.0, 0.0, 0.0, 0.0])
    qdot *= 3.0 / np.abs(qdot).max()  # a self-motion beyond the velocity limits, hand still
    v, cons = f.solve(q, qdot)
    assert cons.satisfied_by(v, tol=1e-7)
    assert not cons.satisfied_by(qdot)  # the law broke a constraint (the velocity limits)
    assert np.linalg.norm(J @ v) < 1e-3 * np.linalg.norm(qdot)  # the hand barely moves


def test_the_step_check_shortens_a_step_that_would_cross_d_safe():
    robot = ap.load_robot("planar4")
    q = np.array([0.0, 0.4, 0.3, 0.2])
    kin = ArmKinematics(robot)
    a, b = kin.segments(q)
    centre = 0.5 * (a[1] + b[1]) + np.array([0.0, 0.02 + 0.05 + 0.03, 0.0])  # 30 mm off
    dampers = Dampers(robot, ap.Scene([ap.Sphere(center=tuple(centre), radius=0.05)]))
    cons = dampers.constraints(kin(q), q)
    v = np.array([3.0, 0.0, 0.0, 0.0])  # would swing link 2 through the sphere in one step
    assert dampers.clearances(*kin.segments(q + 0.03 * v)).min() < D_SAFE
    w, cuts = dampers.checked_step(kin, q, v, cons)
    assert cuts > 0 and np.all(w == v * 0.5**cuts)
    assert dampers.clearances(*kin.segments(q + 0.03 * w)).min() >= D_SAFE


def test_a_qp_without_a_solution_is_a_clear_error():
    robot = ap.load_robot("planar4")
    f = _filter(robot, ap.Scene([ap.Sphere(center=(0.3, 0.3, 0.0), radius=0.05)]))
    q = np.array([0.0, 0.4, 0.3, 0.2])
    cons = f.dampers.constraints(f.dampers.measure(q), q)
    bad = cons._replace(C=np.ones_like(cons.C), l=np.full_like(cons.l, 100.0))  # > 4 v_max
    with pytest.raises(ap.SafetyError, match="no joint velocity"):
        f.qp.solve(np.eye(4), np.zeros(4), bad)


def test_a_qp_without_a_solution_is_relaxed_then_the_arm_stops(monkeypatch):
    """The filter degrades (no approach, then q' = 0 in the box) and counts each period."""
    from amsip_pin.control.safety import relaxed

    robot = ap.load_robot("planar4")
    f = _filter(robot, ap.Scene([ap.Sphere(center=(0.3, 0.3, 0.0), radius=0.05)]))
    q, qdot = np.array([0.0, 0.4, 0.3, 0.2]), np.array([0.5, -0.5, 0.5, -0.5])
    real = f.dampers.constraints
    monkeypatch.setattr(
        f.dampers,
        "constraints",
        lambda state, q: real(state, q)._replace(
            C=np.ones((f.dampers.n_rows, 4)), l=np.full(f.dampers.n_rows, 100.0)
        ),
    )
    v, cons = f.solve(q, qdot)
    assert f.last_degraded == "relaxed"
    assert not cons.satisfied_by(v) and relaxed(cons).satisfied_by(v, tol=1e-7)

    def fail(H, g, cons):
        raise ap.SafetyError("no joint velocity")

    monkeypatch.setattr(f.qp, "solve", fail)
    v, cons = f.solve(q, qdot)
    assert f.last_degraded == "stopped"
    np.testing.assert_array_equal(v, np.clip(np.zeros(4), cons.lb, cons.ub))
    stats = f.stats()
    assert (stats.relaxed_periods, stats.stopped_periods, stats.qp_solves) == (1, 1, 2)
    monkeypatch.undo()
    f.solve(q, qdot)
    assert f.last_degraded is None
    f.reset()
    assert f.stats().stopped_periods == 0 and f.last_degraded is None


def _drive(robot, scene, q, qdot, steps, h=0.03, **kw):
    """Hold q'_d (a function of q) through the filter for `steps` periods."""
    f = _filter(robot, scene, h_s=h, **kw)
    qs = [q]
    for _ in range(steps):
        q = q + h * f.solve(q, qdot(q))[0]
        qs.append(q)
    return np.array(qs), f


def test_a_link_driven_straight_at_an_obstacle_stops_outside_d_safe():
    """planar4: the first joint turns the whole arm into a sphere beside link 2."""
    robot = ap.load_robot("planar4")
    q0 = np.array([0.0, 0.4, 0.3, 0.2])
    kin = robot.kinematics(q0)
    p = 0.5 * (kin.seg_a[0, 1] + kin.seg_b[0, 1])  # mid link 2
    c, s = np.cos(0.8), np.sin(0.8)
    centre = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ p  # where it is after 0.8 rad
    scene = ap.Scene([ap.Sphere(center=tuple(centre), radius=0.05)])
    unsafe = [ap.link_distances(robot, q0 + np.array([a, 0, 0, 0]), scene) for a in (0.0, 1.0)]
    assert unsafe[0].min() > 0.15 and unsafe[1].min() == 0.0  # the turn hits it
    qs, f = _drive(robot, scene, q0, lambda q: np.array([1.0, 0, 0, 0]), 120)
    d = ap.link_distances(robot, qs, scene).min(axis=1)
    assert d.min() >= D_SAFE - 1e-5, d.min()
    assert d[-1] < 0.03 and abs(d[-1] - d[-2]) < 1e-4  # it came close and stopped there
    assert np.all(np.isfinite(qs))


def test_joint_limits_are_never_exceeded():
    rng = np.random.default_rng(5)
    for name in ("pa10", "panda"):
        robot = ap.load_robot(name)
        push = rng.choice([-1.0, 1.0], robot.nq) * 5.0  # far beyond the velocity limits
        qs, _ = _drive(robot, None, robot.random_q(rng, margin=0.5), lambda q, p=push: p, 400)
        assert np.all(qs >= robot.lower + JOINT_SAFE_RAD - 1e-9)
        assert np.all(qs <= robot.upper - JOINT_SAFE_RAD + 1e-9)
        near = np.minimum(qs[-1] - robot.lower, robot.upper - qs[-1])
        # most joints went to their limit (the hand task's weight holds some back)
        assert np.sum(near < JOINT_SAFE_RAD + 0.01) >= robot.nq // 2


# ----- whole runs ------------------------------------------------------------------------------


def _through_obstacle_scenario():
    """`straight` with a sphere on the hand's path: the forearm follows the hand into it."""
    sc = ap.scenario("straight")
    sphere = ap.Sphere(center=(0.40, 0.05, 0.56), radius=0.05)
    scene = ap.Scene([*sc.scene.primitives, sphere], rho=sc.scene.rho)
    return ap.Scenario("through", sc.robot, scene, sc.path, sc.q0, sc.duration_s)


def test_a_hand_path_through_an_obstacle_makes_the_hand_yield():
    sc = _through_obstacle_scenario()
    free = ap.simulate(sc, controller="none", duration_s=9.0)
    assert free.dist.min() == 0.0  # without safety the arm runs into it
    run = ap.simulate(sc, controller="none", safety=True, duration_s=9.0)
    assert np.all(np.isfinite(run.q)) and np.all(np.isfinite(run.v))
    assert run.dist.min() >= D_SAFE - 1e-4
    err = np.linalg.norm(run.r - run.r_d, axis=1)
    assert err.max() > 0.01  # the hand yielded
    assert run.resolved["safety"]["max_hand_slack_m_s"] > 0.0


def test_safety_false_is_the_plain_run_and_safety_true_records_its_stats():
    sc = ap.scenario("straight")
    plain = ap.simulate(sc, controller="none", duration_s=0.3)
    off = ap.simulate(sc, controller="none", duration_s=0.3, safety=False, d_safe=0.03)
    assert np.array_equal(plain.q, off.q) and "safety" not in off.resolved
    on = ap.simulate(sc, controller="none", duration_s=0.3, safety=True)
    stats = on.resolved["safety"]
    assert stats["periods"] == 11 and stats["min_clearance_m"] > 0
    sc_empty = ap.Scenario("empty", sc.robot, ap.Scene([]), sc.path, sc.q0, 0.3)
    empty = ap.simulate(sc_empty, controller="none", safety=True)
    assert empty.resolved["safety"]["min_clearance_m"] is None  # JSON-safe, no pair
    assert np.linalg.norm(empty.r - empty.r_d, axis=1).max() < 1e-4  # nothing to avoid


# ----- settings ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(d_safe=0.15, d_influence=0.15), "d_safe"),
        (dict(d_safe=0.2), "d_safe"),
        (dict(d_safe=-0.01), "d_safe"),
        (dict(d_influence=-0.1), "d_influence"),
        (dict(d_influence=0.0), "d_influence"),
        (dict(damper_gain=0.0), "damper_gain"),
        (dict(damper_gain=-1.0), "damper_gain"),
        (dict(safety=True, damper_gain=10.0), "damper_gain"),
        (dict(controller="neo", damper_gain=10.0), "damper_gain"),
        (dict(safety="yes"), "safety"),
        (dict(manipulability_gain=-1.0), "manipulability_gain"),
        (dict(controller="nope"), "controller"),
    ],
)
def test_bad_safety_settings_are_setting_errors(kw, name):
    with pytest.raises(ap.SettingError) as exc:
        ap.SimSettings(**kw)
    assert exc.value.name == name
    if name == "controller":
        assert all(c in str(exc.value) for c in ("neo", "park", "pink", "none", "gradient"))
    if name == "d_safe" and "d_influence" in kw:
        assert "d_safe < d_influence" in str(exc.value)


def test_the_step_rule_applies_only_where_dampers_run():
    ap.SimSettings(damper_gain=10.0)  # no safety layer, no damper: accepted
    s = ap.SimSettings(safety=True, damper_gain=4.0)  # 4 * 0.03 <= 0.13
    assert s.damper_gain == 4.0 and s.safety


def test_cli_flags_of_the_safety_settings():
    import argparse

    from amsip_pin.apps.cli import _add_simulate_flags, _settings_from_args

    p = argparse.ArgumentParser()
    _add_simulate_flags(p)
    args = p.parse_args(["--safety", "--d-safe", "0.03", "--d-influence", "0.2",
                         "--damper-gain", "0.5", "--controller", "neo"])  # fmt: skip
    s = _settings_from_args(args)
    assert (s.safety, s.d_safe, s.d_influence, s.damper_gain, s.controller) == (
        True, 0.03, 0.2, 0.5, "neo"
    )  # fmt: skip
