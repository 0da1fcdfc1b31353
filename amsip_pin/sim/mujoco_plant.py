"""The MuJoCo plant: the robot's URDF and the scene in MuJoCo, the joints under PD servos.

The model is the kinematics layer's (`amsip_pin.kinematics.mujoco_model`: the URDF through
`mujoco.MjSpec`, every link a body, the joints the Robot does not move fixed, the scene's
primitives as static world geoms, robot-obstacle contacts only, ``run.resolved
["mujoco_mesh_fallbacks"]`` reporting the meshes MuJoCo cannot read); the plant adds the
drive, the timestep and the integrator. The URDF's joint limits are a physical stop here (the
kinematic and dynamic plants do not enforce them), its effort limits clamp each joint's
total actuator force, its ``damping`` and ``friction`` are MuJoCo's joint damping and
friction loss (the dynamic plant models the damping only). Robot self-contacts are off, as
in the package's controllers and other plants, which model no self-collision (and the
URDF's primitives of links two joints apart overlap at the joints between them, e.g. the
PA10's link1 and link3 at the shoulder).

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

from collections.abc import Callable
from typing import Any

import numpy as np

from .._checks import check_number
from ..avoidance.scene import Scene
from ..exceptions import DivergenceError
from ..kinematics.mujoco_model import (
    MovingGeoms,
    MujocoModel,
    compile_model,
    mujoco_spec,
    mujoco_urdf,
    require_mujoco,
)
from ..kinematics.robot import Robot
from .dynamics import SERVO_BANDWIDTH_HZ, SERVO_RATE_HZ, check_inertias, check_limits
from .plant import PlantSettings, PlantState, register_plant, servo_steps

#: Search range of `mj_geomDistance` [m]: a larger clearance reads as this.
DISTMAX_M = 10.0


def build_mujoco_model(robot: Robot, scene: Scene | None, timestep: float) -> MujocoModel:
    """The MuJoCo model of `robot` in `scene` (`kinematics.mujoco_model.mujoco_spec`) with
    one pid servo per joint (unit gains, set by the plant), gravity compensation counted as
    actuator force, and the timestep `timestep` [s] (``implicitfast``)."""
    mujoco = require_mujoco()
    spec, fallbacks = mujoco_spec(robot, scene)
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for body in spec.bodies:
        body.gravcomp = 1.0  # the servo's gravity compensation ...
    for joint in spec.joints:
        joint.actgravcomp = True  # ... counted (and clamped) as actuator force
    for j in robot.model.names[1:]:
        act = spec.add_actuator(name=f"servo_{j}", target=j, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_pid(kp=1.0, kv=1.0)  # force kp (u_pos - q) + kv (u_vel - q')
    return compile_model(spec, robot, fallbacks)


def servo_indices(mj: MujocoModel, robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """(the actuator id of each joint's servo (n,), its ctrl address (n,): ctrl[a] = q_ref,
    ctrl[a + 1] = q'_d), in the Robot's joint order."""
    acts = [mj.model.actuator(f"servo_{j}").id for j in robot.model.names[1:]]
    return np.array(acts), np.array([mj.model.actuator_ctrladr[a] for a in acts])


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
        self._moving = MovingGeoms(self.mj, scene)
        self.actuators, self.ctrl = servo_indices(self.mj, robot)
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
        self.data.ctrl[self.ctrl] = q_ref
        self.data.ctrl[self.ctrl + 1] = v_ref

    def _set_gains(self, q0: np.ndarray) -> None:
        """K_p = w^2 M_ii(q0), K_d = 2 w M_ii(q0) (the pid actuator's bias -K_p q - K_d q')."""
        mujoco, m, d = self.mujoco, self.model, self.data
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        inertia = np.diag(M)[self.mj.dof]
        m.actuator_biasprm[self.actuators, 1] = -self.w * self.w * inertia
        m.actuator_biasprm[self.actuators, 2] = -2.0 * self.w * inertia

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
            if self._moving:  # a scene that moves: its geoms where they are at this step
                self._moving.place(t + i * self.dt)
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


__all__ = ["MujocoModel", "MujocoPlant", "build_mujoco_model", "mujoco_urdf", "servo_indices"]
