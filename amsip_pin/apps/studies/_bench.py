"""What the benchmarks (`bench-scenes`, `bench-mbm`) share: the controller and safety axes,
the settings a user adds (``--set KEY=VALUE``), the runs on Dask or in this process, the
warm-up that keeps numba's compilation out of the timed periods, a failed run's status and
the crashed runs named at the end, and the Parquet table written whole or not at all."""

from __future__ import annotations

import io
import json
import traceback
from collections.abc import Callable, Sequence
from typing import Any

from ...control import law_class, law_names
from ...exceptions import AmsipError, SettingError
from ...sim import build_simulation, run_simulation
from ...sim.settings import SimSettings

#: The safety axis: mode -> SimSettings overrides.
SAFETY_MODES: dict[str, dict[str, Any]] = {"off": {}, "on": {"safety": True}}
#: Settings of a controller beyond the SimSettings defaults: the predictive law with the
#: Kalman predictor of order 1 (stable at K_v = 2 /s; the paper's FIR predictors need a
#: gain near 0, see the README).
CONTROLLER_SETTINGS: dict[str, dict[str, Any]] = {
    "predictive": {"predictor": "kalman", "order": 1},
}


def check_controllers(
    controllers: Sequence[str] | None, default: Sequence[str] | None = None
) -> tuple[str, ...]:
    """Registered controller names, each once (None: `default`'s registered names, or every
    registered one without a `default`)."""
    if controllers is None:
        if default is None:
            return law_names()
        return tuple(c for c in default if c in law_names())
    if isinstance(controllers, str) or not controllers:
        raise SettingError("controllers", controllers, "a list of: " + " | ".join(law_names()))
    return tuple(dict.fromkeys(law_class(c).name for c in controllers))


def choices(
    values: Sequence[str] | None, allowed: Sequence[str], name: str, item: str
) -> tuple[str, ...] | None:
    """`values`, each once, if a non-empty list of `allowed` ones (SettingError naming
    `name` for a bad list, `item` for a bad value, with the allowed ones); None for None."""
    if values is None:
        return None
    if isinstance(values, str) or not values:
        raise SettingError(name, values, "a list of: " + " | ".join(allowed))
    for v in values:
        if v not in allowed:
            raise SettingError(item, v, " | ".join(allowed))
    return tuple(dict.fromkeys(values))


def safety_modes(modes: Sequence[str] | None = None) -> tuple[str, ...]:
    """The safety modes to run (None: every mode of `SAFETY_MODES`), each once."""
    return choices(modes, tuple(SAFETY_MODES), "safety", "safety") or tuple(SAFETY_MODES)


def accepted_pairs(
    make: Callable[[str, str], object],
    names: tuple[str, ...],
    modes: tuple[str, ...],
    skip: bool,
) -> tuple[list[tuple[str, str]], list[str]]:
    """The (controller, mode) pairs whose settings ``make(controller, mode)`` builds, and a
    message per pair it refuses with an `AmsipError` (e.g. an optional controller whose
    package is missing). With `skip` False (controllers named by the caller) a refused pair
    is the error itself."""
    pairs, refused = [], []
    for c in names:
        for m in modes:
            try:
                make(c, m)
            except AmsipError as exc:
                if not skip:
                    raise
                refused.append(f"controller {c!r} with safety {m!r} skipped: {exc}")
                continue
            pairs.append((c, m))
    return pairs, refused


def parse_sets(items: Sequence[str] | None, reserved: Sequence[str] = ()) -> dict[str, Any]:
    """{KEY: VALUE} of ``KEY=VALUE`` items (a VALUE is read as JSON where it parses, e.g.
    ``2``, ``true``, ``[1, 0]``, else kept as text), checked by `check_sets`."""
    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, text = str(item).partition("=")
        if not sep or not key:
            raise SettingError("set", item, "KEY=VALUE, e.g. K_p=5 or limits=urdf")
        try:
            out[key] = json.loads(text)
        except json.JSONDecodeError:
            out[key] = text
    return check_sets(out, reserved)


def check_sets(settings: object, reserved: Sequence[str] = ()) -> dict[str, Any]:
    """`settings`, a dict of `SimSettings` fields for every run of a bench, none of them
    `reserved` (the bench's own axes), the whole accepted by `SimSettings` (else a
    `SettingError` naming the setting)."""
    if not isinstance(settings, dict):
        raise SettingError("settings", type(settings).__name__, "a dict of SimSettings fields")
    for key in settings:
        if key in reserved:
            raise SettingError("set", key, "a setting other than " + ", ".join(reserved))
    SimSettings.from_dict(dict(settings))  # unknown keys and bad values, before any run
    return dict(settings)


def failure(exc: BaseException) -> tuple[str, str]:
    """(status, error) of a run that raised: `error` for an `AmsipError` (the run's problem
    or settings), `crashed` for anything else (a defect of amsip_pin or of a library)."""
    if isinstance(exc, AmsipError):
        return "error", f"{type(exc).__name__}: {exc}"
    return "crashed", traceback.format_exception_only(exc)[-1].strip()


#: Warm-up keys (controller, safety mode, task, ...) run in this process.
_WARM: set[tuple[Any, ...]] = set()


def warm_up(s: SimSettings, sc: Any, key: tuple[Any, ...]) -> None:
    """A 3-period run once per process and `key` before the timed runs: numba compiles the
    kernels at their first call, a cost no control period has."""
    if key not in _WARM:
        run_simulation(build_simulation(s.replace(duration_s=3 * s.h_s), sc))
        _WARM.add(key)


def run_jobs(
    fn: Callable[..., Any],
    jobs: list[tuple[Any, ...]],
    workers: int = 1,
    scheduler: str | None = None,
    progress: bool = True,
    desc: str = "bench",
    lost: Callable[[tuple[Any, ...], BaseException], Any] | None = None,
) -> list[Any]:
    """``fn(*job)`` of every job, in the jobs' order: in this process (`workers` 1, no
    `scheduler`), on the sweep engine's `LocalCluster` of `workers` processes (127.0.0.1,
    closed at the end), or on the Dask scheduler at `scheduler` (whose workers must import
    this amsip_pin and read the same files). A task that Dask loses (its worker died: a
    segfault, out of memory) is ``lost(job, exception)`` where given, else the error."""
    from tqdm import tqdm

    bar = tqdm(total=len(jobs), desc=desc, unit="run", disable=not progress)
    if workers == 1 and scheduler is None:
        results = []
        for job in jobs:
            results.append(fn(*job))
            bar.update(1)
        bar.close()
        return results
    from dask.distributed import Client, as_completed

    from ..sweeps import local_cluster

    cluster = None if scheduler is not None else local_cluster(workers)
    try:
        with Client(scheduler if cluster is None else cluster, timeout=30) as client:
            futures = client.map(fn, *zip(*jobs, strict=True), pure=False)
            order = {f.key: i for i, f in enumerate(futures)}
            done: list[Any] = [None] * len(jobs)
            for fut in as_completed(futures):
                i = order[fut.key]
                try:
                    done[i] = fut.result()
                except Exception as exc:
                    if lost is None:
                        raise
                    done[i] = lost(jobs[i], exc)
                bar.update(1)
    finally:
        if cluster is not None:
            cluster.close()
    bar.close()
    return done


def crashes(
    rows: list[dict[str, Any]], where: Callable[[dict[str, Any]], str]
) -> list[dict[str, Any]]:
    """The distinct errors of the `crashed` rows, most frequent first: error, runs, and
    the first run's ``where(row)``, controller and safety mode."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        if r["status"] == "crashed":
            groups.setdefault(r["error"], []).append(r)
    return [
        {"error": e, "runs": len(g), "first": f"{where(g[0])} {g[0]['controller']} "
         f"safety {g[0]['safety']}"}
        for e, g in sorted(groups.items(), key=lambda kv: -len(kv[1]))
    ]  # fmt: skip


def crash_lines(info: dict[str, Any]) -> list[str]:
    """One line per distinct error of the crashed runs (none when no run crashed)."""
    total = sum(c["runs"] for c in info["crashed"])
    if not total:
        return []
    head = (
        f"{total} of {info['runs']} runs crashed inside amsip_pin (not because of their scene; "
        "their rows are in the table with status 'crashed'):"
    )
    return [head] + [f"  {c['runs']} x {c['error']} (first: {c['first']})" for c in info["crashed"]]


def parquet_bytes(
    rows: list[dict[str, Any]], columns: Sequence[str], dtypes: dict[str, str] | None = None
) -> bytes:
    """The rows as a Parquet file's bytes, with exactly `columns` in order, those of
    `dtypes` cast (e.g. "boolean": pandas' nullable booleans, None as NA); written by the
    caller through a temporary file and a rename."""
    import pandas as pd

    frame = pd.DataFrame(rows, columns=list(columns))
    if dtypes:
        frame = frame.astype(dtypes)
    buf = io.BytesIO()
    frame.to_parquet(buf, index=False)
    return buf.getvalue()
