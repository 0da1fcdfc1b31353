"""The damping schedule of the pseudo-inverse near singularities (issue 14, item 4): smooth
enough that AMSI and the gradient law's gradient stay bounded across a singularity."""

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.avoidance.manipulability import PINV_EPS, PINV_LAMBDA_MAX, damped_pinv, damping
from amsip_pin.control.laws import amsip_gradient
from amsip_pin.planning.evaluator import PopulationEvaluator


def test_schedule_is_c1_at_eps_and_gives_the_documented_filter_factor():
    u = np.linspace(0.0, 1.0, 1001)
    s2 = u * PINV_EPS**2
    lam2 = damping(s2)
    assert lam2[0] == pytest.approx(PINV_LAMBDA_MAX**2)
    assert lam2[-1] == 0.0 and np.all(damping(np.array([1.0, 4.0]) * PINV_EPS**2) == 0.0)
    assert np.all(np.diff(lam2) <= 0)  # monotone
    # filter factor of the weakest direction: 1 - (1 - u)^2 exactly (documented)
    np.testing.assert_allclose(s2[1:] / (s2[1:] + lam2[1:]), 1 - (1 - u[1:]) ** 2, rtol=1e-12)
    # C^1 at s = eps: the one-sided slope of lambda^2 in s^2 tends to 0
    h = 1e-6
    slope = (damping((1 - h) * PINV_EPS**2) - 0.0) / (h * PINV_EPS**2)
    assert abs(slope) < 1e-5


@pytest.mark.parametrize("m, n", [(2, 4), (3, 7)])
def test_damped_pinv_weak_direction_follows_the_schedule(m, n):
    rng = np.random.default_rng(m)
    U, _, Vt = np.linalg.svd(rng.normal(size=(m, n)))
    for smin in (0.0, 1e-6, 3e-4, 0.7e-3, 0.999e-3, 1.2e-3):
        sv = np.r_[np.linspace(1.0, 0.5, m - 1), smin]
        J = U @ np.diag(sv) @ Vt[:m]
        lam2 = float(damping(smin**2))
        expected = Vt[:m].T @ np.diag(sv / (sv**2 + lam2)) @ U.T
        for Jp in (damped_pinv(J), damped_pinv(J[None])[0]):
            np.testing.assert_allclose(Jp, expected, rtol=1e-7, atol=1e-9)


def _sweep(t):
    return np.stack([np.array([0.0, x, 0.0, 0.0]) for x in t])


def test_gradient_law_stays_bounded_across_the_singularity(robots):
    """planar4, q = (0, t, 0, 0): the arm is stretched (s_min = 0) at t = 0. The former
    schedule gave max |grad| = 3.6e4 within 0.04 mrad; now about 81 (bound 200)."""
    robot = robots["planar4"]
    grad = amsip_gradient(robot, None)
    t = np.linspace(-3e-3, 3e-3, 1501)
    G = np.array([grad(q) for q in _sweep(t)])
    assert np.all(np.isfinite(G))
    assert np.abs(G).max() < 200.0
    # AMSI itself moves continuously: no step between neighbours 4 urad apart above 0.01
    a = ap.amsi(robot, _sweep(t))
    assert np.abs(np.diff(a)).max() < 0.01
    assert a.max() - a.min() > 0.05  # the sweep does cross the transition


def test_compiled_and_numpy_damping_agree_across_the_singularity(robots):
    robot = robots["planar4"]
    Q = _sweep(np.r_[np.linspace(-3e-3, 3e-3, 301), 0.0])
    numba = PopulationEvaluator(robot, backend="numba").evaluate(Q)
    numpy_ = PopulationEvaluator(robot, backend="numpy").evaluate(Q)
    np.testing.assert_allclose(numba.amsi, numpy_.amsi, rtol=1e-9)
    np.testing.assert_allclose(numba.amsi, ap.amsi(robot, Q), rtol=1e-9)
