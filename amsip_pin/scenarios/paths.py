"""Desired hand paths: callables t -> (r_d(t), r'_d(t)) in the robot's task axes [m, m/s].

Any callable of that form is a path; `LinePath` and `ArcPath` are the two shapes the built-in
and the random scenarios use. Both validate their parameters at construction, and the time
at each call (`SettingError` naming the parameter and what is allowed).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .._checks import check_array, check_number
from ..exceptions import SettingError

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
    if isinstance(t, (bool, np.bool_)) or not isinstance(t, numbers.Real):
        raise SettingError("t", t, "a finite time [s] (one real number)")
    try:
        value = float(t)
    except OverflowError:  # an int beyond the floats
        raise SettingError("t", t, "a finite time [s]") from None
    if not math.isfinite(value):
        raise SettingError("t", t, "a finite time [s]")
    return value


@dataclass(frozen=True)
class LinePath:
    """Straight segment from `start` to `end` [m] in `duration_s` [s].

    mode "once": constant speed, r_d(t) = start + (t / T)(end - start) on [0, T), then held
    at `end` (so preview targets past the end stay reachable; before 0 held at `start`).
    mode "back-and-forth": s(t) = (1 - cos(pi t / T)) / 2, a smooth ping-pong of period 2T.

    Args:
        start: First point (m,) [m], in the robot's task axes (3 numbers, 2 for a planar arm).
        end: Last point (m,) [m], as many numbers as `start`.
        duration_s: T [s] > 0, the time from `start` to `end`.
        mode: "once" | "back-and-forth".
    """

    start: tuple
    end: tuple
    duration_s: float
    mode: str = "once"

    if TYPE_CHECKING:  # set by __post_init__ (at run time not dataclass fields)
        _a: np.ndarray = field(init=False)  # start [m]
        _ab: np.ndarray = field(init=False)  # end - start [m]

    def __post_init__(self):
        a = _point("LinePath.start", self.start)
        b = _point("LinePath.end", self.end, a.size)
        check_number("LinePath.duration_s", self.duration_s, lo=0.0, lo_open=True)
        if self.mode not in LINE_MODES:
            raise SettingError("LinePath.mode", self.mode, " | ".join(LINE_MODES))
        object.__setattr__(self, "_a", a)
        object.__setattr__(self, "_ab", b - a)

    @property
    def length_m(self) -> float:
        """|end - start| [m]."""
        return float(np.linalg.norm(self._ab))

    def __call__(self, t: float):
        t = _time(t)
        T = self.duration_s
        if self.mode == "back-and-forth":
            s = 0.5 * (1.0 - np.cos(np.pi * t / T))
            ds = 0.5 * np.pi / T * np.sin(np.pi * t / T)
        elif t < 0:
            s, ds = 0.0, 0.0
        elif t < T:
            s, ds = t / T, 1.0 / T
        else:
            s, ds = 1.0, 0.0
        return self._a + s * self._ab, ds * self._ab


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
    """

    center: tuple
    radius: float
    u: tuple
    v: tuple
    angle0: float
    angle1: float
    duration_s: float

    if TYPE_CHECKING:  # set by __post_init__
        _c: np.ndarray = field(init=False)
        _u: np.ndarray = field(init=False)
        _v: np.ndarray = field(init=False)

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
        object.__setattr__(self, "_c", c)
        object.__setattr__(self, "_u", u)
        object.__setattr__(self, "_v", v)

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
        return r, rdot
