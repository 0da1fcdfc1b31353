"""Metrics of a run: how well it predicted, how much noise reached the prediction, how it
controlled. Shared by the paper's claims, the studies and the sweeps."""

from __future__ import annotations

import numpy as np

from ..control.stability import FORM_PREDICTOR
from ..estimation import Estimator, predictor_class
from ..kinematics.pose import log3
from ..results import Run
from .settings import SimSettings

#: A run whose hand strays this far from its path [m], or whose angles are not finite, has
#: diverged.
DIVERGED_HAND_ERROR_M = 0.1


def run_estimator(run: Run) -> Estimator:
    """The estimator block a run was made with (from its settings)."""
    s = run.settings
    if "predictor" not in s:  # a version-1 run file: the paper's FIR forms by name
        form = s.get("prediction_form", "paper")
        return predictor_class(FORM_PREDICTOR[form])(s["order"], s["h_s"])
    return SimSettings.from_dict(s).make_estimator()


def clean_predictions(run: Run) -> np.ndarray:
    """The run's estimator fed with the true angles and the same commands: (T, p, n)."""
    est, s = run_estimator(run), run.settings
    offsets = np.arange(1, s["n_preview"] + 1) * s["preview_s"]
    out = np.empty_like(run.q_pred)
    for k in range(len(run.q)):
        est.update(run.q[k], None if k == 0 or run.v is None else run.v[k - 1])
        out[k] = est.predict(offsets)
    return out


def noise_spread(run: Run, joint: int | None = None) -> float:
    """std of the prediction caused by the measurement noise, q^(q_meas) - q^(q_true) with the
    same commands, at the first preview point; once stationary: after the first W - 1 steps
    (at least 2) for a FIR predictor of window W, whose first predictions repeat the first
    sample; after 100 steps (3 s at h = 0.03 s) for the recursive filters."""
    est = run_estimator(run)
    fir = est.fir(np.array([run.settings["preview_s"]]))
    skip = 100 if fir is None else max(2, fir.shape[-1] - 1)
    diff = run.q_pred[skip:, 0] - clean_predictions(run)[skip:, 0]
    sl = slice(None) if joint is None else joint
    return float(np.std(diff[:, sl]))


def prediction_errors(run: Run, preview_index: int = 0) -> tuple[float, float]:
    """RMS error [rad] of the prediction q^(t + (i+1) t~) against the true future
    configuration, and that of the no-motion guess q_meas(t), all joints."""
    s = run.settings
    L = int(round((preview_index + 1) * s["preview_s"] / s["h_s"]))
    if L >= len(run.q):
        return float("nan"), float("nan")
    future = run.q[L:]
    pred = run.q_pred[:-L, preview_index]
    return (
        float(np.sqrt(np.mean((pred - future) ** 2))),
        float(np.sqrt(np.mean((run.q_meas[:-L] - future) ** 2))),
    )


def min_clearance(run: Run) -> float:
    """The run's smallest whole-body clearance to the scene [m] (`Run.clearance`; the link
    capsules' `Run.dist` for run files before format 3)."""
    return float((run.dist if run.clearance is None else run.clearance).min())


def run_metrics(run: Run) -> dict[str, float]:
    """Prediction, noise and control metrics of one run (first preview point);
    ``min_clearance_m`` is the whole body's (`min_clearance`)."""
    err = np.linalg.norm(run.r - run.r_d, axis=1)
    pred, guess = prediction_errors(run)
    noise = run.settings["noise_std"]
    return {
        "mean_amsip": float(run.amsip.mean()),
        "min_clearance_m": min_clearance(run),
        "rms_hand_error_m": float(np.sqrt(np.mean(err**2))),
        "max_hand_error_m": float(err.max()),
        "rms_prediction_error_rad": pred,
        "rms_no_motion_error_rad": guess,
        "noise_gain_measured": noise_spread(run) / noise if noise > 0 else float("nan"),
        "K_v": float(run.resolved["K_v"]) if run.resolved.get("K_v") is not None else float("nan"),
    }


def orientation_errors(run: Run) -> np.ndarray:
    """The hand's angle from its desired rotation at every step, |log3(R_d R^T)| (T,) [rad],
    of a run whose task has angular axes (zeros for a position task, which records no
    rotation)."""
    if run.R is None or run.R_d is None:
        return np.zeros(len(run.t))
    return np.linalg.norm(log3(run.R_d @ np.swapaxes(run.R, -1, -2)), axis=-1)


def diverged(run: Run) -> bool:
    """Non-finite angles or a hand further than DIVERGED_HAND_ERROR_M from its path."""
    if not np.all(np.isfinite(run.q)):
        return True
    return bool(np.linalg.norm(run.r - run.r_d, axis=1).max() > DIVERGED_HAND_ERROR_M)
