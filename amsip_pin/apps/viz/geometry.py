"""The viewer's geometry, in numpy: task points to world points, the ellipsoids' and the
closest pair's placements along a path, rotation-minimising frames of a polyline, SE(3)
matrices and the points the default camera keeps in view. Nothing here draws (`drawing`
does, into meshcat)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...exceptions import SettingError

#: Drawn size [m] of a large ellipsoid semi-axis (see `_auto_ellipsoid_scale`).
ELLIPSOID_SIZE_M = 0.15
#: Semi-axis [m] of a degenerate (zero) ellipsoid axis: drawn flat, not invisible.
ELLIPSOID_FLAT_M = 0.002


def _closest_transforms(
    body, Q, scenes=None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The closest pair of the whole body and the scene along Q (T, n) (`body`: their
    `BodyDistances`; `scenes`: the scene at each row, where its obstacles move): witness
    points p1 (T, 3) on the robot and p2 (T, 3) on the obstacle, and the gap segment's
    quaternion xyzw (T, 4) (meshcat's cylinder axis y onto p2 - p1) and length (T,)."""
    robot = body.robot
    T = len(Q)
    p1, p2 = np.zeros((T, 3)), np.zeros((T, 3))
    for t, q in enumerate(Q):
        if scenes is not None:
            body.move(scenes[t])
        if not np.all(np.isfinite(q)):
            q = pin.neutral(robot.model)
        w = body.closest(np.asarray(q, float))
        if w is not None:
            p1[t], p2[t] = w.p1[0], w.p2[0]
    d = p2 - p1
    length = np.linalg.norm(d, axis=1)
    y = np.array([0.0, 1.0, 0.0])
    quat = np.array(
        [
            pin.Quaternion.FromTwoVectors(y, di / L if L > 1e-12 else y).coeffs()
            for di, L in zip(d, length, strict=True)
        ]
    ).reshape(T, 4)
    return p1, p2, quat, length


def _embed(robot, r) -> np.ndarray:
    """Task-space points (..., m_links) or task vectors (..., task_size) -> world points
    (..., 3) (the position rows; missing axes are 0)."""
    r = np.asarray(r, float)
    out = np.zeros(r.shape[:-1] + (3,))
    out[..., list(robot.position_axes)] = r[..., : robot.m_links]
    return out


def _target_rotation(robot, r_d) -> np.ndarray:
    """The rotation (3, 3) of a task vector with angular task axes."""
    return np.asarray(r_d, float)[robot.m_links : robot.m_links + 9].reshape(3, 3)


def _frames_along(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation-minimising normals/binormals along a polyline (N, 3)."""
    N = len(points)
    tang = (
        np.gradient(points, axis=0)
        if N > 2
        else np.repeat((points[-1] - points[0])[None], N, axis=0)
    )
    tang /= np.maximum(np.linalg.norm(tang, axis=1, keepdims=True), 1e-12)
    ref = np.array([0.0, 0.0, 1.0]) if abs(tang[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    nrm = np.empty_like(points)
    nrm[0] = np.cross(tang[0], ref)
    nrm[0] /= np.linalg.norm(nrm[0])
    for i in range(1, N):  # project the previous normal (parallel transport, good enough here)
        v = nrm[i - 1] - tang[i] * (nrm[i - 1] @ tang[i])
        L = float(np.linalg.norm(v))
        if L < 1e-9:
            v = np.cross(tang[i], ref)
            L = float(np.linalg.norm(v)) or 1.0
        nrm[i] = v / L
    return nrm, np.cross(tang, nrm)


def _se3_matrix(R=None, p=(0.0, 0.0, 0.0), scale=None) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if scale is not None:
        T[:3, :3] = T[:3, :3] @ np.diag(scale)
    T[:3, 3] = p
    return T


def _ellipsoid_transforms(robot, q, scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions (..., k, 3), quaternions xyzw (..., k, 4) and scales (..., k, 3) of the link
    points' ellipsoids (eq 6) at q (n,) or (T, n); radii times `scale` [m], floored flat."""
    from ...avoidance.manipulability import avoidance_ellipsoids

    q = np.atleast_2d(q)
    U, s = avoidance_ellipsoids(robot, q)  # (T, k, m, m), (T, k, m)
    kin = robot.kinematics(q)
    T_, k, m = s.shape
    R = np.zeros((T_, k, 3, 3))
    sc = np.full((T_, k, 3), ELLIPSOID_FLAT_M)
    ax = list(robot.position_axes)
    for j in range(m):
        R[:, :, ax, j] = U[:, :, :, j]
        sc[:, :, j] = np.maximum(scale * s[:, :, j], ELLIPSOID_FLAT_M)
    if m == 2:  # planar: the third axis is the missing world axis
        other = [a for a in range(3) if a not in ax]
        R[:, :, other[0], 2] = 1.0
    elif m < 2:
        raise SettingError("task_axes", robot.task_axes, "2 or 3 linear task axes for the view")
    det = np.linalg.det(R)
    R[..., :, 2] *= np.where(det < 0, -1.0, 1.0)[..., None]
    quat = np.array([pin.Quaternion(Ri).coeffs() for Ri in R.reshape(-1, 3, 3)])
    return kin.r_links, quat.reshape(T_, k, 4), sc


def _auto_ellipsoid_scale(robot, q0=None) -> float:
    """Drawing scale of the ellipsoids, the same for every view of a robot: the 90th percentile
    of the largest semi-axis over 200 seeded random configurations is drawn ELLIPSOID_SIZE_M."""
    from ...avoidance.manipulability import avoidance_ellipsoids

    q = robot.random_q(np.random.default_rng(5), 200, margin=0.05)
    _, s = avoidance_ellipsoids(robot, q)
    big = float(np.percentile(s.max(axis=(-1, -2)), 90)) if np.size(s) else 0.0
    return ELLIPSOID_SIZE_M / big if big > 1e-9 else 1.0


def _scene_points(robot, scene, q0, path_points) -> np.ndarray:
    """Points that the default camera keeps in view: path, scene, robot at q0, base."""
    from ...avoidance.scene import Box, Capsule, Cylinder, Sphere

    pts = [np.asarray(path_points, float).reshape(-1, 3), np.zeros((1, 3))]
    kin = robot.kinematics(q0)
    pts += [kin.seg_a[0], kin.seg_b[0], kin.r_hand]
    for prim in scene.primitives if scene is not None else ():
        if isinstance(prim, Box):
            corners = np.array(np.meshgrid(*[[-0.5, 0.5]] * 3)).reshape(3, -1).T
            pts.append(np.asarray(prim.center) + (corners * prim.size) @ prim.R.T)
        elif isinstance(prim, Sphere):
            pts.append(np.asarray(prim.center) + prim.radius * np.vstack([np.eye(3), -np.eye(3)]))
        elif isinstance(prim, Capsule):
            pts.append(np.array([prim.a, prim.b]))
        elif isinstance(prim, Cylinder):  # the corners of its bounding box
            corners = np.array(np.meshgrid(*[[-0.5, 0.5]] * 3)).reshape(3, -1).T
            size = np.array([2 * prim.radius, 2 * prim.radius, prim.height])
            pts.append(np.asarray(prim.center) + (corners * size) @ prim.R.T)
    return np.vstack(pts)


def _path_points(sc, duration_s: float, samples: int = 200) -> np.ndarray:
    ts = np.linspace(0.0, duration_s, samples)
    return _embed(sc.robot, np.array([sc.path(t)[0] for t in ts]))
