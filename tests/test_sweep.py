"""Sweeps: specs validated before any run, a real LocalCluster on 127.0.0.1, the Parquet
table with every run exactly once, worker death, reruns, errors, clean shutdown."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import psutil
import pytest

import amsip_pin as ap
from amsip_pin.apps.sweeps import MAX_RUNS_UNCONFIRMED, make_spec, read_rows, sweep
from amsip_pin.apps.sweeps.runner import run_row
from amsip_pin.exceptions import SweepError
from amsip_pin.sim.metrics import run_metrics

SMALL = {"fixed": {"scenario": "planar", "duration_s": 0.6},
         "grid": {"controller": ["none", "multi-preview"], "seed": [0, 1]}}  # fmt: skip


# ----- specs (no cluster) ----------------------------------------------------------------------


def test_spec_is_the_product_of_the_grid_for_each_case():
    spec = make_spec(
        {
            "fixed": {"scenario": "planar"},
            "grid": {"seed": [0, 1, 2]},
            "cases": [{"controller": "none"}, {"controller": "predictive", "order": 1}],
        }
    )
    assert len(spec) == 6
    assert [s.controller for s in spec.runs] == ["none"] * 3 + ["predictive"] * 3
    assert spec.axes == ("seed", "controller", "order")
    # duplicates run once
    assert len(make_spec({"grid": {"seed": [0, 0, 1]}})) == 2


@pytest.mark.parametrize("data, needle", [
    ({"grid": {"controler": ["none"]}}, "unknown setting 'controler'; valid settings: scenario"),
    ({"fixed": {"speed": 1}}, "unknown setting 'speed'"),
    ({"grid": {"order": [1, 3]}}, "the run with order=3: invalid order=3; allowed: 1 or 2"),
    ({"grid": {"seed": []}}, "non-empty list"),
    ({}, "the sweep is empty"),
    ({"grid": {"seed": 3}}, "non-empty list"),
    ({"grid": {"seed": [0]}, "cases": [{"seed": 1}]}, "sets the grid axis 'seed'"),
    ({"grid": {"seed": [0]}, "extra": {}}, "unknown table 'extra'"),
])  # fmt: skip
def test_bad_specs_are_refused_before_any_run(data, needle):
    with pytest.raises(SweepError, match=None) as info:
        make_spec(data)
    assert needle in str(info.value)


def test_more_than_the_limit_needs_a_yes():
    data = {"grid": {"seed": list(range(MAX_RUNS_UNCONFIRMED + 1))}}
    with pytest.raises(SweepError, match="--yes"):
        make_spec(data)


def test_toml_specs_and_the_shipped_noise_study_load(tmp_path):
    from amsip_pin.apps.sweeps import load_spec

    spec = load_spec(Path(__file__).parent.parent / "benchmarks" / "studies" / "noise.toml")
    assert len(spec) == 7 * 2 * 3 * 10 * 3
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid\nseed = [1]")
    with pytest.raises(SweepError, match="not valid TOML"):
        load_spec(bad)
    with pytest.raises(SweepError, match="not found"):
        load_spec(tmp_path / "nope.toml")


# ----- one run ---------------------------------------------------------------------------------


def test_a_row_equals_a_direct_simulation():
    s = ap.SimSettings(scenario="planar", controller="multi-preview", noise_std=0.01, seed=3,
                       duration_s=0.9)  # fmt: skip
    row = run_row(s.to_dict())
    m = run_metrics(ap.simulate(s))
    assert row["status"] == "ok" and row["key"] == s.key()
    for name in ("mean_amsip", "min_clearance_m", "rms_hand_error_m", "max_hand_error_m",
                 "rms_prediction_error_rad", "noise_gain_measured"):  # fmt: skip
        assert row[name] == m[name]
    assert row["controller"] == "multi-preview" and row["seed"] == 3


def test_a_failing_run_is_an_error_row():
    s = ap.SimSettings(scenario="planar", controller="none", mask=[1, 1, 1], duration_s=0.3)
    row = run_row(s.to_dict())
    assert row["status"] == "error" and "mask" in row["error"]
    assert np.isnan(row["mean_amsip"])


@pytest.mark.parametrize(
    ("statuses", "code"),
    [({"ok": 3}, 0), ({"ok": 2, "diverged": 1}, 0), ({"ok": 2, "error": 1}, 1)],
)
def test_the_sweep_command_exits_1_when_a_run_errs(tmp_path, monkeypatch, capsys, statuses, code):
    import amsip_pin.apps.sweeps as sweeps
    from amsip_pin.apps.cli import main
    from amsip_pin.apps.sweeps.execute import SweepResult

    spec = tmp_path / "spec.toml"
    spec.write_text('[fixed]\nscenario = "planar"\n[grid]\nseed = [0, 1, 2]\n')
    ran = sum(statuses.values())
    result = SweepResult(tmp_path / "out", ran, 0, ran, statuses)
    monkeypatch.setattr(sweeps, "sweep", lambda *a, **k: result)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--no-progress"]) == code
    err = capsys.readouterr().err
    assert ("1 of 3 runs failed (status 'error'" in err) == (code == 1)


def test_a_damaged_table_is_a_clear_error_and_nothing_else_is_lost(tmp_path):
    (tmp_path / "results.parquet").write_bytes(b"not parquet")
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "keep.npz").write_bytes(b"x")
    with pytest.raises(SweepError, match="results.parquet cannot be read"):
        sweep(SMALL, tmp_path, progress=False)
    assert (tmp_path / "results.parquet").read_bytes() == b"not parquet"
    assert (tmp_path / "runs" / "keep.npz").exists()


# ----- on a real LocalCluster ------------------------------------------------------------------


def _listening_ports(pids: set[int]) -> list[tuple[str, int]]:
    out = []
    for c in psutil.net_connections(kind="inet"):
        if c.status == psutil.CONN_LISTEN and c.pid in pids:
            out.append((c.laddr.ip, c.laddr.port))
    return out


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_small_sweep_rows_rerun_and_loopback_only(tmp_path, monkeypatch):
    seen: list[list[tuple[str, int]]] = []
    import amsip_pin.apps.sweeps.execute as ex

    real = ex.local_cluster

    def spy(workers):
        cluster = real(workers)
        me = psutil.Process()
        pids = {me.pid} | {p.pid for p in me.children(recursive=True)}
        seen.append(_listening_ports(pids))
        return cluster

    monkeypatch.setattr(ex, "local_cluster", spy)
    spec = {**SMALL, "cases": [{}, {"mask": [1, 1, 1]}]}  # the second case fails every run
    result = ap.sweep(spec, tmp_path, workers=2, progress=False)
    assert result.ran == 8 and result.statuses == {"ok": 4, "error": 4}
    df = pd.read_parquet(tmp_path / "results.parquet")
    assert len(df) == 8 and df.key.is_unique
    assert set(df.controller) == {"none", "multi-preview"} and set(df.seed) == {0, 1}
    # the rows equal direct simulations
    row = df[(df.controller == "multi-preview") & (df.seed == 1) & (df.status == "ok")].iloc[0]
    direct = ap.simulate("planar", controller="multi-preview", seed=1, duration_s=0.6)
    assert row.mean_amsip == float(direct.amsip.mean())
    # every listening socket on the loopback
    assert seen and seen[0] and all(ip == "127.0.0.1" for ip, _ in seen[0])
    # a rerun adds no row and starts no cluster
    monkeypatch.setattr(ex, "local_cluster", lambda w: pytest.fail("a rerun started a cluster"))
    again = sweep(spec, tmp_path, workers=2, progress=False)
    assert again.ran == 0 and again.skipped == 8
    assert len(pd.read_parquet(tmp_path / "results.parquet")) == 8
    # no process of the sweep is left (Python's own multiprocessing resource tracker, which
    # lives as long as this interpreter, aside)
    left = [p for p in psutil.Process().children(recursive=True)
            if "resource_tracker" not in " ".join(p.cmdline())]  # fmt: skip
    assert not left


_WORKER_PROBE = """
import json, os, sys
import numpy as np
import amsip_pin as ap  # imported by the main module, as the CLI does: numba comes first


def probe():
    import numba
    from numba.core import config
    from numba.np.ufunc import parallel

    from amsip_pin.kinematics import _compiled

    state = {"env": os.environ.get("NUMBA_NUM_THREADS"), "config": config.NUMBA_NUM_THREADS,
             "serial": _compiled._SERIAL_PROCESS}
    robot = ap.load_robot("pa10")
    ap.amsi(robot, robot.random_q(np.random.default_rng(0), 512))  # multi-threaded kernel
    run = ap.simulate(ap.scenario("planar"), controller="multi-preview", duration_s=0.3)
    state["launched"] = parallel._is_initialized
    try:
        state["compiled"] = numba.njit(lambda x: x + 1)(1)  # numba reloads its config here
    except RuntimeError as exc:
        state["compiled"] = str(exc)
    state["steps"] = len(run.t)
    return state


if __name__ == "__main__":
    from dask.distributed import Client
    from amsip_pin.apps.sweeps import local_cluster

    with local_cluster(2) as cluster, Client(cluster) as client:
        print(json.dumps(list(client.run(probe).values())))
"""


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_local_cluster_workers_run_serial_and_numba_agrees_with_their_environment(tmp_path):
    """The workers get NUMBA_NUM_THREADS=1 after the spawned interpreter has imported the
    main module (here a script that imports amsip_pin, as `amsip-pin` does) and so numba:
    without the worker preload numba kept the core count, a batched call launched that many
    threads, and the next compilation raised 'Cannot set NUMBA_NUM_THREADS to a different
    value once the threads have been launched' (bench-scenes --workers 2)."""
    script = tmp_path / "probe.py"
    script.write_text(_WORKER_PROBE)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)}
    env.pop("NUMBA_NUM_THREADS", None)
    res = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=240, env=env,
        cwd=tmp_path, check=False,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    states = json.loads(res.stdout.strip().splitlines()[-1])
    want = {"env": "1", "config": 1, "serial": True, "launched": False, "compiled": 2, "steps": 11}
    assert states == [want, want]


def _write_spec(path: Path, runs: int, duration_s: float) -> Path:
    text = (
        '[fixed]\nscenario = "planar"\ncontroller = "multi-preview"\n'
        f"duration_s = {duration_s}\n[grid]\nseed = {list(range(runs))}\n"
    )
    path.write_text(text)
    return path


def _sweep_cli(spec: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "amsip_pin.apps.cli",
            "sweep",
            str(spec),
            "--out",
            str(out),
            "--workers",
            "2",
            "--no-progress",
        ],  # fmt: skip
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _workers(proc: subprocess.Popen) -> list[psutil.Process]:
    """The dask worker processes (spawned by the nannies, which run in the sweep's process)."""
    kids = psutil.Process(proc.pid).children(recursive=True)
    return [k for k in kids if "spawn_main" in " ".join(k.cmdline())]


def _wait_until(state, what: str, timeout_s: float = 120.0) -> None:
    """Poll `state()` every 0.2 s until it is true; fail naming `what` after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while not state():
        if time.monotonic() > deadline:
            pytest.fail(f"no {what} after {timeout_s:.0f} s")
        time.sleep(0.2)


def _wait_for_first_rows(proc: subprocess.Popen, out: Path, workers: int = 2) -> None:
    """Wait until the sweep's worker processes exist and the table holds a finished run
    (the workers have imported the package and are taking runs)."""
    _wait_until(lambda: len(_workers(proc)) >= workers, f"{workers} worker processes")
    _wait_until(
        lambda: (out / "results.parquet").exists() or proc.poll() is not None,
        "finished run in the table",
    )


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_killing_a_worker_mid_sweep_loses_and_repeats_no_run(tmp_path):
    spec = _write_spec(tmp_path / "spec.toml", 80, 6.0)
    out = tmp_path / "out"
    proc = _sweep_cli(spec, out)
    try:
        _wait_for_first_rows(proc, out)
        victims = _workers(proc)
        assert victims, "no worker process found"
        assert proc.poll() is None, "the sweep ended before the kill"
        os.kill(victims[0].pid, signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, stderr[-2000:]
    df = pd.read_parquet(out / "results.parquet")
    assert len(df) == 80 and df.key.is_unique and set(df.status) == {"ok"}
    assert sorted(df.seed) == list(range(80))


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_sigint_stops_cleanly_keeping_what_finished(tmp_path):
    spec = _write_spec(tmp_path / "spec.toml", 300, 6.0)
    out = tmp_path / "out"
    proc = _sweep_cli(spec, out)
    try:
        _wait_for_first_rows(proc, out)
        assert proc.poll() is None, "the sweep ended before the signal"
        family = [psutil.Process(proc.pid), *psutil.Process(proc.pid).children(recursive=True)]
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130
    gone, alive = psutil.wait_procs(family, timeout=30)
    assert not alive, [p.pid for p in alive]
    rows = read_rows(out / "results.parquet")
    assert 0 < len(rows) < 300 and len({r["key"] for r in rows}) == len(rows)
    assert json.loads((out / "spec.json").read_text())["axes"] == ["seed"]


def test_sweep_report_writes_the_summary_plots_and_the_noise_claims(tmp_path):
    """A table made without a cluster (the same rows a worker returns)."""
    from amsip_pin.apps.sweeps import ResultsTable
    from amsip_pin.apps.sweeps.report import sweep_report

    spec = make_spec({"fixed": {"scenario": "planar", "controller": "predictive",
                                "duration_s": 0.6},
                      "grid": {"noise_std": [0.0, 0.01], "order": [1, 2], "h_s": [0.03, 0.06],
                               "seed": [0, 1]}})  # fmt: skip
    table = ResultsTable(tmp_path / "results.parquet")
    for s in spec.runs:
        table.add(run_row(s.to_dict()))
    table.flush()
    (tmp_path / "spec.json").write_text(json.dumps({"axes": list(spec.axes)}))
    written = sweep_report(tmp_path)
    names = {p.name for p in written}
    assert "summary.md" in names and "mean_amsip_vs_noise_std.png" in names
    assert any(n.startswith("heatmap_mean_amsip_") for n in names)
    text = (tmp_path / "summary.md").read_text()
    assert "16 runs: 16 ok" in text
    assert "| paper | 0.01 |" in text  # claims 3 and 4 judged at the noise level


def test_a_second_sweep_into_the_same_folder_is_refused(tmp_path):
    import fcntl

    with open(tmp_path / ".sweep.lock", "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(SweepError, match="another sweep is writing"):
            sweep(SMALL, tmp_path, progress=False)
