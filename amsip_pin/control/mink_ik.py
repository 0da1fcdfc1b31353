"""The "mink" peer's solver: mink's differential IK on MuJoCo's kinematics (PyPI `mink`).

Imported only by `MinkIK.from_settings`, after `require_mink` checked that mink is there.
"""

from __future__ import annotations

from typing import Any

import mink
import numpy as np
import pinocchio as pin
from mink.exceptions import NoSolutionFound

from ..kinematics.collision import robot_collision
from ..kinematics.mujoco_model import HAND_SITE, MovingGeoms, MujocoModel, build_model
from ..kinematics.robot import Robot
from .base import step_target
from .dampers import JointDampers
from .limits import velocity_limits
from .qp import Degraded

#: mink's QP solver (through qpsolvers): daqp, the safety layer's.
MINK_SOLVER = "daqp"

GeomPairs = list[tuple[list[int], list[int]]]


def collision_pairs(robot: Robot, mj: MujocoModel) -> GeomPairs:
    """mink's geom pairs on `mj` (a `build_model` of `robot`): every moving robot geom
    against every scene geom, and for each allowed self pair of the robot's collision model
    (`kinematics.collision`: not on one body, not adjacent, not disabled by the SRDF) the
    geoms of its two links (MuJoCo bodies are the URDF's links)."""
    pairs: GeomPairs = []
    if len(mj.robot_geoms) and len(mj.obstacle_geoms):
        pairs.append((mj.robot_geoms.tolist(), mj.obstacle_geoms.tolist()))
    collision, frames = robot_collision(robot), robot.model.frames
    objects = collision.geometry.geometryObjects
    links = {
        frozenset(frames[objects[i].parentFrame].name for i in pair)
        for pair in collision.self_pairs
    }
    geoms = mj.body_geoms()
    for link_pair in sorted(tuple(sorted(p)) for p in links if len(p) == 2):
        a, b = (geoms.get(link, []) for link in link_pair)
        if a and b:
            pairs.append((a, b))
    return pairs


class JointDamperLimit(mink.Limit):
    """The package's joint dampers and velocity limits as a mink limit: lb(q) <= q' <= ub(q)
    (`JointDampers.box`) on the robot's joints (MuJoCo's dof `dof`, qpos `qpos`), as
    G dq <= h with dq = h_s q'. mink's configuration limit stops a joint only at its
    limit; the controller's joint limits slow it from 0.3 rad before, and would otherwise
    rescale mink's command after mink kept its collision limit."""

    def __init__(self, joints: JointDampers, qpos: np.ndarray, dof: np.ndarray, nv: int):
        self.joints, self.qpos, self.dof = joints, np.asarray(qpos), np.asarray(dof)
        n = self.dof.size
        self.G = np.zeros((2 * n, nv))
        self.G[np.arange(n), self.dof] = 1.0
        self.G[n + np.arange(n), self.dof] = -1.0

    def compute_qp_inequalities(self, configuration, dt: float) -> mink.Constraint:
        lb, ub = self.joints.box(np.asarray(configuration.q, float)[self.qpos])
        return mink.Constraint(self.G, np.concatenate([ub * dt, -lb * dt]))


class MinkSolver:
    """One mink IK step per control period (see `MinkIK`).

    Args:
        robot: The arm (its URDF becomes mink's MuJoCo model, `kinematics.mujoco_model`).
        scene: The scene (its primitives become MuJoCo geoms; None: none).
        h_s: The control period [s] (mink's dt).
        posture_cost: The posture task's cost [cost / rad].
        d_safe, d_influence: The clearance kept and the distance below which a pair is
            constrained [m] (mink's minimum distance and detection distance).
        damper_gain: The approach speed xi [m/s] allowed at d_influence.
    """

    def __init__(
        self,
        robot: Robot,
        scene: Any,
        h_s: float,
        posture_cost: float,
        d_safe: float,
        d_influence: float,
        damper_gain: float,
    ):
        self.robot, self.h_s = robot, h_s
        self.mj = build_model(robot, scene, ik=True)
        self.moving = MovingGeoms(self.mj, scene)
        model = self.mj.model
        self.configuration = mink.Configuration(model)
        self._qpos = model.qpos0.copy()
        orientation_cost = 1.0 if robot.rotation_axes else 0.0
        self.hand = mink.FrameTask(
            HAND_SITE, "site", position_cost=1.0, orientation_cost=orientation_cost
        )
        self.posture = mink.PostureTask(model, cost=posture_cost)
        joints = [str(j) for j in robot.model.names[1:]]
        v_max = dict(zip(joints, velocity_limits(robot), strict=True))
        dampers = JointDamperLimit(JointDampers(robot, h_s), self.mj.qpos, self.mj.dof, model.nv)
        box = [mink.ConfigurationLimit(model), mink.VelocityLimit(model, v_max), dampers]
        self.pairs = collision_pairs(robot, self.mj)
        #: per period, a pair may close at most gain (d - d_safe): the safety layer's damper
        #: xi (d - d_safe) / (d_influence - d_safe) held over h_s
        gain = h_s * damper_gain / (d_influence - d_safe)
        self.limits, self.relaxed_limits = list(box), list(box)
        if self.pairs:
            for limits, g in ((self.limits, gain), (self.relaxed_limits, 0.0)):
                limits.append(
                    mink.CollisionAvoidanceLimit(
                        model,
                        self.pairs,
                        gain=g,
                        minimum_distance_from_collisions=d_safe,
                        collision_detection_distance=d_influence,
                    )
                )
        self._posture_set = False
        #: Periods where mink's QP as posed found no solution (relaxed or stopped).
        self.failures = 0
        #: How the last period's QP ended: None, "relaxed" or "stopped".
        self.last_degraded: Degraded = None

    def reset(self) -> None:
        """A new run: the posture target is the next one given or measured; no failures."""
        self._posture_set = False
        self.failures = 0
        self.last_degraded = None

    def move(self, t: float) -> None:
        """A moving scene's geoms where they are at t (placed in the world at `update`)."""
        if self.moving:
            self.moving.place(t)

    def update(self, q_meas: np.ndarray) -> None:
        """mink's configuration at the measured angles (clipped into the joint limits, as
        mink's configuration limit needs: its QP is then feasible at q' = 0)."""
        q = np.clip(q_meas, self.robot.lower, self.robot.upper)
        self._qpos[self.mj.qpos] = q
        self.configuration.update(self._qpos)

    def hand_pose(self) -> pin.SE3:
        """The hand site's pose at mink's configuration (MuJoCo's kinematics)."""
        T = self.configuration.get_transform_frame_to_world(HAND_SITE, "site")
        return pin.SE3(T.as_matrix())

    def set_posture(self, q_posture: np.ndarray | None) -> None:
        """The posture target: `q_posture` where given, else the first configuration since
        `reset` (call after `update`)."""
        if q_posture is not None:
            target = self.configuration.q
            target[self.mj.qpos] = q_posture
            self.posture.set_target(target)
            self._posture_set = True
        elif not self._posture_set:
            self.posture.set_target_from_configuration(self.configuration)
            self._posture_set = True

    def velocity(
        self,
        q_meas: np.ndarray,
        target: tuple[np.ndarray, np.ndarray],
        K_p: float,
        K_R: float | None = None,
        q_posture: np.ndarray | None = None,
    ) -> np.ndarray:
        """mink's joint velocity [rad/s] (n,) at the measured angles for the period whose
        hand target is `target` = (r_d, r'_d), aiming at `step_target` (pink's target).

        Where daqp finds no solution it is solved again with the collision rows relaxed to
        "no approach" within d_influence; failing that the arm stops (q' = 0; the
        controller's joint limits then apply); `last_degraded` says which, `failures` counts
        both. (q' = 0 satisfies every row at a q within the joint limits, so a failure is
        numerical.)"""
        self.update(q_meas)
        self.set_posture(q_posture)
        r_d, rdot_d = target
        goal = step_target(self.robot, self.hand_pose(), r_d, rdot_d, K_p, K_R, self.h_s)
        self.hand.set_target(mink.SE3.from_matrix(goal.homogeneous))
        attempts: tuple[tuple[Degraded, list], ...] = (
            (None, self.limits),
            ("relaxed", self.relaxed_limits),
        )
        for how, limits in attempts:
            try:
                v = self._solve(limits)
            except NoSolutionFound:
                self.failures += how is None
                continue
            self.last_degraded = how
            return v
        self.last_degraded = "stopped"
        return np.zeros(self.robot.nq)

    def _solve(self, limits: list) -> np.ndarray:
        """mink's joint velocity [rad/s] (n,) under `limits` (NoSolutionFound where none)."""
        v = mink.solve_ik(
            self.configuration, [self.hand, self.posture], self.h_s, MINK_SOLVER, limits=limits
        )
        return np.asarray(v, float)[self.mj.dof]
