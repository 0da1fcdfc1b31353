"""Benchmarks of amsip_pin: AMSIP throughput of the population evaluator against the naive
per-individual loop, GA generation time, and peak memory of one large evaluation.

Run from a clone with `python -m benchmarks [--quick] [--json FILE] [--only NAME ...]` (or
`amsip-pin bench`). Every benchmark is a function registered in `BENCHMARKS` that takes
`quick: bool` and returns a JSON-able dict; add one with the `@benchmark("name")` decorator.
The machine may be shared and noisy: compare figures measured in the same run (the ratios).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .baseline import tree_pss_mb as _tree_rss_mb

#: The repository (the clone holding `benchmarks/` and `amsip_pin/`), for child processes.
_REPO = str(Path(__file__).resolve().parents[1])

#: name -> function(quick) -> dict
BENCHMARKS: dict[str, Callable[[bool], dict]] = {}


def benchmark(name: str):
    """Register a benchmark function under `name`."""

    def register(fn):
        BENCHMARKS[name] = fn
        return fn

    return register


def pa10_scene():
    import amsip_pin as ap

    return ap.Scene(
        [
            ap.Box(center=(0.6, 0.0, 0.2), size=(0.3, 0.4, 0.4)),
            ap.Sphere(center=(0.4, 0.3, 0.6), radius=0.1),
            ap.Capsule(a=(0.3, -0.4, 0.0), b=(0.3, -0.4, 0.8), radius=0.05),
        ],
        rho=0.10,
    )


def median_time(fn, repeats: int, min_time: float = 0.0) -> float:
    """Median wall time [s] of `fn()` over `repeats` calls (at least `min_time` in total)."""
    fn()
    ts: list[float] = []
    t_total = time.perf_counter()
    while len(ts) < repeats or time.perf_counter() - t_total < min_time:
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
        if len(ts) > 50 * repeats:
            break
    return float(np.median(ts))


def naive_amsip(robot, Q, scene) -> np.ndarray:
    """The loop a user writes first: Pinocchio + numpy.linalg, one configuration at a time."""
    import pinocchio as pin

    model, data = robot.model, robot.model.createData()
    ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    ax = list(robot.task_axes)
    radii = np.array([s.radius for s in robot.segments])
    start = [model.getFrameId(s.start) for s in robot.segments]
    end = [model.getFrameId(s.end) for s in robot.segments]
    out = np.empty(len(Q))
    for p, q in enumerate(Q):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = pin.getFrameJacobian(model, data, robot.hand_frame_id, ref)[ax]
        N = np.eye(robot.nq) - np.linalg.pinv(J) @ J
        total = 0.0
        for i, fid in enumerate(robot.link_frame_ids):
            M = pin.getFrameJacobian(model, data, fid, ref)[ax] @ N
            s = np.linalg.svd(M, compute_uv=False)
            w = np.prod(s[: robot.generic_ranks[i]])
            a = data.oMf[start[i]].translation
            b = data.oMf[end[i]].translation
            d = scene.distances(a, b, radii[i])
            total += w * scene.potential(d)
        out[p] = total
    return out


@benchmark("amsip_throughput")
def bench_amsip_throughput(quick: bool) -> dict:
    """AMSIP evaluations per second, PA10 + 3-primitive scene: vectorised vs naive loop."""
    import amsip_pin as ap
    from amsip_pin.planning.evaluator import PopulationEvaluator

    robot, scene = ap.load_robot("pa10"), pa10_scene()
    rng = np.random.default_rng(0)
    evs = {
        "numba": PopulationEvaluator(robot, scene, backend="numba"),
        "numba_serial": PopulationEvaluator(robot, scene, backend="numba", parallel=False),
        "numpy": PopulationEvaluator(robot, scene, backend="numpy"),
    }
    n_naive = 64 if quick else 256
    Qn = robot.random_q(rng, n_naive)
    assert np.allclose(
        naive_amsip(robot, Qn[:8], scene), evs["numba"].evaluate(Qn[:8]).amsip, atol=1e-10
    )
    rows: list[dict[str, Any]] = []
    for P in (64, 256, 1024, 4096):
        Q = robot.random_q(rng, P)
        row: dict[str, Any] = {"P": P}
        for name, ev in evs.items():
            t = median_time(
                lambda ev=ev, Q=Q: ev.evaluate(Q), 5 if quick else 20, 0.05 if quick else 0.3
            )
            row[f"{name}_per_s"] = P / t
        # the naive loop, measured in the same run on n_naive individuals
        t = median_time(lambda: naive_amsip(robot, Qn, scene), 1 if quick else 3)
        row["naive_per_s"] = n_naive / t
        row["ratio_numba_vs_naive"] = row["numba_per_s"] / row["naive_per_s"]
        row["ratio_numpy_vs_naive"] = row["numpy_per_s"] / row["naive_per_s"]
        rows.append(row)
    at1024 = next(r for r in rows if r["P"] == 1024)
    return {
        "robot": "pa10",
        "primitives": 3,
        "rows": rows,
        "target_1024_per_s": 2_000_000,
        "target_ratio": 50,
        "meets_1024_per_s": at1024["numba_per_s"] >= 2_000_000,
        "meets_ratio": at1024["ratio_numba_vs_naive"] >= 50,
    }


def _calls_per_s(fn, min_time: float) -> float:
    """Calls per second of fn(): the median of 5 batches of calls, each >= min_time / 5."""
    fn()
    rates = []
    for _ in range(5):
        n, t0 = 0, time.perf_counter()
        while (dt := time.perf_counter() - t0) < min_time / 5:
            fn()
            n += 1
        rates.append(n / dt)
    return float(np.median(rates))


@benchmark("public_api")
def bench_public_api(quick: bool) -> dict:
    """The public functions (compiled backend, the default) against their peers in the same
    run: single-configuration `ap.manipulability` / `ap.amsi` on the Panda against Robotics
    Toolbox's `Panda().manipulability(q, axes="trans")` (when installed: the `bench` extra),
    and batched `ap.amsip` (P = 1024, PA10, 3 primitives) against the evaluator."""
    import amsip_pin as ap
    from amsip_pin.planning.evaluator import PopulationEvaluator

    min_time = 0.5 if quick else 2.0
    panda = ap.load_robot("panda")
    q = np.array([0.1, -0.3, 0.2, -2.0, 0.1, 1.6, 0.5])
    out: dict = {"robot_single": "panda", "target_ratio_single": 2.0, "target_ratio_batch": 0.9}
    try:
        import roboticstoolbox as rtb

        peer = rtb.models.Panda()
        out["rtb_manipulability_per_s"] = _calls_per_s(
            lambda: peer.manipulability(q, axes="trans"), min_time
        )
    except ImportError:
        out["rtb_manipulability_per_s"] = "not installed"
    for name, fn in (("manipulability", ap.manipulability), ("amsi", ap.amsi)):
        for backend in ("compiled", "numpy"):
            rate = _calls_per_s(lambda fn=fn, b=backend: fn(panda, q, backend=b), min_time)
            out[f"{name}_{backend}_per_s"] = rate
        peer_rate = out["rtb_manipulability_per_s"]
        if isinstance(peer_rate, float):
            out[f"{name}_vs_rtb"] = out[f"{name}_compiled_per_s"] / peer_rate
            out[f"meets_{name}"] = out[f"{name}_vs_rtb"] >= 2.0
    robot, scene = ap.load_robot("pa10"), pa10_scene()
    Q = robot.random_q(np.random.default_rng(0), 1024)
    ev = PopulationEvaluator(robot, scene)
    reps, mt = (5, 0.1) if quick else (20, 0.5)
    out["amsip_batch_per_s"] = 1024 / median_time(lambda: ap.amsip(robot, Q, scene), reps, mt)
    out["evaluator_per_s"] = 1024 / median_time(lambda: ev.evaluate(Q), reps, mt)
    out["amsip_batch_numpy_per_s"] = 1024 / median_time(
        lambda: ap.amsip(robot, Q, scene, backend="numpy"), 2, 0.0
    )
    out["amsip_batch_vs_evaluator"] = out["amsip_batch_per_s"] / out["evaluator_per_s"]
    out["meets_batch"] = out["amsip_batch_vs_evaluator"] >= 0.9
    return out


#: The first call's measurement: the paired benchmarks' child (`paired_child.first_call`).
_FIRST_CALL_CHILD = Path(__file__).with_name("paired_child.py")
_FIRST_CALL_KEYS = ("import_s", "first_amsi_s", "first_ga_s")


@benchmark("compile_time")
def bench_compile_time(quick: bool) -> dict:
    """First-call time of the compiled kernels in a fresh process: with an empty numba cache
    (compiling) and with the cache warm (loading), NUMBA_CACHE_DIR in a temporary folder:
    import, first `ap.amsi`, first two GA steps, measured by `paired_child.first_call`."""
    spec = json.dumps({"kind": "first_call"})
    path = os.pathsep.join(p for p in (_REPO, os.environ.get("PYTHONPATH", "")) if p)
    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": tmp, "PYTHONPATH": path}
        for label in ("cold", "warm"):
            res = subprocess.run(
                [sys.executable, str(_FIRST_CALL_CHILD), spec],
                capture_output=True,
                text=True,
                check=False,
                timeout=900,
                env=env,
            )
            if res.returncode != 0:
                out[label] = {"error": res.stderr.strip()[-500:]}
            else:
                got = json.loads(res.stdout.strip().splitlines()[-1])
                out[label] = {k: got[k] for k in _FIRST_CALL_KEYS}
    return out


@benchmark("ga_generation")
def bench_ga_generation(quick: bool) -> dict:
    """One GA generation: 3 preview populations of 64 on PA10 with the scene; the targets move
    back and forth along y (amplitude 0.1 m, about 1.6 mm per step)."""
    import amsip_pin as ap

    robot, scene = ap.load_robot("pa10"), pa10_scene()
    q0 = np.array([0.0, 0.5, 0.0, 1.2, 0.0, 0.8, 0.0])
    r0 = robot.hand_position(q0)
    offs = np.array([[0.0, 0.01, 0.0], [0.0, 0.02, 0.0], [0.0, 0.03, 0.0]])
    out: dict[str, Any] = {"robot": "pa10", "n_preview": 3, "population": 64, "target_ms": 0.2}
    for backend in ("numba", "numpy"):
        ga = ap.OneStepGA(robot, scene, n_preview=3, population=64, seed=0, q0=q0, backend=backend)
        n = (200 if quick else 1000) if backend == "numba" else (20 if quick else 100)
        ts, errs = [], []
        for k in range(n + 20):
            T = r0 + offs + np.array([0.0, 0.1 * np.sin(2 * np.pi * k / 400), 0.0])
            t0 = time.perf_counter()
            res = ga.step(T)
            if k >= 20:
                ts.append(time.perf_counter() - t0)
                errs.append(float(np.max(res.hand_error)))
        out[f"{backend}_median_ms"] = 1e3 * float(np.median(ts))
        out[f"{backend}_p10_ms"] = 1e3 * float(np.quantile(ts, 0.1))
        out[f"{backend}_max_hand_error_m"] = max(errs)
    out["meets_target"] = out["numba_median_ms"] <= 0.2
    return out


@benchmark("pose_task")
def bench_pose_task(quick: bool) -> dict:
    """What the pose costs in time, Panda position against pose task (the same arm, scene
    and targets): one GA generation of 3 x 64 (numba; the targets move along y, the pose's
    rotation held), AMSIP of P = 1024 configurations, and one control period of `none` and
    `multi-preview` on random Panda scene 2 (the long-minus-short difference of
    `control_period`)."""
    import amsip_pin as ap

    scene = pa10_scene()
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    Q = ap.load_robot("panda").random_q(np.random.default_rng(3), 1024)
    out: dict[str, Any] = {"robot": "panda", "rows": []}
    for task in ("position", "pose"):
        robot = ap.load_robot("panda", task_axes=task)
        x0 = robot.hand_task(q0)
        ga = ap.OneStepGA(robot, scene, n_preview=3, population=64, seed=0, q0=q0)
        n = 200 if quick else 1000
        ts = []
        for k in range(n + 20):
            T = np.repeat(x0[None], 3, axis=0)
            T[:, 1] += 0.01 * np.arange(1, 4) + 0.1 * np.sin(2 * np.pi * k / 400)
            t0 = time.perf_counter()
            ga.step(T)
            if k >= 20:
                ts.append(time.perf_counter() - t0)
        ap.amsip(robot, Q, scene)
        t0 = time.perf_counter()
        reps = 5 if quick else 20
        for _ in range(reps):
            ap.amsip(robot, Q, scene)
        amsip_per_s = reps * len(Q) / (time.perf_counter() - t0)
        sc = ap.random_scenes(3, robot="panda", seed=0, task=task)[2]
        periods = {}
        for controller in ("none", "multi-preview"):
            ap.simulate(sc, controller=controller, duration_s=0.3)  # warm-up
            t0 = time.perf_counter()
            ap.simulate(sc, controller=controller, duration_s=3.0)
            t1 = time.perf_counter()
            ap.simulate(sc, controller=controller, duration_s=0.3)
            t2 = time.perf_counter()
            periods[controller] = 1e3 * ((t1 - t0) - (t2 - t1)) / 90
        out["rows"].append(
            {
                "task": task,
                "ga_median_ms": 1e3 * float(np.median(ts)),
                "amsip_per_s": amsip_per_s,
                "period_none_ms": periods["none"],
                "period_multi_preview_ms": periods["multi-preview"],
            }
        )
    return out


_MEMORY_CHILD = r"""
import json, resource, sys, tracemalloc
import numpy as np
sys.path.insert(0, {root!r})
import amsip_pin as ap
from amsip_pin.planning.evaluator import PopulationEvaluator
from benchmarks.suite import pa10_scene
robot, scene = ap.load_robot("pa10"), pa10_scene()
ev = PopulationEvaluator(robot, scene, backend={backend!r})
ev.evaluate(robot.random_q(np.random.default_rng(0), 64))
Q = robot.random_q(np.random.default_rng(1), {P})
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
tracemalloc.start()
e = ev.evaluate(Q)
cur, peak = tracemalloc.get_traced_memory()
rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({{"tracemalloc_peak_MB": peak / 2**20,
                   "rss_peak_increase_MB": (rss1 - rss0) / 1024, "input_MB": Q.nbytes / 2**20,
                   "finite": bool(np.isfinite(e.amsip).all())}}))
"""


@benchmark("peak_memory")
def bench_peak_memory(quick: bool) -> dict:
    """Extra peak memory of one evaluation at P = 65,536 (PA10 + scene), in a fresh process."""
    P = 65_536
    out: dict[str, Any] = {"P": P, "target_MB": 200}
    for backend in ("numba", "numpy"):
        code = _MEMORY_CHILD.format(root=_REPO, backend=backend, P=P)
        res = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=False, timeout=600
        )
        if res.returncode != 0:
            out[backend] = {"error": res.stderr.strip()[-500:]}
            continue
        out[backend] = json.loads(res.stdout.strip().splitlines()[-1])
    out["meets_target"] = all(
        isinstance(out[b], dict)
        and "tracemalloc_peak_MB" in out[b]
        and max(out[b]["tracemalloc_peak_MB"], out[b]["rss_peak_increase_MB"]) <= 200
        for b in ("numba", "numpy")
    )
    return out


def _zoh_latencies(ctrl, steps: int) -> np.ndarray:
    """Wall times [s] of `ctrl.step` in a zero-order-hold loop (q += h q'_d, 1 mrad noise)."""
    rng = np.random.default_rng(0)
    q = ctrl.scenario.q0.copy()
    ctrl.reset(q0=q)
    lat = np.empty(steps)
    for k in range(steps):
        q_meas = q + rng.normal(0.0, 1e-3, q.size)
        t0 = time.perf_counter()
        qd = ctrl.step(q_meas, k * ctrl.h)
        lat[k] = time.perf_counter() - t0
        q = q + ctrl.h * qd
    return lat


@benchmark("controller_step")
def bench_controller_step(quick: bool) -> dict:
    """`Controller.step` latency, p50 and p99, in a zero-order-hold loop on `straight` (PA10)
    and random Panda scene 0, for every controller with safety off and on; beside it the
    `simulate` period of predictive + GA on the PA10 measured in the same run (the reference
    of the issue's target: step p50 <= 0.3 ms and p99 <= 1.5 ms for predictive + GA + safety
    where that period measured 0.30 ms)."""
    import amsip_pin as ap
    from amsip_pin.control import CONTROLLERS

    steps = 60 if quick else 200
    scenes = {"pa10": ap.scenario("straight"), "panda": ap.random_scenes(1, robot="panda")[0]}
    rows: list[dict[str, Any]] = []
    for robot, sc in scenes.items():
        for controller in CONTROLLERS:
            if controller == "pink" and not _has_module("pink"):
                continue
            for safety in (False, True):
                kw: dict[str, Any] = dict(controller=controller, safety=safety)
                if controller == "predictive":
                    kw.update(predictor="kalman", order=1)
                ctrl = ap.Controller(sc, **kw)
                _zoh_latencies(ctrl, 10)  # warm-up (numba, caches)
                lat = _zoh_latencies(ctrl, steps) * 1e3
                rows.append(
                    {
                        "robot": robot,
                        "controller": controller,
                        "safety": safety,
                        "p50_ms": float(np.median(lat)),
                        "p99_ms": float(np.quantile(lat, 0.99)),
                    }
                )
    from amsip_pin.sim import build_simulation, run_simulation

    settings = ap.SimSettings(controller="predictive", predictor="kalman", order=1)
    sim = build_simulation(settings, ap.scenario("straight"))
    run_simulation(sim)
    period_ms = float(np.nanmedian(sim.recorder.period_s)) * 1e3
    key = next(r for r in rows if r["robot"] == "pa10" and r["controller"] == "predictive"
               and r["safety"])  # fmt: skip
    return {
        "steps": steps,
        "rows": rows,
        "simulate_period_ms": period_ms,
        "target_p50_ms": 0.3,
        "target_p99_ms": 1.5,
        "predictive_safety_p50_over_period": key["p50_ms"] / period_ms,
        "meets_target": key["p50_ms"] <= 0.3 and key["p99_ms"] <= 1.5,
    }


def _has_module(name: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(name) is not None


@benchmark("control_period")
def bench_control_period(quick: bool) -> dict:
    """One control period on PA10 `straight`: 3 preview populations x 64 (one GA generation
    each), prediction, control law, one RK4 step. Per-step time = difference of a long and a
    short run (so set-up is excluded), median over repeats; real-time factor = h / period."""
    import amsip_pin as ap

    sc = ap.scenario("straight")
    h = 0.03
    long_s, short_s = (3.0, 0.3) if quick else (12.0, 0.6)
    steps = int(round(long_s / h)) - int(round(short_s / h))
    repeats = 3 if quick else 7
    rows: list[dict[str, Any]] = []
    for label, kw in (
        ("predictive-2", dict(controller="predictive", order=2)),
        ("predictive-1", dict(controller="predictive", order=1)),
        ("multi-preview", dict(controller="multi-preview")),
        ("none", dict(controller="none")),
        ("predictive-2 dynamic", dict(controller="predictive", order=2, plant="dynamic")),
    ):
        ap.simulate(sc, duration_s=short_s, **kw)  # warm-up (numba, caches)
        per_step = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            ap.simulate(sc, duration_s=long_s, **kw)
            t1 = time.perf_counter()
            ap.simulate(sc, duration_s=short_s, **kw)
            t2 = time.perf_counter()
            per_step.append(((t1 - t0) - (t2 - t1)) / steps)
        med = float(np.median(per_step))
        rows.append(
            {
                "controller": label,
                "median_ms": med * 1e3,
                "min_ms": float(np.min(per_step)) * 1e3,
                "realtime_factor": h / med,
            }
        )
    pred, dyn = rows[0], rows[-1]
    return {
        "h_s": h,
        "rows": rows,
        "target_ms": 0.25,
        "meets_target": pred["median_ms"] <= 0.25,
        "dynamic_target_ms": 1.5,
        "dynamic_meets_target": dyn["median_ms"] <= 1.5,
        "dynamic_over_kinematic": dyn["median_ms"] / pred["median_ms"],
    }


@benchmark("reproduce")
def bench_reproduce(quick: bool) -> dict:
    """Wall time and peak memory (sum over its processes) of `amsip-pin reproduce`."""
    if quick:
        return {"skipped": "use the full benchmark (no --quick) to time reproduce"}
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "amsip_pin.apps.cli",
                "reproduce",
                "--out",
                tmp,
                "--no-progress",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        peak = 0.0
        while proc.poll() is None:
            peak = max(peak, _tree_rss_mb(proc.pid))
            time.sleep(0.1)
        wall = time.perf_counter() - t0
        out, err = proc.communicate()
        n_png = len([f for f in os.listdir(tmp) if f.endswith(".png")])
    if proc.returncode != 0:
        return {"error": err.strip()[-800:]}
    return {
        "wall_s": wall,
        "peak_pss_MB": peak,
        "figures": n_png,
        "target_wall_s": 25,
        "target_MB": 500,
        "meets_target": wall <= 25 and peak <= 500,
    }


# ----- reporting ---------------------------------------------------------------------------------


def pa10_four_obstacles():
    """`straight` with 4 primitives: the workpiece, the fixture and two spheres (radius
    40 mm) centred on the forearm's axis where the plain pseudo-inverse moves it late in the
    run (s = 0.7 at the end, s = 0.9 at 3/4 of it), 0.2-0.4 m from the arm's start, so that
    "none" collides and the dampers act."""
    import amsip_pin as ap

    sc = ap.scenario("straight")
    kin = sc.robot.kinematics(ap.simulate(sc, controller="none").q)
    T = len(kin.seg_a)
    a, b = kin.seg_a[:, 1], kin.seg_b[:, 1]  # the forearm
    extra = [
        ap.Sphere(center=tuple(a[k] + s * (b[k] - a[k])), radius=0.04)
        for k, s in ((T - 1, 0.7), ((3 * T) // 4, 0.9))
    ]
    scene = ap.Scene([*sc.scene.primitives, *extra], rho=sc.scene.rho)
    return ap.Scenario("straight-4", sc.robot, scene, sc.path, sc.q0, sc.duration_s)


@benchmark("safety_qp")
def bench_safety_qp(quick: bool) -> dict:
    """The safety layer's QP per control period, PA10 with 4 obstacles (`pa10_four_obstacles`),
    every controller without a GA plus multi-preview, safety on: the QP solve (DAQP, the
    active whole-body rows) of the periods where q'_d violated a constraint, and the whole
    filter (kinematics, whole-body distances, constraint rows, QP, end-of-step check) of every
    period. Median and 95th percentile; the clearance is the whole body's."""
    import amsip_pin as ap
    from amsip_pin.sim.loop import build_simulation, run_simulation

    sc = pa10_four_obstacles()
    controllers = ("none", "park", "neo") if quick else ("none", "gradient", "park", "neo")
    rows, solves, filters = [], [], []
    for controller in controllers:
        settings = ap.SimSettings(scenario=sc.name, controller=controller, safety=True,
                                  given_scenario=True)  # fmt: skip
        sim = build_simulation(settings, sc)
        run = run_simulation(sim)
        layer = sim.safety
        if layer is None:  # cannot happen: the settings have safety=True
            raise RuntimeError("the safety benchmark built no safety layer")
        qp_ms = np.array(layer.qp.solve_times) * 1e3
        filter_ms = np.array(layer.filter_times) * 1e3
        solves += list(qp_ms)
        filters += list(filter_ms)
        st = run.resolved["safety"]
        rows.append(
            {
                "controller": controller,
                "periods": st["periods"],
                "qp_solves": st["qp_solves"],
                "qp_median_ms": float(np.median(qp_ms)) if qp_ms.size else None,
                "filter_median_ms": float(np.median(filter_ms)),
                "min_clearance_mm": float(np.min(np.asarray(run.clearance))) * 1e3,  # whole body
            }
        )
    qp_all, filt_all = np.array(solves), np.array(filters)
    return {
        "obstacles": len(sc.scene.primitives),
        "rows": rows,
        "qp_solves": int(qp_all.size),
        "qp_median_ms": float(np.median(qp_all)),
        "qp_p95_ms": float(np.percentile(qp_all, 95)),
        "filter_median_ms": float(np.median(filt_all)),
        "filter_p95_ms": float(np.percentile(filt_all, 95)),
        "d_safe_mm": 20.0,
        "worst_clearance_mm": min(r["min_clearance_mm"] for r in rows),
        "target_ms": 0.2,
        "meets_target": float(np.median(qp_all)) <= 0.2,
    }


def _report_amsip_throughput(r: dict) -> None:
    print("\nAMSIP evaluations/s, PA10 + 3 primitives (same run; ratios vs the naive loop)")
    print(
        f"{'P':>6} {'numba':>12} {'numba 1-thr':>12} {'numpy':>12} {'naive':>10} "
        f"{'numba/naive':>12} {'numpy/naive':>12}"
    )
    for row in r["rows"]:
        print(
            f"{row['P']:>6} {row['numba_per_s']:>12,.0f} {row['numba_serial_per_s']:>12,.0f}"
            f" {row['numpy_per_s']:>12,.0f} {row['naive_per_s']:>10,.0f}"
            f" {row['ratio_numba_vs_naive']:>11.0f}x {row['ratio_numpy_vs_naive']:>11.0f}x"
        )
    print(
        f"target >= 2,000,000/s at P=1024: {r['meets_1024_per_s']}; "
        f">= 50x naive: {r['meets_ratio']}"
    )


def _report_public_api(a: dict) -> None:
    peer = a["rtb_manipulability_per_s"]
    peer_s = f"{peer:,.0f}/s" if isinstance(peer, float) else "not installed"
    print("\nPublic API, one configuration (Panda); peer: Robotics Toolbox", peer_s)
    for name in ("manipulability", "amsi"):
        ratio = a.get(f"{name}_vs_rtb")
        print(
            f"  ap.{name}: compiled {a[f'{name}_compiled_per_s']:,.0f}/s, numpy "
            f"{a[f'{name}_numpy_per_s']:,.0f}/s"
            + (f", {ratio:.2f}x the peer (target >= 2x)" if ratio is not None else "")
        )
    print(
        f"  ap.amsip batch (PA10, P = 1024, 3 primitives): {a['amsip_batch_per_s']:,.0f}/s, "
        f"evaluator {a['evaluator_per_s']:,.0f}/s: {a['amsip_batch_vs_evaluator']:.2f}x "
        f"(target >= 0.9x); numpy backend {a['amsip_batch_numpy_per_s']:,.0f}/s"
    )


def _report_compile_time(ct: dict) -> None:
    for label in ("cold", "warm"):
        v = ct[label]
        if "error" in v:
            print(f"\ncompile ({label} cache): error {v['error']}")
        else:
            print(
                f"\nfirst calls, {label} numba cache: import {v['import_s']:.1f} s, "
                f"first ap.amsi {v['first_amsi_s']:.1f} s, first GA steps "
                f"{v['first_ga_s']:.1f} s"
            )


def _report_ga_generation(g: dict) -> None:
    print("\nGA generation, 3 x 64 on PA10 + scene (moving targets)")
    print(
        f"  numba: median {g['numba_median_ms']:.3f} ms (p10 {g['numba_p10_ms']:.3f}), "
        f"max hand error of the best {g['numba_max_hand_error_m']:.1e} m"
    )
    print(f"  numpy: median {g['numpy_median_ms']:.3f} ms")
    print(f"  target <= 0.2 ms median: {g['meets_target']}")


def _report_peak_memory(m: dict) -> None:
    print(f"\nPeak extra memory, one evaluation at P = {m['P']:,}")
    for b in ("numba", "numpy"):
        v = m[b]
        if "error" in v:
            print(f"  {b}: error {v['error']}")
        else:
            print(
                f"  {b}: tracemalloc peak {v['tracemalloc_peak_MB']:.1f} MB, "
                f"RSS peak increase {v['rss_peak_increase_MB']:.1f} MB "
                f"(input {v['input_MB']:.1f} MB)"
            )
    print(f"  target <= 200 MB: {m['meets_target']}")


def _report_control_period(c: dict) -> None:
    print(f"\nControl period on PA10 straight (h = {c['h_s']} s; GA 3 x 64, prediction, law, RK4)")
    for row in c["rows"]:
        print(
            f"  {row['controller']:>14}: median {row['median_ms']:.3f} ms "
            f"(min {row['min_ms']:.3f}), {row['realtime_factor']:.0f}x real time"
        )
    print(f"  target <= 0.25 ms median (predictive-2): {c['meets_target']}")


def _report_safety_qp(sq: dict) -> None:
    print(f"\nSafety QP, PA10 with {sq['obstacles']} obstacles (safety on)")
    for row in sq["rows"]:
        qp = "-" if row["qp_median_ms"] is None else f"{row['qp_median_ms']:.3f} ms"
        print(
            f"  {row['controller']:>10}: {row['qp_solves']:>3} QP solves in "
            f"{row['periods']} periods, QP median {qp}, filter median "
            f"{row['filter_median_ms']:.3f} ms, min clearance {row['min_clearance_mm']:.2f} mm"
        )
    print(
        f"  QP: median {sq['qp_median_ms']:.3f} ms, p95 {sq['qp_p95_ms']:.3f} ms "
        f"({sq['qp_solves']} solves); whole filter: median {sq['filter_median_ms']:.3f} ms, "
        f"p95 {sq['filter_p95_ms']:.3f} ms; worst clearance {sq['worst_clearance_mm']:.2f} mm"
        f" (d_safe {sq['d_safe_mm']:.0f} mm); target <= 0.2 ms median: {sq['meets_target']}"
    )


def _report_pose_task(pt: dict) -> None:
    print("\nPosition against pose task, Panda (same run)")
    for row in pt["rows"]:
        print(
            f"  {row['task']:>8}: GA generation 3 x 64 median {row['ga_median_ms']:.3f} ms, "
            f"AMSIP {row['amsip_per_s']:,.0f}/s (P = 1024), control period none "
            f"{row['period_none_ms']:.3f} ms, multi-preview {row['period_multi_preview_ms']:.3f} ms"
        )


def _report_live_view(lv: dict) -> None:
    print(
        f"\nLive view: a 3-s predictive run {lv['plain_s']:.2f} s -> {lv['live_view_s']:.2f} s "
        f"with the view ({lv['slowdown']:.2f}x, {lv['frames_pushed']} frames drawn); "
        f"target < 2x: {lv['meets_target']}"
    )


def _report_reproduce(rp: dict) -> None:
    if "wall_s" in rp:
        print(
            f"\nreproduce: {rp['wall_s']:.1f} s wall, peak {rp['peak_pss_MB']:.0f} MB "
            f"(Pss, all processes), {rp['figures']} figures; target <= 25 s and <= 500 MB: "
            f"{rp['meets_target']}"
        )


#: How `print_report` prints a benchmark's result, in this order (the others as JSON).
def _report_controller_step(r: dict) -> None:
    print(f"\nController.step latency [ms] in a zero-order-hold loop ({r['steps']} steps)")
    print(f"{'robot':<6} {'controller':<14} {'safety':<6} {'p50':>7} {'p99':>7}")
    for row in r["rows"]:
        print(f"{row['robot']:<6} {row['controller']:<14} {str(row['safety']):<6} "
              f"{row['p50_ms']:>7.3f} {row['p99_ms']:>7.3f}")  # fmt: skip
    print(
        f"simulate period (predictive + GA, PA10, same run): {r['simulate_period_ms']:.3f} ms; "
        f"predictive + GA + safety step p50 / period = "
        f"{r['predictive_safety_p50_over_period']:.2f}; target p50 <= {r['target_p50_ms']} ms, "
        f"p99 <= {r['target_p99_ms']} ms: {r['meets_target']}"
    )


def _report_wholebody_safety(wb: dict) -> None:
    print(f"\nWhole-body safety period, Panda random scene {wb['scene']['index']} with "
          f"{wb['obstacles']} obstacles (same run, alternating)")  # fmt: skip
    for row in wb["rows"]:
        print(
            f"  {row['controller']:>14} {row['layer']:>14}: median {row['median_ms']:.3f} "
            f"ms, p95 {row['p95_ms']:.3f} ms, {row['mean_rows']:.1f} rows and "
            f"{row['mean_exact_pairs']:.1f} coal pairs per period (of {row['pairs']}), "
            f"whole-body min {row['whole_body_min_mm']:.1f} mm"
        )
    for layer, v in wb["summary"].items():
        print(f"  {layer:>14}: median {v['median_ms']:.3f} ms, p95 {v['p95_ms']:.3f} ms")
    print(
        f"  whole body / today's filter: {wb['ratio_vs_today']:.2f}x; target <= 0.5 ms "
        f"median: {wb['meets_target']}"
    )


def _report_collision_hulls(ch: dict) -> None:
    print(f"\nPanda convex hulls vs meshes, {ch['configurations']} configurations "
          "(error = d_mesh - d_hull where the mesh is apart)")  # fmt: skip
    for key in ("obstacle_pairs", "self_pairs", "clearance"):
        v = ch[key]
        print(
            f"  {key:>14}: n {v['n']}, median {v['median_mm']:.4f} mm, p99 "
            f"{v['p99_mm']:.4f} mm, max {v['max_mm']:.4f} mm, min {v['min_mm']:.4f} mm"
        )
    print(
        f"  pairs overlapping as hulls, apart as mesh surfaces (nested): "
        f"{ch['overlap_missed_by_the_mesh']}; coal per pair: hull "
        f"{ch['hull_us_per_pair']:.2f} us, mesh {ch['mesh_us_per_pair']:.2f} us"
    )


REPORTERS: dict[str, Callable[[dict], None]] = {
    "controller_step": _report_controller_step,
    "amsip_throughput": _report_amsip_throughput,
    "public_api": _report_public_api,
    "compile_time": _report_compile_time,
    "ga_generation": _report_ga_generation,
    "peak_memory": _report_peak_memory,
    "control_period": _report_control_period,
    "safety_qp": _report_safety_qp,
    "wholebody_safety": _report_wholebody_safety,
    "collision_hulls": _report_collision_hulls,
    "pose_task": _report_pose_task,
    "live_view": _report_live_view,
    "reproduce": _report_reproduce,
}


from . import paired as _paired  # noqa: E402 - registers the baseline_* benchmarks

REPORTERS.update({name: functools.partial(_paired.report_baseline, name)
                  for name in _paired.BASELINE_NAMES})  # fmt: skip


def print_report(results: dict) -> None:
    """Print every benchmark's result: those with a reporter in `REPORTERS` by it, the others
    as JSON (the run's `_meta` not at all)."""
    for name, report in REPORTERS.items():
        if results.get(name):
            report(results[name])
    for name, res in results.items():
        if name not in REPORTERS and name != "_meta":
            print(f"\n{name}: {json.dumps(res, indent=1)}")


def write_json_atomic(path: str, data: dict) -> None:
    from amsip_pin.results import atomic_write_text

    atomic_write_text(path, json.dumps(data, indent=2))


def panda_four_obstacles():
    """The first random Panda scene (seed 0) with 4 obstacles."""
    import amsip_pin as ap

    for i in range(100):
        sc = ap.scenario("random", robot="panda", seed=0, index=i)
        if len(sc.scene.primitives) == 4:
            return sc
    raise RuntimeError("no random Panda scene with 4 obstacles in the first 100")


def _filter_times(sc, controller: str, layer: str) -> tuple[np.ndarray, dict, float]:
    """Filter wall times [ms], safety stats and whole-body minimum [m] of one safety-on run
    with the `layer`: "whole-body" (`SafetyFilter.from_settings`), "capsules" (today's link
    capsules and warm-started proxsuite QP) or "capsules-daqp"."""
    import amsip_pin as ap
    from amsip_pin.control.safety import DamperQP, Dampers, SafetyFilter
    from amsip_pin.sim.loop import build_simulation, run_simulation

    extra: dict[str, Any] = (
        {"predictor": "kalman", "order": 1} if controller == "predictive" else {}
    )
    s = ap.SimSettings(scenario=sc.name, scenario_overrides=sc.overrides, controller=controller,
                       safety=True, **extra)  # fmt: skip
    sim = build_simulation(s, sc)
    if layer != "whole-body":
        dampers = Dampers(sc.robot, sc.scene, s.d_safe, s.d_influence, s.damper_gain, s.h_s)
        layer_filter = SafetyFilter(sc.robot, sc.scene, dampers)
        if layer == "capsules":
            layer_filter.qp = DamperQP(sc.robot.nq, dampers.n_rows)  # type: ignore[assignment]
        sim.controller.safety = layer_filter
    run = run_simulation(sim)
    if sim.safety is None or run.clearance is None:  # cannot happen: safety=True
        raise RuntimeError("the benchmark built no safety layer")
    return (
        np.array(sim.safety.filter_times) * 1e3,
        sim.safety.stats().to_dict(),
        float(run.clearance.min()),
    )


@benchmark("wholebody_safety")
def bench_wholebody_safety(quick: bool) -> dict:
    """The whole-body safety period against today's filter (link capsules, warm-started
    proxsuite QP) and the capsules with DAQP, in the same process, alternating: the Panda on
    its first random scene with 4 obstacles (`panda_four_obstacles`), controllers none,
    multi-preview, neo (quick: none, neo); median and 95th percentile of every period's filter
    time, rows and coal pairs per period, and the whole-body minimum each run reached."""
    sc = panda_four_obstacles()
    controllers = ("none", "neo") if quick else ("none", "multi-preview", "neo")
    layers = ("whole-body", "capsules", "capsules-daqp")
    for layer in layers:  # warm-up: numba, coal, the first QP
        _filter_times(sc, "none", layer)
    times: dict[str, list[float]] = {layer: [] for layer in layers}
    rows = []
    for controller in controllers:
        for layer in layers if controller != "multi-preview" else layers[::-1]:
            ms, st, clearance = _filter_times(sc, controller, layer)
            times[layer] += list(ms)
            rows.append(
                {
                    "controller": controller,
                    "layer": layer,
                    "median_ms": float(np.median(ms)),
                    "p95_ms": float(np.percentile(ms, 95)),
                    "mean_rows": st["mean_rows"],
                    "mean_exact_pairs": st["mean_exact_pairs"],
                    "pairs": st["pairs"],
                    "qp_solves": st["qp_solves"],
                    "whole_body_min_mm": clearance * 1e3,
                }
            )
    summary = {
        layer: {
            "median_ms": float(np.median(t)),
            "p95_ms": float(np.percentile(t, 95)),
        }
        for layer, t in times.items()
    }
    wb = summary["whole-body"]["median_ms"]
    return {
        "scene": sc.overrides,
        "obstacles": len(sc.scene.primitives),
        "rows": rows,
        "summary": summary,
        "ratio_vs_today": wb / summary["capsules"]["median_ms"],
        "target_ms": 0.5,
        "meets_target": wb <= 0.5,
    }


@benchmark("collision_hulls")
def bench_collision_hulls(quick: bool) -> dict:
    """How conservative the Panda's convex hulls are: the distance to the hull against coal's
    exact distance to the mesh (BVH), obstacle pairs (random spheres, boxes and capsules near
    the arm) and self pairs, over random configurations (300 quick, 2000): the error
    d_mesh - d_hull where both are apart (>= 0: conservative), its median, 99th percentile
    and maximum; the same for the whole-body clearance (the minimum over pairs); the pairs
    whose hulls overlap while their meshes' surfaces are apart (one inside the other: the
    mesh distance misses it); and coal's time per pair, hull vs mesh."""
    import amsip_pin as ap
    from amsip_pin.avoidance.body import BodyDistances
    from amsip_pin.kinematics.collision import build_collision

    robot = ap.load_robot("panda")
    rng = np.random.default_rng(0)
    n = 300 if quick else 2000
    mesh = build_collision(robot, meshes="mesh")
    pair_err, clear_err, self_err = [], [], []
    t_hull = t_mesh = 0.0
    pairs = nested = 0
    Q = robot.random_q(rng, n)
    for k, q in enumerate(Q):
        if k % 50 == 0:  # a new scene every 50 configurations: 3 primitives near the arm
            kin = robot.kinematics(q)
            centre = kin.r_hand[0] + rng.normal(scale=0.15, size=(3, 3))
            scene = ap.Scene(
                [
                    ap.Sphere(center=tuple(centre[0]), radius=float(rng.uniform(0.03, 0.1))),
                    ap.Box(center=tuple(centre[1]), size=tuple(rng.uniform(0.05, 0.2, 3))),
                    ap.Capsule(
                        a=tuple(centre[2]),
                        b=tuple(centre[2] + rng.normal(scale=0.1, size=3)),
                        radius=float(rng.uniform(0.02, 0.06)),
                    ),  # fmt: skip
                ]
            )
            hull_body, mesh_body = BodyDistances(robot, scene), BodyDistances(robot, scene, mesh)
        hull_body.update(q, jacobians=False)
        mesh_body.update(q, jacobians=False)
        t0 = time.perf_counter()
        dh = hull_body.all_distances()
        t1 = time.perf_counter()
        dm = mesh_body.all_distances()
        t_hull, t_mesh = t_hull + t1 - t0, t_mesh + time.perf_counter() - t1
        pairs += len(dh)
        m = hull_body.n_obstacle_pairs
        # both apart: a mesh's distance is between surfaces, so a shape inside another (a
        # finger inside the base at a random configuration) is "apart" to the mesh
        apart = (dm > 1e-6) & (dh > 0)
        nested += int(np.sum((dm > 1e-6) & (dh <= 0)))
        pair_err += list((dm - dh)[:m][apart[:m]])
        self_err += list((dm - dh)[m:][apart[m:]])
        if dm[:m].min() > 1e-6 and dh[:m].min() > 0:
            clear_err.append(float(dm[:m].min() - dh[:m].min()))

    def stats(e) -> dict:
        e = np.asarray(e, float)
        return {
            "n": int(e.size),
            "median_mm": float(np.median(e)) * 1e3,
            "p99_mm": float(np.percentile(e, 99)) * 1e3,
            "max_mm": float(e.max()) * 1e3,
            "min_mm": float(e.min()) * 1e3,  # < 0 would be a hull distance above the mesh's
        }

    return {
        "configurations": n,
        "obstacle_pairs": stats(pair_err),
        "self_pairs": stats(self_err),
        "clearance": stats(clear_err),
        "overlap_missed_by_the_mesh": nested,
        "hull_us_per_pair": t_hull / pairs * 1e6,
        "mesh_us_per_pair": t_mesh / pairs * 1e6,
    }


@benchmark("sweep")
def bench_sweep(quick: bool) -> dict:
    """Sweeps on a LocalCluster: runs per second with 1 and 2 workers (runs of ~1 s, the
    cluster started and warmed up before the clock), the scheduling overhead (1 - the runs'
    own time / (workers x wall time)), and the peak memory (Pss of this process and its
    workers, sampled every 0.2 s) along a sweep of many short runs."""
    import threading

    import amsip_pin as ap

    try:
        from amsip_pin.apps.sweeps import execute, make_spec
    except ap.MissingExtraError as exc:
        return {"skipped": str(exc)}

    def spec(seeds, duration_s, scenario="straight", controller="multi-preview"):
        return make_spec(
            {
                "fixed": {"scenario": scenario, "controller": controller, "duration_s": duration_s},
                "grid": {"seed": list(seeds)},
            }
        )

    runs = 8 if quick else 16
    rows: list[dict[str, Any]] = []
    for workers in (1, 2):
        from dask.distributed import Client

        cluster = execute.local_cluster(workers)
        client = Client(cluster)
        try:
            warm = spec(range(1000, 1000 + workers), 1.0)
            with tempfile.TemporaryDirectory() as tmp:
                ap.sweep(warm, tmp, client=client, progress=False)
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                ap.sweep(spec(range(runs), 30.0), tmp, client=client, progress=False)
                wall = time.perf_counter() - t0
                import pandas as pd

                own = float(pd.read_parquet(f"{tmp}/results.parquet").wall_s.sum())
        finally:
            client.close()
            cluster.close()
        rows.append(
            {
                "workers": workers,
                "runs": runs,
                "wall_s": wall,
                "runs_per_s": runs / wall,
                "mean_run_s": own / runs,
                "overhead": 1.0 - own / (workers * wall),
            }
        )
    n_short = 200 if quick else 1000
    samples: list[float] = []
    stop = threading.Event()

    def sample():
        while not stop.is_set():
            samples.append(_tree_rss_mb(os.getpid()))
            time.sleep(0.2)

    thread = threading.Thread(target=sample, daemon=True)
    with tempfile.TemporaryDirectory() as tmp:
        thread.start()
        t0 = time.perf_counter()
        ap.sweep(spec(range(n_short), 0.3, "planar", "none"), tmp, workers=2, progress=False)
        wall = time.perf_counter() - t0
        stop.set()
        thread.join()
    q = np.array(samples)
    quarters = [float(q[: max(1, int(len(q) * f))].max()) for f in (0.25, 0.5, 0.75, 1.0)]
    return {
        "scaling": rows,
        "speedup_2_over_1": rows[1]["runs_per_s"] / rows[0]["runs_per_s"],
        "target_speedup": 1.7,
        "overhead_2_workers": rows[1]["overhead"],
        "target_overhead": 0.05,
        "short_runs": n_short,
        "short_wall_s": wall,
        "peak_mb_by_quarter": quarters,
    }


@benchmark("random_scenes")
def bench_random_scenes(quick: bool) -> dict:
    """Generation time of `ap.random_scenes` per scene (path, IK reference motion,
    obstacles), PA10 and Panda: median and worst over 10 (quick) or 50 scenes each."""
    from amsip_pin.scenarios import random_scene

    n = 10 if quick else 50
    rows: list[dict[str, Any]] = []
    for robot in ("pa10", "panda"):
        random_scene(0, robot, 1)  # warm-up: the robot's model is loaded once
        times = []
        for i in range(n):
            t0 = time.perf_counter()
            random_scene(i, robot, 0)
            times.append(time.perf_counter() - t0)
        rows.append(
            {
                "robot": robot,
                "scenes": n,
                "median_ms": float(np.median(times)) * 1e3,
                "max_ms": float(np.max(times)) * 1e3,
            }
        )
    return {
        "rows": rows,
        "target_max_ms": 1000.0,
        "meets_target": all(r["max_ms"] < 1000.0 for r in rows),
    }


@benchmark("live_view")
def bench_live_view(quick: bool) -> dict:
    """How much a MeshCat live view (its own server on 127.0.0.1, no browser) slows a
    simulation: predictive control on `straight`, without and with `LiveView.on_step` as the
    callback, best of 2 (quick) or 3 each, in the same process."""
    import amsip_pin as ap
    from amsip_pin.apps import viz

    sc = ap.scenario("straight")
    kw: dict[str, Any] = dict(controller="predictive", duration_s=3.0)
    ap.simulate(sc, controller="predictive", duration_s=0.3)  # compile and warm up
    repeats = 2 if quick else 3

    def timed(callback=None) -> float:
        t0 = time.perf_counter()
        ap.simulate(sc, callback=callback, **kw)
        return time.perf_counter() - t0

    base = min(timed() for _ in range(repeats))
    with viz.LiveView(sc) as lv:
        viewed = min(timed(lv.on_step) for _ in range(repeats))
        pushed = lv.frames_pushed
    ratio = viewed / base
    return {
        "plain_s": base,
        "live_view_s": viewed,
        "slowdown": ratio,
        "frames_pushed": pushed,
        "target_slowdown": 2.0,
        "meets_target": ratio < 2.0,
    }


@benchmark("viewer_capture_timeout")
def bench_viewer_capture_timeout(quick: bool) -> dict:
    """How long `LiveView.get_image(timeout_s=1.0)` takes to raise `ViewerError` when no
    browser is connected (server capture time-out 1.5 s), and how long the server then takes
    to answer the next command: both bound how long a headless caller is kept waiting."""
    import amsip_pin as ap
    from amsip_pin.apps import viz

    sc = ap.scenario("straight")
    raise_s, recover_s = [], []
    with viz.MeshcatServer(capture_timeout_s=1.5) as server, viz.LiveView(sc, server=server) as lv:
        for _ in range(1 if quick else 3):
            t0 = time.perf_counter()
            try:
                lv.get_image(timeout_s=1.0)
                raise RuntimeError("get_image answered without a browser")
            except ap.ViewerError:
                raise_s.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            lv.set_visible("robot", False)
            lv.n_browsers()
            recover_s.append(time.perf_counter() - t0)
    worst = max(raise_s)
    return {
        "timeout_s": 1.0,
        "server_capture_timeout_s": 1.5,
        "raise_s": raise_s,
        "recover_s": recover_s,
        "target_raise_s": 3.0,
        "meets_target": worst < 3.0,
    }


@benchmark("export_html")
def bench_export_html(quick: bool) -> dict:
    """`viz.export_html` of a 10-s predictive run on `straight` (h = 0.03 s, 334 frames,
    imaginary and predicted ghosts): wall time and file size."""
    import amsip_pin as ap
    from amsip_pin.apps import viz

    sc = ap.scenario("straight")
    run = ap.simulate(sc, controller="predictive", duration_s=10.0, h_s=0.03)
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(1 if quick else 3):
            t0 = time.perf_counter()
            path = viz.export_html(run, Path(tmp) / "replay.html", scenario=sc)
            times.append(time.perf_counter() - t0)
        size_mb = path.stat().st_size / 1e6
    best = min(times)
    return {
        "frames": len(run.t),
        "best_s": best,
        "size_MB": size_mb,
        "target_s": 5.0,
        "target_MB": 25.0,
        "meets_target": best <= 5.0 and size_mb <= 25.0,
    }


_CHROMIUM = Path("/usr/bin/chromium")
_NODES_JS = """(wanted) => {
    if (typeof viewer === 'undefined') return false;
    const names = new Set();
    viewer.scene.traverse(o => names.add(o.name));
    return wanted.every(n => names.has(n));
}"""
_TWO_FRAMES_JS = "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"


@benchmark("browser_first_frame")
def bench_browser_first_frame(quick: bool) -> dict:
    """Time from opening a live view's URL in headless Chromium (Debian's /usr/bin/chromium
    driven by Playwright, software WebGL) until the scene's nodes exist and two animation
    frames are drawn. Reports "not installed" without Chromium or Playwright."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return {"first_frame_s": "not installed (playwright)"}
    if not _CHROMIUM.exists():
        return {"first_frame_s": f"not installed ({_CHROMIUM})"}
    import amsip_pin as ap
    from amsip_pin.apps import viz

    sc = ap.scenario("straight")
    wanted = ["robot", "target_object", "path", "ellipsoids", "imaginary", "predicted"]
    firsts = []
    with tempfile.TemporaryDirectory() as home, sync_playwright() as p:
        env = {"XDG_CONFIG_HOME": f"{home}/config", "XDG_CACHE_HOME": f"{home}/cache"}
        browser = p.chromium.launch(
            executable_path=str(_CHROMIUM), headless=True, env={**env, "HOME": home}
        )
        try:
            for _ in range(1 if quick else 3):
                with viz.LiveView(sc) as lv:
                    ctx = browser.new_context(viewport={"width": 800, "height": 600})
                    page = ctx.new_page()
                    t0 = time.perf_counter()
                    page.goto(lv.url)
                    page.wait_for_function(_NODES_JS, arg=wanted, timeout=60_000)
                    page.evaluate(_TWO_FRAMES_JS)
                    firsts.append(time.perf_counter() - t0)
                    ctx.close()
        finally:
            browser.close()
    return {
        "first_frame_s": min(firsts),
        "all_s": firsts,
        "target_s": 3.0,
        "meets_target": min(firsts) <= 3.0,
    }


def main(argv: list[str] | None = None) -> int:
    from .baseline import BASELINE_BENCHMARKS

    parser = argparse.ArgumentParser(prog="amsip-pin bench", description=__doc__.split("\n")[0])
    parser.add_argument("--json", metavar="FILE", help="write the results as JSON (atomically)")
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument(
        "--only", nargs="+", choices=sorted(BENCHMARKS) + sorted(BASELINE_BENCHMARKS),
        help="run only these",
    )  # fmt: skip
    parser.add_argument(
        "--baseline",
        metavar="REV",
        help="a git revision (branch, tag, sha) to time this tree against, alternately in "
        "the same run: runs the baseline_* benchmarks (all of them unless --only)",
    )
    parser.add_argument(
        "--pairs", type=int, default=None, help="A B pairs per paired measurement (3; 2 quick)"
    )
    args = parser.parse_args(argv)
    if args.json:
        folder = os.path.dirname(os.path.abspath(args.json))
        if not os.path.isdir(folder) or not os.access(folder, os.W_OK):
            parser.error(f"cannot write {args.json}: folder {folder} is missing or read-only")
    names = args.only or list(BASELINE_BENCHMARKS if args.baseline else BENCHMARKS)
    paired = [n for n in names if n in BASELINE_BENCHMARKS]
    if paired and not args.baseline:
        parser.error(f"{', '.join(paired)}: these compare with a revision, give --baseline REV")
    results: dict = {
        "_meta": {
            "python": platform.python_version(),
            "machine": platform.machine(),
            "cpus": os.cpu_count(),
            "quick": args.quick,
            "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
        }
    }
    with contextlib.ExitStack() as stack:
        session = None
        if paired:
            from .baseline import baseline_session

            session = stack.enter_context(baseline_session(args.baseline, args.quick, args.pairs))
            results["_meta"].update(baseline=args.baseline, baseline_sha=session.a.sha)
        for name in names:
            t0 = time.perf_counter()
            print(f"running {name} ...", flush=True)
            if name in BASELINE_BENCHMARKS:
                results[name] = _run_paired(name, session)
            else:
                results[name] = BENCHMARKS[name](args.quick)
            results[name]["seconds"] = time.perf_counter() - t0
    print_report(results)
    if args.json:
        write_json_atomic(args.json, results)
        print(f"\nwrote {args.json}")
    return 0


def _run_paired(name: str, session: Any) -> dict:
    """Run the paired benchmark `name` on `session`; a failed child is its result's error."""
    from .baseline import BASELINE_BENCHMARKS, ChildError, session_meta

    try:
        return BASELINE_BENCHMARKS[name](session)
    except ChildError as exc:
        return {**session_meta(session), "error": str(exc)}


if __name__ == "__main__":
    sys.exit(main())
