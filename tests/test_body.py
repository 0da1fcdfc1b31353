"""Whole-body distances (`amsip_pin.avoidance.body`) against an independent coal judge, their
broad phase, and their rates against finite differences."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
from wholebody_judge import robot_judge, scene_obstacles

import amsip_pin as ap
from amsip_pin.avoidance.body import BodyDistances, body_clearance, self_clearance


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
            ap.Sphere(center=(0.4, 0.4, 0.4), radius=0.1),
        ]
    )


@pytest.mark.parametrize("name", ["pa10", "panda"])
def test_clearances_equal_the_judge(name):
    """Obstacle and self clearances against yourdfpy + trimesh meshes + coal: equal to 1e-6 m
    where apart, never above it (hulls contain their meshes), contact where it sees contact."""
    robot, judge = ap.load_robot(name), robot_judge(name)
    scene = _scene()
    obstacles = scene_obstacles(scene)
    Q = robot.random_q(np.random.default_rng(11), 25, margin=0.1)
    ours, ours_self = body_clearance(robot, Q, scene), self_clearance(robot, Q)
    ref = np.array([judge.obstacle_distance(q, obstacles) for q in Q])
    ref_self = np.array([judge.self_distance(q) for q in Q])
    for got, want in ((ours, ref), (ours_self, ref_self)):
        apart = want > 0
        np.testing.assert_allclose(got[apart], want[apart], atol=1e-6)
        assert np.all(got <= want + 1e-9)
        assert np.all(got[~apart] <= 1e-9)
    assert np.sum(ref == 0) >= 1 and np.sum(ref > 0) >= 10  # both cases were seen
    assert isinstance(body_clearance(robot, Q[0], scene), float)
    assert body_clearance(robot, Q[0], scene) == ours[0]


def test_an_overlap_is_a_negative_distance(pa10):
    """A sphere inside the forearm cylinder (r 0.06): depth = the sphere's radius + the gap
    to the cylinder's surface."""
    q = np.zeros(7)
    centre = np.array([0.0, 0.0, 0.317 + 0.45 + 0.24])  # mid forearm, on its axis
    d = body_clearance(pa10, q, ap.Scene([ap.Sphere(center=tuple(centre), radius=0.02)]))
    assert d == pytest.approx(-(0.06 + 0.02), abs=1e-6)


@pytest.mark.parametrize("name", ["pa10", "panda"])
def test_the_broad_phase_bounds_the_distances_from_below(name):
    robot = ap.load_robot(name)
    body = BodyDistances(robot, _scene())
    rng = np.random.default_rng(4)
    culled = 0
    for q in robot.random_q(rng, 20):
        body.update(q)
        exact = body.all_distances()
        lb = body.lower_bounds()
        assert np.all(lb <= exact + 1e-9)
        pd = body.distances(cutoff=0.15)
        np.testing.assert_array_equal(pd.exact, lb < 0.15)
        apart = pd.exact & (exact > 0)  # inside, EPA's depth is to its tolerance, 1e-6 m
        np.testing.assert_allclose(pd.d[apart], exact[apart], atol=1e-9)
        np.testing.assert_allclose(pd.d[pd.exact], exact[pd.exact], atol=2e-6)
        assert np.all(pd.d[~pd.exact] >= 0.15)
        culled += int((~pd.exact).sum())
    assert culled > 0


def _fd_rates(robot, body, q, v, pairs, eps, kinks=False):
    """Central differences of the pairs' distances along v; with `kinks`, also where the
    one-sided differences disagree (the witness jumps: a face parallel to a face)."""
    body.update(q)
    d0 = body.all_distances()[pairs]
    body.update(pin.integrate(robot.model, q, eps * v))
    dp = body.all_distances()[pairs]
    body.update(pin.integrate(robot.model, q, -eps * v))
    dm = body.all_distances()[pairs]
    central = (dp - dm) / (2 * eps)
    if not kinks:
        return central
    return central, np.abs((dp - d0) - (d0 - dm)) / eps > 1e-4 * np.abs(v).sum()


# eps: the PA10's cylinders leave coal's GJK ~1e-9 m of noise (eps 1e-4 keeps it below
# 1e-5 m/s); the Panda's hulls are exact, but their witnesses jump between vertices (eps 1e-6)
@pytest.mark.parametrize("name, eps", [("pa10", 1e-4), ("panda", 1e-6)])
def test_the_witness_rates_are_the_distance_rates(name, eps):
    """n^T (J_p2 - J_p1) q' of every pair against central differences along q' (pin.integrate);
    obstacle pairs and self pairs."""
    robot = ap.load_robot(name)
    body = BodyDistances(robot, _scene())
    rng = np.random.default_rng(3)
    seen, kinks = np.zeros(2, int), 0
    for q in robot.random_q(rng, 12, margin=0.3):
        body.update(q)
        d = body.all_distances()
        pairs = np.flatnonzero(d > 1e-3)  # apart: unique witnesses
        w = body.witnesses(pairs)
        rows = body.rates(w)
        v = rng.normal(size=robot.nq)
        fd, kink = _fd_rates(robot, body, q, v, pairs, eps, kinks=True)
        smooth = ~kink
        np.testing.assert_allclose((rows @ v)[smooth], fd[smooth], atol=1e-5 * np.abs(v).sum())
        seen += np.bincount(pairs[smooth] >= body.n_obstacle_pairs, minlength=2)
        kinks += int(kink.sum())
    assert seen.min() > 50 and kinks <= 0.02 * seen.sum()


def test_point_jacobians_equal_a_frame_jacobian_at_the_point(panda):
    """At a witness point, the Jacobian equals pinocchio's LOCAL_WORLD_ALIGNED Jacobian of a
    frame placed there (added to a copy of the model)."""
    body = BodyDistances(panda, _scene())
    q = panda.random_q(np.random.default_rng(8), margin=0.3)
    body.update(q)
    body.all_distances()
    w = body.witnesses(np.arange(body.n_pairs))
    J = body.point_jacobians(body.first[w.pairs], w.p1)
    model = panda.model.copy()
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    frames = {}
    for a in range(0, len(w.pairs), 5):
        g = body.geometry.geometryObjects[int(body.first[w.pairs[a]])]
        jMp = pin.SE3(np.eye(3), data.oMi[g.parentJoint].actInv(w.p1[a]))
        frames[a] = model.addFrame(
            pin.Frame(f"p{a}", g.parentJoint, 0, jMp, pin.FrameType.OP_FRAME)
        )
    data = model.createData()
    for a, fid in frames.items():
        Jf = pin.computeFrameJacobian(model, data, q, fid, ref)[:3]
        np.testing.assert_allclose(J[a], Jf, atol=1e-12)
    assert len({int(body.joint[body.first[w.pairs[a]]]) for a in frames}) >= 5


def test_floating_fallback_capsules_have_the_rates_of_their_axis_points(tmp_path):
    import xml.etree.ElementTree as ET

    from amsip_pin.kinematics.collision import build_collision
    from amsip_pin.kinematics.robot import URDF_DIR

    root = ET.parse(URDF_DIR / "pa10.urdf").getroot()
    for link in root.findall("link"):
        for col in link.findall("collision"):
            link.remove(col)
    ET.ElementTree(root).write(tmp_path / "bare.urdf")
    robot = ap.load_robot(tmp_path / "bare.urdf", link_frames=["elbow", "wrist"], hand_frame="hand")
    with pytest.warns(ap.GeometryWarning):
        cm = build_collision(robot)
    assert [f.geometry for f in cm.floating] == [0]  # base -> elbow bends at S2
    body = BodyDistances(robot, _scene(), collision=cm)
    rng = np.random.default_rng(6)
    for q in robot.random_q(rng, 8, margin=0.3):
        body.update(q)
        pairs = np.flatnonzero(body.all_distances() > 1e-3)
        rows = body.rates(body.witnesses(pairs))
        v = rng.normal(size=robot.nq)
        fd = _fd_rates(robot, body, q, v, pairs, 1e-6)
        np.testing.assert_allclose(rows @ v, fd, atol=1e-6 * np.abs(v).sum())


def test_the_scene_primitives_become_their_coal_shapes():
    from amsip_pin.avoidance.scene import coal_shape

    cap = ap.Capsule(a=(0.1, 0.2, 0.3), b=(0.4, -0.2, 0.5), radius=0.05)
    shape, M = coal_shape(cap)
    assert isinstance(shape, coal.Capsule) and shape.radius == 0.05
    ends = [M.act(np.array([0.0, 0.0, s * shape.halfLength])) for s in (-1, 1)]
    np.testing.assert_allclose(ends, [cap.a, cap.b], atol=1e-12)
    box = ap.Box(
        center=(1, 2, 3), size=(0.1, 0.2, 0.3), rotation=pin.exp3(np.array([0.1, 0.2, 0.3]))
    )
    shape, M = coal_shape(box)
    np.testing.assert_allclose(2 * shape.halfSide, box.size)
    np.testing.assert_allclose(M.rotation, box.R)
    np.testing.assert_allclose(M.translation, box.center)


def test_a_failed_coal_distance_is_recomputed(pa10):
    """coal's EPA can fail inside curved shapes and report -DBL_MAX (seen on the PA10 with
    a tight EPA tolerance): such a pair is recomputed with a looser one, and the requests
    are left as they were."""
    scene = ap.Scene([ap.Sphere(center=(0.0, 0.0, 1.01), radius=0.05)])  # in the forearm
    body = BodyDistances(pa10, scene)
    body.update(np.zeros(7))
    truth = body.all_distances()
    inside = int(np.argmin(truth))
    assert truth[inside] < -0.05
    d = truth.copy()
    d[[inside, 0]] = [-np.finfo(float).max, np.nan]  # as coal reports a failed EPA
    body._repair(d, np.arange(body.n_pairs))
    np.testing.assert_allclose(d, truth, atol=1e-4)
    req = body.gdata.distanceRequests[inside]
    assert req.epa_tolerance == 1e-6 and req.epa_max_iterations == 64
