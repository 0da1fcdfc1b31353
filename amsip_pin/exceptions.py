"""Exceptions of amsip_pin: one base class, specific subclasses carrying the useful facts."""

from __future__ import annotations

from collections.abc import Iterable


class AmsipError(Exception):
    """Base of every exception amsip_pin raises."""


class RobotLoadError(AmsipError):
    """A robot description could not be loaded (missing file, invalid URDF, unsupported joint)."""


class UnknownRobotError(AmsipError, KeyError):
    """A robot name that `load_robot` does not know."""

    def __init__(self, name: str, known: Iterable[str]):
        self.name, self.known = name, tuple(known)
        super().__init__(
            f"unknown robot {name!r}; known robots: {', '.join(self.known)} "
            "(or pass the path of a URDF file)"
        )

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return self.args[0]


class UnknownFrameError(AmsipError, KeyError):
    """A frame name that the model does not have; lists the valid names."""

    def __init__(self, name: str, valid: Iterable[str]):
        self.name, self.valid = name, tuple(valid)
        super().__init__(f"unknown frame {name!r}; valid frames: {', '.join(self.valid)}")

    def __str__(self) -> str:
        return self.args[0]


class ShapeError(AmsipError, ValueError):
    """An array of the wrong shape; says the expected and the given shape."""

    def __init__(self, what: str, expected: str, given: tuple):
        self.what, self.expected, self.given = what, expected, tuple(given)
        super().__init__(f"{what} must have shape {expected}, got {self.given}")


class DTypeError(ShapeError, TypeError):
    """Values that are not real numbers (complex, strings, bools, datetimes, objects); a
    `ShapeError` too (an array of the wrong kind)."""

    def __init__(self, what: str, expected: str, given: str):
        self.what, self.expected, self.given = what, expected, (given,)
        AmsipError.__init__(self, f"{what} must be {expected}; got {given}")


class NonFiniteError(AmsipError, ValueError):
    """NaN or inf where finite numbers are required."""


class SceneError(AmsipError, ValueError):
    """An invalid scene primitive or scene parameter."""


class ProblemFileError(AmsipError, ValueError):
    """A planning-scene or motion-request file (MoveIt YAML) that cannot be read: not YAML,
    a missing or malformed field, an unsupported object (a mesh, a cone, a plane) or a joint
    the robot has and the file lacks. Names the file and the field."""

    def __init__(self, path: object, field: str, message: str):
        self.path, self.field = str(path), field
        super().__init__(f"{self.path}: {field}: {message}" if field else f"{self.path}: {message}")


class ProblemDataError(AmsipError, OSError):
    """A problem set's data that is neither on disk nor fetchable (offline, a failed or
    corrupt download, an unknown set); says what to do (e.g. give ``problems_dir``)."""


class SettingError(AmsipError, ValueError):
    """A setting outside its allowed range; names the setting and the range."""

    def __init__(self, name: str, value, allowed: str):
        self.name, self.value, self.allowed = name, value, allowed
        super().__init__(f"invalid {name}={value!r}; allowed: {allowed}")


class MissingExtraError(SettingError):
    """An optional part of amsip_pin whose packages are not installed; names the extra
    (`pip install amsip_pin[EXTRA]`) and the import that failed."""

    def __init__(self, what: str, extra: str, missing: str):
        self.name, self.value, self.allowed = "extra", extra, f"pip install amsip_pin[{extra}]"
        self.what, self.extra, self.missing = what, extra, missing
        AmsipError.__init__(
            self,
            f"{what} needs the optional packages of the [{extra}] extra: "
            f"pip install amsip_pin[{extra}] (import failed: {missing})",
        )


class NotACloneError(AmsipError, FileNotFoundError):
    """A command that runs a part of the repository the wheel does not install (the
    benchmark harness, the top-level `benchmarks/`); names the folder looked for and what
    to do instead."""

    def __init__(self, what: str, folder: str):
        self.what, self.folder = what, folder
        super().__init__(
            f"{what} runs the benchmark harness of a clone of the repository (the top-level "
            f"benchmarks/ folder beside amsip_pin/; not found: {folder}), which a wheel does "
            "not install: clone the repository, `pip install -e .` in it, and run "
            f"`{what}` (or `python -m benchmarks`) from the clone"
        )


class UnreachablePathError(AmsipError, ValueError):
    """A desired hand path leaves the robot's reachable workspace."""


class PathWarning(AmsipError, UserWarning):
    """A desired hand path that IK reaches only approximately: somewhere its best miss is
    above the check's tolerance (0.1 mm) but within what counts as unreachable
    (`scenarios.library.UNREACHABLE_M`, `UNREACHABLE_RAD`); the message names t, r_d and
    the miss."""


class PlanningError(AmsipError, RuntimeError):
    """The motion planner found no path (within its time budget, or from an invalid start or
    goal); names the reason, the budget and the checks made."""


class SafetyError(AmsipError, RuntimeError):
    """The safety layer's QP found no joint velocity meeting its constraints."""


class RunFileError(AmsipError, OSError):
    """A run file that cannot be written or read."""


class ViewerError(AmsipError, RuntimeError):
    """The MeshCat server or the browser view failed (start-up, time-out)."""


class SweepError(AmsipError, ValueError):
    """A sweep spec that cannot run, or a results table that cannot be read or written."""


class DivergenceError(AmsipError, RuntimeError):
    """A simulated run whose state became non-finite or left the joint limits far.

    Carries the step and time where it was detected and the settings most likely at fault.
    """

    def __init__(self, message: str, step: int, t: float):
        self.step, self.t = step, t
        super().__init__(message)


class ResourceError(AmsipError, MemoryError):
    """A run or computation whose arrays would not fit in memory (estimated beforehand)."""


class ControllerStateError(AmsipError, RuntimeError):
    """A controller used out of order (`step` before `reset`)."""


class TimingError(AmsipError, ValueError):
    """A controller tick at a time its period clock cannot take (early, backwards, off the
    start); carries the time given and the times allowed."""

    def __init__(self, message: str, t: float, allowed: tuple[float, float]):
        self.t, self.allowed = t, allowed
        super().__init__(message)


class MeasurementError(AmsipError, ValueError):
    """A measured joint angle outside its joint's range by more than the tolerance
    (`control.limits.MEASUREMENT_TOL`): a sensor fault, a unit error or a wrong joint order.
    The controller commands nothing on it. Carries the joint, the value and the range."""

    def __init__(self, joint: str, value: float, allowed: tuple[float, float], tol: float):
        self.joint, self.value, self.allowed, self.tol = joint, value, allowed, tol
        lo, hi = allowed
        super().__init__(
            f"q_meas of joint {joint!r} is {value:.6g}, outside its range [{lo:.6g}, {hi:.6g}] "
            f"by more than {tol:g} (rad, or m for a prismatic joint): a sensor fault, "
            f"degrees for radians or another joint order? Nothing was commanded"
        )


class GeometryWarning(AmsipError, UserWarning):
    """A robot without usable collision geometry: its whole-body distances fall back to the
    link capsules (the reason is in the message and in ``run.resolved["collision"]``)."""
