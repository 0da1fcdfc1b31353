"""The text report of `amsip-pin bench`: one printer per benchmark, in the report's order."""

from __future__ import annotations

import functools
import json
from collections.abc import Callable

from . import paired as _paired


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


def _report_controller_step(r: dict) -> None:
    print(f"\nController.step latency [ms] in a zero-order-hold loop ({r['steps']} steps)")
    print(f"{'robot':<6} {'controller':<14} {'safety':<6} {'p50':>7} {'p99':>7}")
    for row in r["rows"]:
        print(f"{row['robot']:<6} {row['controller']:<14} {str(row['safety']):<6} "
              f"{row['p50_ms']:>7.3f} {row['p99_ms']:>7.3f}")  # fmt: skip
    print(f"simulate period (predictive + GA, PA10, same run): {r['simulate_period_ms']:.3f} ms")
    for row in r.get("headline", []):
        target = r["targets_ms"][row["robot"]]
        meets = row["p50_ms"] <= target["p50"] and row["p99_ms"] <= target["p99"]
        mode = "realtime" if row["realtime"] else "plain"
        print(
            f"{row['robot']:<6} predictive + Kalman + GA + safety, {mode:<8} "
            f"({row['periods']} periods): p50 {row['p50_ms']:.3f} p99 {row['p99_ms']:.3f} "
            f"max {row['max_ms']:.3f} ms; target p50 <= {target['p50']}, p99 <= "
            f"{target['p99']}: {meets}"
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


#: How `print_report` prints a benchmark's result, in this order (the others as JSON).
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
