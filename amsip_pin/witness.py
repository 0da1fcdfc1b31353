"""Closest points between link segments and scene primitives: the witness points and the
unit normal that the safety layer's velocity dampers need (`amsip_pin.control.safety`).

For a segment [a, b] (the axis of a link capsule) and a convex primitive, `closest_points`
returns the signed surface distance d (negative when they overlap), the segment parameter s
of the witness point p = a + s (b - a), the witness point on the primitive and the unit
normal n pointing from the primitive to the segment. Since both sets are convex, the
envelope theorem gives the distance's rate from the witness point's velocity alone:

    d' = n^T p'   (the primitive is fixed; p' = (1 - s) a' + s b')

wherever the closest points are unique. For d >= 0 the distance equals
`scene.primitive_distance` (the closed forms of `amsip_pin.scene`, kept separate so the
AMSIP path does not pay for the witnesses); inside a box the depth is that of the segment
point found, and n points out through the nearest face.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .exceptions import SceneError
from .scene import Box, Capsule, Primitive, Scene, Sphere

_TINY = 1e-12


class Witness(NamedTuple):
    """Closest points of segments and primitives, arrays over (..., n_primitives)."""

    d: np.ndarray  # (..., N) signed distance segment axis <-> primitive surface [m]
    s: np.ndarray  # (..., N) parameter in [0, 1] of the witness point on the segment
    p_segment: np.ndarray  # (..., N, 3) witness point on the segment axis [m]
    p_primitive: np.ndarray  # (..., N, 3) witness point on the primitive's surface [m]
    n: np.ndarray  # (..., N, 3) unit normal, from the primitive toward the segment


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", x, y)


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


def segment_box_closest(a, b, center, half, R) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest points of segments [a, b] (..., 3) and a solid box, in the world frame.

    The squared distance of a + t (b - a) to the box is a convex piecewise quadratic in t
    (breakpoints where a coordinate crosses a face plane); each piece's minimiser is closed
    form. Returns (t, the segment point, the box point: the segment point clamped to the box).
    """
    center, half, R = np.asarray(center, float), np.asarray(half, float), np.asarray(R, float)
    pa, pb = (a - center) @ R, (b - center) @ R  # box frame
    u = pb - pa
    with np.errstate(divide="ignore", invalid="ignore"):
        tb = np.concatenate([(-half - pa) / u, (half - pa) / u], axis=-1)
    tb = np.where(np.isfinite(tb), np.clip(tb, 0.0, 1.0), 0.0)
    edge = np.zeros(pa.shape[:-1] + (1,))
    ts = np.sort(np.concatenate([edge, tb, edge + 1.0], axis=-1), axis=-1)
    lo, hi = ts[..., :-1], ts[..., 1:]
    mid = 0.5 * (lo + hi)
    pm = pa[..., None, :] + mid[..., None] * u[..., None, :]
    below, above = pm < -half, pm > half
    bound = np.where(below, -half, np.where(above, half, 0.0))
    active = below | above
    uu = u[..., None, :]
    num = np.sum(np.where(active, (bound - pa[..., None, :]) * uu, 0.0), axis=-1)
    den = np.sum(np.where(active, uu * uu, 0.0), axis=-1)
    tstar = np.clip(np.where(den > 0, num / np.where(den > 0, den, 1.0), mid), lo, hi)
    p = pa[..., None, :] + tstar[..., None] * uu
    excess = np.maximum(np.abs(p) - half, 0.0)
    best = np.argmin(np.sum(excess * excess, axis=-1), axis=-1)
    t = np.take_along_axis(tstar, best[..., None], axis=-1)[..., 0]
    p_local = pa + t[..., None] * u
    q_local = np.clip(p_local, -half, half)
    return t, center + p_local @ R.T, center + q_local @ R.T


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
