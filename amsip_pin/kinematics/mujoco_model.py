"""The robot's URDF and a scene as a MuJoCo model: what the MuJoCo plant simulates and what a
law on MuJoCo's kinematics (the mink peer) reads, built here beside the URDF loader.

The robot's URDF goes in through `mujoco.MjSpec` (`mujoco_spec`):

- ``package://`` and relative mesh paths are resolved to files (the robot's
  `package_dirs`, the URDF's folder). MuJoCo reads STL and OBJ meshes, not COLLADA (DAE):
  visual geometry is discarded (``discardvisual``; a viewer shows the collision geometry),
  and a DAE *collision* mesh is replaced by an STL/OBJ file of the same name beside it, else
  converted by trimesh, else dropped; each such replacement is reported in
  `MujocoModel.mesh_fallbacks`. MuJoCo collides a mesh as its convex hull.
- ``fusestatic`` is off, so every URDF link is a MuJoCo body of the same name (the hand and
  link-point frames of the package among them); bodies without an ``<inertial>`` weigh
  nothing, as in Pinocchio (``inertiafromgeom`` off).
- Joints the `Robot` does not move (the Panda's fingers, ``locked_joints``) become fixed
  joints at the value the Robot holds them at (0 clipped into their limits), so MuJoCo's
  joints are exactly the Robot's (`MujocoModel.qpos` maps the Robot's joint order to qpos).
- The URDF's joint limits are MuJoCo joint limits, its effort limits MuJoCo's
  ``actfrcrange``, its ``damping`` and ``friction`` MuJoCo's joint damping and friction loss;
  gravity is Pinocchio's.

The scene's primitives (Sphere, Box, Capsule, Cylinder; the target object too) are static
world geoms named ``amsip_obstacle_<i>``. Contacts: a robot geom collides with an obstacle
geom (contype 1 / conaffinity 0 on the robot, contype 0 / conaffinity 1 on the obstacles);
robot self-contacts are off. A zero-radius Capsule (a segment) gets a radius of
`MIN_RADIUS_M`; a Cylinder is MuJoCo's (size [radius, half-height], axis its local z).

A model for inverse kinematics (``ik=True``, the mink peer's) differs in three ways, none
of which moves a geom: robot self-contacts are on (robot conaffinity 1: the law picks its
own self pairs), the obstacles sit on a static mocap body ``amsip_scene`` at the origin
(mink skips the geom pairs whose bodies are welded or parent and child, and the world is
the parent of the base's first moving link: on the world itself the obstacles would never
be checked against it), and a site `HAND_SITE` marks the hand frame.

The primitives are read by their fields (center, radius, size, a, b, height, R), not by
their classes: the scene lives in `amsip_pin.avoidance`, a layer above this one.

`mujoco` is imported when a model is built (`require_mujoco`), so the package imports
without it.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pinocchio as pin

from ..exceptions import RobotLoadError, SettingError
from .robot import Robot

#: MuJoCo's floor version (MjSpec's URDF import, mj_geomDistance, the pid actuator with
#: position and velocity setpoints) and the extra that installs it.
MUJOCO_MIN_VERSION = (4, 1)
MUJOCO_EXTRA = "pip install amsip_pin[mujoco]"
#: Radius [m] given to a zero-radius Capsule obstacle (MuJoCo geoms need a positive size).
MIN_RADIUS_M = 1e-4
#: Mesh files MuJoCo reads.
MESH_SUFFIXES = (".stl", ".obj", ".msh")
#: Name prefix of the obstacle geoms.
OBSTACLE = "amsip_obstacle_"
#: Name of the site at the robot's hand frame in a model for IK (`build_model`).
HAND_SITE = "amsip_hand"
#: Name of the mocap body that carries the obstacles in a model for IK.
SCENE_BODY = "amsip_scene"


class SceneLike(Protocol):
    """What this module reads of an `amsip_pin.Scene`: its primitives."""

    @property
    def primitives(self) -> Sequence[Any]: ...


def require_mujoco(setting: str = "plant", value: str = "mujoco", extra: str = MUJOCO_EXTRA) -> Any:
    """The `mujoco` module, else a SettingError naming the setting that needs it and the
    extra that installs it: not installed, or older than `MUJOCO_MIN_VERSION`."""
    floor = f"{MUJOCO_MIN_VERSION[0]}.{MUJOCO_MIN_VERSION[1]}"
    try:
        import mujoco
    except ImportError as exc:
        raise SettingError(
            setting,
            value,
            f"an installed MuJoCo: {extra} (or pip install 'mujoco>={floor}'); "
            f"import failed: {exc}",
        ) from None
    version = tuple(int(p) for p in mujoco.__version__.split(".")[:2] if p.isdigit())
    if version < MUJOCO_MIN_VERSION:
        raise SettingError(
            setting, value, f"MuJoCo >= {floor} (installed: {mujoco.__version__}): {extra}"
        )
    return mujoco


@dataclass(frozen=True)
class MujocoModel:
    """A compiled MuJoCo model of a robot and its scene, and the indices its users read."""

    model: Any  # mujoco.MjModel
    qpos: np.ndarray  # (n,) qpos address of each robot joint (the Robot's joint order)
    dof: np.ndarray  # (n,) dof address of each robot joint
    robot_geoms: np.ndarray  # geom ids on moving robot bodies
    obstacle_geoms: np.ndarray  # geom ids of the scene's primitives (scene order)
    mesh_fallbacks: tuple[str, ...]  # what was done for meshes MuJoCo cannot read
    hand_site: int = -1  # the site id at the hand frame (-1: none)

    def body_geoms(self) -> dict[str, list[int]]:
        """{body name: its geom ids} of every robot geom (moving or welded to the world)."""
        m, obstacles = self.model, set(self.obstacle_geoms.tolist())
        out: dict[str, list[int]] = {}
        for g in range(m.ngeom):
            body = int(m.geom_bodyid[g])
            if g not in obstacles and body != 0:
                out.setdefault(m.body(body).name, []).append(g)
        return out


def build_model(robot: Robot, scene: SceneLike | None, ik: bool = False) -> MujocoModel:
    """The kinematic MuJoCo model of `robot` in `scene` (no actuators; `mujoco_spec`), as a
    model for inverse kinematics when `ik` (module docstring)."""
    spec, fallbacks = mujoco_spec(robot, scene, ik)
    if ik:
        add_hand_site(spec, robot)
    return compile_model(spec, robot, fallbacks)


def mujoco_spec(
    robot: Robot, scene: SceneLike | None, ik: bool = False
) -> tuple[Any, tuple[str, ...]]:
    """(the `mujoco.MjSpec` of `robot`'s URDF in `scene` (module docstring), the mesh
    fallbacks); with `ik`, robot self-contacts on and the obstacles on a mocap body."""
    mujoco = require_mujoco()
    urdf, dae_meshes, fallbacks = mujoco_urdf(robot)
    spec = mujoco.MjSpec.from_string(urdf)
    spec.strippath = False  # the resolved absolute mesh paths
    spec.compiler.fusestatic = False  # keep every link (the hand and link-point frames)
    spec.compiler.discardvisual = True
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.gravity = np.asarray(robot.model.gravity.linear, float)
    for link, name, vertices, faces, pos, quat in dae_meshes:
        spec.add_mesh(name=name, uservert=vertices.ravel(), userface=faces.ravel())
        spec.body(link).add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, pos=pos, quat=quat)
    for geom in spec.geoms:  # the robot's (the obstacles come next)
        geom.contype, geom.conaffinity = 1, int(ik)
    holder = spec.worldbody.add_body(name=SCENE_BODY, mocap=True) if ik else spec.worldbody
    for i, prim in enumerate(() if scene is None else scene.primitives):
        holder.add_geom(**obstacle_geom(mujoco, f"{OBSTACLE}{i}", prim))
    return spec, tuple(fallbacks)


def add_hand_site(spec: Any, robot: Robot) -> None:
    """A site `HAND_SITE` at the robot's hand frame, on the body of the nearest URDF link
    that carries it rigidly (the hand link itself for the known robots)."""
    model = robot.model
    fid = hand = robot.hand_frame_id
    joint = model.frames[hand].parentJoint
    while not (model.frames[fid].type == pin.FrameType.BODY and spec.body(model.frames[fid].name)):
        if fid == 0 or model.frames[fid].parentJoint != joint:
            raise RobotLoadError(
                f"{robot.name}: no URDF link carries the hand frame {robot.hand_frame!r} rigidly"
            )
        fid = model.frames[fid].parentFrame
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    bMh = data.oMf[fid].inverse() * data.oMf[hand]
    spec.body(model.frames[fid].name).add_site(
        name=HAND_SITE, pos=bMh.translation, quat=_quat_wxyz(bMh.rotation)
    )


def compile_model(spec: Any, robot: Robot, fallbacks: tuple[str, ...] = ()) -> MujocoModel:
    """The compiled `spec` of `robot` (`mujoco_spec`) and its indices (RobotLoadError where
    MuJoCo cannot compile it, or its joints are not the Robot's)."""
    try:
        model = spec.compile()
    except Exception as exc:  # MuJoCo's compiler error names the element
        raise RobotLoadError(
            f"MuJoCo cannot compile {robot.name} ({robot.urdf_path}): {exc}"
        ) from exc
    joints = [str(j) for j in robot.model.names[1:]]
    names = [model.joint(i).name for i in range(model.njnt)]
    if sorted(names) != sorted(joints):
        raise RobotLoadError(
            f"MuJoCo's model of {robot.name} has the joints {names}, the Robot {joints}"
        )
    ids = [model.joint(j).id for j in joints]
    geom_names = [model.geom(g).name for g in range(model.ngeom)]
    obstacles = [g for g, name in enumerate(geom_names) if name.startswith(OBSTACLE)]
    moving = model.body_weldid[model.geom_bodyid] != 0  # (the mocap scene body's too)
    robot_geoms = [g for g in range(model.ngeom) if moving[g] and g not in obstacles]
    site = next((s for s in range(model.nsite) if model.site(s).name == HAND_SITE), -1)
    return MujocoModel(
        model=model,
        qpos=np.array([model.jnt_qposadr[i] for i in ids]),
        dof=np.array([model.jnt_dofadr[i] for i in ids]),
        robot_geoms=np.array(robot_geoms, int),
        obstacle_geoms=np.array(obstacles, int),
        mesh_fallbacks=fallbacks,
        hand_site=site,
    )


class MovingGeoms:
    """The geoms of a scene's moving primitives (`ap.Moving`: `scene.motions`), placed at t:
    each where it was built plus its primitive's displacement path(t)[0] - path(0)[0] (the
    primitives only translate, so only the geom's position changes; MuJoCo's kinematics
    place it in the world at the next `mj_kinematics`). A geom moved so has no velocity of
    its own for MuJoCo's contact dynamics: it is where it is at each physics step.

    Args:
        mj: The model (its `obstacle_geoms` in the scene's order).
        scene: The scene it was built from (None or a fixed scene: nothing moves).
    """

    def __init__(self, mj: MujocoModel, scene: Any):
        self.model = mj.model
        motions = () if scene is None else getattr(scene, "motions", ())
        self.motions = [(int(mj.obstacle_geoms[k]), m) for k, m in motions]
        self.base = {g: mj.model.geom_pos[g].copy() for g, _ in self.motions}

    def __bool__(self) -> bool:
        return bool(self.motions)

    def place(self, t: float) -> None:
        """Every moving geom where its primitive is at t."""
        for g, motion in self.motions:
            self.model.geom_pos[g] = self.base[g] + motion.offset(t)


def obstacle_geom(mujoco: Any, name: str, prim: Any) -> dict[str, Any]:
    """The keywords of `add_geom` for a scene primitive: a static world geom (translucent
    red), by the primitive's fields: Cylinder (height), Box (size), Capsule (a, b), Sphere."""
    kw: dict[str, Any] = dict(name=name, contype=0, conaffinity=1, rgba=[0.85, 0.2, 0.2, 0.5])
    g = mujoco.mjtGeom
    if hasattr(prim, "height"):  # MuJoCo's size: [radius, half-height], axis local z
        size = [prim.radius, 0.5 * prim.height, 0]
        return dict(
            type=g.mjGEOM_CYLINDER, pos=prim.center, quat=_quat_wxyz(prim.R), size=size, **kw
        )
    if hasattr(prim, "size"):
        half = 0.5 * np.asarray(prim.size)
        return dict(type=g.mjGEOM_BOX, pos=prim.center, quat=_quat_wxyz(prim.R), size=half, **kw)
    if hasattr(prim, "a"):
        a, b = np.asarray(prim.a), np.asarray(prim.b)
        r = max(prim.radius, MIN_RADIUS_M)
        if np.linalg.norm(b - a) < 1e-9:  # a point: a sphere
            return dict(type=g.mjGEOM_SPHERE, pos=a, size=[r, 0, 0], **kw)
        return dict(type=g.mjGEOM_CAPSULE, fromto=np.concatenate([a, b]), size=[r, 0, 0], **kw)
    return dict(type=g.mjGEOM_SPHERE, pos=prim.center, size=[prim.radius, 0, 0], **kw)


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    x, y, z, w = pin.Quaternion(np.asarray(R, float)).coeffs()
    return np.array([w, x, y, z])


# ----- the URDF as MuJoCo reads it ------------------------------------------------------------


def mujoco_urdf(robot: Robot) -> tuple[str, list[tuple], list[str]]:
    """The robot's URDF text for `mujoco.MjSpec.from_string`.

    Mesh paths resolved to absolute files, visual elements removed, joints the Robot does
    not move made fixed. Returns (the text, the collision meshes MuJoCo cannot read that
    trimesh converted, as (link, mesh name, vertices (V, 3), faces (F, 3), pos, quat wxyz),
    a line for each mesh MuJoCo cannot read saying what was done).
    """
    if robot.urdf_path is None:
        raise RobotLoadError(
            f"MuJoCo reads the robot's URDF file, and {robot.name} has none "
            "(robot.urdf_path is None: e.g. planar4 with link_lengths); save the URDF "
            "(amsip_pin.kinematics.robot.planar_urdf) and load_robot(path, ...)"
        )
    path = Path(robot.urdf_path)
    root = ET.parse(path).getroot()
    movable = {str(j) for j in robot.model.names[1:]}
    for joint in root.findall("joint"):  # direct children: not <transmission><joint>
        kind = joint.get("type")
        if kind in ("revolute", "continuous", "prismatic") and joint.get("name") not in movable:
            _fix_joint(joint)
    converted: list[tuple] = []
    fallbacks: list[str] = []
    for link in root.findall("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
        for k, collision in enumerate(link.findall("collision")):
            mesh = collision.find("geometry/mesh")
            if mesh is None:
                continue
            file = _resolve_mesh(str(mesh.get("filename")), path, robot.package_dirs)
            name, where = str(link.get("name")), f"{link.get('name')}: {file.name}"
            sibling = _readable(file)
            if sibling is not None:
                mesh.set("filename", str(sibling))
                if sibling != file:
                    fallbacks.append(f"{where} read as {sibling.name}")
                continue
            link.remove(collision)
            mesh_data = _convert_mesh(file, collision, mesh)
            if mesh_data is None:
                fallbacks.append(f"{where} dropped (MuJoCo reads STL/OBJ; trimesh failed)")
            else:
                converted.append((name, f"{name}_collision{k}", *mesh_data))
                fallbacks.append(f"{where} converted by trimesh")
    return ET.tostring(root, encoding="unicode"), converted, fallbacks


def _readable(file: Path) -> Path | None:
    """`file` if MuJoCo reads it, else an STL/OBJ file of the same name beside it, or None."""
    if file.suffix.lower() in MESH_SUFFIXES:
        return file
    return next(
        (file.with_suffix(x) for x in (".stl", ".STL", ".obj") if file.with_suffix(x).is_file()),
        None,
    )


def _numbers(el: ET.Element | None, attr: str, default: str) -> np.ndarray:
    text = default if el is None else el.get(attr, default)
    return np.array([float(v) for v in text.split()])


def _origin(el: ET.Element) -> pin.SE3:
    """The placement of an element's ``<origin xyz rpy>`` (identity without one)."""
    origin = el.find("origin")
    rpy = _numbers(origin, "rpy", "0 0 0")
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), _numbers(origin, "xyz", "0 0 0"))


def _fix_joint(joint: ET.Element) -> None:
    """Make a movable URDF joint fixed at 0 clipped into its limits (where `load_robot`
    locks it), folding that value into the joint's origin."""
    limit = joint.find("limit")
    lo, hi = (float(_numbers(limit, key, "0")[0]) for key in ("lower", "upper"))
    value = 0.0 if joint.get("type") == "continuous" else float(np.clip(0.0, lo, hi))
    if value != 0.0:
        axis = _numbers(joint.find("axis"), "xyz", "1 0 0")
        axis = axis / np.linalg.norm(axis)
        if joint.get("type") == "prismatic":
            motion = pin.SE3(np.eye(3), value * axis)
        else:
            motion = pin.SE3(pin.exp3(value * axis), np.zeros(3))
        placement = _origin(joint) * motion
        origin = joint.find("origin")
        if origin is None:
            origin = ET.SubElement(joint, "origin")
        origin.set("xyz", " ".join(repr(float(v)) for v in placement.translation))
        rpy = pin.rpy.matrixToRpy(placement.rotation)
        origin.set("rpy", " ".join(repr(float(v)) for v in rpy))
    joint.set("type", "fixed")
    for tag in ("limit", "axis", "mimic", "dynamics", "safety_controller", "calibration"):
        for el in joint.findall(tag):
            joint.remove(el)


def _resolve_mesh(filename: str, urdf: Path, package_dirs: tuple[str, ...]) -> Path:
    """The file of a URDF mesh ``filename``: ``package://PKG/rest`` under one of
    `package_dirs` (as Pinocchio resolves it), ``file://`` or a path relative to the URDF."""
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        for d in package_dirs:
            if (Path(d) / rest).is_file():
                return Path(d) / rest
        raise RobotLoadError(
            f"{urdf}: mesh {filename} not found under the package folders {list(package_dirs)}"
        )
    file = Path(filename.removeprefix("file://"))
    file = file if file.is_absolute() else urdf.parent / file
    if not file.is_file():
        raise RobotLoadError(f"{urdf}: mesh file {file} not found")
    return file


def _convert_mesh(file: Path, collision: ET.Element, mesh: ET.Element) -> tuple | None:
    """(vertices, faces, pos, quat wxyz) of a mesh MuJoCo cannot read, by trimesh (with
    pycollada for DAE), scaled and placed by the collision's origin; None if that fails."""
    try:
        import trimesh

        tm: Any = trimesh.load(str(file), force="mesh")
        vertices = np.asarray(tm.vertices, dtype=float)
        faces = np.asarray(tm.faces, dtype=np.int32)
    except Exception:  # noqa: BLE001 - trimesh/pycollada missing or the file unreadable
        return None
    if vertices.size == 0 or faces.size == 0:
        return None
    placement = _origin(collision)
    scale = _numbers(mesh, "scale", "1 1 1")
    return vertices * scale, faces, placement.translation, _quat_wxyz(placement.rotation)


__all__ = [
    "HAND_SITE",
    "MUJOCO_EXTRA",
    "MUJOCO_MIN_VERSION",
    "SCENE_BODY",
    "MujocoModel",
    "add_hand_site",
    "build_model",
    "compile_model",
    "mujoco_spec",
    "mujoco_urdf",
    "MovingGeoms",
    "obstacle_geom",
    "require_mujoco",
]
