"""Desired hand paths: callables t -> (r_d(t), r'_d(t)) in the robot's task axes [m, m/s]."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .._checks import check_array, check_number
from ..exceptions import SettingError

#: Largest path coordinate [m] (a hand path of a manipulator is metres).
PATH_MAX_M = 1e6
PATH_MODES = ("once", "back-and-forth")


def _point(name: str, value, m: int | None = None) -> np.ndarray:
    """A finite point of 2 or 3 (or `m`) real coordinates within +-PATH_MAX_M [m]."""
    expected = f"({m},) [m]" if m else "(2,) or (3,) [m]"
    a = check_array(name, value, (-1,), expected, setting=True)
    if a.shape[0] not in ((m,) if m else (2, 3)) or np.any(np.abs(a) > PATH_MAX_M):
        raise SettingError(name, value, f"{expected}, finite, within +-{PATH_MAX_M:g} m")
    return a


@dataclass(frozen=True)
class LinePath:
    """Straight segment from `start` to `end` [m] in `duration_s` [s].

    mode "once": constant speed, then held at `end` (so preview targets past the end stay
    reachable). mode "back-and-forth": s(t) = (1 - cos(pi t / T)) / 2, a smooth ping-pong.
    """

    start: tuple
    end: tuple
    duration_s: float
    mode: str = "once"

    if TYPE_CHECKING:  # set by __post_init__ (at run time not dataclass fields)
        _a: np.ndarray = field(init=False)  # start [m]
        _ab: np.ndarray = field(init=False)  # end - start [m]

    def __post_init__(self):
        a = _point("start", self.start)
        b = _point("end", self.end, a.shape[0])
        check_number("duration_s", self.duration_s, lo=0.0, lo_open=True)
        if self.mode not in PATH_MODES:
            raise SettingError("mode", self.mode, " | ".join(PATH_MODES))
        object.__setattr__(self, "_a", a)
        object.__setattr__(self, "_ab", b - a)

    def __call__(self, t: float):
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
    """Circular arc [m]: centre, radius, in the plane spanned by unit `u`, `v`; angle from
    `angle0` to `angle1` [rad] at constant speed in `duration_s`, then held."""

    center: tuple
    radius: float
    u: tuple
    v: tuple
    angle0: float
    angle1: float
    duration_s: float

    def __post_init__(self):
        c = _point("center", self.center)
        _point("u", self.u, c.shape[0]), _point("v", self.v, c.shape[0])
        check_number("radius", self.radius, lo=0.0, hi=PATH_MAX_M)
        check_number("angle0", self.angle0), check_number("angle1", self.angle1)
        check_number("duration_s", self.duration_s, lo=0.0, lo_open=True)

    def __call__(self, t: float):
        c, u, v = (np.asarray(x, float) for x in (self.center, self.u, self.v))
        s = min(max(t / self.duration_s, 0.0), 1.0)
        w = (self.angle1 - self.angle0) / self.duration_s if 0 <= t < self.duration_s else 0.0
        th = self.angle0 + s * (self.angle1 - self.angle0)
        r = c + self.radius * (np.cos(th) * u + np.sin(th) * v)
        rdot = self.radius * w * (-np.sin(th) * u + np.cos(th) * v)
        return r, rdot
