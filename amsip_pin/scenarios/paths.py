"""Desired hand paths: callables t -> (r_d(t), r'_d(t)) in the robot's task axes [m, m/s].

Any callable of that form is a path; `LinePath` and `ArcPath` are the two shapes the built-in
and the random scenarios use, `PosePath` a straight line with a rotation. All validate their
parameters at construction, and the time at each call (`SettingError` naming the
parameter and what is allowed).

**With orientation** (a robot whose task has angular axes, `kinematics.pose`) a path gives
the task vector and the twist: r_d(t) = (the position rows, then the 9 entries of the
desired hand rotation R_d(t), world, row-major), shape (task_size,), and xi_d(t) = (the
linear velocity rows, then the rows of the world angular velocity omega_d, R_d' =
[omega_d]_x R_d), shape (m,). `LinePath` and `ArcPath` hold a fixed rotation
(``orientation=``, omega_d = 0); `PosePath` turns along the geodesic between its ends.
`pose(t)` gives the desired hand pose as a `pin.SE3`.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .._checks import check_array, check_number
from ..exceptions import SettingError
from ..kinematics.pose import (
    POSE_AXES,
    check_rotation,
    exp3,
    log3,
    parse_task_axes,
    split_axes,
)

#: The motions of a `LinePath`.
LINE_MODES = ("once", "back-and-forth")
#: Largest path coordinate [m] (a manipulator's hand path is metres; beyond it squares overflow).
PATH_MAX_M = 1e6


def _point(name: str, value: object, dim: int | None = None) -> np.ndarray:
    expected = "a point [m]: 2 or 3 finite numbers" if dim is None else f"({dim},) [m]"
    p = check_array(name, value, (-1,), expected, setting=True)
    if (dim is None and p.size not in (2, 3)) or (dim is not None and p.size != dim):
        raise SettingError(name, value, expected)
    if np.any(np.abs(p) > PATH_MAX_M):
        raise SettingError(name, value, f"{expected}, within +-{PATH_MAX_M:g} m")
    return p


def _time(t: object) -> float:
    """The time a path is called at, a finite real number [s] (`SettingError` otherwise:
    held at its ends, a path would silently answer NaN or infinite times with an end point)."""
    if isinstance(t, float):  # a float or a numpy float64: the call of every control period
        if not math.isfinite(t):
            raise SettingError("t", t, "a finite time [s]")
        return float(t)
    if isinstance(t, (bool, np.bool_)) or not isinstance(t, numbers.Real):
        raise SettingError("t", t, "a finite time [s] (one real number)")
    try:
        value = float(t)
    except OverflowError:  # an int beyond the floats
        raise SettingError("t", t, "a finite time [s]") from None
    if not math.isfinite(value):
        raise SettingError("t", t, "a finite time [s]")
    return value


def _orientation(owner: str, orientation: object, rotation_axes: object):
    """(R (3, 3) or None, rotation axes) of a path's ``orientation=`` and ``rotation_axes=``."""
    if orientation is None:
        return None, ()
    R = check_rotation(f"{owner}.orientation", orientation)
    allowed = "distinct world axes among 0, 1, 2 (the task's angular axes minus 3)"
    try:
        axes = tuple(int(a) for a in rotation_axes)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise SettingError(f"{owner}.rotation_axes", rotation_axes, allowed) from None
    if not axes or len(set(axes)) != len(axes) or not all(0 <= a <= 2 for a in axes):
        raise SettingError(f"{owner}.rotation_axes", rotation_axes, allowed)
    return R, axes


def _with_orientation(r, rdot, R, axes):
    """The task vector and twist of a position path with the fixed rotation R (or r, rdot)."""
    if R is None:
        return r, rdot
    return np.concatenate([r, R.reshape(9)]), np.concatenate([rdot, np.zeros(len(axes))])


def _se3(p: np.ndarray, R: np.ndarray) -> pin.SE3:
    """The pose of a hand point p (2 or 3 numbers: a planar point has z = 0) and rotation R."""
    p3 = np.zeros(3)
    p3[: p.size] = p
    return pin.SE3(np.array(R, float), p3)


def _fixed_pose(owner: str, R, r: np.ndarray) -> pin.SE3:
    if R is None:
        raise SettingError(
            f"{owner}.orientation", None, "a rotation matrix: pose(t) needs the path's rotation"
        )
    return _se3(r, R)


def _progress(mode: str, T: float, t: float) -> tuple[float, float]:
    """(s(t), s'(t)) of a straight path's motions (`LINE_MODES`)."""
    if mode == "back-and-forth":
        return 0.5 * (1.0 - np.cos(np.pi * t / T)), 0.5 * np.pi / T * np.sin(np.pi * t / T)
    if t < 0:
        return 0.0, 0.0
    if t < T:
        return t / T, 1.0 / T
    return 1.0, 0.0


@dataclass(frozen=True)
class LinePath:
    """Straight segment from `start` to `end` [m] in `duration_s` [s].

    mode "once": constant speed, r_d(t) = start + (t / T)(end - start) on [0, T), then held
    at `end` (so preview targets past the end stay reachable; before 0 held at `start`).
    mode "back-and-forth": s(t) = (1 - cos(pi t / T)) / 2, a smooth ping-pong of period 2T.

    Args:
        start: First point (m,) [m], in the robot's linear task axes (3 numbers, 2 for a
            planar arm).
        end: Last point (m,) [m], as many numbers as `start`.
        duration_s: T [s] > 0, the time from `start` to `end`.
        mode: "once" | "back-and-forth".
        orientation: A fixed hand rotation R_d (3, 3) (world) for a robot whose task has
            angular axes: the path then gives task vectors and twists (module docstring).
        rotation_axes: The world axes of the task's angular rows (its angular task axes
            minus 3; default all three).
    """

    start: tuple
    end: tuple
    duration_s: float
    mode: str = "once"
    orientation: object = field(default=None, compare=False)
    rotation_axes: tuple = (0, 1, 2)

    if TYPE_CHECKING:  # set by __post_init__ (at run time not dataclass fields)
        _a: np.ndarray = field(init=False)  # start [m]
        _ab: np.ndarray = field(init=False)  # end - start [m]
        _R: np.ndarray | None = field(init=False)  # the fixed rotation
        _rot: tuple = field(init=False)  # the angular rows' world axes (with a rotation)

    def __post_init__(self):
        a = _point("LinePath.start", self.start)
        b = _point("LinePath.end", self.end, a.size)
        check_number("LinePath.duration_s", self.duration_s, lo=0.0, lo_open=True)
        if self.mode not in LINE_MODES:
            raise SettingError("LinePath.mode", self.mode, " | ".join(LINE_MODES))
        R, rot = _orientation("LinePath", self.orientation, self.rotation_axes)
        object.__setattr__(self, "_a", a)
        object.__setattr__(self, "_ab", b - a)
        object.__setattr__(self, "_R", R)
        object.__setattr__(self, "_rot", rot)

    @property
    def length_m(self) -> float:
        """|end - start| [m]."""
        return float(np.linalg.norm(self._ab))

    def __call__(self, t: float):
        t = _time(t)
        s, ds = _progress(self.mode, self.duration_s, t)
        return _with_orientation(self._a + s * self._ab, ds * self._ab, self._R, self._rot)

    def pose(self, t: float) -> pin.SE3:
        """The desired hand pose at t (needs ``orientation``; a planar point has z = 0)."""
        t = _time(t)
        s, _ = _progress(self.mode, self.duration_s, t)
        return _fixed_pose("LinePath", self._R, self._a + s * self._ab)


@dataclass(frozen=True)
class ArcPath:
    """Circular arc at constant speed, then held at its end:

        r_d(t) = center + radius (cos th(t) u + sin th(t) v),
        th(t) = angle0 + s(t) (angle1 - angle0),  s(t) = clip(t / T, 0, 1).

    Args:
        center: Centre of the circle (m,) [m].
        radius: Radius [m] > 0.
        u: Unit vector (m,) of the circle's plane (th = 0).
        v: Unit vector (m,) of the plane, orthogonal to `u` (th = pi / 2).
        angle0: Start angle [rad].
        angle1: End angle [rad] (smaller than `angle0`: clockwise about u x v).
        duration_s: T [s] > 0, the time from `angle0` to `angle1`.
        orientation, rotation_axes: A fixed hand rotation, as `LinePath`'s.
    """

    center: tuple
    radius: float
    u: tuple
    v: tuple
    angle0: float
    angle1: float
    duration_s: float
    orientation: object = field(default=None, compare=False)
    rotation_axes: tuple = (0, 1, 2)

    if TYPE_CHECKING:  # set by __post_init__
        _c: np.ndarray = field(init=False)
        _u: np.ndarray = field(init=False)
        _v: np.ndarray = field(init=False)
        _R: np.ndarray | None = field(init=False)
        _rot: tuple = field(init=False)

    def __post_init__(self):
        c = _point("ArcPath.center", self.center)
        u, v = _point("ArcPath.u", self.u, c.size), _point("ArcPath.v", self.v, c.size)
        for name, w in (("u", u), ("v", v)):
            if abs(float(np.linalg.norm(w)) - 1.0) > 1e-9:
                raise SettingError(f"ArcPath.{name}", getattr(self, name), "a unit vector")
        if abs(float(u @ v)) > 1e-9:
            raise SettingError("ArcPath.v", self.v, "a unit vector orthogonal to u")
        check_number("ArcPath.radius", self.radius, lo=0.0, lo_open=True, hi=PATH_MAX_M)
        check_number("ArcPath.angle0", self.angle0)
        check_number("ArcPath.angle1", self.angle1)
        check_number("ArcPath.duration_s", self.duration_s, lo=0.0, lo_open=True)
        R, rot = _orientation("ArcPath", self.orientation, self.rotation_axes)
        object.__setattr__(self, "_c", c)
        object.__setattr__(self, "_u", u)
        object.__setattr__(self, "_v", v)
        object.__setattr__(self, "_R", R)
        object.__setattr__(self, "_rot", rot)

    @property
    def length_m(self) -> float:
        """Arc length radius |angle1 - angle0| [m]."""
        return float(self.radius * abs(self.angle1 - self.angle0))

    def __call__(self, t: float):
        t = _time(t)
        c, u, v = self._c, self._u, self._v
        s = min(max(t / self.duration_s, 0.0), 1.0)
        w = (self.angle1 - self.angle0) / self.duration_s if 0 <= t < self.duration_s else 0.0
        th = self.angle0 + s * (self.angle1 - self.angle0)
        r = c + self.radius * (np.cos(th) * u + np.sin(th) * v)
        rdot = self.radius * w * (-np.sin(th) * u + np.cos(th) * v)
        return _with_orientation(r, rdot, self._R, self._rot)

    def pose(self, t: float) -> pin.SE3:
        """The desired hand pose at t (needs ``orientation``)."""
        return _fixed_pose("ArcPath", self._R, self(t)[0][: self._c.size])


def _se3_arg(name: str, value: object) -> pin.SE3:
    """A pose: a `pin.SE3` or a 4 x 4 homogeneous matrix (SettingError otherwise)."""
    if isinstance(value, pin.SE3):
        M = np.array(value.homogeneous)
    else:
        try:
            M = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise SettingError(name, value, "a pin.SE3 or a 4 x 4 homogeneous matrix") from None
    if M.shape != (4, 4) or not np.all(np.isfinite(M)) or np.any(M[3] != (0, 0, 0, 1)):
        raise SettingError(name, value, "a pin.SE3 or a 4 x 4 homogeneous matrix")
    R = check_rotation(name + " rotation", M[:3, :3])
    _point(name + " translation", M[:3, 3], 3)
    return pin.SE3(R, M[:3, 3].copy())


@dataclass(frozen=True, eq=False)
class PosePath:
    """A straight line with a geodesic rotation, both at constant rates, from the pose
    `start` to `end` in `duration_s` (mode "once"; held at `start` before 0 and at `end`
    after T), or as a smooth ping-pong of period 2T ("back-and-forth", as `LinePath`):

        p_d(t) = p_0 + s(t) (p_1 - p_0),   R_d(t) = exp3(s(t) w) R_0,   w = log3(R_1 R_0^T),
        v_d = s'(t) (p_1 - p_0),           omega_d = s'(t) w   (world axes),

    s(t) = clip(t / T, 0, 1) for "once". Calling the path gives (r_d(t), xi_d(t)) of the
    task axes (module docstring): the position rows and R_d (9, row-major), and the twist
    rows [v_d; omega_d]; `pose(t)` the `pin.SE3` (R_d(t), p_d(t)).

    Args:
        start: The first pose: a `pin.SE3` (or a 4 x 4 homogeneous matrix), world [m].
        end: The last pose.
        duration_s: T [s] > 0.
        mode: "once" | "back-and-forth".
        task_axes: The robot's task axes whose rows the path gives (default the pose, 0-5;
            any with angular axes, e.g. (0, 1, 5) for a planar arm and its heading).
    """

    start: pin.SE3
    end: pin.SE3
    duration_s: float
    mode: str = "once"
    task_axes: tuple = POSE_AXES

    if TYPE_CHECKING:  # set by __post_init__
        _p0: np.ndarray = field(init=False)
        _dp: np.ndarray = field(init=False)
        _R0: np.ndarray = field(init=False)
        _w: np.ndarray = field(init=False)
        _pos: list = field(init=False)
        _rows: list = field(init=False)

    def __post_init__(self):
        a, b = _se3_arg("PosePath.start", self.start), _se3_arg("PosePath.end", self.end)
        check_number("PosePath.duration_s", self.duration_s, lo=0.0, lo_open=True)
        if self.mode not in LINE_MODES:
            raise SettingError("PosePath.mode", self.mode, " | ".join(LINE_MODES))
        axes = parse_task_axes(self.task_axes)
        pos, rot = split_axes(axes)
        if not rot:
            raise SettingError(
                "PosePath.task_axes", self.task_axes, "task axes with angular axes (3-5)"
            )
        set_ = object.__setattr__
        set_(self, "start", a)
        set_(self, "end", b)
        set_(self, "task_axes", axes)
        set_(self, "_p0", np.array(a.translation))
        set_(self, "_dp", np.array(b.translation) - np.array(a.translation))
        set_(self, "_R0", np.array(a.rotation))
        set_(self, "_w", log3(np.array(b.rotation) @ np.array(a.rotation).T))
        set_(self, "_pos", list(pos))
        set_(self, "_rows", list(axes))

    @property
    def length_m(self) -> float:
        """|p_1 - p_0| [m]."""
        return float(np.linalg.norm(self._dp))

    @property
    def angle_rad(self) -> float:
        """The rotation's angle |w| [rad] from `start` to `end` (in [0, pi])."""
        return float(np.linalg.norm(self._w))

    def _at(self, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        s, ds = _progress(self.mode, self.duration_s, _time(t))
        return self._p0 + s * self._dp, exp3(s * self._w) @ self._R0, ds

    def pose(self, t: float) -> pin.SE3:
        """The desired hand pose at t: `pin.SE3` (R_d(t), p_d(t))."""
        p, R, _ = self._at(t)
        return pin.SE3(R, p)

    def __call__(self, t: float):
        p, R, ds = self._at(t)
        twist = np.concatenate([ds * self._dp, ds * self._w])
        return np.concatenate([p[self._pos], R.reshape(9)]), twist[self._rows]


@dataclass(frozen=True)
class JointPath:
    """A joint-space reference from `start` to `end` [rad] in `duration_s` [s]:
    q_r(t) = start + s(t) (end - start), s(t) = t / T on [0, T) (`LinePath`'s "once"), held
    at `start` before 0 and at `end` from T on. A reaching task's posture reference
    (`Scenario.posture`): the configuration the null-space term is drawn toward moves from
    the start configuration to the goal's as the hand moves (`NullSpaceLaw.posture_term`).

    Args:
        start: The first configuration (n,) [rad].
        end: The last configuration (n,) [rad], as many angles as `start`.
        duration_s: T [s] > 0.
    """

    start: tuple
    end: tuple
    duration_s: float

    if TYPE_CHECKING:  # set by __post_init__
        _a: np.ndarray = field(init=False)
        _ab: np.ndarray = field(init=False)

    def __post_init__(self):
        a = check_array("JointPath.start", self.start, (-1,), "(n,) joint angles [rad]",
                        setting=True)  # fmt: skip
        n = a.size
        b = check_array("JointPath.end", self.end, (n,), f"({n},) joint angles [rad]",
                        setting=True)  # fmt: skip
        check_number("JointPath.duration_s", self.duration_s, lo=0.0, lo_open=True)
        object.__setattr__(self, "start", tuple(a.tolist()))
        object.__setattr__(self, "end", tuple(b.tolist()))
        object.__setattr__(self, "_a", a)
        object.__setattr__(self, "_ab", b - a)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q_r(t) (n,) [rad], q_r'(t) (n,) [rad/s])."""
        s, ds = _progress("once", self.duration_s, _time(t))
        if s == 1.0:  # held: the end itself (a + (b - a) may differ from b in the last bit)
            return np.array(self.end), np.zeros_like(self._a)
        return self._a + s * self._ab, ds * self._ab
