"""The robot's collision model (`Robot.collision`): geometry from the URDF, self pairs from
the adjacency and the SRDF, the capsule fallback, pickling."""

from __future__ import annotations

import pickle
import xml.etree.ElementTree as ET

import coal
import numpy as np
import pinocchio as pin
import pytest
import trimesh
from wholebody_judge import robot_judge

import amsip_pin as ap
from amsip_pin.kinematics.collision import build_collision, robot_collision
from amsip_pin.kinematics.robot import URDF_DIR, example_robot_data_dir


def _geometry_names(robot, pairs):
    g = robot.collision.geometryObjects
    return {frozenset((g[a].name, g[b].name)) for a, b in pairs}


def test_the_pa10_primitives_load_exactly(pa10):
    """Every <collision> of pa10.urdf, read here with ElementTree, is one coal primitive of
    the same size on the same link, at the same world pose (yourdfpy's FK)."""
    root = ET.parse(URDF_DIR / "pa10.urdf").getroot()
    expected = []
    for link in root.findall("link"):
        for col in link.findall("collision"):
            (geom,) = list(col.find("geometry"))
            expected.append((link.get("name"), geom.tag, dict(geom.attrib)))
    objs = pa10.collision.geometryObjects
    assert len(objs) == len(expected) == 11
    for obj, (link, tag, attrib) in zip(objs, expected, strict=True):
        assert pa10.model.frames[obj.parentFrame].name == link
        shape = obj.geometry
        if tag == "cylinder":
            assert isinstance(shape, coal.Cylinder)
            assert shape.radius == float(attrib["radius"])
            assert 2 * shape.halfLength == pytest.approx(float(attrib["length"]), abs=1e-15)
        else:
            assert tag == "sphere" and isinstance(shape, coal.Sphere)
            assert shape.radius == float(attrib["radius"])
    judge = robot_judge("pa10")
    rng = np.random.default_rng(0)
    data, gdata = pa10.model.createData(), pa10.collision.createData()
    for q in pa10.random_q(rng, 5):
        pin.updateGeometryPlacements(pa10.model, data, pa10.collision, gdata, q)
        for M, T in zip(gdata.oMg, judge.transforms(q), strict=True):
            np.testing.assert_allclose(M.translation, T.getTranslation(), atol=1e-12)
            np.testing.assert_allclose(M.rotation, T.getRotation(), atol=1e-12)


def test_the_panda_meshes_are_the_convex_hulls_of_their_stl_files(panda):
    """Each mesh is a coal Convex whose points are vertices of the STL (trimesh), with the
    hull's volume; the finger boxes stay boxes; the locked fingers ride on joint 7."""
    meshes = example_robot_data_dir() / "panda_description" / "meshes" / "collision"
    objs = panda.collision.geometryObjects
    assert len(objs) == 17
    for obj in objs:
        shape = obj.geometry
        if "finger" in obj.name:
            assert isinstance(shape, coal.Box) and obj.parentJoint == 7
            continue
        assert isinstance(shape, coal.ConvexBase)
        stl = trimesh.load(meshes / obj.meshPath.rsplit("/", 1)[-1])
        pts = np.asarray(shape.points())
        gap = np.min(np.linalg.norm(pts[:, None] - stl.vertices[None], axis=-1), axis=1)
        assert gap.max() < 1e-6  # every hull point is a vertex of the mesh
        assert trimesh.convex.convex_hull(pts).volume == pytest.approx(
            stl.convex_hull.volume, rel=1e-6
        )


@pytest.mark.parametrize("name, n_pairs", [("pa10", 36), ("panda", 44)])
def test_self_pairs_are_all_minus_adjacent_minus_the_srdf(name, n_pairs):
    """The self pairs, by link, equal the judge's (yourdfpy's link tree, the SRDF read with
    ElementTree): all pairs of links minus adjacent links minus the disabled ones."""
    robot = ap.load_robot(name)
    cm = robot_collision(robot)
    assert len(cm.self_pairs) == n_pairs
    judge = robot_judge(name)
    model = robot.model

    def link(i):
        return model.frames[robot.collision.geometryObjects[i].parentFrame].name

    ours = {frozenset((link(a), link(b))) for a, b in cm.self_pairs}
    theirs = {frozenset((judge.shapes[i][0], judge.shapes[j][0])) for i, j in judge.self_pairs}
    assert ours == theirs
    # and pinocchio's own SRDF reader removes no pair we keep
    ref = robot.collision.copy()
    pin.removeCollisionPairs(model, ref, str(robot.srdf_path))
    assert len(ref.collisionPairs) == n_pairs


def test_the_pa10_disables_its_three_end_to_end_cylinder_pairs(pa10):
    cm = robot_collision(pa10)
    srdf = {frozenset((a, b)) for a, b, why in cm.disabled if why.startswith("srdf")}
    assert srdf == {
        frozenset(("link1_0", "link3_0")),
        frozenset(("link3_0", "link5_0")),
        frozenset(("link5_0", "link7_0")),
    }
    # they touch at q = 0: the reason they are disabled
    g, data = pa10.collision, pa10.model.createData()
    gdata = g.createData()
    pin.updateGeometryPlacements(pa10.model, data, g, gdata, np.zeros(7))
    names = [o.name for o in g.geometryObjects]
    for pair in srdf:
        a, b = (names.index(x) for x in sorted(pair))
        res = coal.DistanceResult()
        d = coal.distance(
            g.geometryObjects[a].geometry,
            coal.Transform3s(gdata.oMg[a].rotation, gdata.oMg[a].translation),
            g.geometryObjects[b].geometry,
            coal.Transform3s(gdata.oMg[b].rotation, gdata.oMg[b].translation),
            coal.DistanceRequest(),
            res,
        )
        assert abs(d) < 1e-6


def test_an_srdf_given_to_load_robot_leaves_its_pairs_out(tmp_path):
    srdf = tmp_path / "more.srdf"
    srdf.write_text(
        '<robot name="pa10"><disable_collisions link1="base_link" link2="link2" reason="x"/>'
        "</robot>"
    )
    robot = ap.load_robot("pa10", srdf=srdf)
    names = _geometry_names(robot, robot_collision(robot).self_pairs)
    assert frozenset(("base_link_0", "link2_0")) not in names
    assert frozenset(("link1_0", "link3_0")) in names  # the default SRDF is replaced
    with pytest.raises(ap.RobotLoadError, match="SRDF file not found"):
        ap.load_robot("pa10", srdf=tmp_path / "missing.srdf")
    (tmp_path / "bad.srdf").write_text("<robot")
    with pytest.raises(ap.RobotLoadError, match="not valid SRDF"):
        ap.load_robot("pa10", srdf=tmp_path / "bad.srdf")
    with pytest.raises(ap.SettingError, match="srdf"):
        ap.load_robot("pa10", srdf=3)


def test_a_urdf_without_collision_falls_back_to_the_link_capsules(tmp_path):
    """pa10.urdf without its <collision> elements: a warning, capsules whose clearance to
    a sphere equals the closed-form link capsule distance."""
    root = ET.parse(URDF_DIR / "pa10.urdf").getroot()
    for link in root.findall("link"):
        for col in link.findall("collision"):
            link.remove(col)
    path = tmp_path / "bare.urdf"
    ET.ElementTree(root).write(path)
    robot = ap.load_robot(path, link_frames=["elbow", "wrist"], hand_frame="hand")
    with pytest.warns(ap.GeometryWarning, match="no <collision> element"):
        cm = build_collision(robot)
    assert cm.source == "capsules" and "no <collision>" in cm.reason
    assert cm.geometry.ngeoms == 2
    from amsip_pin.avoidance.body import body_clearance

    rng = np.random.default_rng(2)
    scene = ap.Scene([ap.Sphere(center=(0.3, 0.2, 0.6), radius=0.05)])
    robot._cache["collision"] = cm
    Q = robot.random_q(rng, 40)
    ref = ap.link_distances(robot, Q, scene).min(axis=1)
    got = body_clearance(robot, Q, scene)
    out = ref > 0
    np.testing.assert_allclose(got[out], ref[out], atol=1e-7)
    assert np.all(got[~out] <= 1e-9)


def test_a_robot_pickles_without_its_collision_model(pa10):
    assert pa10.collision.ngeoms == 11  # built
    blob = pickle.dumps(pa10)
    assert len(blob) < 50_000  # the GeometryModel is not in it
    back = pickle.loads(blob)
    assert back._cache == {} and back.collision.ngeoms == 11
    assert robot_collision(back).self_pairs == robot_collision(pa10).self_pairs


def test_a_non_convex_mesh_becomes_its_hull_and_stays_conservative():
    """Kinova's .dae meshes are not convex: each becomes qhull's hull (fewer points than the
    mesh, found in a folder above the URDF for package:// paths), and its distance to a
    sphere is never above coal's exact distance to the mesh."""
    path = example_robot_data_dir() / "kinova_description" / "robots" / "kinova.urdf"
    robot = ap.load_robot(path, link_frames=["j2s6s200_link_3"], hand_frame="j2s6s200_end_effector")
    hull = build_collision(robot)
    mesh = build_collision(robot, meshes="mesh")
    assert hull.source == mesh.source == "urdf"
    shapes = [(h.geometry, m.geometry) for h, m in zip(hull.geometry.geometryObjects,
              mesh.geometry.geometryObjects, strict=True)]  # fmt: skip
    assert all(isinstance(h, coal.ConvexBase) for h, _ in shapes)
    assert any(h.num_points < m.num_vertices for h, m in shapes)  # a true hull: not convex
    from amsip_pin.avoidance.body import BodyDistances

    rng = np.random.default_rng(3)
    for q in robot.random_q(rng, 10):
        kin = robot.kinematics(q)
        scene = ap.Scene([ap.Sphere(center=tuple(kin.r_hand[0] + rng.normal(0, 0.1, 3)),
                                    radius=0.03)])  # fmt: skip
        a, b = BodyDistances(robot, scene, hull), BodyDistances(robot, scene, mesh)
        a.update(q, jacobians=False)
        b.update(q, jacobians=False)
        dh, dm = a.all_distances()[: a.n_obstacle_pairs], b.all_distances()[: b.n_obstacle_pairs]
        apart = dm > 1e-6
        assert np.all(dh[apart] <= dm[apart] + 1e-9)


def test_a_run_records_the_fallback_and_its_reason(tmp_path):
    root = ET.parse(URDF_DIR / "pa10.urdf").getroot()
    for link in root.findall("link"):
        for col in link.findall("collision"):
            link.remove(col)
    ET.ElementTree(root).write(tmp_path / "bare.urdf")
    robot = ap.load_robot(tmp_path / "bare.urdf", link_frames=["elbow", "wrist"], hand_frame="hand")
    q0 = np.array([0.0, 0.6, 0.0, 1.4, 0.0, 1.0, 0.0])
    r0 = robot.hand_position(q0)
    path = ap.LinePath(tuple(r0), tuple(r0 + np.array([0.0, 0.05, 0.0])), 1.0)
    scene = ap.Scene([ap.Sphere(center=tuple(r0 + np.array([0.0, 0.0, 0.3])), radius=0.05)])
    sc = ap.Scenario("bare", robot, scene, path, q0, 1.0)
    with pytest.warns(ap.GeometryWarning, match="link capsules"):
        run = ap.simulate(sc, controller="none", safety=True, duration_s=0.3)
    info = run.resolved["collision"]
    assert info["source"] == "capsules" and "no <collision> element" in info["reason"]
    np.testing.assert_allclose(run.clearance, run.dist.min(axis=1), atol=1e-7)  # the capsules
