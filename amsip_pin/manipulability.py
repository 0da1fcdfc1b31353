"""Avoidance manipulability (paper eqs 1-6): avoidance matrices, shape indices, AMSI.

Every function takes `q` of shape (n,) or (P, n) and returns the matching shape; the single
case is the batch case with P = 1.

Definitions (SPEC section 2):
    N   = I_n - J_n^+ J_n                       null-space projector of the hand Jacobian
    M_i = J_i N                                 avoidance matrix of link point i      eq (4)
    w_i = prod of the p_i largest singular values of M_i = sqrt(e_{p_i}(M_i M_i^T))
    AMSI = sum_i w_i
where p_i is the generic rank of M_i (computed once per robot) and e_p the p-th elementary
symmetric polynomial of the eigenvalues of the Gram matrix (sum of its p x p principal minors).

The pseudo-inverse is damped only near a singularity (Nakamura-Hanafusa style):
    J^+ = J^T (J J^T + lambda^2 I)^-1,
    lambda^2 = 0 if s_min >= EPS, else LAMBDA_MAX^2 (1 - (s_min / EPS)^2),
with s_min the smallest singular value of J. Away from singularities this is exactly the
Moore-Penrose inverse; at a singularity it stays finite (never NaN/inf).
"""

from __future__ import annotations

import numpy as np

from .exceptions import SettingError
from .robot import Kinematics, Robot
from .validation import check_robot

#: Singular value [m/rad] below which the pseudo-inverse is damped.
PINV_EPS = 1e-4
#: Damping [m/rad] reached at an exact singularity.
PINV_LAMBDA_MAX = 1e-3
#: Relative tolerance of the numerical rank used for the generic ranks.
RANK_RTOL = 1e-8


def damped_pinv(J: np.ndarray, eps: float = PINV_EPS, lambda_max: float = PINV_LAMBDA_MAX):
    """Pseudo-inverse of a batch of m x n Jacobians (m <= n), damped only near singularity.

    Args:
        J: Shape (..., m, n).
        eps: Smallest singular value below which damping switches on.
        lambda_max: Damping at an exact singularity.

    Returns:
        J^+ of shape (..., n, m); finite for every finite J.
    """
    if J.ndim == 2:
        return _damped_pinv_single(J, eps, lambda_max)
    G = J @ np.swapaxes(J, -1, -2)  # (..., m, m)
    s_min2 = np.clip(np.linalg.eigvalsh(G)[..., 0], 0.0, None)
    lam2 = np.where(s_min2 < eps * eps, lambda_max**2 * (1.0 - s_min2 / (eps * eps)), 0.0)
    m = G.shape[-1]
    G_reg = G + lam2[..., None, None] * np.eye(m)
    # J^+ = J^T G^-1 ; solve G X = J -> X = G^-1 J, J^+ = X^T
    X = np.linalg.solve(G_reg, J)
    return np.swapaxes(X, -1, -2)


def _damped_pinv_single(J: np.ndarray, eps: float, lambda_max: float) -> np.ndarray:
    """`damped_pinv` of one m x n Jacobian with few numpy calls (the control loop's path).

    For m = 2, 3 the Gram matrix is inverted by its adjugate in plain floats, and the
    eigen-decomposition is skipped when the AM-GM bound
    s_min^2 >= det(G) / (trace(G) / (m - 1))^(m - 1) already proves s_min >= eps.
    """
    G = J @ J.T
    m = G.shape[0]
    if m not in (2, 3):
        return damped_pinv(J[None], eps, lambda_max)[0]
    g = G.tolist()
    tr = sum(g[i][i] for i in range(m))
    lam2 = 0.0
    for _ in range(2):  # once undamped; again with lambda^2 when the bound fails
        if m == 2:
            (a, b), (_c, d) = g
            a, d = a + lam2, d + lam2
            det = a * d - b * b
            adj = [[d, -b], [-b, a]]
        else:
            (a, b, c), (_b, d, e), (_c, _e, f) = g
            a, d, f = a + lam2, d + lam2, f + lam2
            A, B, C = d * f - e * e, c * e - b * f, b * e - c * d
            det = a * A + b * B + c * C
            adj = [[A, B, C], [B, a * f - c * c, b * c - a * e], [C, b * c - a * e, a * d - b * b]]
        if lam2 > 0.0:
            break
        bound = det / (tr / (m - 1)) ** (m - 1) if tr > 0 else 0.0
        if bound >= eps * eps:
            break
        s_min2 = max(float(np.linalg.eigvalsh(G)[0]), 0.0)
        if s_min2 >= eps * eps:
            break
        lam2 = lambda_max**2 * (1.0 - s_min2 / (eps * eps))
    return J.T @ (np.array(adj) / det)


def null_space_projector(J: np.ndarray) -> np.ndarray:
    """N = I - J^+ J for a batch of Jacobians (..., m, n) -> (..., n, n)."""
    n = J.shape[-1]
    return np.eye(n) - damped_pinv(J) @ J


def elementary_symmetric(G: np.ndarray, p: int) -> np.ndarray:
    """e_p of the eigenvalues of symmetric PSD matrices G (..., m, m).

    e_p is the sum of the p x p principal minors (e_0 = 1, e_1 = trace, e_m = det). Closed
    forms for m <= 3 (trace; sum of 2x2 principal minors; determinant); eigenvalues otherwise.
    Clipped at 0 against rounding.
    """
    m = G.shape[-1]
    if not 0 <= p <= m:
        raise SettingError("p", p, f"0 <= p <= m = {m}")
    if p == 0:
        return np.ones(G.shape[:-2])
    if p == 1:
        e = np.trace(G, axis1=-2, axis2=-1)
    elif p == m and m <= 3:
        e = np.linalg.det(G)
    elif p == 2 and m == 3:
        g = G
        e = (
            g[..., 0, 0] * g[..., 1, 1]
            - g[..., 0, 1] * g[..., 1, 0]
            + g[..., 0, 0] * g[..., 2, 2]
            - g[..., 0, 2] * g[..., 2, 0]
            + g[..., 1, 1] * g[..., 2, 2]
            - g[..., 1, 2] * g[..., 2, 1]
        )
    else:
        lam = np.clip(np.linalg.eigvalsh(G), 0.0, None)
        coeffs = np.ones(lam.shape[:-1] + (1,))
        for j in range(m):  # prod (1 + lam_j x): coefficient of x^p is e_p
            shifted = np.concatenate([np.zeros_like(coeffs[..., :1]), coeffs], axis=-1)
            coeffs = np.concatenate([coeffs, np.zeros_like(coeffs[..., :1])], axis=-1)
            coeffs = coeffs + lam[..., j : j + 1] * shifted
        e = coeffs[..., p]
    return np.clip(e, 0.0, None)


# ----- from precomputed kinematics (shared by the public functions and scene.amsip) --------


def avoidance_matrices_from(kin: Kinematics) -> np.ndarray:
    """M_i = J_i (I - J_n^+ J_n), eq (4): shape (P, k, m, n)."""
    N = null_space_projector(kin.J_hand)  # (P, n, n)
    return kin.J_links @ N[:, None, :, :]


def shape_indices_from(kin: Kinematics, ranks) -> np.ndarray:
    """Shape index w_i = sqrt(e_{p_i}(M_i M_i^T)) of every link point: shape (P, k).

    A link point of generic rank p_i = 0 (it cannot move while the hand is held) has w_i = 0,
    not the empty product 1: its avoidance ellipsoid is a point.
    """
    M = avoidance_matrices_from(kin)
    G = M @ np.swapaxes(M, -1, -2)  # (P, k, m, m)
    w = np.zeros(G.shape[:2])
    for i, p in enumerate(ranks):
        if int(p) > 0:
            w[:, i] = np.sqrt(elementary_symmetric(G[:, i], int(p)))
    return w


def _out(x: np.ndarray, single: bool):
    if single:
        x = x[0]
        return float(x) if np.ndim(x) == 0 else x
    return x


# ----- public API ----------------------------------------------------------------------------


def avoidance_matrices(robot: Robot, q) -> np.ndarray:
    """Avoidance matrices M_i (eq 4) of every link point: (k, m, n) or (P, k, m, n)."""
    kin = check_robot(robot).kinematics(q)
    return _out(avoidance_matrices_from(kin), kin.single)


def shape_indices(robot: Robot, q) -> np.ndarray:
    """Shape indices w_i (volume measure of the avoidance ellipsoid, eq 6): (k,) or (P, k).

    w_i = product of the p_i largest singular values of M_i, p_i = `robot.generic_ranks[i]`
    (0 for a link point of generic rank 0).
    """
    kin = check_robot(robot).kinematics(q)
    return _out(shape_indices_from(kin, robot.generic_ranks), kin.single)


def shape_indices_svd(robot: Robot, q) -> np.ndarray:
    """Reference path of `shape_indices`: product of the p_i largest singular values of M_i."""
    kin = check_robot(robot).kinematics(q)
    s = np.linalg.svd(avoidance_matrices_from(kin), compute_uv=False)  # (P, k, m) descending
    w = np.stack(
        [
            np.prod(s[:, i, :p], axis=-1) if p > 0 else np.zeros(s.shape[0])
            for i, p in enumerate(robot.generic_ranks)
        ],
        axis=-1,
    )
    return _out(w, kin.single)


def amsi(robot: Robot, q):
    """Avoidance Manipulability Shape Index: AMSI = sum_i w_i. float or (P,)."""
    kin = check_robot(robot).kinematics(q)
    return _out(shape_indices_from(kin, robot.generic_ranks).sum(axis=-1), kin.single)


def manipulability(robot: Robot, q):
    """Yoshikawa manipulability of the hand position, sqrt(det(J_n J_n^T)). float or (P,)."""
    kin = check_robot(robot).kinematics(q)
    G = kin.J_hand @ np.swapaxes(kin.J_hand, -1, -2)
    return _out(np.sqrt(np.clip(np.linalg.det(G), 0.0, None)), kin.single)


def avoidance_ellipsoids(robot: Robot, q):
    """Principal axes of the avoidance manipulability ellipsoid (eq 6) of every link point.

    The ellipsoid {M_i l : |l| <= 1} has semi-axes sigma_j u_j (SVD M_i = U S V^T).

    Returns:
        (axes, radii): unit axes U of shape (k, m, m) or (P, k, m, m) (columns), and semi-axis
        lengths of shape (k, m) or (P, k, m) [m/s per unit |l|]. Degenerate axes have radius 0.
    """
    kin = check_robot(robot).kinematics(q)
    U, s, _ = np.linalg.svd(avoidance_matrices_from(kin))
    return _out(U, kin.single), _out(s, kin.single)


def compute_generic_ranks(robot: Robot, samples: int = 200, seed: int = 12345) -> tuple[int, ...]:
    """Generic rank p_i of every avoidance matrix: max numerical rank over random configurations.

    Computed from the model (never hard-coded): `samples` uniform configurations within the
    limits, rank = number of singular values above RANK_RTOL * max(1, largest).
    """
    rng = np.random.default_rng(seed)
    q = robot.random_q(rng, samples)
    M = avoidance_matrices_from(robot.kinematics(q))
    s = np.linalg.svd(M, compute_uv=False)  # (S, k, m)
    tol = RANK_RTOL * np.maximum(1.0, s[..., :1])
    return tuple(int(r) for r in (s > tol).sum(axis=-1).max(axis=0))
