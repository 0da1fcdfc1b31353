"""Running a sweep on Dask: a `LocalCluster` on 127.0.0.1 (or a given scheduler), one task
per missing run, rows written to the table in batches as runs complete.

Worker processes run one thread each with numba, OpenMP and BLAS single-threaded (the
parallelism is across runs). A worker that dies has its tasks rescheduled by Dask; the
table keys rows by the settings key, so it holds every run exactly once. Ctrl-C or SIGTERM
cancels what is still queued, writes what finished and closes the cluster it started.
"""

from __future__ import annotations

import json
import logging
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...control import law_class
from ...exceptions import SweepError
from ...results import atomic_write_text, ensure_folder
from .runner import failed_row, run_row
from .spec import SweepSpec, load_spec, make_spec
from .table import ResultsTable

#: Environment of the worker processes: one thread per library.
WORKER_ENV = {
    "NUMBA_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}
#: A rough cost per control step [s] for `estimate_s` (this 2-core machine).
STEP_COST_S = {"plan": 6e-4, "none": 1.5e-4}


@dataclass
class SweepResult:
    """What a sweep did: runs in the spec, already in the table, run now, and how they ended."""

    out: Path
    total: int
    skipped: int
    ran: int = 0
    statuses: dict[str, int] = field(default_factory=dict)
    wall_s: float = 0.0
    interrupted: bool = False


def as_spec(spec: SweepSpec | str | Path | dict, confirm: bool = False) -> SweepSpec:
    if isinstance(spec, SweepSpec):
        return spec
    if isinstance(spec, dict):
        return make_spec(spec, confirm)
    return load_spec(spec, confirm)


def estimate_s(spec: SweepSpec, workers: int = 2) -> float:
    """A rough wall time [s] of the sweep on `workers` workers."""
    total = 0.0
    for s in spec.runs:
        steps = (s.duration_s or 12.0) / s.h_s
        plan = law_class(s.controller).uses_plan
        total += 0.1 + steps * STEP_COST_S["plan" if plan else "none"] * (s.population / 64)
    return total / max(1, workers)


def local_cluster(workers: int) -> Any:
    """A `LocalCluster` of `workers` single-threaded worker processes, every server on
    127.0.0.1 (the scheduler's HTTP server, which also serves health checks, on a free port
    of the loopback)."""
    from dask.distributed import LocalCluster

    return LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",
        silence_logs=logging.ERROR,
        env=dict(WORKER_ENV),
    )


class _Terminate(BaseException):
    """Raised by the sweep's signal handler (a BaseException, as KeyboardInterrupt, so that
    a library's ``except Exception`` does not swallow it)."""


class _Guard:
    """SIGTERM and SIGINT raise `_Terminate` in the main thread while the sweep runs, and
    are remembered (`signalled`): a library that swallows the exception (dask's
    `as_completed` ended its iteration on one) cannot make an interrupted sweep look
    finished. `quiet` ignores both during the cleanup; the previous handlers come back on
    exit."""

    def __init__(self) -> None:
        self.saved: dict[int, Any] = {}
        self.signalled = False

    def __enter__(self) -> _Guard:
        try:
            self.saved = {sig: signal.getsignal(sig) for sig in (signal.SIGTERM, signal.SIGINT)}
            signal.signal(signal.SIGTERM, self._raise)
            signal.signal(signal.SIGINT, self._raise)
        except ValueError:  # not the main thread: leave the handlers alone
            self.saved = {}
        return self

    def _raise(self, signum: int, frame: Any) -> None:
        self.signalled = True
        raise _Terminate()

    def check(self) -> None:
        """Raise `_Terminate` if a signal came (and was swallowed on its way)."""
        if self.signalled:
            raise _Terminate()

    def quiet(self) -> None:
        if self.saved:
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            signal.signal(signal.SIGINT, signal.SIG_IGN)

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self.saved.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)


class _exclusive:
    """An exclusive lock on DIR/.sweep.lock for the sweep (SweepError if another sweep
    writes DIR): two sweeps rewriting one table would drop each other's rows."""

    def __init__(self, out: Path) -> None:
        self.path = out / ".sweep.lock"
        self.fd: Any = None

    def __enter__(self) -> _exclusive:
        import fcntl

        self.fd = open(self.path, "w")  # noqa: SIM115 - held for the sweep
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self.fd.close()
            raise SweepError(
                f"another sweep is writing {self.path.parent}; wait for it or choose another --out"
            ) from None
        return self

    def __exit__(self, *exc: Any) -> None:
        import fcntl

        fcntl.flock(self.fd, fcntl.LOCK_UN)
        self.fd.close()


def sweep(
    spec: SweepSpec | str | Path | dict,
    out: str | Path,
    client: Any = None,
    workers: int = 2,
    scheduler: str | None = None,
    keep_runs: bool = False,
    progress: bool = True,
    confirm: bool = False,
    batch_rows: int = 25,
    batch_s: float = 5.0,
) -> SweepResult:
    """Run every run of `spec` missing from ``out/results.parquet``.

    Args:
        spec: A `SweepSpec`, a TOML path or a spec dict.
        out: The output folder (results.parquet, spec.json, runs/ with `keep_runs`).
        client: A `dask.distributed.Client` to use (not closed); None: start a cluster.
        workers: Worker processes of the `LocalCluster` (without client or scheduler).
        scheduler: Address of an existing scheduler to connect to instead.
        keep_runs: Also save every run file under out/runs/.
        progress: Show a progress bar with an ETA.
        confirm: Allow more than `MAX_RUNS_UNCONFIRMED` runs.
        batch_rows, batch_s: Write the table after this many new rows or seconds.
    """
    t0 = time.perf_counter()
    spec = as_spec(spec, confirm)
    out = ensure_folder(Path(out))
    table = ResultsTable(out / "results.parquet")  # a damaged table fails here, before any run
    todo = [s for s in spec.runs if s.key() not in table.keys]
    result = SweepResult(out, len(spec), len(spec) - len(todo))
    atomic_write_text(
        out / "spec.json",
        json.dumps(
            {"fixed": spec.fixed, "grid": spec.grid, "cases": spec.cases, "axes": list(spec.axes)},
            indent=1,
            default=str,
        ),
    )
    if todo:
        runs_dir = str(ensure_folder(out / "runs")) if keep_runs else None
        batch = _Batch(table, result, progress, batch_rows, batch_s)
        _run_missing(todo, runs_dir, batch, client, scheduler, workers)
    result.wall_s = time.perf_counter() - t0
    return result


class _Batch:
    """The runs of one sweep call: submitted to a client, their rows written to the table
    as they finish (in batches of `batch_rows` rows or `batch_s` seconds), counted in the
    `SweepResult`."""

    def __init__(
        self,
        table: ResultsTable,
        result: SweepResult,
        progress: bool,
        batch_rows: int,
        batch_s: float,
    ) -> None:
        self.table, self.result = table, result
        self.progress, self.batch_rows, self.batch_s = progress, batch_rows, batch_s
        self.futures: list[Any] = []
        self.by_key: dict[str, dict[str, Any]] = {}

    def submit(self, client: Any, todo: list, runs_dir: str | None) -> None:
        """One task per run (keyed by its settings key)."""
        settings = [s.to_dict() for s in todo]
        self.futures = client.map(
            run_row,
            settings,
            [runs_dir] * len(settings),
            key=[f"amsip-run-{s.key()}" for s in todo],
            pure=False,
        )
        self.by_key = {f.key: d for f, d in zip(self.futures, settings, strict=True)}

    def drain(self, guard: _Guard) -> None:
        """Take the futures as they complete, flushing the table by batches; a signal that
        came meanwhile raises `_Terminate` (`_Guard.check`)."""
        from dask.distributed import as_completed
        from tqdm import tqdm

        bar = tqdm(total=len(self.futures), desc="sweep", unit="run", disable=not self.progress)
        last = time.monotonic()
        for fut in as_completed(self.futures):
            self.take(fut)
            bar.update(1)
            if self.table.pending >= self.batch_rows or time.monotonic() - last >= self.batch_s:
                self.table.flush()
                last = time.monotonic()
            guard.check()
        guard.check()
        bar.close()

    def take(self, fut: Any) -> None:
        """Write the row of a finished future; a task lost to the cluster (cancelled, a
        broken connection) writes nothing, so a rerun runs it again."""
        from distributed.scheduler import KilledWorker

        statuses = self.result.statuses
        try:
            row = fut.result()
        except KilledWorker as exc:  # the run itself kills its workers: deterministic
            row = failed_row(self.by_key[fut.key], f"KilledWorker: {exc}")
        except Exception:  # noqa: BLE001 - lost with the cluster, not a result
            statuses["lost"] = statuses.get("lost", 0) + 1
            return
        self.table.add(row)
        self.result.ran += 1
        statuses[row["status"]] = statuses.get(row["status"], 0) + 1

    def interrupted(self, client: Any) -> None:
        """Keep what finished, cancel the rest."""
        self.result.interrupted = True
        for fut in self.futures:
            if fut.status == "finished":
                self.take(fut)
        if client is not None and self.futures:
            client.cancel(self.futures)


def _run_missing(
    todo: list,
    runs_dir: str | None,
    batch: _Batch,
    client: Any,
    scheduler: str | None,
    workers: int,
) -> None:
    """Run `todo` on `client`, else on a client of `scheduler`, else on a `LocalCluster` of
    `workers` processes (closed at the end, as the client this opened); Ctrl-C and
    SIGTERM end it cleanly (`_Guard`), with the table written."""
    from dask.distributed import Client

    cluster = own_client = None
    with _Guard() as guard, _exclusive(batch.result.out):
        try:
            if client is None:
                if scheduler is not None:
                    client = own_client = Client(scheduler, timeout=30)
                else:
                    cluster = local_cluster(workers)
                    client = own_client = Client(cluster)
            batch.submit(client, todo, runs_dir)
            batch.drain(guard)
        except (KeyboardInterrupt, _Terminate):
            guard.quiet()  # a second signal must not skip the cleanup below
            batch.interrupted(client)
        finally:
            guard.quiet()
            batch.table.flush()
            if own_client is not None:
                own_client.close()
            if cluster is not None:
                cluster.close()


def describe(result: SweepResult) -> str:
    """One line for the CLI."""
    done = ", ".join(f"{n} {k}" for k, n in sorted(result.statuses.items())) or "nothing new"
    head = "interrupted: " if result.interrupted else ""
    return (
        f"{head}{result.total} runs in the spec, {result.skipped} already in the table, "
        f"{result.ran} run now ({done}) in {result.wall_s:.1f} s -> "
        f"{result.out / 'results.parquet'}"
    )


__all__ = ["SweepError", "SweepResult", "describe", "estimate_s", "local_cluster", "sweep"]
