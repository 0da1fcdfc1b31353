"""The paired benchmarks against a baseline revision (`baseline`), with the targets of the
evaluator's vector-unit rewrite: all at NUMBA_NUM_THREADS=1 unless a row says otherwise,
each pair A (baseline) then B (this tree), ratio > 1 when B is faster.

    baseline_evaluator      rows/s of `PopulationEvaluator.evaluate`, P = 64 / 1024 / 16384,
                            1 thread (serial kernel) and 2 threads (parallel=True)
    baseline_ga             one GA generation, 3 x 64 on PA10 + scene, median ms
    baseline_control_period predictive-2 on `straight`, ms per simulated period
    baseline_reproduce      `amsip-pin reproduce` wall time and peak memory (not with --quick)
    baseline_first_call     import + first `ap.amsi` + first GA steps, cold numba cache (an
                            empty NUMBA_CACHE_DIR) and warm (the same one again)
    baseline_amsip          AMSIP of one seeded population (P = 4096) from both trees: the
                            largest relative difference |a - b| / max(|a|, 1e-300)
"""

from __future__ import annotations

import shutil
import sys
from typing import Any

import numpy as np

from .baseline import (
    BASELINE_BENCHMARKS,
    ChildError,
    Session,
    metric,
    paired_benchmark,
    run_process,
    session_meta,
    tree_pss_mb,
)

#: The targets of the rewrite (B against A, median ratio; bounds for B alone).
TARGETS = {
    "evaluator_ratio": 1.5,
    "ga_ratio": 2.0,
    "control_period_ratio": 2.0,
    "reproduce_ratio": 2.0,
    "reproduce_MB": 500.0,
    "amsip_oracle_abs_diff": 1e-10,
    "cold_first_call_s": 10.0,
    "pa10_step_p50_ms": 0.25,
    "pa10_step_p99_ms": 0.5,
    "panda_step_p50_ms": 0.5,
    "panda_step_p99_ms": 1.0,
}

#: The compile notice of the kernels (`_kernel.jit`), counted in the children's stderr.
NOTICE = "compiling kernels"


@paired_benchmark("baseline_evaluator")
def bench_baseline_evaluator(s: Session) -> dict:
    """Rows/s at P = 64, 1024, 16384: 1 thread (serial kernel), 2 threads (parallel)."""
    reps, min_time = (5, 0.05) if s.quick else (10, 0.2)
    Ps = [64, 1024, 16384]
    rows = []
    for threads in (1, 2):
        specs = [
            {"kind": "evaluator", "P": P, "parallel": threads > 1, "repeats": reps,
             "min_time": min_time}
            for P in Ps
        ]  # fmt: skip
        for P, pairs in zip(Ps, s.paired(specs, threads=threads), strict=True):
            a = [pa["rows_per_s"] for pa, _ in pairs]
            b = [pb["rows_per_s"] for _, pb in pairs]
            target = TARGETS["evaluator_ratio"] if threads == 1 else None
            name = f"evaluator P={P}, {threads} thread{'s' * (threads > 1)}"
            rows.append({**metric(name, "rows/s", a, b, True, target), "P": P, "threads": threads})
    one = [r for r in rows if r["threads"] == 1]
    return {
        **session_meta(s),
        "metrics": rows,
        "target_evaluator_ratio": TARGETS["evaluator_ratio"],
        "meets_evaluator": all(r["meets"] for r in one),
        "evaluator_1thread_median_ratio": float(np.median([r["median_ratio"] for r in one])),
    }


@paired_benchmark("baseline_ga")
def bench_baseline_ga(s: Session) -> dict:
    """One GA generation, 3 x 64 on PA10 + scene (as `ga_generation`): the median ms of
    each block of generations."""
    (pairs,) = s.paired([{"kind": "ga", "generations": 100 if s.quick else 200}])
    a, b = [x["median_ms"] for x, _ in pairs], [y["median_ms"] for _, y in pairs]
    row = metric("GA generation 3 x 64", "ms", a, b, False, TARGETS["ga_ratio"])
    return {
        **session_meta(s),
        "metrics": [row],
        "target_ga_ratio": TARGETS["ga_ratio"],
        "meets_ga": row["meets"],
    }


@paired_benchmark("baseline_control_period")
def bench_baseline_control_period(s: Session) -> dict:
    """Predictive-2 on `straight` (as `control_period`): ms per simulated control period,
    a 3-s run minus a 0.3-s run per block."""
    (pairs,) = s.paired([{"kind": "control_period", "long_s": 3.0, "short_s": 0.3}])
    a, b = [x["median_ms"] for x, _ in pairs], [y["median_ms"] for _, y in pairs]
    row = metric("control period predictive-2", "ms", a, b, False, TARGETS["control_period_ratio"])
    return {
        **session_meta(s),
        "metrics": [row],
        "target_control_period_ratio": TARGETS["control_period_ratio"],
        "meets_control_period": row["meets"],
    }


def _reproduce_once(s: Session, tree: Any, i: int) -> tuple[float, float]:
    """Wall time [s] and peak memory [MB] (Pss of its process tree) of one `reproduce`."""
    out = s.work / f"reproduce-{tree.label}-{i}"
    cmd = [
        sys.executable,
        "-m",
        "amsip_pin.apps.cli",
        "reproduce",
        "--out",
        str(out),
        "--no-progress",
    ]
    s.log.append((tree.label, "reproduce"))
    rc, _, err, wall, peak = run_process(cmd, s.env(tree, 1), s.work, 3600.0, tree_pss_mb)
    shutil.rmtree(out, ignore_errors=True)
    if rc != 0:
        raise ChildError(f"reproduce on tree {tree.label} failed (exit {rc}): {err[-800:]}")
    return wall, peak


@paired_benchmark("baseline_reproduce")
def bench_baseline_reproduce(s: Session) -> dict:
    """`amsip-pin reproduce` wall time and peak memory, A B A B (not with --quick)."""
    if s.quick:
        return {**session_meta(s), "skipped": "use the full benchmark (no --quick)"}
    s.warm(s.a)
    s.warm(s.b)
    runs = [(_reproduce_once(s, s.a, i), _reproduce_once(s, s.b, i)) for i in range(s.runs)]
    wall = metric(
        "reproduce wall time",
        "s",
        [a[0] for a, _ in runs],
        [b[0] for _, b in runs],
        False,
        TARGETS["reproduce_ratio"],
    )
    mem = metric(
        "reproduce peak memory", "MB", [a[1] for a, _ in runs], [b[1] for _, b in runs], False
    )
    return {
        **session_meta(s),
        "metrics": [wall, mem],
        "target_reproduce_ratio": TARGETS["reproduce_ratio"],
        "target_reproduce_MB": TARGETS["reproduce_MB"],
        "meets_reproduce_ratio": wall["meets"],
        "meets_reproduce_MB": max(mem["B"]) <= TARGETS["reproduce_MB"],
    }


@paired_benchmark("baseline_first_call")
def bench_baseline_first_call(s: Session) -> dict:
    """Two first calls in fresh processes, each with an empty NUMBA_CACHE_DIR (cold:
    compiling) and again with the same one (warm: loading): import + first `ap.amsi` + first
    GA steps, and import + a first ``ap.simulate("straight", duration_s=0.3)`` (issue 31's,
    the one the target is for)."""
    n = s.runs
    kinds = ("first_call", "first_simulate")
    samples: dict[str, list[dict]] = {
        f"{k}_{t}_{c}": [] for k in kinds for t in "AB" for c in ("cold", "warm")
    }
    for i in range(n):
        for kind in kinds:
            for tree in (s.a, s.b):
                cache = s.work / f"{kind}-{tree.label}-{i}"
                cache.mkdir()
                for label in ("cold", "warm"):
                    res = s.child(tree, {"kind": kind}, numba_cache=cache)
                    err = res.pop("stderr").splitlines()
                    res["notices"] = sum(NOTICE in line for line in err)
                    samples[f"{kind}_{tree.label}_{label}"].append(res)
                shutil.rmtree(cache, ignore_errors=True)
    rows = [
        metric(
            f"{kind}, {c} cache",
            "s",
            [r["total_s"] for r in samples[f"{kind}_A_{c}"]],
            [r["total_s"] for r in samples[f"{kind}_B_{c}"]],
            False,
        )
        for kind in kinds
        for c in ("cold", "warm")
    ]
    cold_b = rows[2]["B_median"]  # first_simulate, cold
    return {
        **session_meta(s),
        "metrics": rows,
        "samples": samples,
        "B_cold_notices": [r["notices"] for r in samples["first_simulate_B_cold"]],
        "B_warm_notices": [r["notices"] for r in samples["first_simulate_B_warm"]],
        "target_cold_first_call_s": TARGETS["cold_first_call_s"],
        "meets_cold_first_call": cold_b <= TARGETS["cold_first_call_s"],
    }


@paired_benchmark("baseline_amsip")
def bench_baseline_amsip(s: Session) -> dict:
    """AMSIP of one seeded population (PA10 + scene, P = 4096) from both trees' serial
    kernels and the numpy oracle: each tree's largest |kernel - oracle| (the target: the
    tests' tolerance, tests/test_evaluator.py) and the largest relative difference between
    the trees, a = baseline."""
    P, seed = 4096, 20240611
    values, oracle = {}, {}
    for tree in (s.a, s.b):
        path = s.work / f"amsip-{tree.label}.npy"
        opath = s.work / f"oracle-{tree.label}.npy"
        spec = {"kind": "amsip", "P": P, "seed": seed, "out": str(path), "oracle_out": str(opath)}
        s.ask(tree, spec)
        values[tree.label], oracle[tree.label] = np.load(path), np.load(opath)
    a, b = values["A"], values["B"]
    rel = np.abs(a - b) / np.maximum(np.abs(a), 1e-300)
    worst = float(np.max(rel)) if rel.size else 0.0
    to_oracle = {k: float(np.max(np.abs(values[k] - oracle[k]))) for k in ("A", "B")}
    target = TARGETS["amsip_oracle_abs_diff"]
    return {
        **session_meta(s),
        "P": P,
        "seed": seed,
        "max_rel_diff": worst,
        "max_abs_diff": float(np.max(np.abs(a - b))),
        "values_differing": int(np.count_nonzero(a != b)),
        "bit_identical": bool(np.array_equal(a, b)),
        "oracle_abs_diff_a": to_oracle["A"],
        "oracle_abs_diff_b": to_oracle["B"],
        "target_amsip_oracle_abs_diff": target,
        "meets_amsip": to_oracle["B"] <= target,
    }


@paired_benchmark("baseline_controller_step")
def bench_baseline_controller_step(s: Session) -> dict:
    """`Controller.step` p50, p99 and max over 10,000 periods (1,000 with --quick) on the
    PA10 (predictive + Kalman + GA + safety, `straight`) and the Panda (the same law, pose
    task, whole-body safety, 4 obstacles), A B A B; this tree also in `Controller.realtime`."""
    periods = 1000 if s.quick else 10_000
    rows, meets = [], {}
    for robot in ("pa10", "panda"):
        (pairs,) = s.paired([{"kind": "controller_step", "robot": robot, "periods": periods}])
        for stat in ("p50_ms", "p99_ms", "max_ms"):
            a = [x["plain"][stat] for x, _ in pairs]
            b = [y["plain"][stat] for _, y in pairs]
            name = f"{robot} step {stat[:-3]}"
            rows.append({**metric(name, "ms", a, b, False, None), "robot": robot})
            rt = [y["realtime"][stat] for _, y in pairs if "realtime" in y]
            if rt:
                rows.append(
                    {**metric(f"{name} realtime", "ms", a, rt, False, None), "robot": robot}
                )
            key = f"{robot}_step_{stat}"
            if key in TARGETS:
                best = float(np.median(rt if rt else b))
                meets[key] = {
                    "B_ms": best,
                    "target_ms": TARGETS[key],
                    "meets": best <= TARGETS[key],
                }
    return {**session_meta(s), "periods": periods, "metrics": rows, "targets": meets}


def _num(v: float) -> str:
    return f"{v:,.0f}" if abs(v) >= 1000 else f"{v:.4g}"


def report_baseline(name: str, r: dict) -> None:
    """Print one paired benchmark's rows: medians of A and B, the per-pair ratios, the
    median ratio and the target."""
    sha = str(r.get("baseline_sha"))[:12]
    print(f"\n{name}: this tree (B) against {r.get('baseline')} ({sha}); ratio > 1: B faster")
    for note in r.get("notes", []):
        print(f"  note: {note}")
    if "error" in r or "skipped" in r:
        print(f"  {r.get('error') or r.get('skipped')}")
        return
    for row in r.get("metrics", []):
        ratios = " ".join(f"{x:.2f}" for x in row["ratios"])
        target = f", target >= {row['target_ratio']}: {row['meets']}" if "meets" in row else ""
        print(
            f"  {row['name']:<30} A {_num(row['A_median']):>9}  B {_num(row['B_median']):>9} "
            f"{row['unit']:<6} median {row['median_ratio']:.2f}x{target}; pairs {ratios}"
        )
    for key, value in r.items():
        if key.startswith(("meets_", "oracle_abs")) or key in ("max_rel_diff", "bit_identical"):
            print(f"  {key}: {value}")
    for key, t in r.get("targets", {}).items():
        print(f"  {key}: B {t['B_ms']:.3f} ms, target <= {t['target_ms']}: {t['meets']}")


#: The paired benchmarks, in their order.
BASELINE_NAMES = tuple(BASELINE_BENCHMARKS)
