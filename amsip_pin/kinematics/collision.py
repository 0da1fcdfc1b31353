"""The robot's collision geometry: the URDF's ``<collision>`` elements as a Pinocchio
`GeometryModel` (coal shapes), and the pairs of it that may collide with each other.

**Geometry.** Primitives (box, cylinder, sphere, capsule) load exactly. A mesh becomes its
convex hull (qhull's, as a coal ``Convex``; `MESHES` = "convex"), measured against keeping
the meshes: GJK/EPA on a hull is over an order of magnitude faster per pair than coal's mesh
(BVH) distance (docs/design/measurements.md), and gives signed distances (negative inside),
where a mesh's distance is between surfaces only (0 once they cross, and "apart" for a shape
inside another). A hull contains its mesh, so a distance to it is never above the distance
to the mesh: conservative, by at most how far the hull's surface lies from the mesh's,
0.38 mm for the Panda's collision meshes (link3; their hulls enclose the same volume to 0.03 %).
Measured over 2000 random configurations with obstacles near the hand against coal's exact
mesh distance (the ``collision_hulls`` benchmark; 101,430 obstacle and 87,663 self pairs
apart): largest error 0.14 mm on obstacle pairs, 0.11 mm on self pairs, 0.05 mm on the
whole-body clearance, median 0, never above the mesh's (to 2e-10 m). ``meshes="mesh"`` keeps
the meshes (for that measurement).

**Placement.** The geometry is read against the URDF's own model and re-attached, by link
name, to the frames of the robot's model, so a reduced model (locked fingers, locked joints)
carries every link's geometry on the joint that now moves it.

**Self-collision pairs** (the `GeometryModel`'s ``collisionPairs``): every pair of geometries,
minus pairs on one rigid body (same parent joint), minus pairs on bodies one joint apart
(adjacent links), minus the SRDF's ``<disable_collisions>`` where an SRDF is given. The named
"panda" reads example-robot-data's ``panda.srdf``; the named "pa10" reads ``urdf/pa10.srdf``,
which disables the three pairs of consecutive link cylinders that meet end to end inside a
spherical joint housing (link1-link3 at the shoulder, link3-link5 at the elbow, link5-link7
at the wrist: they overlap as soon as the joint between them bends, the housing sphere covers
the overlap). The PA10 then has 36 self pairs of its 11 geometries.

**Fallback.** A robot without a URDF file, or whose URDF has no ``<collision>`` element (or a
mesh that does not load), gets its link capsules (`Robot.segments`) as coal capsules, with a
`GeometryWarning` and the reason in `CollisionModel.reason` (a run records it in
``run.resolved["collision"]``). Their self pairs are the capsules that share no end frame.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import coal
import numpy as np
import pinocchio as pin

from ..exceptions import GeometryWarning, RobotLoadError, SettingError


class Robot(Protocol):
    """What this module reads of an `amsip_pin.Robot` (which imports this module)."""

    @property
    def name(self) -> str: ...
    @property
    def model(self) -> pin.Model: ...
    @property
    def urdf_path(self) -> Path | None: ...
    @property
    def package_dirs(self) -> tuple[str, ...]: ...
    @property
    def srdf_path(self) -> Path | None: ...
    @property
    def segments(self) -> tuple[Any, ...]: ...
    @property
    def _cache(self) -> dict: ...
    def frame_id(self, name: str) -> int: ...
    def random_q(
        self, rng: np.random.Generator, size: int | None = None, margin: float = 0.0
    ) -> np.ndarray: ...


#: How meshes load: "convex" (their convex hulls) or "mesh" (coal BVH meshes).
MESHES = "convex"
MESH_MODES = ("convex", "mesh")
#: Samples of the rigidity test of a fallback capsule [configurations].
RIGID_SAMPLES = 8
RIGID_TOL_M = 1e-9


class Floating(NamedTuple):
    """A fallback capsule between two frames that no single body carries (`capsule_geometry`)."""

    geometry: int  # its index in the GeometryModel
    start: int  # frame ids of its ends
    end: int
    radius: float  # [m]


@dataclass(frozen=True, eq=False)
class CollisionModel:
    """The collision geometry of a robot and where it came from.

    Attributes:
        geometry: The `pin.GeometryModel`: the robot's geometries on its model's joints; its
            ``collisionPairs`` are the allowed self-collision pairs.
        source: "urdf" (the URDF's ``<collision>`` elements) or "capsules" (the fallback).
        reason: Why the fallback was taken ("" for "urdf").
        srdf: The SRDF whose disabled pairs were removed, or None.
        disabled: (geometry, geometry, reason) of every pair left out of the self pairs.
        meshes: "convex" or "mesh" (`MESHES`).
        floating: The fallback capsules placed between their end frames (`capsule_geometry`).
    """

    geometry: pin.GeometryModel
    source: str
    reason: str
    srdf: str | None
    disabled: tuple[tuple[str, str, str], ...]
    meshes: str = MESHES
    floating: tuple[Floating, ...] = ()

    @property
    def self_pairs(self) -> tuple[tuple[int, int], ...]:
        """The allowed self pairs as geometry indices (i < j)."""
        return tuple((cp.first, cp.second) for cp in self.geometry.collisionPairs)

    def describe(self) -> dict[str, Any]:
        """JSON-safe summary (what a run records in ``resolved["collision"]``)."""
        return {
            "source": self.source,
            "reason": self.reason,
            "srdf": self.srdf,
            "meshes": self.meshes,
            "n_geometries": int(self.geometry.ngeoms),
            "n_self_pairs": len(self.geometry.collisionPairs),
        }


def robot_collision(robot: Robot) -> CollisionModel:
    """The `CollisionModel` of `robot` (built on first use, then kept by the robot)."""
    cache = robot._cache
    if "collision" not in cache:
        cache["collision"] = build_collision(robot)
    return cache["collision"]


def build_collision(robot: Robot, meshes: str = MESHES) -> CollisionModel:
    """The collision geometry of `robot` from its URDF (module docstring), or the capsule
    fallback with a `GeometryWarning`.

    Args:
        robot: The robot (its model, URDF path, package folders, SRDF path).
        meshes: "convex" (hulls, the default) or "mesh".
    """
    if meshes not in MESH_MODES:
        raise SettingError("meshes", meshes, " | ".join(MESH_MODES))
    geometry, reason = None, ""
    if robot.urdf_path is None:
        reason = "the robot has no URDF file"
    else:
        try:
            geometry = urdf_geometry(robot, meshes)
        except RobotLoadError as exc:
            reason = str(exc)
        if geometry is not None and geometry.ngeoms == 0:
            geometry, reason = None, f"{robot.urdf_path} has no <collision> element"
    if geometry is None:
        warnings.warn(
            f"{robot.name}: no collision geometry ({reason}); the whole-body distances use "
            "the link capsules",
            GeometryWarning,
            stacklevel=3,
        )
        geometry, floating = capsule_geometry(robot)
        disabled = capsule_self_pairs(robot, geometry)
        return CollisionModel(geometry, "capsules", reason, None, disabled, meshes, floating)
    srdf = None if robot.srdf_path is None else str(robot.srdf_path)
    disabled = set_self_pairs(robot.model, geometry, robot.srdf_path)
    return CollisionModel(geometry, "urdf", reason, srdf, disabled, meshes)


def urdf_geometry(robot: Robot, meshes: str = MESHES) -> pin.GeometryModel:
    """The URDF's collision geometry on the frames of `robot.model` (no pairs yet).

    Raises `RobotLoadError` when the URDF or one of its meshes does not load.
    """
    path = str(robot.urdf_path)
    # package://NAME/... resolves in a folder holding NAME: the robot's folders, then every
    # folder above the URDF (a description package usually sits in one of them)
    dirs = [*robot.package_dirs, *(str(p) for p in Path(path).resolve().parents)]
    try:
        own = pin.buildModelFromUrdf(path)
        source = pin.buildGeomFromUrdf(own, path, pin.COLLISION, package_dirs=dirs)
    except Exception as exc:  # pinocchio/coal raise RuntimeError/ValueError with their text
        raise RobotLoadError(f"the collision geometry of {path} does not load: {exc}") from exc
    out = pin.GeometryModel()
    model = robot.model
    for obj in source.geometryObjects:
        link = own.frames[obj.parentFrame]
        fid = _body_frame(model, link.name)
        if fid is None:  # a link the robot's model does not have
            raise RobotLoadError(f"{path}: link {link.name!r} is not a frame of the model")
        frame = model.frames[fid]
        jMg = frame.placement * link.placement.inverse() * obj.placement
        shape = obj.geometry
        if meshes == "convex" and isinstance(shape, coal.BVHModelBase):
            # qhull's hull ("Qt": triangulated), not buildConvexRepresentation, which keeps
            # the mesh's own faces: GJK's support search climbs their adjacency and could
            # stop at a concave vertex. (It returns whether the mesh was convex already.)
            shape.buildConvexHull(True, "Qt")
            if shape.convex is None:
                raise RobotLoadError(f"{path}: no convex hull of mesh {obj.meshPath}")
            shape = shape.convex
        shape.computeLocalAABB()
        new = pin.GeometryObject(obj.name, frame.parentJoint, fid, jMg, shape)
        new.meshPath, new.meshScale = obj.meshPath, obj.meshScale
        out.addGeometryObject(new)
    return out


def _body_frame(model: pin.Model, name: str) -> int | None:
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    if not ids:
        return None
    body = [i for i in ids if model.frames[i].type == pin.FrameType.BODY]
    return (body or ids)[0]


def capsule_geometry(robot: Robot) -> tuple[pin.GeometryModel, tuple[Floating, ...]]:
    """The link capsules (`Robot.segments`) as coal capsules.

    A capsule whose two end frames ride on one body (for all configurations, tested at
    RIGID_SAMPLES of them) is attached to that body. Any other is *floating*: attached to the
    world with its placement at the neutral configuration, and `Floating` tells the users of
    the geometry (`amsip_pin.avoidance.body`) to place it between its end frames at every
    configuration, as the capsule of today's link distances.
    """
    model, out = robot.model, pin.GeometryModel()
    data = model.createData()
    rng = np.random.default_rng(0)
    samples = [pin.neutral(model), *robot.random_q(rng, RIGID_SAMPLES)]
    floating = []
    for k, seg in enumerate(robot.segments):
        fa, fb = robot.frame_id(seg.start), robot.frame_id(seg.end)
        joint, pa, pb = _rigid_joint(model, data, fa, fb, samples)
        axis = pb - pa
        length = float(np.linalg.norm(axis))
        R = z_axis_rotation(axis / length if length > 0 else np.array([0.0, 0.0, 1.0]))
        shape = coal.Capsule(seg.radius, length)
        shape.computeLocalAABB()
        placement = pin.SE3(R, 0.5 * (pa + pb))
        frame = fb if model.frames[fb].parentJoint == joint else fa
        if joint < 0:  # no body carries both ends
            joint, frame = 0, 0
            floating.append(Floating(k, fa, fb, float(seg.radius)))
        name = f"capsule{k}_{seg.start}_{seg.end}"
        out.addGeometryObject(pin.GeometryObject(name, joint, frame, placement, shape))
    return out, tuple(floating)


def _rigid_joint(model, data, fa: int, fb: int, samples) -> tuple[int, np.ndarray, np.ndarray]:
    """A joint whose frame holds both frame origins fixed, and their positions in it; -1 and
    the world positions at the first sample when there is none."""
    ja, jb = model.frames[fa].parentJoint, model.frames[fb].parentJoint
    chain, j = [jb], jb
    while j not in (0, ja):
        j = model.parents[j]
        chain.append(j)
    for joint in dict.fromkeys(chain):
        rows = []
        for q in samples:
            pin.framesForwardKinematics(model, data, q)
            iMo = data.oMi[joint].inverse()
            rows.append([iMo.act(data.oMf[f].translation) for f in (fa, fb)])
        pts = np.array(rows)
        if np.max(np.abs(pts - pts[0])) <= RIGID_TOL_M:
            return joint, pts[0, 0], pts[0, 1]
    pin.framesForwardKinematics(model, data, samples[0])
    return -1, data.oMf[fa].translation.copy(), data.oMf[fb].translation.copy()


def z_axis_rotation(z: np.ndarray) -> np.ndarray:
    """A rotation whose third column is the unit vector z (coal's capsule axis)."""
    e = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(e, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def capsule_self_pairs(robot: Robot, geometry: pin.GeometryModel) -> tuple:
    """The fallback capsules' self pairs: the capsules that share no end frame (consecutive
    link capsules share one and always touch there). Returns the pairs left out."""
    geometry.removeAllCollisionPairs()
    ends = [{seg.start, seg.end} for seg in robot.segments]
    disabled = []
    names = [o.name for o in geometry.geometryObjects]
    for i in range(len(ends)):
        for j in range(i + 1, len(ends)):
            if ends[i] & ends[j]:
                disabled.append((names[i], names[j], "share an end frame"))
            else:
                geometry.addCollisionPair(pin.CollisionPair(i, j))
    return tuple(disabled)


def set_self_pairs(
    model: pin.Model, geometry: pin.GeometryModel, srdf: str | Path | None
) -> tuple[tuple[str, str, str], ...]:
    """Set ``geometry.collisionPairs`` to the allowed self pairs (module docstring); returns
    the (geometry, geometry, reason) of every pair left out."""
    geometry.removeAllCollisionPairs()
    objs = geometry.geometryObjects
    off = srdf_disabled(srdf, {model.frames[o.parentFrame].name for o in objs})
    disabled = []
    for i in range(len(objs)):
        for j in range(i + 1, len(objs)):
            ji, jj = objs[i].parentJoint, objs[j].parentJoint
            li, lj = (model.frames[o.parentFrame].name for o in (objs[i], objs[j]))
            if ji == jj:
                why = "same body"
            elif model.parents[ji] == jj or model.parents[jj] == ji:
                why = "adjacent"
            else:
                why = off.get(frozenset((li, lj)), "")
            if why:
                disabled.append((objs[i].name, objs[j].name, why))
            else:
                geometry.addCollisionPair(pin.CollisionPair(i, j))
    return tuple(disabled)


def srdf_disabled(srdf: str | Path | None, links: set[str]) -> dict[frozenset, str]:
    """{frozenset((link1, link2)): "srdf: reason"} of an SRDF's ``<disable_collisions>``.

    Raises `RobotLoadError` for a missing or invalid file; a pair naming a link without
    geometry is ignored (it has no pair to remove)."""
    if srdf is None:
        return {}
    root = read_srdf(srdf)
    out = {}
    for el in root.iter("disable_collisions"):
        a, b = el.get("link1"), el.get("link2")
        if a in links and b in links:
            out[frozenset((a, b))] = f"srdf: {el.get('reason', '')}".rstrip(": ")
    return out


def read_srdf(srdf: str | Path) -> ET.Element:
    """The root element of an SRDF file (`RobotLoadError` when missing or not XML)."""
    path = Path(srdf)
    if not path.is_file():
        raise RobotLoadError(f"SRDF file not found: {path}")
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotLoadError(f"{path} is not valid SRDF (XML error: {exc})") from exc


__all__ = [
    "MESHES",
    "CollisionModel",
    "Floating",
    "build_collision",
    "capsule_geometry",
    "read_srdf",
    "robot_collision",
    "set_self_pairs",
    "srdf_disabled",
    "urdf_geometry",
    "z_axis_rotation",
]
