"""`amsip-pin study dynamics`: does prediction compensate what a dynamic arm adds?

None / Multi-Preview / predictive (the paper's orders 1 and 2; the robust `kalman` orders
1 and 2 and `lsq` order 1 of the predictor study) on `straight` and `curve`, with the
dynamic plant (computed-torque servo at 1 kHz), sigma in {0, 0.03} rad, servo bandwidth in
{2, 5, 20} Hz, 2 seeds. Measured per run:

- RMS and maximum hand error [m];
- overshoot [m]: the largest lead of the hand along the path's direction of motion
  ((r - r_d) . r'_d / |r'_d|, where the path moves);
- oscillation: the share of the hand error's energy above OSCILLATION_HZ (the path and the
  GA's shapes move on slower scales; servo ringing and noise are above);
- mean AMSIP, minimum clearance, share of saturated servo steps.

Writes ``dynamics.md``, ``dynamics.json``, ``dynamics_hand_error.png`` (hand error over
time per controller) and ``dynamics_link1.png`` (link 1's actual and predicted angle).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from ...results import Run, atomic_write_text, ensure_folder, save_figure, versions
from ...sim.metrics import prediction_errors
from ._stats import mean_std, pm

CONTROLLERS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("none", {"controller": "none"}),
    ("multi-preview", {"controller": "multi-preview"}),
    ("predictive paper-1", {"controller": "predictive", "order": 1}),
    ("predictive paper-2", {"controller": "predictive", "order": 2}),
    ("predictive kalman-1", {"controller": "predictive", "order": 1, "predictor": "kalman"}),
    ("predictive lsq-1", {"controller": "predictive", "order": 1, "predictor": "lsq"}),
    ("predictive kalman-2", {"controller": "predictive", "order": 2, "predictor": "kalman"}),
)
SCENARIOS = ("straight", "curve")
NOISES = (0.0, 0.03)
BANDWIDTHS_HZ = (2.0, 5.0, 20.0)
SEEDS = (0, 1)
#: The frequency above which hand error counts as oscillation [Hz].
OSCILLATION_HZ = 1.0


def dynamics_metrics(run: Run) -> dict[str, float]:
    """The study's metrics of one run (module docstring)."""
    e = run.r - run.r_d
    err = np.linalg.norm(e, axis=1)
    h = run.settings["h_s"]
    from ...scenarios import scenario_of

    sc = scenario_of(run)
    rdot = np.array([sc.path(float(t))[1] for t in run.t])
    speed = np.linalg.norm(rdot, axis=1)
    moving = speed > 1e-9
    lead = np.einsum("ij,ij->i", e[moving], rdot[moving] / speed[moving, None])
    spectrum = np.abs(np.fft.rfft(e - e.mean(axis=0), axis=0)) ** 2
    freq = np.fft.rfftfreq(len(e), h)
    total = spectrum.sum()
    res = run.resolved
    return {
        "rms_hand_error_m": float(np.sqrt(np.mean(err**2))),
        "max_hand_error_m": float(err.max()),
        "overshoot_m": float(max(lead.max(), 0.0)) if lead.size else 0.0,
        "oscillation_share": float(spectrum[freq > OSCILLATION_HZ].sum() / total) if total else 0.0,
        "mean_amsip": float(run.amsip.mean()),
        "min_clearance_m": float(run.dist.min()),
        "saturated_share": float(
            res.get("saturated_servo_steps", 0) / max(1, res.get("servo_steps", 1))
        ),
        "rms_prediction_error_rad": prediction_errors(run)[0],
    }


def study_specs(seeds=SEEDS) -> list[tuple[tuple, str, dict[str, Any]]]:
    """(row keys, scenario, settings) of every run."""
    specs = []
    for sc in SCENARIOS:
        for noise in NOISES:
            for bw in BANDWIDTHS_HZ:
                for label, kw in CONTROLLERS:
                    for seed in seeds:
                        s = dict(
                            kw, plant="dynamic", servo_bandwidth_hz=bw, noise_std=noise, seed=seed
                        )
                        specs.append(((sc, noise, bw, label), sc, s))
    return specs


def study_dynamics(
    out_dir: str | Path = "results/study-dynamics",
    jobs: int = 2,
    progress: bool = True,
    seeds=SEEDS,
) -> dict[str, Any]:
    """Run the study and write its table and figures to `out_dir`; the table as a dict."""
    from tqdm import tqdm

    from ..paper.figures import RunCache

    t0 = time.perf_counter()
    out = ensure_folder(Path(out_dir))
    specs = study_specs(seeds)
    cache = RunCache()
    bar = tqdm(total=len(specs), desc="study dynamics", unit="run", disable=not progress)
    cache.prefill([(sc, s) for _, sc, s in specs], jobs=jobs, on_done=lambda: bar.update(1))
    bar.close()
    groups: dict[tuple, list[dict[str, float]]] = {}
    for key, sc, s in specs:
        groups.setdefault(key, []).append(dynamics_metrics(cache.get(sc, **s)))
    rows = []
    for (sc, noise, bw, label), ms in groups.items():
        row: dict[str, Any] = {
            "scenario": sc,
            "noise_std": noise,
            "servo_bandwidth_hz": bw,
            "controller": label,
        }
        rows.append({**row, **mean_std(ms)})
    result = {
        "rows": rows,
        "info": {
            "runs": len(specs),
            "wall_s": time.perf_counter() - t0,
            "seeds": len(seeds),
            "versions": versions(),
        },
    }
    atomic_write_text(out / "dynamics.json", json.dumps(result, indent=1))
    atomic_write_text(out / "dynamics.md", dynamics_markdown(result))
    _figures(cache, out)
    return result


def dynamics_markdown(result: dict[str, Any]) -> str:
    lines = [
        "# A dynamic arm (`amsip-pin study dynamics`)",
        "",
        "Dynamic plant (computed-torque servo at 1 kHz), h = 0.03 s, t~ = 0.3 s, p = 3; "
        f"mean ± std over {result['info']['seeds']} seeds. Overshoot: the hand's largest "
        f"lead along the path; oscillation: the share of the hand error's energy above "
        f"{OSCILLATION_HZ:g} Hz.",
        "",
    ]
    for sc in SCENARIOS:
        for noise in NOISES:
            lines += [
                "",
                f"## `{sc}`, σ = {noise} rad",
                "",
                "| servo [Hz] | controller | RMS hand error [mm] | max [mm] | "
                "overshoot [mm] | oscillation | mean AMSIP | min clearance [mm] | "
                "saturated steps |",
                "|---|---|---|---|---|---|---|---|---|",
            ]
            for r in result["rows"]:
                if r["scenario"] != sc or r["noise_std"] != noise:
                    continue
                lines.append(
                    f"| {r['servo_bandwidth_hz']:g} | {r['controller']} | "
                    f"{pm(r['rms_hand_error_m'], 1e3, '.2f')} | "
                    f"{pm(r['max_hand_error_m'], 1e3, '.2f')} | "
                    f"{pm(r['overshoot_m'], 1e3, '.2f')} | "
                    f"{pm(r['oscillation_share'], 1, '.3f')} | "
                    f"{pm(r['mean_amsip'], 1, '.4f')} | {pm(r['min_clearance_m'], 1e3, '.1f')} | "
                    f"{r['saturated_share']['mean'] * 100:.2f} % |"
                )
    lines += ["", f"{result['info']['runs']} runs in {result['info']['wall_s']:.0f} s."]
    return "\n".join(lines) + "\n"


def _figures(cache: Any, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..paper.figures import plot_link1

    sc, lo, hi = SCENARIOS[0], min(BANDWIDTHS_HZ), max(BANDWIDTHS_HZ)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4), sharey=True)
    for ax, bw in zip(axes, (lo, hi), strict=True):
        for label, kw in CONTROLLERS:
            run = cache.get(
                sc, **dict(kw, plant="dynamic", servo_bandwidth_hz=bw, noise_std=NOISES[0], seed=0)
            )
            ax.plot(run.t, np.linalg.norm(run.r - run.r_d, axis=1) * 1e3, lw=1, label=label)
        ax.set_yscale("log")
        ax.set_xlabel("time [s]")
        ax.set_title(f"`{sc}`, dynamic plant, servo {bw:g} Hz, σ = {NOISES[0]:g} rad", fontsize=9)
    axes[0].set_ylabel("hand error |r - r_d| [mm]")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / "dynamics_hand_error.png")
    label, kw = [c for c in CONTROLLERS if c[1]["controller"] == "predictive"][-1]
    run = cache.get(
        sc, **dict(kw, plant="dynamic", servo_bandwidth_hz=lo, noise_std=NOISES[-1], seed=0)
    )
    fig, ax = plt.subplots(figsize=(7, 3.8))
    plot_link1(
        run, f"link 1 under dynamics: {label}, servo {lo:g} Hz, σ = {NOISES[-1]:g} rad", ax=ax
    )
    fig.tight_layout()
    save_figure(fig, out / "dynamics_link1.png")
