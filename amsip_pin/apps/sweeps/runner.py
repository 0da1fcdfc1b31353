"""One run of a sweep, as a worker executes it: a pure function of its settings."""

from __future__ import annotations

import math
import time
import traceback
from pathlib import Path
from typing import Any

from ..._version import __version__
from ...exceptions import AmsipError, DivergenceError
from ...sim import simulate
from ...sim.metrics import diverged, run_metrics
from ...sim.settings import SimSettings
from .table import METRICS, settings_row


def failed_row(
    settings: dict[str, Any], error: str, wall_s: float = float("nan"), status: str = "error"
) -> dict:
    """The row of a run that could not finish (status `error`, or `diverged` when the run
    was stopped by its divergence guard)."""
    s = SimSettings.from_dict(settings)
    return {
        **settings_row(s),
        "key": s.key(),
        "status": status,
        "error": error,
        **dict.fromkeys(METRICS, math.nan),
        "wall_s": wall_s,
        "version": __version__,
    }


def run_row(settings: dict[str, Any], runs_dir: str | None = None) -> dict[str, Any]:
    """Simulate `settings` (a `SimSettings.to_dict()`) and return its table row; a run that
    raises is an `error` row, one that leaves its path or is stopped by the divergence
    guard (`DivergenceError`) a `diverged` row."""
    t0 = time.perf_counter()
    try:
        s = SimSettings.from_dict(settings)
        run = simulate(s)
        metrics = run_metrics(run)
        metrics["used_K_v"] = metrics.pop("K_v")
        status = "diverged" if diverged(run) else "ok"
        if runs_dir is not None:
            run.save(Path(runs_dir) / f"{s.key()}.npz")
    except DivergenceError as exc:  # stopped by the guard: diverged, metrics NaN
        return failed_row(
            settings, f"DivergenceError: {exc}", time.perf_counter() - t0, status="diverged"
        )
    except AmsipError as exc:
        return failed_row(settings, f"{type(exc).__name__}: {exc}", time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - a failing run is a row, not a crash
        last = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return failed_row(settings, last, time.perf_counter() - t0)
    return {
        **settings_row(s),
        "key": s.key(),
        "status": status,
        "error": "",
        **{m: float(metrics[m]) for m in METRICS},
        "wall_s": time.perf_counter() - t0,
        "version": __version__,
    }
