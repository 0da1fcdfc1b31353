"""MotionBenchMaker's problem sets: list them, load their problems, each with the robot model
the set was made with.

A problem set is one robot's problems in scene families (MotionBenchMaker's Panda set: 7
families of 100, ``problems/<family>_panda/sceneNNNN.yaml`` and ``requestNNNN.yaml``). Problem
``k`` of a family is the pair of files numbered k (``scene0001.yaml`` is problem 1, as in
MotionBenchMaker and VAMP, which number them by the file). The data is fetched into the
user's cache on first use (`fetch`), or read from a folder the user gives (``problems_dir``:
one holding ``problems/<family>_<robot>/`` or the ``<family>_<robot>/`` folders themselves,
and the set's robot files ``<robot>.urdf``, ``<robot>.srdf``, ``meshes/``, else those of the
cache).

**The set's own robot model.** Each set runs on the model it was generated and checked with
(`problem_robot`): MotionBenchMaker's Panda is robowflex's URDF (the same kinematics as
example-robot-data's Panda to 1e-11 m, but its own collision meshes, fingers fixed 6.5 cm
apart and wider joint limits) and SRDF, loaded by `ap.load_robot` with the link points,
link segments, hand frame and task axes of the named "panda". Another model (e.g.
``ap.load_robot("panda")``) is given as ``model=``; its validity (`Problem.check`) is then its
own.

A new problem set is one `ProblemSet` record in `PROBLEM_SETS`.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._checks import check_int
from ..avoidance.scene import Scene
from ..exceptions import ProblemDataError, ProblemFileError, SettingError
from ..kinematics.known import KNOWN, LinkPoint
from ..kinematics.robot import Robot, check_robot, load_robot
from ..scenarios.library import Scenario
from .fetch import VAMP_SDIST, Sdist, ensure_data
from .models import set_model
from .moveit import DEFAULT_RHO, MotionRequest, load_motion_request, read_planning_scene
from .reaching import ANGULAR_SPEED_RAD_S, HAND_SPEED_M_S, HOLD_S, MIN_MOVE_S, reaching_scenario
from .validity import ProblemCheck, check_configurations


@dataclass(frozen=True)
class ProblemSet:
    """A problem set: its robot, its scene families and where its data and model come from.

    Attributes:
        robot: The set's name, its robot's ("panda").
        families: The scene families, in MotionBenchMaker's order.
        per_family: Problems per family.
        link_points: (frame, segment start frame, capsule radius [m]) of the model's link
            points (`kinematics.known`).
        hand_frame: The model's hand frame.
        task_axes: The model's task axes.
        locked_joints: Joints of the URDF held fixed (not in q).
        sdist: The source distribution the data comes from (`fetch`).
        source: Where the problems and the model come from, and their licence.
    """

    robot: str
    families: tuple[str, ...]
    per_family: int
    link_points: tuple[LinkPoint, ...]
    hand_frame: str
    task_axes: tuple[int, ...]
    locked_joints: tuple[str, ...] = ()
    sdist: Sdist = VAMP_SDIST
    source: str = ""

    @property
    def model_name(self) -> str:
        """The name of the set's own robot model (`problem_robot`)."""
        return f"mbm-{self.robot}"


_PANDA = KNOWN["panda"]
PROBLEM_SETS: dict[str, ProblemSet] = {
    s.robot: s
    for s in (
        ProblemSet(
            robot="panda",
            families=(
                "table_pick",
                "table_under_pick",
                "box",
                "bookshelf_small",
                "bookshelf_tall",
                "bookshelf_thin",
                "cage",
            ),
            per_family=100,
            link_points=_PANDA.link_points(7),
            hand_frame=_PANDA.hand_frame,
            task_axes=_PANDA.task_axes,
            source=(
                "MotionBenchMaker (Chamzas et al., RA-L 2022), as shipped in vamp-planner "
                "0.6.4's sdist, resources/panda (Apache-2.0); robot model from KavrakiLab's "
                "robowflex_resources"
            ),
        ),
    )
}


def problem_sets() -> tuple[ProblemSet, ...]:
    """The problem sets amsip_pin knows (`PROBLEM_SETS`)."""
    return tuple(PROBLEM_SETS.values())


def problem_set(robot: object) -> ProblemSet:
    """The `ProblemSet` of `robot` (SettingError listing the sets)."""
    if not isinstance(robot, str) or robot not in PROBLEM_SETS:
        raise SettingError("problem set (robot)", robot, " | ".join(PROBLEM_SETS))
    return PROBLEM_SETS[robot]


# ----- where the data is ----------------------------------------------------------------------


def _problems_folder(pset: ProblemSet, root: Path) -> Path | None:
    """The folder holding ``<family>_<robot>/`` under `root`, or None."""
    for folder in (root / pset.robot / "problems", root / "problems", root):
        if folder.is_dir() and any((folder / f"{f}_{pset.robot}").is_dir() for f in pset.families):
            return folder
    return None


def _has_robot(pset: ProblemSet, folder: Path) -> bool:
    return (folder / f"{pset.robot}.urdf").is_file()


def _given(pset: ProblemSet, problems_dir: str | os.PathLike) -> tuple[Path, Path | None]:
    """(the problems folder, the robot files' folder or None) of a folder the user gave."""
    root = Path(problems_dir).expanduser()
    if not root.is_dir():
        raise ProblemDataError(f"problems_dir {root} is not a folder")
    problems = _problems_folder(pset, root)
    if problems is None:
        raise ProblemDataError(
            f"problems_dir {root} holds no problems of the {pset.robot!r} set: looked for "
            f"<family>_{pset.robot}/ folders (families: {', '.join(pset.families)}) in it, "
            f"in its problems/ and in its {pset.robot}/problems/"
        )
    for candidate in (problems.parent, problems.parent.parent, root):
        if _has_robot(pset, candidate):
            return problems, candidate
    return problems, None


def problems_folder(
    robot: str = "panda", problems_dir: str | os.PathLike | None = None, *, fetch: bool = True
) -> Path:
    """The folder of a set's ``<family>_<robot>/`` folders: in `problems_dir`, else in the
    cache (fetched if absent and `fetch`)."""
    pset = problem_set(robot)
    if problems_dir is not None:
        return _given(pset, problems_dir)[0]
    return ensure_data(pset.sdist, fetch=fetch) / pset.robot / "problems"


def model_folder(
    robot: str = "panda", problems_dir: str | os.PathLike | None = None, *, fetch: bool = True
) -> Path:
    """The folder of a set's robot files (``<robot>.urdf``, ``.srdf``, ``meshes/``): beside
    the problems of `problems_dir` where they are, else in the cache (fetched if absent and
    `fetch`)."""
    pset = problem_set(robot)
    if problems_dir is not None:
        found = _given(pset, problems_dir)[1]
        if found is not None:
            return found
    return ensure_data(pset.sdist, fetch=fetch) / pset.robot


def available(
    robot: str = "panda", problems_dir: str | os.PathLike | None = None, *, fetch: bool = False
) -> dict[str, tuple[int, ...]]:
    """{family: the problem numbers on disk} of a set (empty where its data is not there
    and `fetch` is False)."""
    pset = problem_set(robot)
    try:
        folder = problems_folder(robot, problems_dir, fetch=fetch)
    except ProblemDataError:
        if problems_dir is not None:
            raise
        return {}
    return {f: tuple(_files(folder / f"{f}_{pset.robot}")) for f in pset.families}


def _files(folder: Path) -> dict[int, tuple[Path, Path]]:
    """{k: (the scene file, the request file)} of the problems numbered k in `folder` (both
    files present), by k."""
    if not folder.is_dir():
        return {}
    found: dict[int, dict[str, Path]] = {}
    for p in folder.iterdir():
        m = re.fullmatch(r"(scene|request)(\d+)\.yaml", p.name)
        if m:
            found.setdefault(int(m.group(2)), {})[m.group(1)] = p
    return {
        k: (kinds["scene"], kinds["request"])
        for k, kinds in sorted(found.items())
        if len(kinds) == 2
    }


# ----- the set's robot model --------------------------------------------------------------------


def problem_robot(
    robot: str = "panda", problems_dir: str | os.PathLike | None = None, *, fetch: bool = True
) -> Robot:
    """The robot model a problem set was made with (module docstring), named
    ``mbm-<robot>``: its URDF and SRDF loaded by `ap.load_robot` with the set's link points,
    link segments, hand frame and task axes."""
    pset = problem_set(robot)
    return _load_model(pset, model_folder(robot, problems_dir, fetch=fetch))


def _load_model(pset: ProblemSet, folder: Path) -> Robot:
    srdf = folder / f"{pset.robot}.srdf"
    return set_model(
        pset.model_name,
        (folder / f"{pset.robot}.urdf").resolve(),
        srdf.resolve() if srdf.is_file() else None,
        pset.link_points,
        pset.hand_frame,
        pset.task_axes,
        pset.locked_joints,
    )


# ----- problems -----------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Problem:
    """One problem of a set: a scene, a start and a goal configuration, on a robot model.

    Attributes:
        set: The problem set ("panda").
        family: The scene family ("cage").
        index: The problem's number in its family (1 for ``scene0001.yaml``).
        scene: The obstacles (`ap.Scene`, the robot's base frame).
        request: The motion request (`MotionRequest`: start, goal, joint names, group).
        robot: The robot model the problem runs on (the set's own unless another was given).
        object_ids: The scene file's object id of each primitive.
        scene_path: The scene file (the request's is ``request.path``).
    """

    set: str
    family: str
    index: int
    scene: Scene
    request: MotionRequest
    robot: Robot
    object_ids: tuple[str, ...] = ()
    scene_path: Path | None = None
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def name(self) -> str:
        """ "<family>/<index>", e.g. "cage/1"."""
        return f"{self.family}/{self.index}"

    @property
    def q_start(self) -> np.ndarray:
        """The start configuration (n,) [rad]."""
        return self.request.q_start.copy()

    @property
    def q_goal(self) -> np.ndarray:
        """The goal configuration (n,) [rad]."""
        if self.request.q_goal is None:
            raise ProblemFileError(
                self.request.path, "goal_constraints[0].joint_constraints", "no joint goal"
            )
        return self.request.q_goal.copy()

    def check(self) -> ProblemCheck:
        """The start and goal checked on `robot` (limits, collision with the scene and
        itself; `validity`), computed once."""
        if "check" not in self._cache:
            self._cache["check"] = check_configurations(
                self.robot, self.scene, self.request.q_start, self.q_goal
            )
        return self._cache["check"]

    @property
    def status(self) -> str:
        """`check().status`: "ok" or why the problem cannot be posed to this model."""
        return self.check().status

    def scenario(
        self,
        hand_speed_m_s: float = HAND_SPEED_M_S,
        hold_s: float = HOLD_S,
        *,
        angular_speed_rad_s: float = ANGULAR_SPEED_RAD_S,
        min_move_s: float = MIN_MOVE_S,
        task: str = "pose",
        check_path: bool = False,
    ) -> Scenario:
        """The reactive reaching task of this problem (`reaching.reaching_scenario`): the hand
        from the start's pose to the goal's along a straight line at `hand_speed_m_s` [m/s]
        (at most `angular_speed_rad_s` [rad/s], at least `min_move_s` [s]), then held
        `hold_s` [s]; q0 the start, the goal the posture target (`Scenario.q_posture`).

        `check_path` is off by default, as for any reactive task (`make_scenario`): the
        straight hand path between two configurations can pass where the arm follows it
        only approximately, which is the controller's to handle (a `Controller` checks the
        path again unless its settings say ``path_check=False``)."""
        return reaching_scenario(
            self.robot,
            self.scene,
            self.request.q_start,
            self.q_goal,
            hand_speed_m_s=hand_speed_m_s,
            angular_speed_rad_s=angular_speed_rad_s,
            min_move_s=min_move_s,
            hold_s=hold_s,
            task=task,
            name=f"{self.set}-{self.family}-{self.index:04d}",
            check_path=check_path,
        )


def _families(pset: ProblemSet, scenes: object) -> tuple[str, ...]:
    allowed = "None (all) or families of the set: " + ", ".join(pset.families)
    if scenes is None:
        return pset.families
    names = (scenes,) if isinstance(scenes, str) else scenes
    try:
        chosen: tuple = tuple(names)  # type: ignore[arg-type]
    except TypeError:
        raise SettingError("scenes", scenes, allowed) from None
    for f in chosen:
        if f not in pset.families:
            raise SettingError("scenes", f, allowed)
    return chosen


def _indices(problems: object) -> set[int] | None:
    if problems is None:
        return None
    items: Iterable = (problems,) if isinstance(problems, int) else problems  # type: ignore[assignment]
    try:
        return {check_int("problems", k, lo=1) for k in items}
    except TypeError:
        raise SettingError("problems", problems, "problem numbers >= 1 (1: scene0001)") from None


def load_problems(
    robot: str = "panda",
    scenes: str | Iterable[str] | None = None,
    n: int | None = None,
    problems: int | Iterable[int] | None = None,
    *,
    problems_dir: str | os.PathLike | None = None,
    model: Robot | str | os.PathLike | None = None,
    fetch: bool = True,
    rho: float = DEFAULT_RHO,
) -> list[Problem]:
    """Problems of a set, family by family (in the set's order), by number.

    Args:
        robot: The problem set (`problem_sets`: "panda").
        scenes: The families (one name or several; None: all).
        n: The first n problems of each family (None: all).
        problems: Only these problem numbers (1 is ``scene0001.yaml``; None: all).
        problems_dir: A folder of problems (module docstring); None: the cache, fetched on
            first use (a 65 MB download, 17 MB kept).
        model: The robot model to run them on: an `ap.Robot`, or a name or URDF path for
            `ap.load_robot` (e.g. "panda": example-robot-data's); None: the set's own
            (`problem_robot`).
        fetch: False: never download (ProblemDataError if the data is not on disk).
        rho: The scenes' potential range [m] (`Scene.rho`).

    Returns:
        A list of `Problem`.
    """
    pset = problem_set(robot)
    families = _families(pset, scenes)
    if n is not None:
        n = check_int("n", n, lo=1)
    keep = _indices(problems)
    folder = problems_folder(robot, problems_dir, fetch=fetch)
    if model is None:
        arm = _load_model(pset, model_folder(robot, problems_dir, fetch=fetch))
    elif isinstance(model, Robot):
        arm = check_robot(model, "model")
    else:
        arm = load_robot(model)
    out: list[Problem] = []
    for family in families:
        files = _files(folder / f"{family}_{pset.robot}")
        numbers = [k for k in files if keep is None or k in keep]
        for k in numbers[:n]:
            scene = read_planning_scene(files[k][0], rho=rho)
            request = load_motion_request(files[k][1], arm)
            if request.q_goal is None:
                raise ProblemFileError(
                    request.path,
                    "goal_constraints[0].joint_constraints",
                    "missing: a problem set's goal is a joint goal",
                )
            out.append(
                Problem(pset.robot, family, k, scene.scene, request, arm, scene.ids, scene.path)
            )
    return out
