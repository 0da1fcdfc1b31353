"""Closest points between link segments and scene primitives: the witness points and the
unit normal that the safety layer's velocity dampers need (`amsip_pin.control.safety`).

For a segment [a, b] (the axis of a link capsule) and a convex primitive, `closest_points`
returns the signed surface distance d (negative when they overlap), the segment parameter s
of the witness point p = a + s (b - a), the witness point on the primitive and the unit
normal n pointing from the primitive to the segment. Since both sets are convex, the
envelope theorem gives the distance's rate from the witness point's velocity alone:

    d' = n^T p'   (the primitive is fixed; p' = (1 - s) a' + s b')

wherever the closest points are unique. For d >= 0 the distance equals
`scene.primitive_distance` (the closed forms of `amsip_pin.avoidance.scene`, kept separate so the
AMSIP path does not pay for the witnesses); inside a box the depth is that of the segment
point found, and n points out through the nearest face. A cylinder is its axis capsule (the
conservative model of `amsip_pin.avoidance.scene.Cylinder`: d never exceeds the exact one).
`WitnessKernel` is the compiled path of the same formulas for the safety layer's few segments
(numba; equal to 1e-12).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .. import _kernel
from .._checks import deprecated, resolve_backend
from .._kernel import PrimitiveKind
from ..exceptions import SceneError
from .scene import (
    Box,
    Capsule,
    Cylinder,
    Primitive,
    Scene,
    Sphere,
    segment_box_closest,
    segment_point_closest,
    segment_segment_closest,
)

_TINY = 1e-12


class Witness(NamedTuple):
    """Closest points of segments and primitives, arrays over (..., n_primitives)."""

    d: np.ndarray  # (..., N) signed distance segment axis <-> primitive surface [m]
    s: np.ndarray  # (..., N) parameter in [0, 1] of the witness point on the segment
    p_segment: np.ndarray  # (..., N, 3) witness point on the segment axis [m]
    p_primitive: np.ndarray  # (..., N, 3) witness point on the primitive's surface [m]
    n: np.ndarray  # (..., N, 3) unit normal, from the primitive toward the segment


def _unit(v: np.ndarray, fallback: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """v / |v| and |v|; `fallback` (a unit vector) where |v| vanishes."""
    norm = np.linalg.norm(v, axis=-1)
    safe = norm > _TINY
    n = np.where(safe[..., None], v / np.where(safe, norm, 1.0)[..., None], fallback)
    return n, norm


def _perpendicular(u: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to u (..., 3) (any, for the degenerate normals)."""
    e = np.where(np.abs(u[..., 0:1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    n, _ = _unit(np.cross(u, e), np.array([0.0, 0.0, 1.0]))
    return n


def _sphere(prim: Sphere, a, b):
    c = np.asarray(prim.center)
    s, p = segment_point_closest(a, b, c)
    n, dist = _unit(p - c, _perpendicular(b - a))
    return dist - prim.radius, s, p, c + prim.radius * n, n


def _capsule(prim: Capsule, a, b):
    c, e = np.asarray(prim.a), np.asarray(prim.b)
    s, t = segment_segment_closest(a, b, c, e)
    p = a + s[..., None] * (b - a)
    axis_point = c + t[..., None] * (e - c)
    n, dist = _unit(p - axis_point, _perpendicular(b - a))
    return dist - prim.radius, s, p, axis_point + prim.radius * n, n


def _box(prim: Box, a, b):
    center, half, R = np.asarray(prim.center), 0.5 * np.asarray(prim.size), prim.R
    s, p, q = segment_box_closest(a, b, center, half, R)
    outside_n, dist = _unit(p - q, np.zeros(3))
    # inside: the depth to the nearest face, the normal out through it
    p_local = (p - center) @ R
    depth = half - np.abs(p_local)
    axis = np.argmin(depth, axis=-1)
    sign = np.where(np.take_along_axis(p_local, axis[..., None], -1)[..., 0] >= 0, 1.0, -1.0)
    inside_n = np.eye(3)[axis] * sign[..., None] @ R.T
    inside = dist <= _TINY
    d = np.where(inside, -np.take_along_axis(depth, axis[..., None], -1)[..., 0], dist)
    n = np.where(inside[..., None], inside_n, outside_n)
    return d, s, p, q, n


def primitive_closest(prim: Primitive, a, b):
    """(d, s, p_segment, p_primitive, n) of segments [a, b] (..., 3) and one primitive."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if isinstance(prim, Sphere):
        return _sphere(prim, a, b)
    if isinstance(prim, Capsule):
        return _capsule(prim, a, b)
    if isinstance(prim, Box):
        return _box(prim, a, b)
    if isinstance(prim, Cylinder):  # the kernel's conservative model: its axis capsule
        return _capsule(prim.axis_capsule, a, b)
    raise SceneError(f"unknown primitive {prim!r}")


def closest_points(scene: Scene, a, b) -> Witness:
    """Witnesses of every segment [a, b] (..., 3) against every primitive of `scene`.

    Returns a `Witness` whose arrays have a trailing primitive axis (..., N); d is the
    signed distance from the segment *axis* (subtract the link capsule's radius for its
    clearance).
    """
    parts = [primitive_closest(prim, a, b) for prim in scene.primitives]
    lead = np.shape(a)[:-1]
    if not parts:
        empty = np.empty(lead + (0,))
        return Witness(empty, empty, np.empty(lead + (0, 3)), np.empty(lead + (0, 3)), empty)
    d, s, p, q, n = (np.stack(x, axis=len(lead)) for x in zip(*parts, strict=True))
    return Witness(d, s, p, q, n)


# ----- compiled path: the same closest points, one segment-primitive pair per call ------------
#
# The safety layer evaluates two to three segments against a handful of primitives twice per
# control period; on arrays that small numpy's per-call overhead dominates (the figures:
# docs/design/measurements.md). `WitnessKernel` packs a scene once and runs these scalar
# kernels (tested against the numpy functions above).

_SPHERE, _CAPSULE, _BOX = (int(k) for k in PrimitiveKind)  # the codes of `kinds`

#: numba is a declared dependency; without it `WitnessKernel` uses the numpy path.
HAVE_NUMBA = _kernel.HAVE_NUMBA

if HAVE_NUMBA:
    from .._kernel.jit import standalone_jit as _jit

    @_jit
    def _seg_point(a, b, c):
        u = b - a
        L2 = u @ u
        s = 0.0 if L2 <= 0.0 else min(max(((c - a) @ u) / L2, 0.0), 1.0)
        return s

    @_jit
    def _seg_seg(a, b, c, d):
        d1, d2, r = b - a, d - c, a - c
        A, E, F = d1 @ d1, d2 @ d2, d2 @ r
        C, B = d1 @ r, d1 @ d2
        tiny = 1e-300
        denom = A * E - B * B
        s = 0.0
        if denom > 1e-14 * max(A * E, tiny):
            s = min(max((B * F - C * E) / denom, 0.0), 1.0)
        if A <= tiny:
            s = 0.0
        t = 0.0 if E <= tiny else (B * s + F) / E
        t_c = min(max(t, 0.0), 1.0)
        if (t != t_c or E <= tiny) and A > tiny:
            s = min(max((t_c * B - C) / A, 0.0), 1.0)
        return s, t_c

    @_jit
    def _seg_box_t(pa, pb, half):
        """t of the point of [pa, pb] (box frame) closest to the box (exact, as numpy)."""
        u = pb - pa
        ts = np.empty(8)
        ts[0], ts[7] = 0.0, 1.0
        for i in range(3):
            for j, sgn in enumerate((-1.0, 1.0)):
                x = (sgn * half[i] - pa[i]) / u[i] if u[i] != 0.0 else 0.0
                if not np.isfinite(x):
                    x = 0.0
                ts[1 + 2 * i + j] = min(max(x, 0.0), 1.0)
        ts = np.sort(ts)
        best_f, best_t = np.inf, 0.0
        for k in range(7):
            lo, hi = ts[k], ts[k + 1]
            mid = 0.5 * (lo + hi)
            num, den = 0.0, 0.0
            for i in range(3):
                pm = pa[i] + mid * u[i]
                if pm < -half[i]:
                    num += (-half[i] - pa[i]) * u[i]
                    den += u[i] * u[i]
                elif pm > half[i]:
                    num += (half[i] - pa[i]) * u[i]
                    den += u[i] * u[i]
            tstar = num / den if den > 0.0 else mid
            tstar = min(max(tstar, lo), hi)
            f = 0.0
            for i in range(3):
                e = max(abs(pa[i] + tstar * u[i]) - half[i], 0.0)
                f += e * e
            if f < best_f:
                best_f, best_t = f, tstar
        return best_t

    @_jit
    def _unit_or(v, fallback):
        norm = np.sqrt(v @ v)
        if norm > _TINY:
            return v / norm, norm
        return fallback, norm

    @_jit
    def _perp(u):
        e = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        n, _ = _unit_or(np.cross(u, e), np.array([0.0, 0.0, 1.0]))
        return n

    @_jit
    def _closest_kernel(kinds, params, rotations, seg_a, seg_b, d, s, p, q, n):
        """Every segment (k) against every packed primitive (N), into the (k, N) outputs."""
        for i in range(seg_a.shape[0]):
            a, b = seg_a[i], seg_b[i]
            for j in range(kinds.shape[0]):
                P = params[j]
                if kinds[j] == _SPHERE:
                    c = P[0:3]
                    sj = _seg_point(a, b, c)
                    pj = a + sj * (b - a)
                    nj, dist = _unit_or(pj - c, _perp(b - a))
                    d[i, j], qj = dist - P[6], c + P[6] * nj
                elif kinds[j] == _CAPSULE:
                    sj, t = _seg_seg(a, b, P[0:3], P[3:6])
                    pj = a + sj * (b - a)
                    axis = P[0:3] + t * (P[3:6] - P[0:3])
                    nj, dist = _unit_or(pj - axis, _perp(b - a))
                    d[i, j], qj = dist - P[6], axis + P[6] * nj
                else:
                    c, half, R = P[0:3], P[3:6], rotations[j]
                    pa, pb = (a - c) @ R, (b - c) @ R
                    sj = _seg_box_t(pa, pb, half)
                    pl = pa + sj * (pb - pa)
                    ql = np.minimum(np.maximum(pl, -half), half)
                    pj, qj = c + R @ pl, c + R @ ql
                    nj, dist = _unit_or(pj - qj, np.zeros(3))
                    if dist <= _TINY:  # inside: out through the nearest face
                        depth = half - np.abs(pl)
                        ax = int(np.argmin(depth))
                        e = np.zeros(3)
                        e[ax] = 1.0 if pl[ax] >= 0 else -1.0
                        nj, dist = R @ e, -depth[ax]
                    d[i, j] = dist
                s[i, j] = sj
                p[i, j] = pj
                q[i, j] = qj
                n[i, j] = nj


class WitnessKernel:
    """`closest_points` of one scene for (k, 3) segments, compiled (the scene packed once).

    Args:
        scene: The primitives.
        backend: "numba", "numpy" (`closest_points`) or "auto" (the default: numba if it
            imports, else numpy).

    Raises:
        SettingError: unknown backend, or "numba" requested without numba installed.
    """

    def __init__(self, scene: Scene, backend: str = "auto"):
        self.scene = scene
        if backend is None:  # the former spelling of "auto" (issue 28)
            deprecated("backend=None", "backend='auto'")
            backend = "auto"
        self.backend = resolve_backend(backend, HAVE_NUMBA)
        N = len(scene.primitives)
        self.kinds = np.empty(N, np.int64)
        self.params = np.zeros((N, 7))
        self.rotations = np.tile(np.eye(3), (N, 1, 1))
        for j, prim in enumerate(scene.primitives):
            if isinstance(prim, Sphere):
                self.kinds[j] = _SPHERE
                self.params[j, :3], self.params[j, 6] = prim.center, prim.radius
            elif isinstance(prim, Capsule | Cylinder):  # a cylinder: its axis capsule
                cap = prim.axis_capsule if isinstance(prim, Cylinder) else prim
                self.kinds[j] = _CAPSULE
                self.params[j, :3], self.params[j, 3:6] = cap.a, cap.b
                self.params[j, 6] = cap.radius
            else:
                self.kinds[j] = _BOX
                self.params[j, :3], self.params[j, 3:6] = prim.center, 0.5 * np.asarray(prim.size)
                self.rotations[j] = prim.R

    def __call__(self, seg_a: np.ndarray, seg_b: np.ndarray) -> Witness:
        """The `Witness` of segments (k, 3) against the scene: arrays (k, N) and (k, N, 3)."""
        if self.backend == "numpy":
            return closest_points(self.scene, seg_a, seg_b)
        k, N = seg_a.shape[0], self.kinds.shape[0]
        d, s = np.empty((k, N)), np.empty((k, N))
        p, q, n = np.empty((k, N, 3)), np.empty((k, N, 3)), np.empty((k, N, 3))
        a, b = np.ascontiguousarray(seg_a, float), np.ascontiguousarray(seg_b, float)
        _closest_kernel(self.kinds, self.params, self.rotations, a, b, d, s, p, q, n)
        return Witness(d, s, p, q, n)
