"""The child process of the paired benchmarks (`baseline`): measurements of the amsip_pin that
PYTHONPATH puts first, each answered as one JSON line.

`baseline` copies this file into its work folder and runs the same copy for both trees, the
baseline revision's and this one, so both are measured by the same code. It therefore uses
only API that both have (`ap.load_robot`, `ap.Scene` and its primitives, `Robot.random_q`,
`Robot.hand_position`, `PopulationEvaluator(robot, scene, backend=, parallel=).evaluate`,
`ap.OneStepGA(...).step`, `ap.simulate`, `ap.scenario`, `ap.amsi`, `ap.random_scenes`,
`ap.Controller` with `reset`/`step`; `Controller.realtime` where the tree has it) and
imports nothing else from amsip_pin.

    python paired_child.py '{"kind": "first_call"}'    one measurement, then exit
    python paired_child.py --serve                      one JSON spec per stdin line, one
                                                        JSON answer per stdout line

A served child keeps what it built (robot, evaluators, populations, the GA and its step
count) between requests, so that the parent can alternate short blocks of measurement
between two children, the baseline's and this tree's; the first request of each setup
warms it up (compiles or loads the kernels) before it times anything.

Kinds (the spec's other keys are their parameters): "probe" (which amsip_pin, no kernel),
"warm" (every kernel the others call, to fill the numba cache), "evaluator" (rows/s of one
P), "ga" (median ms of a block of generations), "control_period" (ms per simulated step,
one long-minus-short difference), "amsip" (writes the AMSIP of a seeded population to an
.npy file, and the numpy oracle's), "controller_step" (`Controller.step` p50, p99, max),
"first_call" (import, first `ap.amsi`, first GA steps, s; one-shot only), "first_simulate"
(import and a first 0.3-s `ap.simulate`, s; one-shot only).
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
import traceback
from collections.abc import Callable
from typing import Any

T_START = time.perf_counter()

import numpy as np  # noqa: E402

#: What a served child built, by key (`_kept`).
_KEPT: dict[Any, Any] = {}


def _ap() -> Any:
    import amsip_pin

    return amsip_pin


def _kept(key: Any, build: Callable[[], Any]) -> Any:
    """The object built by `build()` under `key`, built on first use."""
    if key not in _KEPT:
        _KEPT[key] = build()
    return _KEPT[key]


def _robot_scene() -> tuple[Any, Any]:
    """PA10 and the 3-primitive scene of the benchmarks (`registry.pa10_scene`)."""

    def build() -> tuple[Any, Any]:
        ap = _ap()
        scene = ap.Scene(
            [
                ap.Box(center=(0.6, 0.0, 0.2), size=(0.3, 0.4, 0.4)),
                ap.Sphere(center=(0.4, 0.3, 0.6), radius=0.1),
                ap.Capsule(a=(0.3, -0.4, 0.0), b=(0.3, -0.4, 0.8), radius=0.05),
            ],
            rho=0.10,
        )
        return ap.load_robot("pa10"), scene

    return _kept("robot_scene", build)


def _evaluator(parallel: bool) -> Any:
    from amsip_pin.planning.evaluator import PopulationEvaluator

    robot, scene = _robot_scene()
    return _kept(
        ("evaluator", parallel),
        lambda: PopulationEvaluator(robot, scene, backend="numba", parallel=parallel),
    )


def _median_time(fn: Callable[[], Any], repeats: int, min_time: float) -> float:
    """Median wall time [s] of fn() over >= `repeats` calls lasting >= `min_time` in all."""
    ts: list[float] = []
    t_total = time.perf_counter()
    while len(ts) < repeats or time.perf_counter() - t_total < min_time:
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
        if len(ts) > 50 * repeats:
            break
    return float(np.median(ts))


def probe(spec: dict) -> dict:
    return {}


def warm(spec: dict) -> dict:
    """Call every kernel that the other kinds call (serial and, with `parallel`, threaded)."""
    ap = _ap()
    robot, _ = _robot_scene()
    Q = robot.random_q(np.random.default_rng(0), 256)
    ap.amsi(robot, Q[0])
    for parallel in (False, True) if spec.get("parallel") else (False,):
        _evaluator(parallel).evaluate(Q)
    ga({"generations": 3})
    control_period({"long_s": 0.6, "short_s": 0.3})
    return {}


def evaluator(spec: dict) -> dict:
    """Rows per second of `PopulationEvaluator.evaluate` (PA10 + scene) at P rows."""
    P, parallel = int(spec["P"]), bool(spec["parallel"])
    robot, _ = _robot_scene()
    ev = _evaluator(parallel)
    Q = _kept(("Q", P), lambda: robot.random_q(np.random.default_rng(P), P))
    _kept(("warm", P, parallel), lambda: ev.evaluate(Q))
    t = _median_time(lambda: ev.evaluate(Q), int(spec["repeats"]), float(spec["min_time"]))
    return {"rows_per_s": P / t}


def _ga_state() -> dict:
    """The GA of `bench_ga_generation` (3 x 64 on PA10 + scene) after 20 warm-up steps."""

    def build() -> dict:
        ap = _ap()
        robot, scene = _robot_scene()
        q0 = np.array([0.0, 0.5, 0.0, 1.2, 0.0, 0.8, 0.0])
        g = ap.OneStepGA(robot, scene, n_preview=3, population=64, seed=0, q0=q0, backend="numba")
        state = {"ga": g, "k": 0, "r0": robot.hand_position(q0)}
        _ga_steps(state, 20)
        return state

    return _kept("ga", build)


def _ga_steps(state: dict, n: int) -> list[float]:
    """n generations toward targets moving along y (amplitude 0.1 m); their times [s]."""
    offs = np.array([[0.0, 0.01, 0.0], [0.0, 0.02, 0.0], [0.0, 0.03, 0.0]])
    ts = []
    for _ in range(n):
        k = state["k"]
        T = state["r0"] + offs + np.array([0.0, 0.1 * np.sin(2 * np.pi * k / 400), 0.0])
        t0 = time.perf_counter()
        state["ga"].step(T)
        ts.append(time.perf_counter() - t0)
        state["k"] = k + 1
    return ts


def ga(spec: dict) -> dict:
    """Median time [ms] of a block of GA generations (`bench_ga_generation`, numba)."""
    ts = _ga_steps(_ga_state(), int(spec["generations"]))
    return {"median_ms": 1e3 * float(np.median(ts))}


def control_period(spec: dict) -> dict:
    """Time [ms] per control period of predictive-2 on `straight`: the difference of a long
    and a short run over their step counts (`bench_control_period`)."""
    ap = _ap()
    sc = _kept("straight", lambda: ap.scenario("straight"))
    h = 0.03
    long_s, short_s = float(spec["long_s"]), float(spec["short_s"])
    steps = int(round(long_s / h)) - int(round(short_s / h))
    kw: dict[str, Any] = dict(controller="predictive", order=2)
    _kept(("simulate", short_s), lambda: ap.simulate(sc, duration_s=short_s, **kw))  # warm-up
    t0 = time.perf_counter()
    ap.simulate(sc, duration_s=long_s, **kw)
    t1 = time.perf_counter()
    ap.simulate(sc, duration_s=short_s, **kw)
    t2 = time.perf_counter()
    return {"median_ms": 1e3 * ((t1 - t0) - (t2 - t1)) / steps}


def amsip(spec: dict) -> dict:
    """AMSIP of a seeded population (PA10 + scene, serial kernel) saved to spec["out"], and
    the numpy oracle's (`backend="numpy"`) to spec["oracle_out"] when given."""
    from amsip_pin.planning.evaluator import PopulationEvaluator

    robot, scene = _robot_scene()
    Q = robot.random_q(np.random.default_rng(int(spec["seed"])), int(spec["P"]))
    values = _evaluator(False).evaluate(Q).amsip
    np.save(spec["out"], np.asarray(values, dtype=np.float64))
    if spec.get("oracle_out"):
        oracle = PopulationEvaluator(robot, scene, backend="numpy").evaluate(Q).amsip
        np.save(spec["oracle_out"], np.asarray(oracle, dtype=np.float64))
    return {"P": int(spec["P"])}


def step_controller(robot: str) -> Any:
    """The `Controller` of `controller_step`: predictive + Kalman (order 1) + GA + safety on
    `straight` (PA10), or on random Panda scene 3 with the pose as the task (4 obstacles,
    whole-body safety)."""
    ap = _ap()
    if robot == "pa10":
        sc = ap.scenario("straight")
    else:
        sc = ap.random_scenes(4, robot="panda", task="pose")[3]
    return ap.Controller(sc, controller="predictive", predictor="kalman", order=1, safety=True)


def zoh_latencies(ctrl: Any, periods: int, realtime: bool = False) -> np.ndarray:
    """Wall times [s] of `ctrl.step` in a zero-order-hold loop (q += h q'_d, 1 mrad noise,
    the noise drawn before the loop), inside `ctrl.realtime()` with `realtime`."""
    rng = np.random.default_rng(0)
    q = ctrl.scenario.q0.copy()
    noise = rng.normal(0.0, 1e-3, (periods, q.size))
    ctrl.reset(q0=q)
    lat = np.empty(periods)
    mode = ctrl.realtime() if realtime else contextlib.nullcontext()
    with mode:
        for k in range(periods):
            t0 = time.perf_counter()
            qd = ctrl.step(q + noise[k], k * ctrl.h)
            lat[k] = time.perf_counter() - t0
            q = q + ctrl.h * qd
    return lat


def latency_summary(lat_ms: np.ndarray) -> dict[str, float]:
    """p50, p99 and the maximum [ms] of latencies [ms]."""
    return {
        "p50_ms": float(np.median(lat_ms)),
        "p99_ms": float(np.quantile(lat_ms, 0.99)),
        "max_ms": float(lat_ms.max()),
    }


def controller_step(spec: dict) -> dict:
    """`Controller.step` latency [ms] over spec["periods"] periods (`step_controller`):
    p50, p99 and max, plain and (where this tree has it) in `Controller.realtime()`."""
    ctrl = _kept(("controller", spec["robot"]), lambda: step_controller(spec["robot"]))
    zoh_latencies(ctrl, 50)  # warm-up: kernels, caches
    out: dict[str, Any] = {}
    modes = (False, True) if hasattr(ctrl, "realtime") else (False,)
    for realtime in modes:
        lat = zoh_latencies(ctrl, int(spec["periods"]), realtime) * 1e3
        out["realtime" if realtime else "plain"] = latency_summary(lat)
    return out


def first_call(spec: dict) -> dict:
    """Import, first `ap.amsi`, first two GA steps [s] of this process
    (`bench_compile_time`)."""
    ap = _ap()
    t1 = time.perf_counter()
    robot = ap.load_robot("pa10")
    q = np.zeros(7)
    ap.amsi(robot, q)
    t2 = time.perf_counter()
    g = ap.OneStepGA(robot, None, n_preview=3, population=64, seed=0, q0=q + 0.3)
    r0 = robot.hand_position(q + 0.3)
    g.step(np.tile(r0, (3, 1)))
    g.step(np.tile(r0, (3, 1)))
    t3 = time.perf_counter()
    return {
        "import_s": t1 - T_START,
        "first_amsi_s": t2 - t1,
        "first_ga_s": t3 - t2,
        "total_s": t3 - T_START,
    }


def first_simulate(spec: dict) -> dict:
    """Import and a first ``ap.simulate("straight", duration_s=0.3)`` [s] of this process
    (issue 31's first call; one-shot only)."""
    ap = _ap()
    t1 = time.perf_counter()
    ap.simulate("straight", duration_s=0.3)
    t2 = time.perf_counter()
    return {"import_s": t1 - T_START, "simulate_s": t2 - t1, "total_s": t2 - T_START}


KINDS: dict[str, Callable[[dict], dict]] = {
    "probe": probe,
    "warm": warm,
    "evaluator": evaluator,
    "ga": ga,
    "control_period": control_period,
    "amsip": amsip,
    "controller_step": controller_step,
    "first_call": first_call,
    "first_simulate": first_simulate,
}


def answer(spec: dict) -> dict:
    """The result of one request, with the amsip_pin and the process that computed it."""
    result = KINDS[spec["kind"]](spec)
    import amsip_pin

    result["amsip_pin"] = str(amsip_pin.__file__)
    result["pid"] = os.getpid()
    return result


def serve() -> int:
    """Answer one JSON spec per line of stdin until it closes; a failed request answers
    {"error": traceback}."""
    for line in sys.stdin:
        if not line.strip():
            continue
        try:
            out = answer(json.loads(line))
        except Exception:  # noqa: BLE001 - reported to the parent, which raises
            out = {"error": traceback.format_exc()}
        print(json.dumps(out), flush=True)
    return 0


def main(argv: list[str]) -> int:
    if argv[1:] == ["--serve"]:
        return serve()
    print(json.dumps(answer(json.loads(argv[1]))), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
