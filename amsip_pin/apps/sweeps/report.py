"""`amsip-pin sweep-report DIR`: ``summary.md`` and plots of a sweep's results table.

- For each numeric axis (not `seed`): every metric of `PLOTTED` against it, one line per
  combination of the other axes (controller, predictor, order, ...), a band of +- one
  standard deviation over the seeds: ``metric_vs_<axis>.png``.
- For the first two numeric axes: a heatmap of the mean AMSIP, averaged over the rest.
- With the axes noise_std, h_s and order (the noise study): the paper's claims 3 and 4
  judged at every noise level and predictor, by the rules of `amsip-pin reproduce`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ...exceptions import SweepError
from ...results import atomic_write_text, save_figure
from .table import read_rows

PLOTTED = ("mean_amsip", "rms_prediction_error_rad", "noise_gain_measured", "rms_hand_error_m")


def _frame(out: Path) -> Any:
    import pandas as pd

    return pd.DataFrame(read_rows(out / "results.parquet"))


def _axes(out: Path, df: Any) -> list[str]:
    spec = out / "spec.json"
    if spec.exists():
        axes = _spec_axes(spec)
    else:
        axes = [
            c
            for c in (
                "scenario",
                "controller",
                "predictor",
                "order",
                "noise_std",
                "h_s",
                "preview_s",
                "K_v",
                "seed",
            )
            if c in df and df[c].nunique() > 1
        ]
    return [a for a in axes if a in df]


def _spec_axes(spec: Path) -> list[str]:
    """The axes recorded in a sweep's spec.json (SweepError naming a damaged file)."""
    try:
        data = json.loads(spec.read_bytes())
    except (OSError, ValueError) as exc:  # unreadable, not UTF-8, not JSON
        raise SweepError(f"{spec} cannot be read as the sweep's spec.json ({exc})") from exc
    axes = data.get("axes", []) if isinstance(data, dict) else None
    if not isinstance(axes, list) or not all(isinstance(a, str) for a in axes):
        raise SweepError(
            f"{spec} is not a sweep's spec.json: it needs an object whose 'axes' is a list "
            "of setting names"
        )
    return axes


def _numeric(df: Any, axis: str) -> bool:
    from pandas.api.types import is_numeric_dtype

    return bool(is_numeric_dtype(df[axis])) and axis != "seed"


def sweep_report(out_dir: str | Path) -> list[Path]:
    """Write ``summary.md`` and the plots of the sweep in `out_dir`; the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    df = _frame(out)
    axes = _axes(out, df)
    ok = df[df.status == "ok"]
    written: list[Path] = []
    numeric = [a for a in axes if _numeric(df, a)]
    lines = [
        "# Sweep report",
        "",
        f"{len(df)} runs: " + ", ".join(f"{n} {s}" for s, n in df.status.value_counts().items()),
        "",
        "Axes: " + ", ".join(f"`{a}` ({df[a].nunique()})" for a in axes),
        "",
    ]
    for axis in numeric:
        others = [a for a in axes if a not in (axis, "seed")]
        for metric in PLOTTED:
            sub = ok[np.isfinite(ok[metric])]
            if sub.empty:
                continue
            fig, ax = plt.subplots(figsize=(10, 4.5))
            groups = sub.groupby(others, dropna=False) if others else [((), sub)]
            for label, g in groups:
                stats = g.groupby(axis)[metric].agg(["mean", "std"]).reset_index()
                x, m, sd = stats[axis].to_numpy(), stats["mean"].to_numpy(), stats["std"].fillna(0)
                name = ", ".join(
                    f"{a}={v}" for a, v in zip(others, np.atleast_1d(label), strict=False)
                )
                ax.plot(x, m, "-o", ms=3, lw=1, label=name or metric)
                ax.fill_between(x, m - sd, m + sd, alpha=0.15)
            values = sub[axis].to_numpy(float)
            if (
                values.min() >= 0
                and values.max() > 0
                and values[values > 0].min() * 20 < values.max()
            ):
                ax.set_xscale("symlog", linthresh=values[values > 0].min())
            y = sub[metric].to_numpy(float)
            if y.min() > 0 and y.max() > 100 * y.min():
                ax.set_yscale("log")
            ax.set_xlabel(axis)
            ax.set_ylabel(metric)
            if len(ax.get_lines()) <= 24:
                ax.legend(fontsize=5, loc="center left", bbox_to_anchor=(1.01, 0.5))
            ax.set_title(f"{metric} against {axis} (mean ± std over seeds)", fontsize=9)
            fig.tight_layout()
            written.append(save_figure(fig, out / f"{metric}_vs_{axis}.png"))
    if len(numeric) >= 2:
        a, b = numeric[:2]
        pivot = ok.pivot_table(index=a, columns=b, values="mean_amsip", aggfunc="mean")
        fig, ax = plt.subplots(figsize=(6, 4.5))
        im = ax.imshow(pivot.to_numpy(), aspect="auto", origin="lower", cmap="viridis")
        ax.set_xticks(range(pivot.shape[1]), [f"{v:g}" for v in pivot.columns], fontsize=7)
        ax.set_yticks(range(pivot.shape[0]), [f"{v:g}" for v in pivot.index], fontsize=7)
        ax.set_xlabel(b)
        ax.set_ylabel(a)
        fig.colorbar(im, label="mean AMSIP")
        fig.tight_layout()
        written.append(save_figure(fig, out / f"heatmap_mean_amsip_{a}_{b}.png"))
    if {"noise_std", "h_s", "order"} <= set(axes):
        lines += noise_claims_markdown(ok)
    lines += ["", "## Plots", ""] + [f"![{p.stem}]({p.name})" for p in written]
    written.insert(0, atomic_write_text(out / "summary.md", "\n".join(lines) + "\n"))
    return written


def noise_claims(ok: Any) -> list[dict[str, Any]]:
    """Claims 3 and 4 at each noise level and predictor (mean over the seeds and the other
    axes; "n/a" where a cell the rule needs has no ok run):

    - claim 3: the noise's influence on the prediction (noise gain x sigma) grows as h
      shrinks, for both orders;
    - claim 4: order 2 / order 1 ratios of that influence, of the prediction error and of
      the mean AMSIP all within 0.8-1.25 at every h.
    """
    rows = []
    predictors = sorted(ok.predictor.unique()) if "predictor" in ok else ["paper"]
    for pred in predictors:
        sub = ok[ok.predictor == pred] if "predictor" in ok else ok
        for sigma in sorted(sub.noise_std.unique()):
            if sigma <= 0:
                continue
            s = sub[sub.noise_std == sigma]
            m = s.groupby(["order", "h_s"])[
                ["noise_gain_measured", "rms_prediction_error_rad", "mean_amsip"]
            ].mean()
            hs = sorted(s.h_s.unique())
            # claim 3 needs each order at two or more step sizes; a missing cell is n/a
            series = {
                o: [m.loc[(o, h), "noise_gain_measured"] for h in hs[::-1] if (o, h) in m.index]
                for o in (1, 2)
            }
            judged = [v for v in series.values() if len(v) >= 2]
            claim3 = (
                "n/a"
                if not judged
                else "reproduced"
                if all(np.all(np.diff(v) > 0) for v in judged)
                else "not reproduced"
            )
            ratios = []
            for h in hs:
                if (1, h) in m.index and (2, h) in m.index:
                    r1, r2 = m.loc[(1, h)], m.loc[(2, h)]
                    ratios += [r2[c] / r1[c] for c in m.columns]
            close = [0.8 <= r <= 1.25 for r in ratios]
            rows.append(
                {
                    "predictor": pred,
                    "noise_std": float(sigma),
                    "claim3": claim3,
                    "claim4": "n/a"
                    if not close
                    else "reproduced"
                    if all(close)
                    else ("partly" if any(close) else "not reproduced"),
                    "ratios": [float(r) for r in ratios],
                }
            )
    return rows


def noise_claims_markdown(ok: Any) -> list[str]:
    lines = [
        "",
        "## The paper's claims 3 and 4 at each noise level",
        "",
        "Claim 3: the noise's influence on the prediction grows as h shrinks (both "
        "orders). Claim 4: order 2 / order 1 ratios of the noise spread, the prediction "
        "error and the mean AMSIP within 0.8-1.25 at every h.",
        "",
        "| predictor | σ [rad] | claim 3 | claim 4 | ratios (spread, error, AMSIP per h) |",
        "|---|---|---|---|---|",
    ]
    for r in noise_claims(ok):
        lines.append(
            f"| {r['predictor']} | {r['noise_std']:g} | "
            f"{r['claim3']} | {r['claim4']} | " + ", ".join(f"{x:.2f}" for x in r["ratios"]) + " |"
        )
    return lines
