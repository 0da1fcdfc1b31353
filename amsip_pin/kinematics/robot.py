"""Robot: a Pinocchio model, its named link points and hand, and their Jacobians.

The `Robot` holds only immutable facts (the `pin.Model`, frame ids, link segments, limits,
generic ranks). Per-call workspaces (`pin.Data`) are created by the functions that need them,
so a `Robot` can be shared freely. Nothing is ever added to the `pin.Model`.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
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
from .linalg import null_space_projector


def _urdf_dir() -> Path:
    """The shipped URDFs: $AMSIP_PIN_URDF_DIR, else the repository's ``urdf/`` (editable
    install), else ``<prefix>/share/amsip_pin/urdf`` (where a wheel installs them)."""
    import sys

    if os.environ.get("AMSIP_PIN_URDF_DIR"):
        return Path(os.environ["AMSIP_PIN_URDF_DIR"])
    candidates = [
        Path(__file__).resolve().parents[2] / "urdf",
        Path(sys.prefix) / "share" / "amsip_pin" / "urdf",
    ]
    return next((c for c in candidates if (c / "pa10.urdf").is_file()), candidates[0])


#: Folder of the URDFs shipped with amsip_pin.
URDF_DIR = _urdf_dir()

KNOWN_ROBOTS = ("pa10", "planar4", "panda")

#: Limits [rad] of a continuous (unbounded revolute) joint: one full turn either way of 0.
#: The joint loads as a revolute joint with one angle; the GA samples it (random immigrants,
#: uniform initial populations) within these limits and clips to them, like any joint.
CONTINUOUS_LIMIT = 2.0 * np.pi

#: Largest |q| accepted [rad or m]: beyond it a prismatic chain's positions and Jacobian
#: products overflow, and no arm is there (a run that gets there has diverged).
Q_MAX = 1e6

#: Generic rank rule (`compute_generic_ranks`): a singular value s_{k+1} <= RANK_GAP * s_k
#: ends the rank at k (a gap of three decades) ...
RANK_GAP = 1e-3
#: ... and s_1 <= RANK_FLOOR * (the arm's largest Jacobian entry) gives rank 0 ...
RANK_FLOOR = 1e-8
#: ... per sample; the generic rank is the rank reached by at least this share of samples.
RANK_QUORUM = 0.5
#: Samples (uniform within the limits, fixed seed) of the generic ranks and task axes.
RANK_SAMPLES = 200
RANK_SEED = 12345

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


def _task_axes(task_axes) -> tuple[int, ...]:
    allowed = "distinct world axes among 0, 1, 2, e.g. (0, 1, 2) or (0, 1)"
    try:
        axes = tuple(task_axes)
    except TypeError:
        raise SettingError("task_axes", task_axes, allowed) from None
    if (
        not axes
        or not all(
            isinstance(a, int | np.integer) and not isinstance(a, bool) and 0 <= a <= 2
            for a in axes
        )
        or len(set(axes)) != len(axes)
    ):
        raise SettingError("task_axes", task_axes, allowed)
    return tuple(int(a) for a in axes)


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
        task_axes: World axes of the task space: (0, 1, 2) for spatial arms, (0, 1) for planar.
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
    #: Built on first use and not pickled (the collision model, `collision`).
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        set_ = object.__setattr__
        if not isinstance(self.model, pin.Model):
            raise SettingError("model", type(self.model).__name__, "a pinocchio.Model")
        check_joints(self.model)
        set_(self, "task_axes", _task_axes(self.task_axes))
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
        """Task dimension m (3 for the hand position in space, 2 for a planar arm)."""
        return len(self.task_axes)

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
        """Positions and position Jacobians of the hand and every link point and segment end.

        One `computeJointJacobians` + `updateFramePlacements` pass per configuration gives
        them all. Jacobians are of the frame origins, in world axes (LOCAL_WORLD_ALIGNED),
        restricted to `task_axes`.

        Args:
            q: Joint angles [rad], shape (n,) or (P, n).

        Returns:
            `Kinematics` with arrays batched over P (P = 1 for a single q; see `.single`).
        """
        q, single = self.check_q(q)
        P, n, ax = q.shape[0], self.nq, list(self.task_axes)
        k = self.n_links
        data = self.model.createData()
        J_hand = np.empty((P, self.m, n))
        J_links = np.empty((P, k, self.m, n))
        r_hand = np.empty((P, 3))
        r_links = np.empty((P, k, 3))
        seg_a, seg_b = np.empty((P, k, 3)), np.empty((P, k, 3))
        start_ids = [self.frame_id(s.start) for s in self.segments]
        end_ids = [self.frame_id(s.end) for s in self.segments]
        ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for p in range(P):
            pin.computeJointJacobians(self.model, data, q[p])
            pin.updateFramePlacements(self.model, data)
            J_hand[p] = pin.getFrameJacobian(self.model, data, self.hand_frame_id, ref)[ax]
            r_hand[p] = data.oMf[self.hand_frame_id].translation
            for i, fid in enumerate(self.link_frame_ids):
                J_links[p, i] = pin.getFrameJacobian(self.model, data, fid, ref)[ax]
                r_links[p, i] = data.oMf[fid].translation
                seg_a[p, i] = data.oMf[start_ids[i]].translation
                seg_b[p, i] = data.oMf[end_ids[i]].translation
        return Kinematics(J_hand, J_links, r_hand, r_links, seg_a, seg_b, single)

    def hand_position(self, q) -> np.ndarray:
        """Hand position in the task axes [m]: shape (m,) or (P, m)."""
        kin = self.kinematics(q)
        r = kin.r_hand[:, list(self.task_axes)]
        return r[0] if kin.single else r

    def jacobian(self, q, frame: str | None = None) -> np.ndarray:
        """Position Jacobian of a frame's origin in world axes (task axes rows).

        Args:
            q: Joint angles [rad], shape (n,) or (P, n).
            frame: Any frame name of the model (default: the hand frame).

        Returns:
            Shape (m, n) or (P, m, n) [m/rad].
        """
        fid = self.frame_id(self.hand_frame if frame is None else frame)
        q, single = self.check_q(q)
        data = self.model.createData()
        ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        J = np.stack([pin.computeFrameJacobian(self.model, data, qp, fid, ref)[:3] for qp in q])[
            :, list(self.task_axes)
        ]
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

    J_hand: np.ndarray  # (P, m, n)   hand position Jacobian
    J_links: np.ndarray  # (P, k, m, n) link-point position Jacobians
    r_hand: np.ndarray  # (P, 3) [m]  hand position, world
    r_links: np.ndarray  # (P, k, 3) [m] link points, world
    seg_a: np.ndarray  # (P, k, 3) [m] link segment starts
    seg_b: np.ndarray  # (P, k, 3) [m] link segment ends
    single: bool


# ----- loading -------------------------------------------------------------------------------


def gap_ranks(s: np.ndarray, scale: float) -> np.ndarray:
    """Numerical ranks of matrices from their singular values `s` (..., m), descending.

    Relative and gap-based: the rank is the first k with s_{k+1} <= RANK_GAP * s_k (m if
    none), and 0 when s_1 <= RANK_FLOOR * `scale` (the arm's scale: its largest Jacobian entry). A
    singular value three decades below the previous one is a geometric accident (a
    sub-millimetre joint offset gives ~offset^2), not a direction the link can use.
    """
    m = s.shape[-1]
    drop = np.concatenate(
        [s[..., :1] <= RANK_FLOOR * scale, s[..., 1:] <= RANK_GAP * s[..., :-1]], axis=-1
    )
    return np.where(drop.any(axis=-1), drop.argmax(axis=-1), m)


def quorum_rank(ranks: np.ndarray) -> np.ndarray:
    """The rank reached by at least RANK_QUORUM of the samples (axis 0): robust to rare
    outliers either way (near-singular samples, rounding that lifts a tiny value)."""
    r = np.sort(ranks, axis=0)[::-1]
    return r[int(np.ceil(RANK_QUORUM * r.shape[0])) - 1]


def compute_generic_ranks(
    robot: Robot, samples: int = RANK_SAMPLES, seed: int = RANK_SEED
) -> tuple[int, ...]:
    """Generic rank p_i of every avoidance matrix M_i (eq 4), from the model.

    `samples` uniform configurations within the limits (fixed seed); per sample the
    relative, gap-based rank of `gap_ranks`; p_i = the rank reached by at least half the
    samples (`quorum_rank`). So an arm with sub-millimetre offsets keeps the ranks of its
    ideal geometry, and one outlier sample cannot change a rank.
    """
    rng = np.random.default_rng(seed)
    kin = robot.kinematics(robot.random_q(rng, samples))
    M = kin.J_links @ null_space_projector(kin.J_hand)[:, None, :, :]  # eq (4)
    s = np.linalg.svd(M, compute_uv=False)  # (S, k, m)
    scale = max(float(np.abs(kin.J_hand).max()), float(np.abs(kin.J_links).max()))
    return tuple(int(r) for r in quorum_rank(gap_ranks(s, scale)))


def _hand_jacobians(model: pin.Model, hand_id: int, samples: int, seed: int) -> np.ndarray:
    """World-axes position Jacobians (S, 3, n) of the hand at random configurations."""
    rng = np.random.default_rng(seed)
    Q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit, (samples, model.nq))
    data = model.createData()
    ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    return np.stack([pin.computeFrameJacobian(model, data, q, hand_id, ref)[:3] for q in Q])


def detect_task_axes(model: pin.Model, hand_id: int, hand: str = "hand") -> tuple[int, ...]:
    """The world axes along which the hand can move (rows of its Jacobian not ~0 at random
    configurations, relative RANK_FLOOR), e.g. (0, 1) for an arm in the x-y plane.

    Raises `RobotLoadError` when the hand does not move, or moves in a subspace not
    spanned by world axes (then pass `task_axes=` explicitly)."""
    J = _hand_jacobians(model, hand_id, RANK_SAMPLES, RANK_SEED)
    scale = float(np.abs(J).max())
    if not scale > 0:
        raise RobotLoadError(f"the hand frame {hand!r} does not move with any joint")
    axes = tuple(a for a in range(3) if np.abs(J[:, a]).max() > RANK_FLOOR * scale)
    rank = _jacobian_rank(J[:, list(axes)], scale)
    if rank < len(axes):
        raise RobotLoadError(
            f"the hand {hand!r} moves along the world axes {axes} but only in a {rank}-D "
            f"subspace of them; pass task_axes= with {rank} of the axes {axes}"
        )
    return axes


def _jacobian_rank(J: np.ndarray, scale: float) -> int:
    s = np.linalg.svd(J, compute_uv=False)
    return int(quorum_rank(gap_ranks(s, scale)))


def check_task_axes(model: pin.Model, hand_id: int, axes: tuple[int, ...], hand: str) -> None:
    """Refuse task axes along which the hand never moves, or more axes than its Jacobian's
    generic rank (the damping would always be on, and AMSI off): `SettingError`."""
    J = _hand_jacobians(model, hand_id, RANK_SAMPLES, RANK_SEED)
    scale = float(np.abs(J).max())
    still = [a for a in axes if not np.abs(J[:, a]).max() > RANK_FLOOR * scale]
    rank = _jacobian_rank(J[:, list(axes)], scale) if scale > 0 else 0
    if still or rank < len(axes):
        moving = tuple(a for a in range(3) if np.abs(J[:, a]).max() > RANK_FLOOR * scale)
        raise SettingError(
            "task_axes",
            axes,
            f"world axes along which the hand {hand!r} can move independently: a subset of "
            f"{moving} with at most {_jacobian_rank(J[:, list(moving)], scale) if moving else 0}"
            " axes (load_robot detects them when task_axes is not given)",
        )


def check_robot(robot: object, name: str = "robot") -> Robot:
    """An `amsip_pin.Robot` (as `load_robot` returns)."""
    if not isinstance(robot, Robot):
        raise SettingError(name, type(robot).__name__, "an amsip_pin.Robot (ap.load_robot(...))")
    return robot


def example_robot_data_dir() -> Path:
    """The ``share/example-robot-data/robots`` folder of the installed example-robot-data."""
    import sysconfig

    candidates = []
    for key in ("purelib", "platlib", "data"):
        base = Path(sysconfig.get_paths()[key])
        candidates += [
            base / "cmeel.prefix" / "share" / "example-robot-data" / "robots",
            base / "share" / "example-robot-data" / "robots",
        ]
    for c in candidates:
        if c.is_dir():
            return c
    raise RobotLoadError(
        "example-robot-data is not installed (looked in: "
        + ", ".join(str(c) for c in candidates)
        + "); pip install example-robot-data"
    )


def planar_urdf(link_lengths=(0.25, 0.25, 0.25, 0.25), radius: float = 0.02) -> str:
    """URDF text of a planar arm in the x-y plane: all axes z, limits +-pi, along +x at q = 0.

    Frames ``link{i}_tip`` sit at the tip of link i (i < n) and ``hand`` at the last tip.
    """
    allowed = "at least 2 finite lengths, each > 0 and <= 1000 [m]"
    try:
        lengths = [float(L) for L in real_array("link_lengths", link_lengths).reshape(-1)]
    except AmsipError:
        raise SettingError("link_lengths", link_lengths, allowed) from None
    if np.ndim(link_lengths) != 1 or len(lengths) < 2:
        raise SettingError("link_lengths", link_lengths, allowed)
    if not all(np.isfinite(L) and 0 < L <= 1000 for L in lengths):
        raise SettingError("link_lengths", link_lengths, allowed)
    n = len(lengths)
    parts = [
        f'<?xml version="1.0"?>\n<!-- {n}-link planar arm for amsip_pin; generated by '
        "amsip_pin.kinematics.robot.planar_urdf. Link masses 1 kg per metre (uniform rods). -->\n"
        f'<robot name="planar{n}">\n  <material name="grey"><color rgba="0.85 0.85 0.85 1"/>'
        '</material>\n  <link name="base_link"/>\n'
    ]
    parent = "base_link"
    for i, L in enumerate(lengths, start=1):
        x0 = 0.0 if i == 1 else lengths[i - 2]
        mass = L * 1.0
        inertia = mass * L * L / 12.0
        parts.append(
            f'  <joint name="joint{i}" type="revolute">\n    <parent link="{parent}"/>\n'
            f'    <child link="link{i}"/>\n    <origin xyz="{x0} 0 0" rpy="0 0 0"/>\n'
            f'    <axis xyz="0 0 1"/>\n    <limit lower="{-np.pi:.17g}" upper="{np.pi:.17g}" '
            'velocity="3" effort="10"/>\n  </joint>\n'
            f'  <link name="link{i}">\n    <inertial>\n'
            f'      <origin xyz="{L / 2} 0 0" rpy="0 0 0"/>\n'
            f'      <mass value="{mass}"/>\n      <inertia ixx="1e-6" ixy="0" ixz="0" '
            f'iyy="{inertia:.6g}" iyz="0" izz="{inertia:.6g}"/>\n    </inertial>\n'
            + "".join(
                f'    <{tag}>\n      <origin xyz="{L / 2} 0 0" rpy="0 1.5707963267948966 0"/>\n'
                f'      <geometry><cylinder radius="{radius}" length="{L}"/></geometry>\n'
                + ('      <material name="grey"/>\n' if tag == "visual" else "")
                + f"    </{tag}>\n"
                for tag in ("visual", "collision")
            )
            + "  </link>\n"
        )
        tip = f"link{i}_tip" if i < n else "hand"
        parts.append(
            f'  <joint name="{tip}_joint" type="fixed">\n    <parent link="link{i}"/>\n'
            f'    <child link="{tip}"/>\n    <origin xyz="{L} 0 0" rpy="0 0 0"/>\n'
            f'  </joint>\n  <link name="{tip}"/>\n'
        )
        parent = f"link{i}"
    parts.append("</robot>\n")
    return "".join(parts)


def _floats(text: str | None, default: str, what: str, src: object) -> list[float]:
    try:
        values = [float(v) for v in (default if text is None else text).split()]
    except ValueError:
        values = []
    if not values or not all(np.isfinite(values)):
        raise RobotLoadError(f"{src}: {what} must be finite numbers, got {text!r}")
    return values


def _prepare_urdf(root: ET.Element, src: object) -> tuple[list[str], list[str], dict[str, str]]:
    """Check the movable joints of a URDF tree and rewrite its continuous joints.

    Refused (`RobotLoadError` naming the joint): a zero or non-finite axis, non-finite
    limits, lower > upper, limits beyond +-Q_MAX. A continuous joint becomes a revolute
    joint with limits +-CONTINUOUS_LIMIT (Pinocchio would make it a 2-coordinate cos/sin
    joint).
    Returns (the rewritten joints, those of them without a <limit> (unlimited effort and
    velocity, as Pinocchio reads them), {mimic follower: its leader}).
    """
    rewritten: list[str] = []
    unlimited: list[str] = []
    mimics: dict[str, str] = {}
    for joint in root.findall("joint"):  # direct children: not <transmission><joint>
        kind, name = joint.get("type"), joint.get("name")
        if kind not in ("revolute", "continuous", "prismatic"):
            continue
        axis = joint.find("axis")
        xyz = _floats(
            None if axis is None else axis.get("xyz"), "1 0 0", f"joint {name!r} axis", src
        )
        if len(xyz) != 3 or np.linalg.norm(xyz) < 1e-12:
            raise RobotLoadError(
                f"{src}: joint {name!r} has the axis {xyz}; a movable joint needs a non-zero "
                'axis, e.g. <axis xyz="0 0 1"/>'
            )
        mimic = joint.find("mimic")
        if mimic is not None:
            mimics[str(name)] = str(mimic.get("joint"))
        limit = joint.find("limit")
        if kind == "continuous":
            if limit is None:  # effort and velocity set to inf after parsing
                limit = ET.SubElement(joint, "limit", effort="0", velocity="0")
                unlimited.append(str(name))
            joint.set("type", "revolute")
            limit.set("lower", repr(-CONTINUOUS_LIMIT))
            limit.set("upper", repr(CONTINUOUS_LIMIT))
            rewritten.append(str(name))
        elif limit is not None:
            (lo,) = _floats(limit.get("lower"), "0", f"joint {name!r} lower limit", src)
            (hi,) = _floats(limit.get("upper"), "0", f"joint {name!r} upper limit", src)
            if lo > hi:
                raise RobotLoadError(
                    f"{src}: joint {name!r} has lower limit {lo} > upper limit {hi}; "
                    "allowed: lower <= upper"
                )
            if max(abs(lo), abs(hi)) > Q_MAX:
                raise RobotLoadError(
                    f"{src}: joint {name!r} has limits [{lo}, {hi}] beyond +-{Q_MAX:g} "
                    "(rad or m); give working limits (an unbounded revolute joint is "
                    'type="continuous")'
                )
    return rewritten, unlimited, mimics


def _build_model(urdf_path: Path) -> tuple[pin.Model, dict[str, str]]:
    """The Pinocchio model of a URDF file (continuous joints as revolute, see
    `_prepare_urdf`) and its mimic joints {follower: leader}."""
    if not urdf_path.is_file():
        raise RobotLoadError(f"URDF file not found: {urdf_path}")
    try:
        root = ET.parse(urdf_path).getroot()
    except ET.ParseError as exc:
        raise RobotLoadError(f"{urdf_path} is not valid URDF (XML error: {exc})") from exc
    rewritten, unlimited, mimics = _prepare_urdf(root, urdf_path)
    try:
        if rewritten:
            model = pin.buildModelFromXML(ET.tostring(root, encoding="unicode"))
        else:
            model = pin.buildModelFromUrdf(str(urdf_path))
    except Exception as exc:  # pinocchio raises RuntimeError/ValueError with its own text
        raise RobotLoadError(f"{urdf_path} is not valid URDF: {exc}") from exc
    for name in unlimited:
        if model.existJointName(name):
            iv = model.joints[model.getJointId(name)].idx_v
            model.effortLimit[iv] = model.velocityLimit[iv] = np.inf
    if model.nq == 0:
        raise RobotLoadError(f"{urdf_path} has no movable joint")
    return model, mimics


def _lock_joints(model: pin.Model, names, mimics: dict[str, str]) -> pin.Model:
    """The model with the joints `names` held at 0 (clipped into their limits)."""
    if names is None:
        locked: list[str] = []
    elif isinstance(names, str) or not all(isinstance(j, str) for j in names):
        raise SettingError("locked_joints", names, "a list of joint names")
    else:
        locked = list(names)
    movable = [str(n) for n in model.names[1:]]
    for j in locked:
        if j not in movable:
            raise SettingError("locked_joints", j, "joints of the model: " + ", ".join(movable))
    followers = [j for j in mimics if j in movable and j not in locked]
    if followers:
        j = followers[0]
        raise RobotLoadError(
            f"joint {j!r} mimics {mimics[j]!r}; amsip_pin does not support mimic joints "
            "(the follower would move on its own). Lock the followers (and leaders) with "
            f"load_robot(..., locked_joints={followers!r}) or make them fixed in the URDF"
        )
    if not locked:
        return model
    q0 = np.clip(np.zeros(model.nq), model.lowerPositionLimit, model.upperPositionLimit)
    reduced = pin.buildReducedModel(model, [model.getJointId(j) for j in locked], q0)
    if reduced.nq == 0:
        raise SettingError("locked_joints", names, "at least one joint left movable")
    return reduced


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
        name_or_path: "pa10", "planar4", "panda" (from example-robot-data, fingers locked),
            or the path of a URDF file.
        link_frames: Link-point frame names (required for a URDF path unless the model has
            frames named as those of a known robot). Overrides the defaults of named robots.
        hand_frame: Hand frame name (required for a URDF path).
        link_radii: Capsule radius [m] of each link segment (one float or one per link).
        task_axes: World axes of the task space, e.g. (0, 1) for a planar arm. Default for
            a URDF path: the axes along which the hand can move (`detect_task_axes`).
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
    seg_frames = None
    default_srdf: Path | None = None
    if key == "pa10":
        path = URDF_DIR / "pa10.urdf"
        model, mimics = _build_model(path)
        link_frames = ("elbow", "wrist") if link_frames is None else link_frames
        hand_frame = "hand" if hand_frame is None else hand_frame
        seg_frames = {"elbow": ("shoulder", 0.07), "wrist": ("elbow", 0.06)}
        task_axes = (0, 1, 2) if task_axes is None else task_axes
        pkg: tuple[str, ...] = ()
        default_srdf = URDF_DIR / "pa10.srdf"
    elif key == "planar4":
        if link_lengths is None:
            path = URDF_DIR / "planar4.urdf"
            model, mimics = _build_model(path)
        else:
            text = planar_urdf(link_lengths)
            path = None
            model, mimics = pin.buildModelFromXML(text), {}
        n = model.nq
        link_frames = (
            tuple(f"link{i}_tip" for i in range(1, n)) if link_frames is None else link_frames
        )
        hand_frame = "hand" if hand_frame is None else hand_frame
        seg_frames = {f"link{i}_tip": (f"link{i}", 0.02) for i in range(1, n)}
        task_axes = (0, 1) if task_axes is None else task_axes
        pkg = ()
    elif key == "panda":
        robots = example_robot_data_dir()
        path = robots / "panda_description" / "urdf" / "panda.urdf"
        full, mimics = _build_model(path)
        fingers = [full.getJointId(j) for j in ("panda_finger_joint1", "panda_finger_joint2")]
        model = pin.buildReducedModel(full, fingers, pin.neutral(full))
        link_frames = ("panda_link4", "panda_link6") if link_frames is None else link_frames
        hand_frame = "panda_link8" if hand_frame is None else hand_frame
        seg_frames = {"panda_link4": ("panda_link2", 0.07), "panda_link6": ("panda_link4", 0.06)}
        task_axes = (0, 1, 2) if task_axes is None else task_axes
        pkg = (str(robots.parent.parent),)
        default_srdf = robots / "panda_description" / "srdf" / "panda.srdf"
    else:
        path = Path(key)
        if path.suffix.lower() != ".urdf" and not path.exists():
            raise UnknownRobotError(key, KNOWN_ROBOTS)
        model, mimics = _build_model(path)
        if link_frames is None or hand_frame is None:
            raise RobotLoadError(
                f"loading {path} needs link_frames=[...] and hand_frame='...'; "
                "frames of this model: " + ", ".join(dict.fromkeys(f.name for f in model.frames))
            )
        pkg = (str(path.parent),)
    model = _lock_joints(model, locked_joints, mimics)
    check_joints(model)
    given = link_frames
    try:
        link_frames = () if isinstance(link_frames, str) else tuple(link_frames)
    except TypeError:
        link_frames = ()
    if not link_frames:
        raise RobotLoadError(f"link_frames must be a non-empty list of frame names, got {given!r}")
    for f in (*link_frames, hand_frame):
        resolve_frame(model, f)
    if task_axes is None:
        task_axes = detect_task_axes(model, resolve_frame(model, hand_frame), str(hand_frame))
    k = len(link_frames)
    if seg_frames is not None and all(f in seg_frames for f in link_frames):
        starts = [seg_frames[f][0] for f in link_frames]
        default_radii = [seg_frames[f][1] for f in link_frames]
    else:  # from the previous link point; the first from the first joint's frame
        starts = [model.names[1], *link_frames[:-1]]
        default_radii = [0.05] * k
    radii: list[float] | np.ndarray = default_radii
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
    segments = tuple(
        LinkSegment(s, e, float(r)) for s, e, r in zip(starts, link_frames, radii, strict=True)
    )
    name = key if key in KNOWN_ROBOTS else model.name
    if srdf is not None and not isinstance(srdf, str | os.PathLike):
        raise SettingError("srdf", srdf, "the path of an SRDF file, or None")
    srdf_path = default_srdf if srdf is None else Path(srdf)
    if srdf_path is not None:
        from .collision import read_srdf

        read_srdf(srdf_path)  # a missing or invalid file fails here, not at first use
    return Robot(
        name=name,
        model=model,
        link_frames=link_frames,
        hand_frame=hand_frame,
        segments=segments,
        task_axes=task_axes,
        urdf_path=Path(path) if path is not None else None,
        package_dirs=pkg,
        srdf_path=srdf_path,
    )
