"""Benchmarks of the population evaluator and the public functions: AMSIP throughput
against the naive per-individual loop and against Robotics Toolbox, the kernels' first call,
one GA generation, position against pose task, and the peak memory of a large evaluation."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from .registry import REPO, benchmark, calls_per_s, median_time, pa10_scene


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
        out["rtb_manipulability_per_s"] = calls_per_s(
            lambda: peer.manipulability(q, axes="trans"), min_time
        )
    except ImportError:
        out["rtb_manipulability_per_s"] = "not installed"
    for name, fn in (("manipulability", ap.manipulability), ("amsi", ap.amsi)):
        for label, backend in (("compiled", "numba"), ("numpy", "numpy")):  # docs/data keys
            rate = calls_per_s(lambda fn=fn, b=backend: fn(panda, q, backend=b), min_time)
            out[f"{name}_{label}_per_s"] = rate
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
    path = os.pathsep.join(p for p in (REPO, os.environ.get("PYTHONPATH", "")) if p)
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
from benchmarks.registry import pa10_scene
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
        code = _MEMORY_CHILD.format(root=REPO, backend=backend, P=P)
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
