"""Scene: closed-form capsule distances against coal, the potential, AMSIP."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

import amsip_pin as ap
from amsip_pin.avoidance.scene import (
    primitive_distance,
    segment_point_distance,
    segment_segment_distance,
)

# ----- the oracle: coal ----------------------------------------------------------------------

_REQ = coal.DistanceRequest()
_REQ.gjk_tolerance = 1e-12


def coal_segment_capsule(a, b, radius):
    """A coal capsule whose axis is the segment [a, b] (a sphere if a == b)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    L = np.linalg.norm(b - a)
    if L == 0:
        return coal.Sphere(radius), coal.Transform3s(np.eye(3), a)
    R = pin.Quaternion.FromTwoVectors(np.array([0.0, 0, 1]), (b - a) / L).matrix()
    return coal.Capsule(radius, L), coal.Transform3s(R, 0.5 * (a + b))


def coal_primitive(prim):
    if isinstance(prim, ap.Box):
        return coal.Box(*prim.size), coal.Transform3s(prim.R, np.asarray(prim.center))
    if isinstance(prim, ap.Sphere):
        return coal.Sphere(prim.radius), coal.Transform3s(np.eye(3), np.asarray(prim.center))
    return coal_segment_capsule(prim.a, prim.b, prim.radius)


def coal_clearance(a, b, radius, prim):
    """Clearance between the capsule (a, b, radius) and `prim`, 0 when they overlap."""
    g1, T1 = coal_segment_capsule(a, b, radius)
    g2, T2 = coal_primitive(prim)
    return max(coal.distance(g1, T1, g2, T2, _REQ, coal.DistanceResult()), 0.0)


def ours(a, b, radius, prim):
    return float(ap.Scene([prim]).distances(np.asarray(a, float), np.asarray(b, float), radius))


def random_primitive(kind, rng):
    c = rng.uniform(-0.5, 0.5, 3)
    if kind == "box":
        return ap.Box(center=c, size=rng.uniform(0.05, 0.8, 3))
    if kind == "rotated_box":
        return ap.Box(
            center=c, size=rng.uniform(0.05, 0.8, 3), rotation=pin.exp3(rng.normal(size=3))
        )
    if kind == "sphere":
        return ap.Sphere(center=c, radius=rng.uniform(0.02, 0.4))
    return ap.Capsule(a=c, b=c + rng.normal(size=3) * 0.4, radius=rng.uniform(0.01, 0.2))


KINDS = ["box", "rotated_box", "sphere", "capsule"]


@pytest.mark.parametrize("kind", KINDS)
def test_capsule_distance_vs_coal(kind):
    rng = np.random.default_rng(KINDS.index(kind))
    n_touch, errs = 0, []
    for _ in range(400):
        prim = random_primitive(kind, rng)
        a = rng.uniform(-1, 1, 3)
        b = a + rng.normal(size=3) * 0.4
        r = rng.uniform(0.0, 0.1)
        ref = coal_clearance(a, b, r, prim)
        errs.append(abs(ours(a, b, r, prim) - ref))
        n_touch += ref == 0.0
    assert max(errs) < 1e-6, max(errs)
    assert 0 < n_touch < 400  # both separated and overlapping cases


@pytest.mark.parametrize("kind", KINDS)
def test_penetrating_capsules_give_zero(kind):
    rng = np.random.default_rng(10 + KINDS.index(kind))
    for _ in range(100):
        prim = random_primitive(kind, rng)
        inside = np.asarray(prim.center if kind != "capsule" else prim.a)
        a = inside + rng.normal(size=3) * 0.01  # starts inside the primitive
        b = a + rng.normal(size=3) * 0.5
        assert ours(a, b, 0.02, prim) == 0.0
        assert coal_clearance(a, b, 0.02, prim) == 0.0
    box = ap.Box(center=(0, 0, 0), size=(1, 1, 1))
    assert ours((-0.1, 0, 0), (0.1, 0, 0), 0.0, box) == 0.0  # wholly inside
    assert ours((-2, 0.2, 0.1), (2, 0.2, 0.1), 0.0, box) == 0.0  # straight through
    assert ours((0.5 + 0.1, 0, 0), (0.9, 0, 0), 0.1, box) == 0.0  # exactly touching


def test_parallel_segments():
    # parallel, overlapping in projection: distance is the offset
    assert segment_segment_distance(
        np.array([0.0, 0, 0]),
        np.array([1.0, 0, 0]),
        np.array([0.5, 0.3, 0]),
        np.array([2.0, 0.3, 0]),
    ) == pytest.approx(0.3, abs=1e-15)
    # parallel, disjoint in projection: endpoint to endpoint
    assert segment_segment_distance(
        np.array([0.0, 0, 0]),
        np.array([1.0, 0, 0]),
        np.array([2.0, 0.3, 0]),
        np.array([3.0, 0.3, 0]),
    ) == pytest.approx(np.hypot(1.0, 0.3), abs=1e-15)
    # anti-parallel and collinear
    assert segment_segment_distance(
        np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([3.0, 0, 0]), np.array([1.5, 0, 0])
    ) == pytest.approx(0.5, abs=1e-15)
    rng = np.random.default_rng(3)
    for _ in range(200):  # random parallel pairs against coal
        a = rng.uniform(-1, 1, 3)
        u = rng.normal(size=3)
        c = a + rng.normal(size=3) * 0.5
        b, d = a + u * rng.uniform(0.1, 1), c + u * rng.uniform(-1, 1)
        prim = ap.Capsule(a=c, b=d, radius=0.05)
        assert abs(ours(a, b, 0.03, prim) - coal_clearance(a, b, 0.03, prim)) < 1e-6
    # parallel box faces
    box = ap.Box(center=(0, 0, 0), size=(1, 1, 1))
    assert ours((-0.2, 0.8, 0), (0.2, 0.8, 0), 0.0, box) == pytest.approx(0.3, abs=1e-15)


def test_degenerate_segments():
    rng = np.random.default_rng(4)
    p = np.array([0.5, 1.0, 0.0])
    # a point against a segment, either way round (regression: [c, d] a point used s = 0)
    assert segment_segment_distance(np.zeros(3), np.array([1.0, 0, 0]), p, p) == 1.0
    assert segment_segment_distance(p, p, np.zeros(3), np.array([1.0, 0, 0])) == 1.0
    assert segment_segment_distance(p, p, p + 1, p + 1) == pytest.approx(np.sqrt(3))
    assert segment_point_distance(p, p, np.zeros(3)) == pytest.approx(np.hypot(0.5, 1.0))
    for kind in KINDS:
        for _ in range(100):
            prim = random_primitive(kind, rng)
            a = rng.uniform(-1, 1, 3)
            r = rng.uniform(0, 0.1)
            assert abs(ours(a, a, r, prim) - coal_clearance(a, a, r, prim)) < 1e-6
    for _ in range(100):  # zero-length scene capsule (a sphere)
        c = rng.uniform(-0.5, 0.5, 3)
        prim = ap.Capsule(a=c, b=c, radius=0.1)
        a, b = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        assert abs(ours(a, b, 0.05, prim) - coal_clearance(a, b, 0.05, prim)) < 1e-6


def test_batched_distances_and_minimum_over_primitives():
    rng = np.random.default_rng(6)
    prims = [random_primitive(k, rng) for k in KINDS]
    scene = ap.Scene(prims)
    a = rng.uniform(-1.5, 1.5, (40, 2, 3))
    b = a + rng.normal(size=(40, 2, 3)) * 0.3
    radii = np.array([0.02, 0.05])
    d = scene.distances(a, b, radii)
    assert d.shape == (40, 2)
    ref = np.array(
        [
            [min(coal_clearance(a[p, i], b[p, i], radii[i], pr) for pr in prims) for i in range(2)]
            for p in range(40)
        ]
    )
    np.testing.assert_allclose(d, ref, atol=1e-6, rtol=0)
    for pr in prims:  # each primitive's batch = its single evaluations
        batch = primitive_distance(pr, a, b)
        single = [primitive_distance(pr, a[p, i], b[p, i]) for p in range(40) for i in range(2)]
        np.testing.assert_allclose(batch.ravel(), single, rtol=1e-13, atol=1e-15)
    assert np.all(np.isinf(ap.Scene().distances(a, b, radii)))


def spec_scene():
    return ap.Scene(
        [
            ap.Box(center=(0.6, 0, 0.2), size=(0.3, 0.4, 0.4)),
            ap.Sphere(center=(0.4, 0.3, 0.6), radius=0.1),
            ap.Capsule(a=(0.3, -0.4, 0), b=(0.3, -0.4, 0.8), radius=0.05),
        ],
        rho=0.10,
    )


def test_robot_link_distances_vs_coal(pa10, rng):
    scene = spec_scene()
    Q = pa10.random_q(rng, 30)
    d = ap.link_distances(pa10, Q, scene)
    kin = pa10.kinematics(Q)
    for p in range(30):
        for i, seg in enumerate(pa10.segments):
            ref = min(
                coal_clearance(kin.seg_a[p, i], kin.seg_b[p, i], seg.radius, pr)
                for pr in scene.primitives
            )
            assert abs(d[p, i] - ref) < 1e-6


# ----- potential and AMSIP -------------------------------------------------------------------


def test_potential():
    scene = ap.Scene([ap.Sphere((0, 0, 0), 0.1)], rho=0.2)
    assert scene.potential(0.0) == 0.0
    assert scene.potential(0.2) == pytest.approx(1 - np.exp(-1))
    assert scene.potential(np.inf) == 1.0
    assert scene.target is scene.primitives[0]
    assert ap.Scene().target is None


def test_amsip_without_scene_is_amsi(pa10, planar4, rng):
    for robot in (pa10, planar4):
        Q = robot.random_q(rng, 20)
        np.testing.assert_array_equal(ap.amsip(robot, Q), ap.amsi(robot, Q))
        np.testing.assert_array_equal(ap.amsip(robot, Q, ap.Scene()), ap.amsi(robot, Q))
        assert ap.amsip(robot, Q[0]) == ap.amsi(robot, Q[0])


def test_amsip_formula_and_bound(pa10, rng):
    scene = spec_scene()
    Q = pa10.random_q(rng, 200)
    w = ap.shape_indices(pa10, Q)
    d = ap.link_distances(pa10, Q, scene)
    val = ap.amsip(pa10, Q, scene)
    np.testing.assert_allclose(
        val, np.sum(w * (1 - np.exp(-((d / 0.1) ** 2))), axis=-1), rtol=1e-12, atol=1e-15
    )
    amsi = ap.amsi(pa10, Q)
    assert np.all(val <= amsi + 1e-15)
    assert np.any(val < 0.9 * amsi)  # the scene matters somewhere
    assert np.any(d == 0.0) and np.any(d > 0.1)


def test_amsip_drops_to_zero_at_contact(pa10, rng):
    q = pa10.random_q(rng)
    kin = pa10.kinematics(q)
    w = ap.shape_indices(pa10, q)
    assert np.all(w > 0)
    a, b = kin.seg_a[0, 0], kin.seg_b[0, 0]  # link segment 1
    mid = 0.5 * (a + b)
    sphere_on_axis = ap.Scene([ap.Sphere(center=mid, radius=0.01)])
    d = ap.link_distances(pa10, q, sphere_on_axis)
    assert d[0] == 0.0
    val = ap.amsip(pa10, q, sphere_on_axis)
    assert val == pytest.approx(w[1] * sphere_on_axis.potential(d[1]), rel=1e-12)
    assert val < ap.amsi(pa10, q)
    # a box around the whole arm: every link touches, AMSIP = 0
    big = ap.Scene([ap.Box(center=(0, 0, 0.5), size=(4, 4, 4))])
    assert ap.amsip(pa10, q, big) == 0.0
    # moving the sphere off the axis: d_1 = offset - sphere radius - link radius (0.07)
    normal = np.cross(b - a, rng.normal(size=3))
    normal /= np.linalg.norm(normal)
    for offset in (0.5, 0.2, 0.1, 0.08, 0.05):
        scene = ap.Scene([ap.Sphere(center=mid + offset * normal, radius=0.01)])
        d1 = ap.link_distances(pa10, q, scene)[0]
        assert d1 == pytest.approx(max(offset - 0.08, 0.0), abs=1e-12)


def test_compiled_evaluator_handles_point_capsules():
    """Regression: the numba segment-segment distance kept s = 0 for a zero-length capsule."""
    from amsip_pin.planning.evaluator import PopulationEvaluator

    robot = ap.load_robot("pa10")
    scene = ap.Scene(
        [
            ap.Capsule(a=(0.3, 0.1, 0.6), b=(0.3, 0.1, 0.6), radius=0.05),
            ap.Sphere(center=(0.4, 0.3, 0.6), radius=0.1),
        ]
    )
    Q = robot.random_q(np.random.default_rng(0), 200)
    want = ap.link_distances(robot, Q, scene)
    for backend in ("numba", "numpy"):
        got = PopulationEvaluator(robot, scene, backend=backend).evaluate(Q).dist
        np.testing.assert_allclose(got, want, atol=1e-12)
