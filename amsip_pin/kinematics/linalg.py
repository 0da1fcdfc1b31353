"""Linear algebra of the avoidance manipulability that needs no robot: the damped
pseudo-inverse, the null-space projector and elementary symmetric polynomials
(see `amsip_pin.avoidance.manipulability` for the definitions, and for the damping schedule)."""

from __future__ import annotations

import numpy as np

from ..exceptions import SettingError

#: Singular value [m/rad] below which the pseudo-inverse is damped.
PINV_EPS = 1e-3
#: Damping [m/rad] reached at an exact singularity: eps / sqrt(2), which makes the filter
#: factor s^2 / (s^2 + lambda^2) of the weakest direction exactly 1 - (1 - s^2/eps^2)^2.
PINV_LAMBDA_MAX = PINV_EPS / 2**0.5
#: Relative tolerance of the numerical rank used for the generic ranks.
RANK_RTOL = 1e-8


def jacobian6(J: np.ndarray, nv: int) -> np.ndarray:
    """A frame Jacobian from Pinocchio as a 6 x nv array (eigenpy returns a 6 x 1 matrix as
    a vector of 6 for a one-joint model)."""
    return J.reshape(6, nv)


def damping(s_min2, eps: float = PINV_EPS, lambda_max: float = PINV_LAMBDA_MAX):
    """lambda^2 of the damped pseudo-inverse for the smallest squared singular value s_min2.

    lambda^2 = 2 lambda_max^2 (1 - u)^2 / (2 - u), u = s_min^2 / eps^2, for u < 1; else 0.
    It is C^1 in s_min (value and slope vanish at s_min = eps) and equals lambda_max^2 at an
    exact singularity (the schedule is explained in `amsip_pin.avoidance.manipulability`).
    """
    u = np.minimum(np.asarray(s_min2, dtype=float) / (eps * eps), 1.0)
    return 2.0 * lambda_max**2 * (1.0 - u) ** 2 / (2.0 - u)


def damped_pinv(J: np.ndarray, eps: float = PINV_EPS, lambda_max: float = PINV_LAMBDA_MAX):
    """Pseudo-inverse of a batch of m x n Jacobians (m <= n), damped only near singularity.

    Args:
        J: Shape (..., m, n).
        eps: Smallest singular value below which damping switches on [m/rad].
        lambda_max: Damping at an exact singularity [m/rad] (`damping` gives the schedule).

    Returns:
        J^+ of shape (..., n, m); finite for every finite J.
    """
    if J.ndim == 2:
        return _damped_pinv_single(J, eps, lambda_max)
    G = J @ np.swapaxes(J, -1, -2)  # (..., m, m)
    s_min2 = np.clip(np.linalg.eigvalsh(G)[..., 0], 0.0, None)
    lam2 = damping(s_min2, eps, lambda_max)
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
        lam2 = float(damping(s_min2, eps, lambda_max))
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
