"""The MuJoCo plant: the robot's URDF and the scene in MuJoCo, the joints under PD servos.

The model (`build_mujoco_model`). The robot's URDF goes in through `mujoco.MjSpec`:

- ``package://`` and relative mesh paths are resolved to files (the robot's
  `package_dirs`, the URDF's folder). MuJoCo reads STL and OBJ meshes, not COLLADA (DAE):
  visual geometry is discarded (``discardvisual``; the viewer shows the collision geometry),
  and a DAE *collision* mesh is replaced by an STL/OBJ file of the same name beside it, else
  converted by trimesh, else dropped; each such replacement is reported in
  ``run.resolved["mujoco_mesh_fallbacks"]``.
- ``fusestatic`` is off, so every URDF link is a MuJoCo body of the same name (the hand and
  link-point frames of the package among them); bodies without an ``<inertial>`` weigh
  nothing, as in Pinocchio (``inertiafromgeom`` off).
- Joints the `Robot` does not move (the Panda's fingers, ``locked_joints``) become fixed
  joints at the value the Robot holds them at (0 clipped into their limits).
- The URDF's joint limits are MuJoCo joint limits (a physical stop; the kinematic and
  dynamic plants do not enforce them), its effort limits clamp each joint's total
  actuator force (``actfrcrange``), its ``damping`` and ``friction`` are MuJoCo's joint
  damping and friction loss (the dynamic plant models the damping only); gravity is
  Pinocchio's.

The scene's primitives (Sphere, Box, Capsule, Cylinder; the target object too) are static
world geoms. Contacts: a robot geom collides with an obstacle geom (contype 1 / conaffinity 0
on the robot, contype 0 / conaffinity 1 on the obstacles); robot self-contacts are off, as in
the package's controllers and other plants, which model no self-collision (and the URDF's
primitives of links two joints apart overlap at the joints between them, e.g. the PA10's
link1 and link3 at the shoulder). A zero-radius Capsule (a segment) gets a radius of
`MIN_RADIUS_M`; a Cylinder is MuJoCo's (size [radius, half-height], axis its local z).

The drive. Each control period the law's joint velocity q'_d (a zero-order hold, evaluated
once at the period's start, with the measured angles) is clipped to the URDF's velocity
limits and integrated into a reference q_ref(t) = q_ref(t_k) + (t - t_k) q'_d, as for the
dynamic plant (`sim.dynamics`). One MuJoCo ``pid`` actuator per joint, inputs (position,
velocity) = (q_ref, q'_d), tracks it:

    tau = K_p (q_ref - q) + K_d (q'_d - q') + g(q),
    K_p = w^2 diag M(q0), K_d = 2 w diag M(q0), w = 2 pi servo_bandwidth_hz,

with gravity compensation g(q) by MuJoCo (``gravcomp`` on the moving bodies, counted as
actuator force: ``actuatorgravcomp``) and the total clamped to the effort limits. Decoupled
joint PD rather than the dynamic plant's computed torque: each joint is critically damped
at w for the inertia M_ii(q0) it has at the start (the off-diagonal inertia and the
Coriolis forces are disturbances the servo rejects). MuJoCo integrates at the timestep
1 / servo_rate_hz (``implicitfast``: the velocity gain implicitly), with contacts.

What the run gets. The loop measures (with the sensor's noise) MuJoCo's q; the run records
q, MuJoCo's q' as `v` and the joint actuator force (`qfrc_actuator`: PD plus gravity
compensation, clamped) as `tau`, at the control instants. `resolved()` adds to
``run.resolved``: ``mujoco_contacts`` (physics steps with a contact between a robot geom and
an obstacle geom in MuJoCo's own contact list, dist < 0), ``mujoco_min_distance_m`` (the
smallest signed distance between a moving robot geom and an obstacle geom: `mj_geomDistance`
at every control instant, and the contacts' penetration depths at every physics step; None
for an empty scene; capped at `DISTMAX_M`), ``mujoco_steps``, ``mujoco_saturated_steps``
(physics steps with a joint at its effort limit), ``mujoco_version`` and
``mujoco_mesh_fallbacks``.

`mujoco` is imported when a plant is built, so the package imports without it.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .._checks import check_number
from ..avoidance.scene import Box, Capsule, Cylinder, Scene, Sphere
from ..exceptions import DivergenceError, RobotLoadError
from ..kinematics.robot import Robot
from .dynamics import SERVO_BANDWIDTH_HZ, SERVO_RATE_HZ, check_inertias, check_limits
from .plant import PlantSettings, PlantState, register_plant, require_mujoco, servo_steps

#: Radius [m] given to a zero-radius Capsule obstacle (MuJoCo geoms need a positive size).
MIN_RADIUS_M = 1e-4
#: Search range of `mj_geomDistance` [m]: a larger clearance reads as this.
DISTMAX_M = 10.0
#: Mesh files MuJoCo reads.
MESH_SUFFIXES = (".stl", ".obj", ".msh")
#: Name prefix of the obstacle geoms.
OBSTACLE = "amsip_obstacle_"


@dataclass(frozen=True)
class MujocoModel:
    """A compiled MuJoCo model of a robot and its scene, and the indices the plant uses."""

    model: Any  # mujoco.MjModel
    qpos: np.ndarray  # (n,) qpos address of each robot joint (the Robot's joint order)
    dof: np.ndarray  # (n,) dof address of each robot joint
    actuators: np.ndarray  # (n,) actuator id of each joint's servo
    ctrl: np.ndarray  # (n,) its ctrl address: ctrl[a] = q_ref, ctrl[a + 1] = q'_d
    robot_geoms: np.ndarray  # geom ids on moving robot bodies
    obstacle_geoms: np.ndarray  # geom ids of the scene's primitives (scene order)
    mesh_fallbacks: tuple[str, ...]  # what was done for meshes MuJoCo cannot read


def build_mujoco_model(robot: Robot, scene: Scene | None, timestep: float) -> MujocoModel:
    """The MuJoCo model of `robot` (its URDF, see the module docstring) in `scene`, with one
    pid servo per joint (unit gains, set by the plant) and the timestep `timestep` [s]."""
    mujoco = require_mujoco()
    urdf, dae_meshes, fallbacks = mujoco_urdf(robot)
    spec = mujoco.MjSpec.from_string(urdf)
    spec.strippath = False  # the resolved absolute mesh paths
    spec.compiler.fusestatic = False  # keep every link (the hand and link-point frames)
    spec.compiler.discardvisual = True
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = np.asarray(robot.model.gravity.linear, float)
    for link, name, vertices, faces, pos, quat in dae_meshes:
        spec.add_mesh(name=name, uservert=vertices.ravel(), userface=faces.ravel())
        spec.body(link).add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, pos=pos, quat=quat)
    for geom in spec.geoms:  # the robot's (the obstacles come next)
        geom.contype, geom.conaffinity = 1, 0  # robot-obstacle contacts only
    joints = [str(j) for j in robot.model.names[1:]]
    for body in spec.bodies:
        body.gravcomp = 1.0  # the servo's gravity compensation ...
    for joint in spec.joints:
        joint.actgravcomp = True  # ... counted (and clamped) as actuator force
    for j in joints:
        act = spec.add_actuator(name=f"servo_{j}", target=j, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_pid(kp=1.0, kv=1.0)  # force kp (u_pos - q) + kv (u_vel - q')
    for i, prim in enumerate(() if scene is None else scene.primitives):
        _add_obstacle(mujoco, spec, f"{OBSTACLE}{i}", prim)
    try:
        model = spec.compile()
    except Exception as exc:  # MuJoCo's compiler error names the element
        raise RobotLoadError(
            f"MuJoCo cannot compile {robot.name} ({robot.urdf_path}): {exc}"
        ) from exc
    return _indexed(mujoco, model, robot, joints, tuple(fallbacks))


def _indexed(mujoco, model, robot: Robot, joints: list[str], fallbacks) -> MujocoModel:
    names = [model.joint(i).name for i in range(model.njnt)]
    if sorted(names) != sorted(joints):
        raise RobotLoadError(
            f"MuJoCo's model of {robot.name} has the joints {names}, the Robot {joints}"
        )
    ids = [model.joint(j).id for j in joints]
    acts = [model.actuator(f"servo_{j}").id for j in joints]
    geom_names = [model.geom(g).name for g in range(model.ngeom)]
    obstacles = [g for g, name in enumerate(geom_names) if name.startswith(OBSTACLE)]
    moving = model.body_weldid[model.geom_bodyid] != 0
    robot_geoms = [g for g in range(model.ngeom) if moving[g] and g not in obstacles]
    return MujocoModel(
        model=model,
        qpos=np.array([model.jnt_qposadr[i] for i in ids]),
        dof=np.array([model.jnt_dofadr[i] for i in ids]),
        actuators=np.array(acts),
        ctrl=np.array([model.actuator_ctrladr[a] for a in acts]),
        robot_geoms=np.array(robot_geoms, int),
        obstacle_geoms=np.array(obstacles, int),
        mesh_fallbacks=fallbacks,
    )


def _add_obstacle(mujoco, spec, name: str, prim) -> None:
    """One static world geom of a scene primitive (translucent red)."""
    kw: dict[str, Any] = dict(name=name, contype=0, conaffinity=1, rgba=[0.85, 0.2, 0.2, 0.5])
    g = mujoco.mjtGeom
    if isinstance(prim, Sphere):
        spec.worldbody.add_geom(
            type=g.mjGEOM_SPHERE, pos=prim.center, size=[prim.radius, 0, 0], **kw
        )
    elif isinstance(prim, Box):
        quat = _quat_wxyz(prim.R)
        half = 0.5 * np.asarray(prim.size)
        spec.worldbody.add_geom(type=g.mjGEOM_BOX, pos=prim.center, quat=quat, size=half, **kw)
    elif isinstance(prim, Capsule):
        a, b = np.asarray(prim.a), np.asarray(prim.b)
        r = max(prim.radius, MIN_RADIUS_M)
        if np.linalg.norm(b - a) < 1e-9:  # a point: a sphere
            spec.worldbody.add_geom(type=g.mjGEOM_SPHERE, pos=a, size=[r, 0, 0], **kw)
        else:
            fromto = np.concatenate([a, b])
            spec.worldbody.add_geom(type=g.mjGEOM_CAPSULE, fromto=fromto, size=[r, 0, 0], **kw)
    elif isinstance(prim, Cylinder):  # MuJoCo's size: [radius, half-height], axis local z
        quat = _quat_wxyz(prim.R)
        size = [prim.radius, 0.5 * prim.height, 0]
        spec.worldbody.add_geom(type=g.mjGEOM_CYLINDER, pos=prim.center, quat=quat, size=size, **kw)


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
            f"the mujoco plant reads the robot's URDF file, and {robot.name} has none "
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


# ----- the plant ---------------------------------------------------------------------------


@register_plant("mujoco")
class MujocoPlant:
    """The robot in MuJoCo under joint PD servos with gravity compensation (module
    docstring); the interface of the kinematic and dynamic plants.

    Args:
        robot: The robot (its URDF: geometry, inertias, limits).
        scene: The scene whose primitives become MuJoCo world geoms (None: none).
        h_s: The control period h [s].
        servo_bandwidth_hz: The servo's natural frequency w / 2 pi [Hz] (> 0).
        servo_rate_hz: The servo rate [Hz], MuJoCo's timestep 1 / rate: a whole number of
            physics steps per control period.
    """

    def __init__(
        self,
        robot: Robot,
        scene: Scene | None,
        h_s: float,
        servo_bandwidth_hz: float = SERVO_BANDWIDTH_HZ,
        servo_rate_hz: float = SERVO_RATE_HZ,
    ):
        self.mujoco = require_mujoco()
        check_inertias(robot)
        self.effort, self.velocity = check_limits(robot, "mujoco")
        bw = check_number("servo_bandwidth_hz", servo_bandwidth_hz, lo=0.0, lo_open=True)
        self.h_s, self.steps = h_s, servo_steps(h_s, servo_rate_hz)
        self.dt = h_s / self.steps
        self.w = 2.0 * np.pi * bw
        self.mj = build_mujoco_model(robot, scene, self.dt)
        self.model = self.mj.model
        self.data = self.mujoco.MjData(self.model)
        self.n = robot.nq
        pairs = [(int(r), int(o)) for r in self.mj.robot_geoms for o in self.mj.obstacle_geoms]
        self._pairs = pairs
        self._obstacle = np.zeros(self.model.ngeom, bool)
        self._obstacle[self.mj.obstacle_geoms] = True
        self._robot = np.zeros(self.model.ngeom, bool)
        self._robot[self.mj.robot_geoms] = True
        self.last_command: np.ndarray | None = None
        self.tau = np.zeros(self.n)
        self.q_ref = np.zeros(self.n)
        self._reset_counts()

    @classmethod
    def check_settings(cls, s: PlantSettings) -> None:
        """A whole number of physics steps per control period, and MuJoCo installed."""
        servo_steps(s.h_s, s.servo_rate_hz)
        require_mujoco()

    @classmethod
    def from_settings(cls, s: PlantSettings, robot: Robot, scene: Scene | None) -> MujocoPlant:
        """The robot and the scene in MuJoCo (extra [mujoco])."""
        return cls(robot, scene, s.h_s, s.servo_bandwidth_hz, s.servo_rate_hz)

    def _reset_counts(self) -> None:
        self.contact_steps = 0
        self.saturated_steps = 0
        self.physics_steps = 0
        self.min_distance = np.inf

    # ----- the MuJoCo state ---------------------------------------------------------------
    def _set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        self.data.qpos[self.mj.qpos] = q
        self.data.qvel[self.mj.dof] = v

    def _set_reference(self, q_ref: np.ndarray, v_ref: np.ndarray) -> None:
        self.data.ctrl[self.mj.ctrl] = q_ref
        self.data.ctrl[self.mj.ctrl + 1] = v_ref

    def _set_gains(self, q0: np.ndarray) -> None:
        """K_p = w^2 M_ii(q0), K_d = 2 w M_ii(q0) (the pid actuator's bias -K_p q - K_d q')."""
        mujoco, m, d = self.mujoco, self.model, self.data
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        inertia = np.diag(M)[self.mj.dof]
        m.actuator_biasprm[self.mj.actuators, 1] = -self.w * self.w * inertia
        m.actuator_biasprm[self.mj.actuators, 2] = -2.0 * self.w * inertia

    def _clearance(self) -> None:
        """The smallest signed robot-obstacle geom distance at the current q (fresh kinematics)."""
        if not self._pairs:
            return
        mujoco, m, d = self.mujoco, self.model, self.data
        mujoco.mj_kinematics(m, d)
        for g1, g2 in self._pairs:
            self.min_distance = min(
                self.min_distance, mujoco.mj_geomDistance(m, d, g1, g2, DISTMAX_M, None)
            )

    def _physics_step(self) -> None:
        mujoco, d = self.mujoco, self.data
        mujoco.mj_step(self.model, d)
        self.physics_steps += 1
        if d.ncon:
            geom = d.contact.geom
            dist = d.contact.dist
            mine = (self._robot[geom[:, 0]] & self._obstacle[geom[:, 1]]) | (
                self._robot[geom[:, 1]] & self._obstacle[geom[:, 0]]
            )
            hits = mine & (dist < 0)
            if hits.any():
                self.contact_steps += 1
                self.min_distance = min(self.min_distance, float(dist[hits].min()))
        tau = d.qfrc_actuator[self.mj.dof]
        self.saturated_steps += bool(np.any(np.abs(tau) >= self.effort * (1.0 - 1e-9)))

    def _check_stable(self, t: float) -> None:
        """DivergenceError if MuJoCo met a non-finite or huge q, q' or q'' this period (it
        then resets the state to the model's qpos0 and goes on, with a warning only)."""
        w = self.mujoco.mjtWarning
        for kind in (w.mjWARN_BADQPOS, w.mjWARN_BADQVEL, w.mjWARN_BADQACC):
            if self.data.warning[kind].number > 0:
                what = kind.name.removeprefix("mjWARN_BAD").lower()
                k = int(round(t / self.h_s)) + 1
                raise DivergenceError(
                    f"MuJoCo's {what} became non-finite or huge in the period ending at step "
                    f"{k} (t = {t + self.h_s:.4g} s) and MuJoCo reset the arm: the servo "
                    "(servo_bandwidth_hz, servo_rate_hz) or the controller's gains are too "
                    "large for the timestep",
                    k,
                    t + self.h_s,
                )

    # ----- the plant interface -----------------------------------------------------------
    def initial(self, q0: np.ndarray) -> PlantState:
        """Rest at q0; the servo's gains from the inertia there; the counts reset."""
        self.mujoco.mj_resetData(self.model, self.data)
        q0 = np.array(q0, float)
        self._set_state(q0, np.zeros(self.n))
        self._set_gains(q0)
        self.q_ref = q0.copy()
        self.last_command = None
        self._reset_counts()
        self._set_reference(q0, np.zeros(self.n))
        self.mujoco.mj_forward(self.model, self.data)
        self.tau = self.data.qfrc_actuator[self.mj.dof].copy()
        self._clearance()
        return PlantState(q0.copy(), np.zeros(self.n))

    def motion(self, state: PlantState, v_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What the run records at a control instant: MuJoCo's joint velocities and the
        joint actuator force the servo applies then (after the last period: toward the
        final reference)."""
        assert state.v is not None
        if self.last_command is not v_cmd:  # the final instant: no step follows
            self._set_state(state.q, state.v)
            self._set_reference(self.q_ref, np.clip(v_cmd, -self.velocity, self.velocity))
            self.mujoco.mj_forward(self.model, self.data)
            self.tau = self.data.qfrc_actuator[self.mj.dof].copy()
        return state.v, self.tau

    def step(
        self,
        t: float,
        state: PlantState,
        command: Callable[[float, np.ndarray], np.ndarray],
        first: np.ndarray | None = None,
    ) -> tuple[PlantState, np.ndarray]:
        """One control period: the command at its start (`first`: command(t, state.q), when
        the caller has it already), then the physics steps."""
        v0 = command(t, state.q) if first is None else first
        v_cmd = np.clip(v0, -self.velocity, self.velocity)
        self.last_command = v_cmd
        assert state.v is not None
        self._set_state(state.q, state.v)
        for i in range(self.steps):
            self._set_reference(self.q_ref + (i * self.dt) * v_cmd, v_cmd)
            self._physics_step()
            if i == 0:
                self.tau = self.data.qfrc_actuator[self.mj.dof].copy()
        self.q_ref = self.q_ref + self.h_s * v_cmd
        self._check_stable(t)
        self._clearance()
        d = self.data
        return PlantState(d.qpos[self.mj.qpos].copy(), d.qvel[self.mj.dof].copy()), v_cmd

    def resolved(self) -> dict[str, Any]:
        """What the run adds to `Run.resolved` (module docstring)."""
        return {
            "mujoco_contacts": self.contact_steps,
            "mujoco_min_distance_m": (
                float(self.min_distance) if np.isfinite(self.min_distance) else None
            ),
            "mujoco_steps": self.physics_steps,
            "mujoco_saturated_steps": self.saturated_steps,
            "mujoco_version": str(self.mujoco.__version__),
            "mujoco_mesh_fallbacks": list(self.mj.mesh_fallbacks),
        }


__all__ = ["MujocoModel", "MujocoPlant", "build_mujoco_model", "mujoco_urdf"]
