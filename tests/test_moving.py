"""Obstacles that move (`ap.Moving`): the scene at t, every block reading it each period, the
safety layer's rows with the obstacle's velocity, and the run's record."""

from __future__ import annotations

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.avoidance.body import GJK_TOLERANCE, BodyDistances
from amsip_pin.control.dampers import STEP_TOL_M, BodyDampers
from amsip_pin.planning.evaluator import PopulationEvaluator

LINE = ap.LinePath((0.0, 0.0, 0.0), (0.0, -1.0, 0.0), 4.0)  # 0.25 m/s along -y


def _moving_straight(speed_scale: float = 1.0) -> ap.Scenario:
    """`straight` with a sphere crossing toward the forearm at 0.25 m/s (times the scale)."""
    sc0 = ap.scenario("straight")
    path = ap.LinePath((0.0, 0.0, 0.0), (0.0, -1.0, 0.0), 4.0 / speed_scale)
    sphere = ap.Moving(ap.Sphere((0.2, 0.6, 0.75), 0.06), path)
    scene = ap.Scene([*sc0.scene.primitives, sphere], sc0.scene.rho)
    return ap.make_scenario(sc0.robot, scene, sc0.path, 6.0, q0=sc0.q0, name="straight-moving",
                            check_path=False)  # fmt: skip


def test_a_moving_primitive_is_translated_by_its_paths_displacement():
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    prims = [
        ap.Sphere((0.1, 0.2, 0.3), 0.05),
        ap.Box((0.5, 0.0, 0.2), (0.1, 0.2, 0.3), R),
        ap.Capsule((0.0, 0.0, 0.0), (0.0, 0.0, 0.4), 0.02),
        ap.Cylinder((0.3, 0.3, 0.3), 0.04, 0.2, R),
    ]
    scene = ap.Scene([ap.Moving(p, LINE) for p in prims] + [ap.Sphere((1.0, 1.0, 1.0), 0.1)])
    assert scene.moving and len(scene.primitives) == 5 and scene.primitives[:4] == tuple(prims)
    at = scene.at(1.0)  # 1 s in: 0.25 m along -y
    d = np.array([0.0, -0.25, 0.0])
    np.testing.assert_allclose(at.primitives[0].center, np.add(prims[0].center, d), atol=1e-15)
    np.testing.assert_allclose(at.primitives[1].center, np.add(prims[1].center, d), atol=1e-15)
    np.testing.assert_array_equal(at.primitives[1].R, R)
    np.testing.assert_allclose(at.primitives[2].a, d, atol=1e-15)
    np.testing.assert_allclose(at.primitives[2].b, np.add(prims[2].b, d), atol=1e-15)
    np.testing.assert_array_equal(at.primitives[3].R, R)
    assert at.primitives[4] == scene.primitives[4] and not at.moving
    np.testing.assert_array_equal(scene.velocities(1.0)[:4], np.tile([0.0, -0.25, 0.0], (4, 1)))
    assert not scene.velocities(5.0).any()  # the path is held at its end
    fixed = ap.Scene(prims)
    assert not fixed.moving and fixed.at(3.0) is fixed


def test_bad_motions_are_named():
    with pytest.raises(ap.SceneError, match="Moving takes"):
        ap.Moving("sphere", LINE)
    with pytest.raises(ap.SettingError, match="Moving.path"):
        ap.Moving(ap.Sphere((0, 0, 0), 0.1), lambda t: (np.zeros(2), np.zeros(2)))
    with pytest.raises(ap.SettingError, match="Moving.path"):
        ap.Moving(ap.Sphere((0, 0, 0), 0.1), 3.0)


def test_moved_geometry_is_the_scene_built_at_t(panda):
    """Moving the obstacles in place gives the distances of a model built on the scene at t
    (`BodyDistances.move`; within twice coal's GJK tolerance: each pair is warm-started from
    its last call, so the two converge from different starts), bit for bit its broad-phase
    bounds, and bit for bit the evaluator's AMSIP (`PopulationEvaluator.set_scene`)."""
    scene = ap.Scene([ap.Moving(ap.Sphere((0.4, 0.3, 0.5), 0.05), LINE),
                      ap.Moving(ap.Cylinder((0.3, -0.2, 0.4), 0.04, 0.3), LINE)])  # fmt: skip
    Q = panda.random_q(np.random.default_rng(0), 16, margin=0.3)
    body, ev = BodyDistances(panda, scene), PopulationEvaluator(panda, scene)
    for t in (0.7, 1.9):
        at = scene.at(t)
        body.move(at)
        fresh = BodyDistances(panda, at)
        for q in Q[:4]:
            body.update(q), fresh.update(q)
            np.testing.assert_allclose(
                body.all_distances(), fresh.all_distances(), rtol=0, atol=2 * GJK_TOLERANCE
            )
            np.testing.assert_array_equal(body.lower_bounds(), fresh.lower_bounds())
        ev.set_scene(at)
        np.testing.assert_array_equal(
            ev.evaluate(Q).amsip, PopulationEvaluator(panda, at).evaluate(Q).amsip
        )


def test_a_rows_rate_includes_the_obstacles_velocity(panda):
    """d' = rows q' + n^T v_o against central differences of coal's distance with the arm
    and the obstacle both moving (step 1e-6: the distance is C^2 away from degenerate
    witnesses, so the error is O(h^2) plus coal's 1e-9 m tolerance / h ~ 1e-3 m/s)."""
    v_obs = np.array([0.0, -0.25, 0.0])
    scene = ap.Scene([ap.Moving(ap.Sphere((0.45, 0.15, 0.55), 0.05), LINE)])
    dampers = BodyDampers(panda, scene)
    q = np.array([0.0, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8])
    v = np.random.default_rng(1).uniform(-0.5, 0.5, 7)
    t = 0.6
    dampers.move(t)
    state = dampers.measure(q)
    assert state.active.size > 0 and state.drift is not None
    obs = state.active < dampers.n_obstacle_rows
    np.testing.assert_allclose(state.drift[obs], state.witnesses.n[obs] @ v_obs, atol=1e-15)
    assert not state.drift[~obs].any()
    pairs, h = state.active, 1e-6

    def d(q_, t_):
        body = BodyDistances(panda, scene.at(t_))
        body.update(q_, jacobians=False)
        return body.all_distances()[pairs]

    fd = (d(q + h * v, t + h) - d(q - h * v, t - h)) / (2 * h)
    np.testing.assert_allclose(state.rows @ v + state.drift, fd, atol=2e-3)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_the_safety_layer_keeps_its_floor_against_a_moving_obstacle():
    """A sphere crossing toward the forearm at 0.25 m/s: the plain law hits it; with the safety
    layer every step ends no lower than min(its start, d_s, where stopping would leave it)
    - the check's tolerance (`BodyDampers.check_step`; the end-of-step check on exact
    distances, with the obstacle where it is at t + h), so the clearance stays positive; and
    without the obstacle's velocity in the rows the arm does not retreat in time."""
    sc = _moving_straight()
    plain = ap.simulate(sc, controller="none")
    assert plain.clearance.min() < 0.0
    run = ap.simulate(sc, controller="none", safety=True)
    assert run.clearance.min() > 0.0
    robot, scene = sc.robot, sc.scene
    body = BodyDistances(robot, scene.at(0.0))
    d_s = run.settings["d_safe"]
    for k in range(len(run.t) - 1):
        body.move(scene.at(float(run.t[k + 1])))
        body.update(run.q[k], jacobians=False)
        stop = body.all_distances()[: body.n_obstacle_pairs].min()
        floor = min(run.clearance[k], d_s, stop) - STEP_TOL_M
        assert run.clearance[k + 1] >= floor - 1e-9, (k, run.clearance[k + 1], floor)
    np.testing.assert_allclose(
        run.obstacle_offsets[:, -1], [scene.motions[0][1].offset(float(t)) for t in run.t]
    )
    assert not run.obstacle_offsets[:, :-1].any()


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_the_controller_moves_every_block(monkeypatch):
    """Each period the GA's evaluator, NEO's dampers and the safety layer's see the scene at
    t; the run's AMSIP and clearances are those of the scene at t_k."""
    sc = _moving_straight()
    seen: list[float] = []
    original = BodyDampers.move

    def spy(self, t):
        seen.append(t)
        original(self, t)

    monkeypatch.setattr(BodyDampers, "move", spy)
    run = ap.simulate(sc, controller="neo", safety=True, duration_s=0.3)
    assert sorted(set(seen)) == [float(t) for t in run.t]  # NEO's and the safety layer's
    c = ap.Controller(sc, controller="predictive", path_check=False)
    c.reset()
    c.step(sc.q0, 0.0)
    c.step(sc.q0, 0.99)
    ev = c.planner.ga.evaluator
    assert ev.scene == sc.scene.at(0.99)
    g = ap.Controller(sc, controller="gradient", path_check=False)
    g.reset()
    g.step(sc.q0, 0.0)
    g.step(sc.q0, 0.51)
    assert g.law.gradient.evaluator.scene == sc.scene.at(0.51)
    pytest.importorskip("pink")
    pk = ap.Controller(sc, controller="pink", path_check=False)
    pk.reset()
    pk.step(sc.q0, 0.0)
    pk.step(sc.q0, 0.42)
    body = pk.law.solver.barriers[0].body
    k = body.n_robot + len(sc.scene.primitives) - 1
    np.testing.assert_allclose(body.geometry.geometryObjects[k].placement.translation,
                               sc.scene.at(0.42).primitives[-1].center, atol=1e-15)  # fmt: skip
    k = 5
    at = sc.scene.at(float(run.t[k]))
    np.testing.assert_allclose(run.amsip[k], ap.amsip(sc.robot, run.q[k], at), rtol=1e-12)
    np.testing.assert_allclose(run.clearance[k], ap.body_clearance(sc.robot, run.q[k], at),
                               atol=1e-12)  # fmt: skip


def test_the_html_replay_moves_the_obstacles_and_the_closest_pair():
    """The replay's animation moves each moving primitive's node by the run's recorded
    offsets (float32), and the closest pair's gap is the clearance to the scene at t_k."""
    import base64
    import json
    import re

    import umsgpack

    from amsip_pin.apps import viz

    sc = _moving_straight()
    run = ap.simulate(sc, controller="none", duration_s=1.5)
    html = viz.static_html(run, scenario=sc, show_collision=True)
    embedded = re.search(r"var cmds = (\[.*?\]);", html, re.S).group(1)
    cmds = [umsgpack.unpackb(base64.b64decode(b)) for b in json.loads(embedded)]
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    tracks = {a["path"]: a["clip"]["tracks"] for a in anim["animations"]}

    def values(path, k=0):
        return np.frombuffer(tracks[path][k]["values"].data, np.float32).reshape(len(run.t), -1)

    j = len(sc.scene.primitives) - 1
    expected = np.asarray(sc.scene.primitives[j].center) + run.obstacle_offsets[:, j]
    np.testing.assert_allclose(values(f"/meshcat/scene/obstacle_{j}"), expected, atol=1e-6)
    assert not any(p.startswith("/meshcat/scene/obstacle_1") for p in tracks)  # fixed
    gap = np.linalg.norm(values("/meshcat/closest/p2") - values("/meshcat/closest/p1"), axis=1)
    np.testing.assert_allclose(gap, np.abs(run.clearance), atol=1e-5)  # float32 positions


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_mujoco_and_mink_move_the_obstacle_geoms():
    """The MuJoCo plant places a moving primitive's geom at each physics step (its world
    position after a period: where the primitive is at the period's last physics step),
    and mink's model at each period (mink's collision limit sees where the obstacle is, not
    how fast it comes: the design notes measure what that costs)."""
    pytest.importorskip("mujoco")
    import mujoco

    from amsip_pin.sim.mujoco_plant import MujocoPlant

    sc = _moving_straight()
    plant = MujocoPlant(sc.robot, sc.scene, 0.03)
    state = plant.initial(sc.q0)
    g = int(plant.mj.obstacle_geoms[-1])
    moving = sc.scene.motions[0][1]
    for k in range(3):
        t = 0.03 * k
        state, _ = plant.step(t, state, lambda t_, q_: np.zeros(7))
        mujoco.mj_kinematics(plant.model, plant.data)
        last = t + (plant.steps - 1) * plant.dt
        expected = np.asarray(moving.primitive.center) + moving.offset(last)
        np.testing.assert_allclose(plant.data.geom_xpos[g], expected, atol=1e-12)
    pytest.importorskip("mink")
    c = ap.Controller(sc, controller="mink", path_check=False)
    c.reset()
    c.step(sc.q0, 0.0)
    c.step(sc.q0, 0.6)
    solver = c.law.solver
    xpos = solver.configuration.data.geom_xpos[int(solver.mj.obstacle_geoms[-1])]
    np.testing.assert_allclose(xpos, sc.scene.at(0.6).primitives[-1].center, atol=1e-12)
