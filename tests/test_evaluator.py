"""The vectorised population evaluator against the core single-configuration functions and
Pinocchio (1e-10), for both backends and the three robots."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import amsip_pin as ap
from amsip_pin.avoidance.manipulability import damped_pinv
from amsip_pin.planning import evaluator as E
from amsip_pin.planning.evaluator import PopulationEvaluator

BACKENDS = ["numpy", "numba"]
TOL = 1e-10


def spatial_scene() -> ap.Scene:
    return ap.Scene(
        [
            ap.Box(center=(0.6, 0.0, 0.2), size=(0.3, 0.4, 0.4)),
            ap.Sphere(center=(0.4, 0.3, 0.6), radius=0.1),
            ap.Capsule(a=(0.3, -0.4, 0.0), b=(0.3, -0.4, 0.8), radius=0.05),
        ],
        rho=0.10,
    )


def rotated_scene() -> ap.Scene:
    c, s = np.cos(0.6), np.sin(0.6)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array(
        [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
    )
    return ap.Scene(
        [
            ap.Box(center=(0.3, 0.2, 0.5), size=(0.2, 0.5, 0.3), rotation=R),
            ap.Sphere(center=(-0.3, 0.2, 0.4), radius=0.15),
        ],
        rho=0.2,
    )


def planar_scene() -> ap.Scene:
    return ap.Scene(
        [
            ap.Sphere(center=(0.3, 0.3, 0.0), radius=0.1),
            ap.Box(center=(0.5, -0.2, 0.0), size=(0.1, 0.2, 0.1)),
            ap.Capsule(a=(-0.4, 0.0, 0.0), b=(-0.4, 0.5, 0.0), radius=0.03),
        ],
        rho=0.1,
    )


def scene_for(name: str) -> ap.Scene:
    return planar_scene() if name == "planar4" else spatial_scene()


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", ["pa10", "planar4", "panda"])
def test_evaluate_equals_core(robots, rng, name, backend):
    robot = robots[name]
    scene = scene_for(name)
    Q = robot.random_q(rng, 200)
    e = PopulationEvaluator(robot, scene, backend=backend).evaluate(Q)
    np.testing.assert_allclose(e.amsip, ap.amsip(robot, Q, scene), rtol=0, atol=TOL)
    np.testing.assert_allclose(e.amsi, ap.amsi(robot, Q), rtol=0, atol=TOL)
    np.testing.assert_allclose(e.w, ap.shape_indices(robot, Q), rtol=0, atol=TOL)
    np.testing.assert_allclose(e.dist, ap.link_distances(robot, Q, scene), rtol=0, atol=TOL)
    np.testing.assert_allclose(e.r_hand, robot.hand_position(Q), rtol=0, atol=TOL)
    assert e.amsip.shape == (200,) and e.r_hand.shape == (200, robot.m)
    assert e.dist.shape == e.w.shape == (200, robot.n_links)


@pytest.mark.parametrize("backend", BACKENDS)
def test_hand_against_pinocchio_directly(pa10, rng, backend):
    Q = pa10.random_q(rng, 20)
    data = pa10.model.createData()
    e = PopulationEvaluator(pa10, None, backend=backend).evaluate(Q)
    for q, r in zip(Q, e.r_hand, strict=True):
        pin.framesForwardKinematics(pa10.model, data, q)
        np.testing.assert_allclose(r, data.oMf[pa10.hand_frame_id].translation, atol=TOL)


@pytest.mark.parametrize("backend", BACKENDS)
def test_rotated_box_scene(pa10, rng, backend):
    scene = rotated_scene()
    Q = pa10.random_q(rng, 300)
    e = PopulationEvaluator(pa10, scene, backend=backend).evaluate(Q)
    np.testing.assert_allclose(e.amsip, ap.amsip(pa10, Q, scene), rtol=0, atol=TOL)
    np.testing.assert_allclose(e.dist, ap.link_distances(pa10, Q, scene), rtol=0, atol=TOL)
    assert np.any(e.dist == 0.0) and np.any(e.dist > 0.0)  # contact and clearance both seen


@pytest.mark.parametrize("backend", BACKENDS)
def test_no_scene_gives_amsi_and_infinite_clearance(panda, rng, backend):
    Q = panda.random_q(rng, 50)
    for scene in (None, ap.Scene([])):
        e = PopulationEvaluator(panda, scene, backend=backend).evaluate(Q)
        np.testing.assert_array_equal(e.amsip, e.amsi)
        assert np.all(np.isinf(e.dist))


@pytest.mark.parametrize("backend", BACKENDS)
def test_singular_and_near_singular_damping(pa10, rng, backend):
    """q = 0 (arm straight up) is a hand singularity: the damped branch must match the core."""
    Q = np.zeros((1, 7))
    Q = np.concatenate(
        [Q, 1e-5 * rng.standard_normal((20, 7)), 1e-3 * rng.standard_normal((20, 7))]
    )
    e = PopulationEvaluator(pa10, spatial_scene(), backend=backend).evaluate(Q)
    np.testing.assert_allclose(e.amsip, ap.amsip(pa10, Q, spatial_scene()), rtol=0, atol=TOL)
    assert np.all(np.isfinite(e.amsip))


def test_single_configuration_and_parallel_path(pa10, rng):
    scene = spatial_scene()
    Q = pa10.random_q(rng, E.PARALLEL_MIN_P + 37)
    e_par = PopulationEvaluator(pa10, scene, backend="numba", parallel=True).evaluate(Q)
    ev = PopulationEvaluator(pa10, scene, backend="numba", parallel=False)
    e_ser = ev.evaluate(Q)
    auto = PopulationEvaluator(pa10, scene, backend="numba")
    for _ in range(3):  # "auto" tries both; results are identical
        for a, b in zip(auto.evaluate(Q), e_ser, strict=True):
            np.testing.assert_array_equal(a, b)
    for a, b in zip(e_par, e_ser, strict=True):
        np.testing.assert_array_equal(a, b)
    one = ev.evaluate(Q[3])
    assert np.ndim(one.amsip) == 0 and one.r_hand.shape == (3,)
    assert one.amsip == pytest.approx(e_ser.amsip[3], abs=1e-15)


def test_backends_agree(planar4, rng):
    scene = planar_scene()
    Q = planar4.random_q(rng, 100)
    a = PopulationEvaluator(planar4, scene, backend="numpy").evaluate(Q)
    b = PopulationEvaluator(planar4, scene, backend="numba").evaluate(Q)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=TOL)


def test_numpy_backend_chunks(pa10, rng, monkeypatch):
    monkeypatch.setattr(E, "NUMPY_CHUNK", 16)
    Q = pa10.random_q(rng, 50)
    e = PopulationEvaluator(pa10, spatial_scene(), backend="numpy").evaluate(Q)
    np.testing.assert_allclose(e.amsip, ap.amsip(pa10, Q, spatial_scene()), rtol=0, atol=TOL)


# ----- general joints: prismatic, unaligned axes, rotated placements; rejected joints --------


def _general_robot(extra=None) -> ap.Robot:
    """A 6-joint chain: RZ, RevoluteUnaligned (rotated placement), PZ, RY, PrismaticUnaligned,
    RX; link points after joints 3 and 5, the hand after joint 6."""
    model = pin.Model()
    rot = pin.rpy.rpyToMatrix(0.3, -0.2, 0.5)
    joints = [
        (pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.2]))),
        (pin.JointModelRevoluteUnaligned(0.0, 0.6, 0.8), pin.SE3(rot, np.array([0.05, 0.0, 0.1]))),
        (pin.JointModelPZ(), pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.3]))),
        (pin.JointModelRY(), pin.SE3(rot.T, np.array([0.1, 0.0, 0.1]))),
        (
            pin.JointModelPrismaticUnaligned(0.6, 0.0, 0.8),
            pin.SE3(np.eye(3), np.array([0.0, 0.1, 0.2])),
        ),
        (extra or pin.JointModelRX(), pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.25]))),
    ]
    parent = 0
    for i, (jm, M) in enumerate(joints, start=1):
        parent = model.addJoint(parent, jm, M, f"j{i}")
        model.lowerPositionLimit[i - 1] = -1.0
        model.upperPositionLimit[i - 1] = 1.0
    for name, j, t in [
        ("base_pt", 1, (0.0, 0.0, 0.0)),
        ("p3", 3, (0.0, 0.0, 0.1)),
        ("p5", 5, (0.02, 0.0, 0.15)),
        ("hand", 6, (0.0, 0.0, 0.1)),
    ]:
        model.addFrame(pin.Frame(name, j, pin.SE3(np.eye(3), np.array(t)), pin.FrameType.OP_FRAME))
    segs = (ap.LinkSegment("base_pt", "p3", 0.04), ap.LinkSegment("p3", "p5", 0.03))
    return ap.Robot(
        name="general", model=model, link_frames=("p3", "p5"), hand_frame="hand", segments=segs
    )


@pytest.mark.parametrize("backend", BACKENDS)
def test_general_joints_match_pinocchio(rng, backend):
    robot = _general_robot()
    assert min(robot.generic_ranks) > 0
    scene = spatial_scene()
    Q = robot.random_q(rng, 100)
    e = PopulationEvaluator(robot, scene, backend=backend).evaluate(Q)
    np.testing.assert_allclose(e.amsip, ap.amsip(robot, Q, scene), rtol=0, atol=TOL)
    np.testing.assert_allclose(e.w, ap.shape_indices(robot, Q), rtol=0, atol=TOL)
    np.testing.assert_allclose(e.r_hand, robot.hand_position(Q), rtol=0, atol=TOL)


def test_unsupported_joint_rejected():
    robot = _general_robot(extra=pin.JointModelHZ(0.05))  # helical: 1-DOF but coupled
    with pytest.raises(ap.RobotLoadError, match="JointModelHZ"):
        PopulationEvaluator(robot)
    with pytest.raises(ap.AmsipError):
        PopulationEvaluator(robot, backend="numpy")


def test_constructor_validation(pa10):
    with pytest.raises(ap.SettingError, match="backend"):
        PopulationEvaluator(pa10, backend="cuda")
    with pytest.raises(ap.SettingError, match="scene"):
        PopulationEvaluator(pa10, scene=[ap.Sphere(center=(0, 0, 0), radius=0.1)])


# ----- repair -----------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", ["pa10", "planar4", "panda"])
def test_repair_reaches_nearby_target_within_limits(robots, rng, name, backend):
    robot = robots[name]
    Q = robot.random_q(rng, 100, margin=0.3)
    targets = robot.hand_position(
        np.clip(Q + 0.05 * rng.standard_normal(Q.shape), robot.lower, robot.upper)
    )
    ev = PopulationEvaluator(robot, None, backend=backend)
    Q2 = ev.repair(Q, targets, steps=4)
    assert np.all(Q2 >= robot.lower) and np.all(Q2 <= robot.upper)
    err = np.linalg.norm(robot.hand_position(Q2) - targets, axis=1)
    assert np.median(err) < 1e-9 and np.quantile(err, 0.9) < 1e-6
    # the repaired configurations and their evaluation in one pass
    Q3, e = ev.repair_evaluate(Q, targets, steps=4)
    np.testing.assert_allclose(Q3, Q2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(e.amsi, ap.amsi(robot, Q3), rtol=0, atol=TOL)


def test_repair_is_the_damped_least_squares_formula(pa10, rng):
    """One step from configurations whose step stays inside the limits equals
    q + J^+ (r_d - r(q)) computed with the core's Jacobian and damped_pinv."""
    Q = pa10.random_q(rng, 30, margin=0.5)
    targets = pa10.hand_position(Q) + 0.01 * rng.standard_normal((30, 3))
    kin = pa10.kinematics(Q)
    expected = Q + np.einsum("pnm,pm->pn", damped_pinv(kin.J_hand), targets - kin.r_hand)
    for backend in BACKENDS:
        got = PopulationEvaluator(pa10, backend=backend).repair(Q, targets, steps=1, tol=0.0)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


def test_repair_backends_agree_and_clip(pa10, rng):
    Q = pa10.random_q(rng, 64)
    target = np.array([0.5, 0.2, 0.6])
    a = PopulationEvaluator(pa10, backend="numpy").repair(Q, target, steps=5)
    b = PopulationEvaluator(pa10, backend="numba").repair(Q, target, steps=5)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-8)
    assert np.all(b >= pa10.lower) and np.all(b <= pa10.upper)


def test_repair_input_checking(pa10):
    ev = PopulationEvaluator(pa10)
    Q = np.zeros((5, 7))
    with pytest.raises(ap.ShapeError):
        ev.repair(Q, np.zeros((4, 3)))
    with pytest.raises(ap.ShapeError):
        ev.repair(Q, np.zeros(2))
    with pytest.raises(ap.ShapeError):
        ev.evaluate(np.zeros((5, 6)))
    with pytest.raises(ap.SettingError, match="steps"):
        ev.repair(Q, np.zeros(3), steps=-1)
    np.testing.assert_array_equal(ev.repair(Q, np.zeros(3), steps=0), Q)
