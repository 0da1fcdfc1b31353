"""The hand task with orientation: task axes, the task vector and the task error.

**Task axes** 0, 1, 2 are the world-aligned linear axes x, y, z of the hand's position;
3, 4, 5 the world-aligned angular axes (rotations about x, y, z). The hand Jacobian of a
task takes these rows of the hand frame's 6 x n LOCAL_WORLD_ALIGNED Jacobian [J_v; J_w];
the link points keep their position Jacobians, over the linear task axes only.

**The task vector** x (what a path gives as its target r_d, and what the hand's kinematics
report as r) holds, in order, the hand position along the linear task axes, then, for a
task with angular axes, the hand rotation matrix R (3 x 3, world, row-major: 9 numbers).
A position task's task vector is its position, as before. Its size is
`task_size(task_axes)`: m for a position task, (linear axes) + 9 with angular axes.

**The task error** e (m,) of a target x_d at x: the position rows p_d - p, then the rows of
e_R = log3(R_d R^T) of the angular task axes (the rotation vector of the rotation from the
hand to the target, in world axes: R_d = exp3(e_R) R). A twist (m,) has the same rows: the
hand's linear velocity, then its world angular velocity omega (R' = [omega]_x R), so that
e_R' = omega_d - omega to first order and the law q'_d = J^+ (xi_d + K e) drives e to 0.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import SettingError

#: The task axes of `task_axes="pose"`: the hand's position and orientation.
POSE_AXES = (0, 1, 2, 3, 4, 5)
#: The task axes of `task_axes="position"`: the hand's position in space.
POSITION_AXES = (0, 1, 2)
#: The shorthands `load_robot(task_axes=...)` accepts.
TASK_SHORTHANDS = {"pose": POSE_AXES, "position": POSITION_AXES}
#: |sin theta| below which `log3` takes the rotation axis from the symmetric part of R
#: (theta near pi, where the antisymmetric part loses its direction).
LOG3_NEAR_PI = 1e-3


def parse_task_axes(task_axes: object) -> tuple[int, ...]:
    """Task axes as a tuple: distinct ints 0-5, at least one linear axis (0-2), the linear
    axes before the angular ones; or a shorthand of `TASK_SHORTHANDS` ("pose" = 0-5,
    "position" = 0-2). SettingError otherwise."""
    allowed = (
        "distinct task axes among 0, 1, 2 (world linear x, y, z) and 3, 4, 5 (world angular "
        "x, y, z), at least one linear axis, the linear axes first, e.g. (0, 1, 2), (0, 1), "
        "(0, 1, 5) or (0, 1, 2, 3, 4, 5); or 'pose' (0-5) or 'position' (0-2)"
    )
    if isinstance(task_axes, str):
        if task_axes not in TASK_SHORTHANDS:
            raise SettingError("task_axes", task_axes, allowed)
        return TASK_SHORTHANDS[task_axes]
    try:
        axes: tuple = tuple(task_axes)  # type: ignore[arg-type]
    except TypeError:
        raise SettingError("task_axes", task_axes, allowed) from None
    ok = (
        bool(axes)
        and all(
            isinstance(a, int | np.integer) and not isinstance(a, bool) and 0 <= a <= 5
            for a in axes
        )
        and len(set(axes)) == len(axes)
    )
    if not ok:
        raise SettingError("task_axes", task_axes, allowed)
    axes = tuple(int(a) for a in axes)
    linear = [a < 3 for a in axes]
    if not linear[0] or linear != sorted(linear, reverse=True):
        raise SettingError("task_axes", task_axes, allowed)
    return axes


def split_axes(task_axes: tuple[int, ...]) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(world axes of the position rows, world axes of the rotation rows) of task axes:
    (0, 1, 2, 5) -> ((0, 1, 2), (2,))."""
    return tuple(a for a in task_axes if a < 3), tuple(a - 3 for a in task_axes if a >= 3)


def task_size(task_axes: tuple[int, ...]) -> int:
    """Size of the task vector: the linear axes, + 9 (the rotation matrix) with angular ones."""
    pos, rot = split_axes(task_axes)
    return len(pos) + (9 if rot else 0)


def task_vector(task_axes: tuple[int, ...], p: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The task vector of hand positions p (..., 3) [m] and rotations R (..., 3, 3)."""
    pos, rot = split_axes(task_axes)
    x = np.asarray(p)[..., list(pos)]
    if not rot:
        return x
    R = np.asarray(R)
    return np.concatenate([x, R.reshape(R.shape[:-2] + (9,))], axis=-1)


def task_rotation(task_axes: tuple[int, ...], x: np.ndarray) -> np.ndarray:
    """The rotation matrices (..., 3, 3) of task vectors x (..., `task_size`) with angular
    axes."""
    n_pos = len(split_axes(task_axes)[0])
    x = np.asarray(x)
    return x[..., n_pos : n_pos + 9].reshape(x.shape[:-1] + (3, 3))


def task_error(task_axes: tuple[int, ...], x_d: np.ndarray, x: np.ndarray) -> np.ndarray:
    """e (..., m) of targets x_d at task vectors x (both (..., `task_size`)): position rows
    p_d - p, then log3(R_d R^T) along the angular axes (module docstring)."""
    pos, rot = split_axes(task_axes)
    x_d, x = np.asarray(x_d, float), np.asarray(x, float)
    n_pos = len(pos)
    e_p = x_d[..., :n_pos] - x[..., :n_pos]
    if not rot:
        return e_p
    R_d, R = task_rotation(task_axes, x_d), task_rotation(task_axes, x)
    e_R = log3(R_d @ np.swapaxes(R, -1, -2))
    return np.concatenate([e_p, e_R[..., list(rot)]], axis=-1)


def error_norms(task_axes: tuple[int, ...], e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(|position rows| [m], |rotation rows| [rad]) of task errors e (..., m)."""
    n_pos = len(split_axes(task_axes)[0])
    return np.linalg.norm(e[..., :n_pos], axis=-1), np.linalg.norm(e[..., n_pos:], axis=-1)


def skew(w: np.ndarray) -> np.ndarray:
    """[w]_x (..., 3, 3) of vectors w (..., 3)."""
    w = np.asarray(w, float)
    z = np.zeros(w.shape[:-1])
    x, y, c = w[..., 0], w[..., 1], w[..., 2]
    return np.stack(
        [np.stack([z, -c, y], -1), np.stack([c, z, -x], -1), np.stack([-y, x, z], -1)], -2
    )


def exp3(w: np.ndarray) -> np.ndarray:
    """Rotation matrices exp([w]_x) (..., 3, 3) of rotation vectors w (..., 3) [rad]
    (Rodrigues; a Taylor series for small angles)."""
    w = np.asarray(w, float)
    th2 = np.sum(w * w, axis=-1)[..., None, None]
    th = np.sqrt(th2)
    small = th2 < 1e-8
    safe = np.where(small, 1.0, th)
    a = np.where(small, 1.0 - th2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(safe)) / (safe * safe))
    K = skew(w)
    return np.eye(3) + a * K + b * (K @ K)


def log3(R: np.ndarray) -> np.ndarray:
    """Rotation vectors w (..., 3) [rad], |w| in [0, pi], with exp3(w) = R, of rotation
    matrices R (..., 3, 3) (the inverse of `exp3`; Pinocchio's ``pin.log3``).

    theta = atan2(|s|, c), s = vee(R - R^T) / 2 = sin theta a, c = (tr R - 1) / 2; w =
    theta s / |s| (theta / |s| -> 1 at theta = 0). Within |s| < `LOG3_NEAR_PI` of theta =
    pi the axis a comes from the symmetric part, (R + R^T) / 2 - c I = (1 - c) a a^T (its
    largest column), its sign from s.
    """
    R = np.asarray(R, float)
    s = 0.5 * np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    c = 0.5 * (R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2] - 1.0)
    sn = np.linalg.norm(s, axis=-1)
    th = np.arctan2(sn, c)
    near_pi = (sn < LOG3_NEAR_PI) & (c < 0.0)
    scale = np.where(sn > 0.0, th / np.where(sn > 0.0, sn, 1.0), 1.0)
    w = scale[..., None] * s
    if np.any(near_pi):
        B = 0.5 * (R[near_pi] + np.swapaxes(R[near_pi], -1, -2))
        B = B - c[near_pi][:, None, None] * np.eye(3)
        col = np.argmax(np.diagonal(B, axis1=-2, axis2=-1), axis=-1)
        a = B[np.arange(B.shape[0]), :, col]
        a = a / np.linalg.norm(a, axis=-1, keepdims=True)
        sign = np.where(np.einsum("pa,pa->p", a, s[near_pi]) < 0.0, -1.0, 1.0)
        w[near_pi] = (sign * th[near_pi])[:, None] * a
    return w


def check_rotation(name: str, R: object) -> np.ndarray:
    """A rotation matrix (3, 3): orthonormal to 1e-9 with det +1 (SettingError otherwise)."""
    expected = "a rotation matrix (3, 3): orthonormal, det +1"
    try:
        M = np.asarray(R, dtype=float)
    except (TypeError, ValueError):
        raise SettingError(name, R, expected) from None
    if (
        M.shape != (3, 3)
        or not np.all(np.isfinite(M))
        or np.abs(M @ M.T - np.eye(3)).max() > 1e-9
        or np.linalg.det(M) < 0
    ):
        raise SettingError(name, R, expected)
    return M.copy()


__all__ = [
    "POSE_AXES",
    "POSITION_AXES",
    "TASK_SHORTHANDS",
    "check_rotation",
    "error_norms",
    "exp3",
    "log3",
    "parse_task_axes",
    "skew",
    "split_axes",
    "task_error",
    "task_rotation",
    "task_size",
    "task_vector",
]
