"""Robot: a Pinocchio model, its named link points and hand, and their Jacobians.

The `Robot` holds only immutable facts (the `pin.Model`, frame ids, link segments, limits,
generic ranks). Per-call workspaces (`pin.Data`) are created by the functions that need them,
so a `Robot` can be shared freely. Nothing is ever added to the `pin.Model`.

`load_robot` builds one: the robots known by name are records in `known`, URDF files are read
by `urdf`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .._checks import check_int, check_number, real_array
from ..exceptions import (
    AmsipError,
    NonFiniteError,
    RobotLoadError,
    SettingError,
    ShapeError,
    UnknownFrameError,
    UnknownRobotError,
)
from .known import KNOWN, LinkPoint
from .linalg import jacobian6
from .pose import parse_task_axes, split_axes, task_size, task_vector
from .ranks import RANK_FLOOR as RANK_FLOOR
from .ranks import RANK_GAP as RANK_GAP
from .ranks import RANK_QUORUM as RANK_QUORUM
from .ranks import (
    RANK_SAMPLES,
    RANK_SEED,
    check_task_axes,
    detect_task_axes,
    generic_ranks_from,
)
from .ranks import gap_ranks as gap_ranks
from .ranks import quorum_rank as quorum_rank

# re-exported (their home is the URDF loading)
from .urdf import CONTINUOUS_LIMIT as CONTINUOUS_LIMIT
from .urdf import Q_MAX, Source, lock_joints, urdf_source
from .urdf import URDF_DIR as URDF_DIR
from .urdf import example_robot_data_dir as example_robot_data_dir
from .urdf import planar_urdf as planar_urdf

#: The robots `load_robot` knows by name (`known.KNOWN`).
KNOWN_ROBOTS = tuple(KNOWN)

#: Which frame a name means when several frames share it (e.g. a joint and a link named
#: alike): the link (BODY) first, then operational, fixed-joint, joint and sensor frames.
FRAME_TYPE_ORDER = (
    pin.FrameType.BODY,
    pin.FrameType.OP_FRAME,
    pin.FrameType.FIXED_JOINT,
    pin.FrameType.JOINT,
    pin.FrameType.SENSOR,
)


def resolve_frame(model: pin.Model, name: object) -> int:
    """Id of the frame `name` in `model`; when several frames share the name, the first
    by `FRAME_TYPE_ORDER` (links before joints). Raises `UnknownFrameError`."""
    ids = [i for i, f in enumerate(model.frames) if isinstance(name, str) and f.name == name]
    if not ids:
        raise UnknownFrameError(str(name), dict.fromkeys(f.name for f in model.frames))
    return min(ids, key=lambda i: (FRAME_TYPE_ORDER.index(model.frames[i].type), i))


@dataclass(frozen=True)
class LinkSegment:
    """The capsule of a link point, used for distances: from frame `start` to frame `end`."""

    start: str
    end: str
    radius: float  # [m]

    def __post_init__(self):
        for name in ("start", "end"):
            if not isinstance(getattr(self, name), str):
                raise SettingError(name, getattr(self, name), "a frame name (str)")
        object.__setattr__(self, "radius", check_number("radius", self.radius, lo=0.0))


@dataclass(frozen=True, eq=False)
class Robot:
    """A serial manipulator with named link points and a hand frame.

    Attributes:
        name: Robot name ("pa10", "planar4", "panda" or the URDF's name).
        model: The Pinocchio model (never modified).
        link_frames: Names of the link-point frames whose avoidance manipulability is measured.
        hand_frame: Name of the hand frame (the tracked point).
        segments: One `LinkSegment` per link point (same order as `link_frames`).
        task_axes: The task axes (`amsip_pin.kinematics.pose`): 0-2 the world-aligned linear
            axes of the hand position, 3-5 its world-aligned angular axes; (0, 1, 2) for
            the position in space, (0, 1) for a planar arm, (0, 1, 2, 3, 4, 5) for the
            pose. Given also as "pose" or "position".
        urdf_path: The URDF the model came from (for viewers and yourdfpy), or None.
        package_dirs: Folders that resolve ``package://`` mesh paths.
        srdf_path: The SRDF whose ``<disable_collisions>`` leave self pairs out, or None.
    """

    name: str
    model: pin.Model
    link_frames: tuple[str, ...]
    hand_frame: str
    segments: tuple[LinkSegment, ...]
    task_axes: tuple[int, ...] = (0, 1, 2)
    urdf_path: Path | None = None
    package_dirs: tuple[str, ...] = ()
    srdf_path: Path | None = None
    link_frame_ids: tuple[int, ...] = field(init=False)
    hand_frame_id: int = field(init=False)
    generic_ranks: tuple[int, ...] = field(init=False)
    #: `split_axes(task_axes)` and `task_size(task_axes)`, computed once (read every period).
    _split: tuple[tuple[int, ...], tuple[int, ...]] = field(init=False, repr=False, compare=False)
    _task_size: int = field(init=False, repr=False, compare=False)
    #: Built on first use and not pickled (the collision model, `collision`).
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        set_ = object.__setattr__
        if not isinstance(self.model, pin.Model):
            raise SettingError("model", type(self.model).__name__, "a pinocchio.Model")
        check_joints(self.model)
        set_(self, "task_axes", parse_task_axes(self.task_axes))
        set_(self, "_split", split_axes(self.task_axes))
        set_(self, "_task_size", task_size(self.task_axes))
        if len(self.segments) != len(self.link_frames):
            raise SettingError(
                "segments",
                len(self.segments),
                f"one LinkSegment per link frame ({len(self.link_frames)})",
            )
        set_(self, "link_frame_ids", tuple(self.frame_id(f) for f in self.link_frames))
        set_(self, "hand_frame_id", self.frame_id(self.hand_frame))
        for seg in self.segments:
            self.frame_id(seg.start), self.frame_id(seg.end)
        check_task_axes(self.model, self.hand_frame_id, self.task_axes, self.hand_frame)
        set_(self, "generic_ranks", compute_generic_ranks(self))

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_cache": {}}  # rebuilt where it is used (Dask workers)

    # ----- facts ---------------------------------------------------------------------------
    @property
    def collision(self) -> pin.GeometryModel:
        """The collision geometry: a `pin.GeometryModel` (coal shapes) from the URDF's
        ``<collision>`` elements, its ``collisionPairs`` the allowed self-collision pairs
        (`amsip_pin.kinematics.collision`; built on first use)."""
        from .collision import robot_collision

        return robot_collision(self).geometry

    @property
    def nq(self) -> int:
        """Number of joints n."""
        return self.model.nq

    @property
    def m(self) -> int:
        """Task dimension m: the task axes (3 for the hand position in space, 2 for a planar
        arm, 6 for the pose): the rows of the hand Jacobian and of a twist."""
        return len(self.task_axes)

    @property
    def position_axes(self) -> tuple[int, ...]:
        """The world axes (0-2) of the task's linear axes: the rows of the link points'
        position Jacobians and of the avoidance matrices."""
        return self._split[0]

    @property
    def rotation_axes(self) -> tuple[int, ...]:
        """The world axes (0-2) of the task's angular axes (task axes 3-5 minus 3); () for a
        position task."""
        return self._split[1]

    @property
    def m_links(self) -> int:
        """Rows of the link points' Jacobians and avoidance matrices: the linear task axes."""
        return len(self.position_axes)

    @property
    def task_size(self) -> int:
        """Size of a task vector (a path's target, `hand_task`): m for a position task; the
        linear axes + 9 (the hand rotation) with angular axes (`kinematics.pose`)."""
        return self._task_size

    @property
    def n_links(self) -> int:
        """Number k of link points."""
        return len(self.link_frames)

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits [rad], shape (n,)."""
        return self.model.lowerPositionLimit.copy()

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits [rad], shape (n,)."""
        return self.model.upperPositionLimit.copy()

    @property
    def frame_names(self) -> tuple[str, ...]:
        """The distinct frame names of the model."""
        return tuple(dict.fromkeys(f.name for f in self.model.frames))

    def frame_id(self, name: str) -> int:
        """Id of the frame `name` (a link before a joint of the same name, see
        `resolve_frame`); raises `UnknownFrameError` listing the valid names."""
        return resolve_frame(self.model, name)

    def random_q(self, rng: np.random.Generator, size: int | None = None, margin: float = 0.0):
        """Uniform random configurations within the limits (shrunk by `margin` [rad], at most
        to the mid-range).

        Continuous joints are sampled within +-CONTINUOUS_LIMIT (their limits here)."""
        if not isinstance(rng, np.random.Generator):
            raise SettingError("rng", type(rng).__name__, "a numpy.random.Generator")
        margin = check_number("margin", margin, lo=0.0)
        # a joint narrower than 2 margins is sampled at its mid-range
        half = np.minimum(margin, 0.5 * (self.upper - self.lower))
        lo, hi = self.lower + half, self.upper - half
        hi = np.where(hi == lo, lo, hi)  # a zero-width joint: not -0.0 above 0.0 (numpy refuses)
        shape = (self.nq,) if size is None else (check_int("size", size, lo=1), self.nq)
        return rng.uniform(lo, hi, size=shape)

    # ----- input checking -------------------------------------------------------------------
    def check_q(self, q) -> tuple[np.ndarray, bool]:
        """Return `q` as a float array of shape (P, n) and whether the input was a single (n,).

        Refused: values that are not real numbers (`DTypeError`: complex, strings, bools,
        datetimes, objects), other shapes and empty populations P = 0 (`ShapeError`), NaN,
        inf and |q| > Q_MAX (`NonFiniteError`).
        """
        q = real_array("q", q)
        if q.ndim == 1 and q.shape[0] == self.nq:
            single = True
            q = q[None, :]
        elif q.ndim == 2 and q.shape[1] == self.nq and q.shape[0] > 0:
            single = False
        else:
            raise ShapeError("q", f"({self.nq},) or (P, {self.nq}) with P >= 1", q.shape)
        if not np.abs(q).max() <= Q_MAX:  # one reduction: NaN, inf and too large all fail it
            if not np.isfinite(q).all():
                bad = q[~np.isfinite(q).all(axis=1)][0]
                raise NonFiniteError(f"q contains NaN or inf: {bad}")
            bad = q[np.abs(q).max(axis=1) > Q_MAX][0]
            raise NonFiniteError(f"q must be within +-{Q_MAX:g} [rad or m], got {bad}")
        return q, single

    # ----- kinematics (one Pinocchio pass per configuration) --------------------------------
    def kinematics(self, q) -> Kinematics:
        """Positions and Jacobians of the hand and every link point and segment end.

        One `computeJointJacobians` + `updateFramePlacements` pass per configuration gives
        them all. Jacobians are of the frame origins, in world axes (LOCAL_WORLD_ALIGNED):
        the hand's the task axes' rows of its 6 x n Jacobian, the link points' the position
        rows of the linear task axes.

        Args:
            q: Joint angles [rad], shape (n,) or (P, n).

        Returns:
            `Kinematics` with arrays batched over P (P = 1 for a single q; see `.single`).
        """
        q, single = self.check_q(q)
        P, n, k, model = q.shape[0], self.nq, self.n_links, self.model
        data = model.createData()
        hand = self.hand_frame_id
        jacobian_frames = (hand, *self.link_frame_ids)
        starts = [self.frame_id(s.start) for s in self.segments]
        ends = [self.frame_id(s.end) for s in self.segments]
        # every frame whose position is returned, each read once per configuration
        point_frames = list(dict.fromkeys((hand, *self.link_frame_ids, *starts, *ends)))
        jacobians: list[np.ndarray] = []  # the frames' world-aligned Jacobians (new arrays)
        X = np.empty((P, len(point_frames), 3))  # the frames' world positions [m]
        R_hand = np.empty((P, 3, 3))
        ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for p in range(P):
            pin.computeJointJacobians(model, data, q[p])
            pin.updateFramePlacements(model, data)
            jacobians += [pin.getFrameJacobian(model, data, fid, ref) for fid in jacobian_frames]
            oMf, X_p = data.oMf, X[p]
            for i, fid in enumerate(point_frames):
                X_p[i] = oMf[fid].translation  # (a view of data: copied at once)
            R_hand[p] = oMf[hand].rotation
        # (P, 1 + k, 6, n); a one-joint model's Jacobians come as vectors of 6
        J6 = np.array(jacobians).reshape(P, 1 + k, 6, n)

        def positions(frames: list[int]) -> np.ndarray:  # (P, len(frames), 3)
            return np.ascontiguousarray(X[:, [point_frames.index(f) for f in frames]])

        return Kinematics(
            J_hand=np.ascontiguousarray(J6[:, 0][:, list(self.task_axes)]),
            J_links=np.ascontiguousarray(J6[:, 1:][:, :, list(self.position_axes)]),
            r_hand=positions([hand])[:, 0],
            r_links=positions(list(self.link_frame_ids)),
            seg_a=positions(starts),
            seg_b=positions(ends),
            single=single,
            R_hand=R_hand,
        )

    def hand_position(self, q) -> np.ndarray:
        """Hand position along the linear task axes [m]: shape (m_links,) or (P, m_links)."""
        kin = self.kinematics(q)
        r = kin.r_hand[:, list(self.position_axes)]
        return r[0] if kin.single else r

    def hand_task(self, q) -> np.ndarray:
        """The hand's task vector (`kinematics.pose`: the position rows, then the rotation
        matrix with angular task axes): shape (task_size,) or (P, task_size)."""
        q, single = self.check_q(q)
        data = self.model.createData()
        fid = self.hand_frame_id
        p, R = np.empty((q.shape[0], 3)), np.empty((q.shape[0], 3, 3))
        for i, qp in enumerate(q):
            pin.framesForwardKinematics(self.model, data, qp)
            p[i], R[i] = data.oMf[fid].translation, data.oMf[fid].rotation
        x = task_vector(self.task_axes, p, R)
        return x[0] if single else x

    def hand_pose(self, q) -> pin.SE3:
        """The hand frame's pose in the world (a `pin.SE3`) at one configuration (n,)."""
        q, single = self.check_q(q)
        if not single:
            raise ShapeError("q", f"({self.nq},): one configuration", q.shape)
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, q[0])
        return pin.SE3(data.oMf[self.hand_frame_id])

    def jacobian(self, q, frame: str | None = None) -> np.ndarray:
        """A frame's Jacobian in world axes (LOCAL_WORLD_ALIGNED), the task axes' rows of its
        6 x n [J_v; J_w] (the position rows of a position task).

        Args:
            q: Joint angles [rad], shape (n,) or (P, n).
            frame: Any frame name of the model (default: the hand frame).

        Returns:
            Shape (m, n) or (P, m, n) [m/rad; rad/rad].
        """
        fid = self.frame_id(self.hand_frame if frame is None else frame)
        q, single = self.check_q(q)
        data = self.model.createData()
        ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        J = np.stack(
            [
                jacobian6(pin.computeFrameJacobian(self.model, data, qp, fid, ref), self.nq)
                for qp in q
            ]
        )[:, list(self.task_axes)]
        return J[0] if single else J

    def frame_position(self, q, frame: str | None = None) -> np.ndarray:
        """World position [m] of a frame's origin: shape (3,) or (P, 3)."""
        fid = self.frame_id(self.hand_frame if frame is None else frame)
        q, single = self.check_q(q)
        data = self.model.createData()
        r = np.empty((q.shape[0], 3))
        for p, qp in enumerate(q):
            pin.framesForwardKinematics(self.model, data, qp)
            r[p] = data.oMf[fid].translation
        return r[0] if single else r


@dataclass(frozen=True)
class Kinematics:
    """Batched kinematic quantities (leading axis P)."""

    J_hand: np.ndarray  # (P, m, n)   hand Jacobian, the task axes' rows
    J_links: np.ndarray  # (P, k, m_links, n) link-point position Jacobians (linear task axes)
    r_hand: np.ndarray  # (P, 3) [m]  hand position, world
    r_links: np.ndarray  # (P, k, 3) [m] link points, world
    seg_a: np.ndarray  # (P, k, 3) [m] link segment starts
    seg_b: np.ndarray  # (P, k, 3) [m] link segment ends
    single: bool
    R_hand: np.ndarray  # (P, 3, 3) hand rotation, world


# ----- generic ranks (the rule: `ranks`) --------------------------------------------------


def compute_generic_ranks(
    robot: Robot, samples: int = RANK_SAMPLES, seed: int = RANK_SEED
) -> tuple[int, ...]:
    """Generic rank p_i of every avoidance matrix M_i (eq 4), from the model.

    `samples` uniform configurations within the limits (fixed seed); per sample the
    relative, gap-based rank of `gap_ranks`; p_i = the rank reached by at least half the
    samples (`quorum_rank`; `ranks.generic_ranks_from`). So an arm with sub-millimetre
    offsets keeps the ranks of its ideal geometry, and one outlier sample cannot change a
    rank.
    """
    rng = np.random.default_rng(seed)
    kin = robot.kinematics(robot.random_q(rng, samples))
    return generic_ranks_from(kin.J_hand, kin.J_links)


def check_robot(robot: object, name: str = "robot") -> Robot:
    """An `amsip_pin.Robot` (as `load_robot` returns)."""
    if not isinstance(robot, Robot):
        raise SettingError(name, type(robot).__name__, "an amsip_pin.Robot (ap.load_robot(...))")
    return robot


def check_joints(model: pin.Model) -> None:
    """Refuse joints other than 1-DOF revolute/prismatic (`RobotLoadError` naming the joint)."""
    for j in range(1, model.njoints):
        if model.joints[j].nq != 1 or model.joints[j].nv != 1:
            raise RobotLoadError(
                f"joint {model.names[j]!r} ({model.joints[j].shortname()}) is not a 1-DOF "
                "joint; amsip_pin supports serial chains of revolute, continuous and "
                "prismatic joints (floating, planar, spherical joints are refused)"
            )
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo <= hi)):
        raise RobotLoadError(
            f"joint limits must be finite with lower <= upper, got lower {lo.tolist()}, "
            f"upper {hi.tolist()}"
        )


def load_robot(
    name_or_path: str | os.PathLike,
    *,
    link_frames=None,
    hand_frame=None,
    link_radii=None,
    task_axes=None,
    link_lengths=None,
    locked_joints=None,
    srdf=None,
) -> Robot:
    """Load a robot by name or from a URDF file.

    Joints: revolute and prismatic; a continuous joint loads as a revolute joint with one
    angle and limits +-CONTINUOUS_LIMIT (2 pi: the GA samples and clips it there). Mimic
    joints are refused unless locked (`locked_joints`). A name shared by a link and a
    joint means the link (`resolve_frame`).

    Args:
        name_or_path: A known robot (`KNOWN_ROBOTS`: "pa10", "planar4", "panda" from
            example-robot-data with its fingers locked; their records are in
            `amsip_pin.kinematics.known`), or the path of a URDF file.
        link_frames: Link-point frame names (required for a URDF path). Overrides the
            defaults of named robots.
        hand_frame: Hand frame name (required for a URDF path).
        link_radii: Capsule radius [m] of each link segment (one float or one per link).
        task_axes: The task axes (`amsip_pin.kinematics.pose`): 0-2 the world-aligned
            linear axes of the hand position, 3-5 the world-aligned angular axes of its
            orientation, the linear ones first; e.g. (0, 1) for a planar arm, (0, 1, 5) for
            its position and heading, (0, 1, 2, 3, 4, 5) or "pose" for the full pose of a
            spatial arm ("position": (0, 1, 2)). Default: the robot's own (its position),
            for a URDF path the linear axes along which the hand can move
            (`detect_task_axes`).
        link_lengths: planar4 only: the link lengths [m] (default 0.25 each).
        locked_joints: Names of joints held at 0 (clipped into their limits), e.g. the
            fingers of a gripper; they leave q.
        srdf: An SRDF file whose ``<disable_collisions>`` leave self-collision pairs out
            (`Robot.collision`). Default: ``urdf/pa10.srdf`` for "pa10",
            example-robot-data's ``panda.srdf`` for "panda", none otherwise.

    Returns:
        A `Robot`.
    """
    key = str(name_or_path)
    known = KNOWN.get(key)
    points: tuple[LinkPoint, ...] = ()
    default_srdf: Path | None = None
    if known is not None:
        src = known.source(link_lengths)
        points = known.link_points(src.model.nq)
        link_frames = tuple(p[0] for p in points) if link_frames is None else link_frames
        hand_frame = known.hand_frame if hand_frame is None else hand_frame
        task_axes = known.task_axes if task_axes is None else task_axes
        default_srdf = known.srdf()
    else:
        src = _path_source(key, link_frames, hand_frame)
    model = lock_joints(src.model, locked_joints, src.mimics)
    check_joints(model)
    link_frames = _link_frame_names(link_frames)
    for f in (*link_frames, hand_frame):
        resolve_frame(model, f)
    if task_axes is None:
        task_axes = detect_task_axes(model, resolve_frame(model, hand_frame), str(hand_frame))
    if srdf is not None and not isinstance(srdf, str | os.PathLike):
        raise SettingError("srdf", srdf, "the path of an SRDF file, or None")
    srdf_path = default_srdf if srdf is None else Path(srdf)
    if srdf_path is not None:
        from .collision import read_srdf

        read_srdf(srdf_path)  # a missing or invalid file fails here, not at first use
    return Robot(
        name=key if known is not None else model.name,
        model=model,
        link_frames=link_frames,
        hand_frame=hand_frame,
        segments=_link_segments(model, link_frames, points, link_radii),
        task_axes=task_axes,
        urdf_path=src.urdf_path,
        package_dirs=src.package_dirs,
        srdf_path=srdf_path,
    )


def _path_source(key: str, link_frames, hand_frame) -> Source:
    """The `Source` of the URDF file `key` (`UnknownRobotError` for a name that is neither a
    known robot nor a .urdf path); its link points and hand must be named."""
    path = Path(key)
    if path.suffix.lower() != ".urdf" and not path.exists():
        raise UnknownRobotError(key, KNOWN_ROBOTS)
    src = urdf_source(path)
    if link_frames is None or hand_frame is None:
        raise RobotLoadError(
            f"loading {path} needs link_frames=[...] and hand_frame='...'; "
            "frames of this model: " + ", ".join(dict.fromkeys(f.name for f in src.model.frames))
        )
    return src


def _link_frame_names(link_frames) -> tuple[str, ...]:
    """`link_frames` as a non-empty tuple (`RobotLoadError` otherwise)."""
    given = link_frames
    try:
        names = () if isinstance(link_frames, str) else tuple(link_frames)
    except TypeError:
        names = ()
    if not names:
        raise RobotLoadError(f"link_frames must be a non-empty list of frame names, got {given!r}")
    return names


def _link_segments(
    model: pin.Model, link_frames: tuple[str, ...], points: tuple[LinkPoint, ...], link_radii
) -> tuple[LinkSegment, ...]:
    """The link segment of every link point: a known robot's default (when every link point
    is one of its defaults), else from the previous link point (the first from the first
    joint's frame) with radius 0.05 m; `link_radii` replaces the radii."""
    k = len(link_frames)
    defaults = {f: (start, radius) for f, start, radius in points}
    if defaults and all(f in defaults for f in link_frames):
        starts = [defaults[f][0] for f in link_frames]
        radii: list[float] | np.ndarray = [defaults[f][1] for f in link_frames]
    else:
        starts = [model.names[1], *link_frames[:-1]]
        radii = [0.05] * k
    if link_radii is not None:
        try:
            given = np.broadcast_to(real_array("link_radii", link_radii), (k,))
        except (AmsipError, ValueError) as exc:
            raise SettingError(
                "link_radii", link_radii, f"one radius or {k} radii (one per link point) [m]"
            ) from exc
        if not np.all(np.isfinite(given)) or np.any(given < 0):
            raise SettingError("link_radii", link_radii, "finite radii >= 0 [m]")
        radii = given
    return tuple(
        LinkSegment(s, e, float(r)) for s, e, r in zip(starts, link_frames, radii, strict=True)
    )
