"""`amsip-pin bench-scenes`'s results (`amsip_pin.apps.studies.scenes` runs them): the
columns of a run's row and of the summary, the success thresholds, the summary per controller
x safety mode x task (`summarize`), the crashed runs (`crashes`), the pose-against-position
comparison (`pose_cost`) and the files written (`write_bench`: parquet, markdown, JSON)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...results import atomic_write_bytes, atomic_write_text
from . import _bench
from ._bench import crash_lines, parquet_bytes

#: Success: the hand within this of its path at every step [m] ...
SUCCESS_HAND_ERROR_M = 0.005
#: ... and, for the pose, within this of its orientation [rad].
SUCCESS_ANGLE_ERROR_RAD = 0.005
#: The hand tasks (`random_scenes`' task).
TASKS = ("position", "pose")
#: The columns of ``bench_scenes.parquet``, in order.
ROW_COLUMNS = (
    "robot",
    "scene",
    "scene_seed",
    "path",
    "n_obstacles",
    "obstacles",
    "controller",
    "safety",
    "task",
    "status",
    "error",
    "success",
    "contact",
    "self_contact",
    "min_clearance_m",
    "min_self_clearance_m",
    "floor_margin_m",
    "mean_amsip",
    "mean_manipulability",
    "mean_avoidance_axis",
    "rms_hand_error_m",
    "max_hand_error_m",
    "rms_orientation_error_rad",
    "max_orientation_error_rad",
    "period_ms_median",
    "period_ms_p95",
    "n_periods",
    "wall_s",
)
#: The columns of the summary (one row per controller x safety mode).
SUMMARY_COLUMNS = (
    "controller",
    "safety",
    "task",
    "runs",
    "errors",
    "success_pct",
    "contact_runs",
    "min_clearance_m",
    "min_self_clearance_m",
    "floor_margin_m",
    "mean_amsip",
    "mean_manipulability",
    "mean_avoidance_axis",
    "rms_hand_error_m",
    "max_orientation_error_rad",
    "period_ms_median",
    "period_ms_p95",
)
_METRICS = ROW_COLUMNS[ROW_COLUMNS.index("min_clearance_m") : ROW_COLUMNS.index("n_periods")]


@dataclass
class BenchResult:
    """The runs' rows, the summary rows, what was skipped, and where they were written."""

    rows: list[dict[str, Any]]
    summary: list[dict[str, Any]]
    info: dict[str, Any]
    paths: tuple[Path, ...] = ()


def summarize(rows: list[dict[str, Any]], periods: list[list[float]]) -> list[dict[str, Any]]:
    """One row per controller x safety mode (`SUMMARY_COLUMNS`), in the runs' order."""
    groups: dict[tuple[str, str, str], list[int]] = {}
    for i, r in enumerate(rows):
        groups.setdefault((r["controller"], r["safety"], r["task"]), []).append(i)
    return [
        _group_summary([rows[i] for i in idx], [periods[i] for i in idx]) for idx in groups.values()
    ]


def _group_summary(rows: list[dict[str, Any]], periods: list[list[float]]) -> dict[str, Any]:
    nan = float("nan")
    ok = [r for r in rows if r["status"] != "error"]
    times = np.concatenate([np.asarray(p, float) for p in periods] + [np.empty(0)])
    steps = np.array([r["n_periods"] for r in ok], float)
    rms = np.array([r["rms_hand_error_m"] for r in ok], float)
    return {
        "controller": rows[0]["controller"],
        "safety": rows[0]["safety"],
        "task": rows[0]["task"],
        "runs": len(rows),
        "errors": sum(r["status"] != "ok" for r in rows),
        "success_pct": 100.0 * sum(r["success"] for r in rows) / len(rows),
        "contact_runs": sum(bool(r["contact"] or r["self_contact"]) for r in ok),
        "min_clearance_m": min((r["min_clearance_m"] for r in ok), default=nan),
        "min_self_clearance_m": min((r["min_self_clearance_m"] for r in ok), default=nan),
        "floor_margin_m": min((r["floor_margin_m"] for r in ok), default=nan),
        "mean_amsip": float(np.mean([r["mean_amsip"] for r in ok])) if ok else nan,
        "mean_manipulability": (
            float(np.mean([r["mean_manipulability"] for r in ok])) if ok else nan
        ),
        "mean_avoidance_axis": (
            float(np.mean([r["mean_avoidance_axis"] for r in ok])) if ok else nan
        ),
        "rms_hand_error_m": float(np.sqrt(np.sum(steps * rms**2) / steps.sum())) if ok else nan,
        "max_orientation_error_rad": (
            float(max(r["max_orientation_error_rad"] for r in ok)) if ok else nan
        ),
        "period_ms_median": float(np.percentile(times, 50)) if times.size else nan,
        "period_ms_p95": float(np.percentile(times, 95)) if times.size else nan,
    }


def crashes(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The distinct errors of the `crashed` rows, most frequent first: error, runs, and
    the first run's scene, controller and safety mode (`_bench.crashes`)."""
    return _bench.crashes(rows, lambda r: f"scene {r['scene']}")


def write_bench(out: Path, result: BenchResult) -> tuple[Path, ...]:
    """bench_scenes.parquet, bench_scenes.md and bench_scenes.json in `out` (atomically)."""
    return (
        atomic_write_bytes(out / "bench_scenes.parquet", parquet_bytes(result.rows, ROW_COLUMNS)),
        atomic_write_text(out / "bench_scenes.md", bench_markdown(result)),
        atomic_write_text(
            out / "bench_scenes.json",
            json.dumps({"summary": result.summary, "info": result.info}, indent=1),
        ),
    )


def summary_table(summary: list[dict[str, Any]]) -> str:
    """The summary as a markdown table (clearances and errors in mm)."""
    lines = [
        "| controller | safety | task | runs | success % | runs in contact | "
        "min clearance [mm] | min self clearance [mm] | floor margin [mm] | mean AMSIP | "
        "mean manipulability | RMS hand error [mm] | max orientation error [mrad] | "
        "ms / period median | ms / period p95 |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        err = f" ({s['errors']} failed)" if s["errors"] else ""
        lines.append(
            f"| {s['controller']} | {s['safety']} | {s['task']} | {s['runs']}{err} | "
            f"{s['success_pct']:.0f} | {s['contact_runs']} | {s['min_clearance_m'] * 1e3:.1f} | "
            f"{s['min_self_clearance_m'] * 1e3:.1f} | {s['floor_margin_m'] * 1e3:.1f} | "
            f"{s['mean_amsip']:.4f} | {s['mean_manipulability']:.4f} | "
            f"{s['rms_hand_error_m'] * 1e3:.3f} | {s['max_orientation_error_rad'] * 1e3:.2f} | "
            f"{s['period_ms_median']:.3f} | {s['period_ms_p95']:.3f} |"
        )
    return "\n".join(lines)


def pose_cost(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per controller x safety mode, the pose task against the position task over the
    scenes where both ran without error: scenes, success of each, and the mean over those
    scenes of each run's mean AMSIP and mean manipulability (and their ratio pose /
    position)."""
    by: dict[tuple[str, str, int], dict[str, dict[str, Any]]] = {}
    for r in rows:
        by.setdefault((r["controller"], r["safety"], r["scene"]), {})[r["task"]] = r
    groups: dict[tuple[str, str], list[dict[str, dict[str, Any]]]] = {}
    for (c, m, _), tasks in by.items():
        if all(t in tasks and tasks[t]["status"] != "error" for t in TASKS):
            groups.setdefault((c, m), []).append(tasks)
    out = []
    for (c, m), pairs in groups.items():
        entry: dict[str, Any] = {"controller": c, "safety": m, "scenes": len(pairs)}
        for t in TASKS:
            entry[f"success_pct_{t}"] = 100.0 * np.mean([p[t]["success"] for p in pairs])
            for what in ("mean_amsip", "mean_manipulability", "mean_avoidance_axis"):
                entry[f"{what}_{t}"] = float(np.mean([p[t][what] for p in pairs]))
            entry[f"min_clearance_m_{t}"] = float(min(p[t]["min_clearance_m"] for p in pairs))
        for what in ("mean_amsip", "mean_manipulability", "mean_avoidance_axis"):
            base = entry[f"{what}_position"]
            entry[f"{what}_ratio"] = entry[f"{what}_pose"] / base if base > 0 else float("nan")
        out.append(entry)
    return out


def pose_cost_table(cost: list[dict[str, Any]]) -> str:
    """`pose_cost` as a markdown table."""
    lines = [
        "| controller | safety | scenes | success % position / pose | min clearance [mm] "
        "position / pose | avoidance axis [m/rad] position / pose | pose / position | "
        "mean AMSIP position / pose | manipulability position / pose |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for e in cost:
        lines.append(
            f"| {e['controller']} | {e['safety']} | {e['scenes']} | "
            f"{e['success_pct_position']:.0f} / {e['success_pct_pose']:.0f} | "
            f"{e['min_clearance_m_position'] * 1e3:.1f} / {e['min_clearance_m_pose'] * 1e3:.1f} | "
            f"{e['mean_avoidance_axis_position']:.4f} / {e['mean_avoidance_axis_pose']:.4f} | "
            f"{e['mean_avoidance_axis_ratio']:.3f} | "
            f"{e['mean_amsip_position']:.4f} / {e['mean_amsip_pose']:.4f} | "
            f"{e['mean_manipulability_position']:.4f} / {e['mean_manipulability_pose']:.4f} |"
        )
    return "\n".join(lines)


def bench_markdown(result: BenchResult) -> str:
    """bench_scenes.md: the summary, what was skipped, the scenes and the settings."""
    info = result.info
    paths = [s["path"] for s in info["scenes"]]
    counts = [len(s["obstacles"]) for s in info["scenes"]]
    kinds = [k for s in info["scenes"] for k in s["obstacles"]]
    text = [
        f"# bench-scenes: {info['n']} random {info['robot']} scenes, seed {info['seed']}, "
        f"{info.get('plant', 'kinematic')} plant",
        "",
        f"{info['runs']} runs in {info['wall_s']:.1f} s ({info['workers']} worker(s); scenes "
        f"generated in {info['scene_generation_s']:.2f} s). Success: no contact (the whole "
        "body's clearance to the scene and between its allowed self pairs > 0 at every step, "
        "from the URDF's collision geometry) and the hand within "
        f"{SUCCESS_HAND_ERROR_M * 1e3:.0f} mm of its path throughout (for the pose, within "
        f"{SUCCESS_ANGLE_ERROR_RAD * 1e3:.0f} mrad of its orientation too). Runs in contact: "
        "with the scene or with itself. Clearances: the minimum over the runs; floor margin: "
        "the smallest min_t clearance(t) - min(d_safe, clearance(0)) (below 0: under what the "
        "safety layer keeps); RMS hand error: over every step of every run; ms per control "
        "period: over every period of every run.",
        "",
        summary_table(result.summary),
        "",
    ]
    cost = pose_cost(result.rows)
    if cost:
        text += [
            "Pose against position, over the scenes where both tasks ran (means over those "
            "scenes of each run's mean; the avoidance axis is comparable across the tasks, "
            "AMSIP is not: its shape indices multiply each link point's p_i largest "
            "semi-axes, p_i its generic rank under the task):",
            "",
            pose_cost_table(cost),
            "",
        ]
    text += [f"- {m}" for m in info["skipped"]]
    text += [f"- {m}" for m in crash_lines(info)]
    text += [
        "",
        f"Scenes: {paths.count('LinePath')} lines, {paths.count('ArcPath')} arcs; "
        + ", ".join(f"{counts.count(k)} with {k} obstacle(s)" for k in range(1, 5))
        + "; "
        + ", ".join(f"{kinds.count(k)} {k.lower()}(s)" for k in _kinds_listed(kinds))
        + ".",
        "",
        "Controller settings beyond the SimSettings defaults: "
        + (
            ", ".join(f"{c} {json.dumps(v)}" for c, v in info["controller_settings"].items() if v)
            or "none"
        )
        + ". Per-run rows: bench_scenes.parquet.",
        "",
    ]
    return "\n".join(text)


def _kinds_listed(kinds: list[str]) -> list[str]:
    """The primitive kinds a report counts: the random scenes' three, and Cylinder if any."""
    return ["Sphere", "Box", "Capsule"] + (["Cylinder"] if "Cylinder" in kinds else [])


__all__ = [
    "ROW_COLUMNS",
    "SUCCESS_ANGLE_ERROR_RAD",
    "SUCCESS_HAND_ERROR_M",
    "SUMMARY_COLUMNS",
    "TASKS",
    "BenchResult",
    "bench_markdown",
    "crash_lines",
    "crashes",
    "pose_cost",
    "pose_cost_table",
    "summarize",
    "summary_table",
    "write_bench",
]
