"""pink's whole-body barrier (`control.pink_ik.BodyClearanceBarrier`): the safety layer's
pairs, coal's distances, their rates, and the runs of "pink" and "pink-capsules"."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import amsip_pin as ap
from amsip_pin.avoidance.body import BodyDistances
from amsip_pin.control import Period, SafetyFilter, law_class
from amsip_pin.control.dampers import ROW_MIN
from amsip_pin.kinematics.ik import HandKinematics
from amsip_pin.scenarios.generator import random_scene

pytest.importorskip("pink")

from pink.barriers import SelfCollisionBarrier  # noqa: E402

from amsip_pin.control.pink_ik import BodyClearanceBarrier, LinkClearanceBarrier  # noqa: E402

D_SAFE = 0.02
#: Central-difference step [rad] and the rates' tolerance [m/rad]. Every shape here (the
#: Panda's hulls and boxes; the scene's box, sphere, capsule) is a polytope, a point or a
#: segment, inflated by a radius, on which coal's GJK ends in finitely many steps: a
#: distance is exact to rounding, delta ~ 1e-13 m, so the difference's noise is
#: delta / FD_STEP ~ 1e-8. Apart (d > 0) a pair's distance is C^1 with d''' <= r^3 / d^2 (a
#: point r <= 1 m from the joint axes, a level set's curvature radius >= d >= `APART_M`):
#: the truncation FD_STEP^2 / 6 * 1.1e3 ~ 2e-8. Both well within FD_TOL.
FD_STEP = 1e-5
FD_TOL = 1e-6
#: The configurations of the rates' test keep every pair this far apart [m].
APART_M = 0.03
#: A run's clearance may end a held step this far below d_safe [m]: the barrier is first
#: order in the step; the second-order term h^2/2 d'' is ~0.5 mm at h = 0.03 s, 1 rad/s
#: about an axis 1 m away (`control.safety`).
STEP_SLACK_M = 5e-4


@pytest.fixture(scope="module")
def scene_case():
    """A Panda scene (sphere, box, capsule, box) whose path the capsule law takes through a
    link's whole-body clearance (`test_pink_keeps_the_whole_body_where_capsules_do_not`)."""
    return random_scene(0, "panda", 11)


@pytest.fixture(scope="module")
def law(scene_case):
    s = ap.SimSettings(controller="pink")
    return law_class("pink").from_settings(s, scene_case.robot, scene_case.scene)


def _barrier(law) -> BodyClearanceBarrier:
    (barrier,) = law.solver.barriers
    assert isinstance(barrier, BodyClearanceBarrier) and isinstance(barrier, SelfCollisionBarrier)
    return barrier


def _apart(robot, scene, n: int, seed: int) -> list[np.ndarray]:
    """n seeded configurations with every pair at least APART_M apart."""
    body, rng, out = BodyDistances(robot, scene), np.random.default_rng(seed), []
    while len(out) < n:
        q = robot.random_q(rng, margin=0.2)
        body.update(q, jacobians=False)
        if body.all_distances().min() >= APART_M:
            out.append(q)
    return out


def test_the_pairs_are_the_safety_layers(scene_case, law):
    """Every (robot geometry, obstacle) pair, then the SRDF's allowed self pairs: the safety
    layer's pairs, the same geometry."""
    robot, scene = scene_case.robot, scene_case.scene
    barrier = _barrier(law)
    cm = barrier.collision_model
    pairs = [(cp.first, cp.second) for cp in cm.collisionPairs]
    n_robot, n_obs = robot.collision.ngeoms, len(scene.primitives)
    want = [(i, n_robot + k) for i in range(n_robot) for k in range(n_obs)]
    want += [(cp.first, cp.second) for cp in robot.collision.collisionPairs]
    assert pairs == want and barrier.dim == len(want) and len(set(want)) == len(want)
    safety = SafetyFilter.from_settings(ap.SimSettings(safety=True), robot, scene).dampers.body
    assert pairs == list(zip(safety.first.tolist(), safety.second.tolist(), strict=True))
    assert [o.name for o in cm.geometryObjects] == list(safety.names)
    for a, b in zip(cm.geometryObjects, safety.geometry.geometryObjects, strict=True):
        assert type(a.geometry) is type(b.geometry) and a.parentJoint == b.parentJoint
        np.testing.assert_array_equal(a.placement.homogeneous, b.placement.homogeneous)
    assert barrier.d_min == D_SAFE and barrier.gain[0] == 1.0 / (0.15 - D_SAFE)


def test_the_barrier_is_coals_whole_body_distance(scene_case, law):
    """h = d - d_safe with d the safety layer's coal distance of each pair: its own
    workspace, the same shapes and placements, so equal to rounding (seen: 0 or 1e-16); the
    dampers' broad-phase bounds below it."""
    robot, scene = scene_case.robot, scene_case.scene
    barrier, solver = _barrier(law), law.solver
    ref = BodyDistances(robot, scene)
    dampers = SafetyFilter.from_settings(ap.SimSettings(safety=True), robot, scene).dampers
    rng = np.random.default_rng(5)
    overlaps = 0
    for q in robot.random_q(rng, 6, margin=0.2):
        conf = solver.configuration(q)
        d = barrier.distances(conf)
        ref.update(q, jacobians=False)
        np.testing.assert_allclose(d, ref.all_distances(), rtol=0, atol=1e-12)
        state = dampers.measure(q)
        np.testing.assert_allclose(d[state.exact], state.d[state.exact], rtol=0, atol=1e-12)
        assert np.all(state.d <= d + 1e-12)
        movable = np.abs(barrier.compute_jacobian(conf)).max(axis=1) > ROW_MIN
        h = barrier.compute_barrier(conf)
        np.testing.assert_array_equal(h[movable], d[movable] - D_SAFE)
        np.testing.assert_array_equal(h[~movable], np.maximum(d[~movable] - D_SAFE, 0.0))
        overlaps += bool(np.any(d < 0))
    assert overlaps  # the test sees overlapping pairs too (negative distances)


def test_the_rates_against_finite_differences(scene_case, law):
    """dh/dq against central differences of the pairs' coal distances (`FD_STEP`,
    `FD_TOL`), with pink's configuration steps `pin.integrate`; and against pink's own
    SelfCollisionBarrier rows (its closest-pairs order) where every pair is apart."""
    robot, scene = scene_case.robot, scene_case.scene
    barrier, solver = _barrier(law), law.solver
    ref = BodyDistances(robot, scene)
    pinks = SelfCollisionBarrier(barrier.dim, d_min=D_SAFE)
    for q in _apart(robot, scene, 3, seed=7):
        conf = solver.configuration(q)
        J = barrier.compute_jacobian(conf)
        fd = np.empty_like(J)
        for i in range(robot.nq):
            e = np.zeros(robot.nq)
            e[i] = FD_STEP
            ref.update(pin.integrate(robot.model, q, e), jacobians=False)
            plus = ref.all_distances()
            ref.update(pin.integrate(robot.model, q, -e), jacobians=False)
            fd[:, i] = (plus - ref.all_distances()) / (2 * FD_STEP)
        np.testing.assert_allclose(J, fd, rtol=0, atol=FD_TOL)
        assert np.abs(J).max() > 0.1  # rows that could fail
        d = barrier.distances(conf)
        order = np.argpartition(-d, -barrier.dim)[-barrier.dim :]
        np.testing.assert_allclose(pinks.compute_jacobian(conf), J[order], rtol=0, atol=1e-12)


def test_a_configuration_without_the_geometry_is_refused(scene_case, law):
    import pink

    conf = pink.Configuration(law.solver.model, law.solver.data, scene_case.q0)
    with pytest.raises(ap.AmsipError, match="collision_model"):
        _barrier(law).compute_barrier(conf)


def test_the_posture_target_is_the_periods_when_it_has_one(scene_case):
    """`Period.q_posture` (the scenario's null-space posture) where the period carries one,
    else the run's first measurement."""
    robot, sc = scene_case.robot, scene_case
    law = law_class("pink").from_settings(ap.SimSettings(controller="pink"), robot, sc.scene)

    class PosturePeriod(Period):
        __slots__ = ("q_posture",)

    law.reset()
    q1 = sc.q0 + 0.01
    law.velocity(Period(0.0, q1, sc.path, HandKinematics(robot)))
    law.velocity(Period(0.03, sc.q0, sc.path, HandKinematics(robot)))
    np.testing.assert_array_equal(law.solver.posture.target_q, q1)
    posture = sc.q0 + 0.1
    period = PosturePeriod(0.06, sc.q0, sc.path, HandKinematics(robot))
    period.q_posture = posture
    law.velocity(period)
    np.testing.assert_array_equal(law.solver.posture.target_q, posture)


def test_pink_capsules_keeps_the_link_capsule_barrier(scene_case):
    s = ap.SimSettings(controller="pink-capsules")
    law = law_class("pink-capsules").from_settings(s, scene_case.robot, scene_case.scene)
    (barrier,) = law.solver.barriers
    assert isinstance(barrier, LinkClearanceBarrier)
    assert barrier.dim == scene_case.robot.n_links * len(scene_case.scene.primitives)


@pytest.mark.slow
def test_pink_keeps_the_whole_body_where_capsules_do_not(scene_case):
    """On this scene the capsule barrier keeps the link capsules d_safe away and lets the
    URDF's geometry 4 mm closer (seen: 15.7 mm); the whole-body barrier keeps every pair
    (seen: 19.99 mm), the self pairs too, with the hand on its path."""
    body = ap.simulate(scene_case, controller="pink")
    caps = ap.simulate(scene_case, controller="pink-capsules")
    assert body.clearance.min() >= D_SAFE - STEP_SLACK_M, body.clearance.min()
    assert body.self_clearance.min() >= D_SAFE - STEP_SLACK_M, body.self_clearance.min()
    assert caps.clearance.min() < D_SAFE - 4 * STEP_SLACK_M, caps.clearance.min()
    assert caps.dist.min() >= D_SAFE - STEP_SLACK_M  # what the capsule law keeps
    assert np.linalg.norm(body.r - body.r_d, axis=1).max() < 2e-3
    assert body.resolved["law_qp"] == {"relaxed_periods": 0, "stopped_periods": 0}
