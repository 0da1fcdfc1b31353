"""Scene primitives, link-segment distances, the potential and AMSIP (the paper's section II:
AMSI weighted by a potential of each link's distance to the object).

A `Scene` holds the target object (the workpiece the hand works on; by convention the first
primitive) and optional obstacles, as boxes, spheres, capsules and cylinders. Each link point i
has a link segment (a capsule); d_i is the clearance between that capsule and the nearest
primitive (0 when touching or penetrating). The potential factor is
phi(d) = 1 - exp(-(d / rho)^2) and

    AMSIP = sum_i w_i * phi(d_i).

Distances are computed in closed form, batched over configurations (the exact distance from
coal is the test oracle). A cylinder (center c, radius r, height h, axis z = R[:, 2]) enters
AMSIP by a conservative model: the capsule on its axis segment c +- (h / 2) z with radius r.
That capsule contains the cylinder, so the modelled clearance never exceeds the exact one and

    0 <= d_exact - d_model <= r

(the gap is largest, r, for a point on the axis beyond a cap). The model needs no kernel of
its own, so every backend (numba, its SIMD lanes, numpy) computes it as it does a capsule. The
whole-body clearance (`amsip_pin.avoidance.body`, coal) and MuJoCo use the exact cylinder.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal, overload

import numpy as np

from .._checks import real_array
from .._kernel import PrimitiveKind
from ..exceptions import DTypeError, SceneError, SettingError, ShapeError
from ..kinematics._compiled import compiled, kernel_scene, public_outputs, use_compiled
from ..kinematics.collision import z_axis_rotation
from ..kinematics.robot import Robot, check_robot
from .manipulability import _out, shape_indices_from

#: Largest coordinate, size or radius [m] of a primitive (and rho): beyond it the squared
#: distances of the closed forms could overflow to inf (a manipulator's scene is metres).
SCENE_MAX_M = 1e6


def _as_float_array(name: str, v) -> np.ndarray:
    """Real numbers only: strings, bools, complex numbers and objects are refused."""
    try:
        return real_array(name, v)
    except DTypeError as exc:
        raise SceneError(f"{name} must be real numbers [m]; got {exc.given[0]}: {v!r}") from None


def _vec3(name: str, v) -> np.ndarray:
    a = _as_float_array(name, v)
    if a.shape != (3,):
        raise ShapeError(name, "(3,)", a.shape)
    if not np.all(np.isfinite(a)) or np.any(np.abs(a) > SCENE_MAX_M):
        raise SceneError(f"{name} must be finite, within +-{SCENE_MAX_M:g} m, got {a.tolist()}")
    return a


def _positive(name: str, x, allow_zero: bool = False) -> None:
    x = _as_float_array(name, x)
    if x.ndim != 0 and name.endswith(("radius", "rho", "height")):
        raise SceneError(f"{name} must be one number [m], got {x.tolist()}")
    bad = (x < 0) if allow_zero else (x <= 0)
    if not np.all(np.isfinite(x)) or np.any(bad) or np.any(x > SCENE_MAX_M):
        rng = ">= 0" if allow_zero else "> 0"
        raise SceneError(f"{name} must be {rng} and <= {SCENE_MAX_M:g} [m], got {x.tolist()}")


def _rotation(name: str, R) -> tuple:
    """A 3x3 rotation matrix (orthonormal, det +1) as a tuple of rows."""
    R = _as_float_array(name, R)
    if R.shape != (3, 3):
        raise ShapeError(name, "(3, 3)", R.shape)
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
        raise SceneError(f"{name} must be a rotation matrix (orthonormal, det +1)")
    return tuple(map(tuple, R))


@dataclass(frozen=True)
class Box:
    """A box: `center` [m] (world), edge lengths `size` [m], optional `rotation` (3x3, world)."""

    center: tuple
    size: tuple
    rotation: tuple | None = None

    def __post_init__(self):
        object.__setattr__(self, "center", tuple(_vec3("Box.center", self.center)))
        _positive("Box.size", _vec3("Box.size", self.size))
        object.__setattr__(self, "size", tuple(float(s) for s in self.size))
        if self.rotation is not None:
            object.__setattr__(self, "rotation", _rotation("Box.rotation", self.rotation))

    @property
    def R(self) -> np.ndarray:
        return np.eye(3) if self.rotation is None else np.asarray(self.rotation)


@dataclass(frozen=True)
class Sphere:
    """A sphere: `center` [m] (world), `radius` [m]."""

    center: tuple
    radius: float

    def __post_init__(self):
        object.__setattr__(self, "center", tuple(_vec3("Sphere.center", self.center)))
        _positive("Sphere.radius", self.radius)
        object.__setattr__(self, "radius", float(self.radius))


@dataclass(frozen=True)
class Capsule:
    """A capsule: the points within `radius` [m] of the segment from `a` to `b` [m] (world)."""

    a: tuple
    b: tuple
    radius: float

    def __post_init__(self):
        object.__setattr__(self, "a", tuple(_vec3("Capsule.a", self.a)))
        object.__setattr__(self, "b", tuple(_vec3("Capsule.b", self.b)))
        _positive("Capsule.radius", self.radius, allow_zero=True)
        object.__setattr__(self, "radius", float(self.radius))


@dataclass(frozen=True)
class Cylinder:
    """A solid cylinder: `center` [m] (world), `radius` [m], `height` [m] along its axis, the
    local z (as MoveIt's and coal's), optional `rotation` (3x3, world; None: axis = world z).

    The AMSIP kernel models it by the capsule on its axis segment, center +- (height / 2) z
    with the same radius (`axis_capsule`): that capsule contains the cylinder, so the model's
    distance d_model never exceeds the exact one and 0 <= d_exact - d_model <= radius (the
    bound is reached on the axis beyond a cap). The whole-body clearance, the safety layer and
    MuJoCo use the exact cylinder.
    """

    center: tuple
    radius: float
    height: float
    rotation: tuple | None = None

    def __post_init__(self):
        object.__setattr__(self, "center", tuple(_vec3("Cylinder.center", self.center)))
        _positive("Cylinder.radius", self.radius)
        object.__setattr__(self, "radius", float(self.radius))
        _positive("Cylinder.height", self.height)
        object.__setattr__(self, "height", float(self.height))
        if self.rotation is not None:
            object.__setattr__(self, "rotation", _rotation("Cylinder.rotation", self.rotation))
        ends = np.asarray(self.center) + np.outer((-0.5, 0.5), self.height * self.R[:, 2])
        if np.any(np.abs(ends) > SCENE_MAX_M):  # the axis capsule's ends, as any point's
            raise SceneError(
                f"Cylinder's axis ends must be within +-{SCENE_MAX_M:g} m, got {ends.tolist()}"
            )

    @property
    def R(self) -> np.ndarray:
        return np.eye(3) if self.rotation is None else np.asarray(self.rotation)

    @property
    def axis_capsule(self) -> Capsule:
        """The capsule on the axis segment (the kernel's conservative model of the cylinder)."""
        c, half = np.asarray(self.center), 0.5 * self.height * self.R[:, 2]
        return Capsule(tuple(c - half), tuple(c + half), self.radius)


Primitive = Box | Sphere | Capsule | Cylinder
#: The primitive kinds, for `isinstance` checks and error messages.
PRIMITIVE_TYPES = (Box, Sphere, Capsule, Cylinder)
_KINDS = "Box, Sphere, Capsule or Cylinder"


def translated(prim: Primitive, offset) -> Primitive:
    """`prim` moved by `offset` (3,) [m] (its rotation kept)."""
    d = np.asarray(offset, float)
    if isinstance(prim, Capsule):
        return Capsule(tuple(np.asarray(prim.a) + d), tuple(np.asarray(prim.b) + d), prim.radius)
    return dataclasses.replace(prim, center=tuple(np.asarray(prim.center) + d))


def reference_point(prim: Primitive) -> np.ndarray:
    """The point a primitive's motion is recorded by: its centre (a capsule's midpoint)."""
    if isinstance(prim, Capsule):
        return 0.5 * (np.asarray(prim.a) + np.asarray(prim.b))
    return np.asarray(prim.center, float)


@dataclass(frozen=True, eq=False)
class Moving:
    """A primitive that moves by translation: at t it is `primitive` translated by
    path(t)[0] - path(0)[0], at the velocity path(t)[1] [m/s].

    Args:
        primitive: A `Box`, `Sphere`, `Capsule` or `Cylinder`, placed where it is at t = 0.
        path: t -> (position (3,) [m], velocity (3,) [m/s]), e.g. an `ap.LinePath` (only
            its displacement from t = 0 moves the primitive).
    """

    primitive: Primitive
    path: Callable
    _p0: np.ndarray = field(init=False, repr=False)  # path(0)'s position

    def __post_init__(self):
        if not isinstance(self.primitive, PRIMITIVE_TYPES):
            raise SceneError(f"Moving takes a {_KINDS}, got {self.primitive!r}")
        if not callable(self.path):
            raise SettingError("Moving.path", self.path, "a callable t -> (position, velocity)")
        p0, v0 = self._sample(0.0)
        object.__setattr__(self, "_p0", p0)

    def _sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        out = self.path(t)
        try:
            p, v = (np.asarray(x, float) for x in out)
        except (TypeError, ValueError):
            raise SettingError(
                "Moving.path", self.path, "t -> (position (3,), velocity (3,)) [m, m/s]"
            ) from None
        if (
            p.shape != (3,)
            or v.shape != (3,)
            or not (np.isfinite(p).all() and np.isfinite(v).all())
        ):
            raise SettingError(
                "Moving.path", self.path, "t -> (position (3,), velocity (3,)), finite [m, m/s]"
            )
        return p, v

    def offset(self, t: float) -> np.ndarray:
        """The displacement at t from where the primitive is at t = 0 [m]."""
        return self._sample(t)[0] - self._p0

    def velocity(self, t: float) -> np.ndarray:
        """The primitive's velocity at t [m/s]."""
        return self._sample(t)[1]

    def at(self, t: float) -> Primitive:
        """The primitive where it is at t."""
        return translated(self.primitive, self.offset(t))


@dataclass(frozen=True)
class Scene:
    """The target object (first primitive) and obstacles, with the potential's range `rho` [m]."""

    #: Any sequence of primitives (and `Moving` primitives); stored as a tuple of the
    #: primitives where they are at t = 0.
    primitives: Sequence[Primitive] = field(default_factory=tuple)
    rho: float = 0.10
    #: (index, `Moving`) of the primitives that move (set from `primitives`).
    motions: tuple = field(default=(), init=False)

    def __post_init__(self):
        items = self.primitives
        if not isinstance(items, PRIMITIVE_TYPES + (Moving,)):
            try:
                items = tuple(items)
            except TypeError:
                items = self.primitives
            else:
                motions = tuple((k, p) for k, p in enumerate(items) if isinstance(p, Moving))
                object.__setattr__(self, "motions", motions)
                object.__setattr__(self, "primitives", tuple(
                    p.primitive if isinstance(p, Moving) else p for p in items))  # fmt: skip
        self._check_primitives()

    def _check_primitives(self) -> None:
        if isinstance(self.primitives, PRIMITIVE_TYPES):
            raise SceneError("Scene takes a list of primitives: Scene([primitive, ...])")
        try:
            prims = tuple(self.primitives)
        except TypeError:
            raise SceneError(
                f"Scene takes a list of {_KINDS} primitives, got {self.primitives!r}"
            ) from None
        for p in prims:
            if not isinstance(p, PRIMITIVE_TYPES):
                raise SceneError(f"scene primitives must be {_KINDS}, got {p!r}")
        object.__setattr__(self, "primitives", prims)
        _positive("Scene.rho", self.rho)
        object.__setattr__(self, "rho", float(self.rho))

    @property
    def moving(self) -> bool:
        """Whether some primitive moves (`Moving`)."""
        return bool(self.motions)

    def at(self, t: float) -> Scene:
        """The scene at t: every primitive where it is then, none moving (self when none
        moves; the last one asked for is kept, as a period's blocks all ask for it)."""
        if not self.motions:
            return self
        t = float(t)
        last = self.__dict__.get("_at")
        if last is not None and last[0] == t:
            return last[1]
        prims = list(self.primitives)
        for k, m in self.motions:
            prims[k] = m.at(t)
        scene = Scene(prims, self.rho)
        object.__setattr__(self, "_at", (t, scene))
        return scene

    def velocities(self, t: float) -> np.ndarray:
        """(k, 3) every primitive's velocity at t [m/s] (0 for a fixed one)."""
        v = np.zeros((len(self.primitives), 3))
        for k, m in self.motions:
            v[k] = m.velocity(t)
        return v

    @property
    def target(self):
        """The target object (first primitive), or None for an empty scene."""
        return self.primitives[0] if self.primitives else None

    def potential(self, d: np.ndarray) -> np.ndarray:
        """phi(d) = 1 - exp(-(d / rho)^2): 0 at contact, -> 1 far away."""
        return 1.0 - np.exp(-((np.asarray(d) / self.rho) ** 2))

    def distances(self, a: np.ndarray, b: np.ndarray, radii) -> np.ndarray:
        """Clearance of capsules (segments a-b, shape (..., 3), `radii` broadcastable) to the scene.

        Returns the minimum over primitives of max(0, distance between the two surfaces),
        shape (...). +inf for an empty scene.
        """
        a, b = np.asarray(a, float), np.asarray(b, float)
        d = np.full(a.shape[:-1], np.inf)
        for prim in self.primitives:
            d = np.minimum(d, primitive_distance(prim, a, b))
        return np.clip(d - np.asarray(radii, float), 0.0, None)


# ----- closed-form distances: segment [a, b] to a primitive (batched over leading axes) -----


@overload
def check_scene(scene: object, name: str = ..., *, allow_none: Literal[False]) -> Scene: ...
@overload
def check_scene(scene: object, name: str = ..., allow_none: bool = ...) -> Scene | None: ...
def check_scene(scene: object, name: str = "scene", allow_none: bool = True) -> Scene | None:
    """An `amsip_pin.Scene` (or None where allowed)."""
    if scene is None and allow_none:
        return None
    if not isinstance(scene, Scene):
        raise SettingError(
            name, type(scene).__name__, "an amsip_pin.Scene" + (" or None" if allow_none else "")
        )
    return scene


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", x, y)


def segment_point_closest(a, b, c) -> tuple[np.ndarray, np.ndarray]:
    """Parameter s in [0, 1] of the point of [a, b] closest to c, and that point (..., 3)."""
    u = b - a
    L2 = _dot(u, u)
    s = np.clip(_dot(c - a, u) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    return s, a + s[..., None] * u


def segment_segment_closest(a, b, c, d) -> tuple[np.ndarray, np.ndarray]:
    """Parameters (s, t) in [0, 1] of the closest points a + s (b - a), c + t (d - c)
    (Ericson, Real-Time Collision Detection, 5.1.9, degenerate cases handled)."""
    a, b, c, d = np.broadcast_arrays(a, b, c, d)
    d1, d2, r = b - a, d - c, a - c
    A, E, F = _dot(d1, d1), _dot(d2, d2), _dot(d2, r)
    C, B = _dot(d1, r), _dot(d1, d2)
    tiny = 1e-300
    denom = A * E - B * B
    s = np.where(
        denom > 1e-14 * np.maximum(A * E, tiny),
        np.clip((B * F - C * E) / np.where(denom > 0, denom, 1.0), 0.0, 1.0),
        0.0,
    )
    s = np.where(A <= tiny, 0.0, s)
    t = np.where(E <= tiny, 0.0, (B * s + F) / np.where(E > tiny, E, 1.0))
    t_c = np.clip(t, 0.0, 1.0)
    s_re = np.clip((t_c * B - C) / np.where(A > tiny, A, 1.0), 0.0, 1.0)
    s = np.where(((t != t_c) | (E <= tiny)) & (A > tiny), s_re, s)
    return s, t_c


def segment_point_distance(a, b, p) -> np.ndarray:
    """Distance from segments [a, b] (..., 3) to points p (..., 3)."""
    _, x = segment_point_closest(a, b, p)
    return np.linalg.norm(x - p, axis=-1)


def segment_segment_distance(a, b, c, d) -> np.ndarray:
    """Distance between segments [a, b] and [c, d] (..., 3) (Ericson, Real-Time Collision
    Detection, 5.1.9, with the degenerate cases handled)."""
    a, b, c, d = np.broadcast_arrays(a, b, c, d)
    s, t = segment_segment_closest(a, b, c, d)
    return np.linalg.norm((a + s[..., None] * (b - a)) - (c + t[..., None] * (d - c)), axis=-1)


def _box_pieces(a, b, center, half, R):
    """The pieces of a segment-box distance, in the box frame.

    In the box frame the squared distance f(t) of the point a + t (b - a) to the box is a
    convex piecewise quadratic in t, with breakpoints where a coordinate crosses a face plane.
    On each piece f is a sum of squares over the axes outside the slab, whose minimiser is
    closed-form; the minimum over all pieces (clamped to the piece) is exact.

    Returns (pa (..., 3) the segment start and u (..., 3) its direction in the box frame,
    t* (..., 7) each piece's minimiser, f(t*) (..., 7)).
    """
    center, half, R = np.asarray(center, float), np.asarray(half, float), np.asarray(R, float)
    pa = (np.asarray(a) - center) @ R
    u = (np.asarray(b) - center) @ R - pa
    # breakpoints: t where pa + t u = +-half, per axis (6), plus 0 and 1
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # non-finite: dropped
        tb = np.concatenate([(-half - pa) / u, (half - pa) / u], axis=-1)
    tb = np.where(np.isfinite(tb), np.clip(tb, 0.0, 1.0), 0.0)
    edge = np.zeros(pa.shape[:-1] + (1,))
    ts = np.sort(np.concatenate([edge, tb, edge + 1.0], axis=-1), axis=-1)  # (..., 8)
    lo, hi = ts[..., :-1], ts[..., 1:]  # pieces (..., 7)
    mid = 0.5 * (lo + hi)
    pm = pa[..., None, :] + mid[..., None] * u[..., None, :]  # (..., 7, 3)
    below, above = pm < -half, pm > half
    bound = np.where(below, -half, np.where(above, half, 0.0))
    active = below | above
    uu = u[..., None, :]
    num = np.sum(np.where(active, (bound - pa[..., None, :]) * uu, 0.0), axis=-1)
    den = np.sum(np.where(active, uu * uu, 0.0), axis=-1)
    tstar = np.clip(np.where(den > 0, num / np.where(den > 0, den, 1.0), mid), lo, hi)
    excess = np.maximum(np.abs(pa[..., None, :] + tstar[..., None] * uu) - half, 0.0)
    return pa, u, tstar, np.sum(excess * excess, axis=-1)


def segment_box_distance(a, b, center, half, R) -> np.ndarray:
    """Distance from segments [a, b] (..., 3) to a solid box (0 when they intersect)."""
    return np.sqrt(np.min(_box_pieces(a, b, center, half, R)[3], axis=-1))


def segment_box_closest(a, b, center, half, R) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest points of segments [a, b] (..., 3) and a solid box, in the world frame:
    (t, the segment point, the box point: the segment point clamped to the box)."""
    center, half, R = np.asarray(center, float), np.asarray(half, float), np.asarray(R, float)
    pa, u, tstar, f = _box_pieces(a, b, center, half, R)
    t = np.take_along_axis(tstar, np.argmin(f, axis=-1)[..., None], axis=-1)[..., 0]
    p_local = pa + t[..., None] * u
    q_local = np.clip(p_local, -half, half)
    return t, center + p_local @ R.T, center + q_local @ R.T


def primitive_distance(prim, a, b) -> np.ndarray:
    """Distance from segments [a, b] (..., 3) to the primitive's surface (negative never).

    Exact for a Sphere, a Capsule and a Box; a Cylinder is its `Cylinder.axis_capsule` (the
    kernel's model, a lower bound: exact - model in [0, radius]).
    """
    if isinstance(prim, Sphere):
        return np.maximum(segment_point_distance(a, b, np.asarray(prim.center)) - prim.radius, 0.0)
    if isinstance(prim, Capsule):
        d = segment_segment_distance(a, b, np.asarray(prim.a), np.asarray(prim.b))
        return np.maximum(d - prim.radius, 0.0)
    if isinstance(prim, Box):
        return segment_box_distance(
            a, b, np.asarray(prim.center), 0.5 * np.asarray(prim.size), prim.R
        )
    if isinstance(prim, Cylinder):  # the conservative model: exact - model in [0, radius]
        return primitive_distance(prim.axis_capsule, a, b)
    raise SceneError(f"unknown primitive {prim!r}")


def coal_shape(prim: Primitive):
    """A primitive as a coal shape and its world placement: (coal.CollisionGeometry, pin.SE3).

    Sphere -> ``coal.Sphere``; Box -> ``coal.Box`` of its edge lengths, rotated; Capsule ->
    ``coal.Capsule`` (coal's axis is the local z, centred), from a to b; Cylinder ->
    ``coal.Cylinder(radius, height)`` at (R, center) (the same convention: exact).
    """
    import coal
    import pinocchio as pin

    if isinstance(prim, Sphere):
        return coal.Sphere(prim.radius), pin.SE3(np.eye(3), np.asarray(prim.center))
    if isinstance(prim, Box):
        return coal.Box(*prim.size), pin.SE3(prim.R, np.asarray(prim.center))
    if isinstance(prim, Capsule):
        a, b = np.asarray(prim.a), np.asarray(prim.b)
        axis = b - a
        length = float(np.linalg.norm(axis))
        R = z_axis_rotation(axis / length if length > 0 else np.array([0.0, 0.0, 1.0]))
        return coal.Capsule(prim.radius, length), pin.SE3(R, 0.5 * (a + b))
    if isinstance(prim, Cylinder):
        return coal.Cylinder(prim.radius, prim.height), pin.SE3(prim.R, np.asarray(prim.center))
    raise SceneError(f"unknown primitive {prim!r}")


def pack_scene(scene: Scene | None) -> tuple[np.ndarray, float]:
    """Scene primitives as (params (S, 16), rho) for the compiled kernel.

    Sphere: center, radius. Capsule: a, b, radius. Box: center, half sizes, R (row-major).
    Column 15 is the kind (`PrimitiveKind`: 0 sphere, 1 capsule, 2 box).

    A Cylinder is packed as its `Cylinder.axis_capsule` (a capsule row, no kernel change):
    the capsule on its axis segment, center +- (height / 2) R[:, 2], with its radius. It
    contains the cylinder, so the kernel's distance d_model never exceeds the exact d and
    d - d_model <= radius (reached on the axis beyond a cap, where the capsule's cap bulges
    by the radius); every backend computes the same capsule's distance.
    """
    prims = () if scene is None else scene.primitives
    par = np.zeros((len(prims), 16))
    for s, p in enumerate(prims):
        if isinstance(p, Cylinder):
            p = p.axis_capsule
        if isinstance(p, Sphere):
            par[s, 15] = PrimitiveKind.SPHERE
            par[s, :3], par[s, 3] = p.center, p.radius
        elif isinstance(p, Capsule):
            par[s, 15] = PrimitiveKind.CAPSULE
            par[s, :3], par[s, 3:6], par[s, 6] = p.a, p.b, p.radius
        elif isinstance(p, Box):
            par[s, 15] = PrimitiveKind.BOX
            par[s, :3], par[s, 3:6] = p.center, 0.5 * np.asarray(p.size)
            par[s, 6:15] = p.R.reshape(-1)
        else:  # pragma: no cover - Scene validates its primitives
            raise SettingError("scene primitive", p, _KINDS)
    rho = 1.0 if scene is None else scene.rho
    return par, rho


# ----- public API ----------------------------------------------------------------------------
# backend="auto" (default), "numba" or "numpy", as in `amsip_pin.avoidance.manipulability`.


def link_distances(robot: Robot, q, scene: Scene, *, backend: str = "auto") -> np.ndarray:
    """Clearance d_i [m] of every link segment's capsule to the scene: (k,) or (P, k)."""
    scene = check_scene(scene, allow_none=False)
    robot = check_robot(robot)
    if use_compiled(backend):
        Q, single = robot.check_q(q)
        ks = kernel_scene(scene if scene.primitives else None, pack_scene)
        return _out(public_outputs(compiled(robot), Q, ks, "dist"), single)
    kin = robot.kinematics(q)
    radii = np.array([s.radius for s in robot.segments])
    return _out(scene.distances(kin.seg_a, kin.seg_b, radii), kin.single)


def amsip_terms(kin, robot: Robot, scene: Scene | None):
    """From precomputed kinematics: shape indices w (P, k), clearances d (P, k) [m] (inf
    without a scene) and AMSIP = sum_i w_i phi(d_i) (P,)."""
    w = shape_indices_from(kin, robot.generic_ranks)
    if scene is None or not scene.primitives:
        return w, np.full(w.shape, np.inf), w.sum(axis=-1)
    radii = np.array([s.radius for s in robot.segments])
    d = scene.distances(kin.seg_a, kin.seg_b, radii)
    return w, d, (w * scene.potential(d)).sum(axis=-1)


def amsip(robot: Robot, q, scene: Scene | None = None, *, backend: str = "auto"):
    """AMSI with potential: sum_i w_i phi(d_i). Equals AMSI without a scene. float or (P,)."""
    scene = check_scene(scene)
    robot = check_robot(robot)
    if use_compiled(backend):
        Q, single = robot.check_q(q)
        ks = kernel_scene(scene if scene is not None and scene.primitives else None, pack_scene)
        return _out(public_outputs(compiled(robot), Q, ks, "amsip"), single)
    kin = robot.kinematics(q)
    return _out(amsip_terms(kin, robot, scene)[2], kin.single)
