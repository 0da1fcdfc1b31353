"""MoveIt's YAML files: planning scenes and motion requests (`amsip_pin.problems.moveit`),
on the vendored MotionBenchMaker files (tests/data/mbm) and on small files written here.

The independent checks read the YAML text without the reader: primitive counts from the
``type:`` lines, one box's pose from its quaternion by hand (a rotation about z)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import amsip_pin as ap
from amsip_pin.problems import load_motion_request, read_planning_scene

MBM = Path(__file__).resolve().parent / "data" / "mbm" / "problems"
SCENES = sorted(MBM.glob("*/scene*.yaml"))
REQUESTS = sorted(MBM.glob("*/request*.yaml"))
JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


def test_the_vendored_files_are_there():
    assert len(SCENES) == len(REQUESTS) == 9
    assert {p.parent.name for p in SCENES} == {
        f"{f}_panda"
        for f in ("table_pick", "table_under_pick", "box", "bookshelf_small", "bookshelf_tall",
                  "bookshelf_thin", "cage")
    }  # fmt: skip


@pytest.mark.parametrize("path", SCENES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_vendored_scene_has_its_primitives(path):
    text = path.read_text()
    # the objects' primitive types, by line (robowflex writes one primitive per object)
    kinds = re.findall(r"^\s+(?:- )?type: (\w+)\s*$", text, flags=re.M)
    ids = re.findall(r"^\s+(?:- )?id: (\S+)\s*$", text, flags=re.M)
    read = read_planning_scene(path)
    assert len(read.scene.primitives) == len(kinds) == len(ids) > 0
    assert [type(p).__name__.lower() for p in read.scene.primitives] == kinds
    assert read.ids == tuple(ids)
    assert read.robot_model_name == "panda" and read.planning_frame == ""
    assert read.joint_positions["panda_finger_joint1"] == pytest.approx(0.0)
    assert np.allclose(read.base.homogeneous, np.eye(4))
    assert ap.load_planning_scene(path).primitives == read.scene.primitives
    assert read.scene.rho == 0.10 and read.scene.target == read.scene.primitives[0]


def test_a_box_pose_by_hand():
    # cage 1, object Cube1: position and quaternion [0, 0, z, w] (a rotation about z by
    # 2 atan2(z, w)), 7 cm edges
    scene = ap.load_planning_scene(MBM / "cage_panda" / "scene0001.yaml")
    box = scene.primitives[0]
    assert isinstance(box, ap.Box)
    z, w = -0.03996434360673529, 0.999201106504633
    yaw = 2 * math.atan2(z, w)
    Rz = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0],
                   [0, 0, 1]])  # fmt: skip
    assert np.allclose(box.center, [0.7444402652852363, -0.1411031622851692, 0.2599367587044526])
    assert np.allclose(box.R, Rz, atol=1e-12)
    assert np.allclose(box.size, [0.07, 0.07, 0.07])


def test_a_cylinder_takes_height_first():
    scene = ap.load_planning_scene(MBM / "table_pick_panda" / "scene0001.yaml")
    can = scene.primitives[0]  # Can1: dimensions [0.12, 0.03] = [height, radius]
    assert isinstance(can, ap.Cylinder)
    assert (can.height, can.radius) == (0.12, 0.03)
    assert np.allclose(can.R[:, 2], [0, 0, 1])  # standing: its axis the local z


@pytest.mark.parametrize("path", REQUESTS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_vendored_request_by_joint_name(path, panda):
    text = path.read_text()
    req = load_motion_request(path, panda)
    assert req.joint_names == tuple(JOINTS) and req.group_name == "panda_arm"
    assert req.q_start.shape == req.q_goal.shape == (7,) and req.pose_goal is None
    # the goal by name: each "joint_name: J" entry's position, read from the text
    for j, name in enumerate(JOINTS):
        block = re.search(
            rf"- (?:joint_name: {name}\s+position: (\S+)|position: (\S+)\s+joint_name: {name})\b",
            text,
        )
        assert block is not None, name
        assert req.q_goal[j] == float(block.group(1) or block.group(2))
    assert np.array_equal(load_motion_request(path).q_goal, req.q_goal)  # no robot: same 7


def test_a_request_without_robot_uses_the_goals_joints():
    req = ap.load_motion_request(MBM / "cage_panda" / "request0001.yaml")
    assert req.joint_names == tuple(JOINTS)
    assert np.allclose(req.q_start, [0, -0.785, 0, -2.356, 0, 1.571, 0.785])  # fingers left


# ----- small files: composition, formats, errors --------------------------------------------

HEAD = "robot_model_name: arm\n"


def write(tmp_path: Path, text: str, name: str = "scene0001.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def quat(R: np.ndarray) -> list[float]:
    q = pin.Quaternion(R)
    return [q.x, q.y, q.z, q.w]


def test_the_object_pose_frame_and_base_compose(tmp_path):
    rng = np.random.default_rng(3)
    T = [pin.SE3.Random() for _ in range(4)]  # base, frame, object, primitive
    for t in T:
        t.translation = rng.uniform(-1, 1, 3)

    def pose(t, keys=("position", "orientation")):
        return f"{{{keys[0]}: {t.translation.tolist()}, {keys[1]}: {quat(t.rotation)}}}"

    text = f"""{HEAD}robot_state:
  multi_dof_joint_state:
    joint_names: [virtual_joint]
    transforms: [{pose(T[0], ("translation", "rotation"))}]
fixed_frame_transforms:
  - header: {{frame_id: world}}
    child_frame_id: table
    transform: {pose(T[1], ("translation", "rotation"))}
world:
  collision_objects:
    - id: thing
      header: {{frame_id: table}}
      pose: {pose(T[2])}
      primitives: [{{type: sphere, dimensions: [0.1]}}, {{type: box, dimensions: [1, 2, 3]}}]
      primitive_poses: [{pose(T[3])}, {{position: {{x: 1, y: 2, z: 3}}, orientation: [0, 0, 0, 0]}}]
    - id: post
      header: {{frame_id: world}}
      primitives: [{{type: 3, dimensions: [0.5, 0.2]}}]
      primitive_poses: [{{position: [0, 0, 0.25]}}]
"""
    read = read_planning_scene(write(tmp_path, text))
    sphere, box, post = read.scene.primitives
    expect = T[0].inverse() * T[1] * T[2] * T[3]
    assert np.allclose(sphere.center, expect.translation, atol=1e-12)
    expect_box = T[0].inverse() * T[1] * T[2] * pin.SE3(np.eye(3), np.array([1.0, 2.0, 3.0]))
    assert np.allclose(box.center, expect_box.translation, atol=1e-12)
    assert np.allclose(box.R, expect_box.rotation, atol=1e-12)  # [0, 0, 0, 0]: identity
    assert isinstance(post, ap.Cylinder) and (post.height, post.radius) == (0.5, 0.2)
    assert np.allclose(
        post.center, (T[0].inverse() * pin.SE3(np.eye(3), np.array([0, 0, 0.25]))).translation
    )
    assert read.ids == ("thing/0", "thing/1", "post") and read.planning_frame == "world"
    target = ap.load_planning_scene(write(tmp_path, text), target="post", rho=0.2)
    assert target.primitives[0] == post and target.rho == 0.2


def test_unknown_fields_are_ignored(tmp_path):
    text = (
        HEAD
        + "colors: [1, 2]\nworld:\n  future_field: 3\n  collision_objects:\n"
        + (
            "    - {id: a, new: x, primitives: [{type: box, dimensions: [1, 1, 1], extra: 1}],\n"
            "       primitive_poses: [{position: [0, 0, 0], orientation: [0, 0, 0, 1]}]}\n"
        )
    )
    assert len(ap.load_planning_scene(write(tmp_path, text)).primitives) == 1


OBJECT = (
    "    - id: {id}\n      primitives: [{prim}]\n      primitive_poses: [{{position: [0, 0, 0]}}]\n"
)


@pytest.mark.parametrize(
    "world, field, words",
    [
        (OBJECT.format(id="a", prim="{type: box, dimensions: [1, 1, 1]}")
         + "    - id: rock\n      meshes: [{vertices: [], triangles: []}]\n",
         "world.collision_objects[1].meshes",
         "meshes are not supported; allowed: box, sphere, cylinder"),
        (OBJECT.format(id="c", prim="{type: cone, dimensions: [1, 1]}"),
         "world.collision_objects[0].primitives[0].type", "cones are not supported"),
        (OBJECT.format(id="c", prim="{type: 4, dimensions: [1, 1]}"),
         "world.collision_objects[0].primitives[0].type", "cones are not supported"),
        ("    - id: floor\n      planes: [{coef: [0, 0, 1, 0]}]\n",
         "world.collision_objects[0].planes", "planes are not supported"),
        (OBJECT.format(id="b", prim="{type: box, dimensions: [1, 1]}"),
         "world.collision_objects[0].primitives[0].dimensions", "must have 3 numbers"),
        (OBJECT.format(id="b", prim="{type: sphere, dimensions: [-1]}"),
         "world.collision_objects[0].primitives[0].dimensions", "must be > 0"),
        (OBJECT.format(id="b", prim="{type: box, dimensions: [1, one, 1]}"),
         "world.collision_objects[0].primitives[0].dimensions[1]", "must be a number"),
        (OBJECT.format(id="b", prim="{dimensions: [1]}"),
         "world.collision_objects[0].primitives[0].type", "missing"),
        ("    - id: q\n      primitives: [{type: sphere, dimensions: [1]}]\n"
         "      primitive_poses: [{orientation: [0, 0, 2, 0]}]\n",
         "world.collision_objects[0].primitive_poses[0].orientation", "norm 2"),
        ("    - id: q\n      primitives: [{type: sphere, dimensions: [1]}]\n",
         "world.collision_objects[0].primitive_poses", "0 poses for 1 primitives"),
        ("    - id: f\n      header: {frame_id: shelf}\n      primitives: []\n",
         "world.collision_objects[0].header.frame_id", "unknown frame 'shelf'"),
        ("    - id: r\n      operation: 1\n", "world.collision_objects[0].operation", "ADD"),
        ("    - 7\n", "world.collision_objects[0]", "must be a mapping"),
    ],
)  # fmt: skip
def test_a_bad_scene_names_the_file_and_the_field(tmp_path, world, field, words):
    path = write(tmp_path, HEAD + "world:\n  collision_objects:\n" + world)
    with pytest.raises(ap.ProblemFileError) as info:
        ap.load_planning_scene(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: {field}: "), msg
    assert words in msg and info.value.field == field and info.value.path == str(path)
    assert isinstance(info.value, ap.AmsipError)


@pytest.mark.parametrize(
    "text, field",
    [
        ("world: [\n  1, 2", "YAML"),
        ("- a\n- b\n", "world"),
        ("robot_model_name: arm\n", "world"),
    ],
)
def test_a_malformed_scene_file(tmp_path, text, field):
    path = write(tmp_path, text)
    with pytest.raises(ap.ProblemFileError, match=re.escape(f"{path}: {field}: ")):
        ap.load_planning_scene(path)


def test_a_missing_file(tmp_path):
    with pytest.raises(ap.ProblemFileError, match="file not found"):
        ap.load_planning_scene(tmp_path / "nowhere.yaml")
    with pytest.raises(ap.ProblemFileError, match="file not found"):
        ap.load_motion_request(tmp_path / "nowhere.yaml")


def request_text(start: dict, goal: dict | None = None, extra: str = "") -> str:
    lines = ["group_name: arm", "start_state:", "  joint_state:",
             f"    name: [{', '.join(start)}]",
             f"    position: [{', '.join(str(v) for v in start.values())}]"]  # fmt: skip
    if goal is not None:
        lines += ["goal_constraints:", "  - joint_constraints:"]
        lines += [f"      - {{joint_name: {k}, position: {v}}}" for k, v in goal.items()]
    return "\n".join(lines) + "\n" + extra


def test_a_request_with_extra_joints_in_the_robots_order(tmp_path, panda):
    start = {f"panda_joint{i}": 0.1 * i for i in (7, 6, 5, 4, 3, 2, 1)}
    start["panda_finger_joint1"] = 0.03
    goal = {f"panda_joint{i}": -0.1 * i for i in (3, 1, 2, 4, 5, 6, 7)}
    req = ap.load_motion_request(write(tmp_path, request_text(start, goal), "r.yaml"), panda)
    assert np.allclose(req.q_start, 0.1 * np.arange(1, 8))
    assert np.allclose(req.q_goal, -0.1 * np.arange(1, 8))
    assert req.joint_names == tuple(JOINTS) and req.group_name == "arm"


def test_a_missing_joint_is_named(tmp_path, panda):
    start = {f"panda_joint{i}": 0.0 for i in range(1, 8) if i != 3}
    goal = {f"panda_joint{i}": 0.0 for i in range(1, 8)}
    path = write(tmp_path, request_text(start, goal), "r.yaml")
    with pytest.raises(
        ap.ProblemFileError, match=r"start_state.joint_state: no position for joint 'panda_joint3'"
    ):
        ap.load_motion_request(path, panda)
    start["panda_joint3"] = 0.0
    del goal["panda_joint5"]
    path = write(tmp_path, request_text(start, goal), "r.yaml")
    with pytest.raises(
        ap.ProblemFileError, match=r"joint_constraints: no constraint on joint 'panda_joint5'"
    ):
        ap.load_motion_request(path, panda)


def test_a_request_without_goal_or_start(tmp_path):
    start = {"j1": 0.0}
    with pytest.raises(ap.ProblemFileError, match="goal_constraints: missing"):
        ap.load_motion_request(write(tmp_path, request_text(start), "r.yaml"))
    with pytest.raises(ap.ProblemFileError, match="start_state: missing"):
        ap.load_motion_request(write(tmp_path, "group_name: arm\n", "r.yaml"))
    bad = request_text({"j1": 0.0, "j2": True}, {"j1": 0.0})
    with pytest.raises(
        ap.ProblemFileError, match=r"start_state.joint_state.position\[1\]: must be a number"
    ):
        ap.load_motion_request(write(tmp_path, bad, "r.yaml"))


def test_a_pose_goal(tmp_path):
    extra = """goal_constraints:
  - position_constraints:
      - header: {frame_id: world}
        link_name: hand
        target_point_offset: {x: 0, y: 0, z: 0.1}
        constraint_region:
          primitives: [{type: sphere, dimensions: [0.01]}]
          primitive_poses: [{position: [0.5, 0.1, 0.4], orientation: [0, 0, 0, 1]}]
    orientation_constraints:
      - link_name: hand
        orientation: [1, 0, 0, 0]
        absolute_x_axis_tolerance: 0.1
        absolute_y_axis_tolerance: 0.2
        absolute_z_axis_tolerance: 0.3
"""
    text = request_text({"j1": 0.2, "j2": 0.3}) + extra
    req = ap.load_motion_request(write(tmp_path, text, "r.yaml"))
    assert req.q_goal is None and req.joint_names == ("j1", "j2")
    goal = req.pose_goal
    assert goal.link == "hand" and goal.frame == "world" and goal.position_tolerance_m == 0.01
    assert np.allclose(goal.position, [0.5, 0.1, 0.4]) and np.allclose(goal.offset, [0, 0, 0.1])
    assert np.allclose(goal.rotation, np.diag([1, -1, -1]))  # x, y, z, w = 1, 0, 0, 0: pi about x
    assert np.allclose(goal.orientation_tolerance_rad, [0.1, 0.2, 0.3])
    assert np.allclose(goal.pose.translation, goal.position)
