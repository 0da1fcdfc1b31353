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

from ._linalg import RANK_RTOL, null_space_projector
from .exceptions import (
    NonFiniteError,
    RobotLoadError,
    SettingError,
    ShapeError,
    UnknownFrameError,
    UnknownRobotError,
)


def _urdf_dir() -> Path:
    """The shipped URDFs: $AMSIP_PIN_URDF_DIR, else the repository's ``urdf/`` (editable
    install), else ``<prefix>/share/amsip_pin/urdf`` (where a wheel installs them)."""
    import sys

    if os.environ.get("AMSIP_PIN_URDF_DIR"):
        return Path(os.environ["AMSIP_PIN_URDF_DIR"])
    candidates = [
        Path(__file__).resolve().parent.parent / "urdf",
        Path(sys.prefix) / "share" / "amsip_pin" / "urdf",
    ]
    return next((c for c in candidates if (c / "pa10.urdf").is_file()), candidates[0])


#: Folder of the URDFs shipped with amsip_pin.
URDF_DIR = _urdf_dir()

KNOWN_ROBOTS = ("pa10", "planar4", "panda")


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
    """

    name: str
    model: pin.Model
    link_frames: tuple[str, ...]
    hand_frame: str
    segments: tuple[LinkSegment, ...]
    task_axes: tuple[int, ...] = (0, 1, 2)
    urdf_path: Path | None = None
    package_dirs: tuple[str, ...] = ()
    link_frame_ids: tuple[int, ...] = field(init=False)
    hand_frame_id: int = field(init=False)
    generic_ranks: tuple[int, ...] = field(init=False)

    def __post_init__(self):
        set_ = object.__setattr__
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
        set_(self, "generic_ranks", compute_generic_ranks(self))

    # ----- facts ---------------------------------------------------------------------------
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
        return tuple(f.name for f in self.model.frames)

    def frame_id(self, name: str) -> int:
        """Id of the frame `name`; raises `UnknownFrameError` listing the valid names."""
        if not isinstance(name, str) or not self.model.existFrame(name):
            raise UnknownFrameError(name, self.frame_names)
        return self.model.getFrameId(name)

    def random_q(self, rng: np.random.Generator, size: int | None = None, margin: float = 0.0):
        """Uniform random configurations within the limits (shrunk by `margin` [rad])."""
        lo, hi = self.lower + margin, self.upper - margin
        shape = (self.nq,) if size is None else (size, self.nq)
        return rng.uniform(lo, hi, size=shape)

    # ----- input checking -------------------------------------------------------------------
    def check_q(self, q) -> tuple[np.ndarray, bool]:
        """Return `q` as a float array of shape (P, n) and whether the input was a single (n,)."""
        try:
            q = np.asarray(q, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ShapeError(
                "q",
                f"({self.nq},) or (P, {self.nq}) array of numbers",
                np.shape(np.asarray(q, dtype=object)),
            ) from exc
        if q.ndim == 1 and q.shape[0] == self.nq:
            single = True
            q = q[None, :]
        elif q.ndim == 2 and q.shape[1] == self.nq:
            single = False
        else:
            raise ShapeError("q", f"({self.nq},) or (P, {self.nq})", q.shape)
        if not np.all(np.isfinite(q)):
            raise NonFiniteError(f"q contains NaN or inf: {q[~np.isfinite(q).all(axis=1)][0]}")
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
        start_ids = [self.model.getFrameId(s.start) for s in self.segments]
        end_ids = [self.model.getFrameId(s.end) for s in self.segments]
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


def compute_generic_ranks(robot: Robot, samples: int = 200, seed: int = 12345) -> tuple[int, ...]:
    """Generic rank p_i of every avoidance matrix: max numerical rank over random configurations.

    Computed from the model (never hard-coded): `samples` uniform configurations within the
    limits, rank = number of singular values above RANK_RTOL * max(1, largest).
    """
    rng = np.random.default_rng(seed)
    kin = robot.kinematics(robot.random_q(rng, samples))
    M = kin.J_links @ null_space_projector(kin.J_hand)[:, None, :, :]  # eq (4)
    s = np.linalg.svd(M, compute_uv=False)  # (S, k, m)
    tol = RANK_RTOL * np.maximum(1.0, s[..., :1])
    return tuple(int(r) for r in (s > tol).sum(axis=-1).max(axis=0))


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
    allowed = "at least 2 finite lengths, each > 0 [m]"
    try:
        lengths = [float(L) for L in link_lengths]
    except (TypeError, ValueError):
        raise SettingError("link_lengths", link_lengths, allowed) from None
    if len(lengths) < 2 or not all(np.isfinite(L) and L > 0 for L in lengths):
        raise SettingError("link_lengths", link_lengths, allowed)
    n = len(lengths)
    parts = [
        f'<?xml version="1.0"?>\n<!-- {n}-link planar arm for amsip_pin; generated by '
        "amsip_pin.robot.planar_urdf. Link masses 1 kg per metre (uniform rods). -->\n"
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


def _build_model(urdf_path: Path) -> pin.Model:
    if not urdf_path.is_file():
        raise RobotLoadError(f"URDF file not found: {urdf_path}")
    try:
        ET.parse(urdf_path)
    except ET.ParseError as exc:
        raise RobotLoadError(f"{urdf_path} is not valid URDF (XML error: {exc})") from exc
    try:
        model = pin.buildModelFromUrdf(str(urdf_path))
    except Exception as exc:  # pinocchio raises RuntimeError/ValueError with its own text
        raise RobotLoadError(f"{urdf_path} is not valid URDF: {exc}") from exc
    if model.nq == 0:
        raise RobotLoadError(f"{urdf_path} has no movable joint")
    return model


def load_robot(
    name_or_path: str | os.PathLike,
    *,
    link_frames=None,
    hand_frame=None,
    link_radii=None,
    task_axes=None,
    link_lengths=None,
) -> Robot:
    """Load a robot by name or from a URDF file.

    Args:
        name_or_path: "pa10", "planar4", "panda" (from example-robot-data, fingers locked),
            or the path of a URDF file.
        link_frames: Link-point frame names (required for a URDF path unless the model has
            frames named as those of a known robot). Overrides the defaults of named robots.
        hand_frame: Hand frame name (required for a URDF path).
        link_radii: Capsule radius [m] of each link segment (one float or one per link).
        task_axes: World axes of the task space, e.g. (0, 1) for a planar arm.
        link_lengths: planar4 only: the link lengths [m] (default 0.25 each).

    Returns:
        A `Robot`.
    """
    key = str(name_or_path)
    seg_frames = None
    if key == "pa10":
        path = URDF_DIR / "pa10.urdf"
        model = _build_model(path)
        link_frames = link_frames or ("elbow", "wrist")
        hand_frame = hand_frame or "hand"
        seg_frames = {"elbow": ("shoulder", 0.07), "wrist": ("elbow", 0.06)}
        task_axes = task_axes or (0, 1, 2)
        pkg: tuple[str, ...] = ()
    elif key == "planar4":
        if link_lengths is None:
            path = URDF_DIR / "planar4.urdf"
            model = _build_model(path)
        else:
            text = planar_urdf(link_lengths)
            path = None
            model = pin.buildModelFromXML(text)
        n = model.nq
        link_frames = link_frames or tuple(f"link{i}_tip" for i in range(1, n))
        hand_frame = hand_frame or "hand"
        seg_frames = {f"link{i}_tip": (f"link{i}", 0.02) for i in range(1, n)}
        task_axes = task_axes or (0, 1)
        pkg = ()
    elif key == "panda":
        robots = example_robot_data_dir()
        path = robots / "panda_description" / "urdf" / "panda.urdf"
        full = _build_model(path)
        fingers = [full.getJointId(j) for j in ("panda_finger_joint1", "panda_finger_joint2")]
        model = pin.buildReducedModel(full, fingers, pin.neutral(full))
        link_frames = link_frames or ("panda_link4", "panda_link6")
        hand_frame = hand_frame or "panda_link8"
        seg_frames = {"panda_link4": ("panda_link2", 0.07), "panda_link6": ("panda_link4", 0.06)}
        task_axes = task_axes or (0, 1, 2)
        pkg = (str(robots.parent.parent),)
    else:
        path = Path(key)
        if path.suffix.lower() != ".urdf" and not path.exists():
            raise UnknownRobotError(key, KNOWN_ROBOTS)
        model = _build_model(path)
        if link_frames is None or hand_frame is None:
            raise RobotLoadError(
                f"loading {path} needs link_frames=[...] and hand_frame='...'; "
                "frames of this model: " + ", ".join(f.name for f in model.frames)
            )
        task_axes = task_axes or (0, 1, 2)
        pkg = (str(path.parent),)
    if isinstance(link_frames, str) or not link_frames:
        raise RobotLoadError(
            f"link_frames must be a non-empty list of frame names, got {link_frames!r}"
        )
    link_frames = tuple(link_frames)
    for f in (*link_frames, hand_frame):
        if not isinstance(f, str) or not model.existFrame(f):
            raise UnknownFrameError(f, [fr.name for fr in model.frames])
    for j in range(1, model.njoints):
        if model.joints[j].nq != 1 or model.joints[j].nv != 1:
            raise RobotLoadError(
                f"joint {model.names[j]!r} ({model.joints[j].shortname()}) is "
                "not a 1-DOF joint; amsip_pin supports revolute and prismatic "
                "serial chains"
            )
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
            given = np.broadcast_to(np.asarray(link_radii, dtype=float), (k,))
        except (TypeError, ValueError) as exc:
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
    return Robot(
        name=name,
        model=model,
        link_frames=link_frames,
        hand_frame=hand_frame,
        segments=segments,
        task_axes=task_axes,
        urdf_path=Path(path) if path is not None else None,
        package_dirs=pkg,
    )
