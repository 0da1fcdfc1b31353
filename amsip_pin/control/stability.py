"""Stability of the predictive law. The prediction q^ is built from the measured angles, which
the law itself moves: with l held over a step, each null-space mode follows the linear
recursion x_{k+1} = x_k + h K_v (q~ - sum_j C_j x_{k-j}), C_j = sum_i k_i c_ij the
weighted coefficients of eqs (14)/(15). Its characteristic polynomial
z^3 - z^2 + h K_v (C_0 z^2 + C_1 z + C_2) must have all roots inside the unit circle. For
order 1 (Jury) this needs K_v < min(1 / T, 2 / (h + 2 T)), T = sum_i k_i i t~ (1.63 /s at
t~ = 0.3 s, h = 0.03 s, p = 3); for the paper's order 2 the a^2/2 terms allow only K_v of a
few hundredths (0.068 /s at t~ = 0.3 s, h = 0.03 s). `predictive_loop_radius` computes the
spectral radius; `stable_gain` the largest K_v that keeps the loop stable without ringing
(oscillating poles <= RINGING_MAX; the gain of the smallest spectral radius puts a pole
near -1, and the arm rings at the sampling rate). `simulate` uses that gain by default for
the predictive law and rejects a K_v that makes the loop unstable (unless
`allow_unstable=True`).

Every predictor: with the estimator as a linear system of one joint (`LinearModel`:
s_k = A s_{k-1} + B_y y_k + B_u u_{k-1}, q^_i = C_i s_k) and the law u_k = -K_v sum_i k_i q^_i
(the null-space mode, target 0) driving x_{k+1} = x_k + h u_k, the loop's state
(x_k, s_{k-1}, u_{k-1}) evolves by one matrix whose eigenvalues are the poles
(`loop_poles`). For a finite-impulse-response predictor (paper, lagrange, lsq) they are the
roots of z^(W-1) (z - 1) + h K_v sum_j C_j z^(W-1-j), the polynomial above for W = 3.
`default_gain` and `gain_limit` are the ringing-free default and the stability limit for
any predictor (the limit by bisection: the largest K_v below which every gain is stable).
"""

from __future__ import annotations

import numpy as np

from ..estimation import Estimator, predictor_class

#: Largest magnitude allowed for the loop's oscillating (negative or complex) poles in the
#: default gain: above it the arm visibly rings at the sampling rate.
RINGING_MAX = 0.5
#: Overshoot (as total variation beyond the unit step) allowed for the default gain of the
#: predictors other than the paper's two FIR forms.
OVERSHOOT_MAX = 0.05
#: Largest magnitude of a pole with negative real part for that default (decays in ~10 steps).
OSCILLATION_MAX = 0.9
#: The predictor of each former `prediction_form`.
FORM_PREDICTOR = {"paper": "paper", "exact": "lagrange"}
#: Predictors whose default gain follows the pole rule (RINGING_MAX).
POLE_RULE = ("paper", "lagrange")


def loop_poles(est: Estimator, offsets_s: np.ndarray, weights, K_v: float) -> np.ndarray:
    """Poles of the linearised predictive null-space loop with estimator `est` (docstring)."""
    k = np.asarray(weights, float) / np.sum(weights)
    g = est.h_s * K_v
    fir = est.fir(offsets_s)
    if fir is not None:
        C = k @ fir  # (W,)
        return np.roots([1.0, g * C[0] - 1.0, *(g * C[1:])])
    A, B_y, B_u, Cm = est.linear_model(offsets_s)
    c, m = k @ Cm, A.shape[0]
    S = np.hstack([B_y[:, None], A, B_u[:, None]])  # s_k from z_k = (x_k, s_{k-1}, u_{k-1})
    U = -K_v * (c @ S)  # u_k
    X = np.eye(m + 2)[0] + est.h_s * U  # x_{k+1}
    return np.linalg.eigvals(np.vstack([X, S, U]))


def loop_radius(est: Estimator, offsets_s: np.ndarray, weights, K_v: float) -> float:
    """Spectral radius of the loop (< 1: stable)."""
    return float(np.max(np.abs(loop_poles(est, offsets_s, weights, K_v))))


def step_response(
    est: Estimator, offsets_s: np.ndarray, weights, K_v: float, steps: int = 2000
) -> np.ndarray:
    """x_k, k = 0..steps-1 (x_0 = 0), of the linearised loop toward a unit target from rest."""
    from scipy.signal import lfilter, ss2tf

    k = np.asarray(weights, float) / np.sum(weights)
    g = est.h_s * K_v
    fir = est.fir(offsets_s)
    if fir is not None:
        C = k @ fir
        return lfilter([0.0, g], [1.0, g * C[0] - 1.0, *(g * C[1:])], np.ones(steps))
    A, B_y, B_u, Cm = est.linear_model(offsets_s)
    c, m = k @ Cm, A.shape[0]
    S = np.hstack([B_y[:, None], A, B_u[:, None]])
    U = -K_v * (c @ S)
    M = np.vstack([np.eye(m + 2)[0] + est.h_s * U, S, U])
    b = np.zeros(m + 2)
    b[0], b[-1] = g, K_v  # the target's share of x_{k+1} and u_k
    num, den = ss2tf(M, b[:, None], np.eye(m + 2)[:1], np.zeros((1, 1)))
    return lfilter(num[0], den, np.ones(steps))


def _smooth(est: Estimator, offsets_s: np.ndarray, weights, K_v: float) -> bool:
    """Stable, no pole with a negative real part (a mode alternating at the sampling rate,
    which noise excites) beyond OSCILLATION_MAX, and a step response whose total variation
    is at most (1 + OVERSHOOT_MAX)."""
    poles = loop_poles(est, offsets_s, weights, K_v)
    alternating = poles[poles.real < 0]  # modes that change sign from step to step
    if np.max(np.abs(poles)) >= 1.0 or np.max(np.abs(alternating), initial=0.0) > OSCILLATION_MAX:
        return False
    x = step_response(est, offsets_s, weights, K_v)
    tv = np.abs(np.diff(np.concatenate([[0.0], x]))).sum()
    return bool(np.isfinite(tv) and tv <= 1.0 + OVERSHOOT_MAX)


def _ringing(poles: np.ndarray) -> float:
    oscillating = (np.abs(poles.imag) > 1e-12) | (poles.real <= 0)
    oscillating &= np.abs(poles) > 1e-12
    return float(np.max(np.abs(poles[oscillating]), initial=0.0))


_DEFAULT_GAINS: dict[tuple, float] = {}


def default_gain(est: Estimator, offsets_s: np.ndarray, weights, K_max: float = 2.0) -> float:
    """Default K_v of the predictive law: the largest gain in (0, K_max] whose loop is stable
    and smooth, i.e. the fastest smooth convergence toward the imaginary manipulator.

    Smooth: for the paper's FIR predictors (`POLE_RULE`, three poles) every negative or
    complex pole has magnitude <= RINGING_MAX (the first stage's rule, kept so the
    reproduction stays put); for the others, whose long windows or filters have many small
    oscillating poles of negligible weight, the loop's step response has a total variation
    of at most 1 + OVERSHOOT_MAX (no visible overshoot or ringing)."""
    w = tuple(float(x) for x in np.ravel(weights))
    key = (est.analysis_key(offsets_s), w, float(K_max))
    if key not in _DEFAULT_GAINS:
        if len(_DEFAULT_GAINS) > 1024:
            _DEFAULT_GAINS.clear()
        _DEFAULT_GAINS[key] = _default_gain(est, offsets_s, w, float(K_max))
    return _DEFAULT_GAINS[key]


def _default_gain(est: Estimator, offsets_s: np.ndarray, weights: tuple, K_max: float) -> float:
    if est.name not in POLE_RULE:
        return _default_gain_by_step(est, offsets_s, weights, K_max)

    def ok(K):
        poles = loop_poles(est, offsets_s, weights, K)
        return np.max(np.abs(poles)) < 1.0 and _ringing(poles) <= RINGING_MAX

    grid = np.geomspace(1e-5, K_max, 300)
    good = [K for K in grid if ok(K)]
    if not good:
        return float(grid[0])
    lo = good[-1]
    if lo == grid[-1]:
        return float(lo)
    hi = grid[np.searchsorted(grid, lo) + 1]
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return float(lo)


def _default_gain_by_step(
    est: Estimator, offsets_s: np.ndarray, weights: tuple, K_max: float
) -> float:
    """The step rule, searched from K_max down a 40-point geometric grid, then bisected."""
    grid = np.geomspace(1e-5, K_max, 40)
    for i in range(grid.size - 1, -1, -1):
        if _smooth(est, offsets_s, weights, float(grid[i])):
            break
    else:
        return float(grid[0])
    if i == grid.size - 1:
        return float(grid[-1])
    lo, hi = float(grid[i]), float(grid[i + 1])
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _smooth(est, offsets_s, weights, mid) else (lo, mid)
    return lo


def gain_limit(est: Estimator, offsets_s: np.ndarray, weights) -> float:
    """The largest K_v below which every gain is stable: the first unstable gain on a
    geometric grid from `default_gain` up to 2 / h, refined by bisection; `inf` if the loop
    is stable on the whole grid, 0 if even the default is unstable."""
    h = est.h_s
    lo = default_gain(est, offsets_s, weights, K_max=2.0 / h)
    if loop_radius(est, offsets_s, weights, lo) >= 1.0:
        return 0.0
    grid = np.geomspace(lo, 2.0 / h, 60)
    unstable = [K for K in grid[1:] if loop_radius(est, offsets_s, weights, float(K)) >= 1.0]
    if not unstable:
        return float("inf")
    hi = float(unstable[0])
    lo = float(grid[np.searchsorted(grid, hi) - 1])
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if loop_radius(est, offsets_s, weights, mid) < 1.0:
            lo = mid
        else:
            hi = mid
    return float(lo)


# ----- the former interface: the paper's FIR predictors by order and form -----------------


def _fir(order: int, h_s: float, form: str) -> Estimator:
    return predictor_class(FORM_PREDICTOR.get(form, form))(order, h_s)


def _offsets(weights, preview_s: float) -> np.ndarray:
    return np.arange(1, np.size(weights) + 1) * preview_s


def predictive_loop_poles(
    order: int, h_s: float, preview_s: float, weights, K_v: float, form: str = "paper"
) -> np.ndarray:
    """Poles of the loop with the paper's predictor of `order` (`form`: paper | exact)."""
    return loop_poles(_fir(order, h_s, form), _offsets(weights, preview_s), weights, K_v)


def predictive_loop_radius(
    order: int, h_s: float, preview_s: float, weights, K_v: float, form: str = "paper"
) -> float:
    """Spectral radius of the loop with the paper's predictor (< 1: stable)."""
    return float(np.max(np.abs(predictive_loop_poles(order, h_s, preview_s, weights, K_v, form))))


def stable_gain(
    order: int, h_s: float, preview_s: float, weights, form: str = "paper", K_max: float = 2.0
) -> float:
    """`default_gain` with the paper's predictor of `order`."""
    w = tuple(float(x) for x in np.ravel(weights))
    return default_gain(_fir(order, float(h_s), form), _offsets(w, float(preview_s)), w, K_max)


def stable_gain_limit(
    order: int, h_s: float, preview_s: float, weights, form: str = "paper"
) -> float:
    """`gain_limit` with the paper's predictor of `order`."""
    return gain_limit(_fir(order, h_s, form), _offsets(weights, preview_s), weights)
