"""Cylinder: the primitive and its validation, coal's exact distance against a closed form,
the kernel's conservative model (its axis capsule) against the exact distance on every
backend, the whole-body clearance, MuJoCo's geom, the viewer and the run file."""

from __future__ import annotations

import base64
import json
import re

import coal
import numpy as np
import pinocchio as pin
import pytest

import amsip_pin as ap
from amsip_pin.avoidance.body import body_clearance
from amsip_pin.avoidance.scene import coal_shape, primitive_distance


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def test_cylinder_fields_and_axis():
    R = _rot_x(np.pi / 2)  # local z -> world -y
    cyl = ap.Cylinder(center=(0.5, 0.1, 0.2), radius=0.05, height=0.4, rotation=R)
    assert cyl.center == (0.5, 0.1, 0.2)
    assert isinstance(cyl.radius, float) and isinstance(cyl.height, float)
    np.testing.assert_array_equal(cyl.R, R)
    np.testing.assert_array_equal(ap.Cylinder((0, 0, 0), 0.1, 0.2).R, np.eye(3))
    # the axis capsule: center -+ (height / 2) times the world axis R[:, 2] = (0, -1, 0)
    cap = cyl.axis_capsule
    np.testing.assert_allclose(cap.a, (0.5, 0.3, 0.2), atol=1e-15)
    np.testing.assert_allclose(cap.b, (0.5, -0.1, 0.2), atol=1e-15)
    assert cap.radius == 0.05
    # frozen and hashable (scenes are cached by value)
    with pytest.raises(AttributeError):
        cyl.radius = 1.0  # type: ignore[misc]
    assert hash(cyl) == hash(ap.Cylinder((0.5, 0.1, 0.2), 0.05, 0.4, R))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(center=(0, 0), radius=0.1, height=0.2), r"\(3,\)"),
        (dict(center=(0, 0, np.nan), radius=0.1, height=0.2), "finite"),
        (dict(center=(0, 0, 0), radius=0.0, height=0.2), "radius.*> 0"),
        (dict(center=(0, 0, 0), radius=-0.1, height=0.2), "radius.*> 0"),
        (dict(center=(0, 0, 0), radius=0.1, height=0.0), "height.*> 0"),
        (dict(center=(0, 0, 0), radius=0.1, height=np.inf), "height.*> 0"),
        (dict(center=(0, 0, 0), radius=0.1, height=(0.2, 0.3)), "height.*one number"),
        (dict(center=(0, 0, 0), radius="a", height=0.2), "real numbers"),
        (dict(center=(0, 0, 0), radius=0.1, height=0.2, rotation=np.eye(2)), r"\(3, 3\)"),
        (dict(center=(0, 0, 9e5), radius=0.1, height=3e5), "axis ends.*within"),
        (
            dict(center=(0, 0, 0), radius=0.1, height=0.2, rotation=np.diag([1.0, 1, -1])),
            "Cylinder.rotation must be a rotation",
        ),
        (
            dict(center=(0, 0, 0), radius=0.1, height=0.2, rotation=2 * np.eye(3)),
            "Cylinder.rotation must be a rotation",
        ),
    ],
)
def test_bad_cylinder(kwargs, match):
    with pytest.raises((ap.SceneError, ap.ShapeError), match=match):
        ap.Cylinder(**kwargs)


def test_scene_accepts_cylinders_and_lists_the_kind():
    cyl = ap.Cylinder((0.5, 0, 0.2), 0.1, 0.3)
    scene = ap.Scene([cyl, ap.Sphere((0, 0, 1), 0.1)])
    assert scene.target is cyl
    with pytest.raises(ap.SceneError, match="list of primitives"):
        ap.Scene(cyl)  # type: ignore[arg-type]
    with pytest.raises(ap.SceneError, match="Box, Sphere, Capsule or Cylinder"):
        ap.Scene([cyl, "a cylinder"])  # type: ignore[list-item]
    with pytest.raises(ap.SceneError, match="Box, Sphere, Capsule or Cylinder"):
        ap.Scene(3)  # type: ignore[arg-type]


def test_cylinder_is_exported():
    assert "Cylinder" in ap.__all__
    from amsip_pin import avoidance

    assert "Cylinder" in avoidance.__all__ and avoidance.Cylinder is ap.Cylinder


# ----- the oracles: a closed form and coal ----------------------------------------------------

_REQ = coal.DistanceRequest()
_REQ.gjk_tolerance = 1e-12


def _random_rotation(rng) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    return Q if np.linalg.det(Q) > 0 else -Q


def _random_cylinder(rng) -> ap.Cylinder:
    return ap.Cylinder(
        center=tuple(rng.uniform(-0.5, 0.5, 3)),
        radius=float(rng.uniform(0.02, 0.2)),
        height=float(rng.uniform(0.02, 0.6)),
        rotation=_random_rotation(rng),
    )


def point_cylinder_distance(p_local: np.ndarray, radius: float, height: float) -> float:
    """Distance of a point (cylinder frame) to the solid cylinder: the radial and the axial
    excess combined (0 inside)."""
    dr = max(float(np.hypot(p_local[0], p_local[1])) - radius, 0.0)
    dz = max(abs(float(p_local[2])) - 0.5 * height, 0.0)
    return float(np.hypot(dr, dz))


def segment_cylinder_distance(a, b, cyl: ap.Cylinder) -> float:
    """Distance of the segment [a, b] to the solid cylinder: the point distance is convex
    along the segment, so a ternary search finds its minimum (to rounding)."""
    c, R = np.asarray(cyl.center), cyl.R
    pa, pb = (np.asarray(a) - c) @ R, (np.asarray(b) - c) @ R

    def f(t):
        return point_cylinder_distance(pa + t * (pb - pa), cyl.radius, cyl.height)

    lo, hi = 0.0, 1.0
    for _ in range(150):
        m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        if f(m1) < f(m2):
            hi = m2
        else:
            lo = m1
    return min(f(0.5 * (lo + hi)), f(0.0), f(1.0))


def _coal_cylinder(cyl: ap.Cylinder):
    """coal's cylinder, placed here from the fields (not through `coal_shape`)."""
    return coal.Cylinder(cyl.radius, cyl.height), coal.Transform3s(cyl.R, np.asarray(cyl.center))


def _coal_capsule(a, b, radius):
    a, b = np.asarray(a, float), np.asarray(b, float)
    L = float(np.linalg.norm(b - a))
    R = pin.Quaternion.FromTwoVectors(np.array([0.0, 0, 1]), (b - a) / L).matrix()
    return coal.Capsule(radius, L), coal.Transform3s(R, 0.5 * (a + b))


def _coal_distance(s1, s2) -> float:
    res = coal.DistanceResult()
    coal.distance(s1[0], s1[1], s2[0], s2[1], _REQ, res)
    return float(res.min_distance)


def _segments_near(rng, cyl: ap.Cylinder, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n random segments around the cylinder, and for each third one the worst case of the
    model: a segment on the axis beyond a cap."""
    c = np.asarray(cyl.center)
    a = c + rng.uniform(-0.8, 0.8, (n, 3))
    b = a + rng.uniform(-0.4, 0.4, (n, 3))
    z = cyl.R[:, 2]
    for i in range(0, n, 3):
        gap = rng.uniform(1.5, 3.0) * cyl.radius  # beyond the model capsule's cap
        sign = 1.0 if i % 2 else -1.0
        a[i] = c + sign * (0.5 * cyl.height + gap) * z
        b[i] = a[i] + sign * rng.uniform(0.0, 0.3) * z
    return a, b


def test_closed_form_against_dense_sampling():
    """The ternary search's oracle against the minimum over 20001 points of the segment."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        cyl = _random_cylinder(rng)
        a, b = _segments_near(rng, cyl, 3)
        for ai, bi in zip(a, b, strict=True):
            t = np.linspace(0.0, 1.0, 20001)
            p = ((ai + t[:, None] * (bi - ai)) - np.asarray(cyl.center)) @ cyl.R
            dr = np.maximum(np.hypot(p[:, 0], p[:, 1]) - cyl.radius, 0.0)
            dz = np.maximum(np.abs(p[:, 2]) - 0.5 * cyl.height, 0.0)
            dense = float(np.min(np.hypot(dr, dz)))
            got = segment_cylinder_distance(ai, bi, cyl)
            assert got <= dense + 1e-15
            assert dense - got <= 1e-4 * np.linalg.norm(bi - ai) + 1e-12


def test_coal_cylinder_against_the_closed_form():
    """coal's capsule-cylinder distance (the whole body's, the cylinder placed from its
    fields and through `coal_shape`) equals the closed form minus the capsule's radius."""
    rng = np.random.default_rng(2)
    checked = 0
    for _ in range(30):
        cyl = _random_cylinder(rng)
        shape, M = coal_shape(cyl)
        assert isinstance(shape, coal.Cylinder)
        assert shape.radius == cyl.radius and shape.halfLength == 0.5 * cyl.height
        np.testing.assert_array_equal(M.rotation, cyl.R)
        via_shape = (shape, coal.Transform3s(M.rotation, M.translation))
        a, b = _segments_near(rng, cyl, 6)
        for ai, bi in zip(a, b, strict=True):
            r = float(rng.uniform(0.01, 0.05))
            want = segment_cylinder_distance(ai, bi, cyl) - r
            if want < 1e-3:  # apart only (coal's depth inside is another algorithm)
                continue
            cap = _coal_capsule(ai, bi, r)
            assert _coal_distance(cap, _coal_cylinder(cyl)) == pytest.approx(want, abs=1e-8)
            assert _coal_distance(cap, via_shape) == pytest.approx(want, abs=1e-8)
            checked += 1
    assert checked > 100


# ----- the kernel's model: the axis capsule -----------------------------------------------------


def test_model_is_a_lower_bound_within_the_radius():
    """numpy's `primitive_distance` of a cylinder: <= the exact distance, and exact - model
    <= radius; the bound is reached (on the axis beyond a cap)."""
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(40):
        cyl = _random_cylinder(rng)
        a, b = _segments_near(rng, cyl, 12)
        model = primitive_distance(cyl, a, b)
        np.testing.assert_array_equal(model, primitive_distance(cyl.axis_capsule, a, b))
        exact = np.array(
            [segment_cylinder_distance(ai, bi, cyl) for ai, bi in zip(a, b, strict=True)]
        )
        assert np.all(model <= exact + 1e-12)
        assert np.all(exact - model <= cyl.radius + 1e-12)
        worst = max(worst, float(np.max((exact - model) / cyl.radius)))
    assert worst > 1.0 - 1e-9  # the bound is tight


def _cylinders_near_links(robot, q, rng, n, off_m=(0.0, 0.2), scale=1.0):
    """n random cylinders (sizes times `scale`), each centred `off_m` [m] off a random
    point of a random link segment at q, in a random direction."""
    kin = robot.kinematics(q)
    out = []
    for _ in range(n):
        i = int(rng.integers(len(robot.segments)))
        t = rng.uniform()
        p = kin.seg_a[0, i] + t * (kin.seg_b[0, i] - kin.seg_a[0, i])
        u = rng.normal(size=3)
        c = p + rng.uniform(*off_m) * u / np.linalg.norm(u)
        cyl = _random_cylinder(rng)
        out.append(ap.Cylinder(tuple(c), scale * cyl.radius, scale * cyl.height, cyl.R))
    return out


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_link_clearances_of_a_cylinder(backend):
    """`link_distances` (the AMSIP kernel for numba, `primitive_distance` for numpy) of a
    cylinder: the axis capsule's bit for bit, <= the exact clearance (the closed form minus
    the link radius, clipped) and within the cylinder's radius of it."""
    robot = ap.load_robot("pa10")
    rng = np.random.default_rng(4)
    radii = np.array([s.radius for s in robot.segments])
    for q in robot.random_q(rng, 6):
        kin = robot.kinematics(q)
        for cyl in _cylinders_near_links(robot, q, rng, 5):
            model = ap.link_distances(robot, q, ap.Scene([cyl]), backend=backend)
            capsule = ap.link_distances(robot, q, ap.Scene([cyl.axis_capsule]), backend=backend)
            np.testing.assert_array_equal(model, capsule)
            seg = zip(kin.seg_a[0], kin.seg_b[0], strict=True)
            exact = np.array([segment_cylinder_distance(a, b, cyl) for a, b in seg])
            exact = np.maximum(exact - radii, 0.0)
            assert np.all(model <= exact + 1e-12)
            assert np.all(exact - model <= cyl.radius + 1e-12)


def test_backends_agree_on_cylinders():
    """numba's AMSIP and clearances of a scene with cylinders against numpy's (to rounding:
    the kinematics differ in the last bits, as for every primitive); each backend's
    cylinder is its axis capsule bit for bit."""
    robot = ap.load_robot("panda")
    rng = np.random.default_rng(5)
    Q = robot.random_q(rng, 40)
    cyls = _cylinders_near_links(robot, Q[0], rng, 3)
    scene = ap.Scene([ap.Box((0.6, 0, 0.2), (0.2, 0.3, 0.4)), *cyls], rho=0.1)
    as_capsules = ap.Scene([scene.primitives[0], *(c.axis_capsule for c in cyls)], rho=0.1)
    for f in (ap.amsip, ap.link_distances):
        numba = f(robot, Q, scene, backend="numba")
        numpy_ = f(robot, Q, scene, backend="numpy")
        np.testing.assert_allclose(numba, numpy_, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(numba, f(robot, Q, as_capsules, backend="numba"))
        np.testing.assert_array_equal(numpy_, f(robot, Q, as_capsules, backend="numpy"))


def test_witnesses_of_a_cylinder_are_its_axis_capsules():
    """The link dampers' witnesses (compiled and numpy) of a cylinder: its axis capsule's."""
    from amsip_pin.avoidance.witness import WitnessKernel

    rng = np.random.default_rng(6)
    cyl = _random_cylinder(rng)
    a, b = _segments_near(rng, cyl, 9)
    for backend in ("numba", "numpy"):
        got = WitnessKernel(ap.Scene([cyl]), backend)(a, b)
        want = WitnessKernel(ap.Scene([cyl.axis_capsule]), backend)(a, b)
        for x, y in zip(got, want, strict=True):
            np.testing.assert_array_equal(x, y)
    got = WitnessKernel(ap.Scene([cyl]), "numba")(a, b)
    want = WitnessKernel(ap.Scene([cyl]), "numpy")(a, b)
    for x, y in zip(got, want, strict=True):
        np.testing.assert_allclose(x, y, atol=1e-12)


# ----- the whole body, MuJoCo, the viewer, the run file ---------------------------------------


@pytest.mark.parametrize("name", ["pa10", "panda"])
def test_whole_body_clearance_of_cylinders_equals_the_judge(name):
    """`body_clearance` of cylinders near the arm against the independent judge (yourdfpy,
    trimesh meshes, coal): equal to 1e-6 m where apart, never above it (hulls contain their
    meshes), contact where it sees contact."""
    from wholebody_judge import robot_judge, scene_obstacles

    robot, judge = ap.load_robot(name), robot_judge(name)
    rng = np.random.default_rng(7)
    q0 = robot.random_q(rng, 1, margin=0.3)[0]
    Q = np.clip(q0 + rng.normal(0.0, 0.1, (12, robot.nq)), robot.lower, robot.upper)
    scene = ap.Scene(_cylinders_near_links(robot, q0, rng, 3, off_m=(0.25, 0.4), scale=0.4))
    ours = body_clearance(robot, Q, scene)
    want = np.array([judge.obstacle_distance(q, scene_obstacles(scene)) for q in Q])
    apart = want > 0
    np.testing.assert_allclose(ours[apart], want[apart], atol=1e-6)
    assert np.all(ours <= want + 1e-9)
    assert np.all(ours[~apart] <= 1e-9)
    assert apart.sum() >= 3 and np.sum(want[apart] < 0.1) >= 2  # near, and apart


def test_mujoco_cylinder_geom_against_the_closed_form():
    """MuJoCo's cylinder obstacles (size [radius, half-height], quat from R), random and
    rotated: mj_geomDistance from the PA10's shoulder sphere (r = 0.09) and from a capsule
    obstacle equals the closed form (and coal's)."""
    mujoco = pytest.importorskip("mujoco")
    from amsip_pin.sim.mujoco_plant import build_mujoco_model

    rng = np.random.default_rng(8)
    robot = ap.load_robot("pa10")
    q = robot.random_q(rng, 1)[0]
    p = robot.frame_position(q, "shoulder")  # the sphere's centre
    checked = 0
    for _ in range(8):
        cyl = ap.Cylinder(
            center=tuple(p + rng.uniform(-0.4, 0.4, 3)),
            radius=float(rng.uniform(0.02, 0.12)),
            height=float(rng.uniform(0.05, 0.5)),
            rotation=_random_rotation(rng),
        )
        probe = ap.Capsule(tuple(rng.uniform(-0.6, 0.6, 3)), tuple(rng.uniform(-0.6, 0.6, 3)), 0.03)
        mj = build_mujoco_model(robot, ap.Scene([cyl, probe]), 1e-3)
        m, d = mj.model, mujoco.MjData(mj.model)
        g_cyl, g_cap = (int(g) for g in mj.obstacle_geoms)
        assert m.geom_type[g_cyl] == mujoco.mjtGeom.mjGEOM_CYLINDER
        np.testing.assert_allclose(m.geom_size[g_cyl][:2], [cyl.radius, 0.5 * cyl.height])
        (sphere,) = [
            g
            for g in mj.robot_geoms
            if m.geom_bodyid[g] == m.body("link2").id
            and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
        ]
        d.qpos[mj.qpos] = q
        mujoco.mj_kinematics(m, d)
        from_sphere = point_cylinder_distance((p - cyl.center) @ cyl.R, cyl.radius, cyl.height)
        from_capsule = segment_cylinder_distance(probe.a, probe.b, cyl)
        for g, want in ((sphere, from_sphere - 0.09), (g_cap, from_capsule - 0.03)):
            if want > 1e-3:
                got = mujoco.mj_geomDistance(m, d, g, g_cyl, 10.0, None)
                assert got == pytest.approx(want, abs=1e-6)
                checked += 1
        if from_sphere - 0.09 > 1e-3:
            ball = (coal.Sphere(0.09), coal.Transform3s(np.eye(3), p))
            assert _coal_distance(ball, _coal_cylinder(cyl)) == pytest.approx(
                from_sphere - 0.09, abs=1e-8
            )
    assert checked >= 10


def _embedded_commands(html: str) -> list[dict]:
    import umsgpack

    m = re.search(r"var cmds = (\[.*?\]);", html, re.S)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in json.loads(m.group(1))]


def test_viewer_draws_a_cylinder_along_its_axis():
    """The HTML view of a scene with a rotated cylinder: a meshcat cylinder of its height
    and radius whose local y (meshcat's axis) is the cylinder's axis R[:, 2], at its centre."""
    pytest.importorskip("meshcat")
    from amsip_pin.apps import viz

    sc = ap.scenario("straight")
    R = _random_rotation(np.random.default_rng(9))
    cyl = ap.Cylinder(center=(0.2, -0.4, 0.5), radius=0.05, height=0.3, rotation=R)
    scene = ap.Scene([*sc.scene.primitives, cyl], rho=sc.scene.rho)
    scs = ap.Scenario("cylinder", sc.robot, scene, sc.path, sc.q0, sc.duration_s)
    path = f"/meshcat/scene/obstacle_{len(scene.primitives) - 1}"
    cmds = _embedded_commands(viz.static_html(scs))
    (obj,) = [c for c in cmds if c["type"] == "set_object" and c["path"] == path]
    geom = obj["object"]["geometries"][0]
    assert geom["type"] == "CylinderGeometry"
    assert geom["height"] == 0.3 and geom["radiusTop"] == geom["radiusBottom"] == 0.05
    (tf,) = [c for c in cmds if c["type"] == "set_transform" and c["path"] == path]
    T = np.asarray(tf["matrix"], float).reshape(4, 4).T  # three.js: column-major
    np.testing.assert_allclose(T[:3, 1], R[:, 2], atol=1e-6)  # meshcat's axis y -> the axis
    np.testing.assert_allclose(T[:3, 3], cyl.center, atol=1e-6)
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-6)
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0, abs=1e-6)


def test_a_run_with_a_cylinder_saves_and_loads(tmp_path):
    """A run in a scene with a cylinder (kinematic plant, the safety layer on: the whole
    body's coal cylinder and the link dampers' axis capsule) round-trips through a run
    file; its clearances are those of the scene (link model and whole body)."""
    sc = ap.scenario("straight")
    # 3.4 cm above the PA10's forearm at q0 (whole body; 2.2 cm by the link capsule model)
    cyl = ap.Cylinder(center=(0.25, -0.19, 0.98), radius=0.05, height=0.4, rotation=_rot_x(0.5))
    scene = ap.Scene([*sc.scene.primitives, cyl], rho=sc.scene.rho)
    scs = ap.Scenario("cylinder", sc.robot, scene, sc.path, sc.q0, sc.duration_s)
    run = ap.simulate(scs, duration_s=0.3, safety=True)
    back = ap.load_run(run.save(tmp_path / "cylinder.npz"))
    for name in ("t", "q", "amsip", "dist", "clearance"):
        np.testing.assert_array_equal(getattr(back, name), getattr(run, name))
    assert back.settings == run.settings
    np.testing.assert_allclose(run.dist, ap.link_distances(sc.robot, run.q, scene), atol=1e-12)
    np.testing.assert_allclose(run.clearance, body_clearance(sc.robot, run.q, scene), atol=1e-9)
    near = body_clearance(sc.robot, run.q, ap.Scene([cyl]))
    assert np.all(near < 0.05) and np.all(run.clearance == near)  # the cylinder is the nearest


def test_paper_figure_draws_a_cylinder_on_its_surface():
    """`draw_scene_3d` draws a cylinder as a wireframe whose points lie on its side surface
    (radius r about the axis, within the caps), not as a sphere."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from amsip_pin.apps.paper.figures import draw_scene_3d

    cyl = ap.Cylinder(center=(0.1, 0.2, 0.3), radius=0.05, height=0.4, rotation=_rot_x(0.7))
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    draw_scene_3d(ax, ap.Scene([cyl]))
    (wire,) = ax.collections
    pts = np.concatenate([np.asarray(s) for s in wire._segments3d]).reshape(-1, 3)
    plt.close(fig)
    local = (pts - np.asarray(cyl.center)) @ cyl.R
    np.testing.assert_allclose(np.hypot(local[:, 0], local[:, 1]), cyl.radius, atol=1e-12)
    assert np.all(np.abs(local[:, 2]) <= 0.5 * cyl.height + 1e-12)
    assert np.ptp(local[:, 2]) == pytest.approx(cyl.height)


def test_scenes_report_counts_cylinders_only_when_there_are_some():
    from amsip_pin.apps.studies.scenes_report import _kinds_listed

    assert _kinds_listed(["Sphere", "Box"]) == ["Sphere", "Box", "Capsule"]
    assert _kinds_listed(["Cylinder", "Box"]) == ["Sphere", "Box", "Capsule", "Cylinder"]
