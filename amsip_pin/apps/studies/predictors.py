"""`amsip-pin study predictors`: which predictor makes predictive control work under noise.

Every predictor x order (paper, lagrange, lsq, kalman, model; 1, 2) drives the predictive
law on `straight` and `curve` at sigma in {0, 0.03} rad, h = 0.03 s, t~ = 0.3 s, p = 3,
over 5 seeds, at its default K_v and, where its loop is stable there, at K_v = 2 /s, beside
Multi-Preview at K_v = 2 /s. Measured per run: the noise gain (`noise_spread` / sigma), the
RMS error of the first preview point's prediction against the true future configuration
q(t + t~) and that of the no-motion guess q_meas(t), mean AMSIP, minimum clearance, RMS hand
error; per predictor the analytic noise gain, the default K_v and the stable K_v limit.

Writes ``predictors.md``, ``predictors.json``, ``predictors_tradeoff.png`` (prediction
error against noise gain) and ``predictors_fig21.png`` (the paper's Fig. 21, link 1 under
noise, for the best order-2 predictor).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...control.stability import default_gain, gain_limit
from ...results import Run, atomic_write_text, ensure_folder, save_figure, versions
from ...sim import metrics
from ...sim.settings import SimSettings
from ._stats import mean_std, pm

PREDICTORS = ("paper", "lagrange", "lsq", "kalman", "model")
ORDERS = (1, 2)
SCENARIOS = ("straight", "curve")
NOISES = (0.0, 0.03)
SEEDS = (0, 1, 2, 3, 4)
H_S, PREVIEW_S, N_PREVIEW = 0.03, 0.3, 3
#: The gain of the comparison (Multi-Preview's default).
K_V_COMMON = 2.0


@dataclass
class StudyResult:
    """The study's rows (mean and std over seeds) and where it wrote them."""

    rows: list[dict[str, Any]]
    predictors: list[dict[str, Any]]
    info: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> str:
        return json.dumps(
            {"rows": self.rows, "predictors": self.predictors, "info": self.info}, indent=1
        )


def _settings(controller: str, scenario: str, noise: float, seed: int, **kw: Any) -> dict:
    return dict(
        scenario=scenario,
        controller=controller,
        h_s=H_S,
        preview_s=PREVIEW_S,
        n_preview=N_PREVIEW,
        noise_std=noise,
        seed=seed,
        **kw,
    )


def predictor_facts(predictor: str, order: int, noise: float) -> dict[str, Any]:
    """Analytic noise gain (first preview point), default K_v and stable K_v limit."""
    s = SimSettings(
        controller="predictive",
        predictor=predictor,
        order=order,
        h_s=H_S,
        preview_s=PREVIEW_S,
        n_preview=N_PREVIEW,
        noise_std=noise,
    )
    est, offsets, w = s.make_estimator(), s.preview_offsets(), s.raw_weights()
    return {
        "predictor": predictor,
        "order": order,
        "noise_std": noise,
        "analytic_noise_gain": float(est.noise_gain(offsets)[0]),
        "K_v_default": default_gain(est, offsets, w),
        "K_v_limit": _finite(gain_limit(est, offsets, w)),
    }


def _finite(x: float) -> float | None:
    """None for an infinite limit (JSON has no infinity)."""
    return float(x) if np.isfinite(x) else None


def study_specs(seeds=SEEDS) -> list[tuple[str, dict[str, Any], dict[str, Any]]]:
    """(label, SimSettings keywords, row keys) of every run of the study."""
    specs = []
    facts = {
        (p, o, n): predictor_facts(p, o, n) for p in PREDICTORS for o in ORDERS for n in NOISES
    }
    for sc in SCENARIOS:
        for noise in NOISES:
            for seed in seeds:
                row = {"scenario": sc, "noise_std": noise}
                specs.append(
                    (
                        "multi-preview",
                        _settings("multi-preview", sc, noise, seed, K_v=K_V_COMMON),
                        {
                            **row,
                            "controller": "multi-preview",
                            "predictor": "-",
                            "order": 0,
                            "K_v_mode": "2",
                        },
                    )
                )
                for p in PREDICTORS:
                    for o in ORDERS:
                        base = {**row, "controller": "predictive", "predictor": p, "order": o}
                        kw = dict(predictor=p, order=o)
                        specs.append(
                            (
                                "predictive",
                                _settings("predictive", sc, noise, seed, **kw),
                                {**base, "K_v_mode": "default"},
                            )
                        )
                        f = facts[(p, o, noise)]
                        # at K_v = 2 where the loop is stable there (and 2 is not the default)
                        limit = np.inf if f["K_v_limit"] is None else f["K_v_limit"]
                        if limit > K_V_COMMON and f["K_v_default"] != K_V_COMMON:
                            specs.append(
                                (
                                    "predictive",
                                    _settings("predictive", sc, noise, seed, K_v=K_V_COMMON, **kw),
                                    {**base, "K_v_mode": "2"},
                                )
                            )
    return specs


def run_metrics(run: Run) -> dict[str, float]:
    """`sim.metrics.run_metrics` without the entries that do not apply (NaN)."""
    return {k: v for k, v in metrics.run_metrics(run).items() if np.isfinite(v)}


def _aggregate(groups: dict[tuple, list[dict]], keys: dict[tuple, dict]) -> list[dict]:
    rows = []
    for g, ms in groups.items():
        row = {**keys[g], **mean_std(ms)}
        row["seeds"] = len(ms)
        rows.append(row)
    return rows


def study_predictors(
    out_dir: str | Path = "results/study-predictors",
    jobs: int = 2,
    progress: bool = True,
    seeds=SEEDS,
) -> StudyResult:
    """Run the study (module docstring) and write its table and figures to `out_dir`."""
    from tqdm import tqdm

    from ..paper.figures import RunCache

    t0 = time.perf_counter()
    out = ensure_folder(Path(out_dir))
    specs = study_specs(seeds)
    cache = RunCache()
    bar = tqdm(total=len(specs), desc="study predictors", unit="run", disable=not progress)
    todo = [
        (kw["scenario"], {k: v for k, v in kw.items() if k != "scenario"}) for _, kw, _ in specs
    ]
    cache.prefill(todo, jobs=jobs, on_done=lambda: bar.update(1))
    bar.close()
    groups: dict[tuple, list[dict]] = {}
    keys: dict[tuple, dict] = {}
    for (name, s), (_, _, row) in zip(todo, specs, strict=True):
        g = tuple(row.values())
        keys[g] = row
        groups.setdefault(g, []).append(run_metrics(cache.get(name, **s)))
    facts = [predictor_facts(p, o, n) for p in PREDICTORS for o in ORDERS for n in NOISES]
    result = StudyResult(_aggregate(groups, keys), facts)
    result.info = {
        "runs": len(specs),
        "wall_s": time.perf_counter() - t0,
        "seeds": len(seeds),
        "versions": versions(),
    }
    atomic_write_text(out / "predictors.json", result.to_json())
    atomic_write_text(out / "predictors.md", study_markdown(result))
    _tradeoff_figure(result, out / "predictors_tradeoff.png")
    best = best_order2(result)
    if best is not None:
        _fig21(cache, best, out / "predictors_fig21.png")
    return result


def best_order2(result: StudyResult) -> dict | None:
    """The order-2 row with the smallest prediction error at sigma = 0.03 on `straight`
    among the predictors whose loop is stable at K_v = 2 (else at their default gain)."""
    rows = [
        r
        for r in result.rows
        if r["order"] == 2 and r["noise_std"] > 0 and r["scenario"] == "straight"
    ]
    at2 = [r for r in rows if r["K_v_mode"] == "2"]
    pool = at2 or rows
    return min(pool, key=lambda r: r["rms_prediction_error_rad"]["mean"]) if pool else None


def _limit(K: float | None) -> str:
    """The stable limit (None: every gain up to 2/h is stable)."""
    return f"none below 2/h = {2.0 / H_S:.3g}" if K is None else f"{K:.3g}"


def study_markdown(result: StudyResult) -> str:
    facts = {(f["predictor"], f["order"], f["noise_std"]): f for f in result.predictors}
    lines = [
        "# Predictors under noise (`amsip-pin study predictors`)",
        "",
        f"Predictive control, h = {H_S} s, t~ = {PREVIEW_S} s, p = {N_PREVIEW}, "
        f"{result.info.get('seeds', len(SEEDS))} seeds (mean ± std); Multi-Preview at "
        f"K_v = {K_V_COMMON} /s beside it. Prediction errors are at the first preview point "
        "against the true future configuration; the no-motion guess is q_meas(t).",
        "",
        "## The predictors (analytic)",
        "",
        "| predictor | order | σ [rad] | noise gain | default K_v [1/s] | stable K_v limit [1/s] |",
        "|---|---|---|---|---|---|",
    ]
    for f in result.predictors:
        lines.append(
            f"| {f['predictor']} | {f['order']} | {f['noise_std']} | "
            f"{f['analytic_noise_gain']:.3g} | {f['K_v_default']:.3g} | "
            f"{_limit(f['K_v_limit'])} |"
        )
    for sc in SCENARIOS:
        for noise in NOISES:
            lines += [
                "",
                f"## `{sc}`, σ = {noise} rad",
                "",
                "| controller | predictor | order | K_v [1/s] | noise gain (measured) | "
                "RMS prediction error [rad] | no-motion guess [rad] | mean AMSIP | "
                "min clearance [mm] | RMS hand error [mm] |",
                "|---|---|---|---|---|---|---|---|---|---|",
            ]
            for r in result.rows:
                if r["scenario"] != sc or r["noise_std"] != noise:
                    continue
                pred = r["controller"] == "predictive"
                fact = facts.get((r["predictor"], r["order"], noise))
                measured = pm(r.get("noise_gain_measured"), 1, ".3g")
                gain = f"{fact['analytic_noise_gain']:.3g} ({measured})" if pred and fact else "–"
                lines.append(
                    f"| {r['controller']} | {r['predictor']} | {r['order'] or '–'} | "
                    f"{r['K_v']['mean']:.3g} | {gain} | "
                    f"{pm(r['rms_prediction_error_rad']) if pred else '–'} | "
                    f"{pm(r['rms_no_motion_error_rad'])} | {pm(r['mean_amsip'])} | "
                    f"{pm(r['min_clearance_m'], 1e3, '.1f')} | "
                    f"{pm(r['rms_hand_error_m'], 1e3, '.2f')} |"
                )
    lines += ["", f"{result.info.get('runs')} runs in {result.info.get('wall_s', 0):.0f} s."]
    return "\n".join(lines) + "\n"


def _tradeoff_figure(result: StudyResult, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    facts = {(f["predictor"], f["order"], f["noise_std"]): f for f in result.predictors}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, sc in zip(axes, SCENARIOS, strict=True):
        rows = [r for r in result.rows if r["scenario"] == sc and r["noise_std"] > 0]
        for r in rows:
            if r["controller"] != "predictive":
                continue
            f = facts[(r["predictor"], r["order"], r["noise_std"])]
            marker = "o" if r["order"] == 1 else "s"
            fill = "none" if r["K_v_mode"] == "default" else None
            color = f"C{PREDICTORS.index(r['predictor'])}"
            xy = (f["analytic_noise_gain"], r["rms_prediction_error_rad"]["mean"])
            ax.scatter(*xy, marker=marker, facecolors=fill or color, edgecolors=color, s=45)
            label = f"{r['predictor']}-{r['order']}" + (" K=2" if r["K_v_mode"] == "2" else "")
            ax.annotate(label, xy, fontsize=7, xytext=(3, 3), textcoords="offset points")
        guess = np.mean([r["rms_no_motion_error_rad"]["mean"] for r in rows])
        ax.axhline(guess, color="k", ls="--", lw=1, label=f"no-motion guess ({guess:.3f} rad)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("analytic noise gain std(q^)/σ (first preview point)")
        ax.set_title(f"{sc}, σ = 0.03 rad (open: default K_v, filled: K_v = 2)", fontsize=9)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("RMS prediction error vs true future [rad]")
    fig.tight_layout()
    return save_figure(fig, path)


def _fig21(cache: Any, best: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..paper.figures import plot_link1

    kw = dict(predictor=best["predictor"], order=2)
    if best["K_v_mode"] == "2":
        kw["K_v"] = K_V_COMMON
    s = _settings("predictive", "straight", 0.03, 0, **kw)
    run = cache.get(s.pop("scenario"), **s)
    fig, ax = plt.subplots(figsize=(7, 3.8))
    plot_link1(
        run,
        f"Fig. 21 with the {best['predictor']} predictor (order 2, h = {H_S} s, "
        f"σ = 0.03 rad, K_v = {run.resolved['K_v']:.3g} /s)",
        ax=ax,
    )
    fig.tight_layout()
    return save_figure(fig, path)
