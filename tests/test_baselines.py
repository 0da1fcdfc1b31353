"""The baselines park, neo and pink, and every controller under the safety layer."""

from __future__ import annotations

import sys

import numpy as np
import pinocchio as pin
import pytest

import amsip_pin as ap
from amsip_pin.avoidance.scene import segment_point_distance
from amsip_pin.control import Period, law_class, law_names
from amsip_pin.kinematics.hessian import hand_jacobian6, manipulability_jacobian, position_hessian
from amsip_pin.kinematics.ik import HandKinematics

D_SAFE = 0.02


# ----- the manipulability Jacobian -------------------------------------------------------------


@pytest.mark.parametrize("robot_name", ["pa10", "panda", "planar4"])
def test_manipulability_jacobian_against_finite_differences(robot_name):
    robot = ap.load_robot(robot_name)
    rng = np.random.default_rng(11)
    Q = robot.random_q(rng, 8, margin=0.2)
    J_m = manipulability_jacobian(robot, Q)
    assert J_m.shape == Q.shape
    np.testing.assert_array_equal(manipulability_jacobian(robot, Q[3]), J_m[3])
    eps = 1e-6
    for q, g in zip(Q, J_m, strict=True):
        E = np.eye(robot.nq) * eps
        plus = [pin.integrate(robot.model, q, e) for e in E]
        minus = [pin.integrate(robot.model, q, -e) for e in E]
        fd = ap.manipulability(robot, np.array(plus)) - ap.manipulability(robot, np.array(minus))
        np.testing.assert_allclose(g, fd / (2 * eps), atol=1e-6)


def test_position_hessian_against_finite_differences_of_the_jacobian():
    robot = ap.load_robot("panda")
    q = robot.random_q(np.random.default_rng(2), margin=0.2)
    H = position_hessian(hand_jacobian6(robot, q))
    eps = 1e-6
    for i in range(robot.nq):
        e = np.zeros(robot.nq)
        e[i] = eps
        Jp = hand_jacobian6(robot, pin.integrate(robot.model, q, e))[:3]
        Jm = hand_jacobian6(robot, pin.integrate(robot.model, q, -e))[:3]
        np.testing.assert_allclose(H[i], (Jp - Jm) / (2 * eps), atol=1e-7)


# ----- park and neo ------------------------------------------------------------------------------


def _period(robot, q, path, t=0.0):
    return Period(t, q, path, HandKinematics(robot))


def _settings(controller, **kw):
    return ap.SimSettings(controller=controller, **kw)


def test_park_is_the_manipulability_gradient_in_the_null_space():
    sc = ap.scenario("straight")
    robot, s = sc.robot, _settings("park", manipulability_gain=3.0)
    law = law_class("park").from_settings(s, robot, sc.scene)
    q = sc.q0 + 0.05
    l = law.redundant_term(_period(robot, q, sc.path))
    np.testing.assert_allclose(l, 3.0 * manipulability_jacobian(robot, q))
    plain = ap.simulate(sc, controller="none", duration_s=3.0)
    park = ap.simulate(sc, controller="park", duration_s=3.0)
    m = [ap.manipulability(robot, r.q).mean() for r in (plain, park)]
    assert m[1] > m[0] * 1.02
    assert np.abs(park.r - park.r_d).max() < 1e-3


def test_neo_without_active_dampers_is_park_in_the_null_space():
    """NEO's unconstrained optimum: null-space part exactly k_m N J_m, the hand task to 1e-3."""
    robot = ap.load_robot("pa10")
    far = ap.Scene([ap.Sphere(center=(3.0, 3.0, 3.0), radius=0.1)])
    s = _settings("neo", manipulability_gain=4.0)
    neo = law_class("neo").from_settings(s, robot, far)
    rng, checked = np.random.default_rng(4), 0
    for _ in range(20):
        q = robot.random_q(rng, margin=0.6)
        r_d, rdot_d = robot.hand_position(q) + 0.001, np.array([0.05, 0.0, -0.02])
        v = neo.velocity(_period(robot, q, lambda t, r_d=r_d, rdot_d=rdot_d: (r_d, rdot_d)))
        J = robot.jacobian(q)
        N = np.eye(7) - np.linalg.pinv(J) @ J
        if np.abs(v).max() >= 0.99 or np.linalg.svd(J, compute_uv=False)[-1] < 0.2:
            continue  # at a velocity limit (the box acts) or near a singularity (slack grows)
        checked += 1
        np.testing.assert_allclose(N @ v, 4.0 * N @ manipulability_jacobian(robot, q), atol=1e-9)
        nu = rdot_d + s.K_p * 0.001
        np.testing.assert_allclose(J @ v, nu, atol=1e-3)  # the slack's O(1/w) yield
    assert checked >= 3


def test_neo_keeps_d_safe_by_itself():
    """NEO's dampers are the safety layer's: the whole body (the URDF's collision geometry)
    stays d_safe from the scene, judged by the run's own coal clearance."""
    run = ap.simulate("straight", controller="neo")
    none = ap.simulate("straight", controller="none")
    assert none.clearance.min() < D_SAFE  # the plain pseudo-inverse comes closer
    assert run.clearance.min() >= D_SAFE - 1e-5
    assert run.self_clearance.min() > 0.0
    # the hand yields through the slack only where the dampers bind (whole body: bulkier
    # than the link capsules): a few millimetres, not a drift
    assert np.abs(run.r - run.r_d).max() < 5e-3


def test_velocity_laws_hold_one_velocity_and_read_no_plan():
    s = _settings("neo")
    sc = ap.scenario("straight")
    neo = law_class("neo").from_settings(s, sc.robot, sc.scene)
    assert not hasattr(neo, "redundant_term") and not (neo.uses_plan or neo.uses_prediction)
    held = neo.command(_period(sc.robot, sc.q0, sc.path))
    v = held(0.0, sc.q0)
    np.testing.assert_array_equal(held(0.015, sc.q0 + 0.01), v)  # held over the step


# ----- a QP without a solution degrades, it does not abort the run -------------------------------


def _conflicting(cons):
    """Rows that ask every joint sum for 100 rad/s (beyond any velocity limit): infeasible;
    relaxed to l <= 0 they are C q' >= 0, feasible."""
    return cons._replace(C=np.ones_like(cons.C), l=np.full_like(cons.l, 100.0))


def _neo(sc):
    s = _settings("neo")
    return law_class("neo").from_settings(s, sc.robot, sc.scene)


def test_neo_relaxes_an_infeasible_qp_then_stops(monkeypatch):
    from amsip_pin.control.qp import relaxed
    from amsip_pin.exceptions import SafetyError

    sc = ap.scenario("straight")
    neo = _neo(sc)
    seen = []
    real = neo.dampers.constraints

    def conflicting(state, q):
        seen.append(_conflicting(real(state, q)))
        return seen[-1]

    monkeypatch.setattr(neo.dampers, "constraints", conflicting)
    assert neo.degraded is None and neo.qp_stats() == {"relaxed_periods": 0, "stopped_periods": 0}
    v = neo.velocity(
        _period(sc.robot, sc.q0, sc.path, 0.0)
    )  # proxsuite finds no solution, the relaxed QP does
    assert neo.degraded == "relaxed"
    assert not seen[-1].satisfied_by(v, tol=1e-6) and relaxed(seen[-1]).satisfied_by(v, 1e-6)

    def fail(H, g, cons):
        raise SafetyError("no joint velocity")

    monkeypatch.setattr(neo.qp, "solve", fail)
    v = neo.velocity(_period(sc.robot, sc.q0, sc.path, 0.03))
    assert neo.degraded == "stopped"
    np.testing.assert_array_equal(v, np.clip(np.zeros(7), seen[-1].lb, seen[-1].ub))
    assert neo.qp_stats() == {"relaxed_periods": 1, "stopped_periods": 1}
    monkeypatch.undo()
    neo.velocity(_period(sc.robot, sc.q0, sc.path, 0.06))
    assert neo.degraded is None and neo.qp_stats()["relaxed_periods"] == 1
    neo.reset()
    assert neo.qp_stats() == {"relaxed_periods": 0, "stopped_periods": 0}


def test_laws_without_a_qp_never_degrade():
    sc = ap.scenario("straight")
    s = _settings("park")
    law = law_class("park").from_settings(s, sc.robot, sc.scene)
    law.redundant_term(_period(sc.robot, sc.q0, sc.path))
    assert law.degraded is None
    assert law.qp_stats() == {"relaxed_periods": 0, "stopped_periods": 0}


# ----- pink --------------------------------------------------------------------------------------


def test_pink_follows_the_path_and_keeps_d_safe():
    pytest.importorskip("pink")
    run = ap.simulate("straight", controller="pink", duration_s=6.0)
    assert run.dist.min() >= D_SAFE - 1e-4
    assert np.linalg.norm(run.r - run.r_d, axis=1).max() < 2e-3
    assert np.all(np.isfinite(run.v))


@pytest.mark.parametrize("controller", ["pink", "pink-capsules"])
def test_pink_relaxes_its_barriers_then_stops(monkeypatch, controller):
    """The whole-body barrier ("pink") and the capsules' degrade alike."""
    pytest.importorskip("pink")
    from pink.exceptions import NoSolutionFound

    from amsip_pin.control import pink_ik

    sc = ap.scenario("straight")
    s = _settings(controller)
    law = law_class(controller).from_settings(s, sc.robot, sc.scene)
    kind = pink_ik.BodyClearanceBarrier if controller == "pink" else pink_ik.LinkClearanceBarrier
    assert [type(b) for b in law.solver.barriers] == [kind]
    real, calls = pink_ik.pink.solve_ik, []

    def refuse(relaxed_too):
        def solve_ik(conf, tasks, dt, barriers, **kw):
            relaxed = all(isinstance(b, pink_ik.RelaxedBarrier) for b in barriers)
            calls.append(relaxed)
            if relaxed and not relaxed_too:
                return real(conf, tasks, dt, barriers=barriers, **kw)
            raise NoSolutionFound(None, None)

        return solve_ik

    monkeypatch.setattr(pink_ik.pink, "solve_ik", refuse(relaxed_too=False))
    law.reset()
    q = sc.q0 + 0.01
    v = law.velocity(_period(sc.robot, q, sc.path, 0.0))
    assert calls == [False, True] and law.degraded == "relaxed"
    assert np.all(np.isfinite(v)) and np.abs(v).max() > 0
    # the relaxed barrier: h = max(d - d_safe, 0), the rows unchanged
    conf = law.solver.configuration(q)
    barrier, loose = law.solver.barriers[0], law.solver.relaxed_barriers[0]
    h = barrier.compute_barrier(conf)
    np.testing.assert_array_equal(loose.compute_barrier(conf), np.maximum(h, 0.0))
    np.testing.assert_array_equal(loose.compute_jacobian(conf), barrier.compute_jacobian(conf))
    monkeypatch.setattr(pink_ik.pink, "solve_ik", refuse(relaxed_too=True))
    v = law.velocity(_period(sc.robot, q, sc.path, 0.03))
    lb, ub = law.solver.joints.box(q)
    assert law.degraded == "stopped"
    np.testing.assert_array_equal(v, np.clip(np.zeros(7), lb, ub))
    assert law.qp_stats() == {"relaxed_periods": 1, "stopped_periods": 1}
    assert law.solver.failures == 2
    monkeypatch.undo()
    law.velocity(_period(sc.robot, q, sc.path, 0.06))
    assert law.degraded is None
    law.reset()
    assert law.qp_stats() == {"relaxed_periods": 0, "stopped_periods": 0}


def test_pink_missing_is_a_clear_setting_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "pink", None)  # import pink -> ImportError
    with pytest.raises(ap.SettingError, match=r"pip install amsip_pin\[pink\]") as exc:
        ap.SimSettings(controller="pink")
    assert exc.value.name == "controller"
    ap.SimSettings(controller="neo")  # the others are unaffected


# ----- the independent check ---------------------------------------------------------------------


def swept_obstacle(sc: ap.Scenario, radius: float = 0.05, clear_of_start: float = 0.16):
    """A sphere centred on a link's axis where the plain pseudo-inverse moves it, at least
    `clear_of_start` [m] from the arm's capsules at the start (so every law starts safe)."""
    run = ap.simulate(sc, controller="none")
    kin = sc.robot.kinematics(run.q)
    radii = np.array([s.radius for s in sc.robot.segments])
    a0, b0 = kin.seg_a[0], kin.seg_b[0]
    for k in range(len(run.q) // 2, len(run.q)):  # from mid-run on, the first place that fits
        for i in range(sc.robot.n_links):
            for s in (0.5, 0.7, 0.9):
                c = kin.seg_a[k, i] + s * (kin.seg_b[k, i] - kin.seg_a[k, i])
                gap = np.min(segment_point_distance(a0, b0, c[None]) - radii) - radius
                hand_gap = np.min(np.linalg.norm(run.r_d - c, axis=1)) - radius
                if gap > clear_of_start and hand_gap > 0.06:
                    return ap.Sphere(center=tuple(c), radius=radius)
    raise AssertionError("no place for the obstacle")


@pytest.mark.slow
def test_every_controller_keeps_d_safe_where_none_collides(capsys):
    sc = ap.scenario("straight")
    sphere = swept_obstacle(sc)
    scene = ap.Scene([*sc.scene.primitives, sphere], rho=sc.scene.rho)
    check = ap.Scenario("swept", sc.robot, scene, sc.path, sc.q0, sc.duration_s)
    assert ap.simulate(check, controller="none").dist.min() == 0.0  # "none" collides
    worst = {}
    for controller in law_names():
        if (controller.startswith("pink") or controller == "mink") and pytest.importorskip(
            "mink" if controller == "mink" else "pink"
        ) is None:
            continue
        run = ap.simulate(check, controller=controller, safety=True)
        assert np.all(np.isfinite(run.q))
        worst[controller] = float(run.dist.min())
        # the layer keeps the whole body (the URDF's collision geometry), link capsules too
        assert run.clearance.min() >= min(D_SAFE, run.clearance[0]) - 0.002
    with capsys.disabled():
        print("\nworst clearance with safety=True [mm]:",
              {c: round(d * 1000, 3) for c, d in worst.items()})  # fmt: skip
    assert min(worst.values()) >= D_SAFE - 1e-5, worst
    assert set(worst) == set(law_names())


@pytest.mark.parametrize("controller", ["pink", "pink-capsules", "mink"])
def test_the_ik_peers_keep_the_joint_dampers_box(controller):
    """pink's and mink's commands stay within the package's joint-damper box (`JointDampers`:
    slowed from 0.3 rad before a limit, stopped 0.05 rad before it), so the controller's
    joint limits never rescale them after their collision constraints held (tolerance: the
    QP solvers' 1e-9 absolute accuracy)."""
    pytest.importorskip("mink" if controller == "mink" else "pink")
    from amsip_pin.control.dampers import JointDampers

    sc = ap.scenario("straight")
    robot = sc.robot
    law = law_class(controller).from_settings(_settings(controller), robot, sc.scene)
    law.reset()
    q = sc.q0.copy()
    q[1] = robot.upper[1] - 0.1  # inside the damper band of joint 2
    lb, ub = JointDampers(robot, 0.03).box(q)
    assert ub[1] < 0.5 * robot.model.velocityLimit[1]  # the band binds
    v = law.velocity(_period(robot, q, sc.path))
    assert np.all(v >= lb - 1e-8) and np.all(v <= ub + 1e-8)


def test_the_joint_damper_limits_are_the_box():
    """G dq <= h of the pink and mink limits is lb <= dq / dt <= ub of `JointDampers.box`."""
    pytest.importorskip("mink")
    pytest.importorskip("pink")
    from amsip_pin.control.dampers import JointDampers
    from amsip_pin.control.mink_ik import JointDamperLimit as MinkLimit
    from amsip_pin.control.pink_ik import JointDamperLimit as PinkLimit

    sc = ap.scenario("straight")
    robot = sc.robot
    joints = JointDampers(robot, 0.03)
    q = sc.q0.copy()
    q[1] = robot.upper[1] - 0.1
    lb, ub = joints.box(q)

    class Conf:
        pass

    conf = Conf()
    conf.q = q
    n, dt = robot.nq, 0.03
    for G, h in (
        PinkLimit(joints).compute_qp_inequalities(conf, dt),
        MinkLimit(joints, np.arange(n), np.arange(n), n).compute_qp_inequalities(conf, dt),
    ):
        np.testing.assert_array_equal(G, np.vstack([np.eye(n), -np.eye(n)]))
        np.testing.assert_allclose(h, np.concatenate([ub, -lb]) * dt, rtol=1e-15)
