"""Benchmarks of many runs: sweeps on a Dask LocalCluster (scaling, overhead, memory) and
the generation of random scenes."""

from __future__ import annotations

import os
import tempfile
import time
from typing import Any

import numpy as np

from .baseline import tree_pss_mb as _tree_rss_mb
from .registry import benchmark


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
