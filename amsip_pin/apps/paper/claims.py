"""The paper's four claims, measured on the runs of `amsip-pin reproduce` (`reproduce`,
which also makes every figure, `figures.FIGURES`) into a `Summary`.

The paper's four claims (its sections V and VI) are each measured and given a verdict
(reproduced / partly reproduced / not reproduced) by a stated rule:

1. The predicted configuration tracks the actual future configuration: RMS of
   q^(t + t~) - q(t + t~) (noise-free, h = 0.03 s), against the error of assuming no motion
   (q(t) - q(t + t~)). Reproduced when the prediction beats "no motion" for every setting.
2. Order 2 keeps a higher average AMSIP than order 1 (figs 14-16): mean AMSIP over the run,
   mean over seeds. Reproduced when order 2 is higher for every t~ by more than the seeds'
   standard error; not reproduced when order 1 is higher or equal for every t~.
3. With noise, the smaller h, the larger the noise's influence (figs 17-22): spread of the
   prediction caused by the noise (prediction from measured minus prediction from true
   angles, link 1). Reproduced when it grows monotonically as h shrinks, for both orders.
4. Under noise, orders 1 and 2 perform almost the same: ratio of the order-2 to order-1
   noise spread and of their RMS prediction errors (link 1), and their mean AMSIP.
   Reproduced when every ratio is within 0.8-1.25 ("almost the same").
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...estimation import noise_gain
from ...results import Run
from ...sim.metrics import clean_predictions, noise_spread, run_estimator  # noqa: F401
from .figures import (
    H_S,
    NOISE_HS,
    NOISE_PREVIEW_S,
    NOISE_STD,
    PREVIEWS_S,
    RunCache,
    paper_settings,
)

CLAIM_SEEDS = (0, 1, 2)
TABLE_SEEDS = (0, 1, 2, 3, 4)
TABLE_CONTROLLERS = (
    ("none", {"controller": "none"}),
    ("gradient", {"controller": "gradient"}),
    ("multi-preview", {"controller": "multi-preview"}),
    ("predictive-1", {"controller": "predictive", "order": 1}),
    ("predictive-2", {"controller": "predictive", "order": 2}),
)
TABLE_NOISE = (0.0, NOISE_STD)
#: The paper's future work: Multi-Preview versus predictive control on a curved path.
CURVE_SEEDS = (0, 1, 2)


def _order2_gain(preview_s: float, h_s: float = H_S) -> float:
    """The default (fastest stable) K_v of the order-2 predictive law."""
    from ...control import stable_gain

    return stable_gain(2, h_s, preview_s, np.full(3, 1 / 3))


def _table_settings(extra: dict, noise: float, seed: int) -> dict:
    s = paper_settings(extra.get("order", 2), noise_std=noise, seed=seed)
    s.update(extra)
    return s


def run_specs() -> list[tuple[str, dict]]:
    """Every (scenario, settings) `reproduce` simulates, each once."""
    specs: list[tuple[str, dict[str, Any]]] = [
        ("planar", {"controller": "multi-preview"}),
        ("planar", {"controller": "none"}),
    ]
    specs += [
        ("straight", paper_settings(o, p, seed=s))
        for s in CLAIM_SEEDS
        for o in (1, 2)
        for p in PREVIEWS_S
    ]
    specs += [
        ("straight", {**paper_settings(1, p, seed=s), "K_v": _order2_gain(p)})
        for s in CLAIM_SEEDS
        for p in PREVIEWS_S
    ]
    specs += [
        ("straight", paper_settings(o, NOISE_PREVIEW_S, h, NOISE_STD))
        for o in (1, 2)
        for h in NOISE_HS
    ]
    specs += [
        ("straight", _table_settings(extra, noise, seed))
        for _, extra in TABLE_CONTROLLERS
        for noise in TABLE_NOISE
        for seed in TABLE_SEEDS
    ]
    specs += [
        ("curve", _table_settings(extra, 0.0, seed))
        for _, extra in TABLE_CONTROLLERS
        for seed in CURVE_SEEDS
    ]
    specs += [("straight", spec) for spec in _per_predictor_specs()]
    out, seen = [], set()
    for sc, s in specs:
        key = RunCache._key(sc, s)
        if key not in seen:
            seen.add(key)
            out.append((sc, s))
    return out


# ----- measurements ------------------------------------------------------------------------------


def future_error(run: Run, preview_index: int = 0, joint: int | None = None):
    """RMS of q^(t_k + (i+1) t~) - q(t_k + (i+1) t~) and of the no-motion guess q(t_k) - q(...)."""
    s = run.settings
    L = int(round((preview_index + 1) * s["preview_s"] / s["h_s"]))
    sl = slice(None) if joint is None else joint
    pred = run.q_pred[:-L, preview_index, sl]
    future = run.q[L:, sl]
    hold = run.q[:-L, sl]
    return float(np.sqrt(np.mean((pred - future) ** 2))), float(
        np.sqrt(np.mean((hold - future) ** 2))
    )


def controller_metrics(run: Run) -> dict:
    err = np.linalg.norm(run.r - run.r_d, axis=1)
    return {
        "mean_amsip": float(run.amsip.mean()),
        "min_distance_m": float(run.dist.min()),
        "rms_hand_error_m": float(np.sqrt(np.mean(err**2))),
        "max_hand_error_m": float(err.max()),
    }


def _mean_std(values) -> dict:
    v = np.asarray(values, float)
    return {
        "mean": float(v.mean()),
        "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
        "n": int(v.size),
    }


@dataclass
class Summary:
    claims: list
    noise_gain: list
    controllers: list
    info: dict
    curve: list | None = None
    per_predictor: list | None = None

    def to_json(self) -> str:
        return json.dumps(
            {
                "claims": self.claims,
                "noise_gain": self.noise_gain,
                "controllers": self.controllers,
                "curve": self.curve,
                "per_predictor": self.per_predictor,
                "info": self.info,
            },
            indent=1,
        )


#: The predictors whose claims 2 and 4 are judged again (the paper's keep the headline).
OTHER_PREDICTORS = ("lagrange", "lsq", "kalman", "model")


def _predictor_settings(predictor: str, order: int, preview_s: float, h_s: float = H_S,
                        noise_std: float = 0.0, seed: int = 0) -> dict:  # fmt: skip
    return {**paper_settings(order, preview_s, h_s, noise_std, seed), "predictor": predictor}


def _per_predictor_specs() -> list[dict]:
    specs = [
        _predictor_settings(pr, o, p, seed=s)
        for pr in OTHER_PREDICTORS
        for s in CLAIM_SEEDS
        for o in (1, 2)
        for p in PREVIEWS_S
    ]
    specs += [
        _predictor_settings(pr, o, NOISE_PREVIEW_S, h, NOISE_STD)
        for pr in OTHER_PREDICTORS
        for o in (1, 2)
        for h in NOISE_HS
    ]
    return specs


def _verdict(hits: list[bool]) -> str:
    return "reproduced" if all(hits) else ("partly reproduced" if any(hits) else "not reproduced")


def claims_per_predictor(cache: RunCache) -> list[dict]:
    """Claims 2 and 4 judged again with each other predictor, by the headline's rules, each
    order at its default K_v."""
    rows = []
    for pr in OTHER_PREDICTORS:
        wins, losses = 0, 0
        for p in PREVIEWS_S:
            m = {
                o: np.array(
                    [
                        cache.get("straight", **_predictor_settings(pr, o, p, seed=s)).amsip.mean()
                        for s in CLAIM_SEEDS
                    ]
                )  # fmt: skip
                for o in (1, 2)
            }
            d = m[2] - m[1]
            se = d.std(ddof=1) / np.sqrt(d.size)
            wins += d.mean() > se
            losses += d.mean() <= 0
        verdict2 = (
            "reproduced"
            if wins == len(PREVIEWS_S)
            else ("not reproduced" if losses == len(PREVIEWS_S) else "partly reproduced")
        )
        close, ratios = [], []
        for h in NOISE_HS:
            r = {
                o: cache.get(
                    "straight", **_predictor_settings(pr, o, NOISE_PREVIEW_S, h, NOISE_STD)
                )
                for o in (1, 2)
            }
            q = {
                "spread": noise_spread(r[2], joint=0) / noise_spread(r[1], joint=0),
                "error": future_error(r[2], joint=0)[0] / future_error(r[1], joint=0)[0],
                "amsip": float(r[2].amsip.mean() / r[1].amsip.mean()),
            }
            ratios.append({"h_s": h, **q})
            close += [0.8 <= v <= 1.25 for v in q.values()]
        rows.append(
            {
                "predictor": pr,
                "claim2_verdict": verdict2,
                "claim2_order2_minus_order1_wins": int(wins),
                "claim4_verdict": _verdict(close),
                "claim4_ratios_2_over_1": ratios,
                "K_v_order1": cache.get(
                    "straight", **_predictor_settings(pr, 1, NOISE_PREVIEW_S)
                ).resolved["K_v"],
                "K_v_order2": cache.get(
                    "straight", **_predictor_settings(pr, 2, NOISE_PREVIEW_S)
                ).resolved["K_v"],
            }
        )
    return rows


def _claim1(cache: RunCache) -> dict:
    """Claim 1: the prediction tracks the future configuration (noise-free)."""
    rows: list[dict[str, Any]] = []
    for order in (1, 2):
        for p in PREVIEWS_S:
            runs = [cache.get("straight", **paper_settings(order, p, seed=s)) for s in CLAIM_SEEDS]
            e_pred, e_hold = zip(*(future_error(r) for r in runs), strict=True)
            e1_pred, e1_hold = zip(*(future_error(r, joint=0) for r in runs), strict=True)
            rows.append(
                {
                    "order": order,
                    "preview_s": p,
                    "rms_prediction_error_rad": float(np.mean(e_pred)),
                    "rms_no_motion_error_rad": float(np.mean(e_hold)),
                    "link1_rms_prediction_error_rad": float(np.mean(e1_pred)),
                    "link1_rms_no_motion_error_rad": float(np.mean(e1_hold)),
                }
            )
    better = [r["rms_prediction_error_rad"] < r["rms_no_motion_error_rad"] for r in rows]
    return {
        "id": 1,
        "claim": "The predicted configuration tracks the actual future configuration.",
        "rule": "RMS of q^(t+t~) - q(t+t~) (all joints, noise-free, h = 0.03 s, mean of "
        f"{len(CLAIM_SEEDS)} seeds) below the no-motion guess q(t) - q(t+t~), every t~",
        "numbers": rows,
        "verdict": _verdict(better),
    }


def _claim2(cache: RunCache) -> dict:
    """Claim 2: order 2 keeps a higher mean AMSIP than order 1."""
    rows, wins, losses, same_gain_wins, same_gain_gap = [], 0, 0, 0, 0.0
    for p in PREVIEWS_S:
        by_order = {
            o: [cache.get("straight", **paper_settings(o, p, seed=s)) for s in CLAIM_SEEDS]
            for o in (1, 2)
        }
        m = {o: [r.amsip.mean() for r in by_order[o]] for o in (1, 2)}
        same = [
            cache.get(
                "straight", **{**paper_settings(1, p, seed=s), "K_v": _order2_gain(p)}
            ).amsip.mean()
            for s in CLAIM_SEEDS
        ]
        d = np.array(m[2]) - np.array(m[1])
        se = d.std(ddof=1) / np.sqrt(d.size)
        rows.append(
            {
                "preview_s": p,
                "K_v_order1": by_order[1][0].resolved["K_v"],
                "K_v_order2": by_order[2][0].resolved["K_v"],
                "order1_mean_amsip": _mean_std(m[1]),
                "order2_mean_amsip": _mean_std(m[2]),
                "difference_2_minus_1": float(d.mean()),
                "difference_std_error": float(se),
                "order1_at_order2_gain_mean_amsip": _mean_std(same),
            }
        )
        wins += d.mean() > se
        losses += d.mean() <= 0
        same_gain_wins += np.mean(m[2]) > np.mean(same)
        same_gain_gap = max(same_gain_gap, abs(np.mean(m[2]) / np.mean(same) - 1.0))
    return {
        "id": 2,
        "claim": "Order 2 keeps a higher average AMSIP than order 1 (Figs 14-16).",
        "rule": f"mean AMSIP over the run, {len(CLAIM_SEEDS)} seeds; order 2 higher by more "
        "than the standard error for every t~",
        "numbers": rows,
        "explanation": "Each order runs at its default K_v, the largest gain whose discrete "
        "predictive loop is stable without ringing (amsip_pin.control."
        "stable_gain). Eq (15) "
        "feeds back a^2/2-weighted second differences of the measured angles, so "
        "the order-2 loop is stable only for K_v of a few hundredths; order 1 "
        "allows ~1/(mean i t~). An order-2 gain above its stability limit "
        "diverges (simulate rejects it). At the same (order-2) gain (last "
        "column) order 2 is "
        f"higher for {same_gain_wins} of {len(PREVIEWS_S)} preview times and "
        f"the two differ by at most {100 * same_gain_gap:.1f} %: at that gain "
        "neither moves the arm much, and what separates the orders is the "
        "admissible gain, not the prediction.",
        "verdict": "reproduced"
        if wins == len(PREVIEWS_S)
        else ("not reproduced" if losses == len(PREVIEWS_S) else "partly reproduced"),
    }


def _claim3(cache: RunCache) -> tuple[dict, list, list]:
    """Claim 3 (noise matters more at smaller h), the noise-gain table and the rows claim 4
    compares."""
    gain_rows, rows3 = [], []
    for order in (1, 2):
        spreads = []
        for h in NOISE_HS:
            run = cache.get("straight", **paper_settings(order, NOISE_PREVIEW_S, h, NOISE_STD))
            spread = noise_spread(run)
            a = NOISE_PREVIEW_S / h
            gain_rows.append(
                {
                    "order": order,
                    "h_s": h,
                    "a": a,
                    "measured_gain": spread / NOISE_STD,
                    "analytic_gain": float(noise_gain(order, a)),
                    "ratio": spread / NOISE_STD / float(noise_gain(order, a)),
                }
            )
            link1 = noise_spread(run, joint=0)
            e_pred, _ = future_error(run, joint=0)
            spreads.append(link1)
            rows3.append(
                {
                    "order": order,
                    "h_s": h,
                    "link1_noise_spread_rad": link1,
                    "link1_rms_prediction_error_rad": e_pred,
                    "mean_amsip": float(run.amsip.mean()),
                }
            )
        rows3[-1]["monotonic"] = bool(np.all(np.diff(spreads) > 0))
    mono = [r["monotonic"] for r in rows3 if "monotonic" in r]
    claim = {
        "id": 3,
        "claim": "With noise, the smaller h, the larger the noise's influence (Figs 17-22).",
        "rule": "link-1 prediction spread caused by the noise (sigma = 0.03 rad, t~ = 0.3 s) "
        "grows as h goes 0.06 -> 0.03 -> 0.015 s, for both orders",
        "numbers": rows3,
        "verdict": _verdict(mono),
    }
    return claim, gain_rows, rows3


def _claim4(rows3: list) -> dict:
    """Claim 4: under noise, the two orders perform almost the same."""
    rows4, close = [], []
    for h in NOISE_HS:
        r1 = next(r for r in rows3 if r["order"] == 1 and r["h_s"] == h)
        r2 = next(r for r in rows3 if r["order"] == 2 and r["h_s"] == h)
        ratios = {
            "spread_ratio_2_over_1": r2["link1_noise_spread_rad"] / r1["link1_noise_spread_rad"],
            "prediction_error_ratio_2_over_1": r2["link1_rms_prediction_error_rad"]
            / r1["link1_rms_prediction_error_rad"],
            "mean_amsip_ratio_2_over_1": r2["mean_amsip"] / r1["mean_amsip"],
        }
        rows4.append({"h_s": h, **ratios})
        close += [0.8 <= v <= 1.25 for v in ratios.values()]
    return {
        "id": 4,
        "claim": "Under noise, orders 1 and 2 perform almost the same.",
        "rule": "order-2 / order-1 ratios of link-1 noise spread, RMS prediction error "
        "and mean AMSIP all within 0.8-1.25",
        "numbers": rows4,
        "explanation": "The analytic noise gains differ by a factor of "
        f"{noise_gain(2, 10.0) / noise_gain(1, 10.0):.1f} at h = 0.03 s "
        "(a = 10; measured ratios in the first column): the second-order term "
        "amplifies the measurement noise as a^2/2, so the two predictions are "
        "far from alike under noise. The AMSIP ratio also reflects the smaller "
        "admissible gain of order 2 (claim 2).",
        "verdict": _verdict(close),
    }


def _controller_tables(cache: RunCache) -> tuple[list, list]:
    """The controllers on `straight` (with and without noise) and on `curve`."""
    table = []
    for label, extra in TABLE_CONTROLLERS:
        for noise in TABLE_NOISE:
            ms = [
                controller_metrics(cache.get("straight", **_table_settings(extra, noise, s)))
                for s in TABLE_SEEDS
            ]
            table.append(
                {
                    "controller": label,
                    "noise_std": noise,
                    **{k: _mean_std([m[k] for m in ms]) for k in ms[0]},
                }
            )
    curve = []
    for label, extra in TABLE_CONTROLLERS:
        ms = [
            controller_metrics(cache.get("curve", **_table_settings(extra, 0.0, s)))
            for s in CURVE_SEEDS
        ]
        curve.append(
            {
                "controller": label,
                "noise_std": 0.0,
                **{k: _mean_std([m[k] for m in ms]) for k in ms[0]},
            }
        )
    return table, curve


def evaluate_claims(cache: RunCache) -> Summary:
    """Measure the four claims, the noise gains and the controller tables from cached runs."""
    claim3, gain_rows, rows3 = _claim3(cache)
    claims = [_claim1(cache), _claim2(cache), claim3, _claim4(rows3)]
    table, curve = _controller_tables(cache)
    return Summary(claims, gain_rows, table, {}, curve, claims_per_predictor(cache))
