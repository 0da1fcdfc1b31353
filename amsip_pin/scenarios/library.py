"""Scenarios: a robot, its scene, a desired hand path and the initial configuration.

The built-in scenarios are registered by name ("straight", "planar", "curve");
`register_scenario` adds one of your own, so that settings (and sweeps) can name it.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .._checks import check_array, check_number
from .._registry import Registry
from ..avoidance.scene import Box, Capsule, Scene, Sphere, check_scene
from ..exceptions import PathWarning, SettingError, UnreachablePathError
from ..kinematics.ik import HandKinematics, solve_ik
from ..kinematics.pose import task_error
from ..kinematics.robot import Robot, check_robot, load_robot
from ..results import Run
from .paths import ArcPath, LinePath


@dataclass(frozen=True, eq=False)
class Scenario:
    """A robot, its scene, a desired hand path and the initial configuration.

    `path(t)` returns (r_d, r'_d) in the task axes of the robot [m, m/s] (with angular task
    axes the task vector and the twist, `scenarios.paths`). `q_posture` (n,) [rad], where
    set, is the configuration the task ends in (a reaching problem's goal): the null-space
    posture target of the laws that take one; None for a path-following task. `posture`,
    where set, is the posture reference on the way, t -> (q_r(t), q_r'(t)) ending at
    `q_posture` (a `JointPath`: a reaching task's goes from q0 to the goal as the hand
    moves); None: the posture target is `q_posture` throughout.
    """

    name: str
    robot: Robot
    scene: Scene
    path: Callable
    q0: np.ndarray
    duration_s: float
    overrides: dict = field(default_factory=dict)
    q_posture: np.ndarray | None = None
    posture: Callable | None = None


SCENARIOS = ("straight", "planar", "curve")


def _straight(speed_m_s=0.05, back_and_forth=False, duration_s=None, **kw):
    robot = load_robot("pa10")
    # The workpiece (target object) is a box in front of the robot; the hand (a tool 0.10 m
    # above the surface) runs along its near top edge. A spherical fixture hangs where the
    # elbow passes: the plain pseudo-inverse ("none") brings the upper arm 11 mm and the
    # forearm 19 mm from it, so avoidance matters.
    workpiece = Box(center=(0.55, 0.0, 0.20), size=(0.30, 0.90, 0.40))
    scene = Scene([workpiece, Sphere(center=(0.12, 0.10, 0.86), radius=0.06)], rho=0.10)
    start, end = np.array([0.40, -0.30, 0.50]), np.array([0.40, 0.30, 0.50])
    T = float(np.linalg.norm(end - start) / speed_m_s)
    path = LinePath(tuple(start), tuple(end), T, "back-and-forth" if back_and_forth else "once")
    q_seed = np.array([-0.6, 0.9, 0.0, 1.0, 0.0, 1.4, 0.0])
    q0, _ = solve_ik(robot, path(0.0)[0], q_seed)
    return robot, scene, path, q0, duration_s or T


def _planar(speed_m_s=0.06, back_and_forth=False, duration_s=None, **kw):
    robot = load_robot("planar4")
    scene = Scene(
        [
            Box(center=(0.78, 0.0, 0.0), size=(0.16, 0.8, 0.1)),
            Sphere(center=(0.35, 0.38, 0.0), radius=0.06),
        ],
        rho=0.10,
    )
    start, end = np.array([0.62, -0.25]), np.array([0.62, 0.25])
    T = float(np.linalg.norm(end - start) / speed_m_s)
    path = LinePath(tuple(start), tuple(end), T, "back-and-forth" if back_and_forth else "once")
    q0, _ = solve_ik(robot, path(0.0)[0], np.array([0.9, -0.9, -0.6, 0.4]))
    return robot, scene, path, q0, duration_s or T


def _curve(speed_m_s=0.05, duration_s=None, **kw):
    robot = load_robot("pa10")
    workpiece = Capsule(a=(0.55, 0.0, 0.0), b=(0.55, 0.0, 0.40), radius=0.12)
    scene = Scene([workpiece], rho=0.10)
    radius = 0.25
    angle0, angle1 = np.pi - 1.2, np.pi + 1.2
    T = float(radius * (angle1 - angle0) / speed_m_s)
    path = ArcPath((0.55, 0.0, 0.48), radius, (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), angle0, angle1, T)
    q0, _ = solve_ik(robot, path(0.0)[0], np.array([-0.6, 0.5, 0.0, 1.6, 0.0, 1.0, 0.0]))
    return robot, scene, path, q0, duration_s or T


#: Keyword overrides of the built-in scenarios.
BUILTIN_OVERRIDES = ("speed_m_s", "back_and_forth", "duration_s")


class _Entry(NamedTuple):
    builder: Callable[..., Scenario]
    overrides: tuple[str, ...]


#: The scenarios by name (the `scenario` setting).
SCENARIO_REGISTRY: Registry[_Entry] = Registry("scenario")


def register_scenario(
    name: str, builder: Callable[..., Scenario], overrides: tuple[str, ...] = ()
) -> None:
    """Make `scenario(name, **kw)` (and settings naming `name`) build `builder(**kw)`.

    Registering a name again replaces your earlier builder; the built-ins stay.

    Args:
        name: The scenario's name (not one of the built-ins).
        builder: Called with the keyword overrides; returns a `Scenario`.
        overrides: The keyword overrides the builder accepts.
    """
    if name in SCENARIOS:
        raise SettingError("scenario name", name, "a new name (not " + " | ".join(SCENARIOS) + ")")
    if not callable(builder):
        raise SettingError("builder", builder, "a callable returning an ap.Scenario")
    if name in SCENARIO_REGISTRY:
        SCENARIO_REGISTRY.remove(name)
    SCENARIO_REGISTRY.add(name, _Entry(builder, tuple(overrides)))


def scenario_names() -> tuple[str, ...]:
    """Every scenario name: the built-ins, then those registered."""
    return SCENARIO_REGISTRY.names()


def check_scenario_name(name: object) -> str:
    """A registered scenario name (SettingError listing them)."""
    return SCENARIO_REGISTRY.check(name)


def _builtin(build: Callable) -> Callable[..., Scenario]:
    def builder(name: str, **overrides) -> Scenario:
        for key in ("speed_m_s", "duration_s"):  # duration_s=None: the scenario's own
            if key in overrides and (key == "speed_m_s" or overrides[key] is not None):
                overrides[key] = check_number(key, overrides[key], lo=0.0, lo_open=True)
        if "back_and_forth" in overrides and not isinstance(overrides["back_and_forth"], bool):
            raise SettingError("back_and_forth", overrides["back_and_forth"], "True or False")
        robot, scene, path, q0, duration = build(**overrides)
        return Scenario(name, robot, scene, path, q0, float(duration), dict(overrides))

    return builder


for _name, _build in (("straight", _straight), ("planar", _planar), ("curve", _curve)):
    SCENARIO_REGISTRY.add(_name, _Entry(_builtin(_build), BUILTIN_OVERRIDES))


def check_overrides(name: str, overrides: dict) -> None:
    """SettingError for a keyword override the scenario `name` does not take."""
    allowed = SCENARIO_REGISTRY[name].overrides
    unknown = set(overrides) - set(allowed)
    if unknown:
        raise SettingError(
            "scenario override", sorted(unknown)[0], ", ".join(sorted(allowed)) or "none"
        )


def scenario(name: str = "straight", **overrides) -> Scenario:
    """A named scenario: "straight" (PA10 along a workpiece), "planar" (planar4, Fig. 4),
    "curve" (PA10 along an arc, the paper's future work), or one `register_scenario` added.

    Keyword overrides of the built-ins: speed_m_s [m/s], back_and_forth (bool),
    duration_s [s].
    """
    entry = SCENARIO_REGISTRY[name]
    check_overrides(name, overrides)
    if name in SCENARIOS:
        return entry.builder(name, **overrides)
    sc = entry.builder(**overrides)
    if not isinstance(sc, Scenario):
        raise SettingError("builder of scenario " + name, type(sc).__name__, "an ap.Scenario")
    return sc


def scenario_of(run: Run) -> Scenario:
    """Rebuild the scenario (robot, scene, path) a run was made with (by its name)."""
    s = run.settings
    return scenario(s["scenario"], **s.get("scenario_overrides", {}))


#: `check_reachable` refuses a path only where no IK start brings the hand this close to
#: r_d: 1 cm of position [m] and 0.05 rad of orientation [rad] (a miss a user would call
#: unreachable; a smaller one is a `PathWarning`).
UNREACHABLE_M = 0.01
UNREACHABLE_RAD = 0.05
#: Below this miss [m; rad] the check counts a sample as reached (no warning).
REACH_TOL = 1e-4
#: IK restarts of `check_reachable` where the warm start misses: the joint-range midpoint,
#: the scenario's q0 and this many seeded random configurations (seed `REACH_SEED`), each
#: plain damped least squares (no rest posture) of at most `REACH_ITERS` steps.
REACH_RESTARTS = 16
REACH_SEED = 0
REACH_ITERS = 200


class Miss(NamedTuple):
    """How far IK left the hand from its target: position [m] and orientation [rad] (0
    for a position task)."""

    position_m: float
    angle_rad: float
    pose: bool = False  # the task has angular axes

    def unreachable(self) -> bool:
        """Beyond `UNREACHABLE_M` or `UNREACHABLE_RAD`."""
        return self.position_m > UNREACHABLE_M or self.angle_rad > UNREACHABLE_RAD

    def scaled(self) -> float:
        """The larger of the two as a share of its unreachable tolerance (ranks misses)."""
        return max(self.position_m / UNREACHABLE_M, self.angle_rad / UNREACHABLE_RAD)

    def reached(self, tol: float) -> bool:
        """Within `tol` [m] of position and [rad] of angle."""
        return self.position_m <= tol and self.angle_rad <= tol

    def text(self) -> str:
        """ "1.50 mm" (and ", 2.00 mrad" with angular task axes)."""
        mm = f"{self.position_m * 1000:.2f} mm"
        return f"{mm}, {self.angle_rad * 1000:.2f} mrad" if self.pose else mm


def hand_miss(robot: Robot, target: np.ndarray, q: np.ndarray) -> Miss:
    """The `Miss` of the hand at q from `target` (a task vector, `kinematics.pose`)."""
    _, x = HandKinematics(robot, backend="numpy")(q)
    if not robot.rotation_axes:
        return Miss(float(np.linalg.norm(np.asarray(target) - x)), 0.0)
    e = task_error(robot.task_axes, target, x)
    n_pos = len(robot.position_axes)
    return Miss(float(np.linalg.norm(e[:n_pos])), float(np.linalg.norm(e[n_pos:])), True)


def check_reachable(
    sc: Scenario, t_end: float, samples: int = 60, tol_m: float = REACH_TOL
) -> None:
    """Raise `UnreachablePathError` if the path leaves the workspace on [0, t_end].

    Follows the path with warm-started IK at `samples` times (`solve_ik` with
    ``monotone=True``: a step never raises the error, so IK keeps its branch). Where the
    warm start misses r_d by more than `UNREACHABLE_M` of position or `UNREACHABLE_RAD` of
    angle (a local minimum off the reach of its branch), IK restarts from the joint-range
    midpoint, q0 and `REACH_RESTARTS` seeded random configurations (reproducible) and the
    closest one goes on. Refused only where even the closest misses by more than those;
    a miss between `tol_m` (of position [m], and of angle [rad] with angular task axes) and
    those is a `PathWarning` (the worst sample's). The messages name t, r_d and the miss.
    """
    rng = np.random.default_rng(REACH_SEED)
    q, worst = sc.q0, None
    for t in np.linspace(0.0, t_end, samples):
        r = sc.path(float(t))[0]
        q, miss = _closest_ik(sc, r, q, tol_m, rng)
        if miss.unreachable():
            raise UnreachablePathError(
                f"the desired hand path of scenario {sc.name!r} is not reachable by "
                f"{sc.robot.name} at t = {t:.2f} s (r_d = {_where(sc.robot, r)}; closest "
                f"hand error {miss.text()} from {REACH_RESTARTS + 3} IK starts; refused "
                f"beyond {UNREACHABLE_M * 1000:g} mm or {UNREACHABLE_RAD * 1000:g} mrad)"
            )
        if not miss.reached(tol_m) and (worst is None or miss.scaled() > worst[2].scaled()):
            worst = (float(t), r, miss)
    if worst is not None:
        t, r, miss = worst
        warnings.warn(
            f"the desired hand path of scenario {sc.name!r} is reached by {sc.robot.name} "
            f"only to {miss.text()} at t = {t:.2f} s (r_d = {_where(sc.robot, r)}; the check "
            f"asks {tol_m * 1000:g} mm)",
            PathWarning,
            stacklevel=3,
        )


def _closest_ik(
    sc: Scenario, r: np.ndarray, q: np.ndarray, tol_m: float, rng: np.random.Generator
) -> tuple[np.ndarray, Miss]:
    """(q, miss) of IK on r from the warm start q; where that misses by more than the
    unreachable tolerance, the closest of the restarts (`check_reachable`)."""
    robot = sc.robot
    q_best, err = solve_ik(robot, r, q, iters=100, tol_m=tol_m * 1e-3, monotone=True)
    if err <= tol_m:  # |e| bounds both parts: reached (the common case, no second FK)
        return q_best, Miss(err, 0.0, bool(robot.rotation_axes))
    best = hand_miss(robot, r, q_best)
    if not best.unreachable():
        return q_best, best
    starts = [0.5 * (robot.lower + robot.upper), sc.q0, *robot.random_q(rng, REACH_RESTARTS)]
    for start in starts:
        q_i, _ = solve_ik(robot, r, start, REACH_ITERS, tol_m * 1e-3, rest_gain=0.0, monotone=True)
        miss = hand_miss(robot, r, q_i)
        if miss.scaled() < best.scaled():
            q_best, best = q_i, miss
        if best.reached(tol_m):
            break
    return q_best, best


def _where(robot: Robot, r: np.ndarray) -> str:
    """A target for a message: its position rows [m] (and that it has a rotation)."""
    pos = np.round(np.asarray(r)[: robot.m_links], 3).tolist()
    return f"{pos} m" + (" with a rotation" if robot.rotation_axes else "")


def _unit(robot: Robot) -> str:
    """The unit of a hand error |e| in thousandths: mm, or mm and mrad for the pose."""
    return "mm" if not robot.rotation_axes else "(mm, mrad)"


#: IK start of `make_scenario`: the hand within this of r_d(0) [m].
START_TOL_M = 1e-9
#: Seeded random IK seeds `make_scenario` tries after the joint-range midpoint.
START_SEEDS = 16


def _check_posture(posture: object, q_posture: np.ndarray | None, n: int) -> None:
    """A posture reference is a callable giving (n,) angles, and comes with its end."""
    if posture is None:
        return
    if q_posture is None:
        raise SettingError("posture", posture, "None without a q_posture (its end)")
    if not callable(posture):
        raise SettingError(
            "posture", posture, "a callable t -> (q (n,), q' (n,)), e.g. ap.JointPath"
        )
    q_r = np.asarray(posture(0.0)[0])
    if q_r.shape != (n,):
        raise SettingError("posture", posture, f"a reference of ({n},) joint angles")


def make_scenario(
    robot: Robot | str | os.PathLike,
    scene: Scene | None,
    path: Callable,
    duration_s: float,
    q0=None,
    *,
    name: str = "custom",
    q_seed=None,
    check_path: bool = True,
    q_posture=None,
    posture: Callable | None = None,
) -> Scenario:
    """A `Scenario` from its parts: your arm, your scene, your path.

    Args:
        robot: An `ap.Robot`, or a name / URDF path for `ap.load_robot`.
        scene: An `ap.Scene` (None: no objects).
        path: t -> (r_d (m,), r'_d (m,)) [m, m/s] in the robot's task axes, e.g. an
            `ap.LinePath` or an `ap.ArcPath`; for a task with angular axes t -> (task
            vector (task_size,), twist (m,)), e.g. an `ap.PosePath` (`scenarios.paths`).
        duration_s: Simulated time [s] > 0.
        q0: Initial configuration (n,) [rad] within the joint limits; None: by IK, the hand
            on r_d(0) (the start pose with angular task axes) to `START_TOL_M` (|e| of
            position [m] and angle [rad]), from `q_seed` if given, else from the joint-range
            midpoint and then `START_SEEDS` seeded random configurations (the first that
            reaches wins, so the result is reproducible).
        name: The scenario's name (the runs' `scenario` setting).
        q_seed: IK seed (n,) [rad] for q0 (None: as above).
        check_path: Check that IK reaches the path on [0, duration_s] (`check_reachable`);
            False skips it, for a reactive task whose path is not known ahead (a
            `Controller` checks again unless its settings say ``path_check=False``).
        q_posture: The configuration (n,) [rad] within the joint limits the task ends in,
            the null-space posture target of the laws that take one (`Scenario.q_posture`);
            None: none.
        posture: The posture reference on the way to `q_posture`, t -> (q_r (n,), q_r'
            (n,)) [rad, rad/s], e.g. an `ap.JointPath` (`Scenario.posture`; needs
            `q_posture`); None: `q_posture` throughout.

    Raises:
        UnreachablePathError: No IK start reaches r_d(0), or the path leaves the workspace
            on [0, duration_s] (IK along it misses by more than 1 cm or 0.05 rad,
            `check_reachable`).

    Warns:
        PathWarning: IK reaches the path only to between 0.1 mm and that tolerance.
        SettingError: A bad duration, path, q0 or name.
    """
    robot = check_robot(robot) if isinstance(robot, Robot) else load_robot(robot)
    scene = Scene() if scene is None else check_scene(scene, allow_none=False)
    if not isinstance(name, str) or not name:
        raise SettingError("name", name, "a non-empty scenario name")
    duration_s = check_number("duration_s", duration_s, lo=0.0, lo_open=True)
    r0 = _path_start(path, robot.task_size, robot.m)
    if q0 is None:
        q0 = _ik_start(robot, r0, q_seed, name)
    else:
        q0 = _configuration("q0", q0, robot)
    if not isinstance(check_path, bool):
        raise SettingError("check_path", check_path, "True or False")
    if q_posture is not None:
        q_posture = _configuration("q_posture", q_posture, robot)
    _check_posture(posture, q_posture, robot.nq)
    sc = Scenario(name, robot, scene, path, q0, duration_s, q_posture=q_posture, posture=posture)
    if check_path:
        check_reachable(sc, duration_s)
    return sc


def _configuration(what: str, q: object, robot: Robot) -> np.ndarray:
    n = robot.nq
    q = check_array(what, q, (n,), f"({n},) joint angles [rad] within the limits", setting=True)
    if np.any(q < robot.lower) or np.any(q > robot.upper):
        raise SettingError(
            what,
            np.round(q, 4).tolist(),
            f"within the joint limits {np.round(robot.lower, 3).tolist()} .. "
            f"{np.round(robot.upper, 3).tolist()} [rad]",
        )
    return q


def _path_start(path: object, size: int, m: int) -> np.ndarray:
    """r_d(0) of a path, checked: callable, returning two finite arrays, (size,) and (m,)
    (size = m for a position task, the task vector's size with angular task axes)."""
    if size == m:
        expected = f"a callable t -> (r_d ({m},), r'_d ({m},)) [m, m/s]"
    else:
        expected = (
            f"a callable t -> (r_d ({size},): the task vector, the target rotation included; "
            f"xi_d ({m},): the twist), e.g. an ap.PosePath or a LinePath with orientation="
        )
    if not callable(path):
        raise SettingError("path", type(path).__name__, expected)
    try:
        r, rdot = path(0.0)
    except (TypeError, ValueError):
        raise SettingError("path", path, expected) from None
    r = check_array("path r_d(0)", r, (size,), expected, setting=True)
    check_array("path r'_d(0)", rdot, (m,), expected, setting=True)
    return r


def _ik_start(robot: Robot, r0: np.ndarray, q_seed: object, name: str) -> np.ndarray:
    if q_seed is not None:
        seeds = [_configuration("q_seed", q_seed, robot)]
    else:
        rng = np.random.default_rng(0)
        seeds = [0.5 * (robot.lower + robot.upper), *robot.random_q(rng, START_SEEDS)]
    best = np.inf
    for seed in seeds:
        q, err = solve_ik(robot, r0, seed)
        if err < START_TOL_M:
            return q
        best = min(best, err)
    raise UnreachablePathError(
        f"the start of the path of scenario {name!r}, r_d(0) = {_where(robot, r0)}, "
        f"is not reachable by {robot.name} (closest hand error {best * 1000:.1f} "
        f"{_unit(robot)} from {len(seeds)} IK seed(s)); give q0 or q_seed, or move the path"
    )
