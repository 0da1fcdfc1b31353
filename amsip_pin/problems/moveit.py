"""MoveIt's YAML files: a moveit_msgs/PlanningScene as an `ap.Scene`, a MotionPlanRequest as
its start and goal.

This is the format MotionBenchMaker ships its problems in (``sceneNNNN.yaml``,
``requestNNNN.yaml``), the YAML of the ROS messages as robowflex writes them.

**Scenes.** ``world.collision_objects`` become primitives, in the file's order, one per
entry of each object's ``primitives``. MoveIt's ``SolidPrimitive`` dimensions: BOX
``[x, y, z]`` (edge lengths), SPHERE ``[radius]``, CYLINDER ``[height, radius]`` (height
first; the axis is the local z, centred: `ap.Cylinder`); the type is a name ("box") or
the message constant (1 box, 2 sphere, 3 cylinder). A primitive's world pose is

    T_base^-1 * T_frame * T_object * T_primitive

with T_primitive its ``primitive_poses`` entry, T_object the object's ``pose`` (ROS Noetic's
field; identity where absent), T_frame its ``header.frame_id`` from ``fixed_frame_transforms``
(identity for "" and the planning frame), and T_base the robot's root placement in the
planning frame (the ``robot_state``'s single multi-DOF "virtual" joint; identity when absent),
so that the scene is in the robot's base frame, where amsip_pin's robots stand. A pose is
``position`` ``[x, y, z]`` (or ``{x:, y:, z:}``) and ``orientation`` as a quaternion ``[x, y,
z, w]`` (or ``{x:, y:, z:, w:}``); an all-zero quaternion is the identity (MoveIt's rule), any
other is normalised if its norm is within 1 % of 1.

Refused with a `ProblemFileError` naming the file and the field: text that is not YAML, a
missing or malformed field, meshes, planes, cones, prisms, an octomap, an operation other
than ADD / APPEND, a frame the file does not define. Unknown fields are ignored, and so is
the ``allowed_collision_matrix`` (a robot's self pairs come from its SRDF).

**The scene's conventions.** `Scene.rho` (the potential's range, AMSIP's eq 6) is not in
MoveIt's message: it is the ``rho`` argument (default `DEFAULT_RHO`, the `ap.Scene`
default). The first primitive is `ap.Scene`'s target object only by convention: a MoveIt
scene marks no workpiece (MotionBenchMaker's goals are joint configurations), so the first
primitive is the file's first object unless ``target=`` names the object to put first.

**Requests.** The start is ``start_state.joint_state`` (by joint name), the goal the first
``goal_constraints`` entry: its ``joint_constraints`` (a joint goal, MotionBenchMaker's
kind) and its ``position_constraints`` / ``orientation_constraints`` (a pose goal), where
given. With a robot the joints are the robot's (`Robot.model.names`, its q order): extra
joints in the file (the fingers) are ignored and a robot joint the file lacks is an error
naming it.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from ..avoidance.scene import Box, Cylinder, Scene, Sphere
from ..exceptions import AmsipError, ProblemFileError
from ..kinematics.robot import Robot, check_robot

#: `Scene.rho` [m] of a scene read from a file (MoveIt has no such field): `ap.Scene`'s.
DEFAULT_RHO = 0.10
#: SolidPrimitive's type constants (shape_msgs) and names.
PRIMITIVE_NAMES = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone", 5: "prism"}
SUPPORTED = ("box", "sphere", "cylinder")
#: CollisionObject operations accepted in a full scene: ADD (0) and APPEND (2).
OPERATIONS = {0: "add", 2: "append"}
#: A quaternion whose norm is this far from 1 is refused (robowflex writes unit ones).
QUATERNION_TOL = 0.01


def _yaml_load(path: Path) -> Any:
    import yaml

    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    try:
        text = path.read_bytes()
    except FileNotFoundError:
        raise ProblemFileError(path, "", "file not found") from None
    except OSError as exc:
        raise ProblemFileError(path, "", f"cannot be read: {exc}") from None
    try:
        return yaml.load(text, Loader=loader)  # noqa: S506 - a safe loader
    except yaml.YAMLError as exc:
        raise ProblemFileError(path, "YAML", f"not valid YAML: {exc}") from None


class _Reader:
    """Field access with errors naming the file and the field's path."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, field: str, message: str) -> ProblemFileError:
        return ProblemFileError(self.path, field, message)

    def mapping(self, value: object, field: str) -> Mapping:
        if not isinstance(value, Mapping):
            raise self.fail(field, f"must be a mapping, got {_kind(value)}")
        return value

    def get(self, m: Mapping, key: str, field: str, default: object = ...) -> Any:
        if key in m and m[key] is not None:
            return m[key]
        if default is ...:
            raise self.fail(_join(field, key), "missing")
        return default

    def sequence(self, value: object, field: str) -> list:
        if value is None:
            return []
        if isinstance(value, str | bytes | Mapping) or not isinstance(value, Sequence):
            raise self.fail(field, f"must be a list, got {_kind(value)}")
        return list(value)

    def number(self, value: object, field: str) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(field, f"must be a number, got {_kind(value)}")
        x = float(value)
        if not math.isfinite(x):
            raise self.fail(field, f"must be finite, got {value!r}")
        return x

    def numbers(self, value: object, field: str, keys: str, n: int | None = None) -> np.ndarray:
        """A list of numbers, or a mapping with the `keys` (e.g. "xyz")."""
        if isinstance(value, Mapping):
            missing = [k for k in keys if k not in value]
            if missing:
                raise self.fail(field, f"missing {', '.join(missing)} (has {', '.join(value)})")
            items = [value[k] for k in keys]
        else:
            items = self.sequence(value, field)
            want = len(keys) if n is None else n
            if len(items) != want:
                raise self.fail(field, f"must have {want} numbers, got {len(items)}")
        return np.array([self.number(x, f"{field}[{i}]") for i, x in enumerate(items)])

    def text(self, value: object, field: str) -> str:
        if not isinstance(value, str):
            raise self.fail(field, f"must be a string, got {_kind(value)}")
        return value

    # ----- poses ------------------------------------------------------------------------------
    def rotation(self, value: object, field: str) -> np.ndarray:
        """A quaternion x, y, z, w as a rotation matrix."""
        x, y, z, w = self.numbers(value, field, "xyzw")
        norm = math.sqrt(x * x + y * y + z * z + w * w)
        if norm == 0.0:  # MoveIt: an empty quaternion is the identity
            return np.eye(3)
        if abs(norm - 1.0) > QUATERNION_TOL:
            raise self.fail(
                field, f"quaternion [x, y, z, w] = {[x, y, z, w]} has norm {norm:.6g}, not 1"
            )
        return pin.Quaternion(w / norm, x / norm, y / norm, z / norm).toRotationMatrix()

    def pose(self, value: object, field: str) -> pin.SE3:
        """A geometry_msgs/Pose (position, orientation; either may be absent: 0, identity)."""
        m = self.mapping(value, field)
        p = m.get("position")
        q = m.get("orientation")
        t = np.zeros(3) if p is None else self.numbers(p, _join(field, "position"), "xyz")
        R = np.eye(3) if q is None else self.rotation(q, _join(field, "orientation"))
        return pin.SE3(R, t)

    def transform(self, value: object, field: str) -> pin.SE3:
        """A geometry_msgs/Transform (translation, rotation)."""
        m = self.mapping(value, field)
        p, q = m.get("translation"), m.get("rotation")
        t = np.zeros(3) if p is None else self.numbers(p, _join(field, "translation"), "xyz")
        R = np.eye(3) if q is None else self.rotation(q, _join(field, "rotation"))
        return pin.SE3(R, t)


def _join(field: str, key: str) -> str:
    return f"{field}.{key}" if field else key


def _kind(value: object) -> str:
    return "nothing" if value is None else f"{type(value).__name__} {value!r:.60}"


# ----- planning scenes ----------------------------------------------------------------------


class PlanningSceneFile(NamedTuple):
    """What `read_planning_scene` reads of a moveit_msgs/PlanningScene."""

    scene: Scene  # the obstacles, in the robot's base frame (module docstring)
    ids: tuple[str, ...]  # one per primitive: its object's id ("id/k": the k-th of several)
    name: str  # the scene's name
    robot_model_name: str  # "" where absent
    joint_positions: dict[str, float]  # robot_state.joint_state {joint: position}
    base: pin.SE3  # the robot's root placement in the planning frame (T_base)
    planning_frame: str  # "" where the file names none
    path: Path  # the file


def read_planning_scene(
    path: str | os.PathLike, *, rho: float = DEFAULT_RHO, target: str | None = None
) -> PlanningSceneFile:
    """Read a moveit_msgs/PlanningScene YAML file (the module docstring says how).

    Args:
        path: The file.
        rho: The scene's potential range [m] (`Scene.rho`; not part of MoveIt's message).
        target: The id of the object to put first (the scene's target object); None: the
            file's order.

    Raises:
        ProblemFileError: The file is missing, not YAML, malformed or holds an unsupported
            object; the message names the file and the field.
    """
    path = Path(path)
    r = _Reader(path)
    top = _yaml_load(path)
    if not isinstance(top, Mapping) or "world" not in top:
        raise r.fail(
            "world", "missing: not a moveit_msgs/PlanningScene (its objects are under world:)"
        )
    frames, planning_frame = _fixed_frames(r, top)
    state = r.mapping(top.get("robot_state") or {}, "robot_state")
    joints = _joint_state(r, state.get("joint_state") or {}, "robot_state.joint_state")
    base = _root_placement(r, state.get("multi_dof_joint_state") or {})
    world = r.mapping(top["world"] or {}, "world")
    _no_octomap(r, world)
    objects = r.sequence(world.get("collision_objects"), "world.collision_objects")
    to_base = base.inverse()
    prims: list[tuple[str, Box | Sphere | Cylinder]] = []
    for i, obj in enumerate(objects):
        prims += _collision_object(r, obj, f"world.collision_objects[{i}]", i, frames, to_base)
    if target is not None:
        if not any(oid.split("/")[0] == target for oid, _ in prims):
            ids = dict.fromkeys(oid.split("/")[0] for oid, _ in prims)
            raise r.fail("target", f"no object {target!r}; objects: {', '.join(ids) or 'none'}")
        prims.sort(key=lambda item: item[0].split("/")[0] != target)  # stable: target first
    try:
        scene = Scene([p for _, p in prims], rho=rho)
    except AmsipError as exc:  # rho
        raise r.fail("rho", str(exc)) from None
    return PlanningSceneFile(
        scene=scene,
        ids=tuple(oid for oid, _ in prims),
        name=str(top.get("name") or ""),
        robot_model_name=str(top.get("robot_model_name") or ""),
        joint_positions=joints,
        base=base,
        planning_frame=planning_frame,
        path=path,
    )


def load_planning_scene(
    path: str | os.PathLike, *, rho: float = DEFAULT_RHO, target: str | None = None
) -> Scene:
    """A moveit_msgs/PlanningScene YAML file as an `ap.Scene` (`read_planning_scene`'s
    ``.scene``): its collision objects' boxes, spheres and cylinders in the robot's base
    frame, in the file's order (or `target` first), with potential range `rho` [m]."""
    return read_planning_scene(path, rho=rho, target=target).scene


def _fixed_frames(r: _Reader, top: Mapping) -> tuple[dict[str, pin.SE3], str]:
    """{frame: its placement in the planning frame} of ``fixed_frame_transforms`` ("" and
    the planning frame: identity), and the planning frame's name."""
    items = r.sequence(top.get("fixed_frame_transforms"), "fixed_frame_transforms")
    planning = ""
    frames: dict[str, pin.SE3] = {}
    for i, item in enumerate(items):
        field = f"fixed_frame_transforms[{i}]"
        m = r.mapping(item, field)
        header = r.mapping(m.get("header") or {}, _join(field, "header"))
        parent = str(header.get("frame_id") or "")
        if parent and planning and parent != planning:
            raise r.fail(
                _join(field, "header.frame_id"),
                f"{parent!r}: fixed frames must be given in one planning frame ({planning!r})",
            )
        planning = planning or parent
        child = r.text(r.get(m, "child_frame_id", field), _join(field, "child_frame_id"))
        frames[child] = r.transform(m.get("transform") or {}, _join(field, "transform"))
    frames[""] = pin.SE3.Identity()
    if planning:
        frames[planning] = pin.SE3.Identity()
    return frames, planning


def _joint_state(r: _Reader, value: object, field: str) -> dict[str, float]:
    """A sensor_msgs/JointState as {name: position}."""
    m = r.mapping(value, field)
    names = r.sequence(m.get("name"), _join(field, "name"))
    positions = r.sequence(m.get("position"), _join(field, "position"))
    if len(names) != len(positions):
        raise r.fail(
            _join(field, "position"),
            f"{len(positions)} positions for {len(names)} joint names",
        )
    out: dict[str, float] = {}
    for i, (n, x) in enumerate(zip(names, positions, strict=True)):
        name = r.text(n, f"{field}.name[{i}]")
        out[name] = r.number(x, f"{field}.position[{i}]")
    return out


def _root_placement(r: _Reader, value: object) -> pin.SE3:
    """The robot's root placement: the transform of the multi-DOF joint state's one joint
    (MoveIt's virtual joint); identity without one."""
    field = "robot_state.multi_dof_joint_state"
    m = r.mapping(value, field)
    names = r.sequence(m.get("joint_names"), _join(field, "joint_names"))
    transforms = r.sequence(m.get("transforms"), _join(field, "transforms"))
    if not names and not transforms:
        return pin.SE3.Identity()
    if len(names) != 1 or len(transforms) != 1:
        raise r.fail(
            field,
            f"{len(names)} joint names and {len(transforms)} transforms; supported: one "
            "(the virtual joint placing the robot's root) or none",
        )
    return r.transform(transforms[0], _join(field, "transforms[0]"))


def _no_octomap(r: _Reader, world: Mapping) -> None:
    octomap = world.get("octomap")
    if not isinstance(octomap, Mapping):
        return
    inner = octomap.get("octomap")
    data = inner.get("data") if isinstance(inner, Mapping) else None
    if data:
        raise r.fail(
            "world.octomap", "octomaps are not supported; allowed: box, sphere, cylinder objects"
        )


def _collision_object(
    r: _Reader, obj: object, field: str, i: int, frames: dict[str, pin.SE3], to_base: pin.SE3
) -> list[tuple[str, Box | Sphere | Cylinder]]:
    """The primitives of the i-th moveit_msgs/CollisionObject, in the robot's base frame."""
    m = r.mapping(obj, field)
    oid = str(m.get("id") or f"object{i}")
    for key, what in (("meshes", "meshes"), ("planes", "planes")):
        if r.sequence(m.get(key), _join(field, key)):
            raise r.fail(
                _join(field, key),
                f"{what} are not supported; allowed: {', '.join(SUPPORTED)} (object {oid!r})",
            )
    op = m.get("operation", 0)
    if isinstance(op, str):
        op = {"add": 0, "remove": 1, "append": 2, "move": 3}.get(op.lower(), op)
    if op not in OPERATIONS:
        raise r.fail(
            _join(field, "operation"),
            f"{op!r} is not supported in a scene file; allowed: ADD (0), APPEND (2)",
        )
    header = r.mapping(m.get("header") or {}, _join(field, "header"))
    frame = str(header.get("frame_id") or "")
    if frame not in frames:
        known = ", ".join(repr(f) for f in frames if f)
        raise r.fail(
            _join(field, "header.frame_id"),
            f"unknown frame {frame!r}; frames of this file: {known or 'none'} (and '')",
        )
    T = to_base * frames[frame]
    if m.get("pose") is not None:
        T = T * r.pose(m["pose"], _join(field, "pose"))
    primitives = r.sequence(m.get("primitives"), _join(field, "primitives"))
    poses = r.sequence(m.get("primitive_poses"), _join(field, "primitive_poses"))
    if len(poses) != len(primitives):
        raise r.fail(
            _join(field, "primitive_poses"),
            f"{len(poses)} poses for {len(primitives)} primitives (one each)",
        )
    out: list[tuple[str, Box | Sphere | Cylinder]] = []
    for k, (prim, pose) in enumerate(zip(primitives, poses, strict=True)):
        M = T * r.pose(pose, f"{field}.primitive_poses[{k}]")
        name = oid if len(primitives) == 1 else f"{oid}/{k}"
        out.append((name, _primitive(r, prim, f"{field}.primitives[{k}]", M, oid)))
    return out


def _primitive(r: _Reader, prim: object, field: str, M: pin.SE3, oid: str):
    """One shape_msgs/SolidPrimitive placed at M."""
    m = r.mapping(prim, field)
    kind = r.get(m, "type", field)
    if isinstance(kind, int) and not isinstance(kind, bool):
        kind = PRIMITIVE_NAMES.get(kind, kind)
    if not isinstance(kind, str) or kind.lower() not in SUPPORTED:
        what = f"{kind}s are" if isinstance(kind, str) else f"type {kind!r} is"
        raise r.fail(
            _join(field, "type"),
            f"{what} not supported; allowed: {', '.join(SUPPORTED)} (object {oid!r})",
        )
    kind = kind.lower()
    n = {"box": 3, "sphere": 1, "cylinder": 2}[kind]
    meaning = {"box": "[x, y, z]", "sphere": "[radius]", "cylinder": "[height, radius]"}[kind]
    dims_field = _join(field, "dimensions")
    dims = r.numbers(r.get(m, "dimensions", field), dims_field, "", n=n)
    if np.any(dims <= 0):
        raise r.fail(dims_field, f"a {kind}'s {meaning} must be > 0 [m], got {dims.tolist()}")
    center = tuple(np.array(M.translation).tolist())
    R = tuple(map(tuple, np.array(M.rotation).tolist()))
    try:
        if kind == "box":
            return Box(center, tuple(dims.tolist()), R)
        if kind == "sphere":
            return Sphere(center, float(dims[0]))
        return Cylinder(center, radius=float(dims[1]), height=float(dims[0]), rotation=R)
    except AmsipError as exc:  # too large, ...
        raise r.fail(field, str(exc)) from None


# ----- motion plan requests -----------------------------------------------------------------


class PoseGoal(NamedTuple):
    """A pose goal: the first position and orientation constraints of a goal. `position` is
    the centre of the constraint region's first primitive (in `frame`), where the link's
    point (its origin plus `offset`, in the link's frame) must be."""

    link: str  # the constrained link (link_name)
    frame: str  # the constraints' header.frame_id
    position: np.ndarray | None  # (3,) [m], None without a position constraint
    offset: np.ndarray  # (3,) [m] target_point_offset (zeros where absent)
    position_tolerance_m: float | None  # a sphere region's radius, a box's largest half edge
    rotation: np.ndarray | None  # (3, 3) the target rotation, None without one
    orientation_tolerance_rad: np.ndarray | None  # (3,) absolute x, y, z axis tolerances

    @property
    def pose(self) -> pin.SE3 | None:
        """The target pose (`pin.SE3`) when both position and rotation are given."""
        if self.position is None or self.rotation is None:
            return None
        return pin.SE3(self.rotation, self.position)


class MotionRequest(NamedTuple):
    """A MotionPlanRequest's start and goal (`load_motion_request`)."""

    q_start: np.ndarray  # (n,) [rad] the start, in joint_names order
    q_goal: np.ndarray | None  # (n,) [rad] the joint goal, None for a pose goal only
    pose_goal: PoseGoal | None  # the pose goal, or None
    joint_names: tuple[str, ...]  # the joints of q: the robot's, without one the goal's
    group_name: str  # the planning group ("" where absent)
    path: Path  # the file


def robot_joint_names(robot: Robot) -> tuple[str, ...]:
    """The joints of a robot's q, in order (its model's joints but the universe)."""
    return tuple(str(n) for n in robot.model.names[1:])


def load_motion_request(path: str | os.PathLike, robot: Robot | None = None) -> MotionRequest:
    """A moveit_msgs/MotionPlanRequest YAML file's start and goal (module docstring).

    Args:
        path: The file.
        robot: The robot whose joints q holds, in its order (`Robot.model.names`); extra
            joints of the file are ignored. None: the joint goal's joints in the file's
            order (all of the start state's without a joint goal).

    Raises:
        ProblemFileError: The file is missing, not YAML or malformed, has no goal, or lacks
            a joint of the robot (in the start state or the joint goal); the message names
            the file, the field and the joint.
    """
    path = Path(path)
    r = _Reader(path)
    if robot is not None:
        robot = check_robot(robot)
    top = _yaml_load(path)
    if not isinstance(top, Mapping) or "start_state" not in top:
        raise r.fail(
            "start_state", "missing: not a moveit_msgs/MotionPlanRequest with a start state"
        )
    start_state = r.mapping(top["start_state"] or {}, "start_state")
    start = _joint_state(r, start_state.get("joint_state") or {}, "start_state.joint_state")
    goals = r.sequence(top.get("goal_constraints"), "goal_constraints")
    if not goals:
        raise r.fail("goal_constraints", "missing: the request has no goal")
    goal = r.mapping(goals[0], "goal_constraints[0]")
    joint_goal = _joint_goal(r, goal)
    pose_goal = _pose_goal(r, goal)
    if joint_goal is None and pose_goal is None:
        raise r.fail(
            "goal_constraints[0]",
            "no joint_constraints nor position / orientation constraints",
        )
    if robot is not None:
        names = robot_joint_names(robot)
    elif joint_goal is not None:
        names = tuple(joint_goal)
    else:
        names = tuple(start)
    for name in names:
        if name not in start:
            raise r.fail(
                "start_state.joint_state",
                f"no position for joint {name!r} of the robot; the file has: " + ", ".join(start),
            )
        if joint_goal is not None and name not in joint_goal:
            raise r.fail(
                "goal_constraints[0].joint_constraints",
                f"no constraint on joint {name!r} of the robot; the file constrains: "
                + ", ".join(joint_goal),
            )
    q_start = np.array([start[n] for n in names])
    q_goal = None if joint_goal is None else np.array([joint_goal[n] for n in names])
    return MotionRequest(
        q_start=q_start,
        q_goal=q_goal,
        pose_goal=pose_goal,
        joint_names=names,
        group_name=str(top.get("group_name") or ""),
        path=path,
    )


def _joint_goal(r: _Reader, goal: Mapping) -> dict[str, float] | None:
    field = "goal_constraints[0].joint_constraints"
    items = r.sequence(goal.get("joint_constraints"), field)
    if not items:
        return None
    out: dict[str, float] = {}
    for i, item in enumerate(items):
        m = r.mapping(item, f"{field}[{i}]")
        name = r.text(r.get(m, "joint_name", f"{field}[{i}]"), f"{field}[{i}].joint_name")
        out[name] = r.number(r.get(m, "position", f"{field}[{i}]"), f"{field}[{i}].position")
    return out


def _pose_goal(r: _Reader, goal: Mapping) -> PoseGoal | None:
    field = "goal_constraints[0]"
    positions = r.sequence(goal.get("position_constraints"), _join(field, "position_constraints"))
    rotations = r.sequence(
        goal.get("orientation_constraints"), _join(field, "orientation_constraints")
    )
    if not positions and not rotations:
        return None
    link = frame = ""
    position = tolerance = rotation = rot_tol = None
    offset = np.zeros(3)
    if positions:
        f = f"{field}.position_constraints[0]"
        m = r.mapping(positions[0], f)
        link = r.text(r.get(m, "link_name", f), _join(f, "link_name"))
        frame = str(r.mapping(m.get("header") or {}, _join(f, "header")).get("frame_id") or "")
        region = r.mapping(r.get(m, "constraint_region", f), _join(f, "constraint_region"))
        poses = r.sequence(
            region.get("primitive_poses"), _join(f, "constraint_region.primitive_poses")
        )
        if not poses:
            raise r.fail(_join(f, "constraint_region.primitive_poses"), "missing: no target")
        position = np.array(
            r.pose(poses[0], _join(f, "constraint_region.primitive_poses[0]")).translation
        )
        if m.get("target_point_offset") is not None:
            offset = r.numbers(m["target_point_offset"], _join(f, "target_point_offset"), "xyz")
        prims = r.sequence(region.get("primitives"), _join(f, "constraint_region.primitives"))
        if prims:
            pf = _join(f, "constraint_region.primitives[0]")
            p = r.mapping(prims[0], pf)
            raw = r.sequence(p.get("dimensions"), _join(pf, "dimensions"))
            dims = [r.number(d, f"{pf}.dimensions[{i}]") for i, d in enumerate(raw)]
            kind = p.get("type")
            kind = PRIMITIVE_NAMES.get(kind, kind) if isinstance(kind, int) else kind
            if dims:
                tolerance = dims[0] if kind == "sphere" else 0.5 * max(dims)
    if rotations:
        f = f"{field}.orientation_constraints[0]"
        m = r.mapping(rotations[0], f)
        name = r.text(r.get(m, "link_name", f), _join(f, "link_name"))
        if link and name != link:
            raise r.fail(
                _join(f, "link_name"),
                f"{name!r}: position and orientation constrain different links ({link!r})",
            )
        link = name
        frame = frame or str(
            r.mapping(m.get("header") or {}, _join(f, "header")).get("frame_id") or ""
        )
        rotation = r.rotation(r.get(m, "orientation", f), _join(f, "orientation"))
        rot_tol = np.array(
            [
                r.number(
                    m.get(f"absolute_{a}_axis_tolerance", 0.0), f"{f}.absolute_{a}_axis_tolerance"
                )
                for a in "xyz"
            ]
        )
    return PoseGoal(link, frame, position, offset, tolerance, rotation, rot_tol)
