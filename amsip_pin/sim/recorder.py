"""The recording block: the arrays of a run, and what a live viewer gets each step."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..avoidance.body import BodyDistances
from ..avoidance.scene import Scene, amsip_terms
from ..kinematics.robot import Robot
from ..results import Run, versions


class StepFrame(NamedTuple):
    """What a live viewer gets each control step."""

    k: int
    t: float
    q: np.ndarray  # (n,) true [rad]
    q_meas: np.ndarray  # (n,) measured [rad]
    q_pred: np.ndarray  # (p, n) predicted shapes [rad]
    q_tilde: np.ndarray  # (p, n) imaginary manipulators [rad] (NaN without GA)
    r: np.ndarray  # (task_size,) true hand position [m] (task vector with angular axes)
    r_d: np.ndarray  # (task_size,) desired hand position [m] (the path's task vector)


class Recorder:
    """Arrays indexed by control step k = 0..T-1 (the arrays of a `Run`, `results.RUN_ARRAYS`).

    The quantities of the true configuration (hand position, AMSI, AMSIP, the link
    clearances and the whole-body ones) are
    computed once, batched, by `run`. `m` is the number of position rows of the path's
    targets; with `pose` the targets also hold a rotation (`kinematics.pose`), recorded as
    R_d (T, 3, 3).
    """

    def __init__(self, T: int, h_s: float, n: int, p: int, m: int, pose: bool = False):
        self.m, self.pose = m, pose
        self.R_d = np.empty((T, 3, 3)) if pose else None
        self.t = np.arange(T) * h_s
        self.q = np.empty((T, n))
        self.q_meas = np.empty((T, n))
        self.q_pred = np.empty((T, p, n))
        self.q_tilde = np.full((T, p, n), np.nan)
        self.r_d = np.empty((T, m))
        self.v = np.empty((T, n))
        self.tau: np.ndarray | None = None
        #: Wall time of each control period [s], set by the loop; not part of the `Run`.
        self.period_s = np.full(T, np.nan)

    def record(
        self,
        k: int,
        q: np.ndarray,
        q_meas: np.ndarray,
        q_pred: np.ndarray,
        q_tilde: np.ndarray | None,
        r_d: np.ndarray,
    ) -> None:
        self.q[k], self.q_meas[k], self.q_pred[k] = q, q_meas, q_pred
        if self.R_d is None:
            self.r_d[k] = r_d
        else:
            self.r_d[k], self.R_d[k] = r_d[: self.m], np.reshape(r_d[self.m :], (3, 3))
        if q_tilde is not None:
            self.q_tilde[k] = q_tilde

    def record_motion(self, k: int, v: np.ndarray, tau: np.ndarray | None) -> None:
        """Joint velocities [rad/s] (kinematic plant: the commanded q'_d(t_k)) and torques
        [N m] (dynamic plant only) at t_k."""
        self.v[k] = v
        if tau is not None:
            if self.tau is None:
                self.tau = np.full_like(self.v, np.nan)
            self.tau[k] = tau

    def frame(self, k: int, r_hand: np.ndarray) -> StepFrame:
        """Step k as a `StepFrame` (copies: the viewer may keep them)."""
        return StepFrame(
            k,
            self.t[k],
            self.q[k].copy(),
            self.q_meas[k].copy(),
            self.q_pred[k].copy(),
            self.q_tilde[k].copy(),
            r_hand.copy(),
            self.r_d[k].copy()
            if self.R_d is None
            else np.concatenate([self.r_d[k], self.R_d[k].ravel()]),
        )

    def run(self, robot: Robot, scene: Scene, settings: dict, resolved: dict) -> Run:
        """The `Run` record, with the true configuration's quantities computed in one batch."""
        kin = robot.kinematics(self.q)
        w, dist, amsip_v = amsip_terms(kin, robot, scene)
        if scene is not None and scene.moving:
            dist, amsip_v, clearance, self_clearance = self._moving_terms(robot, scene, kin, w)
        else:
            clearance, self_clearance = BodyDistances(robot, scene).clearances(self.q)
        return Run(
            t=self.t,
            q=self.q,
            q_meas=self.q_meas,
            q_pred=self.q_pred,
            q_tilde=self.q_tilde,
            r=kin.r_hand[:, list(robot.position_axes)],
            r_d=self.r_d,
            amsi=w.sum(axis=-1),
            amsip=amsip_v,
            dist=dist,
            settings=settings,
            metadata={"versions": versions(), "resolved": resolved},
            v=self.v,
            tau=self.tau,
            R=kin.R_hand if self.R_d is not None else None,
            R_d=self.R_d,
            clearance=clearance,
            self_clearance=self_clearance,
            obstacle_offsets=_offsets(scene, self.t),
        )

    def _moving_terms(self, robot: Robot, scene: Scene, kin, w: np.ndarray) -> tuple:
        """(dist, amsip, clearance, self clearance) of a moving scene: each step against the
        scene where it is at t_k (`Scene.at`; `kin`, `w` the run's kinematics and shape
        indices)."""
        T = len(self.t)
        radii = np.array([s.radius for s in robot.segments])
        dist, amsip_v = np.empty((T, robot.n_links)), np.empty(T)
        clearance, self_clearance = np.empty(T), np.empty(T)
        body = BodyDistances(robot, scene.at(0.0))
        for k, t in enumerate(self.t):
            at = scene.at(float(t))
            dist[k] = at.distances(kin.seg_a[k], kin.seg_b[k], radii)
            amsip_v[k] = float((w[k] * at.potential(dist[k])).sum())
            body.move(at)
            c, sc = body.clearances(self.q[k : k + 1])
            clearance[k], self_clearance[k] = c[0], sc[0]
        return dist, amsip_v, clearance, self_clearance


def _offsets(scene: Scene | None, t: np.ndarray) -> np.ndarray | None:
    """(T, k, 3) each primitive's displacement from where it is at t = 0 [m] (zeros for a
    fixed one), for a scene that moves (None otherwise)."""
    if scene is None or not scene.moving:
        return None
    out = np.zeros((len(t), len(scene.primitives), 3))
    for k, m in scene.motions:
        out[:, k] = [m.offset(float(x)) for x in t]
    return out
