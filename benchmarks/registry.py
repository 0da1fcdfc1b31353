"""The registry of the timing benchmarks and what they share: `@benchmark("name")`, the
PA10 scene of the evaluator benchmarks, and the timing helpers."""

from __future__ import annotations

import importlib.util
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

#: The repository (the clone holding `benchmarks/` and `amsip_pin/`), for child processes.
REPO = str(Path(__file__).resolve().parents[1])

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


def calls_per_s(fn, min_time: float) -> float:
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


def has_module(name: str) -> bool:
    """Whether `name` can be imported (an optional peer such as pink)."""
    return importlib.util.find_spec(name) is not None
