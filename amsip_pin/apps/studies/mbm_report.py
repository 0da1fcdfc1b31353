"""`amsip-pin bench-mbm`'s report (`amsip_pin.apps.studies.mbm` runs the problems): the
summary per controller x safety mode (`summarize`), success and contacts per scene
(`per_scene`), why the runs fail (`failures`), the Markdown page, the figures, and the files,
written together at the end (`finish`)."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from ...results import atomic_write_bytes, ensure_folder
from . import _bench
from ._bench import crash_lines, parquet_bytes
from .scenes_report import BenchResult

#: robometrics' success: the final hand position within this of the goal's [m] ...
SUCCESS_POSITION_M = 0.01
#: ... and, for the 15-degree success, the final orientation within this [rad].
SUCCESS_ANGLE_RAD = float(np.radians(15.0))
#: A failed run held at d_safe (by the safety layer or a law's own dampers) whose final
#: clearance (scene or self) is within this of d_safe [m] stalled at the obstacle (1 mm: the
#: Panda's adjacent links sit 21.3-21.8 mm apart at rest, never held).
STALL_MARGIN_M = 0.001
#: A failed run with a joint within this of its stop at the end [rad] (the joint dampers'
#: stop, 0.05 rad inside the limit, with ``limits="urdf"``) is held by the limit.
AT_LIMIT_RAD = 1e-3
#: Why a posed problem fails (`failure` column), in the order they are tested.
FAILURES = ("crashed", "no_plan", "error", "contact", "joint_limits", "stalled",
            "local_minimum", "orientation")  # fmt: skip
#: The columns of ``bench_mbm.parquet``, in order (module docstring).
ROW_COLUMNS = (
    "robot", "model", "scene", "problem", "controller", "safety", "mode", "status", "error",
    "success_1cm", "success_1cm_15deg", "failure", "env_contact", "self_contact",
    "limit_violation", "min_clearance_m", "min_self_clearance_m", "final_clearance_m",
    "final_self_clearance_m", "final_limit_margin_rad", "final_position_error_m",
    "final_orientation_error_rad", "time_to_1cm_s", "hand_path_m", "joint_path_rad",
    "mean_amsip", "ms_per_step", "planning_s", "n_steps", "wall_s",
)  # fmt: skip
#: The judged columns (NA for a problem not posed).
JUDGED = ("success_1cm", "success_1cm_15deg", "env_contact", "self_contact", "limit_violation")
#: The columns of the summary (one row per controller x safety mode).
SUMMARY_COLUMNS = (
    "controller", "safety", "problems", "posed", "success_1cm_pct", "success_1cm_15deg_pct",
    "env_contact_runs", "self_contact_runs", "limit_violation_runs", "errors", "crashed",
    "median_final_position_error_m", "median_time_to_1cm_s", "min_clearance_m", "mean_amsip",
    "ms_per_step",
)  # fmt: skip
#: The figures of the report.
FIGURES = ("success_by_scene.png", "contacts_by_scene.png")


def _pairs(rows: list[dict[str, Any]]) -> dict[tuple[str, str], list[dict[str, Any]]]:
    """The rows by (controller, safety mode), in the order they first come."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["controller"], r["safety"]), []).append(r)
    return groups


def _posed(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows of problems posed (run, whatever came of it)."""
    return [r for r in rows if r["status"] in ("ok", "error", "crashed")]


def _pct(rows: list[dict[str, Any]], column: str) -> float:
    return 100.0 * sum(bool(r[column]) for r in rows) / len(rows) if rows else float("nan")


def _median(values: list[float]) -> float:
    finite = [v for v in values if np.isfinite(v)]
    return float(np.median(finite)) if finite else float("nan")


def summarize(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per controller x safety mode (`SUMMARY_COLUMNS`): success rates over the
    problems posed; contacts, limits and the numbers over the runs that finished."""
    out = []
    for (c, m), group in _pairs(rows).items():
        posed = _posed(group)
        done = [r for r in posed if r["status"] == "ok"]
        out.append({
            "controller": c,
            "safety": m,
            "problems": len(group),
            "posed": len(posed),
            "success_1cm_pct": _pct(posed, "success_1cm"),
            "success_1cm_15deg_pct": _pct(posed, "success_1cm_15deg"),
            "env_contact_runs": sum(r["env_contact"] for r in done),
            "self_contact_runs": sum(r["self_contact"] for r in done),
            "limit_violation_runs": sum(r["limit_violation"] for r in done),
            "errors": sum(r["status"] == "error" for r in posed),
            "crashed": sum(r["status"] == "crashed" for r in posed),
            "median_final_position_error_m": _median([r["final_position_error_m"] for r in done]),
            "median_time_to_1cm_s": _median([r["time_to_1cm_s"] for r in done]),
            "min_clearance_m": min((r["min_clearance_m"] for r in done), default=float("nan")),
            "mean_amsip": float(np.mean([r["mean_amsip"] for r in done])) if done else np.nan,
            "ms_per_step": float(np.mean([r["ms_per_step"] for r in done])) if done else np.nan,
        })  # fmt: skip
    return out


def per_scene(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per scene x controller x safety mode: problems posed, success % at 1 cm and at 1 cm
    + 15 degrees, and the runs in contact (scene or self)."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in _posed(rows):
        groups.setdefault((r["scene"], r["controller"], r["safety"]), []).append(r)
    return [
        {
            "scene": s, "controller": c, "safety": m, "posed": len(g),
            "success_1cm_pct": _pct(g, "success_1cm"),
            "success_1cm_15deg_pct": _pct(g, "success_1cm_15deg"),
            "contact_runs": sum(bool(r["env_contact"] or r["self_contact"]) for r in g),
        }
        for (s, c, m), g in groups.items()
    ]  # fmt: skip


def failures(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per controller x safety mode, the posed problems failing ``success_1cm_15deg`` by
    their `failure` class (`FAILURES`)."""
    out = []
    for (c, m), group in _pairs(rows).items():
        posed = _posed(group)
        counts = {f: sum(r["failure"] == f for r in posed) for f in FAILURES}
        out.append({"controller": c, "safety": m, "posed": len(posed), **counts})
    return out


def crashes(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The distinct errors of the crashed runs, each with its first problem (`_bench`)."""
    return _bench.crashes(rows, lambda r: f"{r['scene']}/{r['problem']}")


# ----- markdown ---------------------------------------------------------------------------------


def _f(x: float, spec: str = ".0f", scale: float = 1.0) -> str:
    """`x` * `scale` formatted, "–" for NaN (nothing measured)."""
    return "–" if not np.isfinite(x) else f"{x * scale:{spec}}"


def _mm(x: float) -> str:
    return _f(x, ".1f", 1e3)


def summary_table(summary: list[dict[str, Any]]) -> str:
    """The summary as a Markdown table (distances in mm)."""
    lines = [
        "| controller | safety | posed | success 1 cm % | success 1 cm + 15° % | env contact | "
        "self contact | limit violation | errors | crashed | median final error [mm] | "
        "median time to 1 cm [s] | min clearance [mm] | mean AMSIP | ms / step |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        lines.append(
            f"| {s['controller']} | {s['safety']} | {s['posed']} | {_f(s['success_1cm_pct'])} | "
            f"{_f(s['success_1cm_15deg_pct'])} | {s['env_contact_runs']} | "
            f"{s['self_contact_runs']} | {s['limit_violation_runs']} | {s['errors']} | "
            f"{s['crashed']} | {_mm(s['median_final_position_error_m'])} | "
            f"{_f(s['median_time_to_1cm_s'], '.2f')} | {_mm(s['min_clearance_m'])} | "
            f"{_f(s['mean_amsip'], '.4f')} | {_f(s['ms_per_step'], '.2f')} |"
        )
    return "\n".join(lines)


def scene_table(scenes: list[dict[str, Any]], column: str = "success_1cm_pct") -> str:
    """`column` of `per_scene` as a Markdown table: a row per scene, a column per
    controller x safety mode."""
    if not scenes:
        return "No problem was posed."
    pairs = list(dict.fromkeys((e["controller"], e["safety"]) for e in scenes))
    names = list(dict.fromkeys(e["scene"] for e in scenes))
    cell = {(e["scene"], e["controller"], e["safety"]): e for e in scenes}
    lines = [
        "| scene | posed | " + " | ".join(f"{c} {m}" for c, m in pairs) + " |",
        "|---|---|" + "---|" * len(pairs),
    ]
    for s in names:
        posed = max(cell[(s, *p)]["posed"] for p in pairs if (s, *p) in cell)
        vals = [cell.get((s, *p), {}).get(column, float("nan")) for p in pairs]
        lines.append(f"| {s} | {posed} | " + " | ".join(_f(v) for v in vals) + " |")
    return "\n".join(lines)


def failure_table(fails: list[dict[str, Any]]) -> str:
    """`failures` as a Markdown table."""
    lines = [
        "| controller | safety | posed | " + " | ".join(f.replace("_", " ") for f in FAILURES)
        + " |",
        "|---|---|---|" + "---|" * len(FAILURES),
    ]  # fmt: skip
    for e in fails:
        counts = " | ".join(str(e[f]) for f in FAILURES)
        lines.append(f"| {e['controller']} | {e['safety']} | {e['posed']} | {counts} |")
    return "\n".join(lines)


def bench_markdown(result: BenchResult) -> str:
    """bench_mbm.md: the summary, success and contacts per scene, the failure breakdown,
    the problems not posed, what was skipped or crashed, and the settings."""
    info, scenes = result.info, per_scene(result.rows)
    text = [
        f"# bench-mbm: MotionBenchMaker's {info['robot']} problems, model {info['model']}, "
        f"mode {info['mode']}",
        "",
        f"{info['problems']} problems ({', '.join(info['scenes'])}), {info['runs']} runs in "
        f"{info['wall_s']:.1f} s ({info['workers']} worker(s)"
        + (f", scheduler {info['scheduler']}" if info["scheduler"] else "")
        + f"; problems loaded and checked in {info['load_s']:.1f} s).",
        "",
        "Success (robometrics): the final hand position within 1 cm of the goal's, no "
        "contact of the whole body with the scene or with itself at any step (coal on the "
        "model's collision geometry: clearance < 0), no joint outside its limits; also "
        "with the final orientation within 15°. Rates over the problems posed; a run that "
        "raised (error, crashed) fails. Contacts, limits and the numbers: over the runs that "
        "finished.",
        "",
        summary_table(result.summary),
        "",
        "## Success per scene (1 cm), %",
        "",
        scene_table(scenes),
        "",
        "## Runs in contact per scene (scene or self)",
        "",
        scene_table(scenes, "contact_runs"),
        "",
        "## Why it fails (1 cm + 15°)",
        "",
        "contact: the scene or itself touched; joint limits: a joint outside its range, or "
        f"short of the goal (≥ 1 cm) with a joint within {AT_LIMIT_RAD * 1e3:.0f} mrad of where "
        "the joint dampers stop it at the end (50 mrad inside the limit); stalled: short of "
        "the goal with the safety layer on (or a law with its own dampers: neo, pink) and "
        "the final clearance to the scene or between "
        f"self pairs within {STALL_MARGIN_M * 1e3:.0f} mm of d_safe = "
        f"{info['d_safe_m'] * 1e3:.0f} mm (the arm held at an obstacle); local minimum: "
        "short of the goal otherwise (clearance well above d_safe, no limit reached); "
        "orientation: within 1 cm, not within 15°.",
        "",
        failure_table(failures(result.rows)),
        "",
    ]
    text += _not_posed(info)
    text += [f"- {m}" for m in info["skipped"]]
    text += [f"- {m}" for m in crash_lines(info)]
    text += [
        "",
        "Controller settings beyond the SimSettings defaults: "
        + (", ".join(f"{c} {json.dumps(v)}" for c, v in info["controller_settings"].items()
                     if v) or "none")
        + f"; for every run: {json.dumps(info['settings']) if info['settings'] else 'none'}. "
        "Per-run rows: bench_mbm.parquet; figures: " + ", ".join(FIGURES) + ".",
        "",
    ]  # fmt: skip
    return "\n".join(text)


def _not_posed(info: dict[str, Any]) -> list[str]:
    """The problems not posed to the model, by status."""
    bad = {s: k for s, k in info["statuses"].items() if s != "ok" and k}
    if not bad:
        return [f"Every problem is valid on {info['model']} (start and goal within the limits, "
                "free of collision).", ""]  # fmt: skip
    listed = ", ".join(f"{e['problem']} ({e['status']})" for e in info["not_posed"][:50])
    return [
        f"Not posed (invalid on {info['model']}, counted apart, outside the rates): "
        + ", ".join(f"{k} {s}" for s, k in bad.items()) + f". {listed}",
        "",
    ]  # fmt: skip


# ----- figures ----------------------------------------------------------------------------------


def scene_figure(
    scenes: list[dict[str, Any]], info: dict[str, Any], column: str, ylabel: str, top: float
) -> bytes:
    """A PNG: per safety mode of `info` a panel of grouped bars, `column` of `per_scene` per
    scene and controller, from 0 to `top` (empty bars where no problem was posed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    modes = list(dict.fromkeys(m for _, m in info["pairs"])) or info["safety"]
    names = info["scenes"]
    ctrls = list(dict.fromkeys(c for c, _ in info["pairs"]))
    cell = {(e["scene"], e["controller"], e["safety"]): e[column] for e in scenes}
    fig, axes = plt.subplots(1, len(modes), figsize=(5.5 * len(modes), 3.6), squeeze=False,
                             sharey=True)  # fmt: skip
    x, w = np.arange(len(names)), 0.8 / max(1, len(ctrls))
    for ax, m in zip(axes[0], modes, strict=True):
        for i, c in enumerate(ctrls):
            ax.bar(x + (i - (len(ctrls) - 1) / 2) * w,
                   [cell.get((s, c, m), np.nan) for s in names], w, label=c)  # fmt: skip
        ax.set_xticks(x, names, rotation=30, ha="right", fontsize=8)
        ax.set_title(f"safety {m}")
    axes[0][0].set_ylim(0.0, top)
    axes[0][0].set_ylabel(ylabel)
    axes[0][-1].legend(fontsize=7, loc="best")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


# ----- files ------------------------------------------------------------------------------------


def _json_safe(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """NaN as None (strict JSON)."""
    return [{k: (None if isinstance(v, float) and not np.isfinite(v) else v)
             for k, v in r.items()} for r in rows]  # fmt: skip


def finish(out: Path, rows: list[dict[str, Any]], info: dict[str, Any]) -> BenchResult:
    """The result of the bench's `rows`, its files made in memory first, then written to
    `out` (created now) each through a temporary file and a rename."""
    info["crashed"] = crashes(rows)
    result = BenchResult(rows, summarize(rows), info)
    scenes = per_scene(rows)
    report = {"summary": _json_safe(result.summary), "per_scene": scenes,
              "failures": failures(rows), "info": info}  # fmt: skip
    most = max([e["posed"] for e in scenes], default=1)
    files = {
        "bench_mbm.parquet": parquet_bytes(rows, ROW_COLUMNS, dict.fromkeys(JUDGED, "boolean")),
        "bench_mbm.md": bench_markdown(result).encode(),
        "bench_mbm.json": json.dumps(report, indent=1).encode(),
        FIGURES[0]: scene_figure(scenes, info, "success_1cm_pct", "success at 1 cm [%]", 100),
        FIGURES[1]: scene_figure(scenes, info, "contact_runs", "runs in contact", most),
    }
    folder = ensure_folder(out)
    result.paths = tuple(atomic_write_bytes(folder / name, data) for name, data in files.items())
    return result
