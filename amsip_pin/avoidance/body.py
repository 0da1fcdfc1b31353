"""Whole-body distances: the robot's collision geometry (`Robot.collision`) against the scene's
primitives and against itself, by coal.

The pairs are every (robot geometry, obstacle) pair, robot-geometry-major, then the robot's
allowed self pairs (`amsip_pin.kinematics.collision`). For a pair (1, 2) coal gives the signed
distance d (negative when the shapes overlap: GJK, then EPA for the depth), the nearest
points p1, p2 and the unit normal n from shape 1 toward shape 2, so that d = n^T (p2 - p1).
Both shapes are convex, so by the envelope theorem the distance's rate is

    d' = n^T (p2' - p1'),   p' = J_p q',   J_p = J_v + J_w x (p - o)

with J_v, J_w the Jacobian of the shape's parent joint (origin o, LOCAL_WORLD_ALIGNED): the
velocity of the witness point as a point of that body (`point_jacobians`). An obstacle is
fixed (p2' = 0).

**Broad phase.** Each shape has a bounding sphere (tight for the primitives, about its AABB
centre for a hull); |c1 - c2| - r1 - r2 is a lower bound of the pair's distance, and a pair
whose bound is at or beyond the cut-off (the safety layer's d_influence) is not computed.

`body_clearance` and `self_clearance` are the smallest distances of configurations (every
pair computed exactly); they are a run's ``clearance`` and ``self_clearance``.
"""

from __future__ import annotations

from operator import attrgetter
from typing import NamedTuple

import coal
import numpy as np
import pinocchio as pin

from .._kernel.jit import standalone_jit
from ..kinematics.collision import CollisionModel, robot_collision, z_axis_rotation
from ..kinematics.robot import Robot, check_robot
from .manipulability import _out
from .scene import Scene, check_scene, coal_shape

#: coal's GJK tolerance [m] (its default 1e-6 leaves distances 0.5 um apart from call to
#: call, as its warm start differs) and EPA tolerance [m] (the depth inside; coal's default:
#: tighter, EPA sometimes fails on the PA10's cylinders and reports -DBL_MAX).
GJK_TOLERANCE = 1e-9
EPA_TOLERANCE = 1e-6
#: A distance below this [m] is a failed computation (`BodyDistances._repair`).
INVALID_M = -1e3
#: Configurations whose pair distances `BodyDistances.clearances` holds at once.
CLEARANCE_BLOCK = 256
#: A coal `DistanceResult`'s distance [m] (read for every pair of every recorded step).
_MIN_DISTANCE = attrgetter("min_distance")


class PairDistances(NamedTuple):
    """The distances of one configuration's pairs (P pairs)."""

    d: np.ndarray  # (P,) signed distance [m]; the broad-phase lower bound where not exact
    exact: np.ndarray  # (P,) bool: computed by coal (the bound was below the cut-off)


class Witnesses(NamedTuple):
    """Witness points and normals of some pairs (A of them), world frame."""

    pairs: np.ndarray  # (A,) pair indices
    d: np.ndarray  # (A,) signed distance [m]
    p1: np.ndarray  # (A, 3) nearest point on shape 1 (a robot geometry) [m]
    p2: np.ndarray  # (A, 3) nearest point on shape 2 (an obstacle or a robot geometry) [m]
    n: np.ndarray  # (A, 3) unit normal from shape 1 toward shape 2


@standalone_jit
def _bounds(H, joint, centre_local, radius, first, second, out):
    """out[k] = |c_a - c_b| - r_a - r_b of pair k = (a, b), c = the world bounding-sphere
    centres (H: the joints' placements (J, 4, 4))."""
    G = joint.shape[0]
    c = np.empty((G, 3))
    for g in range(G):
        M = H[joint[g]]
        for i in range(3):
            c[g, i] = M[i, 3] + M[i, 0] * centre_local[g, 0] + M[i, 1] * centre_local[g, 1]
            c[g, i] += M[i, 2] * centre_local[g, 2]
    for k in range(first.shape[0]):
        a, b = first[k], second[k]
        e = c[a] - c[b]
        out[k] = np.sqrt(e @ e) - radius[a] - radius[b]


@standalone_jit
def _rates(J, support, j1, j2, p1, p2, n, out):
    """out[a, k] = S2 (n^T J_v,k + (p2 x n)^T w_k) - S1 (n^T J_v,k + (p1 x n)^T w_k)."""
    for a in range(out.shape[0]):
        x, y, z = n[a, 0], n[a, 1], n[a, 2]
        c1 = (p1[a, 1] * z - p1[a, 2] * y, p1[a, 2] * x - p1[a, 0] * z, p1[a, 0] * y - p1[a, 1] * x)
        c2 = (p2[a, 1] * z - p2[a, 2] * y, p2[a, 2] * x - p2[a, 0] * z, p2[a, 0] * y - p2[a, 1] * x)
        for k in range(out.shape[1]):
            nv = x * J[0, k] + y * J[1, k] + z * J[2, k]
            w1 = c1[0] * J[3, k] + c1[1] * J[4, k] + c1[2] * J[5, k]
            w2 = c2[0] * J[3, k] + c2[1] * J[4, k] + c2[2] * J[5, k]
            out[a, k] = support[j2[a], k] * (nv + w2) - support[j1[a], k] * (nv + w1)


def bounding_sphere(shape: coal.CollisionGeometry) -> tuple[np.ndarray, float]:
    """Centre (local frame) and radius [m] of a sphere that contains `shape`."""
    if isinstance(shape, coal.Sphere):
        return np.zeros(3), float(shape.radius)
    if isinstance(shape, coal.Capsule):
        return np.zeros(3), float(shape.radius + shape.halfLength)
    if isinstance(shape, coal.Cylinder):
        return np.zeros(3), float(np.hypot(shape.radius, shape.halfLength))
    if isinstance(shape, coal.Box):
        return np.zeros(3), float(np.linalg.norm(shape.halfSide))
    shape.computeLocalAABB()
    centre = np.array(shape.aabb_center, float)
    if isinstance(shape, coal.ConvexBase | coal.BVHModelBase):
        pts = np.asarray(shape.points() if isinstance(shape, coal.ConvexBase) else shape.vertices())
        return centre, float(np.linalg.norm(pts - centre, axis=1).max())
    return centre, float(shape.aabb_radius)


class BodyDistances:
    """The whole-body pairs of a robot and a scene, with its own workspaces (module docstring).

    Args:
        robot: The robot (its `collision` geometry and self pairs).
        scene: The obstacles (None or empty: the self pairs only).
        collision: A `CollisionModel` to use instead of the robot's (e.g. meshes kept).

    Attributes:
        n_pairs, n_obstacle_pairs: P and how many of them are obstacle pairs (the first ones).
        first, second: (P,) geometry indices of each pair (second >= n_robot: an obstacle).
        names: The geometry names (robot, then "obstacle{k}").
    """

    def __init__(self, robot: Robot, scene: Scene | None, collision: CollisionModel | None = None):
        self.robot, self.model = robot, robot.model
        self.collision = robot_collision(robot) if collision is None else collision
        own = self.collision.geometry
        self.n_robot = own.ngeoms
        gm = pin.GeometryModel()
        self._floating = [(f, coal.Capsule(f.radius, 0.0)) for f in self.collision.floating]
        shapes = {f.geometry: shape for f, shape in self._floating}
        for k, obj in enumerate(own.geometryObjects):
            new = pin.GeometryObject(obj)
            if k in shapes:  # this workspace's own capsule, resized at every update
                new.geometry = shapes[k]
            gm.addGeometryObject(new)
        prims = () if scene is None else scene.primitives
        for k, prim in enumerate(prims):
            shape, placement = coal_shape(prim)
            gm.addGeometryObject(pin.GeometryObject(f"obstacle{k}", 0, 0, placement, shape))
        n_obs = len(prims)
        pairs = [(i, self.n_robot + k) for i in range(self.n_robot) for k in range(n_obs)]
        pairs += list(self.collision.self_pairs)
        for a, b in pairs:
            gm.addCollisionPair(pin.CollisionPair(a, b))
        self.geometry = gm
        self.n_pairs, self.n_obstacle_pairs = len(pairs), self.n_robot * n_obs
        self.first = np.array([a for a, _ in pairs], dtype=np.int64)
        self.second = np.array([b for _, b in pairs], dtype=np.int64)
        self.names = tuple(o.name for o in gm.geometryObjects)
        objs = gm.geometryObjects
        self.joint = np.array([o.parentJoint for o in objs], dtype=np.int64)
        spheres = [bounding_sphere(o.geometry) for o in objs]
        self.centre_local = np.array(
            [o.placement.act(c) for o, (c, _) in zip(objs, spheres, strict=True)]
        ).reshape(-1, 3)
        self.radius = np.array([r for _, r in spheres])
        #: the obstacles' bounding-sphere centres in their shapes' frames (`move`)
        self._obstacle_centres = [c for c, _ in spheres[self.n_robot :]]
        self._moving = [int(j) for j in np.unique(self.joint) if j]  # joints with geometry
        # support[j, k] = 1 where joint k's velocity moves the body of joint j
        self._support = np.zeros((self.model.njoints, self.model.nv))
        for j in range(1, self.model.njoints):
            for k in self.model.supports[j][1:]:
                self._support[j, self.model.joints[k].idx_v] = 1.0
        self._mask = np.zeros((gm.ngeoms, gm.ngeoms), dtype=bool)
        self.data = self.model.createData()
        self.gdata = gm.createData()
        for req in self.gdata.distanceRequests:
            req.enable_signed_distance = True
            req.gjk_tolerance, req.epa_tolerance = GJK_TOLERANCE, EPA_TOLERANCE
        # held references to the C++ results (indexing the vector each time is slow)
        self._results = list(self.gdata.distanceResults)
        self._margin: float | None = None  # the collision requests' security margin
        self._placements = np.tile(np.eye(4), (self.model.njoints, 1, 1))

    def move(self, scene: Scene, which=None) -> None:
        """Place the obstacles where `scene`'s primitives are (the same primitives, moved:
        a `Scene.at(t)` of the scene this was built with), for the next `update`; `which`:
        only the primitives of these indices (the moving ones; None: all)."""
        objs = self.geometry.geometryObjects
        prims = scene.primitives
        for k in range(len(prims)) if which is None else which:
            prim = prims[k]
            g = self.n_robot + k
            _, placement = coal_shape(prim)
            objs[g].placement = placement
            self.centre_local[g] = placement.act(self._obstacle_centres[k])

    # ----- one configuration ------------------------------------------------------------------
    def update(self, q: np.ndarray, jacobians: bool = True) -> None:
        """Forward kinematics (and the joint Jacobians) at q, and the shapes' placements."""
        self._place_shapes(q, jacobians)
        oMi, H = self.data.oMi, self._placements  # the joints' placements, for the bounds
        for j in self._moving:
            H[j] = oMi[j].homogeneous

    def _place_shapes(self, q: np.ndarray, jacobians: bool) -> None:
        """Forward kinematics (and the joint Jacobians) at q, and coal's shape placements."""
        model, data = self.model, self.data
        if jacobians:
            pin.computeJointJacobians(model, data, q)
        else:
            pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, self.geometry, self.gdata)
        if self._floating:
            self._place_floating()

    def _place_floating(self) -> None:
        """The floating fallback capsules between their end frames (`Floating`)."""
        pin.updateFramePlacements(self.model, self.data)
        oMf, oMg = self.data.oMf, self.gdata.oMg
        for f, shape in self._floating:
            a, b = oMf[f.start].translation, oMf[f.end].translation
            length = float(np.linalg.norm(b - a))
            shape.halfLength = 0.5 * length
            z = (b - a) / length if length > 0 else np.array([0.0, 0.0, 1.0])
            oMg[f.geometry] = pin.SE3(z_axis_rotation(z), 0.5 * (a + b))
            self.centre_local[f.geometry] = 0.5 * (a + b)  # on the world "joint" 0
            self.radius[f.geometry] = f.radius + 0.5 * length

    def lower_bounds(self) -> np.ndarray:
        """(P,) the broad phase's lower bounds [m] at the last `update`."""
        out = np.empty(self.n_pairs)
        _bounds(self._placements, self.joint, self.centre_local, self.radius, self.first,
                self.second, out)  # fmt: skip
        return out

    def distances(self, cutoff: float = np.inf) -> PairDistances:
        """The pairs' distances at the last `update`: exact (coal) where the lower bound is
        below `cutoff` [m], the bound elsewhere."""
        d = self.lower_bounds()
        exact = d < cutoff
        idx = np.flatnonzero(exact)
        if idx.size:
            self._activate(idx)
            pin.computeDistances(self.geometry, self.gdata)
            res = self._results
            d[idx] = [res[k].min_distance for k in idx]
            if not np.all(d[idx] > INVALID_M):
                self._repair(d, idx)
        return PairDistances(d, exact)

    def any_within(self, margin: float) -> bool:
        """Whether some pair is closer than `margin` [m] at the last `update`: the broad
        phase, then coal's collision test of the pairs it leaves with `margin` as security
        margin, stopping at the first (no distances computed: a planner's validity check)."""
        idx = np.flatnonzero(self.lower_bounds() < margin)
        if idx.size == 0:
            return False
        if self._margin != margin:
            for req in self.gdata.collisionRequests:
                req.security_margin, req.enable_contact = float(margin), False
            self._margin = margin
        self._activate(idx)
        return bool(pin.computeCollisions(self.geometry, self.gdata, True))

    def all_distances(self) -> np.ndarray:
        """(P,) every pair's exact distance at the last `update` (one coal pass, no culling)."""
        self._activate(None)
        return self._active_distances()

    def _active_distances(self) -> np.ndarray:
        """(P,) the pairs' distances of one coal pass, every pair active, failures repaired."""
        pin.computeDistances(self.geometry, self.gdata)
        return self.pass_distances()

    def pass_distances(self) -> np.ndarray:
        """(P,) the pairs' distances of the last coal pass over every pair of `geometry` and
        `gdata` (`all_distances`, or a caller's ``pin.computeDistances`` on them: pink's
        `Configuration`), failures repaired (`_repair`)."""
        d = np.fromiter(map(_MIN_DISTANCE, self._results), float, self.n_pairs)
        if not (d > INVALID_M).all():
            self._repair(d, np.arange(self.n_pairs))
        return d

    def _repair(self, d: np.ndarray, idx: np.ndarray) -> None:
        """Recompute the pairs of `idx` whose distance failed (EPA not converged: -DBL_MAX,
        or NaN) with a 100x looser EPA tolerance and 10x its iterations; one that fails again
        is reported touching (0: the pair collides, its depth unknown)."""
        for k in (int(i) for i in idx if not d[i] > INVALID_M):
            req = self.gdata.distanceRequests[k]
            tol, its = req.epa_tolerance, req.epa_max_iterations
            req.epa_tolerance, req.epa_max_iterations = 100 * tol, 10 * its
            pin.computeDistance(self.geometry, self.gdata, k)
            req.epa_tolerance, req.epa_max_iterations = tol, its
            value = self._results[k].min_distance
            d[k] = value if value > INVALID_M else 0.0

    def _activate(self, idx: np.ndarray | None) -> None:
        """Make coal compute only the pairs `idx` (None: every pair)."""
        mask = self._mask
        if idx is None:
            mask[self.first, self.second] = True
        else:
            mask.fill(False)
            mask[self.first[idx], self.second[idx]] = True
        self.gdata.setActiveCollisionPairs(self.geometry, mask, True)

    def witnesses(self, pairs: np.ndarray) -> Witnesses:
        """Witness points and normals of `pairs` (computed by the last `distances`); p2 is
        p1 + d n (coal's nearest points lie along its normal, to 1e-15 m)."""
        res = self._results
        A = len(pairs)
        d, p1, n = np.empty(A), np.empty((A, 3)), np.empty((A, 3))
        for i, k in enumerate(pairs):
            r = res[k]
            d[i], p1[i], n[i] = r.min_distance, r.getNearestPoint1(), r.normal
        return Witnesses(np.asarray(pairs, dtype=np.int64), d, p1, p1 + d[:, None] * n, n)

    def point_jacobians(self, geometry: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(A, 3, n) translational Jacobians (world axes) of world points (A, 3) as points of
        the bodies that carry `geometry` (A,) (zero for an obstacle), at the last `update`.

        The parent joint's LOCAL_WORLD_ALIGNED Jacobian shifted to the point, v_p = v_o +
        w x (p - o), computed for all points at once from the world-frame joint Jacobians
        (``data.J``: v_p = sum over the joint's support of J_v,k + w_k x p)."""
        J = self.data.J  # (6, n) world frame, after computeJointJacobians
        wxp = np.cross(J[3:].T[None], points[:, None, :])  # (A, n, 3): w_k x p
        return (J[:3][None] + wxp.transpose(0, 2, 1)) * self._support[self.joint[geometry]][
            :, None, :
        ]

    def rates(self, w: Witnesses, J: np.ndarray | None = None) -> np.ndarray:
        """(A, n) rows with d' = row @ q' of the witnessed pairs (module docstring):
        n^T (J_p2 - J_p1), as n^T J_v,k + (p x n)^T w_k over each body's support (the same
        as `point_jacobians`, without forming them). `J`: the world-frame joint Jacobians
        (6, n) of ``computeJointJacobians`` at the witnesses' configuration (None: this
        object's, at the last `update`; the floating capsules read this object's frames)."""
        out = np.empty((len(w.pairs), self.model.nv))
        g1, g2 = self.first[w.pairs], self.second[w.pairs]
        J = self.data.J if J is None else J
        _rates(J, self._support, self.joint[g1], self.joint[g2], w.p1, w.p2, w.n, out)
        for f, _ in self._floating:  # world-attached: add their axis point's motion
            for rows, p, sign in ((g1 == f.geometry, w.p1, -1.0), (g2 == f.geometry, w.p2, 1.0)):
                if np.any(rows):
                    out[rows] += sign * np.einsum(
                        "ax,axn->an", w.n[rows], self._axis_jacobians(f, p[rows])
                    )
        return out

    def _axis_jacobians(self, f, points: np.ndarray) -> np.ndarray:
        """(A, 3, n) Jacobians of the axis points of floating capsule `f` nearest `points`:
        (1 - s) J_a + s J_b of its end frames (world axes)."""
        ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        Ja = pin.getFrameJacobian(self.model, self.data, f.start, ref)[:3]
        Jb = pin.getFrameJacobian(self.model, self.data, f.end, ref)[:3]
        a, b = self.data.oMf[f.start].translation, self.data.oMf[f.end].translation
        u = b - a
        s = np.clip((points - a) @ u / max(float(u @ u), 1e-300), 0.0, 1.0)[:, None, None]
        return (1.0 - s) * Ja[None] + s * Jb[None]

    # ----- batches ------------------------------------------------------------------------------
    def clearances(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(obstacle clearance (P,), self clearance (P,)) [m] of configurations Q (P, n): the
        smallest signed distance of the obstacle pairs and of the self pairs (inf where the
        robot has none)."""
        out = np.full((len(Q), 2), np.inf)
        m = self.n_obstacle_pairs
        self._activate(None)  # every pair, for every configuration (as `all_distances`)
        for lo in range(0, len(Q), CLEARANCE_BLOCK):
            D = self._block_distances(Q[lo : lo + CLEARANCE_BLOCK])
            if m:
                out[lo : lo + len(D), 0] = D[:, :m].min(axis=1)
            if self.n_pairs > m:
                out[lo : lo + len(D), 1] = D[:, m:].min(axis=1)
        if len(Q):
            self.update(Q[-1], jacobians=False)  # left at the last configuration, as `update`
        return out[:, 0], out[:, 1]

    def _block_distances(self, Q: np.ndarray) -> np.ndarray:
        """(B, P) every pair's distance [m] at each configuration of Q (B, n), in order (coal
        warm-starts each pair from its last call); the pairs must be active."""
        D = np.empty((len(Q), self.n_pairs))
        for p, q in enumerate(Q):
            self._place_shapes(q, jacobians=False)  # the bounds' placements are not needed
            D[p] = self._active_distances()
        return D

    def closest(self, q: np.ndarray, self_pairs: bool = False) -> Witnesses | None:
        """The nearest obstacle pair (or self pair) at q, with its witnesses; None if none."""
        self.update(q, jacobians=False)
        d = self.all_distances()
        lo, hi = (self.n_obstacle_pairs, self.n_pairs) if self_pairs else (0, self.n_obstacle_pairs)
        if hi <= lo:
            return None
        k = lo + int(np.argmin(d[lo:hi]))
        return self.witnesses(np.array([k]))


def body_clearance(robot: Robot, q, scene: Scene):
    """Smallest signed whole-body distance [m] of configurations to the scene's primitives
    (negative: overlap), from the robot's collision geometry: float or (P,)."""
    robot, scene = check_robot(robot), check_scene(scene, allow_none=False)
    Q, single = robot.check_q(q)
    return _out(BodyDistances(robot, scene).clearances(Q)[0], single)


def self_clearance(robot: Robot, q):
    """Smallest signed distance [m] between the robot's allowed self pairs: float or (P,)."""
    robot = check_robot(robot)
    Q, single = robot.check_q(q)
    return _out(BodyDistances(robot, None).clearances(Q)[1], single)


__all__ = [
    "BodyDistances",
    "PairDistances",
    "Witnesses",
    "body_clearance",
    "bounding_sphere",
    "self_clearance",
]
