"""The whole-body safety layer (`BodyDampers` in `SafetyFilter.from_settings`): its rows, its
end-of-step check, self-collision, an obstacle beside the gripper, and every controller on
random scenes, judged by an independent coal model of the URDF (`wholebody_judge`)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from wholebody_judge import robot_judge, scene_obstacles

import amsip_pin as ap
from amsip_pin.avoidance.body import body_clearance, self_clearance
from amsip_pin.control import law_names
from amsip_pin.control.safety import (
    DAMPER_MARGIN,
    BodyDampers,
    SafetyFilter,
)

D_SAFE = 0.02
#: the target: the whole-body clearance never below min(d_safe, its value at t = 0) - 2 mm
SLACK_M = 0.002


def _filter(robot, scene, **kw):
    return SafetyFilter(robot, scene, BodyDampers(robot, scene, **kw))


def _drive(f, q, qdot, steps, h=0.03):
    """Hold q'_d (a function of q) through the filter for `steps` periods: (steps + 1, n)."""
    qs = [q]
    for _ in range(steps):
        q = q + h * f.solve(q, qdot(q))[0]
        qs.append(q)
    return np.array(qs)


def test_the_rows_are_the_active_pairs_damped_toward_d_safe(panda):
    scene = ap.Scene([ap.Sphere(center=(0.45, 0.1, 0.45), radius=0.08)])
    dampers = BodyDampers(panda, scene)
    q = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    state = dampers.measure(q)
    cons = dampers.constraints(state, q)
    body = dampers.body
    body.update(q)
    exact = body.all_distances()
    near = np.flatnonzero(exact < 0.15)
    assert set(state.active) <= set(near) and len(state.active) >= 3
    np.testing.assert_allclose(cons.clearance[state.active], exact[state.active], atol=1e-12)
    a = state.active
    np.testing.assert_allclose(cons.C[a], state.rows, atol=0)
    want = -1.0 * (exact[a] - D_SAFE - DAMPER_MARGIN) / (0.15 - D_SAFE - DAMPER_MARGIN)
    np.testing.assert_allclose(cons.l[a], want, rtol=1e-12)
    assert np.all(np.isneginf(np.delete(cons.l, a)))
    assert dampers.n_rows == body.n_pairs == 17 * 1 + 44


def test_the_step_check_holds_the_whole_body_at_d_safe(panda):
    """A step that swings the fingertips into a sphere ahead of them is cut until the exact
    whole-body distance at its end stays >= d_safe."""
    q = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    v = np.zeros(7)
    v[3] = -2.0  # the elbow at its velocity limit: the hand moves ~0.7 m/s
    model = panda.model.copy()
    finger = model.frames[panda.frame_id("panda_leftfinger")]
    tip = finger.placement * pin.SE3(np.eye(3), np.array([0.0, 0.01, 0.055]))
    fid = model.addFrame(pin.Frame("tip", finger.parentJoint, 0, tip, pin.FrameType.OP_FRAME))
    data = model.createData()
    J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
    u = J @ v / np.linalg.norm(J @ v)
    centre = data.oMf[fid].translation + (0.035 + 0.04) * u  # 35 mm ahead of the fingertip
    scene = ap.Scene([ap.Sphere(center=tuple(centre), radius=0.04)])
    d0 = body_clearance(panda, q, scene)
    assert 0.025 < d0 < 0.15
    dampers = BodyDampers(panda, scene)
    cons = dampers.constraints(dampers.measure(q), q)
    assert body_clearance(panda, q + 0.03 * v, scene) < D_SAFE
    w, cuts = dampers.check_step(q, v, cons)
    assert cuts > 0 and np.array_equal(w, v * 0.5**cuts)
    assert body_clearance(panda, q + 0.03 * w, scene) >= D_SAFE - 1e-7


def test_a_drive_into_self_collision_stops_outside_d_safe(panda):
    """Panda: a straight joint-space drive that folds the arm into itself (the plain drive
    reaches self-contact); through the filter the judge's self distance stays >= d_safe."""
    qa = np.array([-1.234, 0.743, 1.008, -2.426, -0.631, 1.625, 0.841])
    qb = np.array([2.478, 1.109, -0.421, -2.712, 0.155, 0.379, -0.023])
    line = qa + np.linspace(0, 1, 30)[:, None] * (qb - qa)
    assert self_clearance(panda, line).min() < 0  # the drive itself collides
    direction = (qb - qa) / np.abs(qb - qa).max()
    f = SafetyFilter.from_settings(ap.SimSettings(safety=True), panda, None)
    qs = _drive(f, qa, lambda q: 0.8 * direction, 150)
    judge = robot_judge("panda")
    d_judge = np.array([judge.self_distance(q) for q in qs[::3]])
    d0 = self_clearance(panda, qa)
    assert d_judge.min() >= min(D_SAFE, d0) - SLACK_M, d_judge.min()
    assert self_clearance(panda, qs).min() >= D_SAFE - 1e-6
    assert f.stats().min_self_clearance_m < 0.03  # it came close and was held there
    assert f.stats().min_clearance_m is None  # no obstacle pair


def _gripper_obstacle(sc):
    """A sphere beside the Panda's fingertips at mid-run of the plain pseudo-inverse, 10 cm
    and more from the tracked point's path."""
    free = ap.Scenario("free", sc.robot, ap.Scene([]), sc.path, sc.q0, sc.duration_s)
    run = ap.simulate(free, controller="none")
    robot = sc.robot
    data = robot.model.createData()
    k = len(run.q) // 2
    pin.framesForwardKinematics(robot.model, data, run.q[k])
    tip = data.oMf[robot.frame_id("panda_leftfinger")]
    centre = tip.act(np.array([0.0, 0.045, 0.045]))  # beside the left fingertip, outward
    sphere = ap.Sphere(center=tuple(centre), radius=0.025)
    gap = np.linalg.norm(run.r - centre, axis=1).min() - sphere.radius
    return ap.Scenario("gripper", robot, ap.Scene([sphere]), sc.path, sc.q0, sc.duration_s), gap


def test_an_obstacle_beside_the_gripper_is_avoided():
    sc, gap = _gripper_obstacle(ap.scenario("random", robot="panda", seed=0, index=2))
    assert gap > 0.08  # not on the tracked point's path
    plain = ap.simulate(sc, controller="none")
    assert plain.clearance.min() < 0  # the fingers run into it without the layer
    assert plain.dist.min() > 0.05  # and the link capsules never see it
    run = ap.simulate(sc, controller="none", safety=True)
    judge = robot_judge("panda")
    obstacles = scene_obstacles(sc.scene)
    d = np.array([judge.obstacle_distance(q, obstacles) for q in run.q[::2]])
    assert d.min() >= min(D_SAFE, run.clearance[0]) - SLACK_M, d.min()
    np.testing.assert_allclose(run.clearance[::2], d, atol=1e-3)  # run.clearance is exact


def test_the_stats_report_rows_and_pairs_per_period():
    sc = ap.scenario("random", robot="panda", seed=0, index=7)
    run = ap.simulate(sc, controller="none", safety=True, duration_s=0.6)
    st = run.resolved["safety"]
    assert st["pairs"] == 17 * len(sc.scene.primitives) + 44
    assert 0 < st["mean_rows"] <= st["max_rows"] <= st["pairs"]
    assert st["mean_rows"] <= st["mean_exact_pairs"] < st["pairs"]  # the broad phase culls
    assert st["min_clearance_m"] == pytest.approx(run.clearance.min(), abs=5e-3)


def _check_run(judge, sc, run, every=4):
    """The target on one run, by the judge: no contact, clearance >= min(d_safe, at t=0) - 2 mm,
    and run.clearance equal to the judge's to 1 mm (never above it)."""
    obstacles = scene_obstacles(sc.scene)
    steps = range(0, len(run.q), every)
    d = np.array([judge.obstacle_distance(run.q[k], obstacles) for k in steps])
    s = np.array([judge.self_distance(run.q[k]) for k in steps])
    floor = min(D_SAFE, d[0]) - SLACK_M
    assert d.min() >= floor and s.min() > 0, (d.min(), s.min())
    ours = run.clearance[::every]
    assert np.all(np.abs(ours - d) <= 1e-3) and np.all(ours <= d + 1e-9)
    return d.min()


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["pa10", "panda"])
def test_every_controller_keeps_the_whole_body_clear_on_random_scenes(robot, capsys):
    judge = robot_judge(robot)
    scenes = ap.random_scenes(3, robot=robot, seed=11)
    worst = {}
    for sc in scenes:
        for controller in law_names():
            if (controller.startswith("pink") or controller == "mink") and pytest.importorskip(
                "mink" if controller == "mink" else "pink"
            ) is None:
                continue
            kw = {"predictor": "kalman", "order": 1} if controller == "predictive" else {}
            run = ap.simulate(sc, controller=controller, safety=True, **kw)
            assert np.all(np.isfinite(run.q))
            d = _check_run(judge, sc, run)
            worst[controller] = min(worst.get(controller, np.inf), float(d))
    with capsys.disabled():
        print(f"\n{robot} worst whole-body clearance, safety on [mm]:",
              {c: round(d * 1e3, 2) for c, d in worst.items()})  # fmt: skip
