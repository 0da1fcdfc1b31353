"""Benchmarks of the control period: `Controller.step` latency in a zero-order-hold loop,
the simulated period of each controller, and the wall time of `amsip-pin reproduce`."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

from .baseline import tree_pss_mb as _tree_rss_mb
from .paired_child import latency_summary, step_controller, zoh_latencies
from .registry import benchmark, has_module


@benchmark("controller_step")
def bench_controller_step(quick: bool) -> dict:
    """`Controller.step` latency, p50 and p99, in a zero-order-hold loop on `straight` (PA10)
    and random Panda scene 0, for every controller with safety off and on; the headline
    rows: p50, p99 and max over 10,000 periods of predictive + Kalman + GA + safety on the
    PA10 and on the Panda (pose task, whole-body safety, 4 obstacles), plain and in
    `Controller.realtime()` (targets: PA10 p50 <= 0.25 ms, p99 <= 0.5 ms; Panda p50 <= 0.5
    ms, p99 <= 1 ms); beside them the `simulate` period of predictive + GA on the PA10."""
    import amsip_pin as ap
    from amsip_pin.control import CONTROLLERS

    steps = 60 if quick else 200
    scenes = {"pa10": ap.scenario("straight"), "panda": ap.random_scenes(1, robot="panda")[0]}
    rows: list[dict[str, Any]] = []
    for robot, sc in scenes.items():
        for controller in CONTROLLERS:
            if controller in ("pink", "mink") and not has_module(controller):
                continue
            for safety in (False, True):
                kw: dict[str, Any] = dict(controller=controller, safety=safety)
                if controller == "predictive":
                    kw.update(predictor="kalman", order=1)
                ctrl = ap.Controller(sc, **kw)
                zoh_latencies(ctrl, 10)  # warm-up (numba, caches)
                lat = zoh_latencies(ctrl, steps) * 1e3
                rows.append(
                    {"robot": robot, "controller": controller, "safety": safety}
                    | latency_summary(lat)
                )
    from amsip_pin.sim import build_simulation, run_simulation

    settings = ap.SimSettings(controller="predictive", predictor="kalman", order=1)
    sim = build_simulation(settings, ap.scenario("straight"))
    run_simulation(sim)
    period_ms = float(np.nanmedian(sim.recorder.period_s)) * 1e3
    return {
        "steps": steps,
        "rows": rows,
        "simulate_period_ms": period_ms,
        "headline": _headline(1000 if quick else 10_000),
        "targets_ms": {
            "pa10": {"p50": 0.25, "p99": 0.5},
            "panda": {"p50": 0.5, "p99": 1.0},
        },
    }


def _headline(periods: int) -> list[dict[str, Any]]:
    """p50, p99 and max [ms] of `Controller.step` over `periods` periods on the issue's two
    controllers (`paired_child.step_controller`), plain and in `Controller.realtime()`."""
    rows = []
    for robot in ("pa10", "panda"):
        ctrl = step_controller(robot)
        zoh_latencies(ctrl, 50)
        for realtime in (False, True):
            lat = zoh_latencies(ctrl, periods, realtime) * 1e3
            rows.append(
                {"robot": robot, "realtime": realtime, "periods": periods} | latency_summary(lat)
            )
    return rows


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
