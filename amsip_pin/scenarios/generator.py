"""Random, reproducible scenarios for benchmarks, in the spirit of the NEO paper's
experiments (Haviland & Corke 2021): a reachable hand path and obstacles where the links
pass, but clear of the hand's path.

`random_scenes(n, robot, seed)` returns n scenarios; scene i is made by its own
`numpy.random.Generator`, seeded by `SeedSequence(seed, spawn_key=(robot, i))`, so it depends on
(robot, seed, i) only: the first 3 of 10 scenes are the 3 scenes of n = 3. Each is also the
registered scenario "random" (overrides robot, seed, index, and task for the pose), so a run
file names its scene. The rules are in `random_scene`'s docstring and the README.

``task="pose"`` gives the same scenes (the same draws, path, obstacles and q0) with the
hand's pose as the task: the robot loads with ``task_axes="pose"`` and the path holds the
hand's rotation at q0 (`TASKS`); where that rotation leaves the reach, the path is drawn
again (`random_scene`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from functools import cache, lru_cache

import numpy as np

from .._checks import check_int
from ..avoidance.body import BodyDistances
from ..avoidance.scene import Box, Capsule, Primitive, Scene, Sphere
from ..exceptions import PathWarning, SettingError, UnreachablePathError
from ..kinematics.ik import solve_ik
from ..kinematics.robot import Robot, load_robot
from .library import Scenario, check_reachable, register_scenario
from .paths import ArcPath, LinePath

#: The hand's speed along every random path [m/s] (as the built-in scenarios).
SPEED_M_S = 0.05
#: Length of a straight path [m].
LINE_LENGTH_M = (0.15, 0.30)
#: Radius [m] and swept angle [rad] of an arc.
ARC_RADIUS_M = (0.10, 0.20)
ARC_ANGLE_RAD = (0.8, 1.6)
#: Number of obstacles (both included).
N_OBSTACLES = (1, 4)
#: Every obstacle keeps this from the hand and gripper geometry (the collision geometry on the
#: hand frame's body) along the reference motion [m]: the safety layer's default d_safe
#: (2 cm) and 3 cm more, so the hand can follow its path while the arm turns away.
HAND_MARGIN_M = 0.05
#: Every obstacle keeps this from the whole body at t = 0 [m]: the run starts clear,
#: outside the safety layer's default d_safe (2 cm).
START_CLEARANCE_M = 0.03
#: Every obstacle comes this close to the whole body along the reference motion [m].
NEAR_M = 0.05
#: The reference motion keeps every allowed self pair this far apart [m] (free of
#: self-collision, outside the default d_safe).
SELF_CLEARANCE_M = 0.02
#: The whole-body tests run on the reference motion refined this many times between its
#: samples (joint-space interpolation; the hand moves < 4 mm between refined samples).
REFINE = 4
#: Target gap between an obstacle and the link it is placed beside [m].
GAP_M = (0.0, 0.04)
#: Along the reference motion every joint keeps this from its limits [rad] ...
JOINT_MARGIN_RAD = 0.05
#: ... the hand Jacobian's smallest singular value stays above this [m/rad] ...
SIGMA_MIN = 0.03
#: ... and no joint moves more than this between two of its samples [rad].
MAX_JOINT_STEP_RAD = 0.25
#: Samples of the reference motion (IK along the path).
N_SAMPLES = 25
#: Sizes: sphere radius, box edge, capsule radius and length [m].
SPHERE_RADIUS_M = (0.04, 0.10)
BOX_EDGE_M = (0.05, 0.20)
CAPSULE_RADIUS_M = (0.03, 0.07)
CAPSULE_LENGTH_M = (0.10, 0.40)
#: Tries before a scene gives up (a hand path; obstacles on one path).
PATH_TRIES, OBSTACLE_TRIES = 200, 60
KINDS = ("sphere", "box", "capsule")
#: The pose scenes' path check runs this far past the path's end [s] (the default preview,
#: 3 x 0.3 s, that `simulate` and the `Controller` check; the path holds its end after T).
POSE_CHECK_PREVIEW_S = 0.9
#: The hand tasks of a random scene: "position" (the hand position, as drawn) and "pose" (the
#: same scene, the robot's task the pose, the path holding the hand rotation of q0).
TASKS = ("position", "pose")


@dataclass(frozen=True)
class Workspace:
    """Where a robot's random paths start, and its reference posture.

    Args:
        home: IK seed and rest posture (n,) [rad]; joint 1 (about the base's z) is turned
            toward the start.
        rho_m: Horizontal distance of the start from the base's z axis [m].
        azimuth_rad: Azimuth of the start about z [rad].
        z_m: Height of the start [m].
    """

    home: tuple[float, ...]
    rho_m: tuple[float, float]
    azimuth_rad: tuple[float, float]
    z_m: tuple[float, float]


#: The robots `random_scenes` knows, with their workspaces.
WORKSPACES = {
    "pa10": Workspace((0.0, 0.6, 0.0, 1.4, 0.0, 1.0, 0.0), (0.35, 0.70), (-1.0, 1.0), (0.2, 0.8)),
    "panda": Workspace(
        (0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8), (0.30, 0.60), (-1.0, 1.0), (0.15, 0.65)
    ),
}


def random_scenes(
    n: int, robot: str = "pa10", seed: int = 0, task: str = "position"
) -> list[Scenario]:
    """n reproducible random scenarios of `robot` ("pa10" | "panda"); see `random_scene`.

    Same (n, robot, seed): identical scenes, bit for bit; scene i depends on (robot, seed,
    i) only. `task` "pose": the same scenes with the hand's pose as the task (`TASKS`).
    """
    n = check_int("n", n, lo=1)
    robot, seed = _check_robot_name(robot), check_int("seed", seed, lo=0)
    task = _check_task(task)
    return [random_scene(i, robot, seed, task) for i in range(n)]


def random_scene(
    index: int, robot: str = "pa10", seed: int = 0, task: str = "position"
) -> Scenario:
    """Random scenario `index` of `(robot, seed)`, drawn by its own generator
    ``default_rng(SeedSequence(seed, spawn_key=(k, index)))``, k the robot's position in
    `WORKSPACES` (pa10 0, panda 1).

    The rules (the constants of this module):

    - **path**: straight (length 0.15-0.30 m, random direction) or, with probability 1/2,
      a circular arc (radius 0.10-0.20 m, 0.8-1.6 rad, in a random plane), from a start at
      horizontal distance `rho_m`, azimuth `azimuth_rad` and height `z_m` of the robot's
      `Workspace`; at 0.05 m/s, so 3-6 s (lines) or 1.6-6.4 s (arcs) long; the
      scenario's duration is the path's.
    - **reachable**: q0 by IK from the robot's home posture (joint 1 turned toward the
      start), the hand on r_d(0) to 1e-9 m; the reference motion, IK warm-started along
      25 samples of the path with the home posture as rest, keeps the hand within 1e-6 m
      of the path, every joint 0.05 rad inside its limits, the hand Jacobian's smallest
      singular value above 0.03, joint steps below 0.25 rad, and every allowed self pair of
      the collision geometry (`Robot.collision`) 2 cm apart (`SELF_CLEARANCE_M`: free of
      self-collision); else the path is drawn again.
    - **obstacles**: 1-4 (drawn uniformly; if one cannot be placed in 60 tries, path and
      count are drawn again), each a sphere (radius 0.04-0.10 m), a box (edges
      0.05-0.20 m, random rotation) or a capsule (radius 0.03-0.07 m, length 0.10-0.40 m,
      random axis), uniform over the three. Each is put beside a link: at a random
      sample of the reference motion, a random point of a random link segment, a random
      direction perpendicular to the segment, its surface 0-4 cm beyond the link capsule.
      It is kept if, by the whole body's collision geometry (`Robot.collision`, coal) along
      the reference motion (refined 4 times between its samples), it comes within 5 cm
      (`NEAR_M`) of the body (touching allowed: the plain pseudo-inverse may collide),
      keeps 5 cm (`HAND_MARGIN_M`: the default d_safe 2 cm + 3 cm) from the hand and
      gripper geometry (on the hand frame's body) and 3 cm (`START_CLEARANCE_M`) from the
      whole body at t = 0; else it is drawn again.

    The scene has no target object (AMSIP counts every primitive alike) and no floor.

    - **task** "pose" (`TASKS`): the scene drawn by these rules for the position, then the
      robot loaded with ``task_axes="pose"`` and the path given ``orientation=`` the hand's
      rotation at q0 (held along the path; the overrides gain ``task="pose"``). The rules
      are those of the position, and the held path must pass `check_reachable` (to its
      end + 0.9 s): where the fixed rotation leaves the reach (1 to 2 in 100 scenes) the
      path is drawn again, so that pose scene differs from the position's.

    Raises:
        SettingError: An unknown robot or task, a negative index or seed.
    """
    robot_name = _check_robot_name(robot)
    index, seed = check_int("index", index, lo=0), check_int("seed", seed, lo=0)
    task = _check_task(task)
    key = (list(WORKSPACES).index(robot_name), index)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))
    arm, ws = _robot(robot_name), WORKSPACES[robot_name]
    for _ in range(PATH_TRIES):
        path = _random_path(rng, ws)
        ref = _reference_motion(arm, ws, path)
        if ref is None:
            continue
        primitives = _obstacles(
            rng, arm, path, ref, int(rng.integers(N_OBSTACLES[0], N_OBSTACLES[1] + 1))
        )
        if primitives is None:
            continue
        overrides = {"robot": robot_name, "seed": seed, "index": index}
        scene = Scene(primitives, rho=0.10)
        if task == "pose":
            sc = _pose_scenario(robot_name, scene, path, ref[0], {**overrides, "task": task})
            if _pose_reachable(sc):
                return sc
            continue
        return Scenario("random", arm, scene, path, ref[0], path.duration_s, overrides)
    raise SettingError(  # not seen: a fallback, so generation always ends
        "random scene", (robot_name, seed, index), f"a scene found within {PATH_TRIES} paths"
    )


def _pose_scenario(
    robot: str, scene: Scene, path: LinePath | ArcPath, q0: np.ndarray, overrides: dict
) -> Scenario:
    """The scenario of a scene with the hand's pose as the task: the path holds the hand's
    rotation at q0."""
    arm = _robot(robot, "pose")
    R0 = np.array(arm.hand_pose(q0).rotation)
    held = replace(path, orientation=R0)
    return Scenario("random", arm, scene, held, q0, path.duration_s, overrides)


def _pose_reachable(sc: Scenario) -> bool:
    """Whether the pose path passes `check_reachable` up to its end plus
    `POSE_CHECK_PREVIEW_S` (a miss within the unreachable tolerance is not a refusal)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PathWarning)
            check_reachable(sc, sc.duration_s + POSE_CHECK_PREVIEW_S)
    except UnreachablePathError:
        return False
    return True


def _check_task(task: object) -> str:
    if task not in TASKS:
        raise SettingError("task", task, " | ".join(TASKS))
    return str(task)


def _check_robot_name(robot: object) -> str:
    if robot not in WORKSPACES:
        raise SettingError("robot", robot, " | ".join(WORKSPACES))
    return str(robot)


@cache
def _robot(name: str, task_axes: str = "position") -> Robot:
    return load_robot(name) if task_axes == "position" else load_robot(name, task_axes=task_axes)


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _random_path(rng: np.random.Generator, ws: Workspace) -> LinePath | ArcPath:
    rho, phi, z = (rng.uniform(*r) for r in (ws.rho_m, ws.azimuth_rad, ws.z_m))
    start = np.array([rho * np.cos(phi), rho * np.sin(phi), z])
    if rng.random() < 0.5:
        end = start + rng.uniform(*LINE_LENGTH_M) * _unit(rng)
        T = float(np.linalg.norm(end - start) / SPEED_M_S)
        return LinePath(tuple(start), tuple(end), T)
    radius, sweep = rng.uniform(*ARC_RADIUS_M), rng.uniform(*ARC_ANGLE_RAD)
    u = _unit(rng)
    v = _unit(rng)
    v = v - (v @ u) * u
    v = v / np.linalg.norm(v)
    angle0 = rng.uniform(-np.pi, np.pi)
    center = start - radius * (np.cos(angle0) * u + np.sin(angle0) * v)
    T = float(radius * sweep / SPEED_M_S)
    return ArcPath(tuple(center), float(radius), tuple(u), tuple(v), angle0, angle0 + sweep, T)


def _reference_motion(arm: Robot, ws: Workspace, path: LinePath | ArcPath) -> np.ndarray | None:
    """The IK motion along the path (N_SAMPLES, n), or None if it breaks a rule."""
    r0 = path(0.0)[0]
    home = np.array(ws.home)
    home[0] = np.arctan2(r0[1], r0[0])
    q, err = solve_ik(arm, r0, home, q_rest=home)
    if err > 1e-9:
        return None
    lo, hi = arm.lower + JOINT_MARGIN_RAD, arm.upper - JOINT_MARGIN_RAD
    Q = np.empty((N_SAMPLES, arm.nq))
    for j, t in enumerate(np.linspace(0.0, path.duration_s, N_SAMPLES)):
        q_next, err = solve_ik(arm, path(float(t))[0], q, q_rest=home, tol_m=1e-9)
        if err > 1e-6 or np.any(q_next < lo) or np.any(q_next > hi):
            return None
        if j and np.max(np.abs(q_next - q)) > MAX_JOINT_STEP_RAD:
            return None
        Q[j] = q = q_next
    J = arm.kinematics(Q).J_hand
    if np.linalg.svd(J, compute_uv=False)[:, -1].min() < SIGMA_MIN:
        return None
    if _self_body(arm.name).clearances(refine(Q))[1].min() < SELF_CLEARANCE_M:
        return None
    return Q


def refine(Q: np.ndarray, k: int = REFINE) -> np.ndarray:
    """The samples Q (N, n) with k - 1 joint-space interpolations between each two."""
    s = np.arange(k) / k
    inner = Q[:-1, None] + s[None, :, None] * (Q[1:] - Q[:-1])[:, None]
    return np.concatenate([inner.reshape(-1, Q.shape[1]), Q[-1:]])


@cache
def _self_body(name: str) -> BodyDistances:
    """The whole-body distances of robot `name` without obstacles (its self pairs)."""
    return BodyDistances(_robot(name), None)


def _hand_geometries(arm: Robot) -> np.ndarray:
    """Indices of the collision geometries on the hand frame's body (hand and gripper)."""
    joint = arm.model.frames[arm.hand_frame_id].parentJoint
    return np.array(
        [i for i, o in enumerate(arm.collision.geometryObjects) if o.parentJoint == joint]
    )


def _random_primitive(
    rng: np.random.Generator, kind: str, anchor: np.ndarray, normal: np.ndarray, gap_m: float
) -> Primitive:
    """A primitive of `kind` whose support plane toward `anchor` is `gap_m` beyond it
    along `normal` (its surface point nearest the plane's normal line is there)."""
    if kind == "sphere":
        radius = rng.uniform(*SPHERE_RADIUS_M)
        return Sphere(tuple(anchor + (gap_m + radius) * normal), radius)
    if kind == "box":
        size = rng.uniform(*BOX_EDGE_M, size=3)
        R = _rotation(rng)
        extent = float(np.abs(R.T @ normal) @ (0.5 * size))  # support distance along -normal
        return Box(tuple(anchor + (gap_m + extent) * normal), tuple(size), tuple(map(tuple, R)))
    radius, length = rng.uniform(*CAPSULE_RADIUS_M), rng.uniform(*CAPSULE_LENGTH_M)
    axis = _unit(rng)
    extent = 0.5 * length * abs(float(axis @ normal)) + radius
    c = anchor + (gap_m + extent) * normal
    return Capsule(tuple(c - 0.5 * length * axis), tuple(c + 0.5 * length * axis), radius)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniform random rotation (QR of a Gaussian matrix, signs fixed, det +1)."""
    Qm, Rm = np.linalg.qr(rng.normal(size=(3, 3)))
    Qm = Qm * np.sign(np.diag(Rm))
    if np.linalg.det(Qm) < 0:
        Qm[:, 0] = -Qm[:, 0]
    return Qm


def _obstacles(
    rng: np.random.Generator, arm: Robot, path: LinePath | ArcPath, ref: np.ndarray, count: int
) -> list[Primitive] | None:
    """`count` obstacles by the rules of `random_scene`, or None if one is not found."""
    kin = arm.kinematics(ref)
    radii = np.array([s.radius for s in arm.segments])
    motion = refine(ref)
    hand = _hand_geometries(arm)
    out: list[Primitive] = []
    for _ in range(count):
        kind = KINDS[int(rng.integers(len(KINDS)))]
        for _ in range(OBSTACLE_TRIES):
            j, i = int(rng.integers(len(ref))), int(rng.integers(arm.n_links))
            a, b = kin.seg_a[j, i], kin.seg_b[j, i]
            axis = (b - a) / max(float(np.linalg.norm(b - a)), 1e-12)
            normal = _unit(rng)
            normal = normal - (normal @ axis) * axis
            if np.linalg.norm(normal) < 1e-6:
                continue
            normal = normal / np.linalg.norm(normal)
            anchor = a + rng.uniform() * (b - a) + radii[i] * normal
            prim = _random_primitive(rng, kind, anchor, normal, rng.uniform(*GAP_M))
            if _whole_body_rules(arm, prim, motion, hand):
                out.append(prim)
                break
        else:
            return None
    return out


def _whole_body_rules(arm: Robot, prim: Primitive, motion: np.ndarray, hand: np.ndarray) -> bool:
    """Whether obstacle `prim` keeps START_CLEARANCE_M from the whole body at t = 0, comes
    within NEAR_M of it along the (refined) reference motion and keeps HAND_MARGIN_M from the
    hand and gripper geometry throughout."""
    body = BodyDistances(arm, Scene([prim]))
    d = np.empty((len(motion), body.n_robot))  # (samples, robot geometries) to the obstacle
    for k, q in enumerate(motion):
        body.update(q, jacobians=False)
        d[k] = body.all_distances()[: body.n_obstacle_pairs]
        if k == 0 and d[0].min() < START_CLEARANCE_M:
            return False
    return bool(d.min() <= NEAR_M and d[:, hand].min() >= HAND_MARGIN_M)


@lru_cache(maxsize=256)
def _random_builder(
    robot: str = "pa10", seed: int = 0, index: int = 0, task: str = "position"
) -> Scenario:
    """The registered "random" scenario (cached: a sweep's runs of one scene share it)."""
    return random_scene(index, robot, seed, task)


register_scenario("random", _random_builder, ("robot", "seed", "index", "task"))
