"""The block kernel (`_kernel.lanes_compose`, rows as SIMD lanes) against the one-row kernel
(`_kernel.compose`): every output of every mode equal bit for bit, on every task kind (a
position task, the full pose, a planar task), every joint kind (revolute about x/y/z and
unaligned, prismatic), every primitive kind, blocks of every size (the lane tail
included), near-singular configurations (the Newton and Jacobi eigenvalue paths, the
damping) and repairs with large steps (the libm side of the sine update); the numpy
backend, the independent oracle, to 1e-10. And the generated machine code: packed ymm/zmm
arithmetic in every hot helper.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from test_evaluator import _general_robot

import amsip_pin as ap
from amsip_pin import _kernel
from amsip_pin._kernel import KernelMode
from amsip_pin.planning import evaluator as E
from amsip_pin.planning.evaluator import PopulationEvaluator

ROOT = Path(__file__).resolve().parents[1]
OUTPUTS = ("Q", "amsip", "amsi", "r", "dist", "w", "fit", "err", "err_R")
SIZES = (1, 5, 8, 63, 64, 65, 130)


def every_kind_scene() -> ap.Scene:
    return ap.Scene(
        [
            ap.Box(center=(0.6, 0.0, 0.2), size=(0.3, 0.4, 0.4)),
            ap.Box(
                center=(-0.3, 0.4, 0.5),
                size=(0.2, 0.5, 0.3),
                rotation=((0.8, -0.6, 0.0), (0.6, 0.8, 0.0), (0.0, 0.0, 1.0)),
            ),
            ap.Sphere(center=(0.4, 0.3, 0.6), radius=0.1),
            ap.Capsule(a=(0.3, -0.4, 0.0), b=(0.3, -0.4, 0.8), radius=0.05),
            ap.Capsule(a=(-0.2, -0.2, 0.3), b=(-0.2, -0.2, 0.3), radius=0.04),  # a point
            ap.Cylinder(  # packed as its axis capsule
                center=(0.1, 0.5, 0.4),
                radius=0.06,
                height=0.3,
                rotation=((1.0, 0.0, 0.0), (0.0, 0.8, -0.6), (0.0, 0.6, 0.8)),
            ),
        ],
        rho=0.1,
    )


ROBOTS = {
    "pa10": lambda: ap.load_robot("pa10"),
    "panda-pose": lambda: ap.load_robot("panda", task_axes="pose"),
    "planar4": lambda: ap.load_robot("planar4"),
    "general": _general_robot,
}


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot(request):
    return ROBOTS[request.param]()


def _population(robot, rng, P):
    """Random rows, a singular one (q = 0 where allowed), rows near the limits."""
    Q = robot.random_q(rng, P)
    Q[0] = np.clip(0.0, robot.lower, robot.upper)
    if P > 3:
        Q[3] = robot.lower + 1e-9
    return Q


def _run(monkeypatch, which, ev, mode, Q, **kw):
    kernels = {
        "rows": (_kernel.evaluate_rows, _kernel.evaluate_rows_parallel),
        "lanes": (_kernel.evaluate_lanes, _kernel.evaluate_lanes_parallel),
    }[which]
    monkeypatch.setattr(E, "evaluation_kernels", lambda rows: kernels)
    return ev.kernel(mode, Q, **kw)


def _assert_same(a, b):
    for name in OUTPUTS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        assert np.array_equal(x, y, equal_nan=True), (name, np.max(np.abs(x - y)))


def _targets(robot, rng, P, far: bool):
    ev = PopulationEvaluator(robot, backend="numpy")
    Q = robot.random_q(rng, P)
    return ev.evaluate(Q).r_hand if far else None


@pytest.mark.parametrize("parallel", [False, True])
@pytest.mark.parametrize("P", SIZES)
def test_evaluate_bit_identical(robot, rng, monkeypatch, P, parallel):
    ev = PopulationEvaluator(robot, every_kind_scene(), backend="numba", parallel=parallel)
    Q = _population(robot, rng, P)
    a = _run(monkeypatch, "rows", ev, KernelMode.EVALUATE, Q)
    b = _run(monkeypatch, "lanes", ev, KernelMode.EVALUATE, Q)
    _assert_same(a, b)
    oracle = PopulationEvaluator(robot, every_kind_scene(), backend="numpy").evaluate(Q)
    np.testing.assert_allclose(b.amsip, oracle.amsip, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.dist, oracle.dist, rtol=0, atol=1e-10)


@pytest.mark.parametrize("mode", [KernelMode.REPAIR, KernelMode.REPAIR_EVALUATE])
@pytest.mark.parametrize("P", (5, 64, 130))
def test_repair_bit_identical(robot, rng, monkeypatch, mode, P):
    """Far targets: large first steps (>= 0.05 rad: libm), lanes converging at different
    iterations, some never within `steps`."""
    ev = PopulationEvaluator(robot, every_kind_scene(), backend="numba", parallel=False)
    Q = _population(robot, rng, P)
    T = _targets(robot, rng, P, far=True)
    for steps, tol in ((1, 1e-9), (4, 1e-9), (6, 1e-4)):
        kw = dict(targets=T, steps=steps, tol=tol)
        a = _run(monkeypatch, "rows", ev, mode, Q, **kw)
        b = _run(monkeypatch, "lanes", ev, mode, Q, **kw)
        _assert_same(a, b)


@pytest.mark.parametrize("P_pop", (7, 64))
def test_ga_generation_bit_identical(robot, rng, monkeypatch, P_pop):
    """Three populations: breeding, repair toward each population's target, evaluation and
    fitness, as the GA calls it."""
    n_pop = 3
    ev = PopulationEvaluator(robot, every_kind_scene(), backend="numba", parallel=False)
    Q = _population(robot, rng, n_pop * P_pop)
    T = _targets(robot, rng, n_pop, far=True)
    fit = rng.uniform(0.0, 1.0, n_pop * P_pop)
    ga = (
        P_pop,
        fit,
        np.array([12345], np.uint64),
        np.array([2, 3, 2], np.int64),
        np.array([0.9, 0.3, 0.2, 0.1]),
    )
    kw = dict(targets=T, steps=3, ga=ga, eps_fit=0.01, tol=1e-9)
    a = _run(monkeypatch, "rows", ev, KernelMode.GA_GENERATION, Q, **kw)
    b = _run(monkeypatch, "lanes", ev, KernelMode.GA_GENERATION, Q, **kw)
    _assert_same(a, b)
    assert np.all(np.isfinite(b.fit)) and np.any(b.fit > 0)


def test_ga_runs_identical_on_both_kernels(monkeypatch):
    """A whole OneStepGA run (every generation through the block kernel, 3 x 64) equals the
    one-row kernel's run: same populations, fitness and best rows."""
    robot = ap.load_robot("pa10")
    q0 = np.array([0.0, 0.5, 0.0, 1.2, 0.0, 0.8, 0.0])
    r0 = robot.hand_position(q0)
    runs = {}
    for which in ("rows", "lanes"):
        kernels = {
            "rows": (_kernel.evaluate_rows, _kernel.evaluate_rows_parallel),
            "lanes": (_kernel.evaluate_lanes, _kernel.evaluate_lanes_parallel),
        }[which]
        monkeypatch.setattr(E, "evaluation_kernels", lambda rows, k=kernels: k)
        ga = ap.OneStepGA(robot, every_kind_scene(), n_preview=3, population=64, seed=3, q0=q0)
        best = []
        for k in range(25):
            T = r0 + np.array([[0.0, 0.01 * j + 0.002 * k, 0.0] for j in range(3)])
            best.append(ga.step(T).population.copy())
        runs[which] = np.array(best)
    assert np.array_equal(runs["rows"], runs["lanes"])


def test_dispatch_threshold():
    from amsip_pin.kinematics._compiled import LANES_MIN_ROWS, evaluation_kernels

    assert evaluation_kernels(LANES_MIN_ROWS)[0] is _kernel.evaluate_lanes
    assert evaluation_kernels(LANES_MIN_ROWS - 1)[0] is _kernel.evaluate_rows


_ASM_CHILD = r"""
import json, sys
sys.path.insert(0, {root!r})
import numpy as np
import amsip_pin as ap
from amsip_pin.planning.evaluator import PopulationEvaluator
from amsip_pin._kernel.lanes_compose import lanes_vectorised
robot = ap.load_robot("pa10")
scene = ap.Scene([ap.Box(center=(0.6, 0, 0.2), size=(0.3, 0.4, 0.4)),
                  ap.Sphere(center=(0.4, 0.3, 0.6), radius=0.1),
                  ap.Capsule(a=(0.3, -0.4, 0), b=(0.3, -0.4, 0.8), radius=0.05)], rho=0.1)
ev = PopulationEvaluator(robot, scene, backend="numba", parallel=False)
Q = robot.random_q(np.random.default_rng(0), 64)
ev.repair_evaluate(Q, ev.evaluate(Q[::-1]).r_hand, steps=2)
print(json.dumps(lanes_vectorised()))
"""


@pytest.mark.slow
def test_hot_helpers_are_vectorised():
    """Compiled afresh (an empty numba cache: the machine code of cached functions cannot be
    inspected), every hot helper of the block kernel holds packed double arithmetic."""
    with tempfile.TemporaryDirectory() as tmp:
        res = subprocess.run(
            [sys.executable, "-c", _ASM_CHILD.format(root=str(ROOT))],
            capture_output=True,
            text=True,
            timeout=600,
            env={**os.environ, "NUMBA_CACHE_DIR": tmp},
            check=False,
        )
    assert res.returncode == 0, res.stderr[-2000:]
    counts = json.loads(res.stdout.strip().splitlines()[-1])
    assert set(counts) == {fn.py_func.__name__ for fn in _kernel.lanes_compose.HOT_HELPERS}
    for name, c in counts.items():
        assert c["ymm"] + c["zmm"] >= 8, (name, c)
