"""The 1-step GA: validation, determinism, limits, repair accuracy, tracking, and the global
optimum of the planar arm's 2-D self-motion found by `solve`."""

from __future__ import annotations

import numpy as np
import pytest

import amsip_pin as ap
from amsip_pin.planning.evaluator import PopulationEvaluator
from amsip_pin.planning.ga import GAResult, OneStepGA, draws_numpy

Q0_PA10 = np.array([0.0, 0.5, 0.0, 1.2, 0.0, 0.8, 0.0])


def pa10_scene() -> ap.Scene:
    return ap.Scene(
        [
            ap.Box(center=(0.6, 0.0, 0.2), size=(0.3, 0.4, 0.4)),
            ap.Sphere(center=(0.4, 0.3, 0.6), radius=0.1),
            ap.Capsule(a=(0.3, -0.4, 0.0), b=(0.3, -0.4, 0.8), radius=0.05),
        ],
        rho=0.10,
    )


def planar_scene() -> ap.Scene:
    return ap.Scene([ap.Sphere(center=(0.25, 0.45, 0.0), radius=0.08)], rho=0.1)


def preview_targets(robot, q0, k: int, speed: float = 1e-3) -> np.ndarray:
    """Three preview targets along +y from the hand of q0, advanced k steps [m]."""
    r0 = robot.hand_position(q0)
    offs = np.array([[0.0, 0.01, 0.0], [0.0, 0.02, 0.0], [0.0, 0.03, 0.0]])
    return r0 + offs + np.array([0.0, speed * k, 0.0])


# ----- construction -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"population": 3}, "population"),
        ({"population": 4.5}, "population"),
        ({"n_preview": 0}, "n_preview"),
        ({"crossover_rate": -0.1}, "crossover_rate"),
        ({"crossover_rate": 1.5}, "crossover_rate"),
        ({"mutation_rate": -1}, "mutation_rate"),
        ({"mutation_std": -0.01}, "mutation_std"),
        ({"blend_alpha": -0.2}, "blend_alpha"),
        ({"tournament": 0}, "tournament"),
        ({"tournament": 65}, "tournament"),
        ({"n_elite": 64}, "n_elite"),
        ({"repair_steps": -1}, "repair_steps"),
        ({"repair_tol": -1e-3}, "repair_tol"),
        ({"error_eps": 0.0}, "error_eps"),
        ({"init_std": -1.0}, "init_std"),
        ({"backend": "gpu"}, "backend"),
        ({"seed": "x"}, "seed"),
        ({"population": True}, "population"),
    ],
)
def test_constructor_rejects_bad_settings(pa10, kwargs, name):
    with pytest.raises(ap.SettingError, match=name):
        OneStepGA(pa10, **kwargs)


def test_shape_errors(pa10):
    with pytest.raises(ap.ShapeError, match="q0"):
        OneStepGA(pa10, q0=np.zeros(6))
    ga = OneStepGA(pa10, n_preview=3, population=8)
    with pytest.raises(ap.ShapeError, match="targets"):
        ga.step(np.zeros((2, 3)))
    with pytest.raises(ap.ShapeError, match="target"):
        ga.solve(np.zeros(2), generations=2)
    with pytest.raises(ap.SettingError, match="generations"):
        ga.solve(np.zeros(3), generations=0)


# ----- behaviour ----------------------------------------------------------------------------


def _run(robot, scene, seed, steps, backend="numba", **kw):
    ga = OneStepGA(
        robot, scene, n_preview=3, population=64, seed=seed, q0=Q0_PA10, backend=backend, **kw
    )
    return [ga.step(preview_targets(robot, Q0_PA10, k)) for k in range(steps)]


def test_same_seed_same_results(pa10):
    a = _run(pa10, pa10_scene(), 7, 8)
    b = _run(pa10, pa10_scene(), 7, 8)
    c = _run(pa10, pa10_scene(), 8, 8)
    for x, y in zip(a, b, strict=True):
        for f, g in zip(x, y, strict=True):
            np.testing.assert_array_equal(f, g)
    assert not np.array_equal(a[-1].population, c[-1].population)
    res = a[-1]
    assert isinstance(res, GAResult)
    assert res.best_q.shape == (3, 7) and res.population.shape == (3, 64, 7)
    assert res.best_fitness.shape == res.hand_error.shape == (3,)


def test_backends_agree(pa10):
    a = _run(pa10, pa10_scene(), 3, 6, backend="numba")
    b = _run(pa10, pa10_scene(), 3, 6, backend="numpy")
    np.testing.assert_allclose(a[-1].population, b[-1].population, rtol=0, atol=1e-8)
    np.testing.assert_allclose(a[-1].best_fitness, b[-1].best_fitness, rtol=1e-9)


def test_draws_are_uniform_and_normal():
    seeds = np.random.default_rng(0).integers(0, 2**63, size=4000).astype(np.uint64)
    U, Z, _ = draws_numpy(seeds, 5, 3)
    assert U.min() >= 0.0 and U.max() < 1.0 and abs(U.mean() - 0.5) < 0.01
    assert abs(Z.mean()) < 0.03 and abs(Z.std() - 1.0) < 0.03


def test_fitness_is_amsip_times_error_penalty(pa10):
    scene = pa10_scene()
    ga = OneStepGA(pa10, scene, n_preview=3, population=16, seed=1, q0=Q0_PA10, error_eps=0.003)
    for k in range(3):
        res = ga.step(preview_targets(pa10, Q0_PA10, k))
    amsip = ap.amsip(pa10, res.population.reshape(-1, 7), scene).reshape(3, 16)
    err = np.linalg.norm(
        pa10.hand_position(res.population.reshape(-1, 7)).reshape(3, 16, 3)
        - preview_targets(pa10, Q0_PA10, 2)[:, None],
        axis=-1,
    )
    np.testing.assert_allclose(res.fitness, amsip * np.exp(-((err / 0.003) ** 2)), atol=1e-10)
    best = res.fitness.argmax(axis=1)
    np.testing.assert_allclose(res.best_amsip, amsip[np.arange(3), best], atol=1e-10)
    np.testing.assert_array_equal(res.best_q, res.population[np.arange(3), best])


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_never_leaves_the_joint_limits(pa10, planar4, backend):
    for robot, q0 in ((pa10, Q0_PA10), (planar4, np.array([0.3, 2.5, -2.9, 1.0]))):
        ga = OneStepGA(
            robot,
            None,
            n_preview=2,
            population=32,
            seed=5,
            q0=q0,
            mutation_std=2.0,
            mutation_rate=0.8,
            blend_alpha=1.0,
            init_std=3.0,
            backend=backend,
        )
        r0 = robot.hand_position(q0)
        for k in range(25):
            res = ga.step(np.stack([r0, r0]) + 0.002 * k)
            assert np.all(res.population >= robot.lower)
            assert np.all(res.population <= robot.upper)


def test_repaired_best_is_on_target_and_moving_target_is_tracked(pa10):
    """Hand error of the best individual < 1 mm at every one of 100 steps of a straight path
    (1 mm per step), and the populations follow the target."""
    ga = OneStepGA(pa10, pa10_scene(), n_preview=3, population=64, seed=0, q0=Q0_PA10)
    errs = []
    for k in range(100):
        T = preview_targets(pa10, Q0_PA10, k)
        res = ga.step(T)
        errs.append(res.hand_error.max())
        np.testing.assert_allclose(pa10.hand_position(res.best_q), T, atol=1e-3)
    assert max(errs) < 1e-3
    assert np.all(res.best_fitness > 0)


# ----- planar4: the GA finds the best of the 2-D self-motion ---------------------------------


def self_motion_grid(robot, target, n_grid: int = 360):
    """All configurations with hand at `target`: q1, q2 on a grid, q3, q4 by 2-link IK (both
    elbow branches). Returns (Q (N, 4), hand residual)."""
    L = 0.25
    g = np.linspace(-np.pi, np.pi, n_grid, endpoint=False)
    q1, q2 = (a.ravel() for a in np.meshgrid(g, g, indexing="ij"))
    p3 = L * np.stack([np.cos(q1) + np.cos(q1 + q2), np.sin(q1) + np.sin(q1 + q2)], axis=1)
    d = np.asarray(target) - p3
    dist = np.linalg.norm(d, axis=1)
    c4 = (dist**2 - 2 * L * L) / (2 * L * L)
    ok = np.abs(c4) <= 1.0
    Qs = []
    for sign in (1.0, -1.0):
        q4 = sign * np.arccos(np.clip(c4, -1, 1))
        th3 = np.arctan2(d[:, 1], d[:, 0]) - np.arctan2(L * np.sin(q4), L + L * np.cos(q4))
        q3 = np.mod(th3 - q1 - q2 + np.pi, 2 * np.pi) - np.pi
        Qs.append(np.stack([q1, q2, q3, q4], axis=1)[ok])
    Q = np.concatenate(Qs)
    return Q, np.linalg.norm(robot.hand_position(Q) - target, axis=1)


@pytest.mark.slow
def test_solve_reaches_the_grid_optimum_of_the_self_motion(planar4):
    target = np.array([0.45, 0.2])
    scene = planar_scene()
    Q, resid = self_motion_grid(planar4, target)
    assert resid.max() < 1e-9
    grid_best = PopulationEvaluator(planar4, scene).evaluate(Q).amsip.max()
    assert grid_best > 0
    found = []
    for seed in range(10):
        ga = OneStepGA(planar4, scene, n_preview=1, population=64, seed=seed)
        res = ga.solve(target, generations=150)
        assert res.hand_error < 1e-3
        assert res.best_q.shape == (4,) and res.population.shape == (64, 4)
        found.append(ap.amsip(planar4, res.best_q, scene))
    found = np.array(found)
    assert np.all(found >= 0.98 * grid_best), found / grid_best
