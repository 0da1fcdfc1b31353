"""Vectorised population evaluator: AMSIP, AMSI, hand position and clearances of a whole
population of configurations, and the batched repair onto a hand target (SPEC section 4).

The GA evaluates every individual of every preview population at every control period, so
this module does it for a population `Q` of shape (P, n) in one batched computation, with no
Python loop over individuals:

    backend="numba"  one compiled kernel (numba, cache=True, fastmath=False); from
                     `parallel_min_rows` (128) rows on it may run multi-threaded (prange over
                     chunks of individuals), chosen by timing (`parallel="auto"`): on a shared
                     machine a preempted thread stalls the parallel barrier. Results are
                     identical either way;
    backend="numpy"  batched numpy: forward kinematics over (P, ...) arrays, then the core's own
                     batched `damped_pinv`, `elementary_symmetric` and `Scene.distances`.
    backend="auto"   numba if it imports, else numpy.

Both compute exactly the quantities of `amsip_pin.manipulability` and `amsip_pin.scene`
(agreement with the core and with Pinocchio to 1e-10 is tested):

    J_n^+ = J^T (J J^T + lambda^2 I)^-1,  lambda^2 = 0 if s_min >= PINV_EPS, else
            2 PINV_LAMBDA_MAX^2 (1 - u)^2 / (2 - u), u = s_min^2 / PINV_EPS^2  (`_linalg.damping`)
    M_i = J_i (I - J_n^+ J_n)                                              eq (4)
    w_i = sqrt(e_{p_i}(M_i M_i^T)),  AMSI = sum_i w_i,  AMSIP = sum_i w_i phi(d_i)

Pinocchio is the reference: the kinematic chain (parents, joint placements, joint axes, frame
placements) is read once from `robot.model`. Supported joints: 1-DOF revolute (RX, RY, RZ,
RevoluteUnaligned) and prismatic (PX, PY, PZ, PrismaticUnaligned) joints of a kinematic tree
(serial chains in practice). Anything else (unbounded revolute, spherical, free-flyer, planar,
mimic, composite, helical, universal joints) is rejected with a `RobotLoadError`. The task
space is any subset of the world axes (m <= 3).

`repair` moves each individual with up to `steps` damped-least-squares steps and stops as soon
as its hand error is below `tol`; `repair_evaluate` does both in one pass (the FK of the last
iteration is reused by the evaluation when the repair has converged). Mode 3 of the kernel is
the GA's whole generation (breeding, repair, evaluation, fitness), see `amsip_pin.ga`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ._checks import check_array, check_number
from .exceptions import RobotLoadError, SettingError, ShapeError
from .manipulability import PINV_EPS, PINV_LAMBDA_MAX, damped_pinv, elementary_symmetric
from .robot import Robot, check_robot
from .scene import Box, Capsule, Scene, Sphere

try:  # numba is a declared dependency; the numpy path keeps working without it
    import numba
    from numba import njit, prange

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False

BACKENDS = ("auto", "numba", "numpy")
#: Populations at least this large use the multi-threaded numba kernel.
PARALLEL_MIN_P = 128
#: Spacing of the GA children's random counters: child p's stream starts at
#: base + p * golden * 2^32 (mod 2^64), so streams never overlap below 2^32 draws each.
SEED_STRIDE = (0x9E3779B97F4A7C15 << 32) % 2**64
#: Hand error [m] below which the repair stops early (the step would not change q).
REPAIR_TOL = 1e-9
#: Individuals per chunk of the numpy backend (bounds its peak memory).
NUMPY_CHUNK = 4096

_REVOLUTE = {
    "JointModelRX": (1.0, 0.0, 0.0),
    "JointModelRY": (0.0, 1.0, 0.0),
    "JointModelRZ": (0.0, 0.0, 1.0),
    "JointModelRevoluteUnaligned": None,
}
_PRISMATIC = {
    "JointModelPX": (1.0, 0.0, 0.0),
    "JointModelPY": (0.0, 1.0, 0.0),
    "JointModelPZ": (0.0, 0.0, 1.0),
    "JointModelPrismaticUnaligned": None,
}
_SPHERE, _CAPSULE, _BOX = 0, 1, 2


class Evaluation(NamedTuple):
    """Batched evaluation of a population (leading axis P; dropped for a single q)."""

    amsip: np.ndarray  # (P,)   AMSIP = sum_i w_i phi(d_i)
    amsi: np.ndarray  # (P,)   AMSI = sum_i w_i
    r_hand: np.ndarray  # (P, m) [m] hand position in the task axes
    dist: np.ndarray  # (P, k) [m] clearance of each link capsule (inf without a scene)
    w: np.ndarray  # (P, k) shape index of each link point


# ----- the kinematic chain, read once from the Pinocchio model ------------------------------


@dataclass(frozen=True, eq=False)
class Chain:
    """Flat arrays describing the robot's kinematic tree and the frames the evaluator needs.

    Joint j's placement in its parent is (R_pl, t_pl); its motion about/along the unit axis a
    (joint frame) is Rot(a, q) or a q. With K = [a]_x, R_pl Rot(a, q) = A0 + sin q A1 +
    (1 - cos q) A2 with A0 = R_pl, A1 = R_pl K, A2 = R_pl K^2 (Rodrigues). `b = R_pl a` is the
    axis in the parent frame. Frame rows: 0 the hand, 1..k the link points, k+1..2k the
    segment starts, 2k+1..3k the segment ends; frames 0..k also get Jacobians.
    """

    parent: np.ndarray  # (nj,) int64, parent joint (0 = universe)
    jtype: np.ndarray  # (nj,) int64, 0 universe, 1 revolute, 2 prismatic
    idx_v: np.ndarray  # (nj,) int64, column of the joint in q and in the Jacobians
    A: np.ndarray  # (nj, 3, 3, 3) A0, A1, A2
    t_pl: np.ndarray  # (nj, 3)
    b: np.ndarray  # (nj, 3)
    frame_joint: np.ndarray  # (F,) int64
    frame_t: np.ndarray  # (F, 3) frame origin in its joint's frame
    support: np.ndarray  # (nj, nj) int64: support[j, i] = 1 if joint i moves joint j
    axes: np.ndarray  # (m,) int64 task axes
    ranks: np.ndarray  # (k,) int64 generic ranks
    radii: np.ndarray  # (k,) link capsule radii [m]
    lower: np.ndarray  # (n,)
    upper: np.ndarray  # (n,)
    ji: np.ndarray  # (nj, 3 + nj) int64: parent, kind, idx_v, support row (kernel)
    jd: np.ndarray  # (nj, 33): A0, A1, A2 (row-major), t_pl, b (kernel)


def chain_from_robot(robot: Robot) -> Chain:
    """Read the kinematic tree of `robot.model` into a `Chain`; reject unsupported joints."""
    model = robot.model
    nj = model.njoints
    parent = np.zeros(nj, np.int64)
    jtype = np.zeros(nj, np.int64)
    idx_v = np.zeros(nj, np.int64)
    A = np.zeros((nj, 3, 3, 3))
    A[0, 0] = np.eye(3)
    t_pl = np.zeros((nj, 3))
    b = np.zeros((nj, 3))
    support = np.zeros((nj, nj), np.int64)
    kernel_kind = np.zeros(nj, np.int64)
    for j in range(1, nj):
        jm = model.joints[j]
        kind = jm.shortname()
        if kind in _REVOLUTE:
            jtype[j], axis = 1, _REVOLUTE[kind]
        elif kind in _PRISMATIC:
            jtype[j], axis = 2, _PRISMATIC[kind]
        else:
            raise RobotLoadError(
                f"joint {model.names[j]!r} is a {kind}; the population evaluator supports "
                "1-DOF revolute (RX, RY, RZ, RevoluteUnaligned) and prismatic (PX, PY, PZ, "
                "PrismaticUnaligned) joints only"
            )
        if jm.nq != 1 or jm.nv != 1 or jm.idx_q != jm.idx_v:
            raise RobotLoadError(
                f"joint {model.names[j]!r}: nq = nv = 1 with idx_q = idx_v "
                "is required by the population evaluator"
            )
        a = np.asarray(jm.extract().axis if axis is None else axis, float)
        a = a / np.linalg.norm(a)
        K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        M = model.jointPlacements[j]
        R_pl = np.array(M.rotation)
        parent[j], idx_v[j] = model.parents[j], jm.idx_v
        A[j, 0], A[j, 1], A[j, 2] = R_pl, R_pl @ K, R_pl @ K @ K
        t_pl[j], b[j] = np.array(M.translation), R_pl @ a
        aligned = [c for c in range(3) if np.array_equal(a, np.eye(3)[c])]
        if jtype[j] == 2:
            kernel_kind[j] = 5
        elif aligned and np.array_equal(R_pl, np.eye(3)):
            kernel_kind[j] = 1 + aligned[0]  # rotation about x, y or z of the parent frame
        else:
            kernel_kind[j] = 4
        for i in model.supports[j]:
            if i > 0:
                support[j, i] = 1
    names = [
        robot.hand_frame,
        *robot.link_frames,
        *(s.start for s in robot.segments),
        *(s.end for s in robot.segments),
    ]
    fids = [robot.frame_id(f) for f in names]
    frame_joint = np.array([model.frames[f].parentJoint for f in fids], np.int64)
    frame_t = np.array([np.array(model.frames[f].placement.translation) for f in fids])
    ji = np.ascontiguousarray(
        np.concatenate([parent[:, None], kernel_kind[:, None], idx_v[:, None], support], axis=1)
    )
    jd = np.ascontiguousarray(np.concatenate([A.reshape(nj, 27), t_pl, b], axis=1))
    return Chain(
        ji=ji,
        jd=jd,
        parent=parent,
        jtype=jtype,
        idx_v=idx_v,
        A=np.ascontiguousarray(A),
        t_pl=t_pl,
        b=b,
        frame_joint=frame_joint,
        frame_t=frame_t,
        support=support,
        axes=np.array(robot.task_axes, np.int64),
        ranks=np.array(robot.generic_ranks, np.int64),
        radii=np.array([s.radius for s in robot.segments], float),
        lower=robot.lower.astype(float),
        upper=robot.upper.astype(float),
    )


def pack_scene(scene: Scene | None) -> tuple[np.ndarray, float]:
    """Scene primitives as (params (S, 16), rho) for the compiled kernel.

    Sphere: center, radius. Capsule: a, b, radius. Box: center, half sizes, R (row-major).
    Column 15 is the kind (0 sphere, 1 capsule, 2 box).
    """
    prims = () if scene is None else scene.primitives
    par = np.zeros((len(prims), 16))
    for s, p in enumerate(prims):
        if isinstance(p, Sphere):
            par[s, 15] = _SPHERE
            par[s, :3], par[s, 3] = p.center, p.radius
        elif isinstance(p, Capsule):
            par[s, 15] = _CAPSULE
            par[s, :3], par[s, 3:6], par[s, 6] = p.a, p.b, p.radius
        elif isinstance(p, Box):
            par[s, 15] = _BOX
            par[s, :3], par[s, 3:6] = p.center, 0.5 * np.asarray(p.size)
            par[s, 6:15] = p.R.reshape(-1)
        else:  # pragma: no cover - Scene validates its primitives
            raise SettingError("scene primitive", p, "Box, Sphere or Capsule")
    rho = 1.0 if scene is None else scene.rho
    return par, rho


# ----- numpy backend -------------------------------------------------------------------------


def _fk_numpy(ch: Chain, Q: np.ndarray, n_jac: int):
    """Batched forward kinematics: frame positions (P, F, 3) and Jacobians (P, n_jac, 3, n)."""
    P, n = Q.shape
    nj = ch.parent.shape[0]
    R = np.empty((nj, P, 3, 3))
    o = np.empty((nj, P, 3))
    z = np.zeros((nj, P, 3))
    R[0], o[0] = np.eye(3), 0.0
    for j in range(1, nj):
        p = ch.parent[j]
        qj = Q[:, ch.idx_v[j]]
        if ch.jtype[j] == 1:
            loc = (
                ch.A[j, 0]
                + np.sin(qj)[:, None, None] * ch.A[j, 1]
                + (1.0 - np.cos(qj))[:, None, None] * ch.A[j, 2]
            )
            R[j] = R[p] @ loc
            o[j] = o[p] + R[p] @ ch.t_pl[j]
        else:
            R[j] = R[p] @ ch.A[j, 0]
            o[j] = o[p] + np.einsum(
                "pab,pb->pa", R[p], ch.t_pl[j][None, :] + ch.b[j][None, :] * qj[:, None]
            )
        z[j] = R[p] @ ch.b[j]
    pf = o[ch.frame_joint] + np.einsum("fpab,fb->fpa", R[ch.frame_joint], ch.frame_t)
    pf = np.swapaxes(pf, 0, 1)  # (P, F, 3)
    J = np.zeros((P, n_jac, 3, n))
    for f in range(n_jac):
        jf = ch.frame_joint[f]
        for j in range(1, nj):
            if ch.support[jf, j]:
                c = ch.idx_v[j]
                if ch.jtype[j] == 1:
                    J[:, f, :, c] = np.cross(z[j], pf[:, f] - o[j])
                else:
                    J[:, f, :, c] = z[j]
    return pf, J


def _evaluate_numpy(ch: Chain, scene: Scene | None, Q: np.ndarray) -> tuple:
    k = ch.ranks.shape[0]
    pf, J = _fk_numpy(ch, Q, 1 + k)
    J = J[:, :, ch.axes, :]  # (P, 1 + k, m, n)
    J_hand, J_links = J[:, 0], J[:, 1:]
    N = np.eye(Q.shape[1]) - damped_pinv(J_hand) @ J_hand
    M = J_links @ N[:, None]
    G = M @ np.swapaxes(M, -1, -2)
    w = np.zeros((Q.shape[0], k))
    for i, p in enumerate(ch.ranks):
        if p > 0:
            w[:, i] = np.sqrt(elementary_symmetric(G[:, i], int(p)))
    amsi = w.sum(axis=-1)
    if scene is None or not scene.primitives:
        dist = np.full((Q.shape[0], k), np.inf)
        amsip = amsi.copy()
    else:
        dist = scene.distances(pf[:, 1 + k : 1 + 2 * k], pf[:, 1 + 2 * k :], ch.radii)
        amsip = (w * scene.potential(dist)).sum(axis=-1)
    return amsip, amsi, pf[:, 0][:, ch.axes], dist, w


def _repair_numpy(
    ch: Chain, Q: np.ndarray, targets: np.ndarray, steps: int, tol: float
) -> np.ndarray:
    Q = Q.copy()
    active = np.arange(Q.shape[0])
    for _ in range(steps):
        pf, J = _fk_numpy(ch, Q[active], 1)
        J_hand = J[:, 0][:, ch.axes]
        e = targets[active] - pf[:, 0][:, ch.axes]
        move = np.einsum("ij,ij->i", e, e) > tol * tol
        active, J_hand, e = active[move], J_hand[move], e[move]
        if active.size == 0:
            break
        Q[active] = np.clip(
            Q[active] + np.einsum("pnm,pm->pn", damped_pinv(J_hand), e), ch.lower, ch.upper
        )
    return Q


# ----- numba backend -------------------------------------------------------------------------

if HAVE_NUMBA:
    _jit = njit(cache=True, fastmath=False, error_model="numpy", nogil=True)

    @_jit
    def _gram(A, G):
        """G = A A^T for an m x n matrix A, into the preallocated m x m G."""
        m, n = A.shape
        for a in range(m):
            for c in range(a + 1):
                acc = 0.0
                for d in range(n):
                    acc += A[a, d] * A[c, d]
                G[a, c] = acc
                G[c, a] = acc

    @_jit
    def _pinv_factor(J, eps, lmax, G, L):
        """Cholesky factor L of G_reg = J J^T + lambda^2 I with the core's damping rule.

        lambda^2 needs the smallest eigenvalue s^2 of G = J J^T only when it may be below
        eps^2: for m = 3, s^2 >= e3 / e2 (e_p elementary symmetric), refined when needed by
        Newton on the characteristic polynomial from the left (increasing and concave there,
        so the iterates rise monotonically to the root).
        """
        m = J.shape[0]
        _gram(J, G)
        if m == 1:
            s2 = G[0, 0]
        elif m == 2:
            tr = G[0, 0] + G[1, 1]
            det = G[0, 0] * G[1, 1] - G[0, 1] * G[0, 1]
            lmx = 0.5 * (tr + np.sqrt((G[0, 0] - G[1, 1]) ** 2 + 4.0 * G[0, 1] ** 2))
            s2 = det / lmx if lmx > 0.0 else 0.0
        else:
            e1 = G[0, 0] + G[1, 1] + G[2, 2]
            e2 = (
                G[0, 0] * G[1, 1]
                - G[0, 1] * G[0, 1]
                + G[0, 0] * G[2, 2]
                - G[0, 2] * G[0, 2]
                + G[1, 1] * G[2, 2]
                - G[1, 2] * G[1, 2]
            )
            e3 = (
                G[0, 0] * (G[1, 1] * G[2, 2] - G[1, 2] * G[1, 2])
                - G[0, 1] * (G[0, 1] * G[2, 2] - G[1, 2] * G[0, 2])
                + G[0, 2] * (G[0, 1] * G[1, 2] - G[1, 1] * G[0, 2])
            )
            x = e3 / e2 if e2 > 0.0 else 0.0
            if x < eps * eps:
                if x < 0.0:
                    x = 0.0
                for _ in range(100):
                    fx = ((x - e1) * x + e2) * x - e3
                    dfx = (3.0 * x - 2.0 * e1) * x + e2
                    if dfx <= 0.0:
                        break
                    dx = -fx / dfx
                    x += dx
                    if abs(dx) <= 1e-17 + 1e-15 * abs(x):
                        break
            s2 = x
        if s2 < 0.0:
            s2 = 0.0
        u = s2 / (eps * eps)  # the schedule of _linalg.damping
        lam2 = 2.0 * lmax * lmax * (1.0 - u) ** 2 / (2.0 - u) if u < 1.0 else 0.0
        for a in range(m):
            for c in range(a + 1):
                acc = G[a, c] + (lam2 if a == c else 0.0)
                for d in range(c):
                    acc -= L[a, d] * L[c, d]
                if a == c:
                    L[a, a] = np.sqrt(acc) if acc > 0.0 else 1e-300
                else:
                    L[a, c] = acc / L[c, c]

    @_jit
    def _chol_solve(L, x):
        """x <- G_reg^-1 x in place (L L^T = G_reg)."""
        m = L.shape[0]
        for a in range(m):
            acc = x[a]
            for d in range(a):
                acc -= L[a, d] * x[d]
            x[a] = acc / L[a, a]
        for a in range(m - 1, -1, -1):
            acc = x[a]
            for d in range(a + 1, m):
                acc -= L[d, a] * x[d]
            x[a] = acc / L[a, a]

    @_jit
    def _elem_sym(G, p):
        """e_p of the eigenvalues of a symmetric m x m matrix (m <= 3), clipped at 0."""
        m = G.shape[0]
        if p == 1:
            e = 0.0
            for a in range(m):
                e += G[a, a]
        elif p == 2 and m == 2:
            e = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
        elif p == 2:
            e = (
                G[0, 0] * G[1, 1]
                - G[0, 1] * G[1, 0]
                + G[0, 0] * G[2, 2]
                - G[0, 2] * G[2, 0]
                + G[1, 1] * G[2, 2]
                - G[1, 2] * G[2, 1]
            )
        else:
            e = (
                G[0, 0] * (G[1, 1] * G[2, 2] - G[1, 2] * G[2, 1])
                - G[0, 1] * (G[1, 0] * G[2, 2] - G[1, 2] * G[2, 0])
                + G[0, 2] * (G[1, 0] * G[2, 1] - G[1, 1] * G[2, 0])
            )
        return e if e > 0.0 else 0.0

    @_jit
    def _seg_point(a0, a1, a2, b0, b1, b2, p0, p1, p2):
        """Distance segment [a, b] - point p (scene.segment_point_distance)."""
        u0, u1, u2 = b0 - a0, b1 - a1, b2 - a2
        L2 = u0 * u0 + u1 * u1 + u2 * u2
        t = ((p0 - a0) * u0 + (p1 - a1) * u1 + (p2 - a2) * u2) / (L2 if L2 > 0.0 else 1.0)
        t = min(max(t, 0.0), 1.0)
        d0, d1, d2 = a0 + t * u0 - p0, a1 + t * u1 - p1, a2 + t * u2 - p2
        return np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)

    @_jit
    def _seg_seg(a0, a1, a2, b0, b1, b2, c0, c1, c2, e0, e1, e2):
        """Distance segment-segment: Ericson 5.1.9, the case analysis of
        scene.segment_segment_distance."""
        d10, d11, d12 = b0 - a0, b1 - a1, b2 - a2
        d20, d21, d22 = e0 - c0, e1 - c1, e2 - c2
        r0, r1, r2 = a0 - c0, a1 - c1, a2 - c2
        A = d10 * d10 + d11 * d11 + d12 * d12
        E = d20 * d20 + d21 * d21 + d22 * d22
        F = d20 * r0 + d21 * r1 + d22 * r2
        C = d10 * r0 + d11 * r1 + d12 * r2
        B = d10 * d20 + d11 * d21 + d12 * d22
        tiny = 1e-300
        denom = A * E - B * B
        if denom > 1e-14 * max(A * E, tiny):
            s = min(max((B * F - C * E) / (denom if denom > 0.0 else 1.0), 0.0), 1.0)
        else:
            s = 0.0
        if A <= tiny:
            s = 0.0
        t = 0.0 if E <= tiny else (B * s + F) / E
        t_c = min(max(t, 0.0), 1.0)
        if (t != t_c or E <= tiny) and A > tiny:  # E = 0: a point; s from the projection
            s = min(max((t_c * B - C) / A, 0.0), 1.0)
        t = t_c
        x0 = a0 + s * d10 - (c0 + t * d20)
        x1 = a1 + s * d11 - (c1 + t * d21)
        x2 = a2 + s * d12 - (c2 + t * d22)
        return np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)

    @_jit
    def _seg_box(a0, a1, a2, b0, b1, b2, par, ts):
        """Distance segment-solid box: the piecewise-quadratic algorithm of
        scene.segment_box_distance. `ts` is a work array of 14."""
        for i in range(3):  # ts[8 + i] = pa = R^T (a - c), ts[11 + i] = u = R^T (b - a)
            ra = (
                (a0 - par[0]) * par[6 + i]
                + (a1 - par[1]) * par[9 + i]
                + (a2 - par[2]) * par[12 + i]
            )
            rb = (
                (b0 - par[0]) * par[6 + i]
                + (b1 - par[1]) * par[9 + i]
                + (b2 - par[2]) * par[12 + i]
            )
            ts[8 + i] = ra
            ts[11 + i] = rb - ra
        ts[0] = 0.0
        ts[7] = 1.0
        for i in range(3):
            h = par[3 + i]
            lo_t = (-h - ts[8 + i]) / ts[11 + i]
            hi_t = (h - ts[8 + i]) / ts[11 + i]
            ts[1 + i] = min(max(lo_t, 0.0), 1.0) if np.isfinite(lo_t) else 0.0
            ts[4 + i] = min(max(hi_t, 0.0), 1.0) if np.isfinite(hi_t) else 0.0
        for i in range(1, 8):  # insertion sort of the 8 breakpoints
            v = ts[i]
            j = i - 1
            while j >= 0 and ts[j] > v:
                ts[j + 1] = ts[j]
                j -= 1
            ts[j + 1] = v
        best = np.inf
        for piece in range(7):
            lo = ts[piece]
            hi = ts[piece + 1]
            if hi <= lo:  # empty piece: its point is covered by a neighbouring piece
                continue
            mid = 0.5 * (lo + hi)
            num = 0.0
            den = 0.0
            for i in range(3):
                h = par[3 + i]
                pa = ts[8 + i]
                u = ts[11 + i]
                pm = pa + mid * u
                if pm < -h:
                    num += (-h - pa) * u
                    den += u * u
                elif pm > h:
                    num += (h - pa) * u
                    den += u * u
            tstar = num / den if den > 0.0 else mid
            tstar = min(max(tstar, lo), hi)
            sq = 0.0
            for i in range(3):
                ex = abs(ts[8 + i] + tstar * ts[11 + i]) - par[3 + i]
                if ex > 0.0:
                    sq += ex * ex
            if sq < best:
                best = sq
        return np.sqrt(best)

    @_jit
    def _u01(seed, k):
        """k-th uniform in [0, 1) of the stream `seed`: splitmix64(seed + (k + 1) golden)."""
        z = seed + np.uint64(k + 1) * np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
        return np.float64(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)

    @_jit
    def _frame_jacobian(f, jf, ji, o, z, pf, axes, Jt):
        """Task-axes position Jacobian of frame row f (parent joint jf), LOCAL_WORLD_ALIGNED:
        column of joint j = z_j x (p_f - o_j) (revolute) or z_j (prismatic), 0 off-support."""
        nj = ji.shape[0]
        m = axes.shape[0]
        for j in range(1, nj):
            cidx = ji[j, 2]
            if ji[jf, 3 + j] == 0:
                for r in range(m):
                    Jt[r, cidx] = 0.0
            elif ji[j, 1] == 5:
                for r in range(m):
                    Jt[r, cidx] = z[j, axes[r]]
            else:
                dx = pf[f, 0] - o[j, 0]
                dy = pf[f, 1] - o[j, 1]
                dz = pf[f, 2] - o[j, 2]
                for r in range(m):
                    ax = axes[r]
                    if ax == 0:
                        Jt[r, cidx] = z[j, 1] * dz - z[j, 2] * dy
                    elif ax == 1:
                        Jt[r, cidx] = z[j, 2] * dx - z[j, 0] * dz
                    else:
                        Jt[r, cidx] = z[j, 0] * dy - z[j, 1] * dx

    @_jit
    def _range(
        lo_i,
        hi_i,
        mode,
        Q,
        P_pop,
        fit_old,
        seeds,
        ga_i,
        ga_f,
        Qout,
        targets,
        steps,
        tol,
        lower,
        upper,
        eps,
        lmax,
        ji,
        jd,
        fr,
        ft,
        axes,
        ranks,
        radii,
        par,
        rho,
        eps_fit,
        out_amsip,
        out_amsi,
        out_r,
        out_dist,
        out_w,
        out_fit,
        out_err,
    ):
        """Process individuals lo_i..hi_i-1 (rows of Q, or of the GA's flattened populations).

        mode 0: evaluate Q;  1: repair Q;  2: repair then evaluate Q;
        mode 3: the GA: breed child p from population p // P_pop of Q (fitness fit_old,
                random streams from seeds[0], see `_u01`; the first ga_i[0] children of
                each population are its best individuals), repair, evaluate, fitness.
        """
        nj = ji.shape[0]
        n = Q.shape[1]
        m = axes.shape[0]
        k = ranks.shape[0]
        nf = fr.shape[0]
        n_prims = par.shape[0]
        R = np.empty((nj, 3, 3))
        o = np.empty((nj, 3))
        z = np.empty((nj, 3))
        pf = np.empty((nf, 3))
        J = np.zeros((m, n))
        Jl = np.zeros((m, n))
        G = np.empty((m, m))
        L = np.zeros((m, m))
        Gi = np.empty((m, m))
        C = np.empty((m, m))
        Mi = np.empty((m, n))
        x = np.empty(m)
        ts = np.empty(14)
        q = np.empty(n)
        sn = np.empty(n)
        cn = np.empty(n)
        for a in range(3):
            for c in range(3):
                R[0, a, c] = 1.0 if a == c else 0.0
            o[0, a] = 0.0
            z[0, a] = 0.0
        do_eval = mode != 1
        n_steps = 0 if mode == 0 else steps
        for p in range(lo_i, hi_i):
            # ---- the individual: a row of Q, or (GA) an elite or a bred child ------------
            if mode == 3:
                pop = p // P_pop
                i = p - pop * P_pop
                base = pop * P_pop
                sp = seeds[0] + np.uint64(p) * np.uint64(SEED_STRIDE)  # this child's stream
                n_elite = ga_i[0]
                if i < n_elite:  # the i-th best of the population (ties: lowest index)
                    f_prev = np.inf
                    j_prev = -1
                    for _ in range(i + 1):
                        bj = -1
                        for j in range(P_pop):
                            fj = fit_old[base + j]
                            if (fj < f_prev or (fj == f_prev and j > j_prev)) and (
                                bj < 0 or fj > fit_old[base + bj]
                            ):
                                bj = j
                        f_prev = fit_old[base + bj]
                        j_prev = bj
                    for c in range(n):
                        q[c] = Q[base + j_prev, c]
                elif i >= P_pop - ga_i[2]:  # random immigrant, uniform within the limits
                    off = 2 * ga_i[1] + 1 + 4 * n
                    for c in range(n):
                        q[c] = lower[c] + _u01(sp, off + c) * (upper[c] - lower[c])
                else:
                    tsize = ga_i[1]
                    par_ids = (0, 0)
                    for side in range(2):
                        best = -1
                        for t in range(tsize):
                            cand = int(_u01(sp, side * tsize + t) * P_pop)
                            if cand >= P_pop:
                                cand = P_pop - 1
                            if best < 0 or fit_old[base + cand] > fit_old[base + best]:
                                best = cand
                        if side == 0:
                            par_ids = (best, 0)
                        else:
                            par_ids = (par_ids[0], best)
                    ia = base + par_ids[0]
                    ib = base + par_ids[1]
                    cross = _u01(sp, 2 * tsize) < ga_f[0]
                    alpha = ga_f[1]
                    off = 2 * tsize + 1
                    for c in range(n):
                        qa = Q[ia, c]
                        v = qa
                        if cross:  # blend crossover BLX-alpha
                            v = qa + (-alpha + (1.0 + 2.0 * alpha) * _u01(sp, off + c)) * (
                                Q[ib, c] - qa
                            )
                        if _u01(sp, off + n + c) < ga_f[2]:  # Gaussian mutation
                            ua = _u01(sp, off + 2 * n + 2 * c)
                            ub = _u01(sp, off + 2 * n + 2 * c + 1)
                            v += (
                                ga_f[3]
                                * np.sqrt(-2.0 * np.log(1.0 - ua))
                                * np.cos(2.0 * np.pi * ub)
                            )
                        q[c] = min(max(v, lower[c]), upper[c])
                tgt = pop
            else:
                for c in range(n):
                    q[c] = Q[p, c]
                tgt = p
            # ---- repair steps, then the evaluation: one FK pass each ----------------------
            # The FK of the last repair iteration is reused by the evaluation when the hand
            # error is already <= tol (then the step would not change q anyway).
            for c in range(n):
                sn[c] = np.sin(q[c])
                cn[c] = np.cos(q[c])
            for it in range(n_steps + 1):
                if it == n_steps and not do_eval:
                    break
                for j in range(1, nj):  # forward kinematics of the joints
                    pj = ji[j, 0]
                    kind = ji[j, 1]
                    qj = q[ji[j, 2]]
                    for a in range(3):
                        r0 = R[pj, a, 0]
                        r1 = R[pj, a, 1]
                        r2 = R[pj, a, 2]
                        o[j, a] = o[pj, a] + (r0 * jd[j, 27] + r1 * jd[j, 28] + r2 * jd[j, 29])
                        z[j, a] = r0 * jd[j, 30] + r1 * jd[j, 31] + r2 * jd[j, 32]
                    if kind == 5:  # prismatic
                        for a in range(3):
                            o[j, a] += z[j, a] * qj
                            for c in range(3):
                                R[j, a, c] = (
                                    R[pj, a, 0] * jd[j, c]
                                    + R[pj, a, 1] * jd[j, 3 + c]
                                    + R[pj, a, 2] * jd[j, 6 + c]
                                )
                        continue
                    s = sn[ji[j, 2]]
                    cs = cn[ji[j, 2]]
                    if kind == 3:  # identity placement rotation, axis z
                        for a in range(3):
                            r0 = R[pj, a, 0]
                            r1 = R[pj, a, 1]
                            R[j, a, 0] = cs * r0 + s * r1
                            R[j, a, 1] = cs * r1 - s * r0
                            R[j, a, 2] = R[pj, a, 2]
                    elif kind == 2:  # axis y
                        for a in range(3):
                            r0 = R[pj, a, 0]
                            r2 = R[pj, a, 2]
                            R[j, a, 0] = cs * r0 - s * r2
                            R[j, a, 1] = R[pj, a, 1]
                            R[j, a, 2] = s * r0 + cs * r2
                    elif kind == 1:  # axis x
                        for a in range(3):
                            r1 = R[pj, a, 1]
                            r2 = R[pj, a, 2]
                            R[j, a, 0] = R[pj, a, 0]
                            R[j, a, 1] = cs * r1 + s * r2
                            R[j, a, 2] = cs * r2 - s * r1
                    else:  # R_pl Rot(a, q) = A0 + sin q A1 + (1 - cos q) A2
                        cm = 1.0 - cs
                        for c in range(3):
                            l0 = jd[j, c] + s * jd[j, 9 + c] + cm * jd[j, 18 + c]
                            l1 = jd[j, 3 + c] + s * jd[j, 12 + c] + cm * jd[j, 21 + c]
                            l2 = jd[j, 6 + c] + s * jd[j, 15 + c] + cm * jd[j, 24 + c]
                            for a in range(3):
                                R[j, a, c] = R[pj, a, 0] * l0 + R[pj, a, 1] * l1 + R[pj, a, 2] * l2
                # hand position, its error and its Jacobian
                jf = fr[0]
                for a in range(3):
                    pf[0, a] = o[jf, a] + (
                        R[jf, a, 0] * ft[0, 0] + R[jf, a, 1] * ft[0, 1] + R[jf, a, 2] * ft[0, 2]
                    )
                _frame_jacobian(0, jf, ji, o, z, pf, axes, J)
                _pinv_factor(J, eps, lmax, G, L)
                e2 = 0.0
                if it < n_steps:
                    for r in range(m):
                        x[r] = targets[tgt, r] - pf[0, axes[r]]
                        e2 += x[r] * x[r]
                    if e2 <= tol * tol:
                        if not do_eval:
                            break
                    else:  # damped-least-squares step q <- q + J^+ (r_d - r(q))
                        _chol_solve(L, x)
                        for c in range(n):
                            acc = 0.0
                            for r in range(m):
                                acc += J[r, c] * x[r]
                            v = min(max(q[c] + acc, lower[c]), upper[c])
                            dq = v - q[c]
                            q[c] = v
                            if abs(dq) < 0.05:  # sin/cos by the addition theorem (Taylor)
                                d2 = dq * dq
                                sd = dq * (
                                    1.0
                                    - d2
                                    / 6.0
                                    * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (1.0 - d2 / 72.0)))
                                )
                                cd = 1.0 - d2 / 2.0 * (
                                    1.0
                                    - d2
                                    / 12.0
                                    * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0 * (1.0 - d2 / 90.0)))
                                )
                                s0 = sn[c]
                                sn[c] = s0 * cd + cn[c] * sd
                                cn[c] = cn[c] * cd - s0 * sd
                            else:
                                sn[c] = np.sin(v)
                                cn[c] = np.cos(v)
                        continue
                # ---- evaluation at q: the other frames and the link Jacobians --------------
                for f in range(1, nf):
                    jf = fr[f]
                    for a in range(3):
                        pf[f, a] = o[jf, a] + (
                            R[jf, a, 0] * ft[f, 0] + R[jf, a, 1] * ft[f, 1] + R[jf, a, 2] * ft[f, 2]
                        )
                for i in range(k):
                    if ranks[i] == 0:
                        out_w[p, i] = 0.0
                        continue
                    _frame_jacobian(1 + i, fr[1 + i], ji, o, z, pf, axes, Jl)
                    # M_i = J_i - (J_i J^T) G_reg^-1 J ; Gram M_i M_i^T ; w_i
                    for a in range(m):
                        for c in range(m):
                            acc = 0.0
                            for d in range(n):
                                acc += Jl[a, d] * J[c, d]
                            x[c] = acc
                        _chol_solve(L, x)
                        for c in range(m):
                            C[a, c] = x[c]
                    for a in range(m):
                        for d in range(n):
                            acc = Jl[a, d]
                            for c in range(m):
                                acc -= C[a, c] * J[c, d]
                            Mi[a, d] = acc
                    _gram(Mi, Gi)
                    out_w[p, i] = np.sqrt(_elem_sym(Gi, ranks[i]))
                break
            if mode != 0:
                for c in range(n):
                    Qout[p, c] = q[c]
            if not do_eval:
                continue
            # ---- AMSI, clearances, AMSIP (and the GA's fitness) ------------------------------
            for r in range(m):
                out_r[p, r] = pf[0, axes[r]]
            amsi = 0.0
            amsip = 0.0
            for i in range(k):
                wi = out_w[p, i] if ranks[i] > 0 else 0.0
                out_w[p, i] = wi
                amsi += wi
                a0, a1, a2 = pf[1 + k + i, 0], pf[1 + k + i, 1], pf[1 + k + i, 2]
                b0, b1, b2 = pf[1 + 2 * k + i, 0], pf[1 + 2 * k + i, 1], pf[1 + 2 * k + i, 2]
                dmin = np.inf
                for s_ in range(n_prims):
                    kind = par[s_, 15]
                    if kind == 0.0:
                        d = (
                            _seg_point(a0, a1, a2, b0, b1, b2, par[s_, 0], par[s_, 1], par[s_, 2])
                            - par[s_, 3]
                        )
                        d = max(d, 0.0)
                    elif kind == 1.0:
                        d = (
                            _seg_seg(
                                a0,
                                a1,
                                a2,
                                b0,
                                b1,
                                b2,
                                par[s_, 0],
                                par[s_, 1],
                                par[s_, 2],
                                par[s_, 3],
                                par[s_, 4],
                                par[s_, 5],
                            )
                            - par[s_, 6]
                        )
                        d = max(d, 0.0)
                    else:
                        d = _seg_box(a0, a1, a2, b0, b1, b2, par[s_], ts)
                    if d < dmin:
                        dmin = d
                dmin = max(dmin - radii[i], 0.0)
                out_dist[p, i] = dmin
                amsip += wi * (1.0 - np.exp(-((dmin / rho) ** 2)))
            out_amsip[p] = amsip
            out_amsi[p] = amsi
            if mode == 3:
                e2 = 0.0
                for r in range(m):
                    e = targets[tgt, r] - out_r[p, r]
                    e2 += e * e
                out_err[p] = np.sqrt(e2)
                out_fit[p] = amsip * np.exp(-e2 / (eps_fit * eps_fit))

    @njit(cache=True, fastmath=False, error_model="numpy", parallel=True)
    def _range_parallel(
        n_chunks,
        mode,
        Q,
        P_pop,
        fit_old,
        seeds,
        ga_i,
        ga_f,
        Qout,
        targets,
        steps,
        tol,
        lower,
        upper,
        eps,
        lmax,
        ji,
        jd,
        fr,
        ft,
        axes,
        ranks,
        radii,
        par,
        rho,
        eps_fit,
        out_amsip,
        out_amsi,
        out_r,
        out_dist,
        out_w,
        out_fit,
        out_err,
    ):
        n_rows = Qout.shape[0] if mode != 0 else Q.shape[0]
        for c in prange(n_chunks):
            _range(
                c * n_rows // n_chunks,
                (c + 1) * n_rows // n_chunks,
                mode,
                Q,
                P_pop,
                fit_old,
                seeds,
                ga_i,
                ga_f,
                Qout,
                targets,
                steps,
                tol,
                lower,
                upper,
                eps,
                lmax,
                ji,
                jd,
                fr,
                ft,
                axes,
                ranks,
                radii,
                par,
                rho,
                eps_fit,
                out_amsip,
                out_amsi,
                out_r,
                out_dist,
                out_w,
                out_fit,
                out_err,
            )


# ----- public class ----------------------------------------------------------------------------


class PopulationEvaluator:
    """Batched AMSIP / AMSI / hand position / clearances of a population, and its repair.

    Args:
        robot: The robot (its Pinocchio model gives the kinematic chain).
        scene: The scene for AMSIP's distances; None (or an empty scene) gives AMSIP = AMSI.
        backend: "numba" (compiled kernel), "numpy" (batched numpy) or "auto" (numba if
            available).
        parallel: numba backend: "auto" (multi-threaded for >= `parallel_min_rows` rows when
            timing says it is faster), True or False.

    Raises:
        SettingError: unknown backend, or "numba" requested without numba installed.
        RobotLoadError: the model has a joint other than 1-DOF revolute/prismatic.
    """

    def __init__(
        self, robot: Robot, scene: Scene | None = None, backend: str = "auto", parallel="auto"
    ):
        if parallel not in ("auto", True, False):
            raise SettingError("parallel", parallel, '"auto", True or False')
        if backend not in BACKENDS:
            raise SettingError("backend", backend, " | ".join(BACKENDS))
        if backend == "numba" and not HAVE_NUMBA:
            raise SettingError("backend", backend, "numpy (numba is not installed)")
        if scene is not None and not isinstance(scene, Scene):
            raise SettingError("scene", scene, "an amsip_pin.Scene or None")
        self.robot = check_robot(robot)
        self.scene = scene if scene is not None and scene.primitives else None
        self.backend = ("numba" if HAVE_NUMBA else "numpy") if backend == "auto" else backend
        self.chain = chain_from_robot(robot)
        self._par, self._rho = pack_scene(self.scene)
        self.n_threads = numba.get_num_threads() if HAVE_NUMBA else 1
        #: Populations (rows) at least this large may use the multi-threaded kernel.
        self.parallel_min_rows = PARALLEL_MIN_P
        #: "auto" (by timing), True or False: use the multi-threaded kernel.
        self.parallel = parallel
        self._timings: dict = {}
        self._calls = 0

    @property
    def m(self) -> int:
        return self.robot.m

    # ----- input checking ---------------------------------------------------------------------
    def _check_targets(self, targets, P: int) -> np.ndarray:
        m = self.robot.m
        t = check_array(
            "targets", targets, None, f"({m},) or ({P}, {m}) hand positions [m]", finite=False
        )
        if t.shape == (m,):
            t = np.broadcast_to(t, (P, m))
        elif t.shape != (P, m):
            raise ShapeError("targets", f"({m},) or ({P}, {m})", t.shape)
        if not np.all(np.isfinite(t)):
            raise SettingError("targets", "non-finite values", "finite hand positions [m]")
        return np.ascontiguousarray(t)

    # ----- the kernels --------------------------------------------------------------------------
    def kernel(
        self, mode: int, Q, targets=None, steps: int = 0, ga=None, eps_fit=1.0, tol: float = 0.0
    ):
        """Run the compiled kernel (modes of `_range`); returns (Qout, outputs tuple).

        `ga` = (P_pop, fit_old (rows,), base seed (1,) uint64,
        ga_i int64 [n_elite, tournament, n_immigrants], ga_f [crossover_rate, blend_alpha,
        mutation_rate, mutation_std]) for mode 3.
        """
        ch = self.chain
        rows, n = Q.shape
        k, m = ch.ranks.shape[0], ch.axes.shape[0]
        ev_rows = rows if mode != 1 else 0
        Qout = np.empty((rows, n)) if mode != 0 else np.empty((0, n))
        out = (
            np.empty(ev_rows),
            np.empty(ev_rows),
            np.empty((ev_rows, m)),
            np.empty((ev_rows, k)),
            np.empty((ev_rows, k)),
        )
        fit_rows = rows if mode == 3 else 0
        out_ga = (np.empty(fit_rows), np.empty(fit_rows))
        if targets is None:
            targets = np.empty((0, m))
        if ga is None:
            ga = (1, np.empty(0), np.empty(0, np.uint64), np.zeros(3, np.int64), np.zeros(4))
        args = (
            mode,
            Q,
            *ga,
            Qout,
            targets,
            steps,
            float(tol),
            ch.lower,
            ch.upper,
            PINV_EPS,
            PINV_LAMBDA_MAX,
            ch.ji,
            ch.jd,
            ch.frame_joint,
            ch.frame_t,
            ch.axes,
            ch.ranks,
            ch.radii,
            self._par,
            self._rho,
            float(eps_fit),
            *out,
            *out_ga,
        )
        parallel = self._choose_parallel(mode, rows)
        t0 = time.perf_counter()
        if parallel:
            _range_parallel(2 * self.n_threads, *args)
        else:
            _range(0, rows, *args)
        if self.parallel == "auto" and rows >= self.parallel_min_rows:
            key = (mode, rows, parallel)
            dt = time.perf_counter() - t0
            old = self._timings.get(key)
            # quick to believe an improvement, slow to believe one slow call (OS preemption)
            self._timings[key] = dt if old is None or dt < old else 0.7 * old + 0.3 * dt
        return Qout, out + out_ga

    def _choose_parallel(self, mode: int, rows: int) -> bool:
        """Serial or multi-threaded kernel (results are identical either way).

        Below `parallel_min_rows` rows: serial. `parallel=True/False` forces the choice.
        "auto": the faster of the two by their recent timings for this (mode, rows), trying
        the other one every 32nd call, since on a shared machine a thread that the OS
        preempts stalls the parallel kernel's barrier.
        """
        if self.n_threads < 2 or rows < self.parallel_min_rows or self.parallel is False:
            return False
        if self.parallel is True:
            return True
        self._calls += 1
        t_par = self._timings.get((mode, rows, True))
        t_ser = self._timings.get((mode, rows, False))
        if t_par is None:
            return True
        if t_ser is None:
            return False
        best = t_par <= t_ser
        return (not best) if self._calls % 32 == 0 else best

    # ----- public API ---------------------------------------------------------------------------
    def evaluate(self, Q) -> Evaluation:
        """AMSIP, AMSI, hand position (task axes), clearances and shape indices of `Q`.

        Args:
            Q: Joint angles [rad], shape (P, n) (or (n,): the fields lose their P axis).

        Returns:
            `Evaluation(amsip (P,), amsi (P,), r_hand (P, m) [m], dist (P, k) [m], w (P, k))`.
        """
        Q, single = self.robot.check_q(Q)
        Q = np.ascontiguousarray(Q)
        if self.backend == "numba":
            _, out = self.kernel(0, Q)
            out = out[:5]
        else:
            parts = [
                _evaluate_numpy(self.chain, self.scene, Q[s : s + NUMPY_CHUNK])
                for s in range(0, Q.shape[0], NUMPY_CHUNK)
            ]
            out = tuple(np.concatenate(f) for f in zip(*parts, strict=True))
        ev = Evaluation(*out)
        return Evaluation(*(f[0] for f in ev)) if single else ev

    def repair(self, Q, targets, steps: int = 3, tol: float = REPAIR_TOL) -> np.ndarray:
        """Move every individual toward its hand target: up to `steps` damped-least-squares
        steps

            q <- clip(q + J_n^+(q) (r_d - r(q)), lower, upper)

        with the core's damped pseudo-inverse (exactly Moore-Penrose away from singularities).
        An individual stops as soon as its hand error |r_d - r(q)| <= `tol` [m].

        Args:
            Q: Joint angles [rad], shape (P, n) (or (n,)).
            targets: Hand targets r_d [m] in the task axes, shape (m,) or (P, m).
            steps: Maximum number of steps (>= 0).
            tol: Hand error [m] at which an individual stops (default 1e-9 m).

        Returns:
            The repaired configurations, same shape as `Q` (a new array).
        """
        Q, single = self.robot.check_q(Q)
        steps = self._check_steps(steps)
        tol = check_number("tol", tol, lo=0.0)
        T = self._check_targets(targets, Q.shape[0])
        Q = np.ascontiguousarray(Q)
        if steps == 0:
            out = Q.copy()
        elif self.backend == "numba":
            out, _ = self.kernel(1, Q, T, steps, tol=tol)
        else:
            out = _repair_numpy(self.chain, Q, T, steps, tol)
        return out[0] if single else out

    def repair_evaluate(
        self, Q, targets, steps: int = 3, tol: float = REPAIR_TOL
    ) -> tuple[np.ndarray, Evaluation]:
        """`repair` then `evaluate` of the repaired population in one pass (used by the GA).

        Returns:
            (Q_repaired (P, n), Evaluation of Q_repaired).
        """
        Q, single = self.robot.check_q(Q)
        steps = self._check_steps(steps)
        tol = check_number("tol", tol, lo=0.0)
        T = self._check_targets(targets, Q.shape[0])
        Q = np.ascontiguousarray(Q)
        if self.backend == "numba":
            Qr, out = self.kernel(2, Q, T, steps, tol=tol)
            ev = Evaluation(*out[:5])
        else:
            Qr = _repair_numpy(self.chain, Q, T, steps, tol)
            ev = self.evaluate(Qr)
        if single:
            return Qr[0], Evaluation(*(f[0] for f in ev))
        return Qr, ev

    @staticmethod
    def _check_steps(steps) -> int:
        if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 0:
            raise SettingError("steps", steps, "an integer >= 0")
        return int(steps)
